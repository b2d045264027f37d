// Camera profiles in invert and lutgen, and `invert calibrate`:
// the sRGB default is bit for bit the camera model before profiles (against
// the retained PixelToXyzImage and the scene's former sRGB encoding), the
// chart geometry against a known projective map, the calibration of a
// synthetic chart against the camera that rendered it, the refusals, and the
// whole path end to end on scenes from a non-sRGB camera.  Command lines run
// in-process with temporary files.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <tuple>

#include "common/colour/camera_profile.h"
#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/io/camera_profile_io.h"
#include "common/io/cie_files.h"
#include "common/io/colour_chart_io.h"
#include "common/io/image_io.h"
#include "invert/calibration.h"
#include "invert/camera.h"
#include "invert/invert_app.h"
#include "lutgen/chart_scene.h"
#include "lutgen/lutgen_app.h"
#include "tests/camera_test_util.h"
#include "tests/cli_test_util.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;
using filmcolor_test::TempDir;

bool SameBits(const Vec3& a, const Vec3& b) { return a[0] == b[0] && a[1] == b[1] && a[2] == b[2]; }

// ---------------------------------------------------------------------------
// The sRGB default is the camera model of before

TEST(SrgbCameraProfile, DecoderIsBitIdenticalToPixelToXyzImage) {
  const CameraProfile srgb = SrgbCameraProfile();
  // Every 8-bit triplet.
  const CameraDecoder d8(srgb, 255);
  std::size_t differ = 0;
  for (int r = 0; r < 256; ++r)
    for (int g = 0; g < 256; ++g)
      for (int b = 0; b < 256; ++b) {
        const auto R = static_cast<std::uint16_t>(r), G = static_cast<std::uint16_t>(g), B = static_cast<std::uint16_t>(b);
        differ += !SameBits(d8.Xyz(R, G, B), PixelToXyzImage(R, G, B, 255));
      }
  EXPECT_EQ(differ, 0u) << "of 2^24 8-bit triplets";
  // 16 bits and another full scale (12 bits): every code in every channel,
  // the other two random.
  std::mt19937_64 rng(11);
  for (const int max_code : {65535, 4095}) {
    const CameraDecoder d(srgb, max_code);
    std::uniform_int_distribution<int> any(0, max_code);
    for (int code = 0; code <= max_code; ++code)
      for (int channel = 0; channel < 3; ++channel) {
        std::array<std::uint16_t, 3> c = {static_cast<std::uint16_t>(any(rng)), static_cast<std::uint16_t>(any(rng)),
                                          static_cast<std::uint16_t>(any(rng))};
        c[static_cast<std::size_t>(channel)] = static_cast<std::uint16_t>(code);
        ASSERT_TRUE(SameBits(d.Xyz(c[0], c[1], c[2]), PixelToXyzImage(c[0], c[1], c[2], max_code)))
            << max_code << ": " << c[0] << "," << c[1] << "," << c[2];
      }
  }
  // The profile read back from its canonical file is the same model.
  const CameraProfile read = ParseCameraProfileJson(CameraProfileToJsonText(srgb), "srgb.json");
  const CameraDecoder from_file(read, 255);
  for (int code = 0; code < 256; code += 5) {
    const auto c = static_cast<std::uint16_t>(code);
    EXPECT_TRUE(SameBits(from_file.Xyz(c, 255 - c, c / 2), PixelToXyzImage(c, 255 - c, c / 2, 255))) << code;
  }
}

TEST(SrgbCameraProfile, SceneEncoderIsTheFormerSrgbEncoding) {
  // lutgen scene's camera before profiles: linear = XyzToLinearSrgbMatrix() ·
  // XYZ · s with s = 1 / (100 g), code signal SrgbEncode(max(0, linear)).
  const CameraEncoder encoder(SrgbCameraProfile());
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> u(-5.0, 130.0), gain(0.3, 2.0);
  for (int n = 0; n < 200000; ++n) {
    const Vec3 xyz = {u(rng), u(rng), u(rng)};
    const double s = 1.0 / (100.0 * gain(rng));
    const Vec3 old_linear = Multiply(XyzToLinearSrgbMatrix(), {xyz[0] * s, xyz[1] * s, xyz[2] * s});
    const Vec3 linear = encoder.Linear({xyz[0] * s, xyz[1] * s, xyz[2] * s});
    ASSERT_TRUE(SameBits(linear, old_linear)) << n;
    for (int c = 0; c < 3; ++c)
      ASSERT_EQ(encoder.Signal(c, linear[static_cast<std::size_t>(c)]),
                SrgbEncode(std::max(0.0, old_linear[static_cast<std::size_t>(c)])));
  }
}

