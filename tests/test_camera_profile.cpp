// The camera profile (common/colour/camera_profile.h), its file format
// (common/io/camera_profile_io.h) and the shipped ColorChecker reference
// (tables/colorchecker/), checked against analytic limits (curve inverses,
// the root-polynomial terms' exposure invariance), the sRGB definition's
// white, and the chart's published specification (McCamy, Marcus & Davidson
// 1976, xyY under CIE illuminant C) computed independently from the shipped
// reflectances.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "common/colour/camera_profile.h"
#include "common/colour/cie_data.h"
#include "common/colour/colour_chart.h"
#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/io/camera_profile_io.h"
#include "common/io/json_input.h"
#include "common/io/cgats.h"
#include "common/io/cie_files.h"
#include "common/io/colour_chart_io.h"

#include "tests/camera_test_util.h"

namespace filmcolor {
namespace {

constexpr double kRoundTripTol = 1e-12;  // an inverse applied to its function, double precision

// The first line of the InputError `call` throws ("" if none).
template <typename F>
std::string ErrorOf(F&& call) {
  try {
    call();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::string ProfileText(const std::string& body) {
  return "{\"format\": \"filmcolor-camera-profile\", \"version\": 1, \"illuminant\": \"D65\", " + body + "}";
}
const std::string kSrgbMatrix = "\"matrix\": [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]";

TEST(CameraProfile, SrgbDefaultMapsFullScaleToTheSrgbWhite) {
  // IEC 61966-2-1: RGB = (1, 1, 1) is D65, (x, y) = (0.3127, 0.3290), Y = 1.
  const CameraProfile p = SrgbCameraProfile();
  const Vec3 w = SignalToXyz(p, {1, 1, 1});
  const Vec3 expected = SrgbWhiteXyz();
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(w[c], expected[c] / 100.0, 1e-14) << c;
  EXPECT_TRUE(IsSrgbCameraModel(p));
  EXPECT_NO_THROW(ValidateCameraProfile(p));
}

TEST(CameraProfile, CurvesAndTheirInverses) {
  CameraProfile gamma = StudyCamera();
  // V^2.2 at V = 0.5: 0.21763764...
  EXPECT_NEAR(SignalToLinear(gamma, 0, 0.5), std::pow(0.5, 2.2), 1e-15);
  CameraProfile lut;
  lut.curve = ToneCurve::kLut;
  lut.lut = {std::vector<double>{0.0, 0.25, 1.0}, std::vector<double>{0.0, 0.5, 1.0},
             std::vector<double>{0.0, 0.0, 0.2, 1.0}};
  ASSERT_NO_THROW(ValidateCameraProfile(lut));
  // Linear interpolation: R at V = 0.25 is half-way to 0.25; G is the identity.
  EXPECT_NEAR(SignalToLinear(lut, 0, 0.25), 0.125, 1e-15);
  EXPECT_NEAR(SignalToLinear(lut, 0, 0.75), 0.625, 1e-15);
  EXPECT_NEAR(SignalToLinear(lut, 1, 0.3), 0.3, 1e-15);
  // B is flat on [0, 1/3]: the inverse of 0 is 0 (the lowest V), of 0.1 is 1/2.
  EXPECT_EQ(LinearToSignal(lut, 2, 0.0), 0.0);
  EXPECT_NEAR(LinearToSignal(lut, 2, 0.1), 0.5, 1e-15);
  // Above the last entry the last segment continues (slope 0.75 / 0.5).
  EXPECT_NEAR(SignalToLinear(lut, 0, 1.1), 1.15, 1e-12);
  EXPECT_NEAR(LinearToSignal(lut, 0, 1.15), 1.1, 1e-12);
  const CameraProfile srgb = SrgbCameraProfile();
  for (const CameraProfile* p : std::initializer_list<const CameraProfile*>{&gamma, &lut, &srgb})
    for (int c = 0; c < 3; ++c)
      for (double v = 0.0; v <= 1.0; v += 1.0 / 64) {
        const double linear = SignalToLinear(*p, c, v);
        if (p == &lut && c == 2 && v < 1.0 / 3) continue;  // the flat stretch
        EXPECT_NEAR(LinearToSignal(*p, c, linear), v, kRoundTripTol) << ToneCurveName(p->curve) << " " << c << " " << v;
      }
}

TEST(CameraProfile, RootPolynomialTermsKeepExposureInvariance) {
  // Finlayson, Mackiewicz & Hurlbert (2015): every term has degree 1 in the
  // RGB, so XYZ(k ρ) = k XYZ(ρ).
  CameraProfile p = StudyCamera();
  p.root_polynomial = Mat3{{{0.02, -0.01, 0.005}, {0.0, 0.015, -0.02}, {-0.01, 0.0, 0.03}}};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.01, 1.0);
  for (int n = 0; n < 100; ++n) {
    const Vec3 rgb = {u(rng), u(rng), u(rng)};
    const double k = 0.1 + 3 * u(rng);
    const Vec3 a = BalancedToXyz(p, rgb), b = BalancedToXyz(p, {k * rgb[0], k * rgb[1], k * rgb[2]});
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(b[c], k * a[c], 1e-13 * (1 + std::abs(b[c])));
    // Newton's inverse returns the RGB.
    bool converged = false;
    const Vec3 back = XyzToBalanced(p, a, &converged);
    EXPECT_TRUE(converged);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(back[c], rgb[c], 1e-10);
  }
  // The terms themselves: √(RG), √(GB), √(RB).
  const Vec3 t = RootPolynomialTerms({4, 9, 16});
  EXPECT_EQ(t[0], 6.0);
  EXPECT_EQ(t[1], 12.0);
  EXPECT_EQ(t[2], 8.0);
}

TEST(CameraProfile, EncoderInvertsTheDecoder) {
  const CameraProfile p = StudyCamera();
  const CameraEncoder encoder(p);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0.02, 0.9);
  for (int n = 0; n < 200; ++n) {
    const Vec3 v = {u(rng), u(rng), u(rng)};
    const Vec3 xyz = SignalToXyz(p, v);
    const Vec3 linear = encoder.Linear(xyz);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(encoder.Signal(c, linear[c]), v[c], kRoundTripTol);
  }
  // The sRGB default's encoder is the sRGB matrix and curve exactly.
  const CameraEncoder srgb(SrgbCameraProfile());
  const Vec3 xyz = {0.2, 0.3, 0.4};
  const Vec3 expected = Multiply(XyzToLinearSrgbMatrix(), xyz);
  const Vec3 got = srgb.Linear(xyz);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(got[c], expected[c]);
    EXPECT_EQ(srgb.Signal(c, got[c]), SrgbEncode(std::max(0.0, expected[c])));
  }
}

TEST(CameraProfileFile, RoundTripsBitForBit) {
  CameraProfile lut = StudyCamera();
  lut.curve = ToneCurve::kLut;
  lut.lut = {std::vector<double>{0, 0.1, 0.3, 1}, std::vector<double>{0, 0.2, 0.5, 1}, std::vector<double>{0, 0.25, 0.5, 1}};
  CameraProfile root = StudyCamera();
  root.root_polynomial = Mat3{{{0.01, 0.02, -0.03}, {1.0 / 3, 0, 0}, {0, 0, 1e-17}}};
  root.provenance_json = "{\"note\":\"made by hand\"}";
  for (const CameraProfile& p : {SrgbCameraProfile(), StudyCamera(), lut, root}) {
    const std::string text = CameraProfileToJsonText(p);
    const CameraProfile q = ParseCameraProfileJson(text, "mem.json");
    EXPECT_EQ(q.curve, p.curve);
    EXPECT_EQ(q.gamma, p.gamma);
    EXPECT_EQ(q.lut, p.lut);
    EXPECT_EQ(q.gains, p.gains);
    EXPECT_EQ(q.matrix, p.matrix);
    EXPECT_EQ(q.root_polynomial, p.root_polynomial);
    EXPECT_EQ(q.provenance_json, p.provenance_json);
    EXPECT_EQ(q.source_id, "file:mem.json");
    EXPECT_EQ(q.source_hash, Fnv1a64Hex(text));
  }
  // The built-in default is recorded by its canonical text.
  const CameraProfileRecord r = RecordOf(SrgbCameraProfile());
  EXPECT_EQ(r.id, "builtin:srgb");
  EXPECT_EQ(r.hash, Fnv1a64Hex(CameraProfileToJsonText(SrgbCameraProfile())));
  EXPECT_TRUE(IsSrgbCameraModel(ParseCameraProfileJson(r.text, "x")));
}

TEST(CameraProfileFile, RefusesBadProfilesInOneLine) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {ProfileText("\"linearisation\": {\"curve\": \"srgb\"}, \"matrix\": [[1, 2, 3], [2, 4, 6], [0, 0, 1]]"),
       "the matrix is singular"},
      {ProfileText("\"linearisation\": {\"curve\": \"lut\", \"lut\": {\"r\": [0, 0.5, 0.4, 1], \"g\": [0, 1], "
                   "\"b\": [0, 1]}}, " + kSrgbMatrix),
       "LUT channel R decreases at entry 2 (0.4 after 0.5); expected a monotone"},
      {"{\"format\": \"filmcolor-camera-profile\", \"version\": 2, \"illuminant\": \"D65\", "
       "\"linearisation\": {\"curve\": \"srgb\"}, " + kSrgbMatrix + "}",
       "'version' is 2; this program reads version 1"},
      {"{\"format\": \"icc\", \"version\": 1}", "'format' is \"icc\"; expected \"filmcolor-camera-profile\""},
      {ProfileText("\"linearisation\": {\"curve\": \"gamma\", \"exponent\": NaN}, " + kSrgbMatrix),
       "is not valid JSON"},
      {ProfileText("\"linearisation\": {\"curve\": \"gamma\", \"exponent\": \"NaN\"}, " + kSrgbMatrix),
       "'linearisation.exponent' is the string \"NaN\"; expected a number"},
      {ProfileText("\"linearisation\": {\"curve\": \"srgb\"}, \"gains\": [1, null, 1], " + kSrgbMatrix),
       "'gains[1]' is null; expected a number"},
      {ProfileText("\"linearisation\": {\"curve\": \"srgb\"}, \"gains\": [1, 0, 1], " + kSrgbMatrix),
       "gain G is 0; expected a gain within 0.01 .. 100"},
      {ProfileText("\"linearisation\": {\"curve\": \"srgb\"}, \"matrix\": [[1, 0], [0, 1]]"), "'matrix' expected 3 rows"},
      {ProfileText("\"linearisation\": {\"curve\": \"srgb\"}"), "'matrix' is missing"},
      {ProfileText("\"linearisation\": {\"curve\": \"srgb\"}, \"gain\": [1, 1, 1], " + kSrgbMatrix),
       "'gain' is not a key of the format"},
      {"{\"format\": \"filmcolor-camera-profile\", \"version\": 1, \"illuminant\": \"D50\", "
       "\"linearisation\": {\"curve\": \"srgb\"}, " + kSrgbMatrix + "}",
       "made for illuminant 'D50'; expected D65"},
      {ProfileText("\"linearisation\": {\"curve\": \"log\"}, " + kSrgbMatrix),
       "'linearisation.curve' is \"log\"; expected \"srgb\", \"gamma\" or \"lut\""},
      {ProfileText("\"linearisation\": {\"curve\": \"srgb\"}, \"matrix\": [[1e999, 0, 0], [0, 1, 0], [0, 0, 1]]"),
       "is not valid JSON (number overflow"},
  };
  for (const auto& c : cases) {
    const std::string& text = c.first;  // not a structured binding: the lambda captures it (clang 14)
    const std::string& expected = c.second;
    const std::string message = ErrorOf([&] { ParseCameraProfileJson(text, "bad.json"); });
    EXPECT_NE(message.find(expected), std::string::npos) << "got: " << message << "\nfor: " << text;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_EQ(message.rfind("bad.json: camera profile:", 0), 0u) << message;
  }
  EXPECT_NE(ErrorOf([] { ReadCameraProfileFile("/nonexistent/p.json"); }).find("/nonexistent/p.json: camera profile does not exist"),
            std::string::npos);
}

