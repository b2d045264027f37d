#include "invert/noise_model.h"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "common/core/mask_codes.h"
#include "common/core/statistics.h"
#include "invert/camera.h"

namespace filmcolor {

namespace {

// The truncated normal's variance at ±k σ, as a share of σ²:
// 1 − 2kφ(k)/(2Φ(k) − 1) (Johnson, Kotz & Balakrishnan 1994, §10.1).
double TruncatedVarianceShare(double k) {
  const double phi = std::exp(-0.5 * k * k) / std::sqrt(2 * 3.14159265358979323846);
  return 1 - 2 * k * phi / std::erf(k / std::sqrt(2.0));
}

struct Core {
  double sd = std::nan("");  // of the differences (σ√2 for white noise)
  std::size_t kept = 0;
};

// The SD of the core of `v` (differences centred on 0): from the MAD's
// normal scale (Rousseeuw & Croux 1993), keep |d| ≤ k s, s² = mean(d²)/κ,
// until s settles.  s is at least 0.25 code: noise-free codes give 0
// differences, and the core would shrink to nothing.
Core TruncatedCoreSd(const std::vector<float>& v) {
  Core core;
  if (v.empty()) return core;
  const double k = kNoiseCutSd;
  std::vector<float> magnitude(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) magnitude[i] = std::abs(v[i]);
  double scale = std::max(0.5, 1.4826 * Percentile(magnitude, 0.5));
  for (int iteration = 0; iteration < 50; ++iteration) {
    // The differences are integers: keeping |d| ≤ m = ⌊k s⌋ keeps the
    // continuous differences below m + ½ before rounding, so the variance
    // share is the truncated normal's at (m + ½)/s (at k itself the
    // estimate wanders by ±1.3 % with σ between 0.7 and 2 codes).
    const double m = std::floor(k * scale + 1e-9);
    const double kept_share = TruncatedVarianceShare((m + 0.5) / scale);
    double sum = 0;
    core.kept = 0;
    for (float x : v)
      if (std::abs(x) <= m) {
        sum += static_cast<double>(x) * x;
        ++core.kept;
      }
    const double next = core.kept > 0 ? std::sqrt(sum / static_cast<double>(core.kept) / kept_share) : 0.0;
    const bool converged = std::abs(next - scale) <= 1e-4 * scale;
    scale = std::max(next, 0.25);
    if (converged) break;
  }
  core.sd = scale;
  return core;
}

// One run of four usable pixels along a row or a column: the middle pair's
// difference and the largest |difference| of its three pairs, per channel.
struct Run {
  std::array<float, 3> middle;
  std::array<float, 3> largest;
};

}  // namespace

FrameNoise EstimateFrameNoise(const RgbImage& image, const std::vector<std::uint8_t>& mask) {
  FILMCOLOR_CHECK(mask.empty() || mask.size() == image.pixel_count());
  const int w = image.width, h = image.height, max_code = image.max_code();
  const auto usable = [&](std::size_t p) {
    if (!mask.empty() && mask[p] != kMaskValid) return false;
    for (int c = 0; c < 3; ++c) {
      const int v = image.rgb[3 * p + static_cast<std::size_t>(c)];
      if (v == 0 || v == max_code) return false;
    }
    return true;
  };
  // Runs p0 p1 p2 p3 (stride 1 along a row, w down a column), all usable.
  std::vector<Run> runs;
  const auto add = [&](std::size_t p0, std::size_t stride) {
    const std::size_t p[4] = {p0, p0 + stride, p0 + 2 * stride, p0 + 3 * stride};
    for (std::size_t q : p)
      if (!usable(q)) return;
    Run r;
    for (std::size_t c = 0; c < 3; ++c) {
      float largest = 0;
      for (int i = 0; i < 3; ++i) {
        const float d = static_cast<float>(static_cast<double>(image.rgb[3 * p[i + 1] + c]) - image.rgb[3 * p[i] + c]);
        if (i == 1) r.middle[c] = d;
        largest = std::max(largest, std::abs(d));
      }
      r.largest[c] = largest;
    }
    runs.push_back(r);
  };
  // Every row_step-th row (about kNoisePairs runs a channel at most): the
  // run along the row from each pixel, and the run down its column.
  const std::size_t pairs_all = 2 * image.pixel_count();
  const int row_step = static_cast<int>(std::max<std::size_t>(1, (pairs_all + kNoisePairs - 1) / kNoisePairs));
  runs.reserve(std::min(pairs_all, 2 * kNoisePairs));
  const std::size_t stride_y = static_cast<std::size_t>(w);
  for (int y = 0; y < h; y += row_step)
    for (int x = 0; x < w; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * stride_y + static_cast<std::size_t>(x);
      if (x + 3 < w) add(p, 1);
      if (y + 3 < h) add(p, stride_y);
    }
  FrameNoise n;
  if (runs.empty()) return n;
  // The first estimate: every run's middle difference (inflated where
  // edges are many, never too small), then the channels' selections in turn
  // until no σ moves.
  std::array<double, 3> sigma{};
  std::array<Core, 3> core;
  std::vector<float> v;
  v.reserve(runs.size());
  for (std::size_t c = 0; c < 3; ++c) {
    v.clear();
    for (const Run& r : runs) v.push_back(r.middle[c]);
    core[c] = TruncatedCoreSd(v);
    sigma[c] = core[c].sd / std::sqrt(2.0);
  }
  for (int iteration = 0; iteration < 50; ++iteration) {
    std::array<double, 3> next{};
    for (std::size_t c = 0; c < 3; ++c) {
      const std::size_t a = (c + 1) % 3, b = (c + 2) % 3;
      const double limit_a = kNoiseFlatSd * std::sqrt(2.0) * sigma[a];
      const double limit_b = kNoiseFlatSd * std::sqrt(2.0) * sigma[b];
      v.clear();
      for (const Run& r : runs)
        if (r.largest[a] <= limit_a && r.largest[b] <= limit_b) v.push_back(r.middle[c]);
      core[c] = TruncatedCoreSd(v);
      next[c] = core[c].kept > 0 ? core[c].sd / std::sqrt(2.0) : std::nan("");
    }
    bool converged = true;
    for (std::size_t c = 0; c < 3; ++c)
      converged = converged && std::isfinite(next[c]) && std::abs(next[c] - sigma[c]) <= 1e-4 * sigma[c];
    sigma = next;
    if (converged || !std::isfinite(sigma[0] + sigma[1] + sigma[2])) break;
  }
  for (std::size_t c = 0; c < 3; ++c) {
    n.pairs[c] = core[c].kept;
    n.rejected[c] = runs.size() - core[c].kept;
    n.sigma_dn[c] = core[c].kept > 0 ? sigma[c] : std::nan("");
  }
  return n;
}

double PredictedDeltaE00Noise(const std::array<std::uint16_t, 3>& rgb, const FrameNoise& noise,
                              const CameraDecoder& decoder, double gain, const Vec3& white,
                              const LinearCorrection& correction) {
  const int max_code = decoder.max_code();
  double sum = 0;
  for (std::size_t c = 0; c < 3; ++c) {
    const double sigma = noise.sigma_dn[c];
    if (!std::isfinite(sigma)) return std::nan("");
    const int step = std::max(1, static_cast<int>(std::lround(sigma)));
    std::array<int, 3> lo{rgb[0], rgb[1], rgb[2]}, hi = lo;
    lo[c] = std::max(0, lo[c] - step);
    hi[c] = std::min(max_code, hi[c] + step);
    if (hi[c] == lo[c]) continue;
    const auto lab = [&](const std::array<int, 3>& v) {
      return XyzImageToLab(decoder.Xyz(static_cast<std::uint16_t>(v[0]), static_cast<std::uint16_t>(v[1]),
                                       static_cast<std::uint16_t>(v[2]), correction),
                           gain, white);
    };
    const double per_code = DeltaE2000(lab(lo), lab(hi)) / static_cast<double>(hi[c] - lo[c]);
    sum += sigma * sigma * per_code * per_code;
  }
  return std::sqrt(sum);
}

}  // namespace filmcolor