RgbImage RandomImage(int w, int h, int bits, std::uint64_t seed) {
  RgbImage img;
  img.width = w;
  img.height = h;
  img.bits = bits;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> code(0, img.max_code());
  for (int i = 0; i < 3 * w * h; ++i) img.rgb.push_back(static_cast<std::uint16_t>(code(rng)));
  return img;
}

TEST(CameraProfileInInvert, MasksAndColoursGoThroughTheProfile) {
  const Vec3 white = SrgbWhiteXyz();
  for (const int bits : {8, 16}) {
    const RgbImage img = RandomImage(40, 30, bits, 21 + static_cast<std::uint64_t>(bits));
    // The sRGB profile gives the default's masks and colours.
    std::vector<std::uint8_t> a, b;
    ApplyColourMasks(img, white, 20.0, a);
    ApplyColourMasks(img, white, 20.0, b, SrgbCameraProfile());
    EXPECT_EQ(a, b);
    const DistinctColours ca = CompactColours(img, a), cb = CompactColours(img, b, SrgbCameraProfile());
    ASSERT_EQ(ca.xyz_image.size(), cb.xyz_image.size());
    for (std::size_t k = 0; k < ca.xyz_image.size(); ++k) EXPECT_TRUE(SameBits(ca.xyz_image[k], cb.xyz_image[k]));
    // Another camera: XYZ_image per colour is that camera's, and the shadow
    // mask follows its Y (Y < Y at L* = 20 ⟺ shadow).
    const CameraProfile cam = StudyCamera();
    std::vector<std::uint8_t> m;
    ApplyColourMasks(img, white, 20.0, m, cam);
    const double y_shadow = LabToXyz({20.0, 0, 0}, white)[1] / 100.0;
    const int max_code = img.max_code();
    for (std::size_t i = 0; i < m.size(); ++i) {
      const std::uint16_t r = img.rgb[3 * i], g = img.rgb[3 * i + 1], bl = img.rgb[3 * i + 2];
      const Vec3 v = {static_cast<double>(r) / max_code, static_cast<double>(g) / max_code,
                      static_cast<double>(bl) / max_code};
      const bool saturated = r == max_code || g == max_code || bl == max_code;
      const std::uint8_t expected = saturated ? kMaskSaturated : SignalToXyz(cam, v)[1] < y_shadow ? kMaskShadow : kMaskValid;
      EXPECT_EQ(m[i], expected) << i;
    }
    const DistinctColours cc = CompactColours(img, {}, cam);
    for (std::size_t k = 0; k < cc.xyz_image.size(); ++k) {
      const Vec3 v = {static_cast<double>(cc.rgb[k][0]) / max_code, static_cast<double>(cc.rgb[k][1]) / max_code,
                      static_cast<double>(cc.rgb[k][2]) / max_code};
      const Vec3 expected = SignalToXyz(cam, v);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(cc.xyz_image[k][c], expected[c], 1e-14);
    }
  }
}

// ---------------------------------------------------------------------------
// Chart geometry and the fit

TEST(ChartGeometry, PatchCentresFollowAProjectiveMap) {
  // A known homography (rotation, scale, perspective) maps the grid (u, v);
  // the centres found from its four corner images are its images of the grid.
  const auto H = [](double u, double v) -> std::array<double, 2> {
    const double w = 1.0 + 0.02 * u - 0.015 * v;
    return {(40.0 * u - 12.0 * v + 100.0) / w, (9.0 * u + 41.0 * v + 60.0) / w};
  };
  const std::array<std::array<double, 2>, 4> corners = {H(0, 0), H(5, 0), H(5, 3), H(0, 3)};
  const std::vector<std::array<double, 2>> centres = ChartPatchCentres(corners);
  ASSERT_EQ(centres.size(), 24u);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 6; ++c) {
      const auto expected = H(c, r);
      EXPECT_NEAR(centres[static_cast<std::size_t>(r * 6 + c)][0], expected[0], 1e-9) << r << "," << c;
      EXPECT_NEAR(centres[static_cast<std::size_t>(r * 6 + c)][1], expected[1], 1e-9) << r << "," << c;
    }
  // Corners out of order (a bow tie) are refused.
  const std::array<std::array<double, 2>, 4> crossed = {H(0, 0), H(5, 0), H(0, 3), H(5, 3)};
  EXPECT_THROW(ChartPatchCentres(crossed), QuantityError);
}

