#include "invert/clip_censoring.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "common/colour/ciede2000.h"
#include "common/colour/colour.h"
#include "common/core/errors.h"
#include "invert/camera.h"

namespace filmcolor {

ClipCensoring CensorNearClipping(const FitSample& sample, const std::vector<Vec3>& column_lab, const Vec3& white,
                                 const ClipModel& model, const CameraProfile& camera,
                                 const std::array<double, 3>& sigma_dn, double margin_sigmas) {
  const std::size_t n = sample.xyz_image.size();
  FILMCOLOR_CHECK_EQ(sample.weight.size(), n);
  ClipCensoring out;
  out.censored.assign(n, 0);
  out.margin_sigmas = margin_sigmas;
  const bool noise_known =
      std::all_of(sigma_dn.begin(), sigma_dn.end(), [](double s) { return std::isfinite(s) && s > 0; });
  if (sample.max_code <= 0 || !noise_known || column_lab.empty() || !(model.gain > 0)) return out;
  const double top = static_cast<double>(sample.max_code);
  const Vec3& w = model.white_balance;
  const bool balanced = w != Vec3{1.0, 1.0, 1.0};
  const CameraEncoder encoder(camera);
  const bool with_corrections = sample.corrections.size() == n;
  double total = 0;
  for (double v : sample.weight) total += v;
#pragma omp parallel for schedule(static)
  for (std::size_t c = 0; c < n; ++c) {
    // The colour as the fit sees it: XYZ_image = M · diag(w) · linear
    // (with the white balance), then Lab at the gain (camera.h XyzImageToLab).
    Vec3 xyz = sample.xyz_image[c];
    if (balanced) {
      const Vec3 rgb = XyzToBalanced(camera, xyz);
      xyz = BalancedToXyz(camera, {w[0] * rgb[0], w[1] * rgb[1], w[2] * rgb[2]});
    }
    const Vec3 lab = XyzImageToLab(xyz, model.gain, white);
    std::size_t best = 0;
    double best_de = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < column_lab.size(); ++j) {
      const double de = DeltaE2000(lab, column_lab[j]);
      if (de < best_de) {
        best_de = de;
        best = j;
      }
    }
    // The node back to codes: XYZ_image = XYZ_model / (100 g), linear RGB
    // by the profile's inverse (÷ w with the white balance), each channel's
    // signal V (its tone curve's inverse) × full scale.
    const Vec3 model_xyz = LabToXyz(column_lab[best], white);
    const double to_image = 1.0 / (100.0 * model.gain);
    const Vec3 linear = encoder.Linear({model_xyz[0] * to_image, model_xyz[1] * to_image, model_xyz[2] * to_image});
    bool near_clip = false;
    for (int k = 0; k < 3; ++k) {
      const auto ch = static_cast<std::size_t>(k);
      // With a flat field or dark frame the model's corrected linear value
      // is what the sensor recorded as flat · linear + dark.
      const double code = (with_corrections ? encoder.Signal(k, linear[ch] / w[ch], sample.corrections[c])
                                            : encoder.Signal(k, linear[ch] / w[ch])) *
                          top;
      const double margin = margin_sigmas * sigma_dn[ch];
      near_clip = near_clip || !(code >= margin && code <= top - margin);
    }
    out.censored[c] = near_clip ? 1 : 0;
  }
  for (std::size_t c = 0; c < n; ++c)
    if (out.censored[c]) {
      ++out.colours;
      out.pixels += sample.weight[c];
    }
  out.share = total > 0 ? out.pixels / total : 0.0;
  return out;
}

FitSample WithoutColours(const FitSample& sample, const std::vector<char>& drop) {
  const std::size_t n = sample.xyz_image.size();
  FILMCOLOR_CHECK_EQ(drop.size(), n);
  const bool with_codes = sample.codes.size() == n;
  const bool with_corrections = sample.corrections.size() == n;
  FitSample out;
  out.max_code = sample.max_code;
  out.tile_count = sample.tile_count;
  std::vector<std::uint32_t> slot(n, std::numeric_limits<std::uint32_t>::max());
  for (std::size_t c = 0; c < n; ++c) {
    if (drop[c]) continue;
    slot[c] = static_cast<std::uint32_t>(out.xyz_image.size());
    out.xyz_image.push_back(sample.xyz_image[c]);
    out.weight.push_back(sample.weight[c]);
    if (with_codes) out.codes.push_back(sample.codes[c]);
    if (with_corrections) out.corrections.push_back(sample.corrections[c]);
  }
  for (const FitSample::TileCount& t : sample.tiles)
    if (slot[t.colour] != std::numeric_limits<std::uint32_t>::max())
      out.tiles.push_back({slot[t.colour], t.tile, t.count});
  if (!with_codes) out.max_code = 0;
  return out;
}

}  // namespace filmcolor
