#include "invert/model_check.h"

#include <cmath>

#include "common/core/errors.h"

namespace filmcolor {

void CheckModelCheckOptions(const ModelCheckOptions& o) {
  if (!(o.outlier_k > 0)) throw InputError("outlier threshold k: expected a number > 0 (infinity: no outlier mask)");
  if (!(o.outlier_grow_k > 0) || (std::isfinite(o.outlier_grow_k) && !(o.outlier_grow_k <= o.outlier_k)))
    throw InputError("outlier growth threshold: expected a number > 0 and at most the outlier threshold k "
                     "(infinity: no growth)");
  if (!(o.mismatch_ratio > 1) || !std::isfinite(o.mismatch_ratio))
    throw InputError("model-mismatch ratio: expected a finite number > 1");
}

ModelCheck CheckModel(const std::vector<float>& delta_e00, const std::vector<float>& predicted_rms_de00,
                      const std::vector<double>& weight, const std::vector<std::uint8_t>& answered,
                      const ModelCheckOptions& o, std::vector<std::uint8_t>& outlier) {
  ModelCheck c;
  c.ran = true;
  c.outlier_k = o.outlier_k;
  c.outlier_grow_k = o.outlier_grow_k;
  c.mismatch_ratio_limit = o.mismatch_ratio;
  const std::size_t n = delta_e00.size();
  outlier.assign(n, 0);
  double checked = 0, unpredicted = 0, outliers = 0, sum_r2 = 0, sum_p2 = 0, kept = 0;
  for (std::size_t q = 0; q < n; ++q) {
    if (!answered[q]) continue;
    const double w = weight[q], r = delta_e00[q], p = predicted_rms_de00[q];
    if (!(p > 0) || !std::isfinite(p) || !std::isfinite(r)) {
      unpredicted += w;
      continue;
    }
    checked += w;
    if (r > o.outlier_k * p) {
      outlier[q] = 1;
      outliers += w;
      continue;
    }
    sum_r2 += w * r * r;
    sum_p2 += w * p * p;
    kept += w;
  }
  c.checked_pixels = static_cast<std::size_t>(checked);
  c.unpredicted_pixels = static_cast<std::size_t>(unpredicted);
  c.outlier_pixels = static_cast<std::size_t>(outliers);
  if (kept > 0) {
    c.residual_rms_de00 = std::sqrt(sum_r2 / kept);
    c.predicted_rms_de00 = std::sqrt(sum_p2 / kept);
    c.residual_ratio = c.predicted_rms_de00 > 0 ? c.residual_rms_de00 / c.predicted_rms_de00 : 0;
  }
  c.model_mismatch = c.residual_ratio > o.mismatch_ratio;
  return c;
}

}  // namespace filmcolor
