// The validation: `invert` on scenes rendered by `lutgen scene`'s
// renderer, whose truth is known — round trips at the numbers the issue
// asks for, and the stiff and extreme cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <fstream>
#include <functional>
#include <iostream>
#include <random>
#include <sstream>

#include "common/core/errors.h"
#include "common/io/material_file.h"
#include "common/optics/material.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "common/table/table_generator.h"
#include "common/io/table_io.h"
#include "common/core/units.h"
#include "invert/invert_app.h"
#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "invert/refine.h"
#include "tests/invert_test_util.h"
#include "common/io/cie_files.h"

namespace filmcolor {
namespace {

using filmcolor_test::TempDir;

const CieData& Cie() {
  static const CieData cie = LoadCieData();
  return cie;
}

FacetFilmModel DefaultModel() {
  const FacetModelConfig c = DefaultFacetModelConfig();
  return FacetFilmModel(c, Cie());
}

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(std::round((a + step * i) * 1e9) / 1e9);
  return v;
}

// A noiseless 16-bit square scene (the other options at their defaults).
SceneOptions NoiselessScene(int side_px) {
  SceneOptions so;
  so.width = so.height = side_px;
  so.bits = 16;
  so.noise_dn = 0;
  return so;
}

// A table written to `path`: D0 a:b at d0_step, θm ±10.5° at 0.1°, α list.
void WriteTable(const std::string& path, std::vector<double> d0, std::vector<double> alpha,
                double theta_step = 0.1) {
  TableSpec spec;
  spec.axes.d0_nm = std::move(d0);
  spec.axes.theta_m_deg = Range(-10.5, 10.5, theta_step);
  spec.axes.roughness = std::move(alpha);
  Table t = GenerateTable(DefaultModel(), spec);
  t.text_attrs["film"] = t.film.id;
  WriteTableHdf5(t, path);
}

// A grain-model table (facet length L = 0: D = D0 per node).
void WriteGrainTable(const std::string& path, std::vector<double> d0, std::vector<double> alpha) {
  FacetModelConfig c = DefaultModel().config();
  c.facet_length_nm = 0;
  TableSpec spec;
  spec.axes.d0_nm = std::move(d0);
  spec.axes.theta_m_deg = Range(-10.5, 10.5, 0.25);
  spec.axes.roughness = std::move(alpha);
  WriteTableHdf5(GenerateTable(FacetFilmModel(c, Cie()), spec), path);
}

// Renders a scene into `dir` and returns the inversion of it (paper mode,
// globals fitted unless set in `adjust`).
struct SceneRun {
  Scene scene;
  InversionResult result;
};

SceneRun RenderAndInvert(const TempDir& dir, const std::string& table, const SceneOptions& so,
                         const std::function<void(InversionOptions&)>& adjust = {},
                         const FacetFilmModel& model = DefaultModel()) {
  SceneRun r;
  r.scene = RenderScene(model, so);
  WriteSceneFiles(r.scene, so, SceneProvenance{}, dir.str());
  InversionOptions o;
  InversionFiles files;
  files.image = dir / "image.png";
  files.table = table;
  files.truth = dir / "truth.h5";
  if (adjust) adjust(o);
  r.result = InvertFiles(files, o);
  return r;
}

class Validation : public ::testing::Test {
 protected:
  // One base table for the suite (TempDir needs a running test, so the suite
  // folder is made by hand).
  static void SetUpTestSuite() {
    table_dir_ = std::filesystem::temp_directory_path() / ("fc_validation_" + std::to_string(::getpid()));
    std::filesystem::create_directories(table_dir_);
    base_table_ = (table_dir_ / "base.h5").string();
    WriteTable(base_table_, Range(108, 128, 0.5), Range(20, 40, 2));
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(table_dir_); }
  static std::filesystem::path table_dir_;
  static std::string base_table_;
  TempDir dir_;
};
std::filesystem::path Validation::table_dir_;
std::string Validation::base_table_;

TEST_F(Validation, NoiselessSixteenBitRecoversThetaAndDWithinTheGridStep) {
  const SceneOptions so = NoiselessScene(64);
  const SceneRun r = RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) {
    o.d0_method = InversionOptions::D0Method::kSweep;
    o.d0_refine = true;
  });
  EXPECT_DOUBLE_EQ(r.result.d0_fit_nm, 118.0);
  EXPECT_DOUBLE_EQ(r.result.roughness_fit, 30.0);
  EXPECT_NEAR(r.result.gain_fit, 0.8, 0.8 * 0.005);
  std::size_t n = 0, within = 0;
  for (std::size_t i = 0; i < r.result.mask.size(); ++i) {
    if (r.result.mask[i] != kMaskValid || r.scene.mask[i] != kSceneMaskValid) continue;
    ++n;
    const double dt = std::abs(r.result.theta_m_deg[i] - r.scene.theta_m_deg[i]);
    const double dd = std::abs(r.result.thickness_nm[i] - r.scene.thickness_nm[i]);
    within += dt <= 0.1 + 1e-6 && dd <= 0.5 + 1e-6;  // θm step 0.1°, D0 step 0.5 nm
  }
  ASSERT_GT(n, 3000u);
  EXPECT_GE(static_cast<double>(within), 0.99 * static_cast<double>(n));
  ASSERT_TRUE(r.result.truth.has_value());
  EXPECT_LT(r.result.truth->theta_rms_deg, 0.05);  // nearest node: ≤ half a step
  EXPECT_LT(r.result.truth->noise_floor_de00, 0.02);
}

TEST_F(Validation, EightBitOneDnPaperModeMeetsTheIssueTargets) {
  SceneOptions so;
  so.width = so.height = 128;  // 8-bit, 1 DN noise, the defaults otherwise
  // The paper's θm = 0 sweep alone lands 0.5 nm high on this scene (θm RMS
  // 0.28°); --d0-refine moves it by the per-pixel objective.
  const SceneRun sweep_only = RenderAndInvert(
      dir_, base_table_, so, [](InversionOptions& o) { o.d0_method = InversionOptions::D0Method::kSweep; });
  EXPECT_NEAR(sweep_only.result.d0_fit_nm, 118.0, 1.0);
  EXPECT_NEAR(sweep_only.result.gain_fit, 0.8, 0.02 * 0.8);
  const SceneRun r = RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) {
    o.d0_method = InversionOptions::D0Method::kSweep;
    o.d0_refine = true;
  });
  EXPECT_NEAR(r.result.d0_fit_nm, 118.0, 1.0);
  EXPECT_NEAR(r.result.roughness_fit, 30.0, 0.15 * 30.0);
  EXPECT_NEAR(r.result.gain_fit, 0.8, 0.02 * 0.8);
  ASSERT_TRUE(r.result.truth.has_value());
  EXPECT_LT(r.result.truth->theta_rms_deg, 0.2);
  EXPECT_FALSE(r.result.d0_at_table_edge);
  EXPECT_FALSE(r.result.roughness_at_table_edge);
}

