// `lutgen scene`: synthetic images, height maps and truth, run
// in-process with temporary folders.  Checked against: the paper's eq. 1 for
// the truth, the forward model and the inverse camera (docs/model.md §3) for the
// pixels, the 5-point-stencil arithmetic for the height map, brute force for
// the distance transform, and the same bits for the same seed at any thread
// count.
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>
#include <sstream>

#include "common/colour/cie_data.h"
#include "common/io/cie_files.h"
#include "common/colour/colour.h"
#include "common/core/errors.h"
#include "common/core/free_space.h"
#include "common/core/run_lock.h"
#include "common/optics/facet_model.h"
#include "common/io/image_io.h"
#include "common/io/material_file.h"
#include "common/io/run_manifest.h"
#include "common/optics/material.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "common/core/units.h"
#include "invert/camera.h"
#include "invert/height_analysis.h"
#include "lutgen/lutgen_app.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

// The truth mask uses invert's codes.
static_assert(kSceneMaskValid == kMaskValid, "scene and invert mask codes differ");
static_assert(kSceneMaskShadow == kMaskShadow, "scene and invert mask codes differ");
static_assert(kSceneMaskSaturated == kMaskSaturated, "scene and invert mask codes differ");
static_assert(kSceneMaskOutlier == kMaskOutlier, "scene and invert mask codes differ");

std::string FileBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

class SceneCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("fc_scene_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    threads_ = omp_get_max_threads();
  }
  void TearDown() override {
    omp_set_num_threads(threads_);
    fs::remove_all(dir_);
  }

  // Runs `lutgen scene --out DIR/sub ARGS...` into a fresh sub-folder.
  int Scene(const std::string& sub, std::vector<std::string> args) {
    fs::create_directories(dir_ / sub);
    args.insert(args.begin(), {"lutgen", "scene", "--out", Path(sub), "--quiet"});
    out_.str("");
    err_.str("");
    return RunLutgen(args, out_, err_);
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  SceneTruth Truth(const std::string& sub) const { return ReadSceneTruthHdf5(SceneFiles(Path(sub)).truth); }
  RgbImage Image(const std::string& sub) const { return LoadRgbImage(SceneFiles(Path(sub)).image); }
  HeightMap Heights(const std::string& sub) const {
    return LoadHeightMap(SceneFiles(Path(sub)).height, HeightMapOptions{"um", 1.0});
  }
  std::size_t FileCount(const std::string& sub) const {
    return static_cast<std::size_t>(
        std::distance(fs::directory_iterator(dir_ / sub), fs::directory_iterator()));
  }

  fs::path dir_;
  std::ostringstream out_, err_;
  int threads_ = 1;
};

void ExpectSameTruth(const SceneTruth& a, const SceneTruth& b) {
  EXPECT_EQ(a.theta_m_deg, b.theta_m_deg);
  EXPECT_EQ(a.thickness_nm, b.thickness_nm);
  EXPECT_EQ(a.grain_id, b.grain_id);
  EXPECT_EQ(a.mask, b.mask);
  EXPECT_EQ(a.macro_height_um, b.macro_height_um);
  EXPECT_EQ(a.macro_tilt_deg, b.macro_tilt_deg);
  EXPECT_EQ(a.grain_theta_m_deg, b.grain_theta_m_deg);
  EXPECT_EQ(a.grain_thickness_nm, b.grain_thickness_nm);
}

// Every option that draws random numbers is switched on.
const std::vector<std::string> kBusyScene = {"--width", "96",      "--height", "80",         "--shadows",
                                             "--saturate", "0.01", "--noise",  "2",          "--bits", "16"};

TEST_F(SceneCli, SameSeedGivesTheSameBitsAndAnotherSeedDoesNot) {
  for (const char* model : {"vgroove", "grain"}) {
    std::vector<std::string> args = kBusyScene;
    args.insert(args.end(), {"--model", model, "--seed", "7"});
    ASSERT_EQ(Scene(std::string("a_") + model, args), 0) << err_.str();
    ASSERT_EQ(Scene(std::string("b_") + model, args), 0) << err_.str();
    args.back() = "8";
    ASSERT_EQ(Scene(std::string("c_") + model, args), 0) << err_.str();
    const SceneFilePaths a = SceneFiles(Path(std::string("a_") + model)),
                         b = SceneFiles(Path(std::string("b_") + model)),
                         c = SceneFiles(Path(std::string("c_") + model));
    EXPECT_EQ(FileBytes(a.image), FileBytes(b.image)) << model;
    EXPECT_EQ(FileBytes(a.height), FileBytes(b.height)) << model;
    ExpectSameTruth(Truth(std::string("a_") + model), Truth(std::string("b_") + model));
    EXPECT_NE(FileBytes(a.image), FileBytes(c.image)) << model;
    EXPECT_NE(FileBytes(a.height), FileBytes(c.height)) << model;
    EXPECT_NE(Truth(std::string("a_") + model).theta_m_deg, Truth(std::string("c_") + model).theta_m_deg) << model;
  }
}

TEST_F(SceneCli, ThreadCountDoesNotChangeTheResult) {
  for (const char* model : {"vgroove", "grain"}) {
    std::vector<std::string> args = kBusyScene;
    args.insert(args.end(), {"--model", model});
    omp_set_num_threads(1);
    ASSERT_EQ(Scene(std::string("one_") + model, args), 0) << err_.str();
    omp_set_num_threads(2);
    ASSERT_EQ(Scene(std::string("two_") + model, args), 0) << err_.str();
    EXPECT_NE(out_.str().find("threads: 2"), std::string::npos) << out_.str();
    EXPECT_EQ(FileBytes(SceneFiles(Path(std::string("one_") + model)).image),
              FileBytes(SceneFiles(Path(std::string("two_") + model)).image))
        << model;
    EXPECT_EQ(FileBytes(SceneFiles(Path(std::string("one_") + model)).height),
              FileBytes(SceneFiles(Path(std::string("two_") + model)).height))
        << model;
    ExpectSameTruth(Truth(std::string("one_") + model), Truth(std::string("two_") + model));
  }
}

// Float32 storage of θm (deg) and D (nm): D ≈ 150 nm has a spacing of 1.5e-5 nm.
constexpr double kEquationOneTolNm = 1e-4;