struct ChartFixture {
  ColourChartReference chart = ReadColorCheckerReference(DefaultColorCheckerReferencePath());
  CieData cie = LoadCieData();
  ColorimetricWeights weights = MakeColorimetricWeights(cie, chart.grid);
  std::vector<Vec3> reference = ChartPatchXyz(chart, weights);
  Vec3 white = {weights.white_xyz[0], weights.white_xyz[1], weights.white_xyz[2]};
};

TEST(ChartScene, DecodesBackThroughItsCamera) {
  // lutgen scene --chart renders through CameraEncoder; decoding each patch's
  // centre pixel with the same profile (CameraDecoder) gives XYZ / (100 g)
  // to the 16-bit quantisation, and the corners are the corner patches'
  // centres of the documented layout.
  const ChartFixture f;
  ChartSceneOptions o;
  o.camera = StudyCamera();
  o.bits = 16;
  o.patch_px = 8;
  o.gap_px = 2;
  o.margin_px = 8;
  const ChartScene scene = RenderChartScene(f.chart, f.cie, o);
  EXPECT_EQ(scene.image.width, 2 * 8 + 6 * 8 + 5 * 2);
  EXPECT_EQ(scene.image.height, 2 * 8 + 4 * 8 + 3 * 2);
  EXPECT_EQ(scene.corners[0], (std::array<double, 2>{12, 12}));
  EXPECT_EQ(scene.corners[2], (std::array<double, 2>{62, 42}));
  const CameraDecoder decoder(o.camera, 65535);
  for (std::size_t p = 0; p < 24; ++p) {
    const auto x = static_cast<std::size_t>(scene.centres[p][0]), y = static_cast<std::size_t>(scene.centres[p][1]);
    const std::size_t i = 3 * (y * static_cast<std::size_t>(scene.image.width) + x);
    const Vec3 xyz = decoder.Xyz(scene.image.rgb[i], scene.image.rgb[i + 1], scene.image.rgb[i + 2]);
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(xyz[c], f.reference[p][c] / (100 * o.gain), 2e-4) << f.chart.patch_names[p] << " " << c;
  }
}

TEST(Calibration, NoiselessChartRecoversTheCamera) {
  const ChartFixture f;
  for (const int bits : {8, 16}) {
    ChartSceneOptions o;
    o.camera = StudyCamera();
    o.gain = 1.25;
    o.bits = bits;
    o.patch_px = 24;
    const ChartScene scene = RenderChartScene(f.chart, f.cie, o);
    for (int clipped : scene.patch_clipped) ASSERT_EQ(clipped, 0);
    CalibrationOptions co;
    co.corners = scene.corners;
    co.chart_gain = 1.25;
    const CalibrationResult r = CalibrateCamera(scene.image, f.chart, f.reference, f.white, co);
    // Mean ΔE00 below 1 on noiseless patches; 8-bit quantisation
    // (half a code) is what is left, 16 bits leave almost nothing.
    EXPECT_LT(r.mean_delta_e00, bits == 8 ? 1.0 : 0.05) << bits;
    EXPECT_LE(r.mean_delta_e00, r.least_squares_mean_delta_e00 + 1e-12);
    EXPECT_TRUE(r.gamma_fitted);
    EXPECT_NEAR(r.profile.gamma, 2.2, bits == 8 ? 0.03 : 1e-3);
    // The fitted matrix is the camera's M · diag(gains) (the gains fold into it).
    const CameraProfile cam = StudyCamera();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        EXPECT_NEAR(r.profile.matrix[i][j], cam.matrix[i][j] * cam.gains[j], bits == 8 ? 0.02 : 1e-3) << i << j;
    // With root-polynomial terms the fit is no worse; a linear camera needs
    // almost none of them.
    co.root_polynomial = true;
    const CalibrationResult rp = CalibrateCamera(scene.image, f.chart, f.reference, f.white, co);
    EXPECT_LE(rp.mean_delta_e00, r.mean_delta_e00 + 0.02);
    ASSERT_TRUE(rp.profile.root_polynomial);
  }
}

// ---------------------------------------------------------------------------
// Command lines

