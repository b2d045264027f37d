// Shared by the fuzz targets (tests/fuzz/*.cpp): what counts as a clean
// refusal, and a scratch folder for the readers that take a path.
//
// The rule every target follows (docs/validation.md, "Reliability"):
//   * filmcolor::InputError (and its QuantityError, ImageDecodeError) is the
//     readers' documented way to refuse a file: the target returns 0;
//   * anything else is a finding and is let through: a crash or sanitizer
//     report, std::logic_error (a FILMCOLOR_CHECK that failed), std::bad_alloc
//     (a size taken from the file and believed), any other exception type
//     (a library's exception that the reader should have turned into an
//     InputError), and a broken promise about what an accepted file holds
//     (CheckPromise below).
// Under libFuzzer an exception that leaves LLVMFuzzerTestOneInput ends the
// process (std::terminate) and the input is saved as a crash; the replay
// driver (fuzz_replay_main.cpp) reports it with the input that caused it.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <system_error>

#include "common/core/errors.h"
#include "common/io/read_limits.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace filmcolor_fuzz {

// The memory limit the image and height-map targets read with: 128 MiB
// instead of the programs' 16 GiB.  Under AddressSanitizer a file of a few
// hundred bytes that truly claims 2^28 pixels (CCITT fax, whose expansion
// has no bound, see image_codecs.cpp) spends longer than the
// fuzzer's timeout in zeroing and freeing its 1-2 GiB of buffers, which is no
// defect; above this limit the readers' limit check is what gets fuzzed (found
// by the CI run of 2026-12-22: timeouts in ReadTiffRgba and ReadTiffExact).
inline const filmcolor::ReadLimits kFuzzReadLimits = filmcolor::ReadLimits::FromGiB(0.125);

// Inputs refused with an InputError so far in this process (the replay
// driver reports it beside the number run).
inline std::size_t refused_inputs = 0;

// Runs `read`; an InputError is a clean refusal.  Always returns 0, as
// LLVMFuzzerTestOneInput must.
template <typename F>
int RefusingInputErrors(F&& read) {
  try {
    read();
  } catch (const filmcolor::InputError&) {
    ++refused_inputs;
  }
  return 0;
}

// A promise the reader makes about a file it accepted; broken, it is a finding.
inline void CheckPromise(bool kept, const std::string& what) {
  if (!kept) throw std::logic_error("accepted input breaks a reader promise: " + what);
}

// <temp>/filmcolor_fuzz_<pid>: made on first use, removed when the process ends normally.
class ScratchDir {
 public:
  static const ScratchDir& Get() {
    static const ScratchDir dir;
    return dir;
  }
  const std::filesystem::path& path() const { return path_; }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }

 private:
  ScratchDir()
      : path_(std::filesystem::temp_directory_path() / ("filmcolor_fuzz_" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(path_);
  }
  std::filesystem::path path_;
};

// Writes the bytes to the scratch folder under `name` (its extension picks
// the reader, e.g. "input.csv") and returns the path.
inline std::string WriteScratchFile(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const std::string path = (ScratchDir::Get().path() / name).string();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) throw std::runtime_error("fuzz harness: cannot write " + path);
  return path;
}

}  // namespace filmcolor_fuzz
