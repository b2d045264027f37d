#include "common/table/axis_lookup.h"

#include <cmath>

#include "common/core/errors.h"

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

}  // namespace filmcolor
