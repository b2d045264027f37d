// The frame's camera noise, estimated from the frame itself, and what it
// means for a colour's ΔE00.
//
// Estimator (per channel, in the frame's own codes).  The samples are runs
// of four neighbouring valid pixels (no channel at 0 or full scale) along
// each row and down each column (of every row, or every k-th on large
// frames: kNoisePairs): a run's three first differences per channel, of
// which the middle one, d = c(p+1) − c(p), is the sample.  For white
// Gaussian noise of SD σ, d ~ N(0, 2σ²) wherever the scene's colour is the
// same at both pixels.
//   Channel c's σ is read only from the runs that are flat in the OTHER two
// channels: every difference of the run within ±kNoiseFlatSd of their own
// difference SD (√2 σ_o).  Mixed pixels — a grain boundary blurred by a
// defocus or spread by a demosaic — move all three channels together, so a
// run across one is left out by the other channels, and a run inside a
// grain is kept; and because the channels' noise is independent, choosing
// runs by the other channels leaves channel c's differences untruncated,
// N(0, 2σ_c²) (the selection of homogeneous regions of Liu, Tanaka &
// Okutomi 2013, IEEE TIP 22(12), made by variables independent of the one
// measured).  Over the kept runs the core's SD s is found by iterated
// truncation, as for one channel of differences: start from the MAD's
// normal scale (1.4826 · median|d|; Rousseeuw & Croux 1993, JASA 88), keep
// |d| ≤ 2.5 s, s² = mean(d²) / κ with κ = 1 − 2kφ(k)/(2Φ(k) − 1) at
// k = 2.5 (the truncated normal's variance share), until s settles; σ = s/√2.
// The first σ's are this core over every run (the former estimator, too
// large where edges are many: the selection is then loose); the three
// channels' selections and cores are repeated with each other's σ until
// none moves (3–5 rounds on mixed frames, 1–2 on in-model ones).
//   Why not the alternatives, measured on 256² lutgen scenes of 4 px grains
// at 1 DN (G channel; code noise 1.04): first differences over every pair
// read 1.04 in the model, 8.7 through a 1 px disc defocus, 7.7 demosaiced
// (RGGB bilinear); the 1-D second differences (1 −2 1, variance 6σ², which
// cancel a linear gradient) 1.18, 6.3 and 9.9 — a blurred step is not
// linear, and a three-pixel support crosses more boundaries; Immerkær's
// 1996 3 × 3 kernel (CVIU 64(2); response SD 6σ) 11.6 in the model (four
// pixel grains leave few 3 × 3 windows inside one grain) and 2.5 through
// the defocus; the 10th percentile of 16 × 16 blocks' estimates 5.3 through
// the defocus (the boundaries are everywhere, no block is clean).  This
// estimator: 1.05, 1.08 and 1.11 (the largest channel 1.06, 1.19, 1.12);
// tests/test_noise_model.cpp has the analytic frames.
//   Limits (each measured in tests/test_noise_model.cpp but the steep
// gradient): quantisation is part of the codes' noise and counted in σ
// (1 DN reads √(1 + 1/12)), but below about 0.3 code the differences are
// mostly 0 and σ is underestimated (0.3 code: 0.7 of it; the floor is
// 0.25 code on the differences); pixels only slightly mixed (under a 1 px
// disc, 1–1.5 px from a boundary) move each channel by less than the
// selection's limit and pass as noise (+3–7 % on 4 px cells); noise correlated over neighbouring pixels (demosaicing,
// a blurred sensor) has smaller differences and is underestimated; noise
// correlated between channels (a colour matrix applied after the sensor)
// makes the selection truncate channel c too (ρ = 0.5 between every pair
// of channels: about 10 % low; identical channels: next to nothing is
// kept, no estimate); a gradient over the frame of g codes per pixel adds
// g²/2 to σ² (0.1 code per pixel is nothing).  Where fewer than
// kNoiseMinPairs runs, or fewer than kNoiseMinKeptShare of them, are kept
// the frame gives no estimate (FrameNoise::estimated).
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
// A run is flat in a channel when its three differences are within this
// many of their SDs (√2 σ): loose enough to keep most of a flat frame's
// runs (63 % at 1 DN, 8 bit), tight enough to leave out the edges of
// mixed pixels (measured on two defocused scenes of 1 DN: 1.5 gives
// 1.04–1.10, 2 gives 1.06–1.27, and 1 keeps a fifth as many runs for
// 1.03–1.11).
inline constexpr double kNoiseFlatSd = 1.5;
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
inline constexpr double kNoiseMinKeptShare = 0.01;    // ... and this share of the runs

struct FrameNoise {
  std::array<double, 3> sigma_dn{std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN(),
                                 std::numeric_limits<double>::quiet_NaN()};
  // Neighbour differences (runs' middle pairs) kept per channel in the
  // final core, and the runs left out: as edges in the other channels, or
  // as edges in this one (|d| > 2.5 s).
  std::array<std::size_t, 3> pairs{};
  std::array<std::size_t, 3> rejected{};
  // sigma_dn was given (invert --noise-sd), not estimated; the frame's own
  // estimate is then in `frame_sigma_dn` (NaN where it gave none).
  bool given = false;
  std::array<double, 3> frame_sigma_dn{std::numeric_limits<double>::quiet_NaN(),
                                       std::numeric_limits<double>::quiet_NaN(),
                                       std::numeric_limits<double>::quiet_NaN()};
  // Enough pairs kept (kNoiseMinPairs per channel), and at least
  // kNoiseMinKeptShare of the runs (a frame that is nearly all edges — a few
  // pixels of different colours, a scene blurred over several grains —
  // gives no noise estimate; a 1 px defocus of 4 px grains keeps 3 %).
  bool estimated() const {
    if (given) return true;
    for (int c = 0; c < 3; ++c) {
      const double examined = static_cast<double>(pairs[c]) + static_cast<double>(rejected[c]);
      if (pairs[c] < kNoiseMinPairs || static_cast<double>(pairs[c]) < kNoiseMinKeptShare * examined) return false;
    }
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
