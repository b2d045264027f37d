#include "invert/truth_compare.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "common/core/statistics.h"
#include "invert/camera.h"
#include "invert/inversion.h"

namespace filmcolor {

TruthComparison CompareWithTruth(const SceneTruth& truth, int full_width, int full_height, const RgbImage& image,
                                 const InversionResult& result, const Vec3& white, const CameraProfile& camera,
                                 const PixelCorrections& corrections) {
  if (truth.width != full_width || truth.height != full_height)
    throw InputError("the truth is " + std::to_string(truth.width) + " x " + std::to_string(truth.height) +
                     ", expected the image's " + std::to_string(full_width) + " x " + std::to_string(full_height));
  const auto gain = truth.number_attrs.find("gain");
  if (gain == truth.number_attrs.end()) throw InputError("the truth has no root attribute `gain`");
  const double truth_gain = gain->second;
  const std::vector<float>& theta = truth.theta_m_deg;
  const std::vector<float>& thickness = truth.thickness_nm;
  const std::vector<std::uint8_t>& mask = truth.mask;
  const std::vector<float>& xyz = truth.xyz_model;
  const bool has_xyz = !xyz.empty();

  TruthComparison c;
  const CameraDecoder decoder(camera, image.max_code());
  std::vector<double> theta_err, d_err;
  double floor_sum = 0, abs_sq = 0, unamb_theta_sq = 0, unamb_d_sq = 0;
  for (int y = 0; y < result.height; ++y)
    for (int x = 0; x < result.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * result.width + x;
      const std::size_t t = static_cast<std::size_t>(y + result.region.y) * full_width + (x + result.region.x);
      if (!HasAnswer(result.mask[i]) || mask[t] != 0) continue;
      theta_err.push_back(std::abs(static_cast<double>(result.theta_m_deg[i]) - theta[t]));
      d_err.push_back(std::abs(static_cast<double>(result.thickness_nm[i]) - thickness[t]));
      const double abs_err = std::abs(std::abs(static_cast<double>(result.theta_m_deg[i])) - std::abs(theta[t]));
      abs_sq += abs_err * abs_err;
      if (result.mask[i] == kMaskValid) {
        ++c.unambiguous_pixels;
        unamb_theta_sq += theta_err.back() * theta_err.back();
        unamb_d_sq += d_err.back() * d_err.back();
      }
      if (has_xyz) {
        const Vec3 truth_lab = XyzToLab({xyz[t * 3], xyz[t * 3 + 1], xyz[t * 3 + 2]}, white);
        const Vec3 pixel_lab =
            XyzImageToLab(corrections.any() ? decoder.Xyz(image.rgb[i * 3], image.rgb[i * 3 + 1],
                                                          image.rgb[i * 3 + 2], corrections.At(i))
                                            : decoder.Xyz(image.rgb[i * 3], image.rgb[i * 3 + 1], image.rgb[i * 3 + 2]),
                          truth_gain, white);
        floor_sum += DeltaE2000(truth_lab, pixel_lab);
      }
    }
  c.compared_pixels = theta_err.size();
  if (c.compared_pixels == 0) throw InputError("no pixel is valid in both the result and the truth");
  double st = 0, sd = 0;
  for (std::size_t k = 0; k < theta_err.size(); ++k) {
    st += theta_err[k] * theta_err[k];
    sd += d_err[k] * d_err[k];
    c.theta_max_deg = std::max(c.theta_max_deg, theta_err[k]);
  }
  const double n = static_cast<double>(c.compared_pixels);
  c.theta_rms_deg = std::sqrt(st / n);
  c.d_rms_nm = std::sqrt(sd / n);
  c.abs_theta_rms_deg = std::sqrt(abs_sq / n);
  if (c.unambiguous_pixels) {
    c.theta_rms_unambiguous_deg = std::sqrt(unamb_theta_sq / static_cast<double>(c.unambiguous_pixels));
    c.d_rms_unambiguous_nm = std::sqrt(unamb_d_sq / static_cast<double>(c.unambiguous_pixels));
  }
  c.theta_p95_deg = Percentile(theta_err, 0.95);
  c.d_p95_nm = Percentile(d_err, 0.95);
  c.noise_floor_de00 = has_xyz ? floor_sum / n : std::numeric_limits<double>::quiet_NaN();
  return c;
}

}  // namespace filmcolor
