// CIE colorimetric data: the CIE 1931 2° colour-matching functions and the
// D65 relative spectral power distribution, read from Debian's `colord-data`
// (CGATS text, 5 nm: /usr/share/colord/cmf/CIE1931-2deg-XYZ.cmf and
// /usr/share/colord/illuminant/CIE-D65.sp; docs/model.md §2 "Colour data").
//
// `ColorimetricWeights` folds illuminant, observer and normalisation into one
// weight per wavelength so that tristimulus values are three dot products
// (docs/model.md §2.7):
//   X = 100 · Σ S(λ) x̄(λ) Δλ / Σ E(λ) ȳ(λ) Δλ,   S = E · w · R
//   => X = w · Σ R(λ) Wx(λ),   Wx(λ) = 100 E(λ) x̄(λ) / Σ E ȳ   (Δλ cancels).
// On a grid finer than the data's 5 nm the data are interpolated linearly.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "common/colour/wavelength_grid.h"

namespace filmcolor {

struct CieData {
  TabulatedFunction xbar, ybar, zbar;  // CIE 1931 2° observer
  TabulatedFunction illuminant;        // D65 relative SPD (arbitrary scale)
  std::string observer_name = "CIE 1931 2 degree";
  std::string illuminant_name = "D65";
  std::string cmf_path, illuminant_path;
};

struct ColorimetricWeights {
  WavelengthGrid grid;
  std::vector<double> wx, wy, wz;      // per grid wavelength; Σ wy = 100
  std::array<double, 3> white_xyz{};   // XYZ of the perfect reflector (R = 1)
};

// Throws InputError if the grid leaves the CIE data's range.
ColorimetricWeights MakeColorimetricWeights(const CieData& cie, const WavelengthGrid& grid);

// XYZ (0–100 scale, Y = 100 for the perfect white) of a reflectance spectrum
// (0–1) on the weights' grid; the grids must agree.
std::array<double, 3> ReflectanceToXyz(const ColorimetricWeights& w, const SampledSpectrum& r);
// Same on raw values already on w.grid (size must match).
std::array<double, 3> ReflectanceToXyz(const ColorimetricWeights& w, const double* r, std::size_t n);

}  // namespace filmcolor
