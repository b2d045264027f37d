// A test hook that kills the process at a named point of its work, so that
// tests can check what a folder holds after a kill at exactly that moment
// (a SIGKILL leaves whatever was on disk; a SIGTERM or SIGINT runs the
// programs' signal cleanup first).  Without the environment variable it does
// nothing (one getenv at the first call).
//
//   FILMCOLOR_TEST_KILL_AT=POINT:N[:SIGNAL]
//
// makes the N-th pass (1-based, counted over the whole process) through
// KillPoint("POINT") raise SIGNAL (KILL, the default, TERM, INT or HUP) on
// the process itself.  The points (docs/validation.md, "Kills"):
//   before_commit      invert: every output of the run written under its
//                      temporary name, nothing of the folder changed yet
//   batch_frame_done   after a batch frame's outputs and the batch summary
//                      describing it were committed
//   commit_rename      after each rename of a staged output into place (before
//                      the folder's manifest is written)
//   before_manifest    after every rename of a run's folder, before run.json
#pragma once

namespace filmcolor {

void KillPoint(const char* point);

}  // namespace filmcolor
