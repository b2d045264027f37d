// The frame noise estimator and the predicted ΔE00 of noise
// (invert/noise_model.h), against frames of known noise and a Monte Carlo.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <vector>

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

// The tolerance of an estimate from n kept runs: 4 standard errors, the
// standard error 1/√n of σ.  For white noise E[d²] = 2σ², Var(d²) = 8σ⁴,
// and the squares of neighbouring differences along a line correlate 1/4,
// so Var(mean d²) ≈ 1.5 · 8σ⁴/n and σ ∝ √(mean d²) has a relative SE of
// √(12/n)/2 = 0.87/√n, rounded up to 1/√n for the truncation's lost tails.
double Tolerance(std::size_t kept) { return 4.0 / std::sqrt(static_cast<double>(kept)); }

// Voronoi cells about 4 px across, as lutgen scene draws its grains:
// size²/16 seeds uniform over the frame (Poisson), each point of the plane
// the colour (40–200 per channel) of its nearest seed, found among 4-px
// buckets ring by ring.
class Cells {
 public:
  Cells(int size, std::uint64_t seed) : buckets_(size / 4) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> where(0, size), colour(40, 200);
    bucket_.resize(static_cast<std::size_t>(buckets_) * buckets_);
    for (int i = 0; i < size * size / 16; ++i) {
      const double x = where(rng), y = where(rng);
      seeds_.push_back({x, y});
      colours_.push_back({colour(rng), colour(rng), colour(rng)});
      bucket_[static_cast<std::size_t>(std::min(buckets_ - 1, static_cast<int>(y / 4))) * buckets_ +
              std::min(buckets_ - 1, static_cast<int>(x / 4))]
          .push_back(seeds_.size() - 1);
    }
  }
  const std::array<double, 3>& At(double x, double y) const {
    const int bx = std::clamp(static_cast<int>(x / 4), 0, buckets_ - 1);
    const int by = std::clamp(static_cast<int>(y / 4), 0, buckets_ - 1);
    double best = 1e300;
    std::size_t which = 0;
    for (int ring = 0; ring < buckets_; ++ring) {
      for (int j = by - ring; j <= by + ring; ++j)
        for (int i = bx - ring; i <= bx + ring; ++i) {
          if (std::max(std::abs(i - bx), std::abs(j - by)) != ring || i < 0 || j < 0 || i >= buckets_ || j >= buckets_)
            continue;
          for (std::size_t k : bucket_[static_cast<std::size_t>(j) * buckets_ + i]) {
            const double d = (seeds_[k][0] - x) * (seeds_[k][0] - x) + (seeds_[k][1] - y) * (seeds_[k][1] - y);
            if (d < best) best = d, which = k;
          }
        }
      // Every bucket of the next ring is at least 4 · ring px away.
      if (best <= 16.0 * ring * ring) break;
    }
    return colours_[which];
  }

 private:
  int buckets_;
  std::vector<std::array<double, 2>> seeds_;
  std::vector<std::array<double, 3>> colours_;
  std::vector<std::vector<std::size_t>> bucket_;
};

// The cells through a disc PSF of radius `radius` px: rendered at 4 × 4
// points per pixel, each the mean colour over the points within the disc
// around it (edges clamped), then each pixel the mean of its 16.
std::vector<double> BlurredCells(const Cells& cells, int size, double radius) {
  const int ss = 4, n = size * ss;
  std::vector<double> fine(static_cast<std::size_t>(n) * n * 3);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const auto& c = cells.At((x + 0.5) / ss, (y + 0.5) / ss);
      for (int k = 0; k < 3; ++k) fine[(static_cast<std::size_t>(y) * n + x) * 3 + k] = c[k];
    }
  std::vector<std::array<int, 2>> disc;
  const int r = static_cast<int>(std::ceil(radius * ss));
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx)
      if (dx * dx + dy * dy <= radius * ss * radius * ss) disc.push_back({dx, dy});
  std::vector<double> out(static_cast<std::size_t>(size) * size * 3, 0.0);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x)
      for (const auto& o : disc) {
        const int u = std::clamp(x + o[0], 0, n - 1), v = std::clamp(y + o[1], 0, n - 1);
        for (int k = 0; k < 3; ++k)
          out[(static_cast<std::size_t>(y / ss) * size + x / ss) * 3 + k] +=
              fine[(static_cast<std::size_t>(v) * n + u) * 3 + k];
      }
  for (double& v : out) v /= static_cast<double>(ss * ss * disc.size());
  return out;
}

