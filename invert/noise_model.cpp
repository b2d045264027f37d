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
  // First differences of horizontal and vertical neighbours.
  std::array<std::vector<float>, 3> diff;
  const auto add = [&](std::size_t p, std::size_t q) {
    if (!usable(p) || !usable(q)) return;
    for (std::size_t c = 0; c < 3; ++c)
      diff[c].push_back(static_cast<float>(static_cast<double>(image.rgb[3 * q + c]) - image.rgb[3 * p + c]));
  };
  // Every row_step-th row (about kNoisePairs pairs a channel at most).
  const std::size_t pairs_all = 2 * image.pixel_count();
  const int row_step = static_cast<int>(std::max<std::size_t>(1, (pairs_all + kNoisePairs - 1) / kNoisePairs));
  for (auto& d : diff) d.reserve(std::min(pairs_all, 2 * kNoisePairs));
  for (int y = 0; y < h; y += row_step)
    for (int x = 0; x < w; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      if (x + 1 < w) add(p, p + 1);
      if (y + 1 < h) add(p, p + static_cast<std::size_t>(w));
    }
  // The truncated normal's variance at ±k σ, as a share of σ²:
  // 1 − 2kφ(k)/(2Φ(k) − 1).
  const double k = kNoiseCutSd;
  const double phi = std::exp(-0.5 * k * k) / std::sqrt(2 * 3.14159265358979323846);
  const double kept_share = 1 - 2 * k * phi / std::erf(k / std::sqrt(2.0));
  FrameNoise n;
  for (std::size_t c = 0; c < 3; ++c) {
    std::vector<float>& v = diff[c];
    if (v.empty()) continue;
    std::vector<float> magnitude(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) magnitude[i] = std::abs(v[i]);
    double scale = std::max(0.5, 1.4826 * Percentile(magnitude, 0.5));
    std::size_t kept = 0;
    for (int iteration = 0; iteration < 20; ++iteration) {
      double sum = 0;
      kept = 0;
      for (float x : v)
        if (std::abs(x) <= k * scale) {
          sum += static_cast<double>(x) * x;
          ++kept;
        }
      const double next = kept > 0 ? std::sqrt(sum / static_cast<double>(kept) / kept_share) : 0.0;
      const bool converged = std::abs(next - scale) <= 1e-4 * scale;
      scale = std::max(next, 0.25);
      if (converged) break;
    }
    n.pairs[c] = kept;
    n.rejected[c] = v.size() - kept;
    n.sigma_dn[c] = kept > 0 ? scale / std::sqrt(2.0) : std::nan("");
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
