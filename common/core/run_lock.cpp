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

std::map<std::string, std::string> ParseLockFields(const std::string& text) {
  std::map<std::string, std::string> fields;
  std::istringstream in(text);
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

std::string ReadWholeText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

bool RemoveStaleLock(const std::string& path, const std::string& stale_text, const std::string& option) {
  // Take whatever now holds the name, under a temporary name of this
  // process (removed when `taken` goes out of scope, or by a later run if
  // this one is killed), and look at what was taken.
  AtomicOutput taken(path, option);
  if (::rename(path.c_str(), taken.temp_path().c_str()) != 0) return errno == ENOENT;  // gone already
  if (ReadWholeText(taken.temp_path()) == stale_text) return true;  // the stale lock: removed
  // A run that replaced the stale lock since it was read: its lock goes back
  // (if a third run took the name meanwhile, the link fails and that lock is
  // lost: the header says so).
  (void)::link(taken.temp_path().c_str(), path.c_str());
  return false;
}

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
    const std::string holder_text = ReadWholeText(path_);
    std::map<std::string, std::string> holder = ParseLockFields(holder_text);
    if (attempt == 0 && IsStale(holder)) {
      // A killed run's: removed only while it is still that lock (two runs
      // that found it stale at once would otherwise each remove the other's
      // new lock in turn and both go on).
      if (RemoveStaleLock(path_, holder_text, option)) continue;
      holder = ParseLockFields(ReadWholeText(path_));  // the run that replaced it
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
