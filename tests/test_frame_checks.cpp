// What invert does with frames that break the model: the predicted
// in-model residual (invert/pixel_uncertainty.h) against a Monte Carlo, the
// outlier mask and the residual ratio (invert/model_check.h) against
// counts done by hand, and the field check (invert/field_check.h) on scenes
// that carry each departure (lutgen/scene.h step 6) and on its controls.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "common/colour/ciede2000.h"
#include "common/core/mask_codes.h"
#include "common/core/units.h"
#include "common/io/cie_files.h"
#include "common/io/table_io.h"
#include "common/table/table_generator.h"
#include "invert/brent_minimum.h"
#include "invert/camera.h"
#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "invert/map_export.h"
#include "invert/model_check.h"
#include "invert/height_analysis.h"
#include "invert/pixel_uncertainty.h"
#include "invert/tilt_scale.h"
#include "common/core/stencil.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "tests/camera_test_util.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

using filmcolor_test::TempDir;

const CieData& Cie() {
  static const CieData cie = LoadCieData();
  return cie;
}

FacetFilmModel DefaultModel() { return FacetFilmModel(DefaultFacetModelConfig(), Cie()); }

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(std::round((a + step * i) * 1e9) / 1e9);
  return v;
}

Vec3 Along(const Vec3& p, const Vec3& t, double s) { return {p[0] + s * t[0], p[1] + s * t[1], p[2] + s * t[2]}; }

// ---- The predicted in-model residual ----------------------------------------

TEST(PredictedResidual, IsTheRmsDistanceOfNoisyColoursToTheCurve) {
  // A 16-bit colour with 40 codes of noise per channel, and a straight
  // "column" through its colour in three directions: the RMS over 3000
  // noisy copies of the exact ΔE00 distance to the line (Brent over the
  // line's parameter) against the prediction (no rounding).
  const CameraProfile camera = SrgbCameraProfile();
  const CameraDecoder decoder(camera, 65535);
  const Vec3 white{95.047, 100.0, 108.883};
  const std::array<double, 3> sigma{40.0, 40.0, 40.0};
  const double gain = 1.0;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> e(0, 40.0);
  const std::array<std::uint16_t, 3> rgb{30000, 20000, 12000};
  const Vec3 lab0 = XyzImageToLab(decoder.Xyz(rgb[0], rgb[1], rgb[2]), gain, white);
  for (const Vec3& tangent : {Vec3{0.0, 3.0, -2.0}, Vec3{1.5, 0.5, 0.5}, Vec3{0.2, -0.4, 4.0}}) {
    const PixelUncertainty u =
        PixelThetaUncertainty(lab0, tangent, rgb, sigma, decoder, gain, white, 0.0, 200.0, 0.0);
    double sum = 0;
    const int n = 3000;
    for (int i = 0; i < n; ++i) {
      const Vec3 lab = XyzImageToLab(
          decoder.XyzAt(rgb[0] + e(rng), rgb[1] + e(rng), rgb[2] + e(rng)), gain, white);
      const double d =
          BrentMinimum([&](double s) { return DeltaE2000(lab, Along(lab0, tangent, s)); }, -2.0, 2.0, 1e-7).second;
      sum += d * d;
    }
    EXPECT_NEAR(u.residual_rms_de00 / std::sqrt(sum / n), 1.0, 0.05) << tangent[0] << "," << tangent[2];
    // Less than the full noise (its part along the curve does not count).
    EXPECT_LT(u.residual_rms_de00, 1.0);
  }
}

