// The terms of CIEDE2000 (Sharma, Wu & Dalal, "The CIEDE2000 color-difference
// formula: implementation notes, supplementary test data, and mathematical
// observations", Color Res. Appl. 30, 2005; kL = kC = kH = 1), each written
// once: the formula itself (ciede2000.cpp), its lower bound
// (ciede2000_bound.cpp) and the search's per-pair bounds
// (invert/column_search.cpp) use them.
#pragma once

#include <cmath>

#include "common/core/units.h"

namespace filmcolor::ciede2000_terms {

inline constexpr double k25Pow7 = 6103515625.0;  // 25^7, exact

// x^7 by multiplication, ((x² · x²) · x²) · x.
inline double Pow7(double x) {
  const double x2 = x * x;
  return x2 * x2 * x2 * x;
}

// √(C⁷ / (C⁷ + 25⁷)), the chroma factor of eqs. 3 and 17.
inline double ChromaFactor(double c_mean) {
  const double c7 = Pow7(c_mean);
  return std::sqrt(c7 / (c7 + k25Pow7));
}

// Eq. 3: G from the mean C*ab (a′ = (1 + G) a*); decreasing in C̄*ab.
inline double ChromaG(double cab_mean) { return 0.5 * (1.0 - ChromaFactor(cab_mean)); }

// Eq. 19: S_L at the mean L̄′; increasing in |L̄′ − 50|.
inline double WeightSL(double l_mean) {
  const double d2 = (l_mean - 50.0) * (l_mean - 50.0);
  return 1.0 + 0.015 * d2 / std::sqrt(20.0 + d2);
}

// Eq. 20: S_C at the mean C̄′.
inline double WeightSC(double c_mean) { return 1.0 + 0.045 * c_mean; }

// Eq. 15: T at the mean hue h̄′ (degrees).
inline double WeightT(double h_deg) {
  const double h = DegToRad(h_deg);
  return 1.0 - 0.17 * std::cos(h - DegToRad(30.0)) + 0.24 * std::cos(2.0 * h) +
         0.32 * std::cos(3.0 * h + DegToRad(6.0)) - 0.20 * std::cos(4.0 * h - DegToRad(63.0));
}

// Eq. 21: S_H at the mean C̄′ and T.
inline double WeightSH(double c_mean, double t) { return 1.0 + 0.015 * c_mean * t; }

// Eq. 18: Δθ = 30° exp(−((h̄′ − 275°)/25°)²), in degrees.
inline double DeltaThetaDeg(double h_deg) {
  const double u = (h_deg - 275.0) / 25.0;
  return 30.0 * std::exp(-u * u);
}

// Eq. 17: R_C = 2 √(C̄′⁷ / (C̄′⁷ + 25⁷)); R_T = −sin(2Δθ) R_C (eq. 16).
inline double RotationRC(double c_mean) { return 2.0 * ChromaFactor(c_mean); }

}  // namespace filmcolor::ciede2000_terms
