// Helpers for the command-line tests: a file's bytes (an input a refused run
// must leave as it was) and an output stream that fails on the first write
// (a failure that is no bad input, for the internal-error exit code).
#pragma once

#include <fstream>
#include <ios>
#include <iterator>
#include <ostream>
#include <streambuf>
#include <string>

namespace filmcolor_test {

inline std::string FileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Every write fails (as a closed stdout would), and the stream throws.
class FailingOutput : public std::ostream {
 public:
  FailingOutput() : std::ostream(&buffer_) { exceptions(std::ios::badbit); }

 private:
  struct Buffer : std::streambuf {
    int_type overflow(int_type) override { return traits_type::eof(); }
  } buffer_;
};

}  // namespace filmcolor_test