TEST_F(SceneCli, VGrooveTruthFollowsEquationOneWithOneTiltPerGrain) {
  ASSERT_EQ(Scene("v", {"--width", "128", "--height", "96", "--d0", "110", "--facet-length", "250"}), 0)
      << err_.str();
  const SceneTruth t = Truth("v");
  ASSERT_EQ(t.width, 128);
  ASSERT_EQ(t.height, 96);
  const std::size_t grains = t.grain_theta_m_deg.size();
  ASSERT_GT(grains, 300u);  // 128·96 / 4² = 768 seeds
  EXPECT_EQ(t.number_attrs.at("grains"), static_cast<double>(grains));
  const double cutoff = t.number_attrs.at("escape_cutoff_deg");
  std::vector<int> seen(grains, 0);
  for (std::size_t i = 0; i < t.theta_m_deg.size(); ++i) {
    const std::size_t g = static_cast<std::size_t>(t.grain_id[i]);
    ASSERT_LT(g, grains);
    seen[g] = 1;
    const double theta = t.theta_m_deg[i];
    ASSERT_EQ(t.theta_m_deg[i], t.grain_theta_m_deg[g]) << "pixel " << i << " grain " << g;
    ASSERT_EQ(t.thickness_nm[i], t.grain_thickness_nm[g]) << "pixel " << i;
    ASSERT_NEAR(t.thickness_nm[i], 110.0 + 250.0 * std::tan(DegToRad(theta)), kEquationOneTolNm) << "pixel " << i;
    ASSERT_LT(std::abs(theta), cutoff - 0.5 + 1e-5) << "pixel " << i;
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), static_cast<long>(grains)) << "grain ids are not compact";
  // The mixture is symmetric with side peaks at ±5°: both signs well represented.
  const auto beyond = [&](double lo) {
    return std::count_if(t.grain_theta_m_deg.begin(), t.grain_theta_m_deg.end(), [&](float v) { return v > lo; });
  };
  EXPECT_GT(beyond(3.0), static_cast<long>(grains / 8));
  EXPECT_GT(std::count_if(t.grain_theta_m_deg.begin(), t.grain_theta_m_deg.end(), [](float v) { return v < -3; }),
            static_cast<long>(grains / 8));
}

// The scene renderer's grain tilts and (grain model) grain thicknesses for
// `lutgen scene --width 64 --height 48` (seed 1, default model), printed with
// h5dump -m %.9g from truth.h5 by the renderer before --tilt-distribution and
// --tilt-positive-fraction existed: the defaults must keep the serial random
// stream and its values bit for bit (float32 compared exactly).
TEST_F(SceneCli, DefaultGrainTiltsAreThoseOfTheRendererBeforeTheTiltOptions) {
  const std::vector<float> kTheta = {5.17036629f,   -1.41720808f, 4.94845247f, 2.50823355f,
                                     -0.668938756f, -4.89045382f, 4.89176512f, 0.36720407f};
  const float kTheta191 = 6.67000961f;
  const std::vector<float> kGrainModelThickness = {116.562248f, 117.581207f, 126.275932f, 111.350952f};
  const float kGrainModelThickness191 = 124.89846f;
  ASSERT_EQ(Scene("v", {"--width", "64", "--height", "48"}), 0) << err_.str();
  ASSERT_EQ(Scene("g", {"--width", "64", "--height", "48", "--model", "grain"}), 0) << err_.str();
  for (const char* sub : {"v", "g"}) {
    const SceneTruth t = Truth(sub);
    ASSERT_EQ(t.grain_theta_m_deg.size(), 192u) << sub;
    for (std::size_t k = 0; k < kTheta.size(); ++k)
      EXPECT_EQ(t.grain_theta_m_deg[k], kTheta[k]) << sub << " grain " << k;
    EXPECT_EQ(t.grain_theta_m_deg[191], kTheta191) << sub;
    EXPECT_EQ(t.text_attrs.at("tilt_distribution"), "mixture") << sub;
    EXPECT_EQ(t.number_attrs.at("tilt_positive_fraction"), 0.5) << sub;
    EXPECT_EQ(t.number_attrs.at("tilt_uniform_max_deg"), 0.0) << sub;
    EXPECT_EQ(t.number_attrs.at("tilt_uniform_half_width_deg"), 0.0) << sub;
  }
  // The draws after the tilts (the grain model's thicknesses) are unchanged too.
  const SceneTruth g = Truth("g");
  for (std::size_t k = 0; k < kGrainModelThickness.size(); ++k)
    EXPECT_EQ(g.grain_thickness_nm[k], kGrainModelThickness[k]) << "grain " << k;
  EXPECT_EQ(g.grain_thickness_nm[191], kGrainModelThickness191);
}

// Binomial tolerance: 4 standard deviations of a fraction p over n draws.
double FourSigmaFraction(double p, std::size_t n) { return 4.0 * std::sqrt(p * (1.0 - p) / static_cast<double>(n)); }

double FractionOf(const std::vector<float>& v, bool (*keep)(float)) {
  return static_cast<double>(std::count_if(v.begin(), v.end(), keep)) / static_cast<double>(v.size());
}

TEST_F(SceneCli, PositiveFractionOnePutsEverySidePeakFacetOnThePlusFlank) {
  // scene.h's worked example: 70 % of the facets on one flank N(+6°, 2°),
  // 30 % in N(0°, 1.5°).
  ASSERT_EQ(Scene("p", {"--width", "256", "--height", "192", "--tilt-centre-weight", "0.3", "--tilt-centre-sd", "1.5",
                        "--tilt-side-mean", "6", "--tilt-side-sd", "2", "--tilt-positive-fraction", "1"}),
            0)
      << err_.str();
  const SceneTruth t = Truth("p");
  const std::size_t grains = t.grain_theta_m_deg.size();
  ASSERT_GT(grains, 2500u);  // 256·192 / 4² = 3072 seeds
  EXPECT_EQ(t.number_attrs.at("tilt_positive_fraction"), 1.0);
  // The + flank holds 70 % of the draws; θg > 3° counts it less its tail
  // below 3° (6.7 %) plus the centre's above 3° (2.3 %), among the draws the
  // redraw keeps (|θg| ≤ b = θmax − margin = 10.225°: N(6, 2) loses its 1.8 %
  // above b):
  //   P(θg > 3° | kept) = [0.3 · P(3 < N(0, 1.5) ≤ b) + 0.7 · P(3 < N(6, 2) ≤ b)]
  //                       / [0.3 · P(|N(0, 1.5)| ≤ b) + 0.7 · P(|N(6, 2)| ≤ b)] = 0.656.
  const double b = t.number_attrs.at("grain_tilt_max_deg");
  ASSERT_NEAR(b, 10.225, 0.01);
  const auto normal_between = [](double mean, double sd, double lo, double hi) {
    return 0.5 * (std::erfc((lo - mean) / (sd * std::sqrt(2.0))) - std::erfc((hi - mean) / (sd * std::sqrt(2.0))));
  };
  const double kept = 0.3 * normal_between(0, 1.5, -b, b) + 0.7 * normal_between(6, 2, -b, b);
  const double expected_above3 = (0.3 * normal_between(0, 1.5, 3, b) + 0.7 * normal_between(6, 2, 3, b)) / kept;
  EXPECT_NEAR(expected_above3, 0.656, 0.001);
  const double above3 = FractionOf(t.grain_theta_m_deg, [](float v) { return v > 3.0f; });
  EXPECT_NEAR(above3, expected_above3, FourSigmaFraction(expected_above3, grains));  // observed (seed 1): 0.661
  // Below −3°: only the centre's tail, 0.3 · P(N(0, 1.5) < −3) / kept = 0.0069
  // (N(6, 2) < −3 is 4.5 σ away: 2.4e-6); the symmetric f = ½ would put
  // 0.35 · P(N(−6, 2) < −3) = 0.33 there.
  const double below_minus3 = FractionOf(t.grain_theta_m_deg, [](float v) { return v < -3.0f; });
  EXPECT_LT(below_minus3, 0.02);  // observed (seed 1): 0.0072
  RecordProperty("fraction_above_3_deg", std::to_string(above3));
  RecordProperty("fraction_below_minus_3_deg", std::to_string(below_minus3));
}

