// Orders for sorting floating-point values that may be NaN.  `a < b` is not a
// strict weak order once a NaN is among the values (NaN is neither less nor
// greater than anything), and std::sort, nth_element, partial_sort and the
// heaps may then run past their range.  NanLastLess puts every NaN after
// every number, NaNs tied with each other.
#pragma once

#include <cmath>
#include <type_traits>
#include <utility>

namespace filmcolor {

template <typename T>
bool NanLastLess(const T& a, const T& b) {
  if constexpr (std::is_floating_point_v<T>) {
    if (std::isnan(b)) return !std::isnan(a);
  }
  return a < b;  // false when a is NaN
}

// Pairs by their first member, then their second (as std::pair's operator<).
template <typename A, typename B>
bool NanLastLess(const std::pair<A, B>& x, const std::pair<A, B>& y) {
  if (NanLastLess(x.first, y.first)) return true;
  if (NanLastLess(y.first, x.first)) return false;
  return NanLastLess(x.second, y.second);
}

// As a function object, for the standard algorithms: std::sort(v.begin(), v.end(), NanLast{}).
struct NanLast {
  template <typename T>
  bool operator()(const T& a, const T& b) const {
    return NanLastLess(a, b);
  }
};

}  // namespace filmcolor
