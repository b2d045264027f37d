// Nelder–Mead downhill simplex minimisation (Nelder & Mead, Comput. J. 7,
// 308–313 (1965)) with the standard coefficients of Lagarias, Reeds, Wright
// & Wright, SIAM J. Optim. 9, 112–147 (1998): reflection 1, expansion 2,
// contraction ½, shrink ½.  Used by the joint global fit (invert/joint_fit.h),
// whose objective is continuous but only piecewise smooth (a minimum over a
// discrete θm axis), so a derivative-free method is the right tool.
//
// Bounds are the caller's: return +∞ outside the feasible box (the simplex
// then contracts away from it).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numeric>
#include <vector>

#include "common/core/nan_order.h"

namespace filmcolor {

struct NelderMeadOptions {
  // Stop when every vertex is within x_tolerance[j] of the best one in each
  // coordinate j and the objective spread over the simplex is below
  // f_tolerance, or after max_evaluations calls.
  std::vector<double> x_tolerance;
  double f_tolerance = 1e-6;
  int max_evaluations = 400;
};

struct NelderMeadResult {
  std::vector<double> x;
  double f = std::numeric_limits<double>::infinity();
  int evaluations = 0;
  bool converged = false;
};

// Minimises f from x0 with the initial simplex x0 + step[j]·e_j.
template <typename F>
NelderMeadResult NelderMeadMinimum(F&& f, const std::vector<double>& x0, const std::vector<double>& step,
                                   const NelderMeadOptions& options) {
  const std::size_t n = x0.size();
  std::vector<std::vector<double>> v(n + 1, x0);
  std::vector<double> fv(n + 1);
  NelderMeadResult r;
  const auto eval = [&](const std::vector<double>& x) {
    ++r.evaluations;
    const double y = f(x);
    return std::isnan(y) ? std::numeric_limits<double>::infinity() : y;
  };
  for (std::size_t j = 0; j < n; ++j) v[j + 1][j] += step[j];
  for (std::size_t i = 0; i <= n; ++i) fv[i] = eval(v[i]);
  std::vector<std::size_t> order(n + 1);
  std::vector<double> centroid(n), xr(n), xe(n), xc(n);
  const auto point = [&](double t, std::vector<double>& out, const std::vector<double>& worst) {
    for (std::size_t j = 0; j < n; ++j) out[j] = centroid[j] + t * (worst[j] - centroid[j]);
  };
  for (;;) {
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return NanLastLess(fv[a], fv[b]); });
    const std::size_t best = order[0], worst = order[n], second = order[n - 1];
    bool small = fv[worst] - fv[best] <= options.f_tolerance;
    for (std::size_t i = 0; i <= n && small; ++i)
      for (std::size_t j = 0; j < n && small; ++j)
        small = std::abs(v[i][j] - v[best][j]) <= options.x_tolerance[j];
    if (small) r.converged = true;
    if (small || r.evaluations >= options.max_evaluations) {
      r.x = v[best];
      r.f = fv[best];
      return r;
    }
    std::fill(centroid.begin(), centroid.end(), 0.0);
    for (std::size_t i = 0; i <= n; ++i)
      if (i != worst)
        for (std::size_t j = 0; j < n; ++j) centroid[j] += v[i][j] / static_cast<double>(n);
    point(-1.0, xr, v[worst]);  // reflection
    const double fr = eval(xr);
    if (fr < fv[best]) {
      point(-2.0, xe, v[worst]);  // expansion
      const double fe = eval(xe);
      if (fe < fr) {
        v[worst] = xe;
        fv[worst] = fe;
      } else {
        v[worst] = xr;
        fv[worst] = fr;
      }
      continue;
    }
    if (fr < fv[second]) {
      v[worst] = xr;
      fv[worst] = fr;
      continue;
    }
    // Contraction: outside when the reflection beats the worst, else inside.
    const bool outside = fr < fv[worst];
    point(outside ? -0.5 : 0.5, xc, v[worst]);
    const double fc = eval(xc);
    if (fc < (outside ? fr : fv[worst])) {
      v[worst] = xc;
      fv[worst] = fc;
      continue;
    }
    for (std::size_t i = 0; i <= n; ++i) {  // shrink towards the best vertex
      if (i == best) continue;
      for (std::size_t j = 0; j < n; ++j) v[i][j] = v[best][j] + 0.5 * (v[i][j] - v[best][j]);
      fv[i] = eval(v[i]);
    }
  }
}

}  // namespace filmcolor