TEST_F(SceneCli, UniformTiltsHaveTheMomentsOfTheUniformDistribution) {
  for (const double m_option : {0.0, 6.0}) {
    const std::string sub = m_option > 0 ? "u6" : "u0";
    ASSERT_EQ(Scene(sub, {"--width", "256", "--height", "192", "--tilt-distribution", "uniform", "--tilt-uniform-max",
                          std::to_string(m_option)}),
              0)
        << err_.str();
    const SceneTruth t = Truth(sub);
    EXPECT_EQ(t.text_attrs.at("tilt_distribution"), "uniform");
    EXPECT_EQ(t.number_attrs.at("tilt_uniform_max_deg"), m_option);
    // m: the option, or the cutoff less the 0.5° margin at 0.
    const double bound = t.number_attrs.at("escape_cutoff_deg") - 0.5;
    EXPECT_NEAR(t.number_attrs.at("grain_tilt_max_deg"), bound, 1e-12);
    const double m = m_option > 0 ? m_option : bound;
    EXPECT_NEAR(t.number_attrs.at("tilt_uniform_half_width_deg"), m, 1e-12) << sub;
    const std::size_t grains = t.grain_theta_m_deg.size();
    ASSERT_GT(grains, 2500u);
    double sum = 0, sum_sq = 0, max_abs = 0;
    for (float v : t.grain_theta_m_deg) {
      sum += v;
      sum_sq += static_cast<double>(v) * v;
      max_abs = std::max(max_abs, std::abs(static_cast<double>(v)));
    }
    const double n = static_cast<double>(grains);
    const double mean = sum / n, var = sum_sq / n - mean * mean;
    // U(−m, m): mean 0 with standard error sqrt(m²/3 / n), variance m²/3
    // (its relative standard error sqrt(0.8 / n) = 1.6 % at n ≈ 3000; 10 %
    // is ~6 of them).
    EXPECT_NEAR(mean, 0.0, 4.0 * std::sqrt(m * m / 3.0 / n)) << sub;
    EXPECT_NEAR(var, m * m / 3.0, 0.1 * m * m / 3.0) << sub;
    EXPECT_LE(max_abs, m + 1e-5) << sub;  // float32 storage of θg in deg
    EXPECT_GT(max_abs, 0.99 * m) << sub;   // and it reaches the edge: P(all |θg| < 0.99 m) = 0.99^n
    // Each pixel carries its grain's tilt (vgroove), inside the cutoff.
    for (std::size_t i = 0; i < t.theta_m_deg.size(); ++i)
      ASSERT_EQ(t.theta_m_deg[i], t.grain_theta_m_deg[static_cast<std::size_t>(t.grain_id[i])]) << "pixel " << i;
  }
}

TEST_F(SceneCli, UniformTiltsKeepTheFilmThicknessNonNegative) {
  // D0 = 10 nm, L = 200 nm: D ≥ 0 needs θg ≥ −atan(10/200) = −2.862°, inside
  // (−m, m) = (−8°, 8°), so the redraw leaves θg uniform on (−2.862°, 8°).
  ASSERT_EQ(Scene("d", {"--width", "128", "--height", "96", "--d0", "10", "--tilt-distribution", "uniform",
                        "--tilt-uniform-max", "8"}),
            0)
      << err_.str();
  const SceneTruth t = Truth("d");
  const double lo = -RadToDeg(std::atan(10.0 / 200.0));
  double sum = 0;
  for (std::size_t k = 0; k < t.grain_theta_m_deg.size(); ++k) {
    ASSERT_GE(t.grain_theta_m_deg[k], lo - 1e-5) << "grain " << k;
    ASSERT_GE(t.grain_thickness_nm[k], 0.0f) << "grain " << k;
    sum += t.grain_theta_m_deg[k];
  }
  const double n = static_cast<double>(t.grain_theta_m_deg.size());
  const double width = 8.0 - lo;
  EXPECT_NEAR(sum / n, 0.5 * (lo + 8.0), 4.0 * width / std::sqrt(12.0 * n));
}

TEST_F(SceneCli, GrainModelHasOneThicknessPerGrainAndTiltsVaryWithin) {
  ASSERT_EQ(Scene("g", {"--width", "128", "--height", "96", "--model", "grain", "--grain-size", "6"}), 0)
      << err_.str();
  const SceneTruth t = Truth("g");
  const std::size_t grains = t.grain_theta_m_deg.size();
  std::vector<std::set<float>> tilts(grains);
  std::vector<int> pixels(grains, 0);
  const double cutoff = t.number_attrs.at("escape_cutoff_deg");
  for (std::size_t i = 0; i < t.theta_m_deg.size(); ++i) {
    const std::size_t g = static_cast<std::size_t>(t.grain_id[i]);
    ASSERT_EQ(t.thickness_nm[i], t.grain_thickness_nm[g]) << "pixel " << i;
    tilts[g].insert(t.theta_m_deg[i]);
    ++pixels[g];
    ASSERT_LT(std::abs(t.theta_m_deg[i]), cutoff - 0.5 + 1e-5) << "pixel " << i;
  }
  std::size_t multi = 0, varied = 0;
  for (std::size_t g = 0; g < grains; ++g)
    if (pixels[g] >= 2) {
      ++multi;
      varied += tilts[g].size() >= 2 ? 1 : 0;
    }
  EXPECT_EQ(varied, multi) << "every grain of 2+ pixels has 2+ tilts (jitter 1.5 deg)";
  // Thicknesses: D0 ± 5 nm, independent of the tilt (not eq. 1).
  double sum = 0, sum_sq = 0;
  for (float d : t.grain_thickness_nm) {
    sum += d;
    sum_sq += static_cast<double>(d) * d;
  }
  const double mean = sum / static_cast<double>(grains);
  const double sd = std::sqrt(sum_sq / static_cast<double>(grains) - mean * mean);
  EXPECT_NEAR(mean, 118.0, 1.0);
  EXPECT_NEAR(sd, 5.0, 0.75);
  EXPECT_EQ(t.text_attrs.at("model"), "grain");
}