TEST_F(Validation, IntervalsAreTheSandwichWaldIntervalAtTheirLevelAndTheNoiseIsEstimated) {
  // A 128² 8-bit frame with 1 DN of noise.  Two independent computations of
  // the same precision: the profile rule (mean rise ≤ (z/2)·SE of the
  // paired difference) and the sandwich covariance H⁻¹VH⁻¹ from the
  // per-pixel scores.  Where F is quadratic the profile's half-width is
  // z·SE = 1.96·SE (joint_fit.h, step 3); the former rule (rise ≤ z·SE)
  // gave about 2z·SE, twice this.  The frame's noise is found from the
  // frame: 1 DN of Gaussian noise plus the codes' rounding.
  SceneOptions so;
  so.width = so.height = 128;
  so.noise_dn = 1.0;
  const SceneRun r = RenderAndInvert(dir_, base_table_, so);
  ASSERT_TRUE(r.result.joint_fit.has_value());
  const JointFit& f = *r.result.joint_fit;
  ASSERT_EQ(f.profiles.size(), 3u);
  ASSERT_EQ(f.covariance.size(), 9u);
  EXPECT_GT(f.sample_tiles, 30u);
  for (std::size_t k = 0; k < f.profiles.size(); ++k) {
    const GlobalProfile& p = f.profiles[k];
    ASSERT_TRUE(std::isfinite(p.standard_error)) << p.parameter;
    const double half_width = 0.5 * (p.hi - p.lo);
    EXPECT_GT(half_width / (1.96 * p.standard_error), 0.75) << p.parameter;
    EXPECT_LT(half_width / (1.96 * p.standard_error), 1.5) << p.parameter;
    // The effective pixels of a score are at most a few times the sample
    // (the clustered variance can fall below the independent one by
    // chance) and at least a tenth of it on this frame of small grains.
    EXPECT_GT(p.effective_pixels, 0.1 * f.sampled_pixels) << p.parameter;
    EXPECT_LT(p.effective_pixels, 3.0 * f.sampled_pixels) << p.parameter;
    EXPECT_GE(p.resolution, 0.0) << p.parameter;
    EXPECT_NEAR(p.resolution, p.resolution_theta_column + p.resolution_convergence, 1e-12) << p.parameter;
  }
  // The covariance is symmetric with positive variances.
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_GT(f.covariance[i * 3 + i], 0.0);
    for (std::size_t j = 0; j < 3; ++j) EXPECT_DOUBLE_EQ(f.covariance[i * 3 + j], f.covariance[j * 3 + i]);
  }
  const double code_noise = std::sqrt(1.0 + 1.0 / 12.0);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(r.result.noise.sigma_dn[c] / code_noise, 1.0, 0.1) << c;
  // Per pixel, θm's error against its SD from the noise (pixel_uncertainty.h
  // plus the 0.1° grid's rounding): the robust SD of error / SD near 1 and
  // about 95 % within ±1.96 SD.  (Measured on a 256² frame: 1.17 and 90 %
  // without the rounding term, whose 0.029° is most of the difference.)
  ASSERT_EQ(r.result.theta_m_sd_deg.size(), r.scene.theta_m_deg.size());
  std::vector<double> z;
  for (std::size_t i = 0; i < r.result.theta_m_sd_deg.size(); ++i)
    if (r.result.mask[i] == kMaskValid && r.scene.mask[i] == kSceneMaskValid &&
        std::isfinite(r.result.theta_m_sd_deg[i]))
      z.push_back(std::abs(r.result.theta_m_deg[i] - r.scene.theta_m_deg[i]) / r.result.theta_m_sd_deg[i]);
  ASSERT_GT(z.size(), r.scene.theta_m_deg.size() * 9 / 10);
  std::size_t within = 0;
  for (double v : z) within += v <= 1.96;
  std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
  EXPECT_NEAR(1.4826 * z[z.size() / 2], 1.0, 0.2);
  EXPECT_NEAR(static_cast<double>(within) / static_cast<double>(z.size()), 0.95, 0.04);
  EXPECT_GT(r.result.noise_de00_median, 0.2);
  EXPECT_LT(r.result.noise_de00_median, 1.0);
}

TEST_F(Validation, ColoursNearFullScaleAreLeftOutByTheModelNotByTheirNoise) {
  // A bright frame (g 0.72): 44 % of its pixels have R ≥ 250 and a third are
  // clipped at 255.  Leaving out only the observed clips keeps the pixels
  // just below full scale whose noise was negative: over 16 seeds α came out
  // 0.51 low (7 standard errors) and g 0.23 % high.  Left out by their model
  // code (clip_censoring.h) the bias is 0.09 in α and −0.03 % in g.  One
  // seed, two seeds' margins: the fit without the rule is beyond them.
  SceneOptions so;
  so.width = so.height = 192;
  so.noise_dn = 1.5;
  so.gain = 0.72;
  so.d0_nm = 121;
  so.seed = 101;
  const auto without = [](InversionOptions& o) { o.joint.censor_near_clipping = false; };
  const SceneRun plain = RenderAndInvert(dir_, base_table_, so, without);
  const SceneRun fixed = RenderAndInvert(dir_, base_table_, so);
  ASSERT_TRUE(plain.result.joint_fit && fixed.result.joint_fit);
  const JointFit& a = *plain.result.joint_fit;
  const JointFit& b = *fixed.result.joint_fit;
  EXPECT_FALSE(a.clip_censoring.applied);
  EXPECT_TRUE(b.clip_censoring.applied);
  // A sixth of the sample (the clipped third is masked before it).
  EXPECT_GT(b.clip_censoring.share, 0.1);
  EXPECT_LT(b.clip_censoring.share, 0.3);
  EXPECT_LT(a.roughness, so.roughness - 0.3);
  EXPECT_NEAR(b.roughness, so.roughness, 0.3);
  EXPECT_GT(a.gain / so.gain - 1, 1.2e-3);
  EXPECT_NEAR(b.gain / so.gain - 1, 0.0, 1.0e-3);
  EXPECT_NEAR(b.d0_nm, so.d0_nm, 0.1);
}

TEST_F(Validation, FacetsNearTheEscapeCutoff) {
  SceneOptions so;
  so.width = so.height = 48;
  so.tilt_centre_weight = 0;
  so.tilt_side_mean_deg = 9.5;  // the cutoff is 10.7°, the scene keeps 0.5° inside it
  so.tilt_side_sd_deg = 0.5;
  const SceneRun r = RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) {
    o.d0_nm = 118;
    o.roughness = 30;
    o.gain = 0.8;
  });
  ASSERT_TRUE(r.result.truth.has_value());
  EXPECT_GT(r.result.valid_pixels, 2000u);
  EXPECT_LT(r.result.truth->theta_rms_deg, 0.2);
  for (std::size_t i = 0; i < r.result.mask.size(); ++i) {
    if (r.result.mask[i] == kMaskValid) {
      ASSERT_TRUE(std::isfinite(r.result.theta_m_deg[i])) << i;
    }
  }
}

TEST_F(Validation, ThinFilmsNearZeroThicknessNeverPickInvalidNodes) {
  const std::string thin = dir_ / "thin.h5";
  WriteTable(thin, Range(0, 40, 0.5), {30});  // D < 0 for D0 < 37 nm at −10.5°: invalid nodes
  SceneOptions so;
  so.width = so.height = 48;
  so.d0_nm = 20;
  const SceneRun r = RenderAndInvert(dir_, thin, so, [](InversionOptions& o) {
    o.gain = 0.8;
    o.d0_method = InversionOptions::D0Method::kSweep;
    o.d0_refine = true;
  });
  std::size_t n = 0;
  for (std::size_t i = 0; i < r.result.mask.size(); ++i) {
    if (r.result.mask[i] != kMaskValid) continue;
    ++n;
    ASSERT_GE(r.result.thickness_nm[i], 0.0f) << i;
  }
  EXPECT_GT(n, 1000u);
  // Thin films are nearly grey (little colour to fit) and the scene keeps
  // D ≥ 0, which skews its tilts: D0 is found only to a few nm here.
  EXPECT_NEAR(r.result.d0_fit_nm, 20.0, 5.0);
}

TEST_F(Validation, DarkAndSaturatedPixelsAreMaskedAsInTheTruth) {
  SceneOptions so;
  so.width = so.height = 96;
  so.shadows = true;
  so.saturate_fraction = 0.02;
  // Shadowed pits reflect 2 % of the lit radiance: L* (gain 1) 9–14 for this
  // film, so the shadow threshold must sit above that (the default 10 keeps
  // only the darker ones).
  const SceneRun r = RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) {
    o.d0_nm = 118;
    o.roughness = 30;
    o.gain = 0.8;
    o.shadow_l = 20;
  });
  std::size_t truth_sat = 0, truth_shadow = 0, shadow_masked = 0;
  for (std::size_t i = 0; i < r.scene.mask.size(); ++i) {
    if (r.scene.mask[i] == kSceneMaskSaturated) {
      ++truth_sat;
      EXPECT_EQ(r.result.mask[i], kMaskSaturated) << i;  // the same rule on the same codes
    } else if (r.scene.mask[i] == kSceneMaskShadow) {
      ++truth_shadow;
      shadow_masked += r.result.mask[i] == kMaskShadow;
    }
  }
  EXPECT_GT(truth_sat, 0u);
  ASSERT_GT(truth_shadow, 0u);
  // Nearly all shadowed pixels fall below L* 20.
  EXPECT_GE(static_cast<double>(shadow_masked), 0.9 * static_cast<double>(truth_shadow));
}

TEST_F(Validation, ASceneEntirelyInShadowIsAnErrorNamingTheMask) {
  SceneOptions so;
  so.width = so.height = 32;
  so.shadows = true;
  so.shadow_tilt_deg = 1e-6;  // every pixel with any macro tilt is shadowed…
  so.shadow_factor = 0;       // …and black
  so.terrace_tilt_deg = 2;
  so.slope_fraction = 0.9;
  Scene scene = RenderScene(DefaultModel(), so);
  WriteSceneFiles(scene, so, SceneProvenance{}, dir_.str());
  InversionFiles files;
  files.image = dir_ / "image.png";
  files.table = base_table_;
  try {
    InvertFiles(files, InversionOptions{});
    FAIL() << "expected every pixel masked";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("every pixel is masked (shadow"), std::string::npos) << e.what();
  }
}

