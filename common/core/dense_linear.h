// Small dense symmetric positive-definite systems (the fits' Hessians and
// normal equations, a handful of unknowns): Cholesky factor, solve and
// inverse.  Row-major n × n std::vector<double>.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

namespace filmcolor {

// In-place Cholesky factor L (lower, row-major n × n) of a symmetric
// matrix; false unless it is positive definite.
inline bool CholeskyInPlace(std::vector<double>& a, std::size_t n) {
  for (std::size_t j = 0; j < n; ++j) {
    double d = a[j * n + j];
    for (std::size_t k = 0; k < j; ++k) d -= a[j * n + k] * a[j * n + k];
    if (!(d > 0)) return false;
    a[j * n + j] = std::sqrt(d);
    for (std::size_t i = j + 1; i < n; ++i) {
      double v = a[i * n + j];
      for (std::size_t k = 0; k < j; ++k) v -= a[i * n + k] * a[j * n + k];
      a[i * n + j] = v / a[j * n + j];
    }
  }
  return true;
}

// Solves L Lᵀ x = b in place (L from CholeskyInPlace).
inline void CholeskySolve(const std::vector<double>& l, std::size_t n, std::vector<double>& b) {
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < i; ++k) b[i] -= l[i * n + k] * b[k];
    b[i] /= l[i * n + i];
  }
  for (std::size_t i = n; i-- > 0;) {
    for (std::size_t k = i + 1; k < n; ++k) b[i] -= l[k * n + i] * b[k];
    b[i] /= l[i * n + i];
  }
}

// The inverse of a symmetric positive-definite matrix; empty unless it is
// one (and finite).
inline std::vector<double> InverseSpd(const std::vector<double>& a, std::size_t n) {
  for (double v : a)
    if (!std::isfinite(v)) return {};
  std::vector<double> l = a;
  if (!CholeskyInPlace(l, n)) return {};
  std::vector<double> inv(n * n);
  for (std::size_t j = 0; j < n; ++j) {
    std::vector<double> e(n, 0.0);
    e[j] = 1;
    CholeskySolve(l, n, e);
    for (std::size_t i = 0; i < n; ++i) inv[i * n + j] = e[i];
  }
  return inv;
}

}  // namespace filmcolor
