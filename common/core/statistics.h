// Order statistics shared by every layer (the quick-looks' colour ranges,
// the truth comparison's 95th percentiles).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace filmcolor {

// The p-quantile (p in [0, 1]) of `v`, linear between the order statistics
// at p·(n − 1) (Hyndman & Fan 1996, definition 7; numpy's default), so that
// p = 0 and 1 are the minimum and the maximum.  Reorders `v`; NaN when empty.
template <class T>
double Percentile(std::vector<T>& v, double p) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double f = std::clamp(p, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(f));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(lo), v.end());
  const double a = static_cast<double>(v[lo]);
  if (lo + 1 >= v.size()) return a;
  const double b = static_cast<double>(*std::min_element(v.begin() + static_cast<std::ptrdiff_t>(lo + 1), v.end()));
  return a + (f - static_cast<double>(lo)) * (b - a);
}

}  // namespace filmcolor
