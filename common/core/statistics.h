// Order statistics shared by every layer (the quick-looks' colour ranges,
// the truth comparison's 95th percentiles).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include "common/core/nan_order.h"

namespace filmcolor {

// The p-quantile (p in [0, 1]) of `v`, linear between the order statistics
// at p·(n − 1) (Hyndman & Fan 1996, definition 7; numpy's default), so that
// p = 0 and 1 are the minimum and the maximum.  Reorders `v`; NaN when empty.
template <class T>
double Percentile(std::vector<T>& v, double p) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const double f = std::clamp(p, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(f));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(lo), v.end(), NanLast{});
  const double a = static_cast<double>(v[lo]);
  if (lo + 1 >= v.size()) return a;
  const double b =
      static_cast<double>(*std::min_element(v.begin() + static_cast<std::ptrdiff_t>(lo + 1), v.end(), NanLast{}));
  return a + (f - static_cast<double>(lo)) * (b - a);
}

// The standard normal quantile Φ⁻¹(p), p in (0, 1): P. J. Acklam's rational
// approximation (relative error < 1.2e-9) polished by one Halley step on
// Φ(x) = erfc(−x/√2)/2, which brings it to double precision.  NaN outside (0, 1).
inline double NormalQuantile(double p) {
  if (!(p > 0 && p < 1)) return std::numeric_limits<double>::quiet_NaN();
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                                 1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                                 6.680131188771972e+01, -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                                 -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                                 3.754408661907416e+00};
  constexpr double p_low = 0.02425;
  double x;
  if (p < p_low) {
    const double q = std::sqrt(-2 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else if (p <= 1 - p_low) {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
  } else {
    const double q = std::sqrt(-2 * std::log1p(-p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  const double e = 0.5 * std::erfc(-x / std::sqrt(2.0)) - p;
  const double u = e * std::sqrt(2 * 3.14159265358979323846) * std::exp(x * x / 2);
  return x - u / (1 + x * u / 2);
}

// The upper tail Q(k/2, x/2) of the χ² distribution with k > 0 degrees of
// freedom at x ≥ 0: the regularised incomplete gamma function by its series
// below a + 1 and its continued fraction (modified Lentz) above (Numerical
// Recipes, 3rd ed., §6.2).  NaN for bad arguments.
inline double ChiSquareSurvival(double x, double k) {
  if (!(k > 0) || !(x >= 0) || !std::isfinite(k)) return std::numeric_limits<double>::quiet_NaN();
  if (std::isinf(x)) return 0.0;
  const double a = 0.5 * k, z = 0.5 * x;
  if (z == 0) return 1.0;
  const double log_prefix = a * std::log(z) - z - std::lgamma(a);
  if (z < a + 1) {
    double sum = 1 / a, term = sum;
    for (int n = 1; n < 1000; ++n) {
      term *= z / (a + n);
      sum += term;
      if (std::abs(term) < std::abs(sum) * 1e-15) break;
    }
    return std::max(0.0, 1 - sum * std::exp(log_prefix));
  }
  constexpr double tiny = 1e-300;
  double bb = z + 1 - a, cc = 1 / tiny, dd = 1 / bb, h = dd;
  for (int i = 1; i < 1000; ++i) {
    const double an = -i * (i - a);
    bb += 2;
    dd = an * dd + bb;
    if (std::abs(dd) < tiny) dd = tiny;
    cc = bb + an / cc;
    if (std::abs(cc) < tiny) cc = tiny;
    dd = 1 / dd;
    const double del = dd * cc;
    h *= del;
    if (std::abs(del - 1) < 1e-15) break;
  }
  return std::min(1.0, std::exp(log_prefix) * h);
}

// The x at which ChiSquareSurvival(x, k) = q, q in (0, 1): bisection on the
// monotone survival function (to 1e-12 relative).  NaN for bad arguments.
inline double ChiSquareUpperQuantile(double q, double k) {
  if (!(q > 0 && q < 1) || !(k > 0) || !std::isfinite(k)) return std::numeric_limits<double>::quiet_NaN();
  double lo = 0, hi = k + 10 * std::sqrt(2 * k) + 50;
  while (ChiSquareSurvival(hi, k) > q) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (ChiSquareSurvival(mid, k) > q ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace filmcolor
