#include "invert/homogeneity.h"

#include <cmath>

#include "common/core/errors.h"
#include "common/core/statistics.h"

namespace filmcolor {

Homogeneity TestHomogeneity(const std::vector<std::string>& parameters,
                            const std::vector<std::vector<GlobalEstimate>>& estimates, double level) {
  FILMCOLOR_CHECK(parameters.size() == estimates.size());
  FILMCOLOR_CHECK(level > 0 && level < 1);
  Homogeneity h;
  h.level = level;
  for (std::size_t g = 0; g < parameters.size(); ++g) {
    std::vector<std::pair<double, double>> xv;  // (value, variance)
    for (const GlobalEstimate& e : estimates[g]) {
      const double v = e.standard_error * e.standard_error + e.resolution * e.resolution +
                       e.noise_bias_error * e.noise_bias_error;
      if (std::isfinite(e.value) && std::isfinite(v) && v > 0) xv.emplace_back(e.value, v);
    }
    if (xv.size() < 2) continue;
    HomogeneityTest t;
    t.parameter = parameters[g];
    t.frames = xv.size();
    double sw = 0, swx = 0;
    for (const auto& [x, v] : xv) {
      sw += 1 / v;
      swx += x / v;
    }
    t.weighted_mean = swx / sw;
    for (const auto& [x, v] : xv) t.chi_square += (x - t.weighted_mean) * (x - t.weighted_mean) / v;
    t.degrees_of_freedom = static_cast<double>(xv.size() - 1);
    t.p_value = ChiSquareSurvival(t.chi_square, t.degrees_of_freedom);
    h.tests.push_back(t);
  }
  h.per_test_level = h.tests.empty() ? level : level / static_cast<double>(h.tests.size());
  for (HomogeneityTest& t : h.tests) {
    t.rejected = t.p_value < h.per_test_level;
    h.frames_not_one_sample = h.frames_not_one_sample || t.rejected;
  }
  return h;
}

}  // namespace filmcolor
