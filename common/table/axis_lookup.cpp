#include "common/table/axis_lookup.h"

#include <cmath>

#include "common/core/errors.h"
#include "common/core/text.h"

namespace filmcolor {

std::size_t NearestIndex(const std::vector<double>& axis, double value) {
  FILMCOLOR_CHECK(!axis.empty());
  // A linear scan (axes hold at most a few thousand values): the first of
  // equally near values wins, whatever the spacing.
  std::size_t best = 0;
  for (std::size_t i = 1; i < axis.size(); ++i)
    if (std::abs(axis[i] - value) < std::abs(axis[best] - value)) best = i;
  return best;
}

std::string AxisDefect(const std::vector<double>& axis) {
  if (axis.empty()) return "has no values";
  for (std::size_t i = 0; i < axis.size(); ++i) {
    if (!std::isfinite(axis[i])) return "has a non-finite value at index " + std::to_string(i);
    if (i > 0 && !(axis[i] > axis[i - 1]))
      return "is not strictly ascending at index " + std::to_string(i) + " (" + FormatNumber(axis[i - 1]) +
             " then " + FormatNumber(axis[i]) + ")";
  }
  return {};
}

}  // namespace filmcolor
