// Uneven illumination corrected as microscopists correct it: a flat field
// (an image of a uniform reference taken through the same optics and camera)
// and a dark frame (no light), applied in linear camera space, after the
// camera profile's tone curve and before its gains and matrix
// (common/colour/camera_profile.h LinearCorrection):
//
//   corrected_c(x, y) = (linear_c(x, y) − D̂_c(x, y)) / F_c(x, y)
//   F_c = S_c / S_c(reference),   S_c = smooth(flat_c − dark_c),   D̂_c = smooth(dark_c)
//
// linear_c = curve_c(code / full scale) of the profile, for the frame, the
// flat and the dark alike.
//
// Smoothing: a local-linear Gaussian smoother of SD σ px (weighted least
// squares of a plane a + b·dx + c·dy with weights g(dx)·g(dy), g the
// Gaussian truncated at ⌈3σ⌉ and at the frame's edges; the estimate is a).
// Inside the frame, ⌈3σ⌉ from every edge, it is the normalised Gaussian
// filter; at the edges the plane term removes the bias a one-sided window
// gives a sloped field (a Gaussian alone at an edge moves a field of slope
// s by about σ√(2/π) ≈ 0.8σ·s per axis: 1.5 % at the corner of a 128²
// frame with a 15 % fall-off about its centre, at σ = 4).  A field of curvature f″ is still biased by about σ² f″ / 2 per
// axis (for the quadratic fall-off of a 15 % vignetting over a 90 px
// radius at σ = 4: 6e-4 of the level, nearly the same everywhere, so the
// normalisation removes most of it).  Structure finer than σ — out-of-focus
// dust on the optics is tens of pixels wide — is kept.
//
// The flat's own noise after smoothing: the estimate is Σ_i w_i f_i with
// weights w (Σ w = 1), so white noise of SD s per pixel leaves s·√(Σ w²).
// Inside the frame Σ w² = 1/(4πσ²) (the squared Gaussian's integral over
// the Gaussian's squared integral): at σ = 4, √(Σ w²) = 0.071; at a corner,
// where a quarter of the window remains and the plane terms add variance,
// it is larger (computed exactly from the weights' moments:
// `noise_factor_corner`).  A flat at 80 % of full scale with 1 DN of noise
// on an 8-bit sRGB camera has a relative linear noise of about 1.1 % per
// pixel, so F carries about 0.08 % inside and 0.35 % at a corner, against a
// frame pixel's own relative noise of 1 % (full scale) to 3 %: a variance
// of 0.07–0.6 % of the pixel's inside and 1.4–12 % within a few σ of the
// corners.  It is not added to the per-pixel noise model (nor is it white:
// neighbours within σ share it); the summary reports it per channel
// (`flat_relative_sd_interior`, `_corner`).  The dark frame is
// smoothed the same way: pixel-scale fixed pattern (hot pixels) is not
// subtracted, and its noise is not added to every pixel.
//
// Normalisation (`reference`): peak (the default) divides by S at the pixel
// where the smoothed flat's luminance Y (the profile's matrix and gains) is
// largest over the whole flat — the optical axis — so the colour and
// exposure there are unchanged and g is the exposure gain on the axis, in
// the light there; every other pixel is raised (F ≤ 1).  mean divides each
// channel by its mean over the whole flat, so g is the gain at the field's
// mean light; with a per-channel fall-off this also changes the colour of
// every pixel by the ratios of the channels' means (the light's mean
// colour replaces the axis's).  Both use the whole flat, not the region
// (--roi), so that every region and every frame of a batch share one scale.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/core/raster.h"

