// The joint global fit's building blocks (invert/joint_fit.h,
// invert/nelder_mead.h), each against an exhaustive or analytic reference.
// Recovery on rendered scenes is in test_validation.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <string>

#include "common/colour/camera_profile.h"
#include "common/colour/ciede2000.h"
#include "common/colour/colour.h"
#include "common/core/errors.h"
#include "invert/camera.h"
#include "invert/joint_fit.h"
#include "invert/nelder_mead.h"
#include "invert/refine.h"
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

// A standard normal deviate from a generator's raw 64-bit output (Box–Muller,
// Box & Muller 1958): the raw output of std::mt19937_64 is specified by the
// standard, unlike std::normal_distribution's, so the sample below is the
// same with any standard library.
double NormalDeviate(std::mt19937_64& rng) {
  const double u1 = (static_cast<double>(rng() >> 11) + 0.5) * 0x1p-53;
  const double u2 = static_cast<double>(rng() >> 11) * 0x1p-53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
}

// A synthetic fit sample, rendered independently of invert's camera code:
// model colours at (d0_nm, alpha) with θm from a mixture (40 % N(0, 1.5°),
// 60 % ±N(5°, 1.5°)) on a 0.05° axis, XYZ_image = XYZ_model / (100 g),
// linear camera RGB = M_sRGB⁻¹ XYZ_image / gains (the white-balance gains the
// camera multiplies in, camera_profile.h), encoded to 8-bit sRGB codes with
// 1 DN Gaussian noise and read back through the sRGB default (gains 1), as
// `invert` without a profile reads such an image.  Pixels with a channel at 0
// or 255 are left out (the fit's sample rule); `coarse` holds the first 256
// pixels.
struct SyntheticSamples {
  FitSample sample, coarse;
};
SyntheticSamples RenderSyntheticSamples(const FacetFilmModel& model, const CieData& cie, double d0_nm, double alpha,
                                        double gain, const Vec3& gains, int pixels, std::uint64_t seed) {
  std::vector<double> theta;
  for (int i = -200; i <= 200; ++i) theta.push_back(0.05 * i);
  JointFit at;
  at.d0_nm = d0_nm;
  at.roughness = alpha;
  const Table column = JointFitColumn(model, cie, at, theta, 1.0);
  std::mt19937_64 rng(seed);
  std::map<std::array<int, 3>, double> fine, coarse;
  int kept = 0;
  while (kept < pixels) {
    const double pick = static_cast<double>(rng() >> 11) * 0x1p-53;
    double t = 1.5 * NormalDeviate(rng);
    if (pick >= 0.4) t += pick < 0.7 ? 5.0 : -5.0;
    const long it = std::lround((t + 10.0) / 0.05);
    if (it < 0 || it >= static_cast<long>(theta.size()) || !column.valid[static_cast<std::size_t>(it)]) continue;
    const Vec3 xyz_model = filmcolor_test::NodeXyz(column, static_cast<std::size_t>(it));
    const Vec3 rgb = filmcolor_test::ModelXyzToLinearRgb(xyz_model, gain);
    std::array<int, 3> code{};
    bool clipped = false;
    for (int c = 0; c < 3; ++c) {
      const double v = SrgbEncode(std::max(0.0, rgb[c] / gains[c])) * 255.0 + NormalDeviate(rng);
      code[c] = static_cast<int>(std::clamp(std::lround(v), 0L, 255L));
      clipped = clipped || code[c] == 0 || code[c] == 255;
    }
    if (clipped) continue;
    fine[code] += 1;
    if (kept < 256) coarse[code] += 1;
    ++kept;
  }
  const auto to_sample = [](const std::map<std::array<int, 3>, double>& colours) {
    FitSample f;
    for (const auto& [code, count] : colours) {
      f.xyz_image.push_back(PixelToXyzImage(static_cast<std::uint16_t>(code[0]), static_cast<std::uint16_t>(code[1]),
                                            static_cast<std::uint16_t>(code[2]), 255));
      f.weight.push_back(count);
    }
    return f;
  };
  return {to_sample(fine), to_sample(coarse)};
}

