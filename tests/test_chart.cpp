// Tests of common/chart: the Lab → 8-bit sRGB conversion against an
// independent computation with the sRGB matrix of
// tests/data/colour/SOURCES.md ("Derived here"), the microfacet chart
// (Fig. 4.1) of a synthetic table read back with cv::imread, and the principle
// chart (Fig. 2.5) of a constant-index film.
#include "lutgen/chart.h"

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "common/colour/cie_data.h"
#include "common/io/cie_files.h"
#include "common/core/errors.h"
#include "common/optics/facet_model.h"
#include "common/optics/material.h"
#include "common/table/table.h"
#include "tests/png_test_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

// One sRGB code value: the README matrix is given to 10 decimals, the
// library's is computed in double precision, so rounding may differ by one.
constexpr int kCodeTol = 1;

// D65 white as computed from the CIE tables at 380–780 nm, 5 nm
// (tests/data/colour/SOURCES.md): the table white the library uses.
const Vec3 kTableWhite = {95.0430, 100.0, 108.8801};

// Independent XYZ (0–1) → 8-bit sRGB with the README's "Derived here"
// XYZ → sRGB matrix and the IEC 61966-2-1 encoding written out again.
std::array<int, 3> ReferenceSrgb8(const Vec3& xyz1) {
  const double m[3][3] = {{3.2409699419, -1.5373831776, -0.4986107603},
                          {-0.9692436363, 1.8759675015, 0.0415550574},
                          {0.0556300797, -0.2039769589, 1.0569715142}};
  std::array<int, 3> out{};
  for (int r = 0; r < 3; ++r) {
    double lin = m[r][0] * xyz1[0] + m[r][1] * xyz1[1] + m[r][2] * xyz1[2];
    lin = std::min(1.0, std::max(0.0, lin));
    const double v = lin <= 0.0031308 ? 12.92 * lin : 1.055 * std::pow(lin, 1 / 2.4) - 0.055;
    out[static_cast<std::size_t>(r)] = static_cast<int>(std::lround(v * 255));
  }
  return out;
}

TEST(LabToSrgb8, WhiteIsFullScale) {
  // L* = 100, a* = b* = 0 is the white itself; sRGB's D65 differs from the
  // table's by < 1e-4 in x, y, far below one code.
  const auto c = LabToSrgb8({100, 0, 0}, kTableWhite);
  EXPECT_EQ(c[0], 255);
  EXPECT_EQ(c[1], 255);
  EXPECT_EQ(c[2], 255);
  const auto d = LabToSrgb8({100, 0, 0}, SrgbWhiteXyz());
  EXPECT_EQ(d[0], 255);
  EXPECT_EQ(d[1], 255);
  EXPECT_EQ(d[2], 255);
}

TEST(LabToSrgb8, BlackIsZero) {
  const auto c = LabToSrgb8({0, 0, 0}, kTableWhite);
  EXPECT_EQ(c[0], 0);
  EXPECT_EQ(c[1], 0);
  EXPECT_EQ(c[2], 0);
}

TEST(LabToSrgb8, KnownColourMatchesReadmeMatrix) {
  // colour-science's worked value (README §2): XYZ (0.20654008, 0.12197225,
  // 0.05136952) ↔ Lab (41.5278752, 52.6385830, 26.9231792) for white D65
  // (0.3127, 0.3290); with the derived matrix the encoded sRGB is
  // (0.7057765, 0.1923229, 0.2235045) → codes (180, 49, 57).
  const Vec3 lab = {41.5278752, 52.6385830, 26.9231792};
  const auto c = LabToSrgb8(lab, SrgbWhiteXyz());
  const auto ref = ReferenceSrgb8({0.20654008, 0.12197225, 0.05136952});
  EXPECT_EQ(ref[0], 180);
  EXPECT_EQ(ref[1], 49);
  EXPECT_EQ(ref[2], 57);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(c[k], ref[k], kCodeTol) << "channel " << k;
}

TEST(LabToSrgb8, TableWhiteColoursMatchReadmeMatrix) {
  // A spread of in- and out-of-gamut Lab colours relative to the table white;
  // the reference goes Lab → XYZ by the CIE formula written out here.
  const double kDelta = 6.0 / 29.0;
  auto finv = [&](double f) { return f > kDelta ? f * f * f : 3 * kDelta * kDelta * (f - 4.0 / 29.0); };
  const std::vector<Vec3> labs = {{50, 0, 0}, {60, 40, -30}, {30, -20, 45}, {80, 10, 70}, {5, 2, -3}, {90, -90, 0}};
  for (const Vec3& lab : labs) {
    const double fy = (lab[0] + 16) / 116, fx = fy + lab[1] / 500, fz = fy - lab[2] / 200;
    const Vec3 xyz1 = {kTableWhite[0] / 100 * finv(fx), finv(fy), kTableWhite[2] / 100 * finv(fz)};
    const auto ref = ReferenceSrgb8(xyz1);
    const auto c = LabToSrgb8(lab, kTableWhite);
    for (std::size_t k = 0; k < 3; ++k)
      EXPECT_NEAR(c[k], ref[k], kCodeTol) << "Lab (" << lab[0] << ", " << lab[1] << ", " << lab[2] << ") channel " << k;
  }
}