TEST(PredictedResidual, HoldsNearNeutralColoursWhereTheHueTurnsWithTheNoise) {
  // A grey-cyan 8-bit colour (C*ab about 5) with 3 codes of noise: a step
  // of one SD turns its hue by tens of degrees.  The prediction against the
  // same Monte Carlo as above, for columns in three directions.  (Taken by
  // polarising ΔE00, the orthogonal part came out 0 here: 0.08 ΔE00 for an
  // observed 1.3, and 3.9 % of a bright in-model frame masked.)
  const CameraProfile camera = SrgbCameraProfile();
  const CameraDecoder decoder(camera, 255);
  const Vec3 white{95.047, 100.0, 108.883};
  const std::array<double, 3> sigma{3.0, 3.0, 3.0};
  std::mt19937_64 rng(12);
  std::normal_distribution<double> e(0, 3.0);
  const std::array<std::uint16_t, 3> rgb{177, 190, 195};
  const Vec3 lab0 = XyzImageToLab(decoder.Xyz(rgb[0], rgb[1], rgb[2]), 1.0, white);
  ASSERT_LT(std::hypot(lab0[1], lab0[2]), 8.0);
  for (const Vec3& tangent : {Vec3{0.0, 3.0, -2.0}, Vec3{1.5, 0.5, 0.5}, Vec3{0.2, -0.4, 4.0}}) {
    const PixelUncertainty u = PixelThetaUncertainty(lab0, tangent, rgb, sigma, decoder, 1.0, white, 0.0, 200.0, 0.0);
    double sum = 0;
    const int n = 3000;
    for (int i = 0; i < n; ++i) {
      const Vec3 lab = XyzImageToLab(decoder.XyzAt(rgb[0] + e(rng), rgb[1] + e(rng), rgb[2] + e(rng)), 1.0, white);
      const double d =
          BrentMinimum([&](double s) { return DeltaE2000(lab, Along(lab0, tangent, s)); }, -2.0, 2.0, 1e-7).second;
      sum += d * d;
    }
    EXPECT_NEAR(u.residual_rms_de00 / std::sqrt(sum / n), 1.0, 0.10) << tangent[0] << "," << tangent[2];
  }
}

TEST(PredictedResidual, TheRoundingToNodesAddsSpacingSquaredOverTwelve) {
  // Noise of a hundredth of a code: the residual is the distance along the
  // line to the nearest node, uniform within ± h/2, RMS h |t|_G / √12.
  const CameraProfile camera = SrgbCameraProfile();
  const CameraDecoder decoder(camera, 65535);
  const Vec3 white{95.047, 100.0, 108.883};
  const std::array<std::uint16_t, 3> rgb{30000, 20000, 12000};
  const Vec3 lab0 = XyzImageToLab(decoder.Xyz(rgb[0], rgb[1], rgb[2]), 1.0, white);
  const Vec3 tangent{0.0, 3.0, -2.0};  // Lab per degree
  const double h = 0.1;
  const PixelUncertainty u =
      PixelThetaUncertainty(lab0, tangent, rgb, {0.01, 0.01, 0.01}, decoder, 1.0, white, 0.0, 200.0, h);
  // The same by hand: the RMS over offsets uniform in ±h/2 of ΔE00 along the line.
  double sum = 0;
  const int n = 2001;
  for (int i = 0; i < n; ++i) {
    const double s = -0.5 * h + h * i / (n - 1);
    const double d = DeltaE2000(lab0, Along(lab0, tangent, s));
    sum += d * d;
  }
  EXPECT_NEAR(u.residual_rms_de00 / std::sqrt(sum / n), 1.0, 0.01);
}

// ---- The outlier mask and the residual ratio ---------------------------------

