// The χ² homogeneity test of the frames' globals (invert/homogeneity.h)
// against its closed form and on draws of known distribution.
#include "invert/homogeneity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace filmcolor {
namespace {

TEST(Homogeneity, ClosedFormOfThreeFrames) {
  // x = 1, 2, 3 with SE 1: m = 2, χ² = 2 on 2 degrees of freedom, p = e⁻¹.
  const Homogeneity h = TestHomogeneity({"d0_nm"}, {{{1, 1, 0}, {2, 1, 0}, {3, 1, 0}}});
  ASSERT_EQ(h.tests.size(), 1u);
  EXPECT_DOUBLE_EQ(h.tests[0].weighted_mean, 2.0);
  EXPECT_DOUBLE_EQ(h.tests[0].chi_square, 2.0);
  EXPECT_DOUBLE_EQ(h.tests[0].degrees_of_freedom, 2.0);
  EXPECT_NEAR(h.tests[0].p_value, std::exp(-1.0), 1e-12);
  EXPECT_FALSE(h.frames_not_one_sample);
  // The resolution adds to each frame's variance: SE 0.6, resolution 0.8 is SE 1.
  const Homogeneity r = TestHomogeneity({"d0_nm"}, {{{1, 0.6, 0.8}, {2, 0.6, 0.8}, {3, 0.6, 0.8}}});
  EXPECT_NEAR(r.tests[0].chi_square, 2.0, 1e-12);
  // So does the noise-bias correction's error: SE 0.6, resolution 0.48,
  // correction 0.64 is SE 1 (0.36 + 0.2304 + 0.4096).
  const Homogeneity b = TestHomogeneity({"d0_nm"}, {{{1, 0.6, 0.48, 0.64}, {2, 0.6, 0.48, 0.64}, {3, 0.6, 0.48, 0.64}}});
  EXPECT_NEAR(b.tests[0].chi_square, 2.0, 1e-12);
  // Precision weights: a frame of SE 0.5 counts four times one of SE 1.
  const Homogeneity w = TestHomogeneity({"gain"}, {{{0.0, 1, 0}, {1.0, 0.5, 0}}});
  EXPECT_NEAR(w.tests[0].weighted_mean, 0.8, 1e-12);
}

TEST(Homogeneity, FalseAlarmsAtTheLevelAndBonferroniOverTheGlobals) {
  // Frames of one sample (estimates N(μ, SE²), SEs drawn per frame): the
  // per-global rejections come at about the per-test level; frames of two
  // samples 4 SE apart are flagged.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> unit(0, 1);
  std::uniform_real_distribution<double> se(0.5, 2.0);
  int alarms = 0, runs = 4000;
  for (int run = 0; run < runs; ++run) {
    std::vector<std::vector<GlobalEstimate>> e(3);
    for (auto& g : e)
      for (int k = 0; k < 6; ++k) {
        const double s = se(rng);
        g.push_back({10 + s * unit(rng), s, 0});
      }
    const Homogeneity h = TestHomogeneity({"a", "b", "c"}, e, 0.03);
    EXPECT_DOUBLE_EQ(h.per_test_level, 0.01);
    alarms += h.frames_not_one_sample;
  }
  // Three independent tests at 1 % each: 1 − 0.99³ = 2.97 %; ±4 binomial SDs.
  const double expected = runs * (1 - std::pow(0.99, 3)), sd = std::sqrt(expected * (1 - 0.0297));
  EXPECT_NEAR(alarms, expected, 4 * sd);
  std::vector<GlobalEstimate> two;
  for (int k = 0; k < 6; ++k) two.push_back({(k < 3 ? 0.0 : 4.0) + 0.3 * unit(rng), 1.0, 0});
  EXPECT_TRUE(TestHomogeneity({"d0_nm"}, {two}).frames_not_one_sample);
}

TEST(Homogeneity, FramesWithoutAVarianceAreLeftOut) {
  const double nan = std::nan("");
  const Homogeneity h = TestHomogeneity({"a", "b"}, {{{1, nan, 0}, {2, 1, 0}}, {{1, 1, 0}, {1.5, 1, 0}, {nan, 1, 0}}});
  ASSERT_EQ(h.tests.size(), 1u);  // "a" has one usable frame: not tested
  EXPECT_EQ(h.tests[0].parameter, "b");
  EXPECT_EQ(h.tests[0].frames, 2u);
  EXPECT_DOUBLE_EQ(h.per_test_level, 0.01);
}

}  // namespace
}  // namespace filmcolor