TEST(JointFit, DefaultPathIsBitIdenticalToTheStoredValues) {
  // The joint fit without the white balance on a fixed synthetic sample,
  // against stored numbers printed with %a on the project's platform
  // (Debian 12, GCC 12, x86-64; the same with 1 and 2 threads).  Every
  // evaluation, the coarse grid and the intervals are compared exactly: the
  // white balance adds branches beside the default path, never arithmetic
  // inside it.  (A change of compiler or libm may move the last bits.)  The
  // numbers were recomputed when a pixel's chord distance became the exact
  // ΔE00 at the chord's point and the difference steps and tolerances were
  // narrowed (574 evaluations, 626 before).
  const CieData cie = LoadCieData();
  const Table& table = filmcolor_test::FixtureTable();
  const FacetFilmModel model = ModelFromTable(table, cie);
  const SyntheticSamples s = RenderSyntheticSamples(model, cie, 117.3, 27.0, 0.85, {1, 1, 1}, 3000, 15);
  ASSERT_EQ(s.sample.xyz_image.size(), 2230u);
  ASSERT_EQ(s.coarse.xyz_image.size(), 251u);
  const JointFit f = FitJointGlobals(table, model, cie, s.sample, s.coarse, JointFitOptions{});
  EXPECT_EQ(f.evaluations, 574);
  EXPECT_EQ(f.newton_steps, 0);
  EXPECT_EQ(f.local_evaluations, 165);
  EXPECT_EQ(f.d0_nm, 0x1.d516c3fc9ae38p+6);  // 117.2722
  EXPECT_EQ(f.roughness, 0x1.b1118baea3455p+4);
  EXPECT_EQ(f.gain, 0x1.b2e79341fc7b3p-1);
  EXPECT_EQ(f.objective, 0x1.fc6d902864613p-3);
  EXPECT_EQ(f.start_objective, 0x1.967bbb021cd75p-2);
  double coarse_sum = 0;
  for (double v : f.coarse_objective)
    if (std::isfinite(v)) coarse_sum += v;
  EXPECT_EQ(coarse_sum, 0x1.2fc9ee77e6837p+6);
  const std::map<std::string, std::array<double, 2>> intervals = {
      {"d0_nm", {0x1.d4f1fa07a9347p+6, 0x1.d540c89a5b293p+6}},
      {"roughness", {0x1.aeca6d034b222p+4, 0x1.b35ead32de9dp+4}},
      {"gain", {0x1.b2b87c6046bc4p-1, 0x1.b31b7bc13e0c8p-1}}};
  ASSERT_EQ(f.profiles.size(), 3u);
  for (const GlobalProfile& p : f.profiles) {
    ASSERT_EQ(intervals.count(p.parameter), 1u) << p.parameter;
    EXPECT_EQ(p.lo, intervals.at(p.parameter)[0]) << p.parameter;
    EXPECT_EQ(p.hi, intervals.at(p.parameter)[1]) << p.parameter;
  }
  EXPECT_FALSE(f.white_balance_fitted);
  EXPECT_EQ(f.white_balance, (Vec3{1.0, 1.0, 1.0}));
}

TEST(BestResiduals, WhiteBalanceTrialEqualsTheSampleReadThroughThoseGains) {
  // The white-balance path recomputes XYZ from each colour's linear RGB at
  // the trial gains.  The reference: the same pixel codes decoded through a
  // camera profile whose gains are the trial gains (CameraDecoder, the code
  // invert reads images with), then the cached default path.  A plain 3 x 3
  // profile and one with a root-polynomial term (camera_profile.h).
  const CieData cie = LoadCieData();
  const FacetFilmModel model(DefaultFacetModelConfig(), cie);
  std::vector<double> theta;
  for (int i = -100; i <= 100; ++i) theta.push_back(0.1 * i);
  JointFit at;
  at.d0_nm = 121;
  at.roughness = 20;
  const Table column_table = JointFitColumn(model, cie, at, theta, 1.0);
  const ColumnColours column = TableColumnColours(column_table, 0, 0);
  const Vec3 white{column_table.white_xyz[0], column_table.white_xyz[1], column_table.white_xyz[2]};
  std::mt19937_64 rng(4);
  std::uniform_int_distribution<int> code(30, 225);
  std::vector<std::array<std::uint16_t, 3>> codes(400);
  for (auto& c : codes)
    for (auto& v : c) v = static_cast<std::uint16_t>(code(rng));
  CameraProfile plain = SrgbCameraProfile();
  CameraProfile rooted = SrgbCameraProfile();
  rooted.root_polynomial = Mat3{{{0.02, -0.01, 0.0}, {0.0, 0.015, -0.005}, {-0.01, 0.0, 0.03}}};
  const Vec3 w{1.07, 1.0, 0.91};
  for (const CameraProfile* camera : {&plain, &rooted}) {
    CameraProfile at_w = *camera;
    at_w.gains = w;
    const CameraDecoder unit(*camera, 255), decoded(at_w, 255);
    FitSample read, reference;
    for (const auto& c : codes) {
      read.xyz_image.push_back(unit.Xyz(c[0], c[1], c[2]));
      reference.xyz_image.push_back(decoded.Xyz(c[0], c[1], c[2]));
      read.weight.push_back(1);
      reference.weight.push_back(1);
    }
    const PreparedSample prepared = PrepareSample(read, white, *camera);
    ASSERT_EQ(prepared.linear_rgb.size(), codes.size());
    const WhiteBalanceTrial trial{camera, w, white};
    const SampleResiduals fitted = BestResiduals(prepared, column, 0.9, 8, 1, true, &trial);
    const SampleResiduals expected = BestResiduals(PrepareSample(reference, white), column, 0.9, 8, 1);
    for (std::size_t i = 0; i < codes.size(); ++i)
      EXPECT_NEAR(fitted.delta_e00[i], expected.delta_e00[i], 1e-9) << "colour " << i;
  }
}

