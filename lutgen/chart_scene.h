// A synthetic image of a ColorChecker Classic through a camera
// (`lutgen scene --chart`), for `invert calibrate` and the end-to-end tests:
// the chart taken under the tables' illuminant (D65) by the camera of a
// profile, with the scene's exposure gain, noise and quantisation
// (scene.h step 5).
//
// Layout (pixels, x right, y down; a pixel (i, j) covers [i, i+1) × [j, j+1),
// its centre is (i + ½, j + ½)): 4 rows × 6 columns of square patches of
// patch_px, gap_px apart, margin_px from the image's edges, on a neutral
// surround of reflectance surround_reflectance (the chart's dark frame):
//   width  = 2 · margin + 6 · patch + 5 · gap,
//   height = 2 · margin + 4 · patch + 3 · gap.
// Patch (row r, column c) spans x ∈ [margin + c (patch + gap), … + patch),
// y likewise; its centre is that square's centre.  The corner patches'
// centres, in the order `invert calibrate --corners` takes them (dark skin,
// bluish green, black, white: clockwise from the top left), are returned.
//
// Colour: XYZ = Σ R(λ) W(λ) on the reference's grid (colour_chart.h, D65,
// CIE 1931 2°; 0–100), the camera of scene.h step 5 (CameraEncoder), noise
// from the counter-based stream of `seed` (CounterNormal), rounded and
// clamped.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/colour/cie_data.h"
#include "common/colour/colour_chart.h"
#include "common/io/image_io.h"

namespace filmcolor {

struct ChartSceneOptions {
  int patch_px = 48;                  // [4, 1024]
  int gap_px = 12;                    // [0, 1024]
  int margin_px = 48;                 // [0, 4096]
  double surround_reflectance = 0.015;  // neutral, [0, 1] (darker than the black patch, 0.03)
  CameraProfile camera = SrgbCameraProfile();
  double gain = 1.25;                 // exposure gain g: XYZ_image = XYZ / (100 g), > 0
  double noise_dn = 0;                // Gaussian noise SD in code values, ≥ 0
  int bits = 8;                       // 8 or 16
  std::uint64_t seed = 1;
};

struct ChartScene {
  RgbImage image;
  std::array<std::array<double, 2>, 4> corners{};  // the corner patches' centres (x, y) in px, --corners order
  std::vector<std::array<double, 2>> centres;      // every patch's centre (x, y) in px
  std::vector<Vec3> patch_xyz;                     // reference XYZ (0–100) per patch
  std::vector<int> patch_clipped;                  // channels clipped (< 0 or ≥ full scale before noise) per patch
  std::vector<int> patch_below_zero;               // of those, below 0 (outside the camera's gamut) per patch
};

// Throws QuantityError (quantity "chart scene ...") for options out of range.
ChartScene RenderChartScene(const ColourChartReference& chart, const CieData& cie, const ChartSceneOptions& o);

}  // namespace filmcolor