TEST_F(SceneCli, NoiselessSixteenBitPixelsDecodeToTheForwardModelOfTheirTruth) {
  const double gain = 1.1, alpha = 20;
  for (const char* model : {"vgroove", "grain"}) {
    ASSERT_EQ(Scene(model, {"--width", "64", "--height", "48", "--bits", "16", "--noise", "0", "--gain", "1.1",
                            "--roughness", "20", "--model", model}),
              0)
        << err_.str();
    const SceneTruth t = Truth(model);
    const RgbImage image = Image(model);
    ASSERT_EQ(image.bits, 16);
    FacetModelConfig config;
    config.film = MaterialFromSpec("TiO2-Bodurov2016");
    config.substrate = MaterialFromSpec("Ti-Rakic1998-LD");
    config.grid = WavelengthGrid::Parse("380:780:5", "grid");
    const FacetFilmModel fm(config, LoadCieData());
    // Inverse camera bound: a code is within ½ of the encoded value, and
    // d(linear)/dV ≤ 2.4/1.055 on the sRGB curve; XYZ = 100 g M · linear
    // with |M| row sums ≤ 1.09 — plus float32 rounding of the truth.
    const double kQuantisationTolXyz = 100 * gain * 1.09 * (0.5 / 65535) * (2.4 / 1.055) + 1e-4;
    std::size_t compared = 0;
    std::vector<double> R(fm.grid().size());
    for (std::size_t i = 0; i < t.theta_m_deg.size(); ++i) {
      const double theta = DegToRad(t.theta_m_deg[i]);
      fm.Reflectance(t.thickness_nm[i], theta, R.data());
      const Vec3 xyz = fm.ReflectanceToXyzScaled(R.data(), LobeWeight(theta, alpha));
      const Vec3 linear = ModelXyzToLinearSrgb(xyz, gain);
      if (*std::min_element(linear.begin(), linear.end()) < 0 || *std::max_element(linear.begin(), linear.end()) > 1)
        continue;  // clipped by the camera: not invertible
      const Vec3 decoded_linear = {SrgbDecode16(image.rgb[3 * i]), SrgbDecode16(image.rgb[3 * i + 1]),
                                   SrgbDecode16(image.rgb[3 * i + 2])};
      const Vec3 decoded = Multiply(LinearSrgbToXyzMatrix(), decoded_linear);
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(decoded[c] * 100 * gain, xyz[c], kQuantisationTolXyz)
            << model << " pixel " << i << " channel " << c;
      ++compared;
    }
    // At these settings every pixel is inside the sRGB gamut, so all are
    // compared (at gain 0.7, α 25 about half exceed full scale and clip).
    EXPECT_EQ(compared, t.theta_m_deg.size()) << model;
  }
}

bool IsMultipleOf(double value, double step) {
  const double k = value / step;
  return std::abs(k - std::round(k)) < 1e-4;  // float32 µm values near 1 µm: ~1e-7 relative
}

TEST_F(SceneCli, HeightMapIsQuantisedAndItsStencilTiltsAreZeroOrAtLeast14Degrees) {
  ASSERT_EQ(Scene("h", {}), 0) << err_.str();  // the defaults: 256², 0.1 µm step, 200 nm pitch
  const HeightMap hm = Heights("h");
  ASSERT_EQ(hm.width, 256);
  for (float h : hm.height_nm) ASSERT_TRUE(IsMultipleOf(h / 1000.0, 0.1)) << h << " nm";
  const NormalMap nm = ComputeNormals(hm, 200.0);
  std::size_t finite = 0, zero = 0, below_step = 0;
  for (float tilt : nm.tilt_deg) {
    if (!std::isfinite(tilt)) continue;
    ++finite;
    zero += tilt == 0 ? 1 : 0;
    below_step += tilt > 0 && tilt < 14.0 ? 1 : 0;
  }
  // Observed (seed 1): 79% of the tilts are exactly 0°.
  EXPECT_GT(zero, finite / 5);
  // scene.h: at 0.1 µm / 200 nm the smallest non-zero stencil tilt is
  // atan(100 / 400) = 14.04°, so the paper's 5° peak cannot appear here.
  EXPECT_EQ(below_step, 0u);
  // ... but the unquantised macro field has both peaks.
  const SceneTruth t = Truth("h");
  const auto fraction = [&](double lo, double hi) {
    return static_cast<double>(std::count_if(t.macro_tilt_deg.begin(), t.macro_tilt_deg.end(),
                                             [&](float v) { return v >= lo && v < hi; })) /
           static_cast<double>(t.macro_tilt_deg.size());
  };
  // Observed (seed 1): 46% below 2°, 44% in 3–8°.
  EXPECT_GT(fraction(0, 2), 0.2);
  EXPECT_GT(fraction(3, 8), 0.2);
}

TEST_F(SceneCli, HeightMapTiltHasAFlatAndAFiveDegreePopulationAtAMicronPitch) {
  // At 1 µm pitch the 0.1 µm step allows stencil tilts of 2.9°, 4.0°, 5.7°, ...
  ASSERT_EQ(Scene("h", {"--pixel-size", "1000"}), 0) << err_.str();
  const HeightMap hm = Heights("h");
  for (float h : hm.height_nm) ASSERT_TRUE(IsMultipleOf(h / 1000.0, 0.1)) << h << " nm";
  const NormalMap nm = ComputeNormals(hm, 1000.0);
  std::size_t finite = 0, flat = 0, five = 0;
  for (float tilt : nm.tilt_deg) {
    if (!std::isfinite(tilt)) continue;
    ++finite;
    flat += tilt < 0.5 ? 1 : 0;
    five += tilt >= 3 && tilt <= 8 ? 1 : 0;
  }
  const double flat_fraction = static_cast<double>(flat) / static_cast<double>(finite);
  const double five_fraction = static_cast<double>(five) / static_cast<double>(finite);
  // Observed (seed 1): 34% below 0.5°, 41% in 3–8°.  (With --height-step 0.01
  // at 200 nm: 21% and 43%.)
  EXPECT_GT(flat_fraction, 0.20);
  EXPECT_GT(five_fraction, 0.10);
  RecordProperty("flat_fraction", std::to_string(flat_fraction));
  RecordProperty("five_degree_fraction", std::to_string(five_fraction));
}

TEST_F(SceneCli, NoShadowsOrSaturationByDefault) {
  ASSERT_EQ(Scene("d", {"--width", "128", "--height", "128"}), 0) << err_.str();
  const SceneTruth t = Truth("d");
  EXPECT_EQ(std::count(t.mask.begin(), t.mask.end(), kSceneMaskValid), static_cast<long>(t.mask.size()));
  const RgbImage image = Image("d");
  EXPECT_EQ(std::count(image.rgb.begin(), image.rgb.end(), 255), 0);
  EXPECT_NE(out_.str().find("masked_pixels: 0 (shadow 0, saturated 0)"), std::string::npos) << out_.str();
}

