// A run's folder as one unit: run ids, the folder lock, the manifest
// (run.json), the fsyncs around the renames, the free-space check, and the
// output folder guard (a racing creation, a read-only folder).
//
// Checked against: the formats as documented (docs/file-formats.md
// "run.json", "run.lock"), counts of the system calls the code makes (the
// fsync test hooks), a live and a dead process (this one, a reaped child),
// real read-only folders (a read-only tmpfs mount as root, a 0555 folder
// otherwise).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <regex>
#include <set>
#include <string>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/free_space.h"
#include "common/core/run_id.h"
#include "common/core/run_lock.h"
#include "common/io/run_manifest.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;
using filmcolor_test::TempDir;

std::string InputErrorMessage(const std::function<void()>& action) {
  try {
    action();
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << "message is not one line: " << message;
    return message;
  }
  ADD_FAILURE() << "expected an InputError";
  return "";
}

void ExpectContains(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts)
    EXPECT_NE(message.find(part), std::string::npos) << "message: " << message << "\nmissing: " << part;
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

std::string HostName() {
  char name[256] = {};
  ::gethostname(name, sizeof name - 1);
  return name;
}

long DeadPid() {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);
  return static_cast<long>(child);
}

TEST(RunId, IsTheStartTimeAnd128RandomBits) {
  const std::string a = NewRunId(), b = NewRunId();
  const std::regex form("[0-9]{8}T[0-9]{6}Z-[0-9a-f]{32}");
  EXPECT_TRUE(std::regex_match(a, form)) << a;
  EXPECT_TRUE(std::regex_match(b, form)) << b;
  EXPECT_NE(a.substr(17), b.substr(17));  // the random parts of two ids of one second
}

TEST(RunLock, ASecondRunIsRefusedWhileTheFirstHoldsTheFolder) {
  TempDir dir;
  {
    const RunLock first(dir.str(), "--out", "run-A");
    ASSERT_TRUE(fs::exists(dir / kRunLockName));
    std::ifstream in(dir / kRunLockName);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ExpectContains(text, {"pid " + std::to_string(::getpid()) + "\n", "host " + HostName() + "\n", "run_id run-A\n"});
    ExpectContains(InputErrorMessage([&] { RunLock second(dir.str(), "--out", "run-B"); }),
                   {"--out " + dir.str(), "a run is writing there", "process " + std::to_string(::getpid()),
                    "host " + HostName(), "run id run-A", "choose another folder"});
  }
  EXPECT_FALSE(fs::exists(dir / kRunLockName));  // released with the run
  const RunLock again(dir.str(), "--out", "run-C");
  EXPECT_TRUE(fs::exists(dir / kRunLockName));
}

TEST(RunLock, AKilledRunsLockIsReplacedAnotherHostsIsNot) {
  TempDir dir;
  WriteText(dir / kRunLockName, "pid " + std::to_string(DeadPid()) + "\nhost " + HostName() + "\nrun_id dead\n");
  { const RunLock lock(dir.str(), "--out", "run-new"); }  // the dead process's lock is stale
  // The same dead pid on another host: this host cannot tell, so the lock stands.
  WriteText(dir / kRunLockName, "pid " + std::to_string(DeadPid()) + "\nhost not-" + HostName() + "\nrun_id far\n");
  ExpectContains(InputErrorMessage([&] { RunLock lock(dir.str(), "--out", "run-new"); }),
                 {"a run is writing there", "host not-" + HostName(), "run id far"});
  // A lock without a process id is never taken as stale either.
  WriteText(dir / kRunLockName, "garbage");
  ExpectContains(InputErrorMessage([&] { RunLock lock(dir.str(), "--out", "run-new"); }), {"process ?"});
}

