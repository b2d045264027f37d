#include "lutgen/chart_scene.h"

#include <algorithm>
#include <cmath>

#include "common/core/errors.h"
#include "common/core/text.h"
#include "lutgen/scene.h"

namespace filmcolor {
namespace {

constexpr std::uint64_t kChartNoiseStream = 0x6368617274000003ull;  // camera noise of the chart image

void Require(bool ok, const std::string& quantity, const std::string& expected, double got) {
  if (!ok) throw QuantityError(quantity, "expected " + expected + ", got " + FormatNumber(got, 6));
}

}  // namespace

ChartScene RenderChartScene(const ColourChartReference& chart, const CieData& cie, const ChartSceneOptions& o) {
  Require(o.patch_px >= 4 && o.patch_px <= 1024, "chart scene patch size", "4..1024 px", o.patch_px);
  Require(o.gap_px >= 0 && o.gap_px <= 1024, "chart scene patch gap", "0..1024 px", o.gap_px);
  Require(o.margin_px >= 0 && o.margin_px <= 4096, "chart scene margin", "0..4096 px", o.margin_px);
  Require(o.surround_reflectance >= 0 && o.surround_reflectance <= 1, "chart scene surround reflectance",
          "a reflectance in [0, 1]", o.surround_reflectance);
  Require(std::isfinite(o.gain) && o.gain > 0, "exposure gain g", "a finite exposure gain > 0", o.gain);
  Require(std::isfinite(o.noise_dn) && o.noise_dn >= 0, "camera noise SD", "a finite noise SD >= 0 code values",
          o.noise_dn);
  Require(o.bits == 8 || o.bits == 16, "image bit depth", "8 or 16", o.bits);
  ValidateCameraProfile(o.camera);
  FILMCOLOR_CHECK_EQ(chart.patches(), static_cast<std::size_t>(chart.rows * chart.columns));

  // The patches' XYZ on the reference's own grid (D65, CIE 1931 2°).
  const ColorimetricWeights weights = MakeColorimetricWeights(cie, chart.grid);
  ChartScene s;
  s.patch_xyz = ChartPatchXyz(chart, weights);
  const Vec3 surround = {o.surround_reflectance * weights.white_xyz[0], o.surround_reflectance * weights.white_xyz[1],
                         o.surround_reflectance * weights.white_xyz[2]};

  const int pitch = o.patch_px + o.gap_px;
  const int width = 2 * o.margin_px + chart.columns * o.patch_px + (chart.columns - 1) * o.gap_px;
  const int height = 2 * o.margin_px + chart.rows * o.patch_px + (chart.rows - 1) * o.gap_px;
  s.image.width = width;
  s.image.height = height;
  s.image.bits = o.bits;
  s.image.rgb.assign(3 * static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
  const int max_code = s.image.max_code();

  // Per patch (and the surround, index patches()): the noiseless signal V.
  const CameraEncoder camera(o.camera);
  const double to_image = 1.0 / (100.0 * o.gain);  // XYZ_image = XYZ / (100 g), as scene.h step 5
  std::vector<Vec3> signal(chart.patches() + 1);
  s.patch_clipped.assign(chart.patches(), 0);
  s.patch_below_zero.assign(chart.patches(), 0);
  for (std::size_t p = 0; p <= chart.patches(); ++p) {
    const Vec3& xyz = p < chart.patches() ? s.patch_xyz[p] : surround;
    bool converged = true;
    const Vec3 linear = camera.Linear({xyz[0] * to_image, xyz[1] * to_image, xyz[2] * to_image}, &converged);
    if (!converged)
      throw QuantityError("camera profile", "its root-polynomial model could not be inverted for the chart's colours");
    for (int c = 0; c < 3; ++c) {
      signal[p][static_cast<std::size_t>(c)] = camera.Signal(c, linear[static_cast<std::size_t>(c)]);
      if (p < chart.patches() && (linear[static_cast<std::size_t>(c)] < 0 || signal[p][static_cast<std::size_t>(c)] >= 1))
        ++s.patch_clipped[p];
      if (p < chart.patches() && linear[static_cast<std::size_t>(c)] < 0) ++s.patch_below_zero[p];
    }
  }

  // Which patch (or the surround) each pixel shows.
  const auto patch_of = [&](int x, int y) -> std::size_t {
    const int u = x - o.margin_px, v = y - o.margin_px;
    if (u < 0 || v < 0) return chart.patches();
    const int c = u / pitch, r = v / pitch;
    if (c >= chart.columns || r >= chart.rows || u - c * pitch >= o.patch_px || v - r * pitch >= o.patch_px)
      return chart.patches();
    return static_cast<std::size_t>(r * chart.columns + c);
  };
  const std::uint64_t noise_key = SplitMix64(o.seed ^ SplitMix64(kChartNoiseStream));
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
      const Vec3& v = signal[patch_of(x, y)];
      for (int c = 0; c < 3; ++c) {
        double code = v[static_cast<std::size_t>(c)] * max_code;
        if (o.noise_dn > 0) code += o.noise_dn * CounterNormal(noise_key, 3 * static_cast<std::uint64_t>(i) + c);
        s.image.rgb[3 * i + static_cast<std::size_t>(c)] =
            static_cast<std::uint16_t>(std::clamp(std::round(code), 0.0, static_cast<double>(max_code)));
      }
    }

  for (int r = 0; r < chart.rows; ++r)
    for (int c = 0; c < chart.columns; ++c)
      s.centres.push_back({o.margin_px + c * pitch + 0.5 * o.patch_px, o.margin_px + r * pitch + 0.5 * o.patch_px});
  const std::size_t last_column = static_cast<std::size_t>(chart.columns - 1);
  const std::size_t last_row_start = static_cast<std::size_t>((chart.rows - 1) * chart.columns);
  s.corners = {s.centres[0], s.centres[last_column], s.centres[last_row_start + last_column],
               s.centres[last_row_start]};
  return s;
}

}  // namespace filmcolor