class CameraCli : public ::testing::Test {
 protected:
  int Invert(std::vector<std::string> args) {
    args.insert(args.begin(), "invert");
    out_.str("");
    err_.str("");
    return RunInvert(args, out_, err_);
  }
  int Lutgen(std::vector<std::string> args) {
    args.insert(args.begin(), "lutgen");
    out_.str("");
    err_.str("");
    return RunLutgen(args, out_, err_);
  }
  void ExpectOneLineError(int code, const std::string& needle) {
    EXPECT_NE(code, 0) << needle;
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
    EXPECT_NE(e.find(needle), std::string::npos) << "expected '" << needle << "' in: " << e;
  }
  std::string WriteProfile(const std::string& name, const CameraProfile& p) {
    const std::string path = dir_ / name;
    WriteCameraProfileFile(p, path, "test");
    return path;
  }
  std::string WriteText(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  nlohmann::json Summary(const std::string& out) {
    std::ifstream f(out + "/summary.json");
    return nlohmann::json::parse(f);
  }
  // A chart of the study camera: DIR/NAME/chart.png; returns its corners option.
  std::string Chart(const std::string& name, const std::vector<std::string>& extra = {}, const std::string& noise = "0") {
    fs::create_directories(dir_ / name);
    std::vector<std::string> a = {"scene", "--chart", "--out", dir_ / name, "--camera", camera_, "--noise", noise,
                                  "--chart-patch", "24", "--quiet"};
    a.insert(a.end(), extra.begin(), extra.end());
    EXPECT_EQ(Lutgen(a), 0) << err_.str();
    std::ifstream f(dir_ / name + "/chart.json");
    return nlohmann::json::parse(f)["corners_option"].get<std::string>();
  }
  void SetUp() override { camera_ = WriteProfile("camera.json", StudyCamera()); }
  TempDir dir_;
  std::string camera_;
  std::ostringstream out_, err_;
};

TEST_F(CameraCli, TheDefaultSrgbChartCalibratesWithItsOutOfGamutCyanLeftOut) {
  // lutgen scene --chart at its defaults (the sRGB camera): the
  // ColorChecker's cyan lies outside the sRGB gamut (a channel at zero).
  // lutgen says so, and invert calibrate leaves it out of the fit with the
  // same words, names it, and fits the rest as for any chart.
  fs::create_directories(dir_ / "srgb");
  ASSERT_EQ(Lutgen({"scene", "--chart", "--out", dir_ / "srgb", "--noise", "0"}), 0) << err_.str();
  EXPECT_NE(err_.str().find("1 patches have a channel at zero (outside the camera's gamut)"), std::string::npos)
      << err_.str();
  std::ifstream sidecar(dir_ / "srgb/chart.json");
  const std::string corners = nlohmann::json::parse(sidecar)["corners_option"].get<std::string>();
  const std::string profile = dir_ / "srgb.json";
  ASSERT_EQ(Invert({"calibrate", "--image", dir_ / "srgb/chart.png", "--corners", corners, "--out", profile}), 0)
      << err_.str();
  EXPECT_NE(err_.str().find("left out of the fit, a channel at zero (outside the camera's gamut or under-exposed): "
                            "cyan"),
            std::string::npos)
      << err_.str();
  std::ifstream f(profile);
  const nlohmann::json cal = nlohmann::json::parse(nlohmann::json::parse(f)["provenance"].dump())["calibration"];
  EXPECT_EQ(cal["left_out"], nlohmann::json::array({"cyan"}));
  EXPECT_LT(cal["mean_delta_e00"].get<double>(), 1.0);
  std::ifstream again(profile);
  const std::string run_id = nlohmann::json::parse(again)["provenance"]["run_id"].get<std::string>();
  EXPECT_EQ(run_id.size(), 17u + 32u) << run_id;  // common/core/run_id.h
  // Its corners counter-clockwise put the clipped cyan in the neutral row:
  // the wrong order is named, not the clipping.
  ASSERT_EQ(corners, "72,72,372,72,372,252,72,252");
  EXPECT_NE(Invert({"calibrate", "--image", dir_ / "srgb/chart.png", "--corners", "72,72,72,252,372,252,372,72",
                    "--out", dir_ / "ccw.json"}),
            0);
  EXPECT_NE(err_.str().find("the corners seem to be in the wrong order"), std::string::npos) << err_.str();
  EXPECT_NE(err_.str().find("read with the corners taken counter-clockwise"), std::string::npos) << err_.str();
  EXPECT_FALSE(fs::exists(dir_ / "ccw.json"));
}

TEST_F(CameraCli, BadProfilesAreRefusedInOneLine) {
  ASSERT_EQ(Lutgen({"scene", "--out", dir_.str(), "--width", "24", "--height", "16", "--quiet"}), 0) << err_.str();
  const std::string image = dir_ / "image.png";
  CameraProfile singular = StudyCamera();
  singular.matrix[2] = {singular.matrix[0][0] * 2, singular.matrix[0][1] * 2, singular.matrix[0][2] * 2};
  CameraProfile lut = StudyCamera();
  lut.curve = ToneCurve::kLut;
  lut.lut = {std::vector<double>{0, 0.2, 1}, std::vector<double>{0, 0.6, 0.5, 1}, std::vector<double>{0, 1}};
  const std::string text = CameraProfileToJsonText(StudyCamera());
  std::string v2 = text;
  v2.replace(v2.find("\"version\": 1"), 12, "\"version\": 2");
  std::string other = text;
  other.replace(other.find("filmcolor-camera-profile"), 24, "some-other-format-entirely");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {WriteProfile("singular.json", singular), "the matrix is singular"},
      {WriteProfile("lut.json", lut), "LUT channel G decreases at entry 2"},
      {WriteText("v2.json", v2), "'version' is 2; this program reads version 1"},
      {WriteText("other.json", other), "'format' is \"some-other-format-entirely\""},
      {WriteText("nan.json", text.substr(0, text.find("2.2")) + "NaN" + text.substr(text.find("2.2") + 3)),
       "is not valid JSON"},
      {dir_ / "missing.json", "camera profile does not exist"},
      // A negated row and a matrix scaled by 1e200: the white's XYZ is named, not the table or the mask.
      {WriteText("negated.json", R"({"format": "filmcolor-camera-profile", "version": 1, "illuminant": "D65",
        "linearisation": {"curve": "srgb"},
        "matrix": [[-0.4124, -0.3576, -0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]})"),
       "white (signal 1 in every channel) maps to XYZ (-0.9505"},
      {WriteText("huge.json", R"({"format": "filmcolor-camera-profile", "version": 1, "illuminant": "D65",
        "linearisation": {"curve": "srgb"},
        "matrix": [[0.4124e200, 0.3576e200, 0.1805e200], [0.2126e200, 0.7152e200, 0.0722e200],
                   [0.0193e200, 0.1192e200, 0.9505e200]]})"),
       "the matrix entry [0][0] is 4.124e+199; expected a value within -1000 .. 1000"},
  };
  for (const auto& [path, needle] : cases) {
    const std::string out = dir_ / "r";
    ExpectOneLineError(Invert({"--image", image, "--table", FILMCOLOR_FIXTURE_TABLE, "--out", out, "--camera", path,
                               "--quiet"}),
                       "--camera: " + path);
    EXPECT_NE(err_.str().find(needle), std::string::npos) << err_.str();
    EXPECT_FALSE(fs::exists(out)) << needle;  // the folder it would have made is not left behind
    fs::create_directories(dir_ / "s2");
    ExpectOneLineError(Lutgen({"scene", "--out", dir_ / "s2", "--width", "8", "--height", "8", "--camera", path,
                               "--quiet"}),
                       needle);
    EXPECT_FALSE(fs::exists(dir_ / "s2/image.png"));
  }
}