TEST_F(Validation, RoughnessAtTheEndsOfTheTableIsReportedAsTheEdge) {
  // α at the table's first and last value: the continuous fit lands next to
  // the end and its interval reaches it, which is the edge flag.
  for (const double alpha : {20.0, 40.0}) {
    SceneOptions so;
    so.width = so.height = 64;
    so.roughness = alpha;
    const SceneRun r = RenderAndInvert(dir_, base_table_, so);
    EXPECT_NEAR(r.result.roughness_fit, alpha, 0.5);
    EXPECT_TRUE(r.result.roughness_at_table_edge) << alpha;
    // The paper's sweep path reports the node itself.
    const SceneRun s = RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) {
      o.d0_method = InversionOptions::D0Method::kSweep;
    });
    EXPECT_DOUBLE_EQ(s.result.roughness_fit, alpha);
    EXPECT_TRUE(s.result.roughness_at_table_edge) << alpha;
  }
}

TEST_F(Validation, D0JustBeyondTheTableIsReportedAsTheEdge) {
  // The table's D0 axis is 108–128 nm.  Just outside it the sweep's minimum
  // is the axis end, and the fit says so.  (Far outside, e.g. D0 = 100 nm,
  // the colours of another D0 inside the table can fit better: the sweep
  // then has an interior minimum with a large residual — the mean ΔE00 is
  // the warning there.)
  for (const double d0 : {107.0, 129.0}) {
    SceneOptions so;
    so.width = so.height = 64;
    so.d0_nm = d0;
    const SceneRun r = RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) {
      o.d0_method = InversionOptions::D0Method::kSweep;
      o.d0_refine = true;
      o.d0_refine_window_nm = 1e9;  // the per-pixel objective over the whole D0 axis
    });
    EXPECT_TRUE(r.result.d0_at_table_edge) << d0;
    EXPECT_DOUBLE_EQ(r.result.d0_fit_nm, d0 < 118 ? 108.0 : 128.0);
  }
}

TEST_F(Validation, TablesWithOneNodeOnAnAxis) {
  const std::string one = dir_ / "one.h5";
  WriteTable(one, {118}, {30});
  SceneOptions so;
  so.width = so.height = 48;
  const SceneRun r = RenderAndInvert(dir_, one, so);
  EXPECT_DOUBLE_EQ(r.result.d0_fit_nm, 118.0);
  EXPECT_FALSE(r.result.d0_at_table_edge);  // a one-value axis has no edge to hit
  EXPECT_FALSE(r.result.roughness_at_table_edge);
  EXPECT_NEAR(r.result.gain_fit, 0.8, 0.02 * 0.8);
  ASSERT_TRUE(r.result.truth.has_value());
  EXPECT_LT(r.result.truth->theta_rms_deg, 0.2);
}

TEST_F(Validation, ModelFromTableReproducesTheTable) {
  // The optical constants stored in the table rebuild the forward model it
  // was made with: every node's Lab to float precision.
  const Table t = ReadTableHdf5(base_table_);
  const FacetFilmModel m = ModelFromTable(t, Cie());
  for (std::size_t node = 0; node < t.axes.NodeCount(); node += 997) {
    if (!t.valid[node]) continue;
    const std::size_t ia = node % t.axes.nAlpha(), it = (node / t.axes.nAlpha()) % t.axes.nTheta(),
                      id = node / (t.axes.nAlpha() * t.axes.nTheta());
    const auto c = m.EvaluateNode(t.axes.d0_nm[id], DegToRad(t.axes.theta_m_deg[it]), t.axes.roughness[ia]);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c.lab[k], t.lab[node * 3 + k], 1e-4) << node;
  }
}

// The same scene inverted with `adjust` and with `adjust` plus --refine;
// checks that refinement is never worse pixel by pixel and stays inside the
// node's neighbouring cells (cell_d0_nm, cell_theta_deg).
struct RefinePair {
  SceneRun plain, refined;
};
RefinePair RunWithAndWithoutRefine(const TempDir& dir, const std::string& table, const SceneOptions& so,
                                   const std::function<void(InversionOptions&)>& adjust, double cell_d0_nm,
                                   double cell_theta_deg) {
  RefinePair p;
  p.plain = RenderAndInvert(dir, table, so, adjust);
  p.refined = RenderAndInvert(dir, table, so, [&](InversionOptions& o) {
    adjust(o);
    o.refine = true;
  });
  EXPECT_TRUE(p.plain.result.truth && p.refined.result.truth);
  const InversionResult &a = p.plain.result, &b = p.refined.result;
  // The outlier mask's growth (invert/outlier_growth.h) tests each run's own
  // residuals, so a pixel may be masked in one run only: those are left out,
  // and they are few (the in-model target: at most 0.5 % of the pixels).
  std::size_t masked_in_one = 0;
  for (std::size_t i = 0; i < a.delta_e00.size(); ++i) {
    if (!std::isfinite(a.delta_e00[i])) continue;
    if ((a.mask[i] == kMaskOutlier) != (b.mask[i] == kMaskOutlier)) {
      ++masked_in_one;
      continue;
    }
    EXPECT_LE(b.delta_e00[i], a.delta_e00[i] + 1e-5) << i;  // never worse
    EXPECT_LE(std::abs(b.d0_nm[i] - a.d0_nm[i]), cell_d0_nm + 1e-4) << i;
    EXPECT_LE(std::abs(b.theta_m_deg[i] - a.theta_m_deg[i]), cell_theta_deg + 1e-4) << i;
  }
  EXPECT_LE(static_cast<double>(masked_in_one), 0.005 * static_cast<double>(a.delta_e00.size())) << masked_in_one;
  EXPECT_LT(b.mean_delta_e00, a.mean_delta_e00);
  return p;
}

TEST_F(Validation, RefinementBeatsTheGridAndIsNeverWorse) {
  // A coarse 1° θm table: the node answer's θm error is ~step/√12 = 0.29°;
  // the continuous refinement with the forward model removes it.
  const std::string coarse = dir_ / "coarse.h5";
  WriteTable(coarse, Range(108, 128, 0.5), Range(20, 40, 2), 1.0);
  const SceneOptions so = NoiselessScene(48);
  const auto fixed = [](InversionOptions& o) {
    o.d0_nm = 118;
    o.roughness = 30;
    o.gain = 0.8;
  };
  const RefinePair r = RunWithAndWithoutRefine(dir_, coarse, so, fixed, 0.0, 1.0);
  ASSERT_TRUE(r.plain.result.truth && r.refined.result.truth);
  EXPECT_GT(r.plain.result.truth->theta_rms_deg, 0.2);
  EXPECT_LT(r.refined.result.truth->theta_rms_deg, 0.02);
  EXPECT_GT(r.refined.result.refined_colours, r.refined.result.refine_queries / 2);
}

TEST_F(Validation, FreeModeRefinementOfD0AndThetaIsNeverWorse) {
  // Free mode on a coarse table (1 nm in D0, 1° in θm): the node's colour
  // error is set by the grid; refining D0 and θm jointly with the forward
  // model brings each pixel's ΔE00 towards the noise floor (0 here) and the
  // thickness D = D0 + L tan θm (what the colour fixes) towards the truth.
  const std::string coarse = dir_ / "coarse_free.h5";
  WriteTable(coarse, Range(110, 126, 1.0), Range(30, 30, 1), 1.0);
  const SceneOptions so = NoiselessScene(40);
  const auto free_mode = [](InversionOptions& o) {
    o.mode = InversionMode::kFree;
    o.gain = 0.8;
  };
  const RefinePair r = RunWithAndWithoutRefine(dir_, coarse, so, free_mode, 1.0, 1.0);
  ASSERT_TRUE(r.plain.result.truth && r.refined.result.truth);
  EXPECT_GT(r.refined.result.refined_colours, r.refined.result.refine_queries * 9 / 10);
  EXPECT_GT(r.plain.result.mean_delta_e00, 0.1);
  EXPECT_LT(r.refined.result.mean_delta_e00, r.plain.result.mean_delta_e00 / 5);
  EXPECT_LT(r.refined.result.truth->d_rms_nm, r.plain.result.truth->d_rms_nm / 2);
}