// Finite but absurd numbers gave NaN colour differences downstream (and a
// joint fit that sorted them crashed): each is refused, naming the field.
TEST(CameraProfileFile, RefusesFiniteButAbsurdValues) {
  const std::string lut_curve = "\"linearisation\": {\"curve\": \"lut\", \"lut\": {\"r\": [0, 1e300], \"g\": [0, 1], "
                                "\"b\": [0, 1]}}, ";
  const std::string srgb = "\"linearisation\": {\"curve\": \"srgb\"}, ";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {ProfileText(srgb + "\"gains\": [1e60, 1, 1], " + kSrgbMatrix), "gain R is 1e+60; expected a gain within 0.01 .. 100"},
      {ProfileText(srgb + "\"gains\": [1, 1, 0.001], " + kSrgbMatrix), "gain B is 0.001; expected a gain within"},
      {ProfileText(srgb + "\"matrix\": [[4e199, 0, 0], [0, 7e199, 0], [0, 0, 9e199]]"),
       "the matrix entry [0][0] is 4e+199; expected a value within -1000 .. 1000"},
      {ProfileText(srgb + "\"matrix\": [[1, 0, 0], [0, 1, 0], [0, 0, 1e-7]]"),
       "the matrix's condition number is 10000000; expected below 1000000"},
      {ProfileText(srgb + "\"matrix\": [[1e-4, 0, 0], [0, 1e-4, 0], [0, 0, 1e-4]]"),
       "white (signal 1 in every channel) maps to XYZ (0.0001, 0.0001, 0.0001); expected a finite XYZ"},
      {ProfileText(lut_curve + kSrgbMatrix), "LUT channel R entry 1 is 1e+300; expected a linear value within 0 .. 10"},
      // A negated matrix, or one row of it: the white's Y, X or Z below 0
      // (the sRGB matrix's rows sum to the D65 white 0.9505, 1, 1.089).
      {ProfileText(srgb + "\"matrix\": [[-0.4124, -0.3576, -0.1805], [-0.2126, -0.7152, -0.0722], "
                          "[-0.0193, -0.1192, -0.9505]]"),
       "white (signal 1 in every channel) maps to XYZ (-0.9505, -1, -1.089)"},
      {ProfileText(srgb + "\"matrix\": [[-0.4124, -0.3576, -0.1805], [0.2126, 0.7152, 0.0722], "
                          "[0.0193, 0.1192, 0.9505]]"),
       "maps to XYZ (-0.9505, 1, 1.089); expected a finite XYZ with 0.01 <= Y <= 100 and 0 < X, Z <= 100"},
      {ProfileText(srgb + "\"matrix\": [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], "
                          "[-0.0193, -0.1192, -0.9505]]"),
       "maps to XYZ (0.9505, 1, -1.089)"},
  };
  for (const auto& c : cases) {
    const std::string& text = c.first;
    const std::string& expected = c.second;
    const std::string message = ErrorOf([&] { ParseCameraProfileJson(text, "huge.json"); });
    EXPECT_NE(message.find(expected), std::string::npos) << "got: " << message << "\nfor: " << text;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_EQ(message.rfind("huge.json: camera profile:", 0), 0u) << message;
  }
  // The bounds leave every real camera alone: the study camera and sRGB.
  EXPECT_NO_THROW(ParseCameraProfileJson(CameraProfileToJsonText(StudyCamera()), "study.json"));
  EXPECT_NO_THROW(ParseCameraProfileJson(CameraProfileToJsonText(SrgbCameraProfile()), "srgb.json"));
}

