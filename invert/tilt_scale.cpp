#include "invert/tilt_scale.h"

#include <cmath>
#include <limits>
#include <utility>
#include <vector>
#include <algorithm>

#include "common/core/dense_linear.h"
#include "common/core/stencil.h"
#include "common/core/units.h"
#include "common/core/errors.h"
#include "common/core/text.h"
#include "invert/height_analysis.h"
#include "invert/quantities.h"

namespace filmcolor {

namespace {

// The file comment's SD of the plane's tilt under the map's quantisation.
double PlaneTiltQuantisationSdDeg(const HeightMap& heights, const RasterPlane& plane, double step_nm,
                                  double pixel_size_nm) {
  if (!std::isfinite(step_nm) || step_nm <= 0) return 0;
  const int W = heights.width, H = heights.height;
  const std::size_t n = heights.height_nm.size();
  const double xc = 0.5 * (W - 1), yc = 0.5 * (H - 1);
  // XᵀX in centred coordinates, and per region of equal stored height
  // (4-connected flood fill) its sum of (1, u, v).
  std::vector<double> normal(9, 0.0), meat(9, 0.0);
  std::vector<char> seen(n, 0);
  std::vector<std::size_t> stack;
  for (std::size_t start = 0; start < n; ++start) {
    const float h0 = heights.height_nm[start];
    if (seen[start] || !std::isfinite(h0)) continue;
    double s[3] = {0, 0, 0};
    seen[start] = 1;
    stack.assign(1, start);
    while (!stack.empty()) {
      const std::size_t i = stack.back();
      stack.pop_back();
      const int x = static_cast<int>(i % static_cast<std::size_t>(W)), y = static_cast<int>(i / static_cast<std::size_t>(W));
      const double row[3] = {1.0, x - xc, y - yc};
      for (std::size_t a = 0; a < 3; ++a) {
        s[a] += row[a];
        for (std::size_t b = 0; b < 3; ++b) normal[a * 3 + b] += row[a] * row[b];
      }
      const auto visit = [&](int xx, int yy) {
        if (xx < 0 || yy < 0 || xx >= W || yy >= H) return;
        const std::size_t j = static_cast<std::size_t>(yy) * static_cast<std::size_t>(W) + static_cast<std::size_t>(xx);
        if (!seen[j] && heights.height_nm[j] == h0) {
          seen[j] = 1;
          stack.push_back(j);
        }
      };
      visit(x - 1, y);
      visit(x + 1, y);
      visit(x, y - 1);
      visit(x, y + 1);
    }
    for (std::size_t a = 0; a < 3; ++a)
      for (std::size_t b = 0; b < 3; ++b) meat[a * 3 + b] += s[a] * s[b];
  }
  const std::vector<double> inverse = InverseSpd(normal, 3);
  if (inverse.empty()) return 0;
  // The slopes' 2 × 2 covariance: rows and columns 1, 2 of the sandwich.
  const auto sandwich = [&](std::size_t a, std::size_t b) {
    double v = 0;
    for (std::size_t k = 0; k < 3; ++k)
      for (std::size_t l = 0; l < 3; ++l) v += inverse[a * 3 + k] * meat[k * 3 + l] * inverse[l * 3 + b];
    return v * step_nm * step_nm / 12.0;
  };
  const double slope = std::hypot(plane.b, plane.c);
  double var = 0;
  if (slope > 0) {
    const double ub = plane.b / slope, uc = plane.c / slope;
    var = ub * ub * sandwich(1, 1) + 2 * ub * uc * sandwich(1, 2) + uc * uc * sandwich(2, 2);
  } else {
    var = 0.5 * (sandwich(1, 1) + sandwich(2, 2));
  }
  // d atan(s/p)/ds = p / (p² + s²) (per nm of height per pixel).
  const double dtilt = pixel_size_nm / (pixel_size_nm * pixel_size_nm + slope * slope);
  return RadToDeg(std::sqrt(std::max(var, 0.0)) * dtilt);
}

}  // namespace

TiltScaleCheck CheckTiltScale(const HeightMap& heights, double pixel_size_nm, const std::vector<float>& theta_m_deg,
                              const std::vector<std::uint8_t>& answered) {
  TiltScaleCheck c;
  const int W = heights.width, H = heights.height;
  const auto at = [&](int x, int y) {
    return static_cast<double>(heights.height_nm[static_cast<std::size_t>(y) * static_cast<std::size_t>(W) +
                                                 static_cast<std::size_t>(x)]);
  };
  // The best-fit plane h = a + b x + c y (pixel coordinates), and the
  // smallest non-zero height step between neighbours.
  const RasterPlane plane = FitRasterPlane(W, H, heights.height_nm.data());
  if (!plane.valid) return c;
  double step = std::numeric_limits<double>::infinity();
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      for (const auto& [dx, dy] : {std::pair{1, 0}, std::pair{0, 1}}) {
        if (x + dx >= W || y + dy >= H) continue;
        const double d = std::abs(at(x + dx, y + dy) - at(x, y));
        if (d > 0 && std::isfinite(d)) step = std::min(step, d);
      }
  c.specimen_tilt_deg = RadToDeg(std::atan(std::hypot(plane.b, plane.c) / pixel_size_nm));
  // The plane's normal ∝ (−b, −c, p) leans towards the azimuth atan2(−c, −b).
  if (plane.b != 0 || plane.c != 0) c.specimen_tilt_direction_deg = RadToDeg(std::atan2(-plane.c, -plane.b));
  c.specimen_tilt_quantisation_sd_deg = PlaneTiltQuantisationSdDeg(heights, plane, step, pixel_size_nm);
  HeightMap detrended = heights;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      float& h = detrended.height_nm[static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x)];
      h = static_cast<float>(h - plane.At(x, y));
    }
  const NormalMap normals = ComputeNormals(detrended, pixel_size_nm);
  // Sums for the RMS values and for the Pearson correlation of |θm| with
  // the map's tilt (two-pass free: the moments are of degrees, where
  // cancellation is no concern).
  double sum_theta = 0, sum_tilt = 0, sum_abs = 0, sum_t = 0, sum_abs_t = 0;
  for (std::size_t i = 0; i < normals.tilt_deg.size(); ++i) {
    const double tilt = normals.tilt_deg[i], theta = theta_m_deg[i];
    if (!answered[i] || !std::isfinite(tilt) || !std::isfinite(theta)) continue;
    sum_theta += theta * theta;
    sum_tilt += tilt * tilt;
    sum_abs += std::abs(theta);
    sum_t += tilt;
    sum_abs_t += std::abs(theta) * tilt;
    ++c.pixels;
  }
  if (c.pixels == 0) return c;
  const double n = static_cast<double>(c.pixels);
  c.colour_theta_rms_deg = std::sqrt(sum_theta / n);
  c.height_tilt_rms_deg = std::sqrt(sum_tilt / n);
  const double cov = sum_abs_t / n - (sum_abs / n) * (sum_t / n);
  const double var_abs = sum_theta / n - (sum_abs / n) * (sum_abs / n), var_t = sum_tilt / n - (sum_t / n) * (sum_t / n);
  if (var_abs > 0 && var_t > 0) c.correlation = cov / std::sqrt(var_abs * var_t);
  c.ratio = c.height_tilt_rms_deg > 0 ? c.colour_theta_rms_deg / c.height_tilt_rms_deg
                                      : std::numeric_limits<double>::quiet_NaN();
  if (std::isfinite(step)) c.height_tilt_resolution_deg = RadToDeg(std::atan(step / (2 * pixel_size_nm)));
  c.map_resolves_tilts = std::isfinite(c.height_tilt_resolution_deg) &&
                         c.height_tilt_resolution_deg <= c.height_tilt_rms_deg / 3;
  return c;
}