TEST_F(Validation, GrainModeRecoversEachGrainsThickness) {
  // A noiseless grain-model scene: every grain has one D (D0 + N(0, 5 nm)),
  // its pixels θm of their own.  Grain mode fits α and g globally, groups
  // the per-pixel estimates and gives each grain the D0 node of least summed
  // ΔE00: the truth D within the 0.5 nm node spacing.
  const std::string table = dir_ / "grain_table.h5";
  WriteGrainTable(table, Range(90, 146, 0.5), {20, 30, 40});
  SceneOptions so = NoiselessScene(64);
  so.model = SceneModel::kGrain;
  const SceneRun r = RenderAndInvert(dir_, table, so, [](InversionOptions& o) {
    o.mode = InversionMode::kGrain;
    o.roughness = 30;  // α must be given at L = 0; the gain is fitted
  });
  ASSERT_TRUE(r.result.grains && r.result.truth);
  const GrainFit& g = *r.result.grains;
  EXPECT_NEAR(r.result.gain_fit, 0.8, 0.8 * 0.02);
  EXPECT_GT(g.map.grains(), 50u);
  EXPECT_GT(r.result.pixels_in_grains, r.result.valid_pixels * 9 / 10);
  // Per grain: the truth D of its pixels (their majority) against its thickness.
  std::size_t good = 0;
  for (std::size_t k = 0; k < g.map.grains(); ++k) {
    std::map<float, std::size_t> votes;
    for (std::size_t i = 0; i < g.map.grain_id.size(); ++i)
      if (g.map.grain_id[i] == static_cast<std::int32_t>(k)) ++votes[r.scene.thickness_nm[i]];
    const auto majority = std::max_element(votes.begin(), votes.end(),
                                           [](const auto& a, const auto& b) { return a.second < b.second; });
    good += std::abs(g.thickness_nm[k] - majority->first) <= 0.25 + 1e-6;
  }
  EXPECT_GT(good, g.map.grains() * 90 / 100);  // the rest straddle two truth grains
  // Every pixel of a grain carries the grain's thickness (D = D0 at L = 0).
  for (std::size_t i = 0; i < g.map.grain_id.size(); ++i) {
    if (g.map.grain_id[i] < 0) continue;
    ASSERT_FLOAT_EQ(r.result.thickness_nm[i], static_cast<float>(g.thickness_nm[g.map.grain_id[i]])) << i;
  }
  EXPECT_LT(r.result.truth->d_rms_nm, 0.5);
  EXPECT_LT(r.result.truth->abs_theta_rms_deg, 1.0);
  // With --refine: the same grains, each with a continuous thickness within
  // its neighbouring D0 cells and a summed ΔE00 never above the node's.
  const SceneRun rr = RenderAndInvert(dir_, table, so, [](InversionOptions& o) {
    o.mode = InversionMode::kGrain;
    o.roughness = 30;
    o.refine = true;
  });
  ASSERT_TRUE(rr.result.grains);
  const GrainFit& gr = *rr.result.grains;
  ASSERT_EQ(gr.map.grain_id, g.map.grain_id);
  EXPECT_GT(gr.refined_grains, g.map.grains() / 2);
  for (std::size_t k = 0; k < g.map.grains(); ++k) {
    EXPECT_LE(gr.mean_delta_e00[k], g.mean_delta_e00[k] + 1e-9) << k;
    EXPECT_LE(std::abs(gr.thickness_nm[k] - g.thickness_nm[k]), 0.5 + 1e-9) << k;
  }
  EXPECT_LT(rr.result.mean_delta_e00, r.result.mean_delta_e00);
  EXPECT_LE(rr.result.truth->d_rms_nm, r.result.truth->d_rms_nm);
}

TEST_F(Validation, ModelComparisonFavoursTheHypothesisThatMadeTheScene) {
  // The paper's future work, tested: a V-groove scene is fitted better by the
  // V-groove model (paper mode, L = 200 nm) than by the grain model (L = 0,
  // one thickness per grain), and a grain scene the other way round — with
  // --refine on both, so that neither is limited by its table's grid.
  const std::string grain_table = dir_ / "grain_wide.h5";
  WriteGrainTable(grain_table, Range(80, 160, 0.5), {20, 30, 40});
  double mean[2][2] = {};  // [scene: vgroove, grain][hypothesis: vgroove, grain]
  for (int scene = 0; scene < 2; ++scene) {
    SceneOptions so;
    so.width = so.height = 64;
    so.model = scene == 0 ? SceneModel::kVGroove : SceneModel::kGrain;
    const SceneRun vgroove = RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) {
      o.d0_method = InversionOptions::D0Method::kSweep;
      o.d0_refine = true;
      o.refine = true;
    });
    mean[scene][0] = vgroove.result.mean_delta_e00;
    // Each hypothesis fits its own globals (grain mode: α and the gain).
    mean[scene][1] = RenderAndInvert(dir_, grain_table, so, [&](InversionOptions& o) {
                       o.mode = InversionMode::kGrain;
                       o.refine = true;
                     }).result.mean_delta_e00;
  }
  EXPECT_LT(mean[0][0], mean[0][1]) << "V-groove scene";
  EXPECT_LT(mean[1][1], mean[1][0]) << "grain scene";
}

TEST_F(Validation, GrainModeNeedsAFacetLengthZeroTable) {
  SceneOptions so;
  so.width = so.height = 8;
  try {
    RenderAndInvert(dir_, base_table_, so, [](InversionOptions& o) { o.mode = InversionMode::kGrain; });
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("facet length L = 0"), std::string::npos) << e.what();
  }
}

// The default model with the film's index changed (the scene's truth).
FacetFilmModel ModelWithFilm(FilmIndexModel m, double p) {
  FacetModelConfig c = DefaultModel().config();
  c.film = FilmVariant(c.film, m, p, c.ambient_index);
  return FacetFilmModel(c, Cie());
}

TEST_F(Validation, FilmIndexFitRecoversAScaledIndexWithinOnePercent) {
  // A scene rendered with the film's N scaled by 0.95 (an anodic film less
  // dense than the reference data), 8-bit with 1 DN noise, inverted with a
  // table at the reference index: the paper fit alone lands on a wrong D0
  // (the optical thickness n·D0 is what the colour fixes); --fit film-index
  // recovers the scale within 1 %, D0 within 1 nm, and θm.
  SceneOptions so;
  so.width = so.height = 96;
  for (const double truth : {0.95, 1.0}) {
    const SceneRun r = RenderAndInvert(
        dir_, base_table_, so,
        [](InversionOptions& o) {
          o.fit_film_index = true;
          o.fit_sample_pixels = 2048;
        },
        ModelWithFilm(FilmIndexModel::kScale, truth));
    ASSERT_TRUE(r.result.film_index && r.result.truth);
    const FilmIndexFit& f = *r.result.film_index;
    EXPECT_NEAR(f.parameter, truth, 0.01 * truth) << truth;
    EXPECT_FALSE(f.at_bound);
    EXPECT_NEAR(f.d0_nm, 118.0, 1.0) << truth;
    EXPECT_NEAR(r.result.d0_fit_nm, f.d0_nm, 1e-9);
    EXPECT_NEAR(f.gain, 0.8, 0.8 * 0.02) << truth;
    EXPECT_LE(f.objective, f.start_objective);
    EXPECT_LT(r.result.truth->theta_rms_deg, 0.25) << truth;
    // The profile has its minimum next to the fitted scale.
    const auto best = std::min_element(f.profile_objective.begin(), f.profile_objective.end());
    EXPECT_NEAR(f.profile_parameter[static_cast<std::size_t>(best - f.profile_objective.begin())], f.parameter,
                0.3 / 8 + 1e-9);
    if (truth != 1.0) {
      EXPECT_LT(f.objective, 0.8 * f.start_objective);
    }
  }
}

TEST_F(Validation, FilmIndexFitRecoversABruggemanVoidFraction) {
  SceneOptions so;
  so.width = so.height = 96;
  const SceneRun r = RenderAndInvert(
      dir_, base_table_, so,
      [](InversionOptions& o) {
        o.fit_film_index = true;
        o.fit_sample_pixels = 2048;
        o.film_index.model = FilmIndexModel::kVoidFraction;
        o.film_index.lo = 0;
        o.film_index.hi = 0.6;
      },
      ModelWithFilm(FilmIndexModel::kVoidFraction, 0.2));
  ASSERT_TRUE(r.result.film_index);
  EXPECT_NEAR(r.result.film_index->parameter, 0.2, 0.02);
  EXPECT_NEAR(r.result.film_index->d0_nm, 118.0, 1.5);
}

