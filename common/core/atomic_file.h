// Outputs are written under a temporary name in the destination folder and
// renamed into place, so an interrupted run never leaves a half-written file
// under the final name (so that a failed run never leaves a half-written file nor destroys an earlier good one).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace filmcolor {

// The path to name in messages for an output written to `path`: the final
// path when `path` is a staged name (StagedOutputs), else `path` itself.
std::string OutputPathShown(const std::string& path);

// Writes `bytes` to `path` (created or truncated) with POSIX calls, so that a
// failure says why: InputError "WHERE: cannot create 'PATH' (REASON)" or
// "WHERE: writing 'PATH' failed (No space left on device)".
void WriteFileBytes(const std::string& path, const void* bytes, std::size_t size, const std::string& where);

class AtomicOutput {
 public:
  // Checks that the destination folder exists and is writable (InputError
  // naming `option` and the folder otherwise) and picks a temporary path
  // "<final>.tmp.<pid>.<n>" beside it.  The first output of a process into
  // a folder also removes the temporaries there whose process no longer
  // exists (a killed run's); names of any other form are never touched.
  AtomicOutput(std::string final_path, std::string option);
  // Removes the temporary file unless Commit() succeeded.  Until then a
  // SIGINT, SIGTERM or SIGHUP also removes it (the process then ends as the
  // signal asks).
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  // A final path that is itself a StagedOutputs name (a run's folder stages
  // every output, then a writer makes its own AtomicOutput on the staged
  // name) is written in place: the staged name is already a temporary that
  // is removed on failure, and a second suffix would only lengthen it.
  const std::string& temp_path() const { return temp_path_; }
  const std::string& final_path() const { return final_path_; }
  // Renames the temporary file onto the final path (atomic on POSIX): the
  // temporary's data are flushed to disk first (fsync) and the folder's
  // entry after the rename, so that after a power cut the final name holds
  // either the earlier file or the whole new one, never an empty one.
  void Commit();
  // Commit() in two steps for a set of files: SyncTemporary() flushes the
  // data, RenameIntoPlace() renames without flushing the folder (the caller
  // flushes it once, SyncFolder).
  void SyncTemporary();
  void RenameIntoPlace();

 private:
  std::string final_path_, temp_path_, option_;
  bool committed_ = false;
  bool in_place_ = false;  // final_path_ is a staged temporary: written as it is
  int signal_slot_ = -1;  // this output's entry in the signal handler's list
};

// Several outputs that must appear together (one run's folder): each is
// written to a staged name beside its final one (removed on failure and on
// SIGINT/SIGTERM/SIGHUP, like AtomicOutput's temporaries), and CommitAll()
// moves them into place in the order they were staged, only after every
// write succeeded.  Until then no file under a final name changes.
class StagedOutputs {
 public:
  StagedOutputs() = default;
  ~StagedOutputs();
  StagedOutputs(const StagedOutputs&) = delete;
  StagedOutputs& operator=(const StagedOutputs&) = delete;
  // The path to write `final_path` to (checks its folder as AtomicOutput does).
  std::string Stage(const std::string& final_path, const std::string& option);
  // Removes the `stale` final paths this set does not write (an earlier
  // run's outputs, so that the folder holds one run), then renames every
  // staged file into place.  A staged name that was never written is an
  // output this run does not have: its earlier file is removed too.
  // The files are flushed to disk before the first rename and their
  // folders after the last (AtomicOutput::Commit); the test hook
  // KillPoint("commit_rename") is passed after each rename.
  void CommitAll(const std::vector<std::string>& stale = {});
  // The final paths CommitAll moved into place, in that order.
  const std::vector<std::string>& committed() const { return committed_; }

 private:
  std::vector<std::unique_ptr<AtomicOutput>> outputs_;
  std::vector<std::string> committed_;
};

// Flushes a folder's entries to disk (fsync on the folder; after renames
// into it).  Best effort: a file system that cannot sync folders is left as
// it is.
void SyncFolder(const std::string& folder);

// Test hook: how many fsync calls the outputs made (files and folders).
namespace atomic_file_stats {
std::uint64_t FileSyncs();
std::uint64_t FolderSyncs();
}  // namespace atomic_file_stats

// A file this process owns only while it runs (a run's lock file): removed
// when the guard goes, and by the SIGINT/SIGTERM/SIGHUP cleanup that removes
// the temporaries (a SIGKILL leaves it; see common/core/run_lock.h).
class RemovedOnSignal {
 public:
  explicit RemovedOnSignal(const std::string& path);
  ~RemovedOnSignal();
  RemovedOnSignal(const RemovedOnSignal&) = delete;
  RemovedOnSignal& operator=(const RemovedOnSignal&) = delete;

 private:
  int slot_ = -1;
};

// An output folder named on a command line (`option`, e.g. "--out"): an
// existing folder, or a new one in an existing parent, created by the
// constructor (InputError naming the option otherwise: a file of that name,
// a missing parent, no permission).  A folder that another process creates
// at the same moment is taken as existing (two runs racing to create one
// --out), and the folder must be writable: this is found before any work,
// not when the first output is written.  A folder it created is removed again
// when the guard goes without Keep() (a failed run's: it is empty, as every
// output is staged and only committed at the end).
// Test hook: called just before the guard creates a missing folder (a test
// creates it there, as a racing second run would).
namespace test_hooks {
extern std::function<void(const std::string&)> before_output_folder_created;
}

class OutputFolderGuard {
 public:
  OutputFolderGuard(std::string dir, const std::string& option);
  ~OutputFolderGuard();
  OutputFolderGuard(const OutputFolderGuard&) = delete;
  OutputFolderGuard& operator=(const OutputFolderGuard&) = delete;
  void Keep() { kept_ = true; }

 private:
  std::string dir_;
  bool created_ = false, kept_ = false;
};

}  // namespace filmcolor
