// Mixed pixels and a turned specimen in invert: the grown outlier mask
// (invert/outlier_growth.h) against cases worked by hand and on a defocused
// frame, the given camera noise (InversionOptions::noise_sd_dn), and the
// specimen-tilt bounds (invert/specimen_tilt.h) against eq. 1 and on a
// turned frame with its height map.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include "common/core/mask_codes.h"
#include "common/core/units.h"
#include "common/io/cie_files.h"
#include "common/io/table_io.h"
#include "common/table/table_generator.h"
#include "common/io/image_io.h"
#include "invert/invert_app.h"
#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "invert/outlier_growth.h"
#include "invert/specimen_tilt.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

using filmcolor_test::TempDir;
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

TEST(OutlierGrowth, PixelsAboveTheLowerThresholdJoinOutliersAndEachOther) {
  // 6 × 4, ratios by hand (the outlier at (0, 0)):
  //   row 0: 9   3   0.5 0.5 0.5 3
  //   row 1: 0.5 3   0.5 0.5 0.5 0.5
  //   row 2: 3   3   0.5 0.5 0.5 NaN
  //   row 3: 0.5 2   0.5 0.5 2.6 3
  const int w = 6, h = 4;
  const std::vector<float> ratio = {9, 3, 0.5, 0.5, 0.5, 3,    0.5, 3, 0.5, 0.5, 0.5, 0.5,
                                    3, 3, 0.5, 0.5, 0.5, kNan, 0.5, 2, 0.5, 0.5, 2.6, 3};
  std::vector<std::uint8_t> outlier(24, 0);
  outlier[0] = 1;
  const std::vector<std::uint8_t> grown = GrowOutliers(w, h, ratio, outlier, 2.5);
  // The chain (1, 0), (1, 1), (0, 2), (1, 2) above 2.5 joins the outlier; 2
  // is below; (5, 0) alone and the pair (4, 3), (5, 3) join no outlier.
  const std::vector<std::uint8_t> want = {0, 1, 0, 0, 0, 0,  //
                                          0, 1, 0, 0, 0, 0,  //
                                          1, 1, 0, 0, 0, 0,  //
                                          0, 0, 0, 0, 0, 0};
  EXPECT_EQ(grown, want);
  // Infinity: nothing grows.
  EXPECT_EQ(GrowOutliers(w, h, ratio, outlier, std::numeric_limits<double>::infinity()),
            std::vector<std::uint8_t>(24, 0));
}

TEST(OutlierGrowth, TheCommandLineAndTheLibraryRefuseAGrowthAboveK) {
  ModelCheckOptions o;
  o.outlier_grow_k = 6;
  EXPECT_THROW(CheckModelCheckOptions(o), InputError);
  o.outlier_grow_k = 0;
  EXPECT_THROW(CheckModelCheckOptions(o), InputError);
  o.outlier_grow_k = 2.5;
  EXPECT_NO_THROW(CheckModelCheckOptions(o));
  o.outlier_grow_k = std::numeric_limits<double>::infinity();  // no growth
  EXPECT_NO_THROW(CheckModelCheckOptions(o));
}

TEST(OutlierGrowth, BadGrowthThresholdsAndNoiseSdsAreRefusedUnderTheirFlag) {
  TempDir dir;
  RgbImage image;
  image.width = image.height = 4;
  image.rgb.assign(48, 120);
  WriteRgbPng(dir / "image.png", image, "test");
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"--outlier-grow-k", "6"}, "--outlier-grow-k: expected at most --outlier-k (5), got 6"},
      {{"--outlier-grow-k", "0"}, "--outlier-grow-k: expected a number > 0 or inf, got 0"},
      {{"--noise-sd", "0"}, "--noise-sd: expected one SD or R,G,B, each a finite number > 0 DN, got 0"},
      {{"--noise-sd", "1,2"}, "--noise-sd: expected one SD or R,G,B, each a finite number > 0 DN, got 1,2"},
  };
  for (const auto& [extra, message] : bad) {
    std::vector<std::string> args = {"invert", "--image", dir / "image.png", "--table", FILMCOLOR_FIXTURE_TABLE,
                                     "--out", dir / "out", "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    std::ostringstream out, err;
    EXPECT_NE(RunInvert(args, out, err), 0) << extra[0];
    EXPECT_EQ(err.str(), "invert: error: " + message + "\n") << extra[0];
    EXPECT_FALSE(std::filesystem::exists(dir / "out")) << extra[0];
  }
}