// White Gaussian noise on 8-bit frames: each channel's estimate within
// Tolerance(kept) of `bias` times the codes' noise.
void ExpectTheCodesNoise(const FrameNoise& n, double sigma, const char* what, double bias = 1.0) {
  ASSERT_TRUE(n.estimated()) << what;
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(n.sigma_dn[c] / CodeNoise(sigma), bias, Tolerance(n.pairs[c]))
        << what << " channel " << c << ": " << n.sigma_dn[c] << " from " << n.pairs[c] << " runs";
}

TEST(FrameNoise, FlatFrameRampAndCellsGiveTheNoise) {
  const double sigma = 2.0;  // 2 DN: quantisation is a small part of it
  // (a) flat.
  ExpectTheCodesNoise(EstimateFrameNoise(NoisyFrame(512, 512, 8, sigma, 31, [](int, int, int c) { return 80.0 + 40 * c; }), {}),
                      sigma, "flat");
  // (b) a linear ramp of 0.3 code per pixel along x and 0.2 along y (an
  // uneven light; it adds g²/2 = 0.02 code² to σ² along x).
  ExpectTheCodesNoise(EstimateFrameNoise(NoisyFrame(512, 512, 8, sigma, 32,
                                                    [](int x, int y, int c) { return 20.0 + 0.3 * x + 0.2 * y + 10 * c; }),
                                         {}),
                      sigma, "ramp");
  // (c) cells about 4 px across, each pixel its centre's cell.
  const Cells cells(512, 33);
  ExpectTheCodesNoise(
      EstimateFrameNoise(NoisyFrame(512, 512, 8, sigma, 34, [&](int x, int y, int c) { return cells.At(x + 0.5, y + 0.5)[c]; }),
                         {}),
      sigma, "cells");
}

TEST(FrameNoise, CellsThroughADiscDefocusGiveTheNoise) {
  // (d) the cells through a 1 px disc: 84 % of the pixels are mixed, and
  // first differences over every pair read about 10 σ at 1 DN.  The weakly
  // mixed pixels (their centre 1–1.5 px from a boundary) move every channel
  // by less than the selection's limit and pass it, so the estimate is high
  // by a few per cent (measured 2.8–6.3 % at 1 DN, 5.0–6.9 % at 2 DN): each
  // channel within Tolerance(kept) of 1.05 times the codes' noise.
  const Cells cells(512, 33);
  const std::vector<double> blurred = BlurredCells(cells, 512, 1.0);
  for (const double sigma : {1.0, 2.0}) {
    const RgbImage im = NoisyFrame(512, 512, 8, sigma, 35, [&](int x, int y, int c) {
      return blurred[(static_cast<std::size_t>(y) * 512 + x) * 3 + static_cast<std::size_t>(c)];
    });
    ExpectTheCodesNoise(EstimateFrameNoise(im, {}), sigma, "defocused cells", 1.05);
  }
}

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
  // neighbour differences, reports less than the per-pixel SD.  Each
  // channel's noise is its own (noise shared between channels is the next
  // test's limit).
  const int w = 256, h = 256;
  std::mt19937_64 rng(6);
  std::normal_distribution<double> white(0, 3.0);
  std::array<std::vector<double>, 3> blurred;
  for (auto& b : blurred) {
    std::vector<double> raw(static_cast<std::size_t>(w) * h);
    for (double& v : raw) v = white(rng);
    b.assign(raw.size(), 0.0);
    for (int y = 1; y + 1 < h; ++y)
      for (int x = 1; x + 1 < w; ++x) {
        double s = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) s += raw[static_cast<std::size_t>(y + dy) * w + x + dx];
        b[static_cast<std::size_t>(y) * w + x] = s / 9.0 * 3.0;  // per-pixel SD 3 · 3/9 · 3 = 3
      }
  }
  const RgbImage im = NoisyFrame(w, h, 16, 0.0, 7, [&](int x, int y, int c) {
    return 30000.0 + 100.0 * blurred[static_cast<std::size_t>(c)][static_cast<std::size_t>(y) * w + x];
  });
  const FrameNoise n = EstimateFrameNoise(im, {});
  ASSERT_TRUE(n.estimated());
  for (int c = 0; c < 3; ++c) EXPECT_LT(n.sigma_dn[c], 0.8 * 300.0) << c;
}

