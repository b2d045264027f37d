#include "common/core/input_file.h"

#include <filesystem>
#include <system_error>

namespace filmcolor {

std::string InputFileProblem(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (ec && ec != std::errc::no_such_file_or_directory && ec != std::errc::not_a_directory) {
    if (ec == std::errc::too_many_symbolic_link_levels) return "is a loop of symbolic links";
    if (ec == std::errc::permission_denied) return "cannot be reached (permission denied)";
    return "cannot be examined (" + ec.message() + ")";
  }
  if (!fs::exists(status)) {
    std::error_code link_ec;
    if (fs::is_symlink(fs::symlink_status(path, link_ec))) return "is a symbolic link to a missing file";
    return "does not exist";
  }
  if (fs::is_directory(status)) return "is a folder, not a file";
  return {};
}

}  // namespace filmcolor
