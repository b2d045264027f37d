#include "common/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <utility>

#include "common/core/errors.h"

namespace filmcolor {
namespace {

// Distinguishes several outputs of one process that target the same name.
std::atomic<unsigned long> g_temp_counter{0};

}  // namespace

AtomicOutput::AtomicOutput(std::string final_path, std::string option)
    : final_path_(std::move(final_path)), option_(std::move(option)) {
  namespace fs = std::filesystem;
  const std::string where = option_ + " " + final_path_;
  if (final_path_.empty()) throw InputError(option_ + ": the output path is empty");

  const fs::path target(final_path_);
  if (target.filename().empty() || target.filename() == "." || target.filename() == "..")
    throw InputError(where + ": names a folder, expected a file name");

  // Check the destination folder ("." for a bare file name) exists and is writable.
  fs::path folder = target.parent_path();
  if (folder.empty()) folder = ".";
  std::error_code ec;
  const fs::file_status folder_status = fs::status(folder, ec);
  if (!fs::exists(folder_status))
    throw InputError(where + ": output folder '" + folder.string() + "' does not exist");
  if (!fs::is_directory(folder_status))
    throw InputError(where + ": output folder '" + folder.string() + "' is not a folder");
  if (::access(folder.c_str(), W_OK | X_OK) != 0)
    throw InputError(where + ": output folder '" + folder.string() + "' is not writable");
  if (fs::is_directory(fs::status(target, ec)))
    throw InputError(where + ": is an existing folder, expected a file name");

  // Pick the temporary name "<final>.tmp.<pid>.<n>" in the same folder, so the
  // final rename never crosses file systems.
  temp_path_ = final_path_ + ".tmp." + std::to_string(static_cast<long>(::getpid())) + "." +
               std::to_string(g_temp_counter.fetch_add(1));
}

AtomicOutput::~AtomicOutput() {
  if (committed_) return;
  // Best effort: the temporary file may never have been created.
  std::error_code ec;
  std::filesystem::remove(temp_path_, ec);
}

void AtomicOutput::Commit() {
  FILMCOLOR_CHECK(!committed_);
  std::error_code ec;
  std::filesystem::rename(temp_path_, final_path_, ec);
  if (ec)
    throw InputError(option_ + " " + final_path_ + ": cannot move the finished temporary file '" +
                     temp_path_ + "' into place: " + ec.message());
  committed_ = true;
}

}  // namespace filmcolor
