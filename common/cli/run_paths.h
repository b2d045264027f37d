// The files one run reads and writes, checked against each other before any
// work: an output must not be an input, and two outputs must not be one file.
// Without this a run that reads and writes one path destroys its own input.
// A run that writes into a folder names every file it may write or remove
// there (invert's --out: InversionOutputNames), so that an input among them
// is refused too.
#pragma once

#include <string>
#include <vector>

namespace filmcolor {

class RunPaths {
 public:
  // Each call names the option (as the user typed it, e.g. "--image") and
  // the path; an empty path (an option not given) is ignored.
  RunPaths& Input(const std::string& option, const std::string& path);
  RunPaths& Output(const std::string& option, const std::string& path);

  // Throws InputError for the first clash, naming both options and paths:
  // the same file is the same device and inode where both exist, else the
  // same real parent folder and file name (symbolic links and ".." resolved).
  void Check() const;

 private:
  struct Use {
    std::string option, path;
  };
  std::vector<Use> inputs_, outputs_;
};

}  // namespace filmcolor