TEST_F(CameraCli, BadChartInputsAreRefusedInOneLine) {
  const std::string corners = Chart("chart");
  const std::string chart = dir_ / "chart/chart.png";
  const std::string profile = dir_ / "p.json";
  const auto calibrate = [&](const std::string& image, const std::string& c) {
    return Invert({"calibrate", "--image", image, "--corners", c, "--out", profile, "--quiet"});
  };
  // Corners outside the image (24 px patches, 6 px gaps, 24 px margins: 222 x 162).
  ASSERT_EQ(corners, "36,36,186,36,186,126,36,126");
  ExpectOneLineError(calibrate(chart, "36,36,186,36,186,126,36,2000"),
                     "--corners: corner 3 (white) (36, 2000) lies outside the 222 x 162 image");
  ExpectOneLineError(calibrate(chart, "1,2,3"), "--corners: got 3 numbers; expected 8 numbers");
  ExpectOneLineError(calibrate(chart, "36,36,186,36,36,126,186,126"), "--corners: the four corners do not form a convex");
  // Corners in another order (the chart read mirrored or turned): refused,
  // naming the reading that fits.
  ExpectOneLineError(calibrate(chart, "186,36,36,36,36,126,186,126"),
                     "--corners: the corners seem to be in the wrong order: the chart fits with a mean dE00 of");
  ExpectOneLineError(calibrate(chart, "186,126,36,126,36,36,186,36"),
                     "--corners: the corners seem to be in the wrong order: the chart fits with a mean dE00 of");
  EXPECT_NE(err_.str().find("read turned by 180 degrees"), std::string::npos) << err_.str();
  ExpectOneLineError(calibrate(chart, "36,126,186,126,186,36,36,36"),
                     "--corners: the corners seem to be in the wrong order: the chart fits with a mean dE00 of");
  EXPECT_NE(err_.str().find("read mirrored top to bottom"), std::string::npos) << err_.str();
  // Counter-clockwise, and clockwise from another patch: the chart is read
  // across its other axis, sampled again at the corners reordered.
  ExpectOneLineError(calibrate(chart, "36,36,36,126,186,126,186,36"),
                     "--corners: the corners seem to be in the wrong order: the chart fits with a mean dE00 of");
  EXPECT_NE(err_.str().find("read with the corners taken counter-clockwise"), std::string::npos) << err_.str();
  ExpectOneLineError(calibrate(chart, "186,36,186,126,36,126,36,36"),
                     "--corners: the corners seem to be in the wrong order: the chart fits with a mean dE00 of");
  EXPECT_NE(err_.str().find("read starting at the fourth corner given"), std::string::npos) << err_.str();
  // The chart twice as large with the corners of the small one: no reading
  // fits, and the fit's mean dE00 refuses it.
  fs::create_directories(dir_ / "big");
  ASSERT_EQ(Lutgen({"scene", "--chart", "--out", dir_ / "big", "--camera", camera_, "--noise", "0", "--chart-patch",
                    "48", "--quiet"}),
            0)
      << err_.str();
  ExpectOneLineError(calibrate(dir_ / "big/chart.png", corners), "--image: the fitted profile leaves a mean dE00 of");
  EXPECT_NE(err_.str().find("check the corners' order and positions"), std::string::npos) << err_.str();
  // A grey (one-channel) image file, and an RGB image with R = G = B.
  {
    RgbImage rgb = LoadRgbImage(chart);
    for (std::size_t i = 0; i < rgb.pixel_count(); ++i) rgb.rgb[3 * i] = rgb.rgb[3 * i + 2] = rgb.rgb[3 * i + 1];
    WriteRgbPng(dir_ / "grey_rgb.png", rgb);
    ExpectOneLineError(calibrate(dir_ / "grey_rgb.png", corners), "--image: every patch has R = G = B: a grey");
    // One channel: the image reader refuses it.
    std::ofstream pgm(dir_ / "grey.pgm", std::ios::binary);
    pgm << "P5\n4 4\n255\n" << std::string(16, '\x80');
  }
  ExpectOneLineError(calibrate(dir_ / "grey.pgm", corners), "--image: ");
  EXPECT_NE(err_.str().find("grey"), std::string::npos) << err_.str();
  // Saturated patches: the chart exposed 1.6x longer (gain 0.78).
  const std::string bright = Chart("bright", {"--gain", "0.78"});
  ExpectOneLineError(calibrate(dir_ / "bright/chart.png", bright),
                     "--image: patches at full scale in a channel (saturated): white 9.5 (.05 D)");
  for (const char* f : {"p.json", "p_patches.csv", "p_patches.png"}) EXPECT_FALSE(fs::exists(dir_ / f)) << f;
  // And then a good run writes all three.
  ASSERT_EQ(calibrate(chart, corners), 0) << err_.str();
  for (const char* f : {"p.json", "p_patches.csv", "p_patches.png"}) EXPECT_TRUE(fs::exists(dir_ / f)) << f;
  // --chart goes without the film options.
  ExpectOneLineError(Lutgen({"scene", "--chart", "--out", dir_.str(), "--width", "30"}), "--chart excludes --width");
}