TEST(NiceTicks, RoundValues) {
  EXPECT_EQ(NiceTicks(-12, 12, 7), (std::vector<double>{-10, -5, 0, 5, 10}));
  EXPECT_EQ(NiceTicks(0, 400, 9), (std::vector<double>{0, 50, 100, 150, 200, 250, 300, 350, 400}));
  EXPECT_EQ(NiceTicks(3, 3, 5), (std::vector<double>{3}));
  const std::vector<double> t = NiceTicks(116, 121, 11);
  ASSERT_EQ(t.size(), 11u);
  EXPECT_NEAR(t.front(), 116, 1e-9);
  EXPECT_NEAR(t[1], 116.5, 1e-9);
  EXPECT_EQ(FormatTick(116.5, 0.5), "116.5");
  EXPECT_EQ(FormatTick(120, 20), "120");
  EXPECT_EQ(FormatTick(-1e-17, 0.5), "0.0");
  EXPECT_EQ(FormatTick(2.5, 0.25), "2.50");
}

using filmcolor_test::ReadPng;

// A scratch folder, removed afterwards.
class ChartFiles : public filmcolor_test::PngFilesTest {
 protected:
  ChartFiles() : PngFilesTest("chart") {}
};

// 5 D0 × 7 θm × 2 α, a different in-gamut colour per node, a few invalid.
Table SyntheticTable() {
  Table t;
  t.axes.d0_nm = {100, 105, 110, 115, 120};
  t.axes.theta_m_deg = {-9, -6, -3, 0, 3, 6, 9};
  t.axes.roughness = {0, 30};
  const std::size_t n = t.axes.NodeCount();
  t.lab.resize(3 * n);
  t.xyz.resize(3 * n);
  t.valid.assign(n, 1);
  t.flags.assign(n, 0);
  for (std::size_t i = 0; i < t.axes.nD0(); ++i)
    for (std::size_t j = 0; j < t.axes.nTheta(); ++j)
      for (std::size_t k = 0; k < t.axes.nAlpha(); ++k) {
        const std::size_t node = t.NodeIndex(i, j, k);
        t.lab[3 * node] = static_cast<float>(35 + 8 * i + 10 * k);
        t.lab[3 * node + 1] = static_cast<float>(-30 + 9 * static_cast<double>(j));
        t.lab[3 * node + 2] = static_cast<float>(20 + 5 * i);  // never 0: no node is grey
      }
  // Invalid nodes of α index 1 (and one of α index 0 that must not matter).
  for (auto [i, j] : {std::pair<std::size_t, std::size_t>{0, 0}, {2, 3}, {4, 6}}) {
    t.valid[t.NodeIndex(i, j, 1)] = 0;
    t.flags[t.NodeIndex(i, j, 1)] = kNodeBeyondCutoff;
  }
  t.valid[t.NodeIndex(1, 1, 0)] = 0;
  t.white_xyz[0] = kTableWhite[0];
  t.white_xyz[1] = kTableWhite[1];
  t.white_xyz[2] = kTableWhite[2];
  t.text_attrs["film"] = "builtin:TiO2-Bodurov2016";
  t.text_attrs["substrate"] = "builtin:Ti-Rakic1998-LD";
  return t;
}

::testing::AssertionResult PixelIs(const cv::Mat& img, int x, int y, const std::array<std::uint8_t, 3>& rgb) {
  const cv::Vec3b p = img.at<cv::Vec3b>(y, x);  // BGR
  if (p[2] == rgb[0] && p[1] == rgb[1] && p[0] == rgb[2]) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "pixel (" << x << ", " << y << ") is RGB (" << int(p[2]) << ", "
                                       << int(p[1]) << ", " << int(p[0]) << "), expected (" << int(rgb[0]) << ", "
                                       << int(rgb[1]) << ", " << int(rgb[2]) << ")";
}

