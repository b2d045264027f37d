// The table-like Lab point set the search benchmarks share (no physics):
// axes [iD0][iθ][iα]; D = D0 + 200 nm · tan θ sets a colour on a spiral in
// (a*, b*); α scales XYZ by cos(θ)^α toward black; θ = 0 repeats over α.
// (tests/test_node_search.cpp builds the same set for itself.)
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "common/colour/colour.h"
#include "invert/global_fit.h"

namespace filmcolor {

inline SliceNodes TableLikePoints(std::size_t n_d0, std::size_t n_theta, std::size_t n_alpha) {
  constexpr double kPi = 3.14159265358979323846;
  const Vec3 white = SrgbWhiteXyz();
  SliceNodes s;
  s.lab.reserve(3 * n_d0 * n_theta * n_alpha);
  for (std::size_t i = 0; i < n_d0; ++i) {
    const double D0 = 98.0 + 40.0 * static_cast<double>(i) / static_cast<double>(n_d0 - 1);
    for (std::size_t j = 0; j < n_theta; ++j) {
      const double theta = (-12.0 + 24.0 * static_cast<double>(j) / static_cast<double>(n_theta - 1)) * (kPi / 180.0);
      const double D = D0 + 200.0 * std::tan(theta);
      const double phi = 2.0 * kPi * D / 90.0;
      const double C = 15.0 + 35.0 * std::clamp((D - 40.0) / 160.0, 0.0, 1.0);
      const double L0 = 55.0 + 12.0 * std::sin(2.0 * kPi * D / 140.0);
      const Vec3 xyz0 = LabToXyz({L0, C * std::cos(phi), C * std::sin(phi)}, white);
      for (std::size_t k = 0; k < n_alpha; ++k) {
        const double w = std::pow(std::cos(theta), 2.0 * static_cast<double>(k));
        const Vec3 lab = XyzToLab({w * xyz0[0], w * xyz0[1], w * xyz0[2]}, white);
        for (int c = 0; c < 3; ++c) s.lab.push_back(static_cast<float>(lab[c]));
        s.nodes.push_back(static_cast<std::uint32_t>((i * n_theta + j) * n_alpha + k));
      }
    }
  }
  return s;
}

}  // namespace filmcolor