// scenes from a non-sRGB camera (the study camera:
// its matrix, gamma 2.2, gains 1.08, 1, 0.9) invert badly under the sRGB
// assumption and, with the profile `invert calibrate` fits to that camera's
// chart, within the joint-fit tolerances of the same scene from an sRGB
// camera: D0 within 0.5 nm, α within 10 % or one table step, gain within 1 %,
// θm RMS within 1.2 × the floor + 0.01° (the floor: the sRGB scene inverted
// with the true globals fixed).  A small version of scripts/camera_study.
TEST_F(CameraCli, CalibratedProfileRestoresTheInversionEndToEnd) {
  const std::vector<std::string> scene = {"scene", "--width", "96", "--height", "96", "--seed", "3", "--quiet"};
  for (const std::string name : {"srgb", "cam"}) {
    fs::create_directories(dir_ / name);
    std::vector<std::string> a = scene;
    a.insert(a.end(), {"--out", dir_ / name});
    if (name == "cam") a.insert(a.end(), {"--camera", camera_});
    ASSERT_EQ(Lutgen(a), 0) << err_.str();
  }
  // The chart as the frames' camera takes it (1 DN noise, 8 bits), and noiseless.
  const std::string profile = dir_ / "calibrated.json", noiseless = dir_ / "noiseless.json";
  for (const auto& [name, noise, path] : {std::tuple<std::string, std::string, std::string>{"chart", "1", profile},
                                          {"chart0", "0", noiseless}}) {
    const std::string corners = Chart(name, {}, noise);
    ASSERT_EQ(Invert({"calibrate", "--image", dir_ / name + "/chart.png", "--corners", corners, "--out", path,
                      "--chart-gain", "1.25", "--quiet"}),
              0)
        << err_.str();
  }
  // The chart fit's mean ΔE00 below 1 on noiseless patches.
  const nlohmann::json cal = nlohmann::json::parse(std::ifstream(noiseless))["provenance"]["calibration"];
  EXPECT_LT(cal["mean_delta_e00"].get<double>(), 1.0);

  struct Run {
    double d0, alpha, gain, theta_rms;
    nlohmann::json summary;
  };
  const auto invert = [&](const std::string& name, const std::string& scene_dir, std::vector<std::string> extra) {
    const std::string out = dir_ / ("r_" + name);
    std::vector<std::string> a = {"--image", dir_ / scene_dir + "/image.png", "--table", FILMCOLOR_FIXTURE_TABLE,
                                  "--out", out, "--truth", dir_ / scene_dir + "/truth.h5", "--quiet",
                                  "--quicklooks", "none"};
    a.insert(a.end(), extra.begin(), extra.end());
    EXPECT_EQ(Invert(a), 0) << err_.str();
    const nlohmann::json j = Summary(out);
    return Run{j["d0_nm"].get<double>(), j["roughness"].get<double>(), j["gain"].get<double>(),
               j["truth"]["theta_rms_deg"].get<double>(), j};
  };
  const Run srgb = invert("srgb", "srgb", {});
  const Run floor = invert("floor", "srgb", {"--d0", "118", "--roughness", "30", "--gain", "0.8"});
  const Run assumed = invert("assumed", "cam", {});
  const Run calibrated = invert("calibrated", "cam", {"--camera", profile});
  const double theta_tolerance = 1.2 * floor.theta_rms + 0.01;
  const double alpha_step = 10;  // the fixture table's α axis: 0:60:10
  // The sRGB scene itself meets the tolerances (the reference is sound).
  EXPECT_LE(srgb.theta_rms, theta_tolerance);
  // The sRGB assumption on the camera's scene degrades.
  EXPECT_GT(assumed.theta_rms, 2 * theta_tolerance) << "sRGB " << srgb.theta_rms;
  EXPECT_GT(std::abs(assumed.alpha - srgb.alpha), std::max(0.1 * srgb.alpha, alpha_step));
  // With the calibrated profile: within the joint fit's tolerances.
  EXPECT_NEAR(calibrated.d0, srgb.d0, 0.5);
  EXPECT_NEAR(calibrated.alpha, srgb.alpha, std::max(0.1 * srgb.alpha, alpha_step));
  EXPECT_NEAR(calibrated.gain, srgb.gain, 0.01 * srgb.gain);
  EXPECT_LE(calibrated.theta_rms, theta_tolerance) << "floor " << floor.theta_rms;
  // The profile is recorded: summary.json (text and hash) and result.h5.
  std::ifstream pf(profile, std::ios::binary);
  std::ostringstream bytes;
  bytes << pf.rdbuf();
  const nlohmann::json& rec = calibrated.summary["camera_profile"];
  EXPECT_EQ(rec["id"], "file:" + profile);
  EXPECT_EQ(rec["hash"], Fnv1a64Hex(bytes.str()));
  EXPECT_EQ(rec["text"], bytes.str());
  EXPECT_EQ(srgb.summary["camera_profile"]["id"], "builtin:srgb");
  const hid_t file = H5Fopen((dir_ / "r_calibrated/result.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  const hid_t attr = H5Aopen(file, "camera_profile_hash", H5P_DEFAULT);
  ASSERT_GE(attr, 0);
  const hid_t type = H5Tcopy(H5T_C_S1);  // a variable-length string (common/io/hdf5_writer.h)
  H5Tset_size(type, H5T_VARIABLE);
  char* hash = nullptr;
  ASSERT_GE(H5Aread(attr, type, &hash), 0);
  const std::string stored = hash ? hash : "";
  H5free_memory(hash);
  H5Tclose(type);
  H5Aclose(attr);
  H5Fclose(file);
  EXPECT_EQ(stored, Fnv1a64Hex(bytes.str()));
}

// Outputs on an input or on each other: one line, exit 1, nothing written,
// the chart image byte for byte as it was.
TEST_F(CameraCli, CalibrateRefusesOutputsOnItsInputsOrOnEachOther) {
  const std::string corners = Chart("chart");
  const std::string chart = dir_ / "chart/chart.png";
  const std::string chart_bytes = filmcolor_test::FileBytes(chart);
  fs::create_directories(dir_ / "sub");
  fs::create_directory_symlink(dir_ / "chart", dir_ / "alias");
  const std::string profile = dir_ / "cam.json";
  const auto calibrate = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> a = {"calibrate", "--image", chart, "--corners", corners, "--quiet"};
    a.insert(a.end(), extra.begin(), extra.end());
    return Invert(a);
  };
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--out", profile, "--figure", chart}, "--figure '" + chart + "' is the input --image '" + chart + "'"},
      {{"--out", profile, "--figure", dir_ / "alias/chart.png"},
       "--figure '" + (dir_ / "alias/chart.png") + "' is the input --image '" + chart + "'"},
      {{"--out", profile, "--table", dir_ / "sub/../chart/chart.png"},
       "--table '" + (dir_ / "sub/../chart/chart.png") + "' is the input --image '" + chart + "'"},
      {{"--out", profile, "--table", profile}, "--table '" + profile + "' and --out '" + profile + "' are the same file"},
      {{"--out", profile, "--figure", dir_ / "sub/../cam.json"},
       "--figure '" + (dir_ / "sub/../cam.json") + "' and --out '" + profile + "' are the same file"},
      {{"--out", dir_ / "p.json", "--table", dir_ / "p_patches.png"},
       "--figure '" + (dir_ / "p_patches.png") + "' and --table '" + (dir_ / "p_patches.png") + "' are the same file"},
  };
  for (const auto& [extra, needle] : cases) {
    const int code = calibrate(extra);
    EXPECT_EQ(code, 1) << needle;
    ExpectOneLineError(code, "invert calibrate: error: " + needle);
    EXPECT_EQ(filmcolor_test::FileBytes(chart), chart_bytes) << needle;
    EXPECT_FALSE(fs::exists(profile)) << needle;
    EXPECT_FALSE(fs::exists(dir_ / "p.json")) << needle;
  }
}

