// The frame's camera noise, estimated from the frame itself, and what it
// means for a colour's ΔE00.
//
// Estimator (per channel, in the frame's own codes): the differences
// d = c(p) − c(q) of horizontally and vertically neighbouring pixels (of
// every row, or every k-th on large frames: kNoisePairs), both
// valid with no channel at 0 or full scale.  For white Gaussian noise of SD
// σ, d ~ N(0, 2σ²) wherever the scene's colour is the same at p and q
// (inside a grain); pairs across a grain boundary or an edge are outliers.
// The core's SD s is found by iterated truncation: start from the MAD's
// normal scale (1.4826 · median|d|), keep |d| ≤ 2.5 s, s² = mean(d²) / κ
// with κ = 1 − 2kφ(k)/(2Φ(k) − 1) at k = 2.5 (the truncated normal's
// variance share), until s settles; σ = s/√2.  Quantisation is part of
// the codes' noise and is counted in σ.  It is the white part of the
// noise: noise correlated over neighbouring pixels (demosaicing, a blurred
// sensor) has smaller differences and is underestimated; so is noise
// below about 0.3 code, where the differences are mostly 0 (measured in
// tests/test_noise_model.cpp).
//
// The predicted ΔE00 noise of a colour: with the codes' noise independent
// per channel, ΔE00² ≈ δᵀ G δ for a small Lab change δ = J ε (J the
// decode's Jacobian, G the CIEDE2000 metric at the colour), so
// E[ΔE00²] = Σ_c σ_c² (J_cᵀ G J_c) = Σ_c σ_c² ΔE00(Lab(c − h e_c), Lab(c + h e_c))² / (2h)²,
// one central difference of h codes per channel through the camera's own
// decode at the fitted gain (Sharma et al. 2005's ΔE00 itself, no
// linearisation of it).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/core/raster.h"

namespace filmcolor {

inline constexpr double kNoiseCutSd = 2.5;  // the truncation of the estimator, in SDs of d
// At most about this many pairs per channel: every k-th row (and its
// vertical pairs) on larger frames, so that the estimate costs the same on
// any frame size (a few milliseconds).
inline constexpr std::size_t kNoisePairs = std::size_t{1} << 18;

// invert's automatic saturation level: full scale less this many noise SDs
// (InversionOptions::saturation_level), at most kSaturationMarginMax of
// full scale.
inline constexpr double kSaturationMarginSd = 3.0;
inline constexpr double kSaturationMarginMax = 0.05;
inline constexpr std::size_t kNoiseMinPairs = 1000;  // FrameNoise::estimated

struct FrameNoise {
  std::array<double, 3> sigma_dn{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                                 std::numeric_limits<double>::quiet_NaN()};
  std::array<std::size_t, 3> pairs{};     // neighbour differences kept per channel
  std::array<std::size_t, 3> rejected{};  // ... and left out as edges (|d| > 2.5 s)
  // sigma_dn was given (invert --noise-sd), not estimated; the frame's own
  // estimate is then in `frame_sigma_dn` (NaN where it gave none).
  bool given = false;
  std::array<double, 3> frame_sigma_dn{std::numeric_limits<double>::quiet_NaN(),
                                       std::numeric_limits<double>::quiet_NaN(),
                                       std::numeric_limits<double>::quiet_NaN()};
  // Enough pairs kept (kNoiseMinPairs per channel), and at least half of
  // each channel's pairs (a frame that is mostly edges — a few pixels of
  // different colours, a test chart — gives no noise estimate).
  bool estimated() const {
    if (given) return true;
    for (int c = 0; c < 3; ++c)
      if (pairs[c] < kNoiseMinPairs || pairs[c] < rejected[c]) return false;
    return true;
  }
};

// The estimator above over the pixels whose mask is kMaskValid (`mask` one
// byte per pixel; empty: every pixel).
FrameNoise EstimateFrameNoise(const RgbImage& image, const std::vector<std::uint8_t>& mask);

// The predicted RMS ΔE00 of one colour's codes under `noise`, decoded by
// `decoder` at exposure gain `gain`, Lab relative to `white`.  With a flat
// field or dark frame (`correction`), the noise stays that of the raw codes
// and is carried through the pixel's own correction (its 1/F scale).
double PredictedDeltaE00Noise(const std::array<std::uint16_t, 3>& rgb, const FrameNoise& noise,
                              const CameraDecoder& decoder, double gain, const Vec3& white,
                              const LinearCorrection& correction = {});

}  // namespace filmcolor
