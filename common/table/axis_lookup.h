// Look-ups on a table axis (TableAxes: D0, θm or α values, strictly
// ascending, common/table/table.h).
#pragma once

#include <cstddef>
#include <vector>

namespace filmcolor {

// Index of the axis value nearest to `value` (|axis[i] − value| smallest;
// a tie goes to the lower index, as does NaN: 0).  The axis must not be
// empty.  Worked value: axis {0, 10, 20}, value 14.9 → 1; value 15 → 1.
std::size_t NearestIndex(const std::vector<double>& axis, double value);

}  // namespace filmcolor