// A valid document nested 100 000 levels deep overflowed the stack when the
// provenance was dumped; a repeated key was kept silently (the last one).
TEST(CameraProfileFile, RefusesDeepNestingAndRepeatedKeys) {
  const std::string srgb = "\"linearisation\": {\"curve\": \"srgb\"}, " + kSrgbMatrix;
  std::string deep;
  for (int i = 0; i < 100000; ++i) deep += "{\"a\": ";
  deep += "1";
  for (int i = 0; i < 100000; ++i) deep += "}";
  std::string at_limit = "1";  // the profile's object plus 63 levels: accepted
  for (int i = 0; i < kMaxJsonDepth - 1; ++i) at_limit = "[" + at_limit + "]";
  std::string past_limit = "[" + at_limit + "]";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {ProfileText(srgb + ", \"provenance\": " + deep), "nests objects and arrays deeper than 64 levels"},
      {ProfileText(srgb + ", \"provenance\": {\"x\": " + past_limit + "}"), "deeper than 64 levels"},
      {ProfileText(srgb + ", \"gains\": [1, 1, 1], \"gains\": [2, 2, 2]"),
       "has the key \"gains\" twice in one object; expected each key once"},
      {ProfileText(srgb + ", \"provenance\": {\"by\": 1, \"n\": {\"by\": 2}, \"by\\u001b\": 3, \"by\\u001b\": 4}"),
       "has the key \"by\\x1b\" twice"},
  };
  for (const auto& c : cases) {
    const std::string& text = c.first;
    const std::string& expected = c.second;
    const std::string message = ErrorOf([&] { ParseCameraProfileJson(text, "deep.json"); });
    EXPECT_NE(message.find(expected), std::string::npos) << "got: " << message.substr(0, 300);
    EXPECT_EQ(message.find('\n'), std::string::npos) << message.substr(0, 300);
    EXPECT_EQ(message.rfind("deep.json: camera profile: ", 0), 0u) << message.substr(0, 300);
    EXPECT_LT(message.size(), 300u);
  }
  // The same key in different objects, and nesting up to the limit, are fine.
  const CameraProfile p = ParseCameraProfileJson(
      ProfileText(srgb + ", \"provenance\": {\"by\": 1, \"n\": {\"by\": " + at_limit.substr(2, at_limit.size() - 4) + "}}"),
      "ok.json");
  EXPECT_FALSE(p.provenance_json.empty());
}