TEST(ModelCheck, MasksBeyondKTimesTheOwnPredictionAndRatiosTheRest) {
  const std::vector<float> de{0.5f, 2.49f, 2.51f, 1.0f, 9.0f, 0.3f};
  const std::vector<float> predicted{0.5f, 0.5f, 0.5f, std::numeric_limits<float>::quiet_NaN(), 1.0f, 0.3f};
  const std::vector<double> weight{10, 1, 2, 5, 3, 4};
  const std::vector<std::uint8_t> answered{1, 1, 1, 1, 1, 0};
  ModelCheckOptions o;
  o.outlier_k = 5.0;
  o.mismatch_ratio = 1.5;
  std::vector<std::uint8_t> outlier;
  const ModelCheck c = CheckModel(de, predicted, weight, answered, o, outlier);
  EXPECT_EQ(outlier, (std::vector<std::uint8_t>{0, 0, 1, 0, 1, 0}));
  EXPECT_EQ(c.outlier_pixels, 5u);       // 2 + 3
  EXPECT_EQ(c.unpredicted_pixels, 5u);   // the NaN prediction
  EXPECT_EQ(c.checked_pixels, 16u);      // 10 + 1 + 2 + 3
  // Kept: 0 (w 10) and 1 (w 1).
  const double r2 = (10 * 0.25 + 1 * 2.49 * 2.49) / 11, p2 = (10 * 0.25 + 1 * 0.25) / 11;
  EXPECT_NEAR(c.residual_rms_de00, std::sqrt(r2), 1e-6);
  EXPECT_NEAR(c.predicted_rms_de00, std::sqrt(p2), 1e-6);
  EXPECT_NEAR(c.residual_ratio, std::sqrt(r2 / p2), 1e-6);
  EXPECT_TRUE(c.model_mismatch);  // 1.69 > 1.5
  o.mismatch_ratio = 2.0;
  EXPECT_FALSE(CheckModel(de, predicted, weight, answered, o, outlier).model_mismatch);
  o.outlier_k = std::numeric_limits<double>::infinity();
  EXPECT_EQ(CheckModel(de, predicted, weight, answered, o, outlier).outlier_pixels, 0u);
  EXPECT_THROW(CheckModelCheckOptions(ModelCheckOptions{0.0, 1.5}), InputError);
  EXPECT_THROW(CheckModelCheckOptions(ModelCheckOptions{5.0, 1.0}), InputError);
}

// ---- The θm scale against a height map --------------------------------------

TEST(TiltScale, TheSpecimensPlaneIsRemovedAndTheRatioIsTheScale) {
  // A tilted specimen (slope 0.1 in x, 0.05 in y) carrying a bowl
  // symmetric about the centre (its own least-squares plane is flat): the
  // plane is removed, the bowl's stencil tilts remain; colour θm of 1.5 ×
  // those tilts gives the ratio 1.5.
  const int W = 41, H = 31;
  const double pitch = 200.0;
  HeightMap bowl{W, H, std::vector<float>(static_cast<std::size_t>(W * H))};
  HeightMap tilted = bowl;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double f = 3.0 * ((x - 20.0) * (x - 20.0) + (y - 15.0) * (y - 15.0));
      bowl.height_nm[static_cast<std::size_t>(y * W + x)] = static_cast<float>(f);
      tilted.height_nm[static_cast<std::size_t>(y * W + x)] =
          static_cast<float>(f + 0.1 * pitch * x + 0.05 * pitch * y);
    }
  const NormalMap n = ComputeNormals(bowl, pitch);
  std::vector<float> theta(n.tilt_deg.size());
  for (std::size_t i = 0; i < theta.size(); ++i) theta[i] = 1.5f * n.tilt_deg[i];
  const TiltScaleCheck c = CheckTiltScale(tilted, pitch, theta, std::vector<std::uint8_t>(theta.size(), 1));
  EXPECT_EQ(c.pixels, theta.size());
  EXPECT_NEAR(c.ratio, 1.5, 2e-3);
  EXPECT_NEAR(c.specimen_tilt_deg, RadToDeg(std::atan(std::hypot(0.1, 0.05))), 1e-3);
  EXPECT_TRUE(c.map_resolves_tilts);
  // A map quantised to 0.1 µm steps at 200 nm: its resolution, 14°, is
  // reported and the map does not resolve these tilts.
  HeightMap coarse = tilted;
  for (float& h : coarse.height_nm) h = 100.0f * std::round(h / 100.0f);
  const TiltScaleCheck q = CheckTiltScale(coarse, pitch, theta, std::vector<std::uint8_t>(theta.size(), 1));
  EXPECT_NEAR(q.height_tilt_resolution_deg, RadToDeg(std::atan(100.0 / 400.0)), 1e-9);
  EXPECT_FALSE(q.map_resolves_tilts);
}

