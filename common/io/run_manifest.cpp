#include "common/io/run_manifest.h"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/io/json_input.h"
#include "common/io/whole_file.h"

namespace filmcolor {
namespace {
namespace fs = std::filesystem;

// A manifest lists a folder's few dozen files: a few kilobytes.
constexpr std::uint64_t kMaxManifestBytes = std::uint64_t{1} << 20;
}  // namespace

std::string FileCrc32Hex(const std::string& path, const std::string& where) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(where + ": cannot open '" + path + "' (" + std::strerror(errno) + ")");
  uLong crc = crc32(0L, Z_NULL, 0);
  std::vector<unsigned char> buffer(1 << 20);
  for (;;) {
    const ssize_t n = ::read(fd, buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int error = errno;
      ::close(fd);
      throw InputError(where + ": reading '" + path + "' failed (" + std::strerror(error) + ")");
    }
    if (n == 0) break;
    crc = crc32(crc, buffer.data(), static_cast<uInt>(n));
  }
  ::close(fd);
  char hex[9];
  std::snprintf(hex, sizeof hex, "%08lx", static_cast<unsigned long>(crc & 0xffffffffUL));
  return hex;
}

void WithdrawRunManifest(const std::string& folder) {
  std::error_code ec;
  if (fs::remove(fs::path(folder) / kRunManifestName, ec)) SyncFolder(folder);
}

void WriteRunManifest(const std::string& folder, const std::string& run_id, const std::string& program,
                      const std::vector<std::string>& files) {
  nlohmann::json list = nlohmann::json::array();
  for (const std::string& path : files) {
    std::error_code ec;
    const std::uint64_t bytes = fs::file_size(path, ec);
    if (ec) throw InputError("--out " + folder + ": cannot read the size of '" + path + "': " + ec.message());
    list.push_back({{"name", fs::path(path).filename().string()},
                    {"bytes", bytes},
                    {"crc32", FileCrc32Hex(path, "--out " + folder)}});
  }
  const nlohmann::json j = {{"format", kRunManifestFormat}, {"format_version", kRunManifestVersion},
                            {"run_id", run_id},           {"program", program},
                            {"files", list}};
  const std::string text = j.dump(2) + "\n";
  AtomicOutput out((fs::path(folder) / kRunManifestName).string(), "--out");
  WriteFileBytes(out.temp_path(), text.data(), text.size(), "--out " + out.final_path());
  out.Commit();
}

std::optional<RunManifest> ReadRunManifest(const std::string& folder) {
  const std::string path = (fs::path(folder) / kRunManifestName).string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  const nlohmann::json j = ParseJsonDocument(
      ReadWholeFile(path, "the run manifest", kMaxManifestBytes, "the size limit of a run manifest"), path + ": ");
  const auto bad = [&](const std::string& what) {
    return InputError(path + ": " + what + "; expected a " + kRunManifestFormat + " version " +
                      std::to_string(kRunManifestVersion) + " file (written by the run that filled the folder)");
  };
  if (!j.is_object() || j.value("format", "") != kRunManifestFormat ||
      !j.contains("format_version") || j["format_version"] != kRunManifestVersion)
    throw bad("not a run manifest of this version");
  if (!j.contains("run_id") || !j["run_id"].is_string() || !j.contains("files") || !j["files"].is_array())
    throw bad("no run_id or files");
  RunManifest m;
  m.run_id = j["run_id"].get<std::string>();
  m.program = j.value("program", "");
  for (const nlohmann::json& f : j["files"]) {
    if (!f.is_object() || !f.contains("name") || !f["name"].is_string() || !f.contains("bytes") ||
        !f["bytes"].is_number_unsigned() || !f.contains("crc32") || !f["crc32"].is_string())
      throw bad("a file entry without name, bytes and crc32");
    m.files.push_back({f["name"].get<std::string>(), f["bytes"].get<std::uint64_t>(), f["crc32"].get<std::string>()});
  }
  return m;
}

std::string RunFolderDisagreement(const std::string& folder, const std::string& run_id) {
  std::optional<RunManifest> m;
  try {
    m = ReadRunManifest(folder);
  } catch (const InputError& e) {
    return e.what();
  }
  if (!m) return std::string("no ") + kRunManifestName + " (the run did not finish committing the folder)";
  if (!run_id.empty() && m->run_id != run_id)
    return std::string(kRunManifestName) + " is of run " + m->run_id + ", expected " + run_id;
  for (const RunManifest::File& f : m->files) {
    const std::string path = (fs::path(folder) / f.name).string();
    std::error_code ec;
    const std::uint64_t bytes = fs::file_size(path, ec);
    if (ec) return f.name + ": missing (listed in " + kRunManifestName + ")";
    if (bytes != f.bytes)
      return f.name + ": " + std::to_string(bytes) + " bytes, " + kRunManifestName + " says " + std::to_string(f.bytes);
    try {
      if (FileCrc32Hex(path, folder) != f.crc32) return f.name + ": its CRC-32 differs from " + kRunManifestName + "'s";
    } catch (const InputError& e) {
      return e.what();
    }
  }
  return "";
}

}  // namespace filmcolor
