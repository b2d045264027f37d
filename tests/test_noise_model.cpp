// The frame noise estimator and the predicted ΔE00 of noise
// (invert/noise_model.h), against frames of known noise and a Monte Carlo.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/colour/ciede2000.h"
#include "common/core/mask_codes.h"
#include "invert/camera.h"
#include "invert/noise_model.h"

namespace filmcolor {
namespace {

// A w × h frame: `base(x, y, channel)` plus Gaussian noise of SD sigma,
// rounded and clipped to the depth's codes.
template <class Base>
RgbImage NoisyFrame(int w, int h, int bits, double sigma, std::uint64_t seed, const Base& base) {
  RgbImage im;
  im.width = w;
  im.height = h;
  im.bits = bits;
  im.rgb.resize(static_cast<std::size_t>(w) * h * 3);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, sigma);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const double v = std::round(base(x, y, c) + noise(rng));
        im.rgb[(static_cast<std::size_t>(y) * w + x) * 3 + c] =
            static_cast<std::uint16_t>(std::clamp(v, 0.0, static_cast<double>(im.max_code())));
      }
  return im;
}

// The codes' noise: the Gaussian's variance plus uniform rounding's 1/12.
double CodeNoise(double sigma) { return std::sqrt(sigma * sigma + 1.0 / 12.0); }

TEST(FrameNoise, FlatFrameGivesTheNoiseOfTheCodes) {
  for (const double sigma : {0.7, 1.0, 2.0, 3.0}) {
    const RgbImage im = NoisyFrame(256, 256, 8, sigma, 1, [](int, int, int c) { return 90.0 + 30 * c; });
    const FrameNoise n = EstimateFrameNoise(im, {});
    ASSERT_TRUE(n.estimated());
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(n.sigma_dn[c] / CodeNoise(sigma), 1.0, 0.04) << sigma << " " << c;
  }
}

TEST(FrameNoise, GrainsFourPixelsAcrossAndARampBarelyMoveIt) {
  // Piecewise-constant 4 × 4 blocks of random colours (grains, boundaries
  // on a quarter of the pairs) on a ramp of 0.1 code per pixel.
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> colour(40, 200);
  std::vector<double> block(64 * 64 * 3);
  for (double& b : block) b = colour(rng);
  const auto base = [&](int x, int y, int c) {
    return block[(static_cast<std::size_t>(y / 4) * 64 + static_cast<std::size_t>(x / 4)) * 3 + c] + 0.1 * x - 10;
  };
  const RgbImage im = NoisyFrame(256, 256, 8, 1.0, 3, base);
  const FrameNoise n = EstimateFrameNoise(im, {});
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(n.sigma_dn[c] / CodeNoise(1.0), 1.0, 0.08) << c;
  EXPECT_GT(n.rejected[0], n.pairs[0] / 10);  // the boundaries were left out
}

TEST(FrameNoise, SixteenBitAndMaskedOrClippedPixelsLeftOut) {
  // The left half at full scale (clipped) and masked stripes of garbage:
  // neither enters; the right half's noise is found.
  RgbImage im = NoisyFrame(200, 100, 16, 50.0, 4, [](int x, int, int) { return x < 100 ? 70000.0 : 30000.0; });
  std::vector<std::uint8_t> mask(im.pixel_count(), kMaskValid);
  std::mt19937_64 rng(5);
  for (int y = 0; y < 100; y += 3)
    for (int x = 100; x < 200; ++x) {
      mask[static_cast<std::size_t>(y) * 200 + x] = kMaskShadow;
      for (int c = 0; c < 3; ++c) im.rgb[(static_cast<std::size_t>(y) * 200 + x) * 3 + c] = static_cast<std::uint16_t>(rng() % 65535);
    }
  const FrameNoise n = EstimateFrameNoise(im, mask);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(n.sigma_dn[c] / CodeNoise(50.0), 1.0, 0.05) << c;
  // Every pixel unusable: nothing estimated.
  const FrameNoise none = EstimateFrameNoise(im, std::vector<std::uint8_t>(im.pixel_count(), kMaskShadow));
  EXPECT_FALSE(none.estimated());
}

TEST(FrameNoise, CorrelatedNoiseIsUnderestimatedAsDocumented) {
  // Noise smoothed by a 3-tap box along x and y (a blurred sensor) keeps
  // SD σ/3 per pixel but neighbours share it: the estimator, which reads
  // neighbour differences, reports less than the per-pixel SD.
  const int w = 256, h = 256;
  std::mt19937_64 rng(6);
  std::normal_distribution<double> white(0, 3.0);
  std::vector<double> raw(static_cast<std::size_t>(w) * h);
  for (double& v : raw) v = white(rng);
  std::vector<double> blurred(raw.size(), 0.0);
  for (int y = 1; y + 1 < h; ++y)
    for (int x = 1; x + 1 < w; ++x) {
      double s = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) s += raw[static_cast<std::size_t>(y + dy) * w + x + dx];
      blurred[static_cast<std::size_t>(y) * w + x] = s / 9.0 * 3.0;  // per-pixel SD 3 · 3/9 · 3 = 3
    }
  const RgbImage im = NoisyFrame(w, h, 16, 0.0, 7, [&](int x, int y, int) {
    return 30000.0 + 100.0 * blurred[static_cast<std::size_t>(y) * w + x];
  });
  const FrameNoise n = EstimateFrameNoise(im, {});
  EXPECT_LT(n.sigma_dn[0], 0.8 * 300.0);
}

TEST(PredictedDeltaE00Noise, AgreesWithAMonteCarloThroughTheDecode) {
  // A 16-bit colour with noise of 40 codes per channel: the RMS ΔE00 of
  // 4000 noisy copies to the noise-free colour against the prediction.
  const CameraProfile camera = SrgbCameraProfile();
  const CameraDecoder decoder(camera, 65535);
  const Vec3 white{95.047, 100.0, 108.883};
  FrameNoise noise;
  noise.sigma_dn = {40.0, 40.0, 40.0};
  noise.pairs = {1, 1, 1};
  std::mt19937_64 rng(8);
  std::normal_distribution<double> e(0, 40.0);
  for (const std::array<std::uint16_t, 3>& rgb : {std::array<std::uint16_t, 3>{30000, 20000, 12000},
                                                  std::array<std::uint16_t, 3>{8000, 26000, 40000}}) {
    const double gain = 1.1;
    const Vec3 lab0 = XyzImageToLab(decoder.Xyz(rgb[0], rgb[1], rgb[2]), gain, white);
    double sum = 0;
    const int n = 4000;
    for (int i = 0; i < n; ++i) {
      std::array<std::uint16_t, 3> v;
      for (int c = 0; c < 3; ++c) v[c] = static_cast<std::uint16_t>(std::lround(rgb[c] + e(rng)));
      const double d = DeltaE2000(XyzImageToLab(decoder.Xyz(v[0], v[1], v[2]), gain, white), lab0);
      sum += d * d;
    }
    const double predicted = PredictedDeltaE00Noise(rgb, noise, decoder, gain, white);
    EXPECT_NEAR(predicted / std::sqrt(sum / n), 1.0, 0.05) << rgb[0];
  }
}

}  // namespace
}  // namespace filmcolor