TEST_F(SceneCli, ShadowsAreDarkAndMaskedWhereTheMacroTiltIsSteep) {
  ASSERT_EQ(Scene("s", {"--width", "128", "--height", "128", "--shadows"}), 0) << err_.str();
  const SceneTruth t = Truth("s");
  const RgbImage image = Image("s");
  std::size_t shadows = 0;
  double shadow_max = 0, valid_sum = 0, valid = 0;
  for (std::size_t i = 0; i < t.mask.size(); ++i) {
    const int top = std::max({image.rgb[3 * i], image.rgb[3 * i + 1], image.rgb[3 * i + 2]});
    ASSERT_EQ(t.mask[i] == kSceneMaskShadow, t.macro_tilt_deg[i] > 20.0f) << "pixel " << i;
    if (t.mask[i] == kSceneMaskShadow) {
      ++shadows;
      shadow_max = std::max(shadow_max, static_cast<double>(top));
    } else {
      valid_sum += top;
      ++valid;
    }
  }
  // Observed: ~1.3% of the pixels (the default 2% of pits, walls at 30°).
  EXPECT_GT(shadows, t.mask.size() / 200);
  // Radiance × 0.02: linear ≤ 0.02 → code ≤ ~40 of 255 (plus noise).
  EXPECT_LT(shadow_max, 45);
  EXPECT_GT(valid_sum / valid, 150);
  EXPECT_EQ(t.number_attrs.at("shadow_pixels"), static_cast<double>(shadows));
}

TEST_F(SceneCli, DepartureOptionsOffByDefaultAndEachDoesWhatItSays) {
  // Off (the defaults written out) gives the same bits as without them.
  ASSERT_EQ(Scene("plain", {"--width", "64", "--height", "48"}), 0) << err_.str();
  ASSERT_EQ(Scene("off", {"--width", "64", "--height", "48", "--d0-gradient", "0", "--tilt-ramp", "0", "--vignetting",
                          "0", "--dust", "0", "--boundary-fraction", "0"}),
            0)
      << err_.str();
  EXPECT_EQ(Image("plain").rgb, Image("off").rgb);
  ExpectSameTruth(Truth("plain"), Truth("off"));
  const SceneTruth plain = Truth("plain");
  const double L = 200.0;
  // A D0 plane of 3 nm left to right: D − (D0 + L tan θm) is the plane,
  // (x + ½)/W − ½ times 3 nm, at every pixel; θm unchanged.
  ASSERT_EQ(Scene("plane", {"--width", "64", "--height", "48", "--d0-gradient", "3"}), 0) << err_.str();
  const SceneTruth plane = Truth("plane");
  EXPECT_EQ(plane.theta_m_deg, plain.theta_m_deg);
  for (std::size_t i = 0; i < plane.mask.size(); ++i) {
    const double x = static_cast<double>(i % 64);
    const double offset = 3.0 * ((x + 0.5) / 64 - 0.5);
    const double eq1 = 118.0 + L * std::tan(DegToRad(plane.theta_m_deg[i]));
    ASSERT_NEAR(plane.thickness_nm[i] - eq1, offset, 2e-4) << i;
  }
  // Vertical: the same along y.
  ASSERT_EQ(Scene("vplane", {"--width", "64", "--height", "48", "--d0-gradient", "3", "--d0-gradient-direction", "90"}),
            0);
  const SceneTruth vplane = Truth("vplane");
  for (std::size_t i = 0; i < vplane.mask.size(); ++i) {
    const double y = static_cast<double>(i / 64);
    const double eq1 = 118.0 + L * std::tan(DegToRad(vplane.theta_m_deg[i]));
    ASSERT_NEAR(vplane.thickness_nm[i] - eq1, 3.0 * ((y + 0.5) / 48 - 0.5), 2e-4) << i;
  }
  // A θm ramp of 4°: θm − θg = 4° (x̂) unless clamped, and D follows eq. 1.
  ASSERT_EQ(Scene("ramp", {"--width", "64", "--height", "48", "--tilt-ramp", "4"}), 0) << err_.str();
  const SceneTruth ramp = Truth("ramp");
  std::size_t unclamped = 0;
  for (std::size_t i = 0; i < ramp.mask.size(); ++i) {
    const double x = static_cast<double>(i % 64);
    const double shift = ramp.theta_m_deg[i] - plain.theta_m_deg[i];
    if (std::abs(shift - 4.0 * ((x + 0.5) / 64 - 0.5)) < 1e-4) ++unclamped;
    ASSERT_NEAR(ramp.thickness_nm[i], 118.0 + L * std::tan(DegToRad(ramp.theta_m_deg[i])), 2e-4) << i;
  }
  EXPECT_GT(unclamped, ramp.mask.size() * 9 / 10);
  // Vignetting 0.2 about an off-centre axis: the radiance factor 1 − v r²/r_c².
  ASSERT_EQ(Scene("vig", {"--width", "64", "--height", "48", "--vignetting", "0.2", "--vignetting-axis-x", "0.25"}), 0);
  const SceneTruth vig = Truth("vig");
  const double rc2 = 0.25 * (64.0 * 64 + 48.0 * 48);
  for (std::size_t i = 0; i < vig.mask.size(); ++i) {
    const double dx = static_cast<double>(i % 64) + 0.5 - 16.0, dy = static_cast<double>(i / 64) + 0.5 - 24.0;
    const double f = 1 - 0.2 * (dx * dx + dy * dy) / rc2;
    ASSERT_NEAR(vig.xyz_model[3 * i + 1] / plain.xyz_model[3 * i + 1], f, 1e-5) << i;
  }
  // Dust: about the fraction asked, grey (X:Y:Z of the white), mask 7; the
  // rest of the frame as before.
  ASSERT_EQ(Scene("dust", {"--width", "64", "--height", "48", "--dust", "0.05", "--dust-radius", "2"}), 0);
  const SceneTruth dust = Truth("dust");
  std::size_t dusty = 0;
  for (std::size_t i = 0; i < dust.mask.size(); ++i) {
    if (dust.mask[i] == kSceneMaskOutlier) {
      ++dusty;
      const double y = dust.xyz_model[3 * i + 1];
      ASSERT_NEAR(dust.xyz_model[3 * i] / y, 95.047 / 100.0, 0.01) << i;
      ASSERT_GE(y, 5.0 - 1e-3);
      ASSERT_LE(y, 50.0 + 1e-3);
    } else {
      ASSERT_EQ(dust.xyz_model[3 * i + 1], plain.xyz_model[3 * i + 1]) << i;
    }
  }
  // Overlapping discs cover a little less than the drawn area.
  EXPECT_GT(static_cast<double>(dusty), 0.025 * static_cast<double>(dust.mask.size()));
  EXPECT_LT(static_cast<double>(dusty), 0.06 * static_cast<double>(dust.mask.size()));
  EXPECT_EQ(dust.number_attrs.at("outlier_pixels"), static_cast<double>(dusty));
  // Every grain's boundary (fraction 1): a pixel is darkened (× 0.5) and
  // masked exactly when its right or lower neighbour is in another grain.
  ASSERT_EQ(Scene("edges", {"--width", "64", "--height", "48", "--boundary-fraction", "1"}), 0);
  const SceneTruth edges = Truth("edges");
  for (std::size_t i = 0; i < edges.mask.size(); ++i) {
    const std::size_t x = i % 64, y = i / 64;
    const bool boundary = (x + 1 < 64 && edges.grain_id[i + 1] != edges.grain_id[i]) ||
                          (y + 1 < 48 && edges.grain_id[i + 64] != edges.grain_id[i]);
    ASSERT_EQ(edges.mask[i] == kSceneMaskOutlier, boundary) << i;
    ASSERT_NEAR(edges.xyz_model[3 * i + 1], plain.xyz_model[3 * i + 1] * (boundary ? 0.5f : 1.0f), 1e-4) << i;
  }
}

