// Golden-section search for the minimum of a unimodal function on [lo, hi]
// (Kiefer 1953): the bracket shrinks by 1/φ per evaluation; stops when it is
// narrower than `tolerance` and returns its midpoint (not evaluated).
// `evaluations`, if given, is increased by the number of calls of f.
#pragma once

#include <cmath>

namespace filmcolor {

template <typename F>
double GoldenSectionMinimum(F&& f, double lo, double hi, double tolerance, int* evaluations = nullptr) {
  const double invphi = (std::sqrt(5.0) - 1) / 2;
  double c = hi - invphi * (hi - lo), d = lo + invphi * (hi - lo);
  double fc = f(c), fd = f(d);
  int n = 2;
  while (hi - lo > tolerance) {
    if (fc < fd) {
      hi = d;
      d = c;
      fd = fc;
      c = hi - invphi * (hi - lo);
      fc = f(c);
    } else {
      lo = c;
      c = d;
      fc = fd;
      d = lo + invphi * (hi - lo);
      fd = f(d);
    }
    ++n;
  }
  if (evaluations) *evaluations += n;
  return 0.5 * (lo + hi);
}

}  // namespace filmcolor