TEST_F(Validation, GrainModelSceneWithAFacetLengthZeroTable) {
  // The L = 0 hypothesis: one thickness per grain; a table at L = 0 has
  // D = D0 per node, so free mode recovers each pixel's D0 = the grain's D.
  const std::string flat = dir_ / "l0.h5";
  WriteGrainTable(flat, Range(100, 136, 0.5), {30});
  SceneOptions so = NoiselessScene(48);
  so.model = SceneModel::kGrain;
  const SceneRun r = RenderAndInvert(dir_, flat, so, [](InversionOptions& o) {
    o.mode = InversionMode::kFree;
    o.gain = 0.8;
  });
  ASSERT_TRUE(r.result.truth.has_value());
  // D no longer follows θm at L = 0, and θm and −θm give the same colour (the
  // film angle is |θm|), so only |θm| is recoverable: compare that.
  EXPECT_LT(r.result.truth->d_rms_nm, 1.5);
  double sq = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < r.result.mask.size(); ++i) {
    if (!HasAnswer(r.result.mask[i]) || r.scene.mask[i] != kSceneMaskValid) continue;
    const double e = std::abs(r.result.theta_m_deg[i]) - std::abs(r.scene.theta_m_deg[i]);
    sq += e * e;
    ++n;
  }
  ASSERT_GT(n, 1000u);
  EXPECT_LT(std::sqrt(sq / static_cast<double>(n)), 1.0);
  // The ambiguity search sees the flank symmetry: a pixel answered at θm with
  // 2|θm| beyond the neighbourhood has −θm's node (the same colour) outside
  // its neighbourhood, so its gap is at most 0 and it is marked ambiguous;
  // mostly that node is the alternative itself (a negative gap: among the 64
  // candidates a node beat the k = 8 answer).
  ASSERT_TRUE(r.result.ambiguity);
  const AmbiguityResult& amb = *r.result.ambiguity;
  const double hood = amb.hood.theta_m_deg;
  EXPECT_DOUBLE_EQ(hood, 1.0);
  std::size_t flanked = 0, mirrored = 0;
  for (std::size_t i = 0; i < r.result.mask.size(); ++i) {
    if (!HasAnswer(r.result.mask[i])) continue;
    const double th = r.result.theta_m_deg[i];
    if (!(2 * std::abs(th) > hood + 1e-9)) continue;
    ++flanked;
    EXPECT_EQ(r.result.mask[i], kMaskAmbiguous) << i;
    EXPECT_LE(amb.gap_de00[i], 1e-6) << i;
    mirrored += std::abs(amb.alternative_theta_m_deg[i] + th) < 1e-6;
  }
  EXPECT_GT(flanked, 1000u);
  EXPECT_GT(mirrored, flanked * 9 / 10);
}

// ---- the joint global fit on scene families it was not designed
// around (tilt distributions, gains with saturation, noise, bit depths, D0
// near the table's edge, α across the axis, another material).  Each family
// is inverted twice: with the joint fit, and with the true globals given
// (the floor: what the table allows).

namespace joint {

// A table for the matrix: D0 100..140 nm at 1 nm, θm ±10.5° at 0.1°, α 4..62 at 2.
void WriteMatrixTable(const std::string& path, const FacetFilmModel& model) {
  TableSpec spec;
  spec.axes.d0_nm = Range(100, 140, 1);
  spec.axes.theta_m_deg = Range(-10.5, 10.5, 0.1);
  spec.axes.roughness = Range(4, 62, 2);
  WriteTableHdf5(GenerateTable(model, spec), path);
}

struct Family {
  const char* name;
  std::function<void(SceneOptions&)> scene;
};

SceneOptions Base(double d0, double alpha, double gain) {
  SceneOptions so;
  so.width = so.height = 128;
  so.d0_nm = d0;
  so.roughness = alpha;
  so.gain = gain;
  return so;
}

FacetFilmModel OtherMaterialModel() {
  // Brendel–Bormann Ti under a film 10 % less dense than the Sellmeier TiO2.
  FacetModelConfig c = DefaultModel().config();
  c.substrate = MaterialFromSpec("Ti-Rakic1998-BB");
  c.film = ScaleIndex(c.film, 0.9);
  return FacetFilmModel(c, Cie());
}

}  // namespace joint

class JointFitMatrix : public Validation {
 protected:
  void Check(const SceneOptions& so, const std::string& table, const FacetFilmModel& model = DefaultModel()) {
    const SceneRun fit = RenderAndInvert(dir_, table, so, {}, model);
    const SceneRun floor = RenderAndInvert(
        dir_, table, so,
        [&](InversionOptions& o) {
          o.d0_nm = so.d0_nm;
          o.roughness = so.roughness;
          o.gain = so.gain;
        },
        model);
    ASSERT_TRUE(fit.result.joint_fit && fit.result.truth && floor.result.truth);
    const JointFit& f = *fit.result.joint_fit;
    const double floor_rms = floor.result.truth->theta_rms_deg;
    std::cout << "  fitted D0 " << f.d0_nm << " alpha " << f.roughness << " g " << f.gain << "; theta RMS "
              << fit.result.truth->theta_rms_deg << " deg, floor " << floor_rms << " deg\n";
    EXPECT_NEAR(f.d0_nm, so.d0_nm, 0.5);
    EXPECT_NEAR(f.roughness, so.roughness, std::max(0.1 * so.roughness, 2.0));  // 10 % or one α step
    EXPECT_NEAR(f.gain / so.gain, 1.0, 0.01);
    EXPECT_LE(fit.result.truth->theta_rms_deg, 1.2 * floor_rms + 0.01);
    EXPECT_FALSE(f.d0_at_edge);
    EXPECT_FALSE(f.model_mismatch);
    for (const GlobalProfile& p : f.profiles) {
      EXPECT_TRUE(p.identifiable) << p.parameter;
      EXPECT_LE(p.lo, p.best) << p.parameter;
      EXPECT_GE(p.hi, p.best) << p.parameter;
    }
  }
  static void SetUpTestSuite() {
    Validation::SetUpTestSuite();
    matrix_table_ = (table_dir_ / "matrix.h5").string();
    joint::WriteMatrixTable(matrix_table_, DefaultModel());
  }
  static std::string matrix_table_;
};
std::string JointFitMatrix::matrix_table_;

// One row of the matrix: the scene's truth and how it differs from the
// defaults.
struct MatrixFamily {
  const char* name;
  double d0_nm, roughness, gain;
  void (*adjust)(SceneOptions&);
  bool other_material = false;
};

void PrintTo(const MatrixFamily& f, std::ostream* os) { *os << f.name; }

class JointFitFamilies : public JointFitMatrix, public ::testing::WithParamInterface<MatrixFamily> {};

TEST_P(JointFitFamilies, MeetTheTargets) {
  const MatrixFamily& f = GetParam();
  SceneOptions so = joint::Base(f.d0_nm, f.roughness, f.gain);
  f.adjust(so);
  if (!f.other_material) {
    Check(so, matrix_table_);
    return;
  }
  const FacetFilmModel model = joint::OtherMaterialModel();
  const std::string table = dir_ / "other.h5";
  joint::WriteMatrixTable(table, model);
  Check(so, table, model);
}

INSTANTIATE_TEST_SUITE_P(
    Families, JointFitFamilies,
    ::testing::Values(
        MatrixFamily{"PeakedAtZero", 118, 30, 0.8,
                     [](SceneOptions& s) {
                       s.tilt_centre_weight = 1;
                       s.tilt_centre_sd_deg = 1;
                     }},
        MatrixFamily{"WideMixtureGain095", 118, 30, 0.95,
                     [](SceneOptions& s) {
                       s.tilt_centre_sd_deg = 2;
                       s.tilt_side_sd_deg = 1.5;
                     }},
        MatrixFamily{"UniformTwoDnGain07Saturated", 112, 20, 0.7,
                     [](SceneOptions& s) {
                       s.tilt_distribution = TiltDistribution::kUniform;
                       s.tilt_uniform_max_deg = 10.2;
                       s.noise_dn = 2;
                       s.saturate_fraction = 0.21;
                     }},
        // Facets up to the cutoff at a narrow lobe: the dark, strongly tilted
        // facets' colours leave sRGB's gamut and a channel clips at 0 (about a
        // tenth of the pixels), which the fit must leave out
        // (global_fit.h ChannelClippedAtZero); with them D0 moved by 0.6 nm
        // on the 256² study scene.
        MatrixFamily{"UniformNarrowLobeGain12ClippedAtBlack", 127, 8, 1.2,
                     [](SceneOptions& s) {
                       s.tilt_distribution = TiltDistribution::kUniform;
                       s.saturate_fraction = 0.05;
                     }},
        MatrixFamily{"OneSidedSixteenBitThreeDn", 124, 40, 0.9,
                     [](SceneOptions& s) {
                       s.tilt_centre_weight = 0.3;
                       s.tilt_side_mean_deg = 6;
                       s.tilt_side_sd_deg = 2;
                       s.tilt_positive_fraction = 1;
                       s.bits = 16;
                       s.noise_dn = 3;
                     }},
        // D0 3 nm from the table's first value, α near the axis start, gain
        // 1.2 (many pixels saturate), 3 DN noise.
        MatrixFamily{"BimodalNoFlatPeakNearTheD0EdgeGain12", 103, 6, 1.2,
                     [](SceneOptions& s) {
                       s.tilt_centre_weight = 0;
                       s.tilt_side_mean_deg = 5;
                       s.tilt_side_sd_deg = 1.5;
                       s.noise_dn = 3;
                     }},
        MatrixFamily{"HighRoughnessGain06", 130, 56, 0.6,
                     [](SceneOptions& s) {
                       s.tilt_centre_weight = 0.5;
                       s.tilt_side_mean_deg = 4;
                     }},
        MatrixFamily{"AnotherMaterial", 121, 24, 0.85, [](SceneOptions&) {}, true}),
    [](const ::testing::TestParamInfo<MatrixFamily>& param) { return std::string(param.param.name); });

