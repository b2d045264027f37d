// CLI11 validators the command lines share.  CLI11's own Range lets NaN
// through (every comparison with NaN is false), so numeric options use these.
#pragma once

#include <CLI/CLI.hpp>

#include <cmath>
#include <string>

#include "common/core/text.h"

namespace filmcolor {

// A finite number within [lo, hi].
inline CLI::Validator FiniteIn(double lo, double hi) {
  const std::string range = FormatNumber(lo) + " .. " + FormatNumber(hi);
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        const std::optional<double> v = ParseWholeNumber(text);
        if (!v || !std::isfinite(*v) || *v < lo || *v > hi)
          return "expected a finite number within " + range + ", got '" + text + "'";
        return {};
      },
      "FINITE in [" + range + "]");
}

// A whole number within [lo, hi] (for unsigned options, which CLI11 would
// otherwise wrap from "-1" to 2^64 - 1).
inline CLI::Validator CountIn(long long lo, long long hi) {
  const std::string range = std::to_string(lo) + " .. " + std::to_string(hi);
  return CLI::Validator(
      [lo, hi, range](std::string& text) -> std::string {
        const std::optional<double> v = ParseWholeNumber(text);
        if (!v || *v != std::floor(*v) || *v < static_cast<double>(lo) || *v > static_cast<double>(hi))
          return "expected a whole number within " + range + ", got '" + text + "'";
        return {};
      },
      "INT in [" + range + "]");
}

}  // namespace filmcolor