TEST_F(ChartFiles, MicrofacetChartShowsEachNodeColour) {
  const Table t = SyntheticTable();
  const std::string path = Path("fig41.png");
  const std::size_t ia = 1;
  WriteMicrofacetChartPng(t, ia, path);
  EXPECT_EQ(FileCount(), 1u) << "only the final file remains, no temporary";

  const cv::Mat img = ReadPng(path);
  ASSERT_FALSE(img.empty()) << path;
  const ChartGeometry g = ComputeChartGeometry(t.axes.d0_nm, t.axes.theta_m_deg);
  EXPECT_EQ(img.cols, g.image_width);
  EXPECT_EQ(img.rows, g.image_height);
  EXPECT_GE(g.plot_width, 600);
  EXPECT_LE(g.plot_width, 900);
  EXPECT_GE(g.plot_height, 430);
  EXPECT_LE(g.plot_height, 680);
  EXPECT_GT(img.cols, g.plot_width + 60) << "room for axes";
  EXPECT_LT(img.cols, 1200);
  EXPECT_LT(img.rows, 900);

  const Vec3 white = {t.white_xyz[0], t.white_xyz[1], t.white_xyz[2]};
  for (std::size_t i = 0; i < t.axes.nD0(); ++i) {
    for (std::size_t j = 0; j < t.axes.nTheta(); ++j) {
      const int x = g.CellCentreX(j), y = g.CellCentreY(i);
      ASSERT_EQ(g.ColumnAt(x), j);
      ASSERT_EQ(g.RowAt(y), i);
      const std::size_t node = t.NodeIndex(i, j, ia);
      const Vec3 lab = {t.lab[3 * node], t.lab[3 * node + 1], t.lab[3 * node + 2]};
      const auto expected = LabToSrgb8(lab, white);
      if (t.valid[node]) {
        EXPECT_TRUE(PixelIs(img, x, y, expected)) << "node (" << i << ", " << j << ")";
      } else {
        EXPECT_FALSE(PixelIs(img, x, y, expected)) << "invalid node (" << i << ", " << j << ")";
        const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
        EXPECT_TRUE(p[0] == p[1] && p[1] == p[2]) << "invalid cell is grey";
      }
    }
  }
  // Node (1, 1) is invalid only for α index 0: here it has its colour.
  EXPECT_TRUE(t.valid[t.NodeIndex(1, 1, ia)]);
}

TEST_F(ChartFiles, MicrofacetChartResamplesManyNodes) {
  // 3 × 2000 nodes: more columns than pixels → nearest node per pixel.
  Table t;
  t.axes.d0_nm = {110, 118, 126};
  for (int j = 0; j < 2000; ++j) t.axes.theta_m_deg.push_back(-12 + 24.0 * j / 1999);
  t.axes.roughness = {30};
  const std::size_t n = t.axes.NodeCount();
  t.lab.assign(3 * n, 0.0f);
  t.valid.assign(n, 1);
  for (std::size_t i = 0; i < t.axes.nD0(); ++i)
    for (std::size_t j = 0; j < t.axes.nTheta(); ++j) {
      t.lab[3 * t.NodeIndex(i, j, 0)] = 50.0f;
      t.lab[3 * t.NodeIndex(i, j, 0) + 1] = j < 1000 ? -40.0f : 40.0f;
    }
  t.white_xyz[0] = kTableWhite[0];
  t.white_xyz[1] = kTableWhite[1];
  t.white_xyz[2] = kTableWhite[2];
  const std::string path = Path("many.png");
  WriteMicrofacetChartPng(t, 0, path);
  const cv::Mat img = ReadPng(path);
  ASSERT_FALSE(img.empty());
  const ChartGeometry g = ComputeChartGeometry(t.axes.d0_nm, t.axes.theta_m_deg);
  EXPECT_GE(g.plot_width, 600);
  EXPECT_LE(g.plot_width, 900);
  const Vec3 white = {t.white_xyz[0], t.white_xyz[1], t.white_xyz[2]};
  const int y = g.CellCentreY(1);
  EXPECT_TRUE(PixelIs(img, g.plot_x + 5, y, LabToSrgb8({50, -40, 0}, white)));
  EXPECT_TRUE(PixelIs(img, g.plot_x + g.plot_width - 5, y, LabToSrgb8({50, 40, 0}, white)));
}