TEST_F(SceneCli, SaturatedPixelsAreAtFullScaleAndMasked) {
  ASSERT_EQ(Scene("s", {"--width", "128", "--height", "128", "--saturate", "0.02", "--noise", "3"}), 0)
      << err_.str();
  const SceneTruth t = Truth("s");
  const RgbImage image = Image("s");
  std::size_t saturated = 0;
  for (std::size_t i = 0; i < t.mask.size(); ++i) {
    const bool full = image.rgb[3 * i] == 255 || image.rgb[3 * i + 1] == 255 || image.rgb[3 * i + 2] == 255;
    ASSERT_EQ(t.mask[i] == kSceneMaskSaturated, full) << "pixel " << i;
    saturated += full ? 1 : 0;
  }
  const double n = static_cast<double>(t.mask.size());
  // The brightest 2% are driven to 1.25 × full scale and stay there despite the noise.
  EXPECT_GE(static_cast<double>(saturated), 0.02 * n - 1);
  EXPECT_LE(static_cast<double>(saturated), 0.03 * n);
}

// A profile whose matrix has a negated row rendered a black (or clipped)
// image with exit 0: it is refused, naming the profile, and nothing is written.
TEST_F(SceneCli, AProfileWithANegatedMatrixRowIsRefusedNamingIt) {
  const std::string profile = Path("negated.json");
  std::ofstream(profile) << R"({"format": "filmcolor-camera-profile", "version": 1, "illuminant": "D65",
    "linearisation": {"curve": "srgb"},
    "matrix": [[-0.4124, -0.3576, -0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]})";
  EXPECT_EQ(Scene("neg", {"--width", "16", "--height", "16", "--camera", profile}), 1);
  const std::string e = err_.str();
  EXPECT_NE(e.find("--camera: " + profile + ": camera profile: white (signal 1 in every channel) maps to XYZ (-0.9505"),
            std::string::npos)
      << e;
  EXPECT_EQ(FileCount("neg"), 0u);
  // A profile that is the folder's own run.json (an output the run replaces) is refused before any work.
  fs::create_directories(dir_ / "own");
  const std::string manifest = Path("own/run.json");
  std::ofstream(manifest) << "{}";
  EXPECT_EQ(Scene("own", {"--width", "16", "--height", "16", "--camera", manifest}), 1);
  EXPECT_NE(err_.str().find("is the input --camera '" + manifest + "'"), std::string::npos) << err_.str();
  EXPECT_EQ(FileBytes(manifest), "{}");
}

TEST_F(SceneCli, WritesTheFilesTheAttributesAndASummary) {
  ASSERT_EQ(Scene("w", {"--width", "40", "--height", "30", "--seed", "12345678901234567890"}), 0) << err_.str();
  EXPECT_EQ(FileCount("w"), 4u);  // image.png, height.tiff, truth.h5 and run.json, whose run id truth.h5 records
  {
    const std::optional<RunManifest> m = ReadRunManifest(Path("w"));
    ASSERT_TRUE(m);
    EXPECT_EQ(m->files.size(), 3u);
    EXPECT_EQ(Truth("w").text_attrs.at("run_id"), m->run_id);
    EXPECT_EQ(RunFolderDisagreement(Path("w"), m->run_id), "");
  }
  const RgbImage image = Image("w");
  EXPECT_EQ(image.width, 40);
  EXPECT_EQ(image.height, 30);
  EXPECT_EQ(image.bits, 8);
  const SceneTruth t = Truth("w");
  EXPECT_EQ(t.seed, 12345678901234567890ull);
  for (const char* name : {"d0_nm", "roughness", "gain", "noise_dn", "seed", "bits", "facet_length_nm",
                           "grain_size_px", "tilt_centre_weight", "tilt_centre_sd_deg", "tilt_side_mean_deg",
                           "tilt_side_sd_deg", "tilt_positive_fraction", "tilt_uniform_max_deg",
                           "grain_tilt_max_deg", "tilt_uniform_half_width_deg", "thickness_sd_nm",
                           "pixel_tilt_jitter_deg", "pixel_size_nm", "height_step_um", "escape_cutoff_deg", "grains"})
    EXPECT_TRUE(t.number_attrs.count(name)) << name;
  for (const char* name : {"model", "tilt_distribution", "film", "substrate", "wavelengths", "command_line", "format"})
    EXPECT_TRUE(t.text_attrs.count(name)) << name;
  EXPECT_EQ(t.number_attrs.at("d0_nm"), 118.0);
  EXPECT_EQ(t.number_attrs.at("roughness"), 30.0);
  EXPECT_EQ(t.number_attrs.at("gain"), 0.8);
  EXPECT_EQ(t.number_attrs.at("bits"), 8.0);
  EXPECT_EQ(t.number_attrs.at("facet_length_nm"), 200.0);
  EXPECT_EQ(t.text_attrs.at("model"), "vgroove");
  EXPECT_EQ(t.text_attrs.at("film"), "builtin:TiO2-Bodurov2016");
  EXPECT_EQ(t.text_attrs.at("wavelengths"), "380:780:5");
  EXPECT_NE(t.text_attrs.at("command_line").find("--seed 12345678901234567890"), std::string::npos);
  for (const char* key : {"size: 40 x 30", "grains: ", "theta_m_deg: ", "thickness_nm: ", "masked_pixels: ",
                          "total_s: "})
    EXPECT_NE(out_.str().find(key), std::string::npos) << key << " in\n" << out_.str();
}

