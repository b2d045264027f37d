#include "common/core/run_lock.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/text.h"

namespace filmcolor {
namespace {

std::string HostName() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return "unknown";
  return name;
}

std::map<std::string, std::string> ReadLockFields(const std::string& path) {
  std::map<std::string, std::string> fields;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line) && fields.size() < 16;) {
    const std::size_t space = line.find(' ');
    if (space != std::string::npos) fields[line.substr(0, space)] = PrintableText(line.substr(space + 1, 200));
  }
  return fields;
}

// Whether the lock's holder is known to be gone: same host, and no process
// of that id exists (kill(pid, 0) fails with ESRCH).
bool IsStale(const std::map<std::string, std::string>& fields) {
  const auto pid = fields.find("pid"), host = fields.find("host");
  if (pid == fields.end() || host == fields.end() || host->second != HostName()) return false;
  char* end = nullptr;
  const long id = std::strtol(pid->second.c_str(), &end, 10);
  if (end == pid->second.c_str() || *end != '\0' || id <= 0) return false;
  return ::kill(static_cast<pid_t>(id), 0) != 0 && errno == ESRCH;
}

}  // namespace

struct RunLock::Cleanup {
  explicit Cleanup(const std::string& path) : on_signal(path) {}
  RemovedOnSignal on_signal;
};

RunLock::RunLock(const std::string& folder, const std::string& option, const std::string& run_id)
    : path_((std::filesystem::path(folder) / kRunLockName).string()) {
  std::ostringstream text;
  text << "pid " << static_cast<long>(::getpid()) << "\nhost " << HostName() << "\nrun_id " << run_id << "\nsince "
       << static_cast<long long>(std::time(nullptr)) << "\n";
  const std::string content = text.str();
  for (int attempt = 0; attempt < 2; ++attempt) {
    // A complete temporary, linked to the lock's name: the lock is never
    // seen empty or half-written.
    AtomicOutput temp(path_, option);
    WriteFileBytes(temp.temp_path(), content.data(), content.size(), option + " " + folder);
    if (::link(temp.temp_path().c_str(), path_.c_str()) == 0) {
      cleanup_ = std::make_unique<Cleanup>(path_);
      SyncFolder(folder);
      return;
    }
    const int error = errno;
    if (error != EEXIST)
      throw InputError(option + " " + folder + ": cannot create the lock file '" + path_ + "' (" +
                       std::strerror(error) + ")");
    const std::map<std::string, std::string> holder = ReadLockFields(path_);
    if (attempt == 0 && IsStale(holder)) {
      ::unlink(path_.c_str());  // a killed run's
      continue;
    }
    const auto field = [&](const char* key) {
      const auto it = holder.find(key);
      return it == holder.end() ? std::string("?") : it->second;
    };
    throw InputError(option + " " + folder + ": a run is writing there (process " + field("pid") + " on host " +
                     field("host") + ", run id " + field("run_id") + "; lock file '" + path_ +
                     "'); wait for it to end or choose another folder (remove the lock file only when that run is "
                     "known to be gone)");
  }
  throw InputError(option + " " + folder + ": cannot take the lock file '" + path_ + "'");
}

RunLock::~RunLock() {
  cleanup_.reset();
  ::unlink(path_.c_str());
}

}  // namespace filmcolor