// The plane's quantisation SD.  (1) Where every stored height is a region
// of its own the errors are independent: SD of the x slope =
// (q/√12) / √(Σ (x − x̄)²), Σ = H · W (W² − 1) / 12, at a level map.
// (2) Against a Monte Carlo over the quantisation's phase: a smooth level
// surface shifted by a uniform fraction of the step before rounding; the
// SD of the fitted tilt over the shifts must not exceed the computed SD
// (which takes each terrace's error as one draw: the conservative end) and
// must be of its order (measured: 0.018° against 0.043°).
TEST(TiltScale, ThePlanesQuantisationSdIsIndependentErrorsPerRegionAndBoundsTheMonteCarlo) {
  const int W = 64, H = 48;
  const double pitch = 200, q = 100;
  HeightMap distinct;
  distinct.width = W;
  distinct.height = H;
  distinct.height_nm.resize(static_cast<std::size_t>(W * H));
  // Heights q · ((x + 2y) mod 5): no two 4-neighbours equal (they differ
  // by 1 or 2 mod 5), the smallest neighbour step q, hardly a plane.
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      distinct.height_nm[static_cast<std::size_t>(y * W + x)] = static_cast<float>(q * ((x + 2 * y) % 5));
  const std::vector<float> none(distinct.height_nm.size(), 0.0f);
  const std::vector<std::uint8_t> all(distinct.height_nm.size(), 1);
  const TiltScaleCheck d = CheckTiltScale(distinct, pitch, none, all);
  const double sum_u2 = H * W * (static_cast<double>(W) * W - 1) / 12.0;
  const double sum_v2 = W * H * (static_cast<double>(H) * H - 1) / 12.0;
  const double slope = std::tan(DegToRad(d.specimen_tilt_deg)) * pitch;
  ASSERT_GT(slope, 0);
  // Along the tilt's direction (b, c)/|·|: the independent-error variance.
  const RasterPlane plane = FitRasterPlane(W, H, distinct.height_nm.data());
  const double ub = plane.b / slope, uc = plane.c / slope;
  const double var = q * q / 12 * (ub * ub / sum_u2 + uc * uc / sum_v2);
  const double expected_deg = RadToDeg(std::sqrt(var) * pitch / (pitch * pitch + slope * slope));
  EXPECT_NEAR(d.specimen_tilt_quantisation_sd_deg, expected_deg, 1e-6 * expected_deg);

  // (2): a gentle smooth surface without symmetry (a symmetric one
  // quantises to a symmetric map, whose slope is exactly 0 at every phase).
  const int W2 = 96, H2 = 96;
  const auto surface = [&](int x, int y) {
    const double u = (x - 47.5) / 48.0, v = (y - 47.5) / 48.0;
    return 180.0 * (u * u + v * v) + 60.0 * std::cos(5.0 * u + 1.3) * std::cos(4.0 * v - 0.7) +
           25.0 * std::sin(9.0 * u * v + 0.4);
  };
  std::vector<double> tilts;
  double predicted = 0;
  const int shifts = 40;
  for (int k = 0; k < shifts; ++k) {
    const double phase = (k + 0.5) / shifts;
    HeightMap m;
    m.width = W2;
    m.height = H2;
    m.height_nm.resize(static_cast<std::size_t>(W2 * H2));
    for (int y = 0; y < H2; ++y)
      for (int x = 0; x < W2; ++x)
        m.height_nm[static_cast<std::size_t>(y * W2 + x)] =
            static_cast<float>(q * std::round(surface(x, y) / q + phase));
    const std::vector<float> zero(m.height_nm.size(), 0.0f);
    const TiltScaleCheck c = CheckTiltScale(m, pitch, zero, std::vector<std::uint8_t>(zero.size(), 1));
    const RasterPlane p = FitRasterPlane(W2, H2, m.height_nm.data());
    tilts.push_back(RadToDeg(std::atan(p.b / pitch)));  // the x slope, signed
    predicted += c.specimen_tilt_quantisation_sd_deg / shifts;
  }
  double mean = 0, ss = 0;
  for (double t : tilts) mean += t / shifts;
  for (double t : tilts) ss += (t - mean) * (t - mean);
  const double empirical = std::sqrt(ss / (shifts - 1));
  EXPECT_GT(predicted, 0);
  EXPECT_LE(empirical, 1.2 * predicted) << empirical << " vs " << predicted;
  EXPECT_GE(empirical, 0.2 * predicted) << empirical << " vs " << predicted;
}

