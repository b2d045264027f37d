#include "common/core/atomic_file.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <filesystem>
#include <map>
#include <set>
#include <system_error>
#include <utility>

#include "common/core/errors.h"
#include "common/core/kill_point.h"

namespace filmcolor {
namespace {

// Distinguishes several outputs of one process that target the same name.
std::atomic<unsigned long> g_temp_counter{0};

// The temporary files that exist now, for the signal handler: fixed slots
// (no allocation in the handler), each free (0), being filled (1) or live (2).
constexpr std::size_t kSlots = 64, kPathBytes = 4096;
struct TempSlot {
  std::atomic<int> state{0};
  char path[kPathBytes];
};
std::array<TempSlot, kSlots> g_slots;
constexpr int kCleanedSignals[] = {SIGINT, SIGTERM, SIGHUP};
struct sigaction g_previous[3];

// SIGINT, SIGTERM, SIGHUP: unlink every live temporary (unlink is
// async-signal-safe), restore the previous disposition and re-raise, so the
// process ends as the signal asks and leaves nothing half-written behind.
extern "C" void RemoveTemporariesAndReraise(int sig) {
  for (TempSlot& slot : g_slots)
    if (slot.state.load() == 2) ::unlink(slot.path);
  for (std::size_t i = 0; i < 3; ++i)
    if (kCleanedSignals[i] == sig) ::sigaction(sig, &g_previous[i], nullptr);
  ::raise(sig);
}

void InstallCleanupHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    for (std::size_t i = 0; i < 3; ++i) {
      struct sigaction current;
      if (::sigaction(kCleanedSignals[i], nullptr, &current) != 0) continue;
      if (current.sa_handler == SIG_IGN) continue;  // e.g. nohup: keep ignoring
      struct sigaction action {};
      action.sa_handler = RemoveTemporariesAndReraise;
      sigemptyset(&action.sa_mask);
      ::sigaction(kCleanedSignals[i], &action, &g_previous[i]);
    }
  });
}

// A slot for `path`, or -1 when all are taken or the path is too long (the
// file is then only removed by the destructor, as before).
int Register(const std::string& path) {
  if (path.size() >= kPathBytes) return -1;
  InstallCleanupHandlers();
  for (std::size_t i = 0; i < kSlots; ++i) {
    int expected = 0;
    if (g_slots[i].state.compare_exchange_strong(expected, 1)) {
      std::memcpy(g_slots[i].path, path.c_str(), path.size() + 1);
      g_slots[i].state.store(2);
      return static_cast<int>(i);
    }
  }
  return -1;
}

void Unregister(int slot) {
  if (slot >= 0) g_slots[static_cast<std::size_t>(slot)].state.store(0);
}

// The names StagedOutputs handed out (while their set lives), and the final
// path of each.
std::mutex g_staged_mutex;
std::map<std::string, std::string> g_staged_names;

bool IsStagedName(const std::string& path) {
  const std::lock_guard<std::mutex> lock(g_staged_mutex);
  return g_staged_names.count(path) > 0;
}
void AddStagedName(const std::string& path, const std::string& final_path) {
  const std::lock_guard<std::mutex> lock(g_staged_mutex);
  g_staged_names[path] = final_path;
}
void RemoveStagedName(const std::string& path) {
  const std::lock_guard<std::mutex> lock(g_staged_mutex);
  g_staged_names.erase(path);
}

// The process id of a temporary name "<final>.tmp.<pid>.<n>" (as
// AtomicOutput picks them), or 0 for any other name.
long TemporaryOwner(const std::string& name) {
  const auto digits = [](const std::string& text) {
    return !text.empty() && text.size() <= 18 &&
           std::all_of(text.begin(), text.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
  };
  const std::size_t last = name.rfind('.');
  if (last == std::string::npos || last == 0 || !digits(name.substr(last + 1))) return 0;
  const std::size_t pid_dot = name.rfind('.', last - 1);
  if (pid_dot == std::string::npos || !digits(name.substr(pid_dot + 1, last - pid_dot - 1))) return 0;
  const std::string marker = ".tmp";
  if (pid_dot <= marker.size() || name.compare(pid_dot - marker.size(), marker.size(), marker) != 0) return 0;
  return std::stol(name.substr(pid_dot + 1, last - pid_dot - 1));
}

// A killed run (SIGKILL, a power cut) leaves its temporaries behind; the
// first output of this process into `folder` removes those whose process
// no longer exists.  A live process's (kill(pid, 0) other than ESRCH, e.g.
// another user's) and every other file are left alone.
void RemoveDeadTemporaries(const std::filesystem::path& folder) {
  namespace fs = std::filesystem;
  static std::mutex mutex;
  static std::set<std::string> swept;
  std::error_code ec;
  const fs::path key = fs::weakly_canonical(folder, ec);
  {
    const std::lock_guard<std::mutex> lock(mutex);
    if (!swept.insert(ec ? folder.string() : key.string()).second) return;
  }
  const long self = static_cast<long>(::getpid());
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const long pid = TemporaryOwner(it->path().filename().string());
    if (pid <= 0 || pid == self || !it->is_regular_file(ec)) continue;
    if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
      std::error_code ignored;  // best effort: another run may remove it first
      fs::remove(it->path(), ignored);
    }
  }
}

