// A run's identity: every file one run writes into its output folder records
// the same run id, so that a reader can tell a folder written by one run from
// one that mixes the files of two (a run killed between its renames, two runs
// committing into one folder at once).
#pragma once

#include <string>

namespace filmcolor {

// "YYYYMMDDTHHMMSSZ-" (UTC, when the run started) followed by 32 hexadecimal
// digits of a 128-bit random number (std::random_device, the kernel's
// generator on Linux), e.g. "20261225T064500Z-3f9c...".  Two runs get the same
// id with probability about 2^-128 even in the same second.
std::string NewRunId();

}  // namespace filmcolor