// ---- Scenes with the departures ----------------------------------------------

struct FrameRun {
  Scene scene;
  InversionResult result;
};

class FrameChecks : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::filesystem::temp_directory_path() / ("fc_frame_checks_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    table_ = (dir_ / "table.h5").string();
    TableSpec spec;
    spec.axes.d0_nm = Range(104, 132, 0.5);
    spec.axes.theta_m_deg = Range(-10.5, 10.5, 0.1);
    spec.axes.roughness = Range(6, 50, 2);
    Table t = GenerateTable(DefaultModel(), spec);
    t.text_attrs["film"] = t.film.id;
    WriteTableHdf5(t, table_);
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }

  // A 128² 8-bit frame of 1 DN at the defaults (D0 118, α 30, g 0.8), with
  // `change` applied, inverted at the defaults.
  FrameRun RenderAndInvert(const std::function<void(SceneOptions&)>& change, std::uint64_t seed = 3,
                           const std::function<void(InversionOptions&)>& adjust = {}) {
    SceneOptions so;
    so.width = so.height = 128;
    so.seed = seed;
    change(so);
    FrameRun r;
    r.scene = RenderScene(DefaultModel(), so);
    WriteSceneFiles(r.scene, so, SceneProvenance{}, tmp_.str());
    InversionFiles files;
    files.image = tmp_ / "image.png";
    files.table = table_;
    InversionOptions o;
    if (adjust) adjust(o);
    r.result = InvertFiles(files, o);
    return r;
  }
  static std::filesystem::path dir_;
  static std::string table_;
  TempDir tmp_;
};
std::filesystem::path FrameChecks::dir_;
std::string FrameChecks::table_;

TEST_F(FrameChecks, AnInModelFrameIsLeftAlone) {
  const FrameRun r = RenderAndInvert([](SceneOptions&) {});
  const ModelCheck& m = r.result.model_check;
  ASSERT_TRUE(m.ran);
  EXPECT_LE(m.outlier_pixels, r.scene.mask.size() / 200);  // ≤ 0.5 %
  EXPECT_NEAR(m.residual_ratio, 1.0, 0.1);
  EXPECT_FALSE(m.model_mismatch);
  const FieldCheck& f = r.result.field_check;
  ASSERT_TRUE(f.ran) << f.reason;
  EXPECT_EQ(f.d0.tiles_used, 16u);
  EXPECT_FALSE(f.d0.not_constant);
  EXPECT_FALSE(f.gain.not_constant);
  EXPECT_TRUE(f.d0.identifiable);
  // The tiles' own D0 and gain agree with the truth within their errors.
  EXPECT_NEAR(f.d0.weighted_mean, 118.0, 0.15);
  EXPECT_NEAR(f.gain.weighted_mean, 0.8, 0.004);
}

TEST_F(FrameChecks, DustAndDarkBoundariesAreMaskedAndTheCleanPixelsAreNot) {
  const FrameRun r = RenderAndInvert([](SceneOptions& so) {
    so.dust_fraction = 0.03;
    so.boundary_fraction = 0.2;
  });
  std::size_t departures = 0, departures_masked = 0, clean = 0, clean_masked = 0;
  for (std::size_t i = 0; i < r.scene.mask.size(); ++i) {
    const bool masked = r.result.mask[i] == kMaskOutlier;
    if (r.scene.mask[i] == kSceneMaskOutlier) {
      ++departures;
      departures_masked += masked;
    } else if (r.scene.mask[i] == kSceneMaskValid) {
      ++clean;
      clean_masked += masked;
    }
  }
  ASSERT_GT(departures, 500u);
  EXPECT_GE(static_cast<double>(departures_masked), 0.95 * static_cast<double>(departures));
  EXPECT_LE(static_cast<double>(clean_masked), 0.005 * static_cast<double>(clean));
  // Masked, not answered: no tilt, and the residual kept; beyond k = 5 of
  // the predicted residual, or beyond the growth's 2.5 (outlier_growth.h).
  std::size_t beyond_k = 0;
  for (std::size_t i = 0; i < r.scene.mask.size(); ++i)
    if (r.result.mask[i] == kMaskOutlier) {
      ASSERT_TRUE(std::isnan(r.result.theta_m_deg[i]));
      ASSERT_TRUE(std::isfinite(r.result.delta_e00[i]));
      ASSERT_GT(r.result.delta_e00[i], 2.5f * r.result.predicted_residual_de00[i]);
      beyond_k += r.result.delta_e00[i] > 5.0f * r.result.predicted_residual_de00[i];
    }
  EXPECT_EQ(beyond_k + r.result.model_check.grown_outlier_pixels, r.result.model_check.outlier_pixels);
  EXPECT_EQ(r.result.masked_by_reason.at("outlier"), r.result.model_check.outlier_pixels);
}

