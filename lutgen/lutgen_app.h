// The `lutgen` command line, as a library function so tests can run it
// in-process with temporary files (so that tests run the whole program).
//
//   lutgen table --out FILE.h5 [--d0 SPEC | --voltage V --nm-per-volt R ...]
//                [--theta SPEC] [--roughness SPEC] [--film SPEC] ...
//   lutgen chart --table FILE.h5 --out FILE.png [--roughness A]
//   lutgen chart --principle --out FILE.png [--thickness SPEC] [--angle SPEC] ...
//   lutgen scene --out DIR [--width W --height H --d0 NM --roughness A --gain G
//                --noise DN --bits 8|16 --model vgroove|grain --grain-size PX --seed S] [--camera P.json] ...
//   lutgen scene --chart --out DIR [--camera P.json --gain G --noise DN --bits 8|16 --chart-patch PX]
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace filmcolor {

// Runs lutgen with argv-style arguments (args[0] is the program name).
// Returns the process exit code; errors go to `err` as one line each, data
// (the run summary) to `out`.
int RunLutgen(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace filmcolor
