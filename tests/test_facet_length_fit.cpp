// `invert --fit facet-length` (invert/facet_length_fit.h) on scenes rendered
// with another facet length than the table's: the profile in L recovers the
// true globals at the true L (the model rebuilt at each L is the scene's own
// model there), the interval holds the true L, the default identifiability
// level flags L as not identifiable and keeps the table's L, and where L is
// declared identifiable (a lower level) the solve uses it and the θm scale
// comes out right.  The options' refusals.  --tilt-scale-from-height on a
// frame whose height map sees the colour's facets, and its refusals.
#include "invert/facet_length_fit.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <algorithm>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "common/colour/colour.h"
#include "common/core/errors.h"
#include "common/core/units.h"
#include "common/io/image_io.h"
#include "common/io/cie_files.h"
#include "common/io/table_io.h"
#include "common/optics/facet_model.h"
#include "common/table/table_generator.h"
#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

using filmcolor_test::TempDir;

TEST(FacetLengthFit, OptionsOutOfRangeAndATableWithoutAFacetLengthAreRefused) {
  FacetLengthFitOptions o;
  EXPECT_NO_THROW(CheckFacetLengthFitOptions(o, 200));
  EXPECT_THROW(CheckFacetLengthFitOptions(o, 0), QuantityError);  // a grain-mode table: no eq. 1
  o.lo_nm = 300;
  o.hi_nm = 250;
  EXPECT_THROW(CheckFacetLengthFitOptions(o, 200), QuantityError);
  o.lo_nm = 100;
  o.hi_nm = 400;
  o.points = 4;
  EXPECT_THROW(CheckFacetLengthFitOptions(o, 200), QuantityError);
  o.points = 5;
  EXPECT_NO_THROW(CheckFacetLengthFitOptions(o, 200));
}

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(std::round((a + step * i) * 1e9) / 1e9);
  return v;
}

const FacetFilmModel& ModelAt(double facet_length_nm) {
  static const CieData cie = LoadCieData();
  static const FacetFilmModel m150 = [] {
    FacetModelConfig c = DefaultFacetModelConfig();
    c.facet_length_nm = 150;
    return FacetFilmModel(c, cie);
  }();
  static const FacetFilmModel m200(DefaultFacetModelConfig(), cie);
  return facet_length_nm == 150 ? m150 : m200;
}

class FacetLengthFrames : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = std::filesystem::temp_directory_path() / ("fc_facet_length_" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    table_ = (dir_ / "table.h5").string();
    TableSpec spec;  // made for L = 200 nm, α up to 60 (the L = 200 answer to an L = 150 frame is α ≈ 53)
    spec.axes.d0_nm = Range(106, 130, 0.5);
    spec.axes.theta_m_deg = Range(-10.5, 10.5, 0.1);
    spec.axes.roughness = Range(10, 60, 2);
    Table t = GenerateTable(ModelAt(200), spec);
    t.text_attrs["film"] = t.film.id;
    WriteTableHdf5(t, table_);
  }
  static void TearDownTestSuite() { std::filesystem::remove_all(dir_); }
  // A 128² 8-bit frame of 1 DN (D0 118, α 30, g 0.8) with facets 150 nm long.
  InversionResult Run(const SceneOptions& so, const std::function<void(InversionOptions&)>& adjust) {
    scene_ = RenderScene(ModelAt(150), so);
    WriteSceneFiles(scene_, so, SceneProvenance{}, tmp_.str());
    InversionFiles files;
    files.image = tmp_ / "image.png";
    files.table = table_;
    InversionOptions o;
    if (adjust) adjust(o);
    return InvertFiles(files, o);
  }
  double ThetaRmsError(const InversionResult& r) const {
    double ss = 0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < r.mask.size(); ++i)
      if (r.mask[i] == kMaskValid && scene_.mask[i] == kSceneMaskValid) {
        const double e = r.theta_m_deg[i] - scene_.theta_m_deg[i];
        ss += e * e;
        ++n;
      }
    return n ? std::sqrt(ss / static_cast<double>(n)) : NAN;
  }
  static std::filesystem::path dir_;
  static std::string table_;
  TempDir tmp_;
  Scene scene_;
};
std::filesystem::path FacetLengthFrames::dir_;
std::string FacetLengthFrames::table_;

