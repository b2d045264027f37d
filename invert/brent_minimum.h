// Brent's minimisation of a function of one variable on [a, b] without
// derivatives (R. P. Brent, "Algorithms for Minimization without
// Derivatives", Prentice-Hall 1973, ch. 5, procedure localmin): golden-section
// steps combined with parabolic interpolation through the three best points,
// so that a smooth minimum is reached in a few evaluations while the bracket
// still shrinks at least as a golden-section search's would.  Stops when the
// bracket around the best point is narrower than about 2·tolerance.
#pragma once

#include <cmath>
#include <limits>
#include <utility>

namespace filmcolor {

// Returns (x, f(x)) of the best point found; `evaluations`, if given, is
// increased by the number of calls of f.
template <typename F>
std::pair<double, double> BrentMinimum(F&& f, double a, double b, double tolerance, int* evaluations = nullptr) {
  const double golden = 0.5 * (3.0 - std::sqrt(5.0));
  const double sqrt_eps = std::sqrt(std::numeric_limits<double>::epsilon());
  double x = a + golden * (b - a), w = x, v = x;
  double fx = f(x), fw = fx, fv = fx;
  double d = 0, e = 0;
  int n = 1;
  for (;;) {
    const double m = 0.5 * (a + b);
    const double tol1 = sqrt_eps * std::abs(x) + tolerance / 3.0, tol2 = 2.0 * tol1;
    if (std::abs(x - m) <= tol2 - 0.5 * (b - a)) break;
    double p = 0, q = 0, r = 0;
    if (std::abs(e) > tol1) {  // a parabola through x, w, v
      r = (x - w) * (fx - fv);
      q = (x - v) * (fx - fw);
      p = (x - v) * q - (x - w) * r;
      q = 2.0 * (q - r);
      if (q > 0)
        p = -p;
      else
        q = -q;
      r = e;
      e = d;
    }
    if (std::abs(p) < std::abs(0.5 * q * r) && p > q * (a - x) && p < q * (b - x)) {
      d = p / q;  // parabolic step
      const double u = x + d;
      if (u - a < tol2 || b - u < tol2) d = x < m ? tol1 : -tol1;
    } else {
      e = (x < m ? b : a) - x;  // golden-section step into the larger part
      d = golden * e;
    }
    const double u = x + (std::abs(d) >= tol1 ? d : (d > 0 ? tol1 : -tol1));
    const double fu = f(u);
    ++n;
    if (fu <= fx) {
      (u < x ? b : a) = x;
      v = w;
      fv = fw;
      w = x;
      fw = fx;
      x = u;
      fx = fu;
    } else {
      (u < x ? a : b) = u;
      if (fu <= fw || w == x) {
        v = w;
        fv = fw;
        w = u;
        fw = fu;
      } else if (fu <= fv || v == x || v == w) {
        v = u;
        fv = fu;
      }
    }
  }
  if (evaluations) *evaluations += n;
  return {x, fx};
}

}  // namespace filmcolor
