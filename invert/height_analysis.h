// Height-map analysis (docs/model.md §5): normals, the tilt histogram with a
// two-Gaussian fit, and the largest flat square.
#pragma once

#include <cstdint>
#include <vector>

#include "common/io/image_io.h"

namespace filmcolor {

struct NormalMap {
  int width = 0, height = 0;
  std::vector<float> nx, ny, nz;  // unit normals [y][x]; NaN where undefined
  std::vector<float> tilt_deg;    // atan |∇h| in degrees; NaN where undefined
};

// Central differences on the 5-point stencil (the pixel and its 4
// neighbours, common/core/stencil.h): ∂h/∂x ≈ (h[x+1] − h[x−1]) / 2p, likewise y;
// n ∝ (−∂h/∂x, −∂h/∂y, 1), tilt = atan |∇h|.  At the image border the
// one-sided difference is used; a NaN neighbour makes the pixel NaN.
NormalMap ComputeNormals(const HeightMap& heights, double pixel_size_nm);

struct TiltHistogram {
  double bin_width_deg = 1.0;
  std::vector<double> bin_start_deg;  // left edges, from 0
  std::vector<double> count;          // pixels per bin
  std::size_t samples = 0;
};
// Finite tilts of pixels where `exclude` (may be empty) is 0.
TiltHistogram MakeTiltHistogram(const NormalMap& normals, double bin_width_deg,
                                const std::vector<std::uint8_t>& exclude);

struct TwoGaussianFit {
  double mean_deg[2] = {0, 0}, sigma_deg[2] = {0, 0}, weight[2] = {0, 0};  // component 0 has the lower mean
  double log_likelihood = 0;
  int iterations = 0;
  bool converged = false;
};
// Maximum-likelihood mixture of two Gaussians by EM (Dempster, Laird & Rubin
// 1977), initialised at the 25th and 75th percentiles; stops when the
// log-likelihood gains less than 1e-9 relative or after 500 iterations.
// Fewer than 4 samples → converged = false.
TwoGaussianFit FitTwoGaussians(const std::vector<double>& samples);

struct FlatRegion {
  bool found = false;
  int x = 0, y = 0, side_px = 0;
  double side_um = 0;
  double height_range_nm = 0;  // max − min height inside the square
};
// The largest axis-aligned square whose pixels all have finite tilt ≤
// max_tilt_deg and exclude == 0 (e.g. shadow pixels), by the maximal-square
// dynamic programme; ties → the topmost, then leftmost.
FlatRegion FindLargestFlatSquare(const NormalMap& normals, const HeightMap& heights,
                                 const std::vector<std::uint8_t>& exclude, double max_tilt_deg,
                                 double pixel_size_nm);

}  // namespace filmcolor