TEST_F(JointFitMatrix, AllFacetsFlatAreReportedAsNotIdentifiable) {
  // θm = 0 everywhere: every pixel has one colour (plus noise), w = cos^α θm
  // = 1 for every α, and D0 trades with a common θm (D = D0 + L tan θm), the
  // gain with the lobe weight of that θm: α, D0 and g are not observable.
  // The fit must say so — every global it cannot pin down flagged not
  // identifiable — instead of reporting a confident wrong number.
  SceneOptions so = joint::Base(118, 30, 0.8);
  so.tilt_centre_weight = 1;
  so.tilt_centre_sd_deg = 0;
  const SceneRun r = RenderAndInvert(dir_, matrix_table_, so);
  ASSERT_TRUE(r.result.joint_fit);
  const JointFit& f = *r.result.joint_fit;
  const std::map<std::string, std::pair<double, double>> truth_tol = {
      {"d0_nm", {118, 0.5}}, {"roughness", {30, 3}}, {"gain", {0.8, 0.008}}};
  bool saw_alpha = false;
  for (const GlobalProfile& p : f.profiles) {
    const auto [truth, tol] = truth_tol.at(p.parameter);
    std::cout << "  " << p.parameter << " " << p.best << " [" << p.lo << ", " << p.hi << "] identifiable "
              << p.identifiable << " resolution " << p.resolution << " noise bias " << p.noise_bias << " se "
              << p.standard_error << "\n";
    if (p.parameter == "roughness") {
      saw_alpha = true;
      EXPECT_FALSE(p.identifiable);
      EXPECT_TRUE(p.lo_open && p.hi_open);
    }
    // Never confidently wrong: off by more than the tolerance only when flagged.
    if (std::abs(p.best - truth) > tol) {
      EXPECT_FALSE(p.identifiable) << p.parameter;
    }
  }
  EXPECT_TRUE(saw_alpha);
}

TEST_F(JointFitMatrix, NoiseBiasCorrectionHoldsAGlobalTheDataDoNotIdentify) {
  // The validation matrix's one-sided frame at D0 103 nm, g 0.6 (86 % of
  // its pixels saturated): D0 is not identifiable there, α and g are.  With
  // --noise-bias on, the correction is solved for α and g with D0 held and
  // D0 is not corrected; solved through the nearly singular Hessian, D0's
  // noisy step had moved α by 1.5 standard errors.
  SceneOptions so = joint::Base(103, 16, 0.6);
  so.width = so.height = 256;
  so.seed = 7;
  so.noise_dn = 2;
  so.tilt_centre_weight = 0.3;
  so.tilt_side_mean_deg = 6;
  so.tilt_side_sd_deg = 2;
  so.tilt_positive_fraction = 1;
  const SceneRun fit = RenderAndInvert(dir_, matrix_table_, so, [](InversionOptions& o) {
    o.joint.noise_bias_correction = true;
  });
  ASSERT_TRUE(fit.result.joint_fit);
  const double z = IntervalZ(0.95);
  for (const GlobalProfile& p : fit.result.joint_fit->profiles) {
    std::cout << "  " << p.parameter << " " << p.best << " [" << p.lo << ", " << p.hi << "] identifiable "
              << p.identifiable << " corrected " << p.noise_bias_corrected << " bias " << p.noise_bias << " ± "
              << p.noise_bias_sd << " nonlinearity " << p.noise_bias_nonlinearity << "\n";
    if (p.parameter == "d0_nm") {
      EXPECT_FALSE(p.identifiable);
      EXPECT_FALSE(p.noise_bias_corrected);
      continue;
    }
    ASSERT_TRUE(p.identifiable) << p.parameter;
    EXPECT_TRUE(p.noise_bias_corrected) << p.parameter;
    // The correction's error: its noise and its nonlinearity in quadrature.
    EXPECT_NEAR(p.noise_bias_error, std::hypot(p.noise_bias_sd, p.noise_bias_nonlinearity / z),
                1e-12 * std::abs(p.best));
    const double truth = p.parameter == "roughness" ? 16.0 : 0.6;
    const double tol = p.parameter == "roughness" ? 1.6 : 0.006;
    EXPECT_NEAR(p.best, truth, tol) << p.parameter;
  }
}

TEST_F(JointFitMatrix, NoiseBiasWidenKeepsTheAnswerAndTakesTheHullOfBothIntervals) {
  // --noise-bias widen: the same estimate as --noise-bias on, the answer
  // of --noise-bias off, and each identifiable global's interval the hull
  // of the off and the on intervals (three independent runs of one frame;
  // the simulated bias, which widens them too, is off here and tested below).
  SceneOptions so = joint::Base(118, 30, 0.8);
  so.noise_dn = 2;
  so.seed = 11;
  const auto run = [&](bool correct, bool widen) {
    return RenderAndInvert(dir_, matrix_table_, so, [&](InversionOptions& o) {
      o.joint.noise_bias_correction = correct;
      o.joint.noise_bias_widen = widen;
      o.joint.simulated_bias = false;
    });
  };
  const SceneRun off = run(false, false), on = run(true, false), widen = run(false, true);
  ASSERT_TRUE(off.result.joint_fit && on.result.joint_fit && widen.result.joint_fit);
  const JointFit &a = *off.result.joint_fit, &b = *on.result.joint_fit, &w = *widen.result.joint_fit;
  EXPECT_EQ(w.d0_nm, a.d0_nm);
  EXPECT_EQ(w.roughness, a.roughness);
  EXPECT_EQ(w.gain, a.gain);
  int widened = 0;
  for (std::size_t i = 0; i < w.profiles.size(); ++i) {
    const GlobalProfile &pa = a.profiles[i], &pb = b.profiles[i], &pw = w.profiles[i];
    ASSERT_EQ(pw.parameter, pa.parameter);
    EXPECT_EQ(pw.best, pa.best) << pw.parameter;
    EXPECT_NEAR(pw.noise_bias, pb.noise_bias, 1e-12 * std::abs(pb.best)) << pw.parameter;
    EXPECT_FALSE(pw.noise_bias_corrected);
    if (!pb.noise_bias_corrected) continue;
    ASSERT_TRUE(pw.noise_bias_widened) << pw.parameter;
    ++widened;
    const double tol = 1e-9 * std::abs(pa.best);
    EXPECT_NEAR(pw.lo, std::min(pa.lo, pb.lo), tol) << pw.parameter;
    EXPECT_NEAR(pw.hi, std::max(pa.hi, pb.hi), tol) << pw.parameter;
    // Wider than the off interval on the side the correction points to.
    if (pb.noise_bias > 0) {
      EXPECT_LT(pw.lo, pa.lo) << pw.parameter;
    }
    if (pb.noise_bias < 0) {
      EXPECT_GT(pw.hi, pa.hi) << pw.parameter;
    }
  }
  EXPECT_EQ(widened, 3);
}