// Every exit code of the table in docs/file-formats.md ("Exit codes").
TEST_F(CameraCli, CalibrateExitCodesFollowTheDocumentedTable) {
  EXPECT_EQ(Invert({"calibrate", "--help"}), 0);
  EXPECT_NE(out_.str().find("Exit codes: 0 done, 1 bad input"), std::string::npos) << out_.str();
  const std::string corners = Chart("chart");
  const std::vector<std::string> good = {"calibrate", "--image", dir_ / "chart/chart.png", "--corners", corners,
                                         "--out", dir_ / "p.json", "--quiet"};
  EXPECT_EQ(Invert(good), 0) << err_.str();
  // Bad input, the parser's refusals among it (which exited 2).
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"calibrate"}, {"calibrate", "--bogus"},
        {"calibrate", "--image", "c.png", "--corners", corners, "--out", dir_ / "q.json", "--curve", "log"},
        {"calibrate", "--image", dir_ / "missing.png", "--corners", corners, "--out", dir_ / "q.json"}}) {
    EXPECT_EQ(Invert(bad), 1) << bad.back();
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  }
  // An internal error: anything that is no bad input (here stdout failing).
  filmcolor_test::FailingOutput failing;
  std::vector<std::string> args = good;
  args.insert(args.begin(), "invert");
  err_.str("");
  EXPECT_EQ(RunInvert(args, failing, err_), 3);
  EXPECT_NE(err_.str().find("invert calibrate: internal error: "), std::string::npos) << err_.str();
}

}  // namespace
}  // namespace filmcolor
