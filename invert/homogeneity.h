// Are the frames of a batch one sample?  A χ² homogeneity test of each
// global's per-frame estimates about their precision-weighted mean
// (Cochran 1954): with estimates x_k of variance v_k,
//
//   m = Σ x_k / v_k / Σ 1 / v_k,   χ² = Σ (x_k − m)² / v_k,   K − 1 degrees of freedom,
//
// v_k = SE_k² + resolution_k² + e_k²: the frame's sandwich standard error,
// its systematic resolution (joint_fit.h, step 3), so that frames whose
// error is systematic (nearly noise-free 16-bit frames) are not declared
// different for it, and the error of its noise-bias correction as an SD
// (NoiseBiasError, joint_fit.h; 0 where not corrected), which differs from
// frame to frame with the correction's own draws.  Each global is tested at level / G (Bonferroni over
// the G globals tested); any rejection flags frames_not_one_sample, which
// --shared-globals assumes away.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace filmcolor {

struct GlobalEstimate {
  double value = 0, standard_error = 0, resolution = 0, noise_bias_error = 0;
};

struct HomogeneityTest {
  std::string parameter;
  std::size_t frames = 0;
  double weighted_mean = 0, chi_square = 0, degrees_of_freedom = 0, p_value = 1;
  bool rejected = false;
};

struct Homogeneity {
  double level = 0.01, per_test_level = 0.01;
  std::vector<HomogeneityTest> tests;  // globals with at least two frames of finite, positive variance
  bool frames_not_one_sample = false;
};

// `estimates[g]` are the frames' estimates of global `parameters[g]`;
// frames without a finite value or variance are left out of that global.
Homogeneity TestHomogeneity(const std::vector<std::string>& parameters,
                            const std::vector<std::vector<GlobalEstimate>>& estimates, double level = 0.01);

}  // namespace filmcolor