TEST(JointFitOptions, OutOfRangeValuesAreRefusedNamingTheQuantity) {
  JointFitOptions o;
  o.trim_fraction = 0.6;
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  o = JointFitOptions{};
  o.profile_points = 4;
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  o = JointFitOptions{};
  o.interval_level = std::nan("");
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  o = JointFitOptions{};
  o.interval_level = 1.0;  // a two-sided level is below 1
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  o = JointFitOptions{};
  o.screen_candidates = 17;
  EXPECT_THROW(CheckJointFitOptions(o), InputError);
  EXPECT_NO_THROW(CheckJointFitOptions(JointFitOptions{}));
}

// The message of CheckJointFitOptions(o), or "" when it accepts o.
std::string JointFitOptionsMessage(const JointFitOptions& o) {
  try {
    CheckJointFitOptions(o);
  } catch (const QuantityError& e) {
    EXPECT_EQ(e.quantity(), kWhiteBalanceFitQuantity);
    return e.what();
  }
  return "";
}

TEST(JointFitOptions, WhiteBalanceRefusesFixedGainsAndBadRanges) {
  JointFitOptions o;
  o.fit_white_balance = true;
  EXPECT_EQ(JointFitOptionsMessage(o), "");
  // A profile that fixes the gains contradicts fitting them.
  o.camera.gains = {1.08, 1.0, 0.9};
  EXPECT_EQ(JointFitOptionsMessage(o),
            "white-balance fit: the camera profile (builtin:srgb) fixes the gains at 1.08, 1, 0.9; expected gains "
            "1, 1, 1 in a profile whose gains are fitted (set them to 1, or do not fit the white balance)");
  o.fit_white_balance = false;  // without the fit the profile's gains are simply used
  EXPECT_EQ(JointFitOptionsMessage(o), "");
  o = JointFitOptions{};
  o.fit_white_balance = true;
  o.white_balance_lo = 1.2;
  EXPECT_NE(JointFitOptionsMessage(o).find("expected a gain range LO:HI with 0 < LO < 1 < HI"), std::string::npos);
  o.white_balance_lo = 0.5;
  o.white_balance_hi = std::numeric_limits<double>::infinity();
  EXPECT_NE(JointFitOptionsMessage(o).find("0 < LO < 1 < HI"), std::string::npos);
  o.white_balance_hi = 2;
  for (const int k : {2, -1, 11}) {
    o.white_balance_grid = k;
    EXPECT_NE(JointFitOptionsMessage(o).find("got " + std::to_string(k)), std::string::npos) << k;
  }
  for (const int k : {0, 1, 3, 9}) {
    o.white_balance_grid = k;
    EXPECT_EQ(JointFitOptionsMessage(o), "") << k;
  }
}

}  // namespace
}  // namespace filmcolor