std::atomic<std::uint64_t> g_file_syncs{0}, g_folder_syncs{0};

// fsync of an existing file through a read-only descriptor (enough on Linux
// and the BSDs); the errno text on failure.
std::string SyncPath(const std::string& path, int flags) {
  const int fd = ::open(path.c_str(), flags | O_CLOEXEC);
  if (fd < 0) return std::strerror(errno);
  int error = 0;
  while (::fsync(fd) != 0) {
    if (errno == EINTR) continue;
    error = errno;
    break;
  }
  ::close(fd);
  return error == 0 || error == EINVAL || error == EROFS ? std::string() : std::strerror(error);
}

std::string FolderOf(const std::string& path) {
  const std::string folder = std::filesystem::path(path).parent_path().string();
  return folder.empty() ? "." : folder;
}

}  // namespace

namespace atomic_file_stats {
std::uint64_t FileSyncs() { return g_file_syncs.load(); }
std::uint64_t FolderSyncs() { return g_folder_syncs.load(); }
}  // namespace atomic_file_stats

void SyncFolder(const std::string& folder) {
  ++g_folder_syncs;
  (void)SyncPath(folder.empty() ? "." : folder, O_RDONLY | O_DIRECTORY);  // some file systems refuse: best effort
}

RemovedOnSignal::RemovedOnSignal(const std::string& path) : slot_(Register(path)) {}
RemovedOnSignal::~RemovedOnSignal() { Unregister(slot_); }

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

  if (IsStagedName(final_path_)) {
    temp_path_ = final_path_;
    in_place_ = true;
    return;
  }
  RemoveDeadTemporaries(folder);
  // Pick the temporary name "<final>.tmp.<pid>.<n>" in the same folder, so the
  // final rename never crosses file systems.
  temp_path_ = final_path_ + ".tmp." + std::to_string(static_cast<long>(::getpid())) + "." +
               std::to_string(g_temp_counter.fetch_add(1));
  signal_slot_ = Register(temp_path_);
}

AtomicOutput::~AtomicOutput() {
  Unregister(signal_slot_);
  if (committed_) return;
  // Best effort: the temporary file may never have been created.
  std::error_code ec;
  std::filesystem::remove(temp_path_, ec);
}

void AtomicOutput::Commit() {
  FILMCOLOR_CHECK(!committed_);
  if (in_place_) {  // the staged name it was written to is moved into place with the others
    committed_ = true;
    return;
  }
  SyncTemporary();
  RenameIntoPlace();
  SyncFolder(FolderOf(final_path_));
}

void AtomicOutput::SyncTemporary() {
  if (in_place_) return;
  std::error_code ec;
  if (!std::filesystem::exists(temp_path_, ec)) return;  // the rename says so
  ++g_file_syncs;
  const std::string error = SyncPath(temp_path_, O_RDONLY);
  if (!error.empty())
    throw InputError(option_ + " " + final_path_ + ": cannot flush the temporary file '" + temp_path_ +
                     "' to disk (" + error + ")");
}

void AtomicOutput::RenameIntoPlace() {
  FILMCOLOR_CHECK(!committed_);
  if (in_place_) {
    committed_ = true;
    return;
  }
  std::error_code ec;
  std::filesystem::rename(temp_path_, final_path_, ec);
  if (ec)
    throw InputError(option_ + " " + final_path_ + ": cannot move the finished temporary file '" +
                     temp_path_ + "' into place: " + ec.message());
  committed_ = true;
  Unregister(signal_slot_);
  signal_slot_ = -1;
}

