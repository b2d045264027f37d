// Small helpers shared by the command lines.
#pragma once

#include <map>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "common/core/errors.h"

namespace filmcolor {

// CLI11 reads a value that starts with '-' as an option name.  For each
// option in `signed_options`, "OPT -12:12:0.1" becomes "OPT=-12:12:0.1" when
// the next argument starts with '-' followed by a digit or '.'.
std::vector<std::string> JoinNegativeValues(const std::vector<std::string>& args,
                                            const std::vector<std::string>& signed_options);

// The arguments joined by single spaces (for the provenance attributes).
std::string JoinArgs(const std::vector<std::string>& args);

// Which flag of a command line sets which quantity that the libraries name in
// their QuantityErrors ("ambient index n0" → "--ambient-index").
using FlagsByQuantity = std::map<std::string, std::string>;

// Runs `call` and returns what it returns.  A QuantityError whose quantity
// is in `flags` leaves as the InputError "FLAG: detail" (what the user
// typed, then what was expected and found); any other error passes
// unchanged.
template <typename Call>
decltype(auto) WithFlagNames(const FlagsByQuantity& flags, Call&& call) {
  try {
    return std::forward<Call>(call)();
  } catch (const QuantityError& e) {
    const auto flag = flags.find(e.quantity());
    if (flag == flags.end()) throw;
    throw InputError(flag->second + ": " + e.detail());
  }
}

// --threads: 0 = all cores (OpenMP's default); a count above
// kMaxThreadsPerCore × the cores is clamped to that, with a one-line note on
// `note` (libgomp cannot start 10^5 threads: its stacks alone would not fit),
// and negative counts are refused.  Sets OpenMP's thread count.
inline constexpr int kMaxThreadsPerCore = 4;
void ApplyThreadCount(int requested, std::ostream& note, const std::string& program);

}  // namespace filmcolor
