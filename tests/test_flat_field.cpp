// The flat-field and dark-frame correction (invert/flat_field.h): against a
// tiny frame worked by hand, the smoother against planes it must reproduce
// and a Monte Carlo of its noise, the noise model's propagation against an
// identity of the camera model, the refusals (in the library and on the
// command line), and end to end on a rendered frame with per-channel
// vignetting and a dark level (lutgen/scene_flat.h) against the same frame
// without them.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>

#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/io/cie_files.h"
#include "common/io/image_io.h"
#include "common/io/table_io.h"
#include "common/table/table_generator.h"
#include "invert/camera.h"
#include "invert/flat_field.h"
#include "invert/invert_app.h"
#include "invert/invert_files.h"
#include "invert/noise_model.h"
#include "invert/pixel_uncertainty.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "tests/cli_test_util.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

using filmcolor_test::TempDir;

// A linear camera (gamma 1): linear = code / 255, so every number below is
// arithmetic on codes.
CameraProfile LinearCamera() {
  CameraProfile p;
  p.curve = ToneCurve::kGamma;
  p.gamma = 1.0;
  return p;
}

// R, G, B planes of codes a + b·x + c·y.
RgbImage PlaneImage(int w, int h, const std::array<std::array<int, 3>, 3>& abc) {
  RgbImage im;
  im.width = w;
  im.height = h;
  im.bits = 8;
  im.rgb.resize(3 * PixelCount(w, h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        im.rgb[3 * (static_cast<std::size_t>(y) * w + x) + c] =
            static_cast<std::uint16_t>(abc[c][0] + abc[c][1] * x + abc[c][2] * y);
  return im;
}

// ---- The correction worked by hand ---------------------------------------------

TEST(FlatField, CorrectsATinyFrameAsWorkedByHand) {
  // 4 × 3, 8-bit, a linear camera.  Flat codes R 200 + 10x + 5y, G 180 +
  // 8x + 4y, B 160 + 6x + 2y (planes: the smoother reproduces them), dark
  // 10, 12, 8.  S = flat − dark; its luminance peaks at (3, 2): S there is
  // (230, 200, 174).  At (0, 0) S = (190, 168, 152), so F = (190/230,
  // 168/200, 152/174), and a frame pixel of codes (100, 90, 80) there is
  // corrected to ((100 − 10)·230/190, (90 − 12)·200/168, (80 − 8)·174/152)/255.
  const RgbImage flat = PlaneImage(4, 3, {{{200, 10, 5}, {180, 8, 4}, {160, 6, 2}}});
  const RgbImage dark = PlaneImage(4, 3, {{{10, 0, 0}, {12, 0, 0}, {8, 0, 0}}});
  const CameraProfile camera = LinearCamera();
  const FlatField f = PrepareFlatField(&flat, &dark, camera, FlatFieldOptions{});
  EXPECT_EQ(f.reference_x, 3);
  EXPECT_EQ(f.reference_y, 2);
  EXPECT_NEAR(f.reference_level[0], 230.0 / 255, 1e-9);
  EXPECT_NEAR(f.reference_level[1], 200.0 / 255, 1e-9);
  EXPECT_NEAR(f.reference_level[2], 174.0 / 255, 1e-9);
  EXPECT_NEAR(f.mean_level[1], 184.0 / 255, 1e-9);  // S_G's mean: 180 + 8 · 1.5 + 4 · 1 − 12
  const LinearCorrection k = f.At(0);
  EXPECT_NEAR(k.flat[0], 190.0 / 230, 1e-6);
  EXPECT_NEAR(k.flat[1], 168.0 / 200, 1e-6);
  EXPECT_NEAR(k.flat[2], 152.0 / 174, 1e-6);
  EXPECT_NEAR(k.dark[0], 10.0 / 255, 1e-7);
  EXPECT_NEAR(k.dark[1], 12.0 / 255, 1e-7);
  EXPECT_NEAR(k.dark[2], 8.0 / 255, 1e-7);
  const Vec3 corrected{(100.0 - 10) * 230 / 190 / 255, (90.0 - 12) * 200 / 168 / 255, (80.0 - 8) * 174 / 152 / 255};
  const Vec3 expected = Multiply(camera.matrix, corrected);
  const CameraDecoder decoder(camera, 255);
  const Vec3 got = decoder.Xyz(100, 90, 80, k);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], expected[c], 1e-6 * expected[c]) << c;
  // The same pixel through the colour cache: its correction quantised (a
  // relative error below half a step of log F, 5e-4).
  RgbImage frame = flat;
  frame.rgb[0] = 100;
  frame.rgb[1] = 90;
  frame.rgb[2] = 80;
  const RegionCorrections q = QuantiseRegion(f, camera, Roi{0, 0, 4, 3});
  EXPECT_LT(q.log_flat_step, 1e-3);
  const DistinctColours colours = CompactColours(frame, {}, camera, PixelCorrections{&q.index, &q.table});
  const Vec3 cached = colours.xyz_image[colours.pixel_colour[0]];
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(cached[c], expected[c], 6e-4 * expected[c]) << c;
  // The reference at the mean: each channel's mean S, (210, 184, 163).
  FlatFieldOptions mean;
  mean.reference = FlatFieldOptions::Reference::kMean;
  const FlatField fm = PrepareFlatField(&flat, &dark, camera, mean);
  EXPECT_NEAR(fm.At(0).flat[0], 190.0 / 210, 1e-6);
  EXPECT_NEAR(fm.At(0).flat[1], 168.0 / 184, 1e-6);
  EXPECT_NEAR(fm.At(0).flat[2], 152.0 / 163, 1e-6);
  // A dark frame alone subtracts and divides by nothing.
  const FlatField fd = PrepareFlatField(nullptr, &dark, camera, FlatFieldOptions{});
  EXPECT_EQ(fd.At(5).flat, (Vec3{1.0, 1.0, 1.0}));
  EXPECT_NEAR(fd.At(5).dark[1], 12.0 / 255, 1e-7);
}

