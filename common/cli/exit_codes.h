// The exit codes of lutgen, invert and invert calibrate, one table for all
// three (docs/file-formats.md, "Exit codes").  --help and --version exit 0.
#pragma once

namespace filmcolor {

inline constexpr int kExitOk = 0;
// Bad input of any kind: a command line the parser refuses (an unknown
// option, a missing required option or subcommand, a value out of range), a
// value the program refuses, an unreadable or malformed input file, an
// output that would overwrite an input; and an output that cannot be written
// (a full disk, a read-only folder, a file-size limit).  Nothing new is
// written under a final name; earlier outputs are kept.
inline constexpr int kExitBadInput = 1;
// An internal error (a bug): the message starts "internal error".
inline constexpr int kExitInternalError = 3;
// invert, a batch: some frames failed (each one's error in the batch
// summary), the others' outputs are written.
inline constexpr int kExitFramesFailed = 4;

// The help footer line that lists the codes (`batch`: with code 4).
inline const char* ExitCodesHelp(bool batch) {
  return batch ? "Exit codes: 0 done, 1 bad input or an output that cannot be written (nothing written), 3 internal "
                 "error, 4 some frames of a batch failed (the others written); 128+N: ended by signal N"
               : "Exit codes: 0 done, 1 bad input or an output that cannot be written (nothing written), 3 internal "
                 "error; 128+N: ended by signal N";
}

}  // namespace filmcolor