TEST(SpecimenTilt, TheBoundsAreEquationOneAtTheTurnAndTheFlagComparesThemWithTheInterval) {
  // τ = 2°, L = 200 nm: |ΔD0| ≤ 200 tan 2° = 6.984 nm, |Δθm| ≤ 2°.
  const SpecimenTiltCheck c = CheckSpecimenTilt(2.0, 0.0, 30.0, 200, 117.9, 118.1, 0.01);
  EXPECT_DOUBLE_EQ(c.theta_m_shift_bound_deg, 2.0);
  EXPECT_NEAR(c.d0_shift_bound_nm, 200 * std::tan(DegToRad(2.0)), 1e-12);
  EXPECT_NEAR(c.d0_interval_half_width_nm, 0.11, 1e-12);
  EXPECT_TRUE(c.may_bias_d0);
  // 0.02°: 0.070 nm, inside ±0.11 nm.
  EXPECT_FALSE(CheckSpecimenTilt(0.02, 0.0, 0, 200, 117.9, 118.1, 0.01).may_bias_d0);
  // 0.05° (0.175 nm) with a quantisation SD of 0.02°: τ' = max(0, 0.05 −
  // 2.576 · 0.02) = 0, nothing beyond what the map's steps can make.
  const SpecimenTiltCheck q = CheckSpecimenTilt(0.05, 0.02, 0, 200, 117.9, 118.1, 0.01);
  EXPECT_DOUBLE_EQ(q.tilt_beyond_quantisation_deg, 0.0);
  EXPECT_FALSE(q.may_bias_d0);
  // 0.1° with SD 0.01°: τ' = 0.07424°, 200 tan τ' = 0.259 nm > 0.11 nm.
  const SpecimenTiltCheck r = CheckSpecimenTilt(0.1, 0.01, 0, 200, 117.9, 118.1, 0.01);
  EXPECT_NEAR(r.tilt_beyond_quantisation_deg, 0.1 - 0.02576, 1e-12);
  EXPECT_TRUE(r.may_bias_d0);
  // No interval: nothing to compare, no flag.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(CheckSpecimenTilt(2.0, 0.0, 0, 200, nan, nan, nan).may_bias_d0);
}

// ---- Frames --------------------------------------------------------------------

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(std::round((a + step * i) * 1e9) / 1e9);
  return v;
}

class MixedFrames : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::filesystem::temp_directory_path() / ("fc_mixed_frames_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    table_ = (dir_ / "table.h5").string();
    TableSpec spec;
    spec.axes.d0_nm = Range(104, 132, 0.5);
    spec.axes.theta_m_deg = Range(-10.5, 10.5, 0.1);
    spec.axes.roughness = Range(10, 50, 2);
    Table t = GenerateTable(FacetFilmModel(DefaultFacetModelConfig(), LoadCieData()), spec);
    t.text_attrs["film"] = t.film.id;
    WriteTableHdf5(t, table_);
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }
  // A 128² 8-bit frame of 1 DN (D0 118, α 30, g 0.8) rendered with
  // `change`, written, and inverted with `adjust`.
  InversionResult Run(const SceneOptions& so, const std::function<void(InversionOptions&)>& adjust,
                      bool with_heights = false) {
    const Scene scene = RenderScene(FacetFilmModel(DefaultFacetModelConfig(), LoadCieData()), so);
    WriteSceneFiles(scene, so, SceneProvenance{}, tmp_.str());
    InversionFiles files;
    files.image = tmp_ / "image.png";
    files.table = table_;
    if (with_heights) {
      files.height = tmp_ / "height.tiff";
      files.height_options = HeightMapOptions{"um", 1.0};
    }
    InversionOptions o;
    if (adjust) adjust(o);
    return InvertFiles(files, o);
  }
  static std::filesystem::path dir_;
  static std::string table_;
  TempDir tmp_;
};
std::filesystem::path MixedFrames::dir_;
std::string MixedFrames::table_;