double FacetLengthFromTiltScale(const TiltScaleCheck& c, double table_facet_length_nm) {
  const char* q = inversion_quantity::kTiltScaleFromHeight;
  if (!(table_facet_length_nm > 0)) throw QuantityError(q, "the table has no facet length (L = 0)");
  if (c.pixels < kTiltScaleMinPixels)
    throw QuantityError(q, "needs at least " + std::to_string(kTiltScaleMinPixels) +
                               " answered pixels with a finite map tilt, got " + std::to_string(c.pixels));
  if (!c.map_resolves_tilts)
    throw QuantityError(q, "the height map's tilt resolution (" + FormatNumber(c.height_tilt_resolution_deg) +
                               " deg, atan(height step / (2 x pixel pitch))) exceeds a third of its RMS tilt (" +
                               FormatNumber(c.height_tilt_rms_deg) +
                               " deg): its tilts are mostly its quantisation; expected a finer height step");
  if (!(c.correlation >= kTiltScaleMinCorrelation))
    throw QuantityError(q, "the colour's |theta_m| and the height map's tilt agree pixel by pixel with a correlation "
                               "of " + FormatNumber(c.correlation, 3) + "; expected at least " +
                               FormatNumber(kTiltScaleMinCorrelation) +
                               " (the map must see the colour's own facets, which a map of the macro relief does not)");
  if (!(c.ratio >= kTiltScaleMinRatio && c.ratio <= kTiltScaleMaxRatio))
    throw QuantityError(q, "the colour's theta_m RMS over the map's tilt RMS is " + FormatNumber(c.ratio) +
                               "; expected " + FormatNumber(kTiltScaleMinRatio) + " to " +
                               FormatNumber(kTiltScaleMaxRatio) + " (make a table for that facet length)");
  return table_facet_length_nm * c.ratio;
}

}  // namespace filmcolor