// Every option that ValidateSceneOptions checks: a value out of range is
// refused with the flag's name in front of the library's message (the
// library names the quantity, lutgen names the flag).
TEST_F(SceneCli, EveryCheckedOptionIsRefusedUnderItsFlag) {
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"--width", "0"},
      {"--height", "70000"},
      {"--d0", "-1"},
      {"--roughness", "-1"},
      {"--pixel-size", "0"},
      {"--correlation-length", "2000"},
      {"--slope-fraction", "1"},
      {"--slope-tilt", "81"},
      {"--slope-tilt-sd", "46"},
      {"--terrace-tilt", "46"},
      {"--pit-fraction", "1.5"},
      {"--pit-radius", "0.5"},
      {"--pit-tilt", "81"},
      {"--pit-tilt-sd", "46"},
      {"--height-step", "-0.1"},
      {"--grain-size", "0.5"},
      {"--tilt-centre-weight", "2"},
      {"--tilt-centre-sd", "46"},
      {"--tilt-side-mean", "46"},
      {"--tilt-side-sd", "46"},
      {"--tilt-positive-fraction", "2"},
      {"--tilt-uniform-max", "90"},
      {"--cutoff-margin", "46"},
      {"--thickness-sd", "-1"},
      {"--pixel-tilt-jitter", "46"},
      {"--gain", "0"},
      {"--noise", "-1"},
      {"--bits", "12"},
      {"--shadow-tilt", "90"},
      {"--shadow-factor", "2"},
      {"--saturate", "1"},
      {"--saturate-level", "1"},
      {"--max-memory", "0"},
      {"--d0-gradient", "101"},
      {"--d0-gradient-direction", "400"},
      {"--tilt-ramp", "21"},
      {"--vignetting", "0.95"},
      {"--vignetting-axis-x", "3"},
      {"--vignetting-axis-y", "-2"},
      {"--dust", "0.6"},
      {"--dust-radius", "0.1"},
      {"--boundary-fraction", "1.5"},
      {"--boundary-factor", "-0.5"},
  };
  for (const auto& [flag, value] : bad) {
    EXPECT_NE(Scene("bad", {flag, value}), 0) << flag;
    const std::string e = err_.str();
    EXPECT_EQ(e.rfind("lutgen: error: " + flag + ": expected ", 0), 0u) << flag << " " << value << ": " << e;
    EXPECT_NE(e.find("got " + value), std::string::npos) << flag << " " << value << ": " << e;
    EXPECT_EQ(FileCount("bad"), 0u) << flag;
  }
}

TEST_F(SceneCli, BadInputIsOneLineNonZeroAndWritesNothing) {
  const std::vector<std::vector<std::string>> cases = {
      {"--width", "0"},
      {"--width", "-5"},
      {"--height", "0"},
      {"--bits", "12"},
      {"--model", "flat"},
      {"--noise", "-1"},
      {"--grain-size", "0.5"},
      {"--tilt-positive-fraction", "1.5"},
      {"--tilt-positive-fraction", "-0.1"},
      {"--tilt-distribution", "gauss"},
      {"--tilt-uniform-max", "90"},
      {"--width", "4096", "--height", "4096", "--max-memory", "0.01"},
  };
  for (const auto& c : cases) {
    const int rc = Scene("bad", c);
    const std::string e = err_.str();
    std::string joined;
    for (const auto& a : c) joined += a + " ";
    EXPECT_NE(rc, 0) << joined;
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << joined << ": " << e;
    EXPECT_EQ(FileCount("bad"), 0u) << joined;
  }
  EXPECT_NE(err_.str().find("--max-memory"), std::string::npos) << err_.str();
  // The tilt options' messages name their flag.
  const std::vector<std::pair<std::vector<std::string>, std::string>> named = {
      {{"--tilt-positive-fraction", "1.5"}, "--tilt-positive-fraction"},
      {{"--tilt-distribution", "gauss"}, "--tilt-distribution"},
      {{"--tilt-uniform-max", "-1"}, "--tilt-uniform-max"},
  };
  for (const auto& [args, flag] : named) {
    EXPECT_NE(Scene("bad", args), 0) << flag;
    EXPECT_NE(err_.str().find(flag), std::string::npos) << err_.str();
    EXPECT_EQ(FileCount("bad"), 0u) << flag;
  }
  EXPECT_NE(err_.str().find("got -1"), std::string::npos) << err_.str();
  // The model's own checks (n0, L) and the cutoff margin, which only the
  // render can judge, are named by their flags too.
  const std::vector<std::pair<std::vector<std::string>, std::string>> model_named = {
      {{"--ambient-index", "0.5"}, "--ambient-index: expected a finite number within 1 .. 10, got '0.5'"},
      {{"--facet-length", "-1"}, "--facet-length: expected a finite length >= 0 nm, got -1.000000"},
      {{"--cutoff-margin", "11"}, "--cutoff-margin: 11 deg leaves no tilt inside the escape cutoff 10.725 deg"},
  };
  for (const auto& [args, message] : model_named) {
    EXPECT_NE(Scene("bad", args), 0) << message;
    EXPECT_NE(err_.str().find(message), std::string::npos) << err_.str();
    EXPECT_EQ(FileCount("bad"), 0u) << message;
  }
  // An output folder whose parent is missing.
  out_.str("");
  err_.str("");
  const int rc = RunLutgen({"lutgen", "scene", "--out", Path("missing/sub"), "--quiet"}, out_, err_);
  EXPECT_NE(rc, 0);
  const std::string e = err_.str();
  EXPECT_NE(e.find("--out: the parent folder"), std::string::npos) << e;
  EXPECT_NE(e.find("does not exist"), std::string::npos) << e;
  EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  EXPECT_FALSE(fs::exists(Path("missing")));
}

// --out names a folder that does not exist yet (in an existing parent): the
// scene creates it; a run that fails removes the folder it created, and a
// failing run into a folder with an earlier scene leaves that scene as it was.
TEST_F(SceneCli, OutCreatesItsFolderAndAFailedRunLeavesTheEarlierScene) {
  const std::vector<std::string> small = {"lutgen", "scene", "--quiet", "--width", "24", "--height", "16"};
  std::vector<std::string> args = small;
  args.insert(args.end(), {"--out", Path("new")});
  ASSERT_EQ(RunLutgen(args, out_, err_), 0) << err_.str();
  EXPECT_EQ(FileCount("new"), 4u);
  const SceneTruth before = Truth("new");
  // A failure the render finds (the cutoff margin leaves no tilt), after the folder exists.
  args = small;
  args.insert(args.end(), {"--out", Path("fresh"), "--cutoff-margin", "11"});
  EXPECT_NE(RunLutgen(args, out_, err_), 0);
  EXPECT_FALSE(fs::exists(Path("fresh"))) << "a failed run removes the folder it created";
  args = small;
  args.insert(args.end(), {"--out", Path("new"), "--cutoff-margin", "11", "--seed", "9"});
  EXPECT_NE(RunLutgen(args, out_, err_), 0);
  EXPECT_EQ(FileCount("new"), 4u);
  ExpectSameTruth(before, Truth("new"));
}