// ---- The smoother ----------------------------------------------------------------

TEST(FlatField, TheSmootherKeepsPlanesToTheEdgesAndItsNoiseIsAsComputed) {
  const int w = 40, h = 30;
  const double sigma = 4;
  std::vector<double> plane(PixelCount(w, h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) plane[static_cast<std::size_t>(y) * w + x] = 0.7 - 0.01 * x + 0.004 * y;
  const std::vector<double> s = SmoothLocalLinear(plane, w, h, sigma);
  double worst = 0;
  for (std::size_t i = 0; i < s.size(); ++i) worst = std::max(worst, std::abs(s[i] - plane[i]));
  EXPECT_LT(worst, 1e-12);
  // A normalised Gaussian alone (what the plane term adds to) is biased at
  // the corner by the slope times the half-window's mean offset, about
  // 0.8 σ per axis (here 0.017): the test above would fail.
  double num = 0, den = 0;
  for (int y = 0; y <= 12; ++y)
    for (int x = 0; x <= 12; ++x) {
      const double g = std::exp(-0.5 * (x * x + y * y) / (sigma * sigma));
      num += g * plane[static_cast<std::size_t>(y) * w + x];
      den += g;
    }
  EXPECT_GT(std::abs(num / den - plane[0]), 0.01);
  // White noise of SD 1: the smoothed values' SD over 400 draws against
  // √(Σ w²) inside (1/(2√π σ) = 0.0705) and at a corner.
  EXPECT_NEAR(SmoothingNoiseFactor(20, 15, w, h, sigma), 1.0 / (2.0 * std::sqrt(M_PI) * sigma), 2e-3);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> e(0, 1);
  double centre = 0, corner = 0;
  const int draws = 400;
  for (int d = 0; d < draws; ++d) {
    std::vector<double> noise(PixelCount(w, h));
    for (double& v : noise) v = e(rng);
    const std::vector<double> sm = SmoothLocalLinear(noise, w, h, sigma);
    centre += sm[15 * w + 20] * sm[15 * w + 20];
    corner += sm[0] * sm[0];
  }
  EXPECT_NEAR(std::sqrt(centre / draws) / SmoothingNoiseFactor(20, 15, w, h, sigma), 1.0, 0.1);
  EXPECT_NEAR(std::sqrt(corner / draws) / SmoothingNoiseFactor(0, 0, w, h, sigma), 1.0, 0.1);
  EXPECT_GT(SmoothingNoiseFactor(0, 0, w, h, sigma), 3 * SmoothingNoiseFactor(20, 15, w, h, sigma));
}

// ---- The noise model through a correction ---------------------------------------

TEST(FlatField, TheRawCodesNoiseGoesThroughEachPixelsOwnScale) {
  // A flat of F in every channel and no dark divides XYZ by F: the same as
  // the gain g / F (XYZ_model = g XYZ_image 100).  So the noise's predicted
  // ΔE00 and the per-pixel θm SD with the correction equal those at g / F
  // without it, and differ from the uncorrected ones.
  const CameraProfile camera = SrgbCameraProfile();
  const CameraDecoder decoder(camera, 255);
  const Vec3 white{95.047, 100.0, 108.883};
  FrameNoise noise;
  noise.sigma_dn = {1.1, 0.9, 1.3};
  const std::array<std::uint16_t, 3> rgb{140, 110, 90};
  const double g = 0.85, F = 0.82;
  LinearCorrection k;
  k.flat = {F, F, F};
  const double with = PredictedDeltaE00Noise(rgb, noise, decoder, g, white, k);
  const double at_gain = PredictedDeltaE00Noise(rgb, noise, decoder, g / F, white);
  EXPECT_NEAR(with, at_gain, 1e-12 * at_gain);
  EXPECT_GT(std::abs(with - PredictedDeltaE00Noise(rgb, noise, decoder, g, white)), 0.01 * with);
  const Vec3 lab = XyzImageToLab(decoder.Xyz(rgb[0], rgb[1], rgb[2], k), g, white);
  const Vec3 tangent{0.5, 2.0, -1.5};
  const PixelUncertainty a =
      PixelThetaUncertainty(lab, tangent, rgb, noise.sigma_dn, decoder, g, white, 3.0, 200.0, 0.05, k);
  const PixelUncertainty b =
      PixelThetaUncertainty(lab, tangent, rgb, noise.sigma_dn, decoder, g / F, white, 3.0, 200.0, 0.05);
  EXPECT_NEAR(a.theta_m_sd_deg, b.theta_m_sd_deg, 1e-9 * b.theta_m_sd_deg);
  EXPECT_NEAR(a.residual_rms_de00, b.residual_rms_de00, 1e-9 * b.residual_rms_de00);
}

// ---- Refusals --------------------------------------------------------------------

std::string RefusalOf(const std::function<void()>& call) {
  try {
    call();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(FlatField, RefusesSizesSaturationAndLevelsAtTheDarkInOneLine) {
  const CameraProfile camera = LinearCamera();
  const RgbImage flat = PlaneImage(4, 3, {{{200, 10, 5}, {180, 8, 4}, {160, 6, 2}}});
  const RgbImage dark = PlaneImage(4, 3, {{{10, 0, 0}, {12, 0, 0}, {8, 0, 0}}});
  const FlatField f = PrepareFlatField(&flat, &dark, camera, FlatFieldOptions{});
  const RgbImage frame5 = PlaneImage(5, 3, {{{100, 0, 0}, {100, 0, 0}, {100, 0, 0}}});
  std::string m = RefusalOf([&] { CheckFlatFieldMatches(f, frame5); });
  EXPECT_NE(m.find("4 x 3 (8-bit)"), std::string::npos) << m;
  EXPECT_NE(m.find("5 x 3 (8-bit)"), std::string::npos) << m;
  EXPECT_EQ(m.find('\n'), std::string::npos);
  RgbImage frame16 = PlaneImage(4, 3, {{{100, 0, 0}, {100, 0, 0}, {100, 0, 0}}});
  frame16.bits = 16;
  EXPECT_NE(RefusalOf([&] { CheckFlatFieldMatches(f, frame16); }).find("16-bit"), std::string::npos);
  const RgbImage dark5 = PlaneImage(5, 3, {{{10, 0, 0}, {12, 0, 0}, {8, 0, 0}}});
  m = RefusalOf([&] { PrepareFlatField(&flat, &dark5, camera, FlatFieldOptions{}); });
  EXPECT_NE(m.find("dark frame: the dark frame is 5 x 3"), std::string::npos) << m;
  // A saturated pixel: how many and where.
  RgbImage saturated = flat;
  saturated.rgb[3 * (1 * 4 + 2) + 1] = 255;
  m = RefusalOf([&] { PrepareFlatField(&saturated, &dark, camera, FlatFieldOptions{}); });
  EXPECT_NE(m.find("flat field: 1 pixel (the first at x 2, y 1"), std::string::npos) << m;
  EXPECT_NE(m.find("full scale"), std::string::npos) << m;
  // Two pixels at or below the dark level in R.
  RgbImage dim = flat;
  dim.rgb[3 * (2 * 4 + 0)] = 9;
  dim.rgb[3 * (0 * 4 + 3)] = 4;
  m = RefusalOf([&] { PrepareFlatField(&dim, &dark, camera, FlatFieldOptions{}); });
  EXPECT_NE(m.find("2 pixels (the first at x 3, y 0; within x 0..3, y 0..2)"), std::string::npos) << m;
  EXPECT_NE(m.find("at or below the dark level"), std::string::npos) << m;
}

// ---- Command line and end to end ----------------------------------------------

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

class FlatFieldRuns : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::filesystem::temp_directory_path() / ("fc_flat_field_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    table_ = (dir_ / "table.h5").string();
    TableSpec spec;
    spec.axes.d0_nm = Range(108, 128, 0.5);
    spec.axes.theta_m_deg = Range(-10.5, 10.5, 0.1);
    spec.axes.roughness = Range(16, 44, 4);
    Table t = GenerateTable(DefaultModel(), spec);
    t.text_attrs["film"] = t.film.id;
    WriteTableHdf5(t, table_);
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }

  // A 160² 8-bit frame of 1 DN (D0 118, α 30, g 0.85), `change` applied,
  // written to DIR/NAME.
  std::string Render(const std::string& name, const std::function<void(SceneOptions&)>& change) {
    SceneOptions so;
    so.width = so.height = 160;
    so.gain = 0.85;
    so.seed = 3;
    change(so);
    const std::string out = (tmp_ / name);
    WriteSceneFiles(RenderScene(DefaultModel(), so), so, SceneProvenance{}, out);
    return out;
  }
  InversionResult Invert(const std::string& scene, const std::function<void(InversionOptions&)>& adjust = {}) {
    InversionFiles files;
    files.image = scene + "/image.png";
    files.truth = scene + "/truth.h5";
    files.table = table_;
    InversionOptions o;
    if (adjust) adjust(o);
    return InvertFiles(files, o);
  }
  int Cli(const std::vector<std::string>& args) {
    std::vector<std::string> all = {"invert", "--table", table_, "--quiet"};
    all.insert(all.end(), args.begin(), args.end());
    out_.str("");
    err_.str("");
    return RunInvert(all, out_, err_);
  }
  static std::filesystem::path dir_;
  static std::string table_;
  TempDir tmp_;
  std::ostringstream out_, err_;
};
std::filesystem::path FlatFieldRuns::dir_;
std::string FlatFieldRuns::table_;

// The departure: per-channel vignetting (15 % at a centred axis's corners
// in R, 13 % in G, 11 % in B) about an axis off the centre, and a dark level
// of 6 codes rising by 2 from left to right.
void Vignetted(SceneOptions& so) {
  so.vignetting_rgb = {0.15, 0.13, 0.11};
  so.vignetting_x = 0.4;
  so.vignetting_y = 0.6;
  so.dark_level_dn = 6;
  so.dark_gradient_dn = 2;
  so.flat_frames = true;
}

TEST_F(FlatFieldRuns, AVignettedFrameWithItsFlatAndDarkIsInvertedAsTheCleanFrame) {
  const std::string clean = Render("clean", [](SceneOptions&) {});
  const std::string vignetted = Render("vignetted", Vignetted);
  const InversionResult a = Invert(clean);
  const auto with_flat = [&](InversionOptions& o) {
    const RgbImage flat = LoadRgbImage(vignetted + "/flat.png"), dark = LoadRgbImage(vignetted + "/dark.png");
    o.flat_field = std::make_shared<const FlatField>(PrepareFlatField(&flat, &dark, o.camera, FlatFieldOptions{}));
    o.field_fit.gain = FieldModel::kConstant;  // what invert --flat-field sets
  };
  const InversionResult b = Invert(vignetted, with_flat);
  ASSERT_TRUE(a.truth && b.truth);
  ASSERT_TRUE(b.flat_field);
  // Measured (seed 3): θm RMS 0.064° clean, 0.067° corrected; D0 117.98 and
  // 117.95 nm, α 29.9 and 30.06, g 0.8501 and 0.8507.
  EXPECT_LE(b.truth->theta_rms_deg, 1.2 * a.truth->theta_rms_deg + 0.01);
  EXPECT_NEAR(b.d0_fit_nm, a.d0_fit_nm, 0.15);
  EXPECT_NEAR(b.roughness_fit / a.roughness_fit, 1.0, 0.05);
  EXPECT_NEAR(b.gain_fit / 0.85, 1.0, 0.01);  // g at the flat's peak, the axis
  EXPECT_TRUE(b.field_check.ran);
  EXPECT_FALSE(b.field_check.gain.not_constant);  // no illumination_not_uniform
  EXPECT_FALSE(b.field_check.d0.not_constant);
  EXPECT_FALSE(b.field_fit.fitted);
  EXPECT_FALSE(b.model_check.model_mismatch);
  EXPECT_NEAR(b.model_check.residual_ratio, a.model_check.residual_ratio, 0.1);
  // The flat's peak lies near the axis (64, 96).
  EXPECT_NEAR(b.flat_field->field->reference_x, 64, 12);
  EXPECT_NEAR(b.flat_field->field->reference_y, 96, 12);
  // Without the flat the same frame is flagged and its gain field fitted
  // (the path that exists).
  const InversionResult c = Invert(vignetted);
  EXPECT_TRUE(c.field_check.gain.not_constant);
  EXPECT_TRUE(c.field_fit.fitted);
  EXPECT_FALSE(c.flat_field);
}

TEST_F(FlatFieldRuns, TheCommandLineAppliesRecordsAndRefuses) {
  const std::string v = Render("v", Vignetted);
  const std::string out = (tmp_ / "r");
  ASSERT_EQ(Cli({"--image", v + "/image.png", "--out", out, "--flat-field", v + "/flat.png", "--dark-frame",
                 v + "/dark.png"}),
            0)
      << err_.str();
  const nlohmann::json summary = nlohmann::json::parse(filmcolor_test::FileBytes(out + "/summary.json"));
  const nlohmann::json& ff = summary.at("flat_field");
  EXPECT_TRUE(ff.at("applied").get<bool>());
  EXPECT_EQ(ff.at("flat").at("file"), v + "/flat.png");
  EXPECT_EQ(ff.at("flat").at("fnv1a64"), Fnv1a64Hex(filmcolor_test::FileBytes(v + "/flat.png")));
  EXPECT_EQ(ff.at("dark").at("fnv1a64"), Fnv1a64Hex(filmcolor_test::FileBytes(v + "/dark.png")));
  EXPECT_EQ(ff.at("smoothing").at("sigma_px").get<double>(), 4.0);
  EXPECT_EQ(ff.at("reference"), "peak");
  // The gain field defaults to constant with a flat, and the light is even.
  EXPECT_FALSE(summary.at("field_fit").at("fitted").get<bool>());
  EXPECT_FALSE(summary.at("frame_flags").at("illumination_not_uniform").get<bool>());
  // Refusals: one line, exit 1, nothing written.
  const std::string bad = (tmp_ / "bad");
  const auto refused = [&](const std::vector<std::string>& extra, const std::string& says) {
    std::vector<std::string> args = {"--image", v + "/image.png", "--out", bad};
    args.insert(args.end(), extra.begin(), extra.end());
    EXPECT_EQ(Cli(args), 1) << says;
    const std::string e = err_.str();
    EXPECT_NE(e.find(says), std::string::npos) << e;
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
    EXPECT_FALSE(std::filesystem::exists(bad + "/result.h5"));
  };
  refused({"--flat-field", (tmp_ / "missing.png")}, "--flat-field: ");
  // Another size.
  const std::string small = Render("small", [](SceneOptions& so) {
    so.width = 80;
    so.flat_frames = true;
  });
  refused({"--flat-field", small + "/flat.png"}, "--flat-field: the flat field is 80 x 160 (8-bit) but the image is "
                                                 "160 x 160 (8-bit) before --roi");
  // A float TIFF (with NaN) is not an image of codes.
  const std::string tiff = (tmp_ / "nan.tiff");
  std::vector<float> values(PixelCount(160, 160), 0.5f);
  values[7] = std::numeric_limits<float>::quiet_NaN();
  WriteFloatTiff(tiff, 160, 160, values);
  refused({"--flat-field", tiff}, "--flat-field: ");
  // A flat darker than the dark (the dark frame given as the flat too).
  refused({"--flat-field", v + "/dark.png", "--dark-frame", v + "/dark.png"}, "at or below the dark level");
}

}  // namespace
}  // namespace filmcolor