// L on 75 · 4^(k/8): 150 is a grid point, 200 replaces 212.1.
void FitL(InversionOptions& o) {
  o.fit_facet_length = true;
  o.facet_length.lo_nm = 75;
  o.facet_length.hi_nm = 300;
  o.facet_length.points = 9;
}

TEST_F(FacetLengthFrames, AnotherLengthIsFlaggedNotIdentifiableWithTheTrueLengthInsideItsInterval) {
  SceneOptions so;
  so.width = so.height = 128;
  so.seed = 3;
  so.gain = 0.8;
  const InversionResult plain = Run(so, {});
  const InversionResult r = Run(so, FitL);
  ASSERT_TRUE(r.facet_length_fit.has_value());
  const FacetLengthFit& f = *r.facet_length_fit;
  EXPECT_EQ(f.assumed_nm, 200);
  // The grid: 150 and 200 among its points.
  std::size_t at150 = f.length_nm.size(), at200 = f.length_nm.size();
  for (std::size_t k = 0; k < f.length_nm.size(); ++k) {
    if (std::abs(f.length_nm[k] - 150) < 1e-9) at150 = k;
    if (f.length_nm[k] == 200) at200 = k;
  }
  ASSERT_LT(at150, f.length_nm.size());
  ASSERT_LT(at200, f.length_nm.size());
  // At the scene's own L the rebuilt model is the scene's: its globals.
  EXPECT_NEAR(f.d0_nm[at150], 118, 0.15);
  EXPECT_NEAR(f.roughness[at150], 30, 1.5);
  EXPECT_NEAR(f.gain[at150], 0.8, 0.003);
  // At the table's L the profile point is the ordinary fit's optimum (α ≈ 53).
  ASSERT_TRUE(plain.joint_fit.has_value());
  EXPECT_NEAR(f.roughness[at200], plain.joint_fit->roughness, 0.5);
  EXPECT_GT(f.roughness[at200], 45);
  // The interval holds 150; the rise stays below the identifiability level
  // up to where α reaches its axis' end: not identifiable, the table's L kept.
  EXPECT_LE(f.lo_nm, 150);
  EXPECT_GE(f.hi_nm, 150);
  EXPECT_FALSE(f.identifiable);
  EXPECT_EQ(f.used_nm, 200);
  EXPECT_NEAR(r.joint_fit->roughness, plain.joint_fit->roughness, 0.5);
}

TEST_F(FacetLengthFrames, WhereTheLengthIsIdentifiableTheSolveUsesItAndTheTiltScaleIsRight) {
  SceneOptions so;
  so.width = so.height = 128;
  so.seed = 3;
  so.gain = 0.8;
  const InversionResult plain = Run(so, {});
  const double plain_error = ThetaRmsError(plain);
  // A range where α stays inside its axis and a level below the rises seen.
  const InversionResult r = Run(so, [](InversionOptions& o) {
    FitL(o);
    o.facet_length.lo_nm = 100;
    o.facet_length.hi_nm = 220;
    o.joint.identifiable_de = 2e-4;
  });
  ASSERT_TRUE(r.facet_length_fit.has_value());
  const FacetLengthFit& f = *r.facet_length_fit;
  ASSERT_TRUE(f.identifiable) << f.identifiable_lo_nm << " " << f.identifiable_hi_nm;
  EXPECT_EQ(f.used_nm, f.best_nm);
  EXPECT_NEAR(f.best_nm, 150, 10);
  // θm at the table's L is scaled by about 150/200: its error is a quarter
  // of the tilts; at the fitted L it is the noise's.
  EXPECT_GT(plain_error, 0.5);
  EXPECT_LT(ThetaRmsError(r), 0.25 * plain_error);
  EXPECT_NEAR(r.joint_fit->roughness, 30, 4);
  EXPECT_NEAR(r.joint_fit->d0_nm, 118, 0.3);
}