namespace filmcolor {
namespace {

TEST(BestResiduals, ChordDistanceIsTheExactDistanceToTheChord) {
  // A pixel's residual is its distance to the column's polyline: the best
  // node, then the chord to a θm neighbour.  Against an independent
  // computation, the exact ΔE00 to 2001 points along each chord of the
  // column, for pixels 0.05–1.5 ΔE00 off the column.  (The residual once
  // subtracted the linearised metric's chord gain from the exact node
  // distance, which read 0 for pixels 0.4 ΔE00 away: holes in the
  // objective.)
  const CieData cie = LoadCieData();
  const Table& table = filmcolor_test::FixtureTable();
  const FacetFilmModel model = ModelFromTable(table, cie);
  JointFit at;
  at.d0_nm = 117.3;
  at.roughness = 27.0;
  const Table column = JointFitColumn(model, cie, at, table.axes.theta_m_deg, 1.0);
  const ColumnColours c = TableColumnColours(column, 0, 0);
  ASSERT_GT(c.size(), 10u);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  FitSample sample;
  std::vector<Vec3> labs;
  for (int k = 0; k < 400; ++k) {
    const std::size_t j = static_cast<std::size_t>(unit(rng) * static_cast<double>(c.size() - 1));
    const double t = unit(rng);
    Vec3 lab{};
    for (int q = 0; q < 3; ++q) lab[q] = c.lab[j][q] + t * (c.lab[j + 1][q] - c.lab[j][q]);
    const double r = 0.05 + 1.45 * unit(rng);
    Vec3 dir{unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5};
    const double len = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    for (int q = 0; q < 3; ++q) lab[q] += r * dir[q] / len;
    labs.push_back(lab);
    sample.xyz_image.push_back(LabToXyz(lab, SrgbWhiteXyz()));
    for (double& v : sample.xyz_image.back()) v /= 100.0;
    sample.weight.push_back(1.0);
  }
  const SampleResiduals r = BestResiduals(PrepareSample(sample, SrgbWhiteXyz()), c, 1.0, 8, 1);
  double worst = 0;
  for (std::size_t i = 0; i < labs.size(); ++i) {
    double exact = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j + 1 < c.size(); ++j) {
      if (c.theta_index[j + 1] != c.theta_index[j] + 1) continue;
      for (int m = 0; m <= 2000; ++m) {
        const double t = m / 2000.0;
        Vec3 p{};
        for (int q = 0; q < 3; ++q) p[q] = c.lab[j][q] + t * (c.lab[j + 1][q] - c.lab[j][q]);
        exact = std::min(exact, DeltaE2000(labs[i], p));
      }
    }
    // The polyline's nearest point lies on a chord next to the best node
    // almost always; allow 5 % (the linearised metric chooses the point).
    EXPECT_NEAR(r.delta_e00[i], exact, 0.05 * exact + 1e-6) << i;
    worst = std::max(worst, std::abs(r.delta_e00[i] - exact) / exact);
  }
  EXPECT_LT(worst, 0.05);
}

TEST(JointFit, StandardErrorsMatchTheSpreadOverNoiseDraws) {
  // Twenty synthetic samples of one truth (3000 pixels, 1 DN of 8-bit
  // noise, tilts drawn anew each time): the SD of the fitted globals over
  // the draws against their mean sandwich standard error.  Before the chord
  // distance was made exact and the difference steps smaller, the spread
  // was 2.7 (D0), 1.8 (α) and 1.7 (g) standard errors, from holes in the
  // objective and too flat secants; now about 1.3–1.5, 1.0 and 1.0.
  // (The bound on D0 is looser: its spread is still 1.3–1.5 standard
  // errors, a part not yet explained.)
  // With 20 draws an SD is known to about ±16 %.
  const CieData cie = LoadCieData();
  const Table& table = filmcolor_test::FixtureTable();
  const FacetFilmModel model = ModelFromTable(table, cie);
  std::map<std::string, std::vector<double>> fitted, se;
  for (int d = 0; d < 20; ++d) {
    const SyntheticSamples s = RenderSyntheticSamples(model, cie, 117.3, 27.0, 0.85, {1, 1, 1}, 3000, 100 + d);
    const JointFit f = FitJointGlobals(table, model, cie, s.sample, s.coarse, JointFitOptions{});
    for (const GlobalProfile& p : f.profiles) {
      fitted[p.parameter].push_back(p.best);
      se[p.parameter].push_back(p.standard_error);
    }
  }
  const std::map<std::string, double> truth = {{"d0_nm", 117.3}, {"roughness", 27.0}, {"gain", 0.85}};
  const std::map<std::string, double> max_ratio = {{"d0_nm", 2.0}, {"roughness", 1.4}, {"gain", 1.4}};
  for (const auto& [name, v] : fitted) {
    ASSERT_EQ(v.size(), 20u) << name;
    double mean = 0, var = 0, mean_se = 0;
    for (double x : v) mean += x / 20.0;
    for (double x : v) var += (x - mean) * (x - mean) / 19.0;
    for (double x : se[name]) mean_se += x / 20.0;
    const double ratio = std::sqrt(var) / mean_se;
    EXPECT_GT(ratio, 0.6) << name;
    EXPECT_LT(ratio, max_ratio.at(name)) << name;
    // The bias of D0 and α (the column's chords, reported as resolution)
    // is at most about one standard error here; g's is the noise's own
    // (2.3 standard errors low: these samples carry no codes, so the
    // noise-bias correction does not run).
    if (name != "gain") {
      EXPECT_LT(std::abs(mean - truth.at(name)), 2.0 * mean_se) << name;
    }
  }
}

}  // namespace
}  // namespace filmcolor