TEST_F(MixedFrames, ADefocusedFramesMixedPixelsAreMaskedByTheGrowthAndItsCleanPixelsKept) {
  SceneOptions so;
  so.width = so.height = 128;
  so.seed = 3;
  so.mixing.defocus_px = 1;
  const Scene scene = RenderScene(FacetFilmModel(DefaultFacetModelConfig(), LoadCieData()), so);
  // The noise-free frame at the true globals: which pixels are far from the model.
  SceneOptions quiet = so;
  quiet.noise_dn = 0;
  const auto given = [](InversionOptions& o) {
    o.noise_sd_dn = std::array<double, 3>{1, 1, 1};  // the camera's own 1 DN
  };
  const InversionResult nf = Run(quiet, [&](InversionOptions& o) {
    given(o);
    o.d0_nm = 118;
    o.roughness = 30;
    o.gain = 0.8;
  });
  const InversionResult grown = Run(so, [&](InversionOptions& o) {
    given(o);
    o.model_check.outlier_grow_k = 2.5;
  });
  const InversionResult single = Run(so, [&](InversionOptions& o) {
    given(o);
    o.model_check.outlier_grow_k = std::numeric_limits<double>::infinity();
  });
  EXPECT_TRUE(grown.noise.given);
  EXPECT_EQ(grown.noise.sigma_dn, (std::array<double, 3>{1, 1, 1}));
  // The frame's own estimate, kept beside it, is not inflated by the mixing
  // (runs across mixed pixels drop out, noise_model.h): within 30 % of the
  // 1 DN, or none where too few runs are flat (this 128² frame keeps under
  // kNoiseMinPairs of them).
  const double own = grown.noise.frame_sigma_dn[1];
  EXPECT_TRUE(std::isnan(own) || std::abs(own - 1.0) < 0.3) << own;
  std::size_t far = 0, far_grown = 0, far_single = 0, clean = 0, clean_grown = 0;
  for (std::size_t i = 0; i < scene.mask.size(); ++i) {
    const double p = nf.predicted_residual_de00[i];
    if (!(p > 0) || scene.mask[i] != kSceneMaskValid) continue;
    if (nf.delta_e00[i] >= 3 * p) {
      ++far;
      far_grown += grown.mask[i] == kMaskOutlier;
      far_single += single.mask[i] == kMaskOutlier;
    } else if (scene.mixed[i] == 0) {
      ++clean;
      clean_grown += grown.mask[i] == kMaskOutlier;
    }
  }
  ASSERT_GT(far, 2000u);
  ASSERT_GT(clean, 1000u);
  // The targets: ≥ 95 % of the far pixels masked, ≤ 0.5 % of the clean.
  EXPECT_GE(static_cast<double>(far_grown), 0.95 * static_cast<double>(far)) << far_grown << " of " << far;
  EXPECT_LE(static_cast<double>(clean_grown), 0.005 * static_cast<double>(clean)) << clean_grown << " of " << clean;
  // Without the growth the 3–5 residual pixels are answered.
  EXPECT_LT(static_cast<double>(far_single), 0.9 * static_cast<double>(far)) << far_single << " of " << far;
  EXPECT_GT(grown.model_check.grown_outlier_pixels, 0u);
  EXPECT_EQ(grown.masked_by_reason.at("outlier"), grown.model_check.outlier_pixels);
  // Globals with the far pixels masked: D0 near the truth, α within 10 %,
  // g within 1 %.
  EXPECT_NEAR(grown.d0_fit_nm, 118, 0.1);
  EXPECT_NEAR(grown.roughness_fit, 30, 3);
  EXPECT_NEAR(grown.gain_fit, 0.8, 0.008);
}

TEST_F(MixedFrames, AnInModelFrameGrowsAlmostNothing) {
  SceneOptions so;
  so.width = so.height = 128;
  so.seed = 5;
  const InversionResult r = Run(so, [](InversionOptions& o) { o.model_check.outlier_grow_k = 2.5; });
  EXPECT_LE(r.model_check.grown_outlier_pixels, 5u);
  // Refined answers too, whose predicted residuals lack the rounding term.
  const InversionResult refined = Run(so, [](InversionOptions& o) {
    o.refine = true;
    o.model_check.outlier_grow_k = 2.5;
  });
  EXPECT_LE(refined.model_check.grown_outlier_pixels, 5u);
  EXPECT_LE(r.model_check.outlier_pixels, so.width * so.height / 1000);
}

TEST_F(MixedFrames, ATurnedSpecimenShiftsThetaAndDzeroAndItsHeightMapFlagsIt) {
  SceneOptions so;
  so.width = so.height = 128;
  so.seed = 3;
  so.mixing.specimen_tilt_deg = 2;
  // A flat relief, so that the height map's plane is the turn alone.
  so.terrace_tilt_deg = 0;
  so.slope_fraction = 0;
  so.pit_fraction = 0;
  so.height_step_um = 0.01;
  const Scene scene = RenderScene(FacetFilmModel(DefaultFacetModelConfig(), LoadCieData()), so);
  const InversionResult r = Run(so, {}, true);
  // In the facets' plane: every θm + 2°, D0 − L tan 2° = −6.98 nm, the
  // residual as an untilted frame's.
  double shift = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < scene.mask.size(); ++i)
    if (r.mask[i] == kMaskValid && scene.mask[i] == kSceneMaskValid) {
      shift += r.theta_m_deg[i] - scene.specimen_theta_m_deg[i];
      ++n;
    }
  ASSERT_GT(n, 10000u);
  EXPECT_NEAR(shift / static_cast<double>(n), 2.0, 0.1);
  EXPECT_NEAR(r.d0_fit_nm, 118 - 200 * std::tan(DegToRad(2.0)), 0.3);
  EXPECT_NEAR(r.model_check.residual_ratio, 1.0, 0.1);
  EXPECT_FALSE(r.model_check.model_mismatch);
  // The height map's plane is the turn, falling towards +x (so its normal
  // leans to 0°), and the D0 bound it gives covers the shift.
  ASSERT_TRUE(r.specimen_tilt.has_value());
  EXPECT_NEAR(r.specimen_tilt->tilt_deg, 2.0, 0.01);
  EXPECT_NEAR(r.specimen_tilt->direction_deg, 0.0, 0.5);
  EXPECT_GE(r.specimen_tilt->d0_shift_bound_nm, 118 - r.d0_fit_nm - 0.3);
  EXPECT_TRUE(r.specimen_tilt->may_bias_d0);
}

}  // namespace
}  // namespace filmcolor