TEST_F(JointFitMatrix, SimulatedBiasAgreesWithTheMeanErrorOfLowNoiseEightBitFrames) {
  // 8-bit frames at 0.5 DN: the codes are rounded with little noise to
  // dither them, and the fit is biased (here the gain low, D0 and alpha
  // high, each about four standard errors of the mean over twelve frames);
  // SIMEX, which adds noise to codes already rounded, gave the wrong sign.
  // Over twelve frames of one sample (other seeds) the mean simulated bias
  // must agree with the mean error within three combined standard errors
  // of the two means, with the same sign.  On the first frame the answer
  // and the statistical interval are those of a run without the
  // simulation, and the interval is the hull of the statistical one moved
  // by the bias (widened by z times its SD), which replaces SIMEX's hull.
  const double truth[3] = {118, 30, 0.85};
  const int frames = 12;
  std::vector<double> error[3], simulated[3];
  for (int k = 0; k < frames; ++k) {
    SceneOptions so = joint::Base(truth[0], truth[1], truth[2]);
    so.width = so.height = 256;
    so.noise_dn = 0.5;
    so.seed = 1 + static_cast<std::uint64_t>(k);
    const SceneRun with = RenderAndInvert(dir_, matrix_table_, so);
    ASSERT_TRUE(with.result.joint_fit);
    const JointFit& w = *with.result.joint_fit;
    ASSERT_EQ(w.profiles.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) {
      const GlobalProfile& p = w.profiles[i];
      ASSERT_TRUE(p.simulated_bias_widened) << p.parameter;
      error[i].push_back(p.best - truth[i]);
      simulated[i].push_back(p.simulated_bias);
    }
    if (k > 0) continue;
    const SceneRun without = RenderAndInvert(dir_, matrix_table_, so, [](InversionOptions& o) {
      o.joint.simulated_bias = false;
    });
    ASSERT_TRUE(without.result.joint_fit);
    const JointFit& n = *without.result.joint_fit;
    EXPECT_EQ(w.gain, n.gain);
    EXPECT_EQ(w.d0_nm, n.d0_nm);
    for (std::size_t i = 0; i < 3; ++i) {
      const GlobalProfile &p = w.profiles[i], &q = n.profiles[i];
      EXPECT_FALSE(q.simulated_bias_widened) << p.parameter;
      EXPECT_TRUE(std::isnan(q.simulated_bias)) << p.parameter;
      EXPECT_EQ(p.statistical_lo, q.statistical_lo) << p.parameter;
      EXPECT_EQ(p.statistical_hi, q.statistical_hi) << p.parameter;
      EXPECT_TRUE(q.noise_bias_widened) << p.parameter;
      EXPECT_FALSE(p.noise_bias_widened) << p.parameter;
      EXPECT_EQ(p.noise_bias, q.noise_bias) << p.parameter;  // still estimated and reported
      const double widen = IntervalZ(0.95) * p.simulated_bias_sd, moved = p.best - p.simulated_bias;
      EXPECT_NEAR(p.lo, std::min(p.statistical_lo, moved - std::hypot(p.best - p.statistical_lo, widen)),
                  1e-12 * p.best)
          << p.parameter;
      EXPECT_NEAR(p.hi, std::max(p.statistical_hi, moved + std::hypot(p.statistical_hi - p.best, widen)),
                  1e-12 * p.best)
          << p.parameter;
    }
  }
  const auto mean_and_sem = [](const std::vector<double>& v) {
    double m = 0, ss = 0;
    for (double x : v) m += x / static_cast<double>(v.size());
    for (double x : v) ss += (x - m) * (x - m);
    return std::make_pair(m, std::sqrt(ss / static_cast<double>(v.size() - 1) / static_cast<double>(v.size())));
  };
  for (int i = 0; i < 3; ++i) {
    const auto [e, e_sem] = mean_and_sem(error[i]);
    const auto [b, b_sem] = mean_and_sem(simulated[i]);
    std::cout << "  global " << i << ": mean error " << e << " (SE " << e_sem << "), mean simulated bias " << b
              << " (SE " << b_sem << ")\n";
    EXPECT_GT(std::abs(e), 2.5 * e_sem) << i;  // a bias to find
    EXPECT_GT(e * b, 0) << i;
    EXPECT_LT(std::abs(e - b), 3 * std::hypot(e_sem, b_sem)) << i;
  }
}

TEST_F(JointFitMatrix, TrimmedObjectiveIsNotDraggedByOutlierPixels) {
  // 6 % of the pixels replaced by random colours (dust, debris): the trimmed
  // objective (the default) keeps the globals within the matrix's
  // tolerances.
  SceneOptions so = joint::Base(118, 30, 0.8);
  so.tilt_centre_sd_deg = 2;
  SceneRun r;
  r.scene = RenderScene(DefaultModel(), so);
  std::mt19937_64 rng(6);
  std::uniform_int_distribution<int> code(20, 235);
  std::uniform_real_distribution<double> u(0, 1);
  for (std::size_t i = 0; i < r.scene.image.pixel_count(); ++i)
    if (u(rng) < 0.06)
      for (int c = 0; c < 3; ++c) r.scene.image.rgb[i * 3 + c] = static_cast<std::uint16_t>(code(rng));
  WriteSceneFiles(r.scene, so, SceneProvenance{}, dir_.str());
  for (const FitObjective objective : {FitObjective::kTrimmed, FitObjective::kMean}) {
    InversionOptions o;
    o.joint.objective = objective;
    InversionFiles files;
    files.image = dir_ / "image.png";
    files.table = matrix_table_;
    const InversionResult res = InvertFiles(files, o);
    ASSERT_TRUE(res.joint_fit);
    std::cout << "  " << FitObjectiveName(objective) << ": D0 " << res.joint_fit->d0_nm << " alpha "
              << res.joint_fit->roughness << " g " << res.joint_fit->gain << "\n";
    if (objective == FitObjective::kTrimmed) {
      EXPECT_NEAR(res.joint_fit->d0_nm, 118, 0.5);
      EXPECT_NEAR(res.joint_fit->roughness, 30, 3);
      EXPECT_NEAR(res.joint_fit->gain, 0.8, 0.008);
    }
  }
}

TEST_F(JointFitMatrix, FilmIndexAsAFourthCoordinate) {
  // A film 3 % less dense than the table's: --fit film-index recovers the
  // scale within 0.005, D0 within 1 nm, α within 4, g within 1.5 %, and θm
  // within 1.5× the floor of a table made at the true index with the true
  // globals.
  const FacetFilmModel truth_model = ModelWithFilm(FilmIndexModel::kScale, 0.97);
  SceneOptions so = joint::Base(118, 30, 0.95);
  const SceneRun r = RenderAndInvert(
      dir_, matrix_table_, so, [](InversionOptions& o) { o.fit_film_index = true; }, truth_model);
  ASSERT_TRUE(r.result.joint_fit && r.result.truth && r.result.film_index);
  const JointFit& f = *r.result.joint_fit;
  const std::string true_table = dir_ / "true_index.h5";
  joint::WriteMatrixTable(true_table, truth_model);
  const SceneRun floor = RenderAndInvert(
      dir_, true_table, so,
      [&](InversionOptions& o) {
        o.d0_nm = so.d0_nm;
        o.roughness = so.roughness;
        o.gain = so.gain;
      },
      truth_model);
  std::cout << "  scale " << f.film_parameter << " D0 " << f.d0_nm << " alpha " << f.roughness << " g " << f.gain
            << "; theta RMS " << r.result.truth->theta_rms_deg << " floor " << floor.result.truth->theta_rms_deg
            << "\n";
  EXPECT_NEAR(f.film_parameter, 0.97, 0.005);
  EXPECT_NEAR(f.d0_nm, 118, 1.0);
  EXPECT_NEAR(f.roughness, 30, 4);
  EXPECT_NEAR(f.gain / 0.95, 1.0, 0.015);
  EXPECT_LE(r.result.truth->theta_rms_deg, 1.5 * floor.result.truth->theta_rms_deg);
  EXPECT_NEAR(r.result.film_index->parameter, f.film_parameter, 1e-12);
}

// Scenes through a camera whose white-balance gains are (1.08, 1, 0.9),
// read as sRGB (gains 1) and inverted with the gains fitted (--fit
// white-balance, invert/joint_fit.h).
constexpr double kTrueGainR = 1.08, kTrueGainB = 0.9;

SceneOptions ThroughTheGainsCamera(SceneOptions so) {
  so.camera.gains = {kTrueGainR, 1.0, kTrueGainB};
  return so;
}

