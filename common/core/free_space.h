// Free space checked before a large write, so that a run that cannot fit
// its outputs says so in one line instead of failing half-way through the
// file (the earlier outputs stay intact either way: every write is staged).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace filmcolor {

// Bytes an unprivileged process may still write in the file system of
// `folder` (statvfs: f_bavail x f_frsize), or nullopt when it cannot be
// asked (the check is then skipped).
std::optional<std::uint64_t> AvailableBytes(const std::string& folder);

// InputError "WHAT: the folder 'FOLDER' has N bytes free, the output needs
// about M bytes (free some space or choose another folder)" when fewer than
// `bytes_needed` bytes are available there.
void RequireFreeSpace(const std::string& folder, std::uint64_t bytes_needed, const std::string& what);

// Test hook: pretend every folder has `bytes` available (nullopt: ask the
// file system again).
namespace free_space_faults {
void SetAvailableBytes(std::optional<std::uint64_t> bytes);
}

}  // namespace filmcolor
