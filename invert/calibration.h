// Camera characterisation from an image of a ColorChecker Classic 24
// (`invert calibrate`): sample each patch, fit a camera profile
// (common/colour/camera_profile.h) to the patches' reference XYZ, report the
// per-patch CIEDE2000.  A function of data: opens no file and prints nothing
// (invert/calibrate_app.cpp does that).
//
// Geometry.  The chart is given by the centres of its four corner patches, in
// image pixels (a pixel (i, j) covers [i, i+1) × [j, j+1)), in this order:
// dark skin (patch 1), bluish green (6), black (24), white (19) — clockwise
// from the top left of the upright chart.  The projective map (homography)
// from chart coordinates (u = column 0..5, v = row 0..3) to the image is the
// one through those four points (Hartley & Zisserman, Multiple View Geometry,
// 2nd ed. 2003, §4.1, the DLT with h33 = 1), so a tilted or rotated chart is
// sampled correctly.  Each patch is sampled over the pixels whose centres lie
// in the axis-aligned square of side sample_fraction × the local patch pitch
// about its centre; per channel the robust mean is the mean of the codes
// within 3 robust SDs (1.4826 × MAD) of the median (at least ±1 code).
//
// Fit.  With V = mean code / max code, balanced = gains ⊙ curve(V) and the
// target XYZ_ref / (100 · chart_gain) (the reference XYZ of
// common/colour/colour_chart.h, Y = 100 for the perfect white), first a linear
// least-squares fit of M (and of the root-polynomial matrix N, Finlayson,
// Mackiewicz & Hurlbert 2015) in XYZ, with the gamma exponent (when fitted)
// by Brent's method on that least-squares residual; then Nelder–Mead
// (invert/nelder_mead.h) on every fitted parameter minimising the patches'
// mean CIEDE2000 (common/colour/ciede2000.h), Lab relative to the reference
// white; the refinement is kept only where it lowers the mean.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/colour/colour.h"
#include "common/colour/colour_chart.h"
#include "common/io/image_io.h"

namespace filmcolor {

// The quantities the calibration's messages name (the command line maps them
// to its flags).
namespace calibration_quantity {
inline constexpr char kCorners[] = "chart corners";
inline constexpr char kImage[] = "chart image";
inline constexpr char kSampleFraction[] = "sample fraction";
inline constexpr char kGamma[] = "gamma exponent";
inline constexpr char kChartGain[] = "chart exposure gain";
inline constexpr char kGains[] = "white-balance gains";
}  // namespace calibration_quantity

struct CalibrationOptions {
  // The centres (x, y) of the corner patches: dark skin, bluish green, black,
  // white (px).
  std::array<std::array<double, 2>, 4> corners{};
  double sample_fraction = 0.5;  // side of the sampled square / patch pitch, (0, 1]
  // The linearisation: srgb, gamma (exponent `gamma`, or fitted when unset),
  // or the curve (and gains) of `curve_from` (e.g. a measured per-channel LUT).
  ToneCurve curve = ToneCurve::kGamma;
  std::optional<double> gamma;        // unset: fitted on [0.3, 5]
  std::optional<CameraProfile> curve_from;
  Vec3 gains{1.0, 1.0, 1.0};          // fixed white-balance gains of the profile (the matrix absorbs the rest)
  bool root_polynomial = false;       // also fit the degree-2 root-polynomial terms
  // The exposure gain g of the chart image in invert's sense (XYZ_model = g ·
  // 100 · XYZ_image): the profile is scaled so that the chart itself would
  // invert at gain g.  1: XYZ_image = 1 is the perfect white at the chart's
  // exposure.
  double chart_gain = 1.0;
  bool refine = true;                 // the CIEDE2000 refinement after the least squares
};

struct PatchMeasurement {
  std::array<double, 2> centre{};     // px
  double half_side_px = 0;            // the sampled square's half side
  std::size_t pixels = 0;             // pixels sampled
  Vec3 code_mean{}, code_sd{};        // robust mean per channel (codes), SD of the kept codes
  std::size_t saturated_pixels = 0;   // with any channel at full scale
};

struct PatchResult {
  std::string name;
  PatchMeasurement measured;
  Vec3 reference_xyz{}, reference_lab{};  // XYZ 0–100, Lab relative to the reference white
  Vec3 fitted_xyz{}, fitted_lab{};        // the profile's, at the chart gain
  double delta_e00 = 0;                   // CIEDE2000 of fitted vs reference
  double least_squares_delta_e00 = 0;     // the same before the refinement
  bool used_in_fit = true;                // false: a channel at zero, left out (its ΔE00 is the profile's anyway)
};

// Checks of the fit (CalibrateCamera): another reading of the corners that
// fits with a mean ΔE00 below kChartOrderRatio × the given one's and below
// kChartWarnDeltaE is refused as a wrong corner order; a mean ΔE00 above
// kChartRefuseDeltaE is refused, above kChartWarnDeltaE warned of.
inline constexpr double kChartOrderRatio = 0.5;
inline constexpr double kChartWarnDeltaE = 3.0;
inline constexpr double kChartRefuseDeltaE = 8.0;
// Patches with a channel at zero (outside the camera's gamut, or
// under-exposed) are left out of the fit, at most kChartMaxClippedPatches
// (common/colour/colour_chart.h) and none of the neutral row; more are refused.

struct CalibrationResult {
  CameraProfile profile;  // provenance_json left empty (the caller's)
  std::string warning;    // empty, or why the profile should be checked (a mean ΔE00 above kChartWarnDeltaE, patches left out)
  std::vector<std::string> left_out;  // patches not fitted: a channel at zero
  std::vector<PatchResult> patches;
  double mean_delta_e00 = 0, max_delta_e00 = 0, median_delta_e00 = 0;
  double least_squares_mean_delta_e00 = 0, least_squares_max_delta_e00 = 0;
  int refine_evaluations = 0;
  bool gamma_fitted = false;
};

// The chart's patch centres (px), row-major, from the corners (the
// homography); QuantityError kCorners when the corners are degenerate
// (three on a line, coinciding).
std::vector<std::array<double, 2>> ChartPatchCentres(const std::array<std::array<double, 2>, 4>& corners,
                                                     int rows = 4, int columns = 6);

// Samples every patch.  QuantityError kCorners when a corner or a sampled
// square leaves the image or a square holds fewer than 4 pixels.
std::vector<PatchMeasurement> MeasureChartPatches(const RgbImage& image, const CalibrationOptions& options,
                                                  int rows = 4, int columns = 6);

// Measures and fits.  `reference_xyz` per patch (0–100) and `white` (the
// perfect reflector's XYZ, 0–100) from the chart reference.  QuantityError
// for bad options, kImage for patches with a channel at full scale
// (saturated) or more than kMaxClippedPatches at zero (fewer are left out of
// the fit and named in `warning`), and for a chart whose patches do not span three
// channels (a grey image); naming the patches; kCorners for corners in the
// wrong order (the chart read mirrored or turned fits far better) and kImage
// for a fit that leaves a mean ΔE00 above kChartRefuseDeltaE.
CalibrationResult CalibrateCamera(const RgbImage& image, const ColourChartReference& chart,
                                  const std::vector<Vec3>& reference_xyz, const Vec3& white,
                                  const CalibrationOptions& options);

}  // namespace filmcolor