TEST(FrameNoise, NoiseBelowAThirdOfACodeIsUnderestimatedAsDocumented) {
  // 8-bit noise of SD 0.3 code: most differences are 0 and the estimate
  // reads about 0.7 of the codes' noise √(σ² + 1/12); at 0.2 it is the
  // floor, 0.25 code on the differences (σ = 0.25/√2).  At 0.7 it holds
  // (FlatFrameGivesTheNoiseOfTheCodes).
  for (const double sigma : {0.2, 0.3}) {
    const FrameNoise n =
        EstimateFrameNoise(NoisyFrame(256, 256, 8, sigma, 41, [](int, int, int c) { return 90.0 + 30 * c; }), {});
    ASSERT_TRUE(n.estimated());
    for (int c = 0; c < 3; ++c) {
      const double ratio = n.sigma_dn[c] / CodeNoise(sigma);
      if (sigma == 0.2) EXPECT_NEAR(n.sigma_dn[c], 0.25 / std::sqrt(2.0), 1e-9) << c;
      else {
        EXPECT_GT(ratio, 0.6) << c;
        EXPECT_LT(ratio, 0.8) << c;
      }
    }
  }
}

TEST(FrameNoise, NoiseSharedBetweenChannelsIsUnderestimatedAsDocumented) {
  // 16-bit noise of SD 30 with correlation ρ between every two channels
  // (a colour matrix after the sensor): the runs chosen as flat in the other
  // channels are then quiet in this one too.  ρ = 0 is unbiased; ρ = 0.5
  // reads about 10 % low; identical channels keep next to no run.
  for (const double rho : {0.0, 0.5, 1.0}) {
    std::mt19937_64 rng(21);
    std::normal_distribution<double> z(0, 1);
    RgbImage im;
    im.width = im.height = 256;
    im.bits = 16;
    im.rgb.resize(256 * 256 * 3);
    for (std::size_t p = 0; p < 256 * 256; ++p) {
      const double shared = z(rng);
      for (std::size_t c = 0; c < 3; ++c)
        im.rgb[3 * p + c] = static_cast<std::uint16_t>(
            std::lround(30000.0 + 30.0 * (std::sqrt(rho) * shared + std::sqrt(1 - rho) * z(rng))));
    }
    const FrameNoise n = EstimateFrameNoise(im, {});
    if (rho == 1.0) {
      EXPECT_FALSE(n.estimated()) << n.pairs[0];
      continue;
    }
    ASSERT_TRUE(n.estimated());
    for (int c = 0; c < 3; ++c) {
      const double ratio = n.sigma_dn[c] / CodeNoise(30.0);
      if (rho == 0.0) EXPECT_NEAR(ratio, 1.0, 0.02) << c;
      else {
        EXPECT_GT(ratio, 0.85) << c;
        EXPECT_LT(ratio, 0.95) << c;
      }
    }
  }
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
