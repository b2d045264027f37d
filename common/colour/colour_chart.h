// Reference colour charts for camera characterisation: the
// X-Rite (formerly Macbeth, GretagMacbeth) ColorChecker Classic, 24 patches
// in 4 rows of 6 (McCamy, Marcus & Davidson, J. Appl. Photogr. Eng. 2, 95–99
// (1976)), with a spectral reflectance per patch.  The reference colours are
// computed from the reflectances with the project's colorimetric weights
// (cie_data.h: CIE 1931 2°, D65, docs/model.md §2.7), so the chart's XYZ is on
// the same scale as the tables': a perfect white reflector has Y = 100.
//
// Patch order: row-major with the chart upright (the brown "dark skin" patch
// top left, the white patch bottom left): patch p is in row p / 6, column
// p % 6 (0-based).  The shipped data are tables/colorchecker/ (README there).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "common/colour/cie_data.h"
#include "common/colour/colour.h"
#include "common/colour/wavelength_grid.h"

namespace filmcolor {

// invert calibrate leaves a patch with a channel at zero (outside the
// camera's gamut, e.g. the ColorChecker's cyan on an sRGB camera; or
// under-exposed) out of its fit, at most this many; lutgen scene --chart's
// warning names the same limit.
inline constexpr std::size_t kChartMaxClippedPatches = 4;

struct ColourChartReference {
  std::string name = "ColorChecker Classic 24";
  int rows = 4, columns = 6;
  std::vector<std::string> patch_names;  // rows × columns, row-major
  WavelengthGrid grid;
  std::vector<std::vector<double>> reflectance;  // [patch][wavelength on grid], 0–1
  std::string source_id, source_hash;            // the file ("file:PATH") and its FNV-1a 64-bit hash
  std::size_t patches() const { return patch_names.size(); }
};

// XYZ (0–100, Y = 100 for the perfect white) of every patch under the
// weights' illuminant, X = Σ R(λ) W_x(λ) (docs/model.md §2.7); the weights
// must be on the chart's grid (an InputError naming both grids otherwise).
std::vector<Vec3> ChartPatchXyz(const ColourChartReference& chart, const ColorimetricWeights& weights);

}  // namespace filmcolor