TEST_F(ChartFiles, AlphaIndexOutOfRangeThrowsAndLeavesNoFile) {
  const Table t = SyntheticTable();
  const std::string path = Path("bad.png");
  EXPECT_THROW(WriteMicrofacetChartPng(t, 2, path), InputError);
  try {
    WriteMicrofacetChartPng(t, 7, path);
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.png"), std::string::npos) << msg;
    EXPECT_NE(msg.find("roughness index 7"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
  }
  EXPECT_FALSE(fs::exists(path));
  EXPECT_EQ(FileCount(), 0u);
}

TEST_F(ChartFiles, BadInputsThrowInputError) {
  Table empty;
  EXPECT_THROW(WriteMicrofacetChartPng(empty, 0, Path("e.png")), InputError);
  Table t = SyntheticTable();
  t.lab.pop_back();
  EXPECT_THROW(WriteMicrofacetChartPng(t, 0, Path("i.png")), InputError);
  EXPECT_THROW(WriteMicrofacetChartPng(SyntheticTable(), 0, Path("no_such_dir/x.png")), InputError);
  ChartOptions tiny;
  tiny.plot_width_px = 10;
  EXPECT_THROW(WriteMicrofacetChartPng(SyntheticTable(), 0, Path("t.png"), tiny), InputError);
  EXPECT_THROW(ComputeChartGeometry({}, {1, 2}), InputError);
  EXPECT_THROW(ComputeChartGeometry({2, 1}, {1, 2}), InputError);
  EXPECT_EQ(FileCount(), 0u);
}

// A constant-index test material over 300–900 nm.
class ConstantMaterial final : public Material {
 public:
  ConstantMaterial(ComplexIndex n, std::string id) : n_(n), id_(std::move(id)) {}
  ComplexIndex Index(double lambda_nm) const override {
    if (lambda_nm < 300 || lambda_nm > 900) throw InputError(id_ + ": outside 300-900 nm");
    return n_;
  }
  std::string Id() const override { return id_; }
  double MinWavelengthNm() const override { return 300; }
  double MaxWavelengthNm() const override { return 900; }

 private:
  ComplexIndex n_;
  std::string id_;
};

FacetFilmModel ConstantIndexModel() {
  FacetModelConfig cfg;
  cfg.film = std::make_shared<ConstantMaterial>(ComplexIndex(2.4, 0), "test:film-n2.4");
  cfg.substrate = std::make_shared<ConstantMaterial>(ComplexIndex(1.8, 3.0), "test:substrate-1.8+3i");
  return FacetFilmModel(cfg, LoadCieData());
}

TEST_F(ChartFiles, PrincipleChartVariesWithThickness) {
  const FacetFilmModel model = ConstantIndexModel();
  std::vector<double> thickness, angle;
  for (int d = 0; d <= 400; d += 10) thickness.push_back(d);
  for (int a = 0; a <= 80; a += 10) angle.push_back(a);
  const std::string path = Path("fig25.png");
  WritePrincipleChartPng(model, thickness, angle, path);
  const cv::Mat img = ReadPng(path);
  ASSERT_FALSE(img.empty());
  const ChartGeometry g = ComputeChartGeometry(thickness, angle);
  EXPECT_EQ(img.cols, g.image_width);
  EXPECT_EQ(img.rows, g.image_height);

  // Each checked cell shows the model's colour, computed here directly.
  std::vector<double> R(model.grid().size());
  auto expected = [&](double D, double theta0_deg) {
    model.PrincipleReflectance(D, theta0_deg * 3.14159265358979323846 / 180, R.data());
    const Vec3 xyz = model.ReflectanceToXyzScaled(R.data(), 1.0);
    return LabToSrgb8(XyzToLab(xyz, model.white_xyz()), model.white_xyz());
  };
  const std::size_t i50 = 5, i250 = 25, j0 = 0, j60 = 6;
  ASSERT_EQ(thickness[i50], 50);
  ASSERT_EQ(thickness[i250], 250);
  const int x = g.CellCentreX(j0);
  EXPECT_TRUE(PixelIs(img, x, g.CellCentreY(i50), expected(50, 0)));
  EXPECT_TRUE(PixelIs(img, x, g.CellCentreY(i250), expected(250, 0)));
  EXPECT_TRUE(PixelIs(img, g.CellCentreX(j60), g.CellCentreY(i250), expected(250, 60)));

  // Thin-film colours change with thickness: 50 nm and 250 nm differ clearly.
  const cv::Vec3b a = img.at<cv::Vec3b>(g.CellCentreY(i50), x), b = img.at<cv::Vec3b>(g.CellCentreY(i250), x);
  int diff = 0;
  for (int k = 0; k < 3; ++k) diff += std::abs(int(a[k]) - int(b[k]));
  EXPECT_GT(diff, 30) << "RGB sum of absolute differences between D = 50 and 250 nm";
}

TEST_F(ChartFiles, PrincipleChartRejectsBadAxes) {
  const FacetFilmModel model = ConstantIndexModel();
  EXPECT_THROW(WritePrincipleChartPng(model, {}, {0, 10}, Path("a.png")), InputError);
  EXPECT_THROW(WritePrincipleChartPng(model, {0, 100}, {}, Path("b.png")), InputError);
  EXPECT_THROW(WritePrincipleChartPng(model, {-10, 100}, {0, 10}, Path("c.png")), InputError);
  EXPECT_THROW(WritePrincipleChartPng(model, {0, 100}, {0, 90}, Path("d.png")), InputError);
  EXPECT_THROW(WritePrincipleChartPng(model, {100, 0}, {0, 10}, Path("e.png")), InputError);
  EXPECT_EQ(FileCount(), 0u);
}

}  // namespace
}  // namespace filmcolor