TEST(RunLock, AStaleLockIsRemovedOnlyWhileItIsStillTheOneRead) {
  // Two runs find one stale lock: the first removes it and takes the folder
  // with its own lock; the second, which read the stale text before, must
  // not remove that new lock (the former unlink did, and both ran on).
  TempDir dir;
  const fs::path lock = dir / kRunLockName;
  const std::string stale = "pid " + std::to_string(DeadPid()) + "\nhost " + HostName() + "\nrun_id dead\n";
  WriteText(lock, stale);
  EXPECT_TRUE(RemoveStaleLock(lock.string(), stale, "--out"));
  EXPECT_FALSE(fs::exists(lock));
  // Gone already (another run removed it first): nothing to do, true.
  EXPECT_TRUE(RemoveStaleLock(lock.string(), stale, "--out"));
  {
    const RunLock first(dir.str(), "--out", "run-first");
    std::ifstream in(lock);
    const std::string live((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    // The second run's late removal of the stale lock it read: refused, and
    // the first run's lock is back under its name, whole.
    EXPECT_FALSE(RemoveStaleLock(lock.string(), stale, "--out"));
    std::ifstream again(lock);
    EXPECT_EQ(std::string((std::istreambuf_iterator<char>(again)), std::istreambuf_iterator<char>()), live);
    ExpectContains(InputErrorMessage([&] { RunLock second(dir.str(), "--out", "run-second"); }),
                   {"a run is writing there", "run id run-first"});
    // No temporary of the take is left beside it.
    std::size_t files = 0;
    for (const auto& e : fs::directory_iterator(dir.str())) files += e.is_regular_file();
    EXPECT_EQ(files, 1u);
  }
}

TEST(RunLock, InterruptingSignalsRemoveTheLock) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  TempDir dir;
  for (int sig : {SIGINT, SIGTERM}) {
    EXPECT_EXIT(
        {
          const RunLock lock(dir.str(), "--out", "run-signal");
          ::raise(sig);
        },
        ::testing::KilledBySignal(sig), "");
    EXPECT_FALSE(fs::exists(dir / kRunLockName)) << sig;
  }
}

TEST(RunManifest, ListsEveryFileAndFindsAnyThatDisagrees) {
  TempDir dir;
  WriteText(dir / "a.txt", "alpha");
  WriteText(dir / "b.bin", std::string("\0\1\2", 3));
  WriteRunManifest(dir.str(), "run-1", "test", {dir / "a.txt", dir / "b.bin"});
  const std::optional<RunManifest> m = ReadRunManifest(dir.str());
  ASSERT_TRUE(m);
  EXPECT_EQ(m->run_id, "run-1");
  ASSERT_EQ(m->files.size(), 2u);
  EXPECT_EQ(m->files[0].name, "a.txt");
  EXPECT_EQ(m->files[0].bytes, 5u);
  EXPECT_EQ(m->files[0].crc32, "d0e0396a");  // Python zlib.crc32(b"alpha") (CRC-32/ISO-HDLC)
  EXPECT_EQ(RunFolderDisagreement(dir.str()), "");
  EXPECT_EQ(RunFolderDisagreement(dir.str(), "run-1"), "");
  ExpectContains(RunFolderDisagreement(dir.str(), "run-2"), {"of run run-1", "expected run-2"});
  WriteText(dir / "a.txt", "alphb");  // same size, other bytes
  ExpectContains(RunFolderDisagreement(dir.str()), {"a.txt", "CRC-32 differs"});
  WriteText(dir / "a.txt", "alphabet");
  ExpectContains(RunFolderDisagreement(dir.str()), {"a.txt: 8 bytes", "says 5"});
  fs::remove(dir / "b.bin");
  WriteText(dir / "a.txt", "alpha");
  ExpectContains(RunFolderDisagreement(dir.str()), {"b.bin: missing"});
  WithdrawRunManifest(dir.str());
  ExpectContains(RunFolderDisagreement(dir.str()), {"no run.json"});
  WriteText(dir / kRunManifestName, R"({"format": "other"})");
  ExpectContains(RunFolderDisagreement(dir.str()), {"run.json", "not a run manifest"});
}

TEST(StagedOutputs, FlushEveryFileBeforeTheRenamesAndTheFolderAfter) {
  TempDir dir;
  const std::uint64_t files0 = atomic_file_stats::FileSyncs(), folders0 = atomic_file_stats::FolderSyncs();
  {
    StagedOutputs staged;
    for (const char* name : {"one", "two", "three"}) WriteText(staged.Stage(dir / name, "--out"), name);
    staged.CommitAll();
    EXPECT_EQ(staged.committed(), (std::vector<std::string>{dir / "one", dir / "two", dir / "three"}));
  }
  EXPECT_EQ(atomic_file_stats::FileSyncs() - files0, 3u);
  EXPECT_EQ(atomic_file_stats::FolderSyncs() - folders0, 1u);  // one folder, flushed once after its renames
  // A single output: its file and its folder.
  {
    AtomicOutput out(dir / "single", "--out");
    WriteText(out.temp_path(), "x");
    out.Commit();
  }
  EXPECT_EQ(atomic_file_stats::FileSyncs() - files0, 4u);
  EXPECT_EQ(atomic_file_stats::FolderSyncs() - folders0, 2u);
}

TEST(FreeSpace, ALargeWriteIsRefusedNamingTheFolderAndTheBytes) {
  TempDir dir;
  EXPECT_NO_THROW(RequireFreeSpace(dir.str(), 1, "--out"));  // the real file system has a byte
  free_space_faults::SetAvailableBytes(1000);
  ExpectContains(InputErrorMessage([&] { RequireFreeSpace(dir.str(), 5000, "--out x"); }),
                 {"--out x", "'" + dir.str() + "'", "has 1000 bytes free", "needs about 5000 bytes"});
  EXPECT_NO_THROW(RequireFreeSpace(dir.str(), 1000, "--out x"));
  free_space_faults::SetAvailableBytes(std::nullopt);
}

TEST(OutputFolderGuard, AFolderAnotherRunCreatesMeanwhileIsTakenAsExisting) {
  TempDir dir;
  const std::string out = dir / "new";
  test_hooks::before_output_folder_created = [](const std::string& path) { fs::create_directory(path); };
  {
    OutputFolderGuard guard(out, "--out");  // without the fix: "cannot create the folder"
  }
  test_hooks::before_output_folder_created = nullptr;
  // It is the other run's folder: not removed by this guard, although not kept.
  EXPECT_TRUE(fs::is_directory(out));
}

// A folder no write may go to: a read-only tmpfs as root (root writes through
// permissions), a 0555 folder otherwise.  Unmounted/restored on destruction.
class ReadOnlyFolder {
 public:
  explicit ReadOnlyFolder(const std::string& path) : path_(path) {
    fs::create_directories(path_);
    if (::geteuid() == 0) {
      mounted_ = ::mount("tmpfs", path_.c_str(), "tmpfs", MS_RDONLY, "size=64k") == 0;
      usable_ = mounted_;
    } else {
      fs::permissions(path_, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                                 fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
      usable_ = true;
    }
  }
  ~ReadOnlyFolder() {
    if (mounted_) ::umount(path_.c_str());
    std::error_code ec;
    fs::permissions(path_, fs::perms::owner_all, ec);
  }
  bool usable() const { return usable_; }

 private:
  std::string path_;
  bool mounted_ = false, usable_ = false;
};

TEST(OutputFolderGuard, AReadOnlyFolderIsRefusedAtOnce) {
  TempDir dir;
  const ReadOnlyFolder ro(dir / "ro");
  if (!ro.usable()) GTEST_SKIP() << "root without the right to mount a read-only tmpfs: no read-only folder here";
  ExpectContains(InputErrorMessage([&] { OutputFolderGuard guard(dir / "ro", "--out"); }),
                 {"--out", "'" + dir / "ro" + "' is not writable", "expected a folder this run can write"});
}

}  // namespace
}  // namespace filmcolor