TEST_F(SceneCli, ALiveRunsFolderAndAFullDiskAreRefusedAndTheUsersOwnFilesKept) {
  const std::vector<std::string> small = {"lutgen", "scene", "--quiet", "--width", "24", "--height", "16", "--out",
                                          Path("s")};
  fs::create_directories(Path("s"));
  { std::ofstream(Path("s/notes.txt")) << "the user's own\n"; }
  ASSERT_EQ(RunLutgen(small, out_, err_), 0) << err_.str();
  EXPECT_TRUE(fs::exists(Path("s/notes.txt")));  // a run replaces its own files only
  const SceneTruth before = Truth("s");
  {
    const RunLock live(Path("s"), "--out", "the-other-run");  // as a run in another process would hold it
    std::vector<std::string> again = small;
    again.insert(again.end(), {"--seed", "9"});
    EXPECT_EQ(RunLutgen(again, out_, err_), 1);
    EXPECT_NE(err_.str().find("a run is writing there"), std::string::npos) << err_.str();
    EXPECT_NE(err_.str().find("run id the-other-run"), std::string::npos) << err_.str();
  }
  ExpectSameTruth(before, Truth("s"));
  // No room for the files: refused before the render, the folder not created.
  free_space_faults::SetAvailableBytes(4096);
  std::vector<std::string> full = small;
  full.back() = Path("full");
  EXPECT_EQ(RunLutgen(full, out_, err_), 1);
  free_space_faults::SetAvailableBytes(std::nullopt);
  EXPECT_NE(err_.str().find("has 4096 bytes free"), std::string::npos) << err_.str();
  EXPECT_FALSE(fs::exists(Path("full")));
  EXPECT_TRUE(fs::exists(Path("s/notes.txt")));
}

// ---- Building blocks -------------------------------------------------------

TEST(SceneBuildingBlocks, DistanceTransformMatchesBruteForce) {
  const int W = 37, H = 23;
  SerialRandom rng(5);
  std::vector<std::uint8_t> inside(static_cast<std::size_t>(W * H));
  for (auto& v : inside) v = rng.Uniform() < 0.85 ? 1 : 0;
  const std::vector<float> d = DistanceToOutside(W, H, inside);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      double best = std::numeric_limits<double>::infinity();
      for (int yy = 0; yy < H; ++yy)
        for (int xx = 0; xx < W; ++xx)
          if (!inside[static_cast<std::size_t>(yy * W + xx)]) best = std::min(best, std::hypot(xx - x, yy - y));
      ASSERT_NEAR(d[static_cast<std::size_t>(y * W + x)], best, 1e-5) << x << "," << y;
    }
  // No outside pixel at all: +inf everywhere.
  const std::vector<float> none = DistanceToOutside(4, 3, std::vector<std::uint8_t>(12, 1));
  for (float v : none) EXPECT_TRUE(std::isinf(v));
}

TEST(SceneBuildingBlocks, CounterNormalIsAPureFunctionWithUnitMoments) {
  EXPECT_EQ(CounterNormal(42, 1000), CounterNormal(42, 1000));
  EXPECT_NE(CounterNormal(42, 1000), CounterNormal(43, 1000));
  double sum = 0, sum_sq = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double z = CounterNormal(7, static_cast<std::uint64_t>(i));
    sum += z;
    sum_sq += z * z;
  }
  // Standard errors: mean 1/sqrt(n) = 0.0022, variance sqrt(2/n) = 0.0032.
  EXPECT_NEAR(sum / n, 0.0, 0.01);
  EXPECT_NEAR(sum_sq / n, 1.0, 0.015);
  for (int i = 0; i < 1000; ++i) {
    const double u = CounterUniform(9, static_cast<std::uint64_t>(i));
    ASSERT_GT(u, 0.0);
    ASSERT_LT(u, 1.0);
  }
}

TEST(SceneBuildingBlocks, SmoothRandomFieldIsNormalisedAndCorrelated) {
  SerialRandom rng(3);
  const int W = 200, H = 150;
  const std::vector<float> f = SmoothRandomField(W, H, 6.0, rng);
  double sum = 0, sum_sq = 0, lag = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double v = f[static_cast<std::size_t>(y * W + x)];
      sum += v;
      sum_sq += v * v;
      if (x + 1 < W) lag += v * f[static_cast<std::size_t>(y * W + x + 1)];
    }
  const double n = W * H;
  EXPECT_NEAR(sum / n, 0.0, 1e-6);
  EXPECT_NEAR(sum_sq / n, 1.0, 1e-5);
  // Gaussian filter σ = 6 px: correlation at lag 1 is exp(−1/(4σ²)) ≈ 0.993.
  EXPECT_GT(lag / (H * (W - 1)), 0.97);
}

TEST(SceneBuildingBlocks, LinearSrgbOfThePerfectWhiteIsOne) {
  const Vec3 lin = ModelXyzToLinearSrgb(SrgbWhiteXyz(), 1.0);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(lin[c], 1.0, 1e-12) << c;
  EXPECT_THROW(ParseSceneModel("flat", "--model"), InputError);
  EXPECT_EQ(ParseSceneModel("grain", "--model"), SceneModel::kGrain);
}

TEST(SceneBuildingBlocks, TiltOptionsAreValidatedWithTheirQuantityNamed) {
  EXPECT_EQ(ParseTiltDistribution("uniform", "--tilt-distribution"), TiltDistribution::kUniform);
  EXPECT_EQ(ParseTiltDistribution("mixture", "--tilt-distribution"), TiltDistribution::kMixture);
  EXPECT_STREQ(TiltDistributionName(TiltDistribution::kUniform), "uniform");
  EXPECT_STREQ(TiltDistributionName(TiltDistribution::kMixture), "mixture");
  const auto message = [](auto&& call) {
    try {
      call();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string gauss = message([] { ParseTiltDistribution("gauss", "--tilt-distribution"); });
  EXPECT_NE(gauss.find("--tilt-distribution"), std::string::npos) << gauss;
  EXPECT_NE(gauss.find("'gauss'"), std::string::npos) << gauss;
  // The library names the quantity (the command line adds the flag:
  // SceneCli.EveryCheckedOptionIsRefusedUnderItsFlag).
  const auto quantity = [](const SceneOptions& o) {
    try {
      ValidateSceneOptions(o);
    } catch (const QuantityError& e) {
      return e.quantity();
    }
    return std::string("(accepted)");
  };
  for (const double f : {1.5, -0.01, std::numeric_limits<double>::quiet_NaN()}) {
    SceneOptions o;
    o.tilt_positive_fraction = f;
    EXPECT_EQ(quantity(o), scene_quantity::kTiltPositiveFraction) << f;
    const std::string e = message([&] { ValidateSceneOptions(o); });
    EXPECT_EQ(e.rfind("tilt positive fraction f: expected a fraction in [0, 1], got ", 0), 0u) << f << ": " << e;
  }
  for (const double m : {-1.0, 89.5, std::numeric_limits<double>::infinity()}) {
    SceneOptions o;
    o.tilt_uniform_max_deg = m;
    EXPECT_EQ(quantity(o), scene_quantity::kTiltUniformMax) << m;
  }
  SceneOptions ends;
  ends.tilt_positive_fraction = 0;
  EXPECT_NO_THROW(ValidateSceneOptions(ends));
  ends.tilt_positive_fraction = 1;
  ends.tilt_uniform_max_deg = 89;
  EXPECT_NO_THROW(ValidateSceneOptions(ends));
}

}  // namespace
}  // namespace filmcolor
