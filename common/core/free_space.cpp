#include "common/core/free_space.h"

#include <sys/statvfs.h>

#include <atomic>
#include <filesystem>

#include "common/core/errors.h"

namespace filmcolor {
namespace {
std::atomic<bool> g_pretend{false};
std::atomic<std::uint64_t> g_pretended_bytes{0};
}  // namespace

namespace free_space_faults {
void SetAvailableBytes(std::optional<std::uint64_t> bytes) {
  g_pretended_bytes.store(bytes.value_or(0));
  g_pretend.store(bytes.has_value());
}
}  // namespace free_space_faults

std::optional<std::uint64_t> AvailableBytes(const std::string& folder) {
  if (g_pretend.load()) return g_pretended_bytes.load();
  struct statvfs fs {};
  const std::string path = folder.empty() ? "." : folder;
  if (::statvfs(path.c_str(), &fs) != 0) return std::nullopt;
  return static_cast<std::uint64_t>(fs.f_bavail) * static_cast<std::uint64_t>(fs.f_frsize);
}

void RequireFreeSpace(const std::string& folder, std::uint64_t bytes_needed, const std::string& what) {
  const std::optional<std::uint64_t> available = AvailableBytes(folder);
  if (!available || *available >= bytes_needed) return;
  throw InputError(what + ": the folder '" + (folder.empty() ? std::string(".") : folder) + "' has " +
                   std::to_string(*available) + " bytes free, the output needs about " +
                   std::to_string(bytes_needed) + " bytes (free some space or choose another folder)");
}

}  // namespace filmcolor
