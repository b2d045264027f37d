// The joint global fit's building blocks (invert/joint_fit.h,
// invert/nelder_mead.h), each against an exhaustive or analytic reference.
// Recovery on rendered scenes is in test_validation.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "invert/camera.h"
#include "invert/joint_fit.h"
#include "invert/nelder_mead.h"
#include "tests/invert_test_util.h"
#include "common/io/cie_files.h"

namespace filmcolor {
namespace {

TEST(NelderMead, FindsTheRosenbrockMinimum) {
  // Rosenbrock's valley: minimum 0 at (1, 1).
  const auto f = [](const std::vector<double>& x) {
    return 100 * (x[1] - x[0] * x[0]) * (x[1] - x[0] * x[0]) + (1 - x[0]) * (1 - x[0]);
  };
  NelderMeadOptions o;
  o.x_tolerance = {1e-7, 1e-7};
  o.f_tolerance = 1e-14;
  o.max_evaluations = 2000;
  const NelderMeadResult r = NelderMeadMinimum(f, {-1.2, 1.0}, {0.1, 0.1}, o);
  EXPECT_TRUE(r.converged);
  EXPECT_NEAR(r.x[0], 1.0, 1e-4);
  EXPECT_NEAR(r.x[1], 1.0, 1e-4);
}

TEST(NelderMead, RespectsABoxGivenAsInfinity) {
  // min (x − 2)² on x ≤ 1: the constrained minimum is the bound.
  const auto f = [](const std::vector<double>& x) {
    return x[0] > 1 ? std::numeric_limits<double>::infinity() : (x[0] - 2) * (x[0] - 2);
  };
  NelderMeadOptions o;
  o.x_tolerance = {1e-6};
  o.f_tolerance = 1e-12;
  const NelderMeadResult r = NelderMeadMinimum(f, {0.0}, {0.3}, o);
  EXPECT_LE(r.x[0], 1.0);
  EXPECT_NEAR(r.x[0], 1.0, 1e-5);
}

TEST(RobustMean, MeanAndTrimmedAgainstHandComputedValues) {
  const std::vector<double> e = {1, 2, 3, 100}, w = {1, 1, 1, 1};
  EXPECT_DOUBLE_EQ(RobustMean(e, w, FitObjective::kMean, 0.25), 26.5);
  // Trimming the worst quarter of the weight leaves 1, 2, 3.
  EXPECT_DOUBLE_EQ(RobustMean(e, w, FitObjective::kTrimmed, 0.25), 2.0);
  // A boundary pixel contributes the part of its weight that fits: keep 3.5
  // of 4 → (1 + 2 + 3 + 0.5·100)/3.5.
  EXPECT_DOUBLE_EQ(RobustMean(e, w, FitObjective::kTrimmed, 0.125), (6.0 + 50.0) / 3.5);
  EXPECT_DOUBLE_EQ(RobustMean(e, w, FitObjective::kTrimmed, 0.0), 26.5);
}

TEST(BestResiduals, ScreenAgreesWithTheExhaustiveMinimum) {
  // Columns of the forward model (JointFitColumn at several globals), and
  // pixels scattered around the column's colours and anywhere in the gamut:
  // the screened minimum (with the far-pixel fallback, as the fit's local
  // steps use it) equals the exhaustive one on ≥ 99.5 % of pixels and the
  // mean differs by < 1e-3 ΔE00 (the screen can only overestimate).
  const CieData cie = LoadCieData();
  const FacetFilmModel model(DefaultFacetModelConfig(), cie);
  std::vector<double> theta;
  for (int i = -105; i <= 105; ++i) theta.push_back(0.1 * i);
  std::mt19937_64 rng(10);
  std::normal_distribution<double> jitter(0, 1.5);
  std::uniform_real_distribution<double> unit(0.02, 0.9);
  std::size_t n = 0, equal = 0;
  double sum_screen = 0, sum_exact = 0;
  for (const auto& [d0, alpha] : std::vector<std::pair<double, double>>{{105, 10}, {118, 30}, {135, 60}}) {
    JointFit f;
    f.d0_nm = d0;
    f.roughness = alpha;
    const Table column_table = JointFitColumn(model, cie, f, theta, 1.0);
    const ColumnColours column = TableColumnColours(column_table, 0, 0);
    ASSERT_GT(column.size(), 100u);
    FitSample sample;
    const Vec3 white{column_table.white_xyz[0], column_table.white_xyz[1], column_table.white_xyz[2]};
    for (int i = 0; i < 1500; ++i) {
      Vec3 xyz_image;
      if (i % 3 == 2) {
        xyz_image = {unit(rng) * 0.95, unit(rng), unit(rng) * 1.08};  // anywhere
      } else {
        const Vec3& lab = column.lab[static_cast<std::size_t>(i) % column.size()];
        const Vec3 xyz = LabToXyz({lab[0] + jitter(rng), lab[1] + jitter(rng), lab[2] + jitter(rng)}, white);
        xyz_image = {xyz[0] / 100, xyz[1] / 100, xyz[2] / 100};  // gain 1
      }
      sample.xyz_image.push_back(xyz_image);
      sample.weight.push_back(1);
    }
    const PreparedSample prepared = PrepareSample(sample, white);
    const SampleResiduals screen = BestResiduals(prepared, column, 1.0, 8, 1);
    const SampleResiduals exact = BestResiduals(prepared, column, 1.0, 0, 1);
    for (std::size_t i = 0; i < sample.weight.size(); ++i) {
      ++n;
      EXPECT_GE(screen.delta_e00[i], exact.delta_e00[i] - 1e-12);
      equal += screen.delta_e00[i] == exact.delta_e00[i];
      sum_screen += screen.delta_e00[i];
      sum_exact += exact.delta_e00[i];
    }
  }
  EXPECT_GE(static_cast<double>(equal), 0.995 * static_cast<double>(n)) << equal << " of " << n;
  EXPECT_LT((sum_screen - sum_exact) / static_cast<double>(n), 1e-3);
}

TEST(JointFitOptions, OutOfRangeValuesAreRefusedNamingTheQuantity) {
  JointFitOptions o;
  o.trim_fraction = 0.6;
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  o = JointFitOptions{};
  o.profile_points = 4;
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  o = JointFitOptions{};
  o.interval_z = std::nan("");
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  o = JointFitOptions{};
  o.screen_candidates = 17;
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  EXPECT_NO_THROW(CheckJointFitOptions(JointFitOptions{}));
}

}  // namespace
}  // namespace filmcolor
