// Look-ups on a table axis (TableAxes: D0, θm or α values, strictly
// ascending, common/table/table.h).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace filmcolor {

// Index of the axis value nearest to `value` (|axis[i] − value| smallest;
// a tie goes to the lower index, as does NaN: 0).  The axis must not be
// empty.  Worked value: axis {0, 10, 20}, value 14.9 → 1; value 15 → 1.
std::size_t NearestIndex(const std::vector<double>& axis, double value);

// What keeps `axis` from being a table axis (non-empty, finite, strictly
// ascending), as the end of a sentence about it: "has no values", "has a
// non-finite value at index 3", "is not strictly ascending at index 4 (1.5
// then 1.5)"; empty when it is one.  The generator and the charts word their
// refusals with it.
std::string AxisDefect(const std::vector<double>& axis);

}  // namespace filmcolor