std::string StagedOutputs::Stage(const std::string& final_path, const std::string& option) {
  outputs_.push_back(std::make_unique<AtomicOutput>(final_path, option));
  AddStagedName(outputs_.back()->temp_path(), final_path);
  return outputs_.back()->temp_path();
}

StagedOutputs::~StagedOutputs() {
  for (const auto& o : outputs_) RemoveStagedName(o->temp_path());
}

void StagedOutputs::CommitAll(const std::vector<std::string>& stale) {
  std::error_code ec;
  std::vector<AtomicOutput*> written;
  for (const auto& o : outputs_)
    if (std::filesystem::exists(o->temp_path(), ec)) written.push_back(o.get());
  for (AtomicOutput* o : written) o->SyncTemporary();  // every file's data on disk before any rename
  std::set<std::string> folders;
  for (const std::string& path : stale) {
    bool staged = false;
    for (const AtomicOutput* o : written) staged = staged || o->final_path() == path;
    if (!staged && std::filesystem::remove(path, ec)) folders.insert(FolderOf(path));  // best effort
  }
  for (AtomicOutput* o : written) {
    o->RenameIntoPlace();
    committed_.push_back(o->final_path());
    folders.insert(FolderOf(o->final_path()));
    KillPoint("commit_rename");
  }
  for (const std::string& folder : folders) SyncFolder(folder);
}

std::string OutputPathShown(const std::string& path) {
  const std::lock_guard<std::mutex> lock(g_staged_mutex);
  const auto it = g_staged_names.find(path);
  return it == g_staged_names.end() ? path : it->second;
}

void WriteFileBytes(const std::string& path, const void* bytes, std::size_t size, const std::string& where) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) throw InputError(where + ": cannot create '" + path + "' (" + std::strerror(errno) + ")");
  const auto* p = static_cast<const char*>(bytes);
  std::size_t left = size;
  int error = 0;
  while (left > 0 && error == 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error = n < 0 ? errno : EIO;
      break;
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0 && error == 0) error = errno;
  if (error != 0) throw InputError(where + ": writing '" + path + "' failed (" + std::strerror(error) + ")");
}

namespace {

// Creates and removes a probe file in `dir`: the one test that answers for
// every reason a folder may refuse writes (permissions, a read-only mount,
// ACLs, root on a read-only file system, where access() says yes).
void RequireWritableFolder(const std::string& dir, const std::string& option) {
  const std::string probe = (std::filesystem::path(dir) / ".write-probe.tmp.").string() +
                            std::to_string(static_cast<long>(::getpid())) + "." +
                            std::to_string(g_temp_counter.fetch_add(1));
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0)
    throw InputError(option + ": the folder '" + dir + "' is not writable (" + std::strerror(errno) +
                     "); expected a folder this run can write its outputs in");
  ::close(fd);
  ::unlink(probe.c_str());
}

}  // namespace

namespace test_hooks {
std::function<void(const std::string&)> before_output_folder_created;
}  // namespace test_hooks

OutputFolderGuard::OutputFolderGuard(std::string dir, const std::string& option) : dir_(std::move(dir)) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status status = fs::status(dir_, ec);
  if (fs::is_directory(status)) {
    RequireWritableFolder(dir_, option);
    return;
  }
  if (fs::exists(status)) throw InputError(option + ": '" + dir_ + "' is a file; expected a folder for the outputs");
  fs::path parent = fs::path(dir_).parent_path();
  if (parent.empty()) parent = ".";
  if (!fs::is_directory(parent, ec))
    throw InputError(option + ": the parent folder '" + parent.string() + "' of '" + dir_ + "' does not exist");
  if (test_hooks::before_output_folder_created) test_hooks::before_output_folder_created(dir_);
  // create_directory is false without an error when the folder exists
  // already: another run created it since the status above.
  const bool created = fs::create_directory(dir_, ec);
  if (ec || (!created && !fs::is_directory(dir_, ec)))
    throw InputError(option + ": cannot create the folder '" + dir_ + "'" + (ec ? ": " + ec.message() : ""));
  created_ = created;
  if (created_)
    SyncFolder(parent.string());
  else
    RequireWritableFolder(dir_, option);  // the other run's folder: checked as any existing one
}

OutputFolderGuard::~OutputFolderGuard() {
  std::error_code ec;
  if (created_ && !kept_) std::filesystem::remove(dir_, ec);
}

}  // namespace filmcolor