// A frame whose colour and height map see the same facets: θm varies along
// x as the map's tilt does, θm(x) = atan(k (x − x_c)) on a cylinder of height
// h = p k (x − x_c)² / 2 (its 5-point stencil gives exactly that tilt), the
// colours rendered at L = 150 nm on 16 bits with 2 codes of noise.
struct RampFrame {
  std::string image, heights;
  std::vector<double> theta_m_deg;  // per pixel, the truth
  InversionFiles Files(const std::string& table) const {
    InversionFiles files;
    files.image = image;
    files.height = heights;
    files.table = table;
    return files;
  }
};
// With map_across, the cylinder runs the other way (its tilt varies in y):
// a map that does not see the colour's facets.
RampFrame WriteRampFrame(const TempDir& dir, double height_step_nm, bool map_across = false) {
  constexpr int W = 160, H = 96;
  constexpr double kPitchNm = 200, kGain = 0.8;
  const double k = std::tan(DegToRad(8.0)) / (0.5 * W), xc = 0.5 * (W - 1);
  TableSpec spec;
  spec.axes.d0_nm = {118};
  spec.axes.theta_m_deg = Range(-10, 10, 0.01);
  spec.axes.roughness = {30};
  const Table colours = GenerateTable(ModelAt(150), spec);
  RampFrame f;
  RgbImage img;
  img.width = W;
  img.height = H;
  img.bits = 16;
  std::vector<float> height_um(static_cast<std::size_t>(W) * H);
  std::mt19937_64 rng(17);
  std::normal_distribution<double> noise(0, 2.0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double u = k * (x - xc), theta = RadToDeg(std::atan(u));
      const std::size_t it = static_cast<std::size_t>(std::lround((theta + 10) / 0.01));
      f.theta_m_deg.push_back(colours.axes.theta_m_deg[it]);
      for (double v : filmcolor_test::ModelXyzToLinearRgb(filmcolor_test::NodeXyz(colours, it), kGain))
        img.rgb.push_back(static_cast<std::uint16_t>(
            std::clamp(std::round(SrgbEncode16(v) + noise(rng)), 0.0, 65535.0)));
      const double r = map_across ? (y - 0.5 * (H - 1)) * W / H : x - xc;
      double h = kPitchNm * 0.5 * k * r * r;
      if (height_step_nm > 0) h = height_step_nm * std::round(h / height_step_nm);
      height_um[static_cast<std::size_t>(y) * W + x] = static_cast<float>(h / 1000);
    }
  f.image = dir / "ramp.png";
  f.heights = dir / "ramp_height.tiff";
  WriteRgbPng(f.image, img);
  WriteFloatTiff(f.heights, W, H, height_um);
  return f;
}

double RampThetaRmsError(const InversionResult& r, const RampFrame& f) {
  double ss = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < r.mask.size(); ++i)
    if (r.mask[i] == kMaskValid) {
      const double e = r.theta_m_deg[i] - f.theta_m_deg[i];
      ss += e * e;
      ++n;
    }
  return n > 1000 ? std::sqrt(ss / static_cast<double>(n)) : NAN;
}

