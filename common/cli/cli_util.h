// Small helpers shared by the command lines.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace filmcolor {

// CLI11 reads a value that starts with '-' as an option name.  For each
// option in `signed_options`, "OPT -12:12:0.1" becomes "OPT=-12:12:0.1" when
// the next argument starts with '-' followed by a digit or '.'.
std::vector<std::string> JoinNegativeValues(const std::vector<std::string>& args,
                                            const std::vector<std::string>& signed_options);

// The arguments joined by single spaces (for the provenance attributes).
std::string JoinArgs(const std::vector<std::string>& args);

}  // namespace filmcolor
