// One run at a time in an output folder.  A run holds FOLDER/run.lock while
// it writes there; a second run into the same folder is refused while the
// holder lives.  The lock file holds the holder's process id, host name, run
// id and start time (one "key value" per line), so that a refusal can say who
// holds the folder and a lock left by a killed run (SIGKILL, a power cut) can
// be told from a live one: on the same host, a lock whose process no longer
// exists is stale and is replaced.  SIGINT, SIGTERM and SIGHUP remove it as
// they remove temporaries (common/core/atomic_file.h).
//
// The lock is created with link(2) from a complete temporary file, which is
// atomic on local file systems and on NFS, so a lock file is never seen
// half-written.  It is advisory: a program that ignores it is not stopped,
// and a lock held from another host (a shared or cluster file system) is
// never taken as stale, since this host cannot see whether its process
// lives; remove it by hand once that run is known to be gone.  A stale lock
// is removed by renaming it away and comparing what was taken with what was
// read (RemoveStaleLock), so that two runs that find one stale lock at the
// same instant do not each remove the other's new lock: one takes the
// folder, the other is refused.  Three runs at the same instant can still
// lose the put-back of a displaced lock (RemoveStaleLock).
#pragma once

#include <memory>
#include <string>

namespace filmcolor {

inline constexpr char kRunLockName[] = "run.lock";

// Removes the lock at `path` if it is still the stale one whose whole text
// was `stale_text`: renames it to a temporary of this process, compares,
// and puts back a lock that another run wrote in between (a link; if a
// third run took the name meanwhile, the displaced lock is lost).  True
// when the stale lock is gone (also when another run removed it first).
// (Exposed for tests.)
bool RemoveStaleLock(const std::string& path, const std::string& stale_text, const std::string& option);

class RunLock {
 public:
  // Takes `folder`/run.lock (the folder must exist) for the run `run_id`.
  // InputError naming `option` when a live run holds it ("--out DIR: a run
  // is writing there (process 123 on host h, run id ..., since ...); wait
  // for it to end or choose another folder"), or when the folder is not
  // writable.
  RunLock(const std::string& folder, const std::string& option, const std::string& run_id);
  ~RunLock();  // removes the lock file
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  struct Cleanup;
  std::unique_ptr<Cleanup> cleanup_;
};

}  // namespace filmcolor