TEST_F(FacetLengthFrames, TheTiltScaleFromTheHeightMapSetsTheFacetLengthWhereTheMapSeesTheSameFacets) {
  const RampFrame f = WriteRampFrame(tmp_, 0);
  const InversionFiles files = f.Files(table_);
  const InversionResult plain = InvertFiles(files, InversionOptions{});
  ASSERT_TRUE(plain.tilt_scale.has_value());
  EXPECT_TRUE(plain.tilt_scale->map_resolves_tilts);
  EXPECT_NEAR(plain.tilt_scale->ratio, 0.75, 0.05);  // θm scaled by 150/200 at the table's L
  EXPECT_GT(plain.tilt_scale->correlation, 0.9);     // the map sees the colour's facets
  EXPECT_EQ(plain.used_facet_length_nm, 200);
  InversionOptions o;
  o.tilt_scale_from_height = true;
  const InversionResult r = InvertFiles(files, o);
  ASSERT_TRUE(r.tilt_scale_first_pass.has_value());
  const auto first_pass = std::find_if(r.timings_s.begin(), r.timings_s.end(),
                                       [](const auto& t) { return t.first == "tilt_scale_first_pass"; });
  ASSERT_NE(first_pass, r.timings_s.end());  // the first run's time is accounted for
  EXPECT_GT(first_pass->second, 0.0);
  EXPECT_DOUBLE_EQ(r.tilt_scale_first_pass->ratio, plain.tilt_scale->ratio);
  EXPECT_DOUBLE_EQ(r.used_facet_length_nm, 200 * plain.tilt_scale->ratio);
  EXPECT_NEAR(r.used_facet_length_nm, 150, 8);
  EXPECT_EQ(r.facet_length_nm, 200);  // the table's, as stated
  ASSERT_TRUE(r.tilt_scale.has_value());
  EXPECT_NEAR(r.tilt_scale->ratio, 1.0, 0.05);  // at the new L the scales agree
  const double plain_error = RampThetaRmsError(plain, f), error = RampThetaRmsError(r, f);
  EXPECT_GT(plain_error, 0.5);
  EXPECT_LT(error, 0.25 * plain_error);
  EXPECT_GT(plain.joint_fit->roughness, 45);  // α ≈ 53 at the table's L, the scene's 30 at its own
  EXPECT_NEAR(r.joint_fit->roughness, 30, 2);
  EXPECT_NEAR(r.joint_fit->d0_nm, 118, 0.3);
  // The same L given directly.
  InversionOptions given;
  given.facet_length_nm = r.used_facet_length_nm;
  const InversionResult g = InvertFiles(files, given);
  EXPECT_EQ(g.used_facet_length_nm, r.used_facet_length_nm);
  EXPECT_EQ(g.theta_m_deg, r.theta_m_deg);
}

TEST_F(FacetLengthFrames, TheTiltScaleFromTheHeightMapIsRefusedWhereTheMapCannotTellTheTilts) {
  // 0.1 µm steps at 200 nm: the map's smallest tilt is 14°, above its RMS.
  const RampFrame f = WriteRampFrame(tmp_, 100);
  InversionFiles files = f.Files(table_);
  InversionOptions o;
  o.tilt_scale_from_height = true;
  try {
    InvertFiles(files, o);
    ADD_FAILURE() << "expected a refusal";
  } catch (const QuantityError& e) {
    EXPECT_NE(std::string(e.what()).find("tilt resolution"), std::string::npos) << e.what();
  }
  // A map whose tilts do not follow the colour's (the cylinder across):
  // the correlation says so, whatever the ratio.
  const RampFrame across = WriteRampFrame(tmp_, 0, true);
  try {
    InvertFiles(across.Files(table_), o);
    ADD_FAILURE() << "expected a refusal";
  } catch (const QuantityError& e) {
    EXPECT_NE(std::string(e.what()).find("correlation"), std::string::npos) << e.what();
  }
  files.height.clear();  // no map at all
  EXPECT_THROW(InvertFiles(files, o), QuantityError);
  files.height = f.heights;
  o.fit_facet_length = true;  // one source of L at a time
  EXPECT_THROW(InvertFiles(files, o), QuantityError);
  InversionOptions bad;
  bad.facet_length_nm = -5;
  EXPECT_THROW(InvertFiles(files, bad), QuantityError);
}

TEST_F(FacetLengthFrames, TheFitNeedsThePaperModesJointFitAndNoOtherExtraGlobal) {
  SceneOptions so;
  so.width = so.height = 32;
  for (const auto& change : std::vector<std::function<void(InversionOptions&)>>{
           [](InversionOptions& o) { o.mode = InversionMode::kFree; },
           [](InversionOptions& o) { o.d0_method = InversionOptions::D0Method::kSweep; },
           [](InversionOptions& o) { o.fit_film_index = true; }}) {
    EXPECT_THROW(Run(so,
                     [&](InversionOptions& o) {
                       FitL(o);
                       change(o);
                     }),
                 QuantityError);
  }
}

}  // namespace
}  // namespace filmcolor
