#include "invert/tilt_scale.h"

#include <cmath>

#include "common/core/dense_linear.h"
#include "common/core/units.h"
#include "invert/height_analysis.h"

namespace filmcolor {

TiltScaleCheck CheckTiltScale(const HeightMap& heights, double pixel_size_nm, const std::vector<float>& theta_m_deg,
                              const std::vector<std::uint8_t>& answered) {
  TiltScaleCheck c;
  const int W = heights.width, H = heights.height;
  const auto at = [&](int x, int y) {
    return static_cast<double>(heights.height_nm[static_cast<std::size_t>(y) * static_cast<std::size_t>(W) +
                                                 static_cast<std::size_t>(x)]);
  };
  // The best-fit plane h = a + b x + c y (pixel coordinates).
  std::vector<double> A(9, 0.0), rhs(3, 0.0);
  double step = std::numeric_limits<double>::infinity();
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double h = at(x, y);
      if (!std::isfinite(h)) continue;
      const double row[3] = {1.0, static_cast<double>(x), static_cast<double>(y)};
      for (int i = 0; i < 3; ++i) {
        rhs[static_cast<std::size_t>(i)] += row[i] * h;
        for (int k = 0; k < 3; ++k) A[static_cast<std::size_t>(i * 3 + k)] += row[i] * row[k];
      }
      for (const auto& [dx, dy] : {std::pair{1, 0}, std::pair{0, 1}}) {
        if (x + dx >= W || y + dy >= H) continue;
        const double d = std::abs(at(x + dx, y + dy) - h);
        if (d > 0 && std::isfinite(d)) step = std::min(step, d);
      }
    }
  const std::vector<double> inv = InverseSpd(A, 3);
  if (inv.empty()) return c;
  double beta[3] = {0, 0, 0};
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) beta[i] += inv[static_cast<std::size_t>(i * 3 + k)] * rhs[static_cast<std::size_t>(k)];
  c.specimen_tilt_deg = RadToDeg(std::atan(std::hypot(beta[1], beta[2]) / pixel_size_nm));
  // The plane's normal ∝ (−b, −c, p) leans towards the azimuth atan2(−c, −b).
  if (beta[1] != 0 || beta[2] != 0) c.specimen_tilt_direction_deg = RadToDeg(std::atan2(-beta[2], -beta[1]));
  HeightMap detrended = heights;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float& h = detrended.height_nm[static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x)];
      h = static_cast<float>(h - (beta[0] + beta[1] * x + beta[2] * y));
    }
  const NormalMap normals = ComputeNormals(detrended, pixel_size_nm);
  double sum_theta = 0, sum_tilt = 0;
  for (std::size_t i = 0; i < normals.tilt_deg.size(); ++i) {
    const double tilt = normals.tilt_deg[i], theta = theta_m_deg[i];
    if (!answered[i] || !std::isfinite(tilt) || !std::isfinite(theta)) continue;
    sum_theta += theta * theta;
    sum_tilt += tilt * tilt;
    ++c.pixels;
  }
  if (c.pixels == 0) return c;
  const double n = static_cast<double>(c.pixels);
  c.colour_theta_rms_deg = std::sqrt(sum_theta / n);
  c.height_tilt_rms_deg = std::sqrt(sum_tilt / n);
  c.ratio = c.height_tilt_rms_deg > 0 ? c.colour_theta_rms_deg / c.height_tilt_rms_deg
                                      : std::numeric_limits<double>::quiet_NaN();
  if (std::isfinite(step)) c.height_tilt_resolution_deg = RadToDeg(std::atan(step / (2 * pixel_size_nm)));
  c.map_resolves_tilts = std::isfinite(c.height_tilt_resolution_deg) &&
                         c.height_tilt_resolution_deg <= c.height_tilt_rms_deg / 3;
  return c;
}

}  // namespace filmcolor