// A device or a pipe was read until memory ran out (1 GB from /dev/zero).
TEST(CameraProfileFile, ReadsADeviceOnlyUpToTheSizeLimit) {
  const std::string message = ErrorOf([] { ReadCameraProfileFile("/dev/zero"); });
  EXPECT_NE(message.find("/dev/zero: the camera profile holds more than 16777216 bytes (read up to the limit: not a "
                         "regular file), above the size limit of a camera profile (16.0 MiB)"),
            std::string::npos)
      << message;
}

// ---------------------------------------------------------------------------
// The shipped ColorChecker reflectances

TEST(ColorCheckerReference, ShippedSpectraMatchTheChartsPublishedChromaticities) {
  // McCamy, Marcus & Davidson (1976), Table 1: x, y, Y under CIE illuminant C
  // (tables/colorchecker/colorchecker_classic_mccamy1976_xyY_C.csv), against
  // XYZ computed here from Ohta's (1997) reflectances with the CIE 1931
  // observer and colord's illuminant C.  The two measure different charts 21
  // years apart: chart-to-chart spread, not error, sets the tolerance (the
  // largest deviations are 0.008 in x and 8 % of Y, on the black patch).
  const ColourChartReference chart = ReadColorCheckerReference(DefaultColorCheckerReferencePath());
  ASSERT_EQ(chart.patches(), 24u);
  EXPECT_EQ(chart.grid, WavelengthGrid::Make(380, 5, 780));
  CieData cie = LoadCieData();
  const CgatsSpectralFile c = ReadCgatsSpectral(std::string(kColordDataDir) + "/illuminant/CIE-C.sp", "colord-data");
  cie.illuminant = TabulatedFunction(c.wavelength_nm, c.sets[0], "CIE-C.sp");
  const std::vector<Vec3> xyz = ChartPatchXyz(chart, MakeColorimetricWeights(cie, chart.grid));

  std::ifstream f(std::string(FILMCOLOR_SOURCE_DIR) + "/tables/colorchecker/colorchecker_classic_mccamy1976_xyY_C.csv");
  std::string line;
  std::size_t patch = 0;
  while (std::getline(f, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("patch,", 0) == 0) continue;
    const std::vector<std::string> field = SplitOn(line, ',');
    ASSERT_EQ(field.size(), 4u) << line;
    ASSERT_LT(patch, 24u);
    EXPECT_EQ(field[0], chart.patch_names[patch]);
    const double x = std::stod(field[1]), y = std::stod(field[2]), Y = std::stod(field[3]);
    const std::array<double, 2> xy = XyzToXy(xyz[patch]);
    EXPECT_NEAR(xy[0], x, 0.010) << field[0];
    EXPECT_NEAR(xy[1], y, 0.010) << field[0];
    EXPECT_NEAR(xyz[patch][1], Y, 0.05 * Y + 0.5) << field[0];
    ++patch;
  }
  EXPECT_EQ(patch, 24u);
}

TEST(ColorCheckerReference, RefusesMalformedFiles) {
  const std::string dir = ::testing::TempDir();
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + "/" + name) << text;
    return dir + "/" + name;
  };
  EXPECT_NE(ErrorOf([&] { ReadColorCheckerReference(write("few.csv", "wavelength_nm,a,b\n380,0.1,0.2\n")); })
                .find("has 2 patch columns; expected 24"),
            std::string::npos);
  std::string header = "wavelength_nm";
  for (int p = 0; p < 24; ++p) header += ",p" + std::to_string(p);
  std::string row = "380";
  for (int p = 0; p < 24; ++p) row += p == 3 ? ",nan" : ",0.5";
  EXPECT_NE(ErrorOf([&] { ReadColorCheckerReference(write("nan.csv", header + "\n" + row + "\n")); })
                .find("reflectance of 'p3' is 'nan'; expected a finite number in [0, 1.5]"),
            std::string::npos);
}

}  // namespace
}  // namespace filmcolor