TEST_F(FrameChecks, AOneNanometrePlaneIsDetectedAndMeasured) {
  const FrameRun r = RenderAndInvert([](SceneOptions& so) { so.d0_gradient_nm = 1.0; });
  const FieldCheck& f = r.result.field_check;
  ASSERT_TRUE(f.ran);
  EXPECT_TRUE(f.d0.not_constant);
  EXPECT_TRUE(f.d0.identifiable);
  EXPECT_NEAR(f.d0.plane_slope_x, 1.0, 4 * f.d0.plane_slope_x_se + 0.05);
  EXPECT_NEAR(f.d0.plane_slope_y, 0.0, 4 * f.d0.plane_slope_y_se + 0.05);
  EXPECT_FALSE(f.gain.not_constant);
}

TEST_F(FrameChecks, ATrueTiltRampIsNotADzeroPlane) {
  const FrameRun r = RenderAndInvert([](SceneOptions& so) { so.tilt_ramp_deg = 4.0; });
  ASSERT_TRUE(r.result.field_check.ran);
  EXPECT_FALSE(r.result.field_check.d0.not_constant);
  EXPECT_NEAR(r.result.field_check.d0.plane_slope_x, 0.0, 0.2);
}

TEST_F(FrameChecks, APlaneOnFlatLowAlphaFacetsIsNotIdentifiable) {
  const FrameRun r = RenderAndInvert([](SceneOptions& so) {
    so.d0_gradient_nm = 4.0;
    so.roughness = 10;
    so.tilt_centre_weight = 1.0;
    so.tilt_centre_sd_deg = 1.0;
  });
  ASSERT_TRUE(r.result.field_check.ran);
  EXPECT_FALSE(r.result.field_check.d0.identifiable);
}

TEST_F(FrameChecks, VignettingIsSeenInTheGainNotInDzero) {
  const FrameRun r = RenderAndInvert([](SceneOptions& so) { so.vignetting = 0.15; });
  const FieldCheck& f = r.result.field_check;
  ASSERT_TRUE(f.ran);
  EXPECT_TRUE(f.gain.not_constant);
  EXPECT_FALSE(f.d0.not_constant);
  // The corner tiles are darker: a larger exposure gain than the centre's.
  const auto gain_at = [&](int x, int y) {
    for (const FieldTile& t : f.gain.tiles)
      if (t.x == x && t.y == y) return t.value;
    return std::numeric_limits<double>::quiet_NaN();
  };
  EXPECT_GT(gain_at(0, 0), gain_at(32, 32) * 1.03);
  EXPECT_GT(gain_at(96, 96), gain_at(64, 64) * 1.03);
  // Fitted (auto): a quadratic in log g, no D0 field; the gain at the axis
  // (the centre) within 1 %, α within 5 %, and the frame then fits the
  // model (residual ratio near 1, no mismatch).
  const FieldFit& ff = r.result.field_fit;
  ASSERT_TRUE(ff.fitted) << ff.reason;
  EXPECT_EQ(ff.log_gain.model, FieldModel::kQuadratic);
  EXPECT_EQ(ff.d0.model, FieldModel::kConstant);
  EXPECT_NEAR(r.result.gain_fit / 0.8, 1.0, 0.01);
  EXPECT_NEAR(ff.roughness / 30.0, 1.0, 0.05);
  // 1 − v r²/r_c² on a square frame: log g rises by v (x̂² + ŷ²)·2 to first order.
  EXPECT_NEAR(ff.log_gain.coefficient[3], 0.3, 0.05);
  EXPECT_NEAR(ff.log_gain.coefficient[5], 0.3, 0.05);
  EXPECT_NEAR(r.result.model_check.residual_ratio, 1.0, 0.1);
  EXPECT_FALSE(r.result.model_check.model_mismatch);
  ASSERT_EQ(r.result.gain_map.size(), r.scene.mask.size());
}