namespace filmcolor {

inline constexpr char kFlatFieldQuantity[] = "flat field";
inline constexpr char kDarkFrameQuantity[] = "dark frame";

struct FlatFieldOptions {
  double sigma_px = 4.0;  // the smoother's SD, [0.5, 256] px
  enum class Reference { kPeak, kMean } reference = Reference::kPeak;
};
const char* FlatReferenceName(FlatFieldOptions::Reference r);  // "peak", "mean"

// The prepared correction over the whole frame (before any --roi), and what
// the summary records of it.
struct FlatField {
  int width = 0, height = 0, bits = 8;
  bool has_flat = false, has_dark = false;
  FlatFieldOptions options;
  // Per pixel [y][x][3], linear camera values (the profile's curve, no
  // gains): D̂ (empty without a dark frame) and F (empty without a flat).
  std::vector<float> dark_linear, flat;
  // The reference S_c(reference) (linear), its pixel (peak; −1 for mean).
  Vec3 reference_level{1.0, 1.0, 1.0};
  int reference_x = -1, reference_y = -1;
  Vec3 mean_level{1.0, 1.0, 1.0};  // S_c's mean over the frame (linear)
  Vec3 flat_min{1.0, 1.0, 1.0}, flat_max{1.0, 1.0, 1.0};  // of F over the frame
  Vec3 dark_mean_linear{0.0, 0.0, 0.0};
  // The noise of the flat and the dark frames themselves (neighbour
  // differences, invert/noise_model.h; NaN: not estimated or absent), in
  // codes, and what smoothing leaves of it: √(Σ w²) inside and at a corner,
  // F's relative SD there at the median level of S.
  std::array<double, 3> flat_noise_dn{}, dark_noise_dn{};
  double noise_factor_interior = 0, noise_factor_corner = 0;
  Vec3 flat_relative_sd_interior{0.0, 0.0, 0.0}, flat_relative_sd_corner{0.0, 0.0, 0.0};
  // The files, recorded by the caller (path and FNV-1a 64 of the bytes).
  std::string flat_path, flat_digest, dark_path, dark_digest;

  LinearCorrection At(std::size_t pixel) const;  // pixel index of the whole frame
};

// Prepares the correction from a flat and/or a dark frame (at least one;
// the same size and bit depth), decoded by `camera`'s tone curve.  Throws
// QuantityError (kFlatFieldQuantity or kDarkFrameQuantity) with one line:
// the flat and the dark of different sizes, options out of range, a flat
// with pixels at full scale, or pixels at or below the dark level after
// the dark is subtracted (how many, the first, their bounding box).
FlatField PrepareFlatField(const RgbImage* flat, const RgbImage* dark, const CameraProfile& camera,
                           const FlatFieldOptions& options);

// Throws QuantityError naming both sizes and depths when the frame (before
// --roi) differs from the flat's.
void CheckFlatFieldMatches(const FlatField& f, const RgbImage& frame);

// The correction of each pixel of a region, quantised for the colour cache:
// log F_c in steps of `log_flat_step`, D̂_c in steps of `dark_step`, and
// the distinct corrections listed once.  The steps: a quarter of the
// relative linear change of one code at full scale (log F; 2.2e-3 on an
// 8-bit sRGB camera) and a quarter of the linear value of code 1 (the
// dark).  Rounded uniformly, each leaves an error of RMS 0.072 of one code
// where it is largest (log F at full scale, the dark at black): against
// 1 DN of noise, 0.5 % of a pixel's noise variance there and less
// elsewhere, not added to the noise model.  (Finer steps make nearly every
// pixel a colour of its own: the smoothed flat's and dark's noise, 0.08 %
// and 2e-5, then spans several steps.)
struct RegionCorrections {
  std::vector<std::uint32_t> index;      // per region pixel [y][x]
  std::vector<LinearCorrection> table;   // the distinct corrections
  double log_flat_step = 0, dark_step = 0;
  bool empty() const { return table.empty(); }
};
RegionCorrections QuantiseRegion(const FlatField& f, const CameraProfile& camera, const Roi& region);
// A sub-rectangle of a region's corrections (`width`: the region's width).
RegionCorrections CropCorrections(const RegionCorrections& c, int width, const Roi& square);

// The local-linear Gaussian smoother (file comment) of one plane [y][x].
std::vector<double> SmoothLocalLinear(const std::vector<double>& plane, int width, int height, double sigma_px);
// √(Σ w²) of its weights at pixel (x, y).
double SmoothingNoiseFactor(int x, int y, int width, int height, double sigma_px);

}  // namespace filmcolor
