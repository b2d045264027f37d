#include "common/io/whole_file.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "common/core/errors.h"

namespace filmcolor {
namespace {

// Reads `path` whole, refusing past `max_bytes`; `over` words the refusal's
// tail for a byte count (" (768 MiB), above the memory limit 512 MiB; ...").
template <typename OverText>
std::string ReadBounded(const std::string& path, const std::string& what, std::uint64_t max_bytes,
                        const OverText& over) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open " + what + " for reading (" + std::strerror(errno) + ")");
  std::error_code ec;
  const bool regular = std::filesystem::is_regular_file(path, ec);
  std::string bytes;
  if (regular) {
    const std::uintmax_t size = std::filesystem::file_size(path, ec);
    if (!ec && size > max_bytes) throw InputError(path + ": " + what + " holds " + std::to_string(size) + " bytes" + over(size));
    if (!ec) bytes.reserve(static_cast<std::size_t>(size));
  }
  // At most max_bytes + 1 bytes: one more than allowed tells a stream that is too long.
  const std::uint64_t cap = SaturatingAdd(max_bytes, 1);
  char buffer[1 << 16];
  while (bytes.size() < cap && in) {
    const std::uint64_t want = std::min<std::uint64_t>(sizeof buffer, cap - bytes.size());
    in.read(buffer, static_cast<std::streamsize>(want));
    bytes.append(buffer, static_cast<std::size_t>(in.gcount()));
  }
  if (in.bad()) throw InputError(path + ": error while reading " + what);
  if (bytes.size() > max_bytes)
    throw InputError(path + ": " + what + " holds more than " + std::to_string(max_bytes) + " bytes" +
                     (regular ? "" : " (read up to the limit: not a regular file)") + over(bytes.size()));
  return bytes;
}

}  // namespace

std::string ReadWholeFile(const std::string& path, const std::string& what, const ReadLimits& limits) {
  return ReadBounded(path, what, limits.max_bytes, [&](std::uint64_t bytes) { return limits.OverLimitText(bytes); });
}

std::string ReadWholeFile(const std::string& path, const std::string& what, std::uint64_t max_bytes,
                          const std::string& limit_name) {
  return ReadBounded(path, what, max_bytes, [&](std::uint64_t) {
    return ", above " + limit_name + " (" + ByteCountText(max_bytes) + ")";
  });
}

}  // namespace filmcolor
