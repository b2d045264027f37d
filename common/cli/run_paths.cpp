#include "common/cli/run_paths.h"

#include <sys/stat.h>

#include <filesystem>
#include <map>
#include <system_error>

#include "common/core/errors.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

// The path with every symbolic link and ".." of its existing part resolved.
fs::path RealPath(const std::string& path) {
  std::error_code ec;
  const fs::path absolute = fs::absolute(path, ec);
  if (ec) return fs::path(path).lexically_normal();
  const fs::path real = fs::weakly_canonical(absolute, ec);
  return ec ? absolute.lexically_normal() : real;
}

// Equal for two paths of one file: its device and inode where it exists,
// else its real path (the real parent folder and the file name).
std::string FileKey(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0)
    return "inode " + std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
  return "path " + RealPath(path).string();
}

std::string Named(const std::string& option, const std::string& path) { return option + " '" + path + "'"; }

}  // namespace

RunPaths& RunPaths::Input(const std::string& option, const std::string& path) {
  if (!path.empty()) inputs_.push_back({option, path});
  return *this;
}

RunPaths& RunPaths::Output(const std::string& option, const std::string& path) {
  if (!path.empty()) outputs_.push_back({option, path});
  return *this;
}

void RunPaths::Check() const {
  // Keys, not pairs of paths: a batch names thousands of outputs.
  std::map<std::string, const Use*> inputs, outputs;
  for (const Use& in : inputs_) inputs.emplace(FileKey(in.path), &in);
  for (const Use& out : outputs_) {
    const std::string key = FileKey(out.path);
    if (const auto in = inputs.find(key); in != inputs.end())
      throw InputError(Named(out.option, out.path) + " is the input " + Named(in->second->option, in->second->path) +
                       "; give the output another path (an output must not overwrite an input)");
    if (const auto [earlier, fresh] = outputs.emplace(key, &out); !fresh)
      throw InputError(Named(out.option, out.path) + " and " + Named(earlier->second->option, earlier->second->path) +
                       " are the same file; give each output its own path");
  }
}

}  // namespace filmcolor