TEST_F(JointFitMatrix, WhiteBalanceFitRecoversTheCamerasGains) {
  // The paper's tilt mixture (a wide range of colours): both gains flagged
  // identifiable, within 1 % of the truth and their intervals holding it; the
  // per-pixel solve reads the image at the fitted gains, so θm meets the
  // joint fit's target against the floor (true camera, true globals given).
  const SceneOptions so = ThroughTheGainsCamera(joint::Base(118, 30, 0.8));
  const SceneRun r = RenderAndInvert(dir_, matrix_table_, so, [](InversionOptions& o) { o.fit_white_balance = true; });
  const SceneRun floor = RenderAndInvert(dir_, matrix_table_, so, [&](InversionOptions& o) {
    o.camera = so.camera;
    o.d0_nm = so.d0_nm;
    o.roughness = so.roughness;
    o.gain = so.gain;
  });
  ASSERT_TRUE(r.result.joint_fit && r.result.truth && floor.result.truth);
  const JointFit& f = *r.result.joint_fit;
  ASSERT_TRUE(f.white_balance_fitted);
  std::cout << "  gains " << f.white_balance[0] << ", " << f.white_balance[1] << ", " << f.white_balance[2]
            << "; D0 " << f.d0_nm << " alpha " << f.roughness << " g " << f.gain << "; theta RMS "
            << r.result.truth->theta_rms_deg << " floor " << floor.result.truth->theta_rms_deg << "\n";
  EXPECT_EQ(f.white_balance[1], 1.0);  // w_G is held
  int seen = 0;
  for (const GlobalProfile& p : f.profiles) {
    if (p.parameter != "white_balance_r" && p.parameter != "white_balance_b") continue;
    ++seen;
    const double truth = p.parameter == "white_balance_r" ? kTrueGainR : kTrueGainB;
    std::cout << "  " << p.parameter << " " << p.best << " [" << p.lo << ", " << p.hi << "] resolution "
              << p.resolution << " noise bias " << p.noise_bias << " se " << p.standard_error << "\n";
    EXPECT_TRUE(p.identifiable) << p.parameter;
    EXPECT_NEAR(p.best / truth, 1.0, 0.01) << p.parameter;
    // The statistical interval at 95 % is ±0.1–0.15 % here, and the gains
    // are off by up to about 4 of its standard errors (measured: w_R
    // +0.14 %, 3.7 SE): the excess error that docs/validation.md
    // ("Interval coverage") reports, not held by the interval.  Held: the
    // truth within 5 standard errors.
    EXPECT_LE(std::abs(p.best - truth), 5 * p.standard_error) << p.parameter;
  }
  EXPECT_EQ(seen, 2);
  EXPECT_EQ(r.result.camera.gains, f.white_balance);
  EXPECT_NEAR(f.d0_nm, 118, 0.5);
  EXPECT_NEAR(f.gain / 0.8, 1.0, 0.01);
  EXPECT_LE(r.result.truth->theta_rms_deg, 1.2 * floor.result.truth->theta_rms_deg + 0.01);
}

TEST_F(JointFitMatrix, WhiteBalanceOfANarrowColourRangeIsFlaggedNotConfidentlyWrong) {
  // Facets peaked at 0° (SD 1°) at D0 126 nm: the colours span a short arc,
  // along which D0, g and the two gains trade (white_balance_study: both
  // gains flagged there).  A gain may be flagged not identifiable; one that
  // is not flagged must be within 1 % and inside its interval.
  SceneOptions so = ThroughTheGainsCamera(joint::Base(126, 30, 0.8));
  so.tilt_centre_weight = 1;
  so.tilt_centre_sd_deg = 1;
  const SceneRun r = RenderAndInvert(dir_, matrix_table_, so, [](InversionOptions& o) { o.fit_white_balance = true; });
  ASSERT_TRUE(r.result.joint_fit);
  int flagged = 0;
  for (const GlobalProfile& p : r.result.joint_fit->profiles) {
    if (p.parameter != "white_balance_r" && p.parameter != "white_balance_b") continue;
    const double truth = p.parameter == "white_balance_r" ? kTrueGainR : kTrueGainB;
    std::cout << "  " << p.parameter << " " << p.best << " [" << p.lo << ", " << p.hi << "] identifiable "
              << p.identifiable << " resolution " << p.resolution << " noise bias " << p.noise_bias << " se "
              << p.standard_error << "\n";
    EXPECT_LE(p.lo, truth) << p.parameter;  // the interval holds the truth either way
    EXPECT_GE(p.hi, truth) << p.parameter;
    if (p.identifiable) {
      EXPECT_NEAR(p.best / truth, 1.0, 0.01) << p.parameter;
    } else {
      ++flagged;
      EXPECT_GT(0.5 * std::log(p.hi / p.lo), std::log(1.02)) << p.parameter;  // flagged: a wide interval
    }
  }
  EXPECT_GE(flagged, 1);
}

TEST_F(Validation, WhiteBalanceFitRefusesWhatContradictsIt) {
  // Each refused in one line naming the white-balance fit and what was
  // expected, before any work (no table is read for the option checks).
  SceneOptions so;
  so.width = so.height = 16;
  const Scene scene = RenderScene(DefaultModel(), so);
  WriteSceneFiles(scene, so, SceneProvenance{}, dir_.str());
  InversionFiles files;
  files.image = dir_ / "image.png";
  files.table = base_table_;
  const auto message = [&](const std::function<void(InversionOptions&)>& adjust) -> std::string {
    InversionOptions o;
    o.fit_white_balance = true;
    adjust(o);
    try {
      InvertFiles(files, o);
    } catch (const InputError& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_EQ(message([](InversionOptions& o) { o.camera.gains = {1.08, 1.0, 0.9}; }),
            "white-balance fit: the camera profile (builtin:srgb) fixes the gains at 1.08, 1, 0.9; expected gains "
            "1, 1, 1 in a profile whose gains are fitted (set them to 1, or do not fit the white balance)");
  const std::string needs_joint =
      "white-balance fit: needs the paper mode and the joint D0 method (the gains are coordinates of the joint fit)";
  EXPECT_EQ(message([](InversionOptions& o) { o.d0_method = InversionOptions::D0Method::kSweep; }), needs_joint);
  {
    // A table at 0.25° in θm: refused, not answered with biased gains.
    const std::string coarse = dir_ / "coarse.h5";
    WriteTable(coarse, Range(110, 126, 1), Range(20, 40, 10), 0.25);
    files.table = coarse;
    EXPECT_EQ(message([](InversionOptions&) {}),
              "white-balance fit: the table's theta_m step is 0.25 deg; expected at most 0.1 deg (on coarser tables "
              "the gains come out biased with narrow intervals; regenerate the table with --theta ...:0.1)");
    files.table = base_table_;
  }
  EXPECT_EQ(message([](InversionOptions& o) { o.mode = InversionMode::kFree; }), needs_joint);
  EXPECT_EQ(message([](InversionOptions& o) {
              o.given_globals = InversionOptions::GivenGlobals{118, 30, 0.8};
            }),
            "white-balance fit: not with given globals (the gains would be globals of that other fit too); fit them "
            "per image");
  // The command line: the quantity named by its flag; --shared-globals refused.
  std::ostringstream out, err;
  const std::string camera = dir_ / "gains.json";
  std::ofstream(camera) << R"({"format": "filmcolor-camera-profile", "version": 1, "illuminant": "D65",
    "linearisation": {"curve": "srgb"}, "gains": [1.08, 1.0, 0.9],
    "matrix": [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]})";
  EXPECT_EQ(RunInvert({"invert", "--image", files.image, "--table", base_table_, "--out", dir_ / "out", "--camera",
                       camera, "--fit", "white-balance", "--quiet"},
                      out, err),
            1);
  EXPECT_NE(err.str().find("invert: error: --fit white-balance: the camera profile (file:"), std::string::npos)
      << err.str();
  err.str("");
  EXPECT_EQ(RunInvert({"invert", "--image", files.image, "--image", files.image, "--table", base_table_, "--out",
                       dir_ / "out", "--fit", "film-index,white-balance", "--shared-globals", "--quiet"},
                      out, err),
            1);
  EXPECT_EQ(err.str(), "invert: error: --fit white-balance: not with --shared-globals (the gains would be shared "
                       "globals too); fit them per frame without --shared-globals\n");
  err.str("");
  EXPECT_EQ(RunInvert({"invert", "--image", files.image, "--table", base_table_, "--out", dir_ / "out", "--fit",
                       "white-balance", "--white-balance-range", "1.1:2", "--quiet"},
                      out, err),
            1);
  EXPECT_EQ(err.str(), "invert: error: --white-balance-range: expected LO:HI with 0 < LO < 1 < HI, got 1.1:2\n");
}

TEST_F(Validation, SweepMethodStillReproducesThePaper) {
  // --d0-method sweep: D0 is a table node from the θm = 0 sweep, α a node.
  SceneOptions so;
  so.width = so.height = 64;
  const SceneRun r = RenderAndInvert(dir_, base_table_, so,
                                     [](InversionOptions& o) { o.d0_method = InversionOptions::D0Method::kSweep; });
  ASSERT_TRUE(r.result.d0_sweep);
  EXPECT_FALSE(r.result.joint_fit);
  EXPECT_DOUBLE_EQ(r.result.d0_fit_nm, r.result.d0_sweep->d0_nm[r.result.d0_sweep->best]);
  EXPECT_DOUBLE_EQ(std::fmod(r.result.roughness_fit, 2.0), 0.0);  // a node of 20..40 at 2
}

}  // namespace
}  // namespace filmcolor