TEST_F(FrameChecks, ADzeroGradientIsFittedAndTheTiltsAreNotBent) {
  // ±2 nm left to right: fitted as a plane, every pixel at its own D0; the
  // edge tenths' mean θm error small, the local D0 within 0.15 nm, α within
  // 10 % — where without the field the tilts bend by about ±0.5°.
  const FrameRun r = RenderAndInvert([](SceneOptions& so) { so.d0_gradient_nm = 4.0; });
  const FieldFit& ff = r.result.field_fit;
  ASSERT_TRUE(ff.fitted) << ff.reason;
  EXPECT_EQ(ff.d0.model, FieldModel::kPlane);
  EXPECT_NEAR(ff.d0.coefficient[0], 118.0, 0.15);
  EXPECT_NEAR(ff.d0.coefficient[1], 4.0, 0.3);
  EXPECT_NEAR(ff.d0.coefficient[2], 0.0, 0.3);
  EXPECT_NEAR(ff.roughness / 30.0, 1.0, 0.1);
  double left = 0, right = 0, worst_d0 = 0;
  std::size_t n_left = 0, n_right = 0;
  ASSERT_EQ(r.result.d0_nm.size(), r.scene.mask.size());
  for (std::size_t i = 0; i < r.scene.mask.size(); ++i) {
    if (r.result.mask[i] != kMaskValid || r.scene.mask[i] != kSceneMaskValid) continue;
    const std::size_t x = i % 128;
    const double e = r.result.theta_m_deg[i] - r.scene.theta_m_deg[i];
    if (x < 13) {
      left += e;
      ++n_left;
    } else if (x >= 115) {
      right += e;
      ++n_right;
    }
    const double d0_truth = r.scene.thickness_nm[i] - 200.0 * std::tan(DegToRad(r.scene.theta_m_deg[i]));
    worst_d0 = std::max(worst_d0, std::abs(r.result.d0_nm[i] - d0_truth));
  }
  EXPECT_LT(std::abs(left / static_cast<double>(n_left)), 0.05);
  EXPECT_LT(std::abs(right / static_cast<double>(n_right)), 0.05);
  EXPECT_LT(worst_d0, 0.15);
  // The fields' maps go to the TIFF export as they are in result.h5.
  std::deque<std::vector<float>> converted;
  std::vector<std::string> names;
  for (const ExportedMap& m : ExportedMaps(r.result, converted)) names.push_back(m.name);
  for (const char* map : {"d0_nm", "exposure_gain", "predicted_residual_de00"})
    EXPECT_NE(std::find(names.begin(), names.end(), map), names.end()) << map;
}

TEST_F(FrameChecks, AWhiteBalanceFitOnAWrongMatrixIsFlagged) {
  // A frame of a non-sRGB camera read as sRGB, with --fit white-balance:
  // the gains take up part of the wrong matrix and D0 moves; flagged.  The
  // same fit on an sRGB frame (the matrix right, the gains 1) is not.
  const FrameRun wrong = RenderAndInvert([](SceneOptions& so) { so.camera = StudyCamera(); }, 3,
                                         [](InversionOptions& o) { o.fit_white_balance = true; });
  ASSERT_TRUE(wrong.result.white_balance_check.has_value());
  EXPECT_TRUE(wrong.result.white_balance_check->moves_globals);
  const FrameRun right = RenderAndInvert([](SceneOptions&) {}, 3, [](InversionOptions& o) { o.fit_white_balance = true; });
  ASSERT_TRUE(right.result.white_balance_check.has_value());
  EXPECT_FALSE(right.result.white_balance_check->moves_globals);
  EXPECT_LT(right.result.white_balance_check->largest_gain_change, 0.02);
}

}  // namespace
}  // namespace filmcolor
