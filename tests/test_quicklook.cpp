// Tests of invert/quicklook: each writer's PNG read back with cv::imread and
// checked against what the plot must show by construction (a ramp's ends, a
// NaN block drawn mid-grey, a symmetric diverging map white at 0, each
// category's colour, bars filling area), and bad input refused with no file.
//
// The plot area is found from the image itself: its frame is the longest
// horizontal run of the frame colour (the colour bar's frame is narrower).
#include "invert/quicklook.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "common/core/errors.h"
#include "tests/png_test_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

const cv::Vec3b kFrameInk(40, 40, 40);  // BGR of the frame lines
const cv::Vec3b kGrey(128, 128, 128);   // masked pixels
// Sensible image sizes for a quick-look (each side, px).
constexpr int kMinSide = 300, kMaxSide = 1600;
// Sum over channels of |difference| that counts as "clearly different colours".
constexpr int kDistinctColours = 100;
// Near-white: every channel at least this (the diverging centre is 247).
constexpr int kNearWhite = 235;

float kNaN() { return std::numeric_limits<float>::quiet_NaN(); }

using filmcolor_test::ReadPng;

// A scratch folder, removed afterwards.
class QuicklookFiles : public filmcolor_test::PngFilesTest {
 protected:
  QuicklookFiles() : PngFilesTest("quicklook") {}
};

::testing::AssertionResult SensibleSize(const cv::Mat& img) {
  if (img.empty()) return ::testing::AssertionFailure() << "image did not decode";
  if (img.cols < kMinSide || img.cols > kMaxSide || img.rows < kMinSide || img.rows > kMaxSide)
    return ::testing::AssertionFailure() << "image is " << img.cols << " x " << img.rows << ", expected each side in "
                                         << kMinSide << "-" << kMaxSide;
  return ::testing::AssertionSuccess();
}

// The inside of the plot frame: rows whose longest frame-colour run is the
// image's longest are the frame's top and bottom edges.
cv::Rect FindPlotArea(const cv::Mat& img) {
  int best = 0, x0 = 0, top = -1, bottom = -1;
  for (int y = 0; y < img.rows; ++y) {
    int run = 0;
    for (int x = 0; x < img.cols; ++x) {
      run = img.at<cv::Vec3b>(y, x) == kFrameInk ? run + 1 : 0;
      if (run > best) {
        best = run;
        x0 = x - run + 1;
        top = bottom = y;
      } else if (run == best && x - run + 1 == x0) {
        bottom = y;
      }
    }
  }
  if (best < 3 || bottom - top < 2) return {};
  return cv::Rect(x0 + 1, top + 1, best - 2, bottom - top - 1);
}

int ColourDistance(const cv::Vec3b& a, const cv::Vec3b& b) {
  return std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]);
}

std::string Rgb(const cv::Vec3b& p) {
  return "RGB (" + std::to_string(p[2]) + ", " + std::to_string(p[1]) + ", " + std::to_string(p[0]) + ")";
}

// Pixel of the plot showing the centre of map pixel (mx, my) of a w × h map.
cv::Vec3b MapPixel(const cv::Mat& img, const cv::Rect& plot, double mx, double my, int w, int h) {
  const int x = plot.x + static_cast<int>((mx + 0.5) * plot.width / w);
  const int y = plot.y + static_cast<int>((my + 0.5) * plot.height / h);
  return img.at<cv::Vec3b>(y, x);
}

// 100 × 60 ramp along x with a NaN block at x 40–59, y 20–39.
std::vector<float> RampWithHole(int w, int h) {
  std::vector<float> v(static_cast<std::size_t>(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool hole = x >= 40 && x < 60 && y >= 20 && y < 40;
      v[static_cast<std::size_t>(y * w + x)] = hole ? kNaN() : static_cast<float>(x);
    }
  return v;
}

TEST_F(QuicklookFiles, MapRampEndsDifferAndNanBlockIsGrey) {
  const int w = 100, h = 60;
  const std::string path = Path("ramp.png");
  MapPlot plot;
  plot.title = "facet tilt theta_m";
  plot.unit = "deg";
  WriteMapPng(path, w, h, RampWithHole(w, h), plot);
  EXPECT_EQ(FileCount(), 1u) << "only the final file remains, no temporary";

  const cv::Mat img = ReadPng(path);
  ASSERT_TRUE(SensibleSize(img));
  const cv::Rect plot_area = FindPlotArea(img);
  ASSERT_FALSE(plot_area.empty()) << "no plot frame found";
  // Long side about 700 px, aspect kept (100 × 60 → integer factor 7).
  EXPECT_EQ(plot_area.width, 700);
  EXPECT_EQ(plot_area.height, 420);

  const cv::Vec3b left = MapPixel(img, plot_area, 0, 5, w, h), right = MapPixel(img, plot_area, w - 1, 5, w, h);
  EXPECT_GT(ColourDistance(left, right), kDistinctColours) << Rgb(left) << " vs " << Rgb(right);
  // Viridis-like: dark at the low end, light at the high end.
  EXPECT_LT(left[0] + left[1] + left[2], right[0] + right[1] + right[2]) << Rgb(left) << " vs " << Rgb(right);
  EXPECT_NE(left, kGrey);
  EXPECT_NE(right, kGrey);

  const cv::Vec3b hole = MapPixel(img, plot_area, 50, 30, w, h);
  EXPECT_EQ(hole, kGrey) << "centre of the NaN block is " << Rgb(hole);
  // Just outside the block: a colour, not grey.
  EXPECT_NE(MapPixel(img, plot_area, 50, 10, w, h), kGrey);
  EXPECT_NE(MapPixel(img, plot_area, 35, 30, w, h), kGrey);
}

TEST_F(QuicklookFiles, DivergingSymmetricRampIsWhiteAtZero) {
  // x = 0..100 → value −1..1; x = 50 is 0.
  const int w = 101, h = 41;
  std::vector<float> v(static_cast<std::size_t>(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) v[static_cast<std::size_t>(y * w + x)] = static_cast<float>((x - 50) / 50.0);
  MapPlot plot;
  plot.title = "height residual";
  plot.unit = "nm";
  plot.colours = ColourMap::kDiverging;
  plot.vmin = -1;
  plot.vmax = 1;
  const std::string path = Path("diverging.png");
  WriteMapPng(path, w, h, v, plot);
  const cv::Mat img = ReadPng(path);
  ASSERT_TRUE(SensibleSize(img));
  const cv::Rect area = FindPlotArea(img);
  ASSERT_FALSE(area.empty());
  const cv::Vec3b centre = MapPixel(img, area, 50, 20, w, h);
  for (int c = 0; c < 3; ++c) EXPECT_GE(centre[c], kNearWhite) << "centre " << Rgb(centre);
  const cv::Vec3b left = MapPixel(img, area, 0, 20, w, h), right = MapPixel(img, area, w - 1, 20, w, h);
  EXPECT_GT(left[0], left[2]) << "negative end should be blue: " << Rgb(left);
  EXPECT_GT(right[2], right[0]) << "positive end should be red: " << Rgb(right);
}

TEST_F(QuicklookFiles, DivergingAutoRangeIsSymmetricAboutZero) {
  // Values −1..3 along x (x = 25 is 0): the automatic range must be ±a with a
  // the larger |percentile|, so 0 is still white although the data are skewed.
  const int w = 101, h = 31;
  std::vector<float> v(static_cast<std::size_t>(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) v[static_cast<std::size_t>(y * w + x)] = static_cast<float>((x - 25) / 25.0);
  MapPlot plot;
  plot.title = "skewed";
  plot.colours = ColourMap::kDiverging;
  const std::string path = Path("skewed.png");
  WriteMapPng(path, w, h, v, plot);
  const cv::Mat img = ReadPng(path);
  ASSERT_TRUE(SensibleSize(img));
  const cv::Rect area = FindPlotArea(img);
  ASSERT_FALSE(area.empty());
  const cv::Vec3b zero = MapPixel(img, area, 25, 15, w, h);
  for (int c = 0; c < 3; ++c) EXPECT_GE(zero[c], kNearWhite) << "value 0 drawn " << Rgb(zero);
  // −1 is about a third of the way to the blue end: blue-ish, not saturated.
  const cv::Vec3b neg = MapPixel(img, area, 0, 15, w, h);
  EXPECT_GT(neg[0], neg[2]) << Rgb(neg);
}

TEST_F(QuicklookFiles, LargeMapDownscaledMaskDoesNotBleed) {
  // 2000 × 1000, constant 5 on the left half, NaN on the right half.  All
  // values equal → range 4..6, every valid pixel the middle colour; an area
  // average that let NaN (or a 0 stand-in) leak would give other colours at
  // the boundary.
  const int w = 2000, h = 1000;
  std::vector<float> v(static_cast<std::size_t>(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) v[static_cast<std::size_t>(y) * w + x] = x < w / 2 + 3 ? 5.0f : kNaN();
  MapPlot plot;
  plot.title = "large map";
  plot.unit = "nm";
  const std::string path = Path("large.png");
  WriteMapPng(path, w, h, v, plot);
  const cv::Mat img = ReadPng(path);
  ASSERT_TRUE(SensibleSize(img));
  const cv::Rect area = FindPlotArea(img);
  ASSERT_FALSE(area.empty());
  EXPECT_EQ(area.width, 700);
  EXPECT_EQ(area.height, 350);
  const cv::Vec3b valid = MapPixel(img, area, 10, 500, w, h);
  EXPECT_EQ(MapPixel(img, area, 1500, 500, w, h), kGrey);
  int other = 0;
  for (int y = area.y; y < area.y + area.height; ++y)
    for (int x = area.x; x < area.x + area.width; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      if (p != valid && p != kGrey) ++other;
    }
  EXPECT_EQ(other, 0) << "pixels neither the valid colour " << Rgb(valid) << " nor masked grey";
}

TEST_F(QuicklookFiles, AllEqualAndAllMaskedMapsAreWritten) {
  const int w = 40, h = 30;
  MapPlot plot;
  plot.title = "constant";
  WriteMapPng(Path("constant.png"), w, h, std::vector<float>(w * h, 2.5f), plot);
  WriteMapPng(Path("masked.png"), w, h, std::vector<float>(w * h, kNaN()), plot);
  const cv::Mat a = ReadPng(Path("constant.png")), b = ReadPng(Path("masked.png"));
  ASSERT_TRUE(SensibleSize(a));
  ASSERT_TRUE(SensibleSize(b));
  const cv::Rect area = FindPlotArea(b);
  ASSERT_FALSE(area.empty());
  EXPECT_EQ(MapPixel(b, area, 20, 15, w, h), kGrey);
}

TEST_F(QuicklookFiles, CategoryMapShowsEachCodesColour) {
  // Three vertical bands: codes 0, 1, 3 (code 2 named but absent).
  const int w = 90, h = 60;
  std::vector<std::uint8_t> codes(static_cast<std::size_t>(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) codes[static_cast<std::size_t>(y * w + x)] = x < 30 ? 0 : x < 60 ? 1 : 3;
  const std::vector<std::string> names = {"valid", "dark", "saturated", "no fit"};
  const std::string path = Path("mask.png");
  WriteCategoryMapPng(path, w, h, codes, names, "mask codes");
  const cv::Mat img = ReadPng(path);
  ASSERT_TRUE(SensibleSize(img));
  const cv::Rect area = FindPlotArea(img);
  ASSERT_FALSE(area.empty());
  const cv::Vec3b c0 = MapPixel(img, area, 15, 30, w, h), c1 = MapPixel(img, area, 45, 30, w, h),
                  c3 = MapPixel(img, area, 75, 30, w, h);
  EXPECT_GT(ColourDistance(c0, c1), kDistinctColours) << Rgb(c0) << " vs " << Rgb(c1);
  EXPECT_GT(ColourDistance(c0, c3), kDistinctColours) << Rgb(c0) << " vs " << Rgb(c3);
  EXPECT_GT(ColourDistance(c1, c3), kDistinctColours) << Rgb(c1) << " vs " << Rgb(c3);
  // Code 0 "valid": a light grey-green (green the largest channel, all light).
  EXPECT_GE(c0[1], c0[0]) << Rgb(c0);
  EXPECT_GE(c0[1], c0[2]) << Rgb(c0);
  for (int c = 0; c < 3; ++c) EXPECT_GT(c0[c], 150) << Rgb(c0);
  // Each band colour appears again outside the plot: the legend's swatches.
  for (const cv::Vec3b& colour : {c0, c1, c3}) {
    int outside = 0;
    for (int y = area.y + area.height + 1; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) outside += img.at<cv::Vec3b>(y, x) == colour ? 1 : 0;
    EXPECT_GT(outside, 50) << "no legend swatch of " << Rgb(colour);
  }
}

TEST_F(QuicklookFiles, LargeCategoryMapKeepsRareCodes) {
  // 1400 × 1400 of code 0 with a 3-pixel-wide stripe of code 2: halved, a
  // nearest-neighbour pick could drop the stripe; the footprint vote keeps it.
  const int w = 1400, h = 1400;
  std::vector<std::uint8_t> codes(static_cast<std::size_t>(w) * h, 0);
  for (int y = 0; y < h; ++y)
    for (int x = 701; x < 704; ++x) codes[static_cast<std::size_t>(y) * w + x] = 2;
  const std::string path = Path("stripe.png");
  WriteCategoryMapPng(path, w, h, codes, {"valid", "dark", "no fit"}, "stripe");
  const cv::Mat img = ReadPng(path);
  ASSERT_TRUE(SensibleSize(img));
  const cv::Rect area = FindPlotArea(img);
  ASSERT_FALSE(area.empty());
  const cv::Vec3b background = MapPixel(img, area, 100, 700, w, h);
  int stripe = 0;
  const int y = area.y + area.height / 2;
  for (int x = area.x; x < area.x + area.width; ++x)
    stripe += ColourDistance(img.at<cv::Vec3b>(y, x), background) > kDistinctColours ? 1 : 0;
  EXPECT_GE(stripe, 1) << "the code-2 stripe vanished";
  EXPECT_LE(stripe, 3);
}

// Pixels that are clearly coloured (not white, grey or black): channel spread.
int ColouredPixels(const cv::Mat& img) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      const int spread = std::max({p[0], p[1], p[2]}) - std::min({p[0], p[1], p[2]});
      n += spread > 40 ? 1 : 0;
    }
  return n;
}

TEST_F(QuicklookFiles, CurveAsLineAndAsBars) {
  std::vector<double> x, y, ox, oy;
  for (int i = 0; i < 30; ++i) {
    const double xi = -14.5 + i;
    x.push_back(xi);
    y.push_back(100 * std::exp(-xi * xi / 50));
  }
  for (int i = 0; i <= 300; ++i) {
    const double xi = -15 + 0.1 * i;
    ox.push_back(xi);
    oy.push_back(100 * std::exp(-xi * xi / 50));
  }
  CurvePlot plot;
  plot.title = "recovered facet-normal distribution";
  plot.x_label = "facet tilt theta_m (deg)";
  plot.y_label = "pixels";
  plot.hlines = {50};
  plot.vlines = {0.5};
  plot.overlay_x = ox;
  plot.overlay_y = oy;

  const std::string line_path = Path("line.png"), bar_path = Path("bars.png");
  WriteCurvePng(line_path, x, y, plot);
  plot.bars = true;
  WriteCurvePng(bar_path, x, y, plot);
  EXPECT_EQ(FileCount(), 2u);

  const cv::Mat line = ReadPng(line_path), bars = ReadPng(bar_path);
  ASSERT_TRUE(SensibleSize(line));
  ASSERT_TRUE(SensibleSize(bars));
  EXPECT_EQ(line.cols, 800);
  EXPECT_EQ(line.rows, 500);
  // Bars fill area under the curve; a line covers only a thin band.
  const int line_px = ColouredPixels(line), bar_px = ColouredPixels(bars);
  EXPECT_GT(bar_px, 4 * line_px) << "line " << line_px << " px, bars " << bar_px << " px";
  EXPECT_GT(line_px, 1000) << "the line and overlay should be visible";
}

TEST_F(QuicklookFiles, SizeMismatchIsInputErrorAndNoFile) {
  const std::string path = Path("bad.png");
  MapPlot plot;
  EXPECT_THROW(WriteMapPng(path, 10, 10, std::vector<float>(99, 1.0f), plot), InputError);
  EXPECT_THROW(WriteMapPng(path, 0, 10, {}, plot), InputError);
  EXPECT_THROW(WriteCategoryMapPng(path, 10, 10, std::vector<std::uint8_t>(101, 0), {"valid"}, "t"), InputError);
  EXPECT_THROW(WriteCurvePng(path, {1, 2, 3}, {1, 2}, CurvePlot{}), InputError);
  EXPECT_THROW(WriteCurvePng(path, {}, {}, CurvePlot{}), InputError);
  CurvePlot bad_overlay;
  bad_overlay.overlay_x = {1, 2};
  bad_overlay.overlay_y = {1};
  EXPECT_THROW(WriteCurvePng(path, {1, 2}, {1, 2}, bad_overlay), InputError);
  plot.vmin = 2;
  plot.vmax = 1;
  EXPECT_THROW(WriteMapPng(path, 2, 2, std::vector<float>(4, 1.0f), plot), InputError);
  EXPECT_EQ(FileCount(), 0u);
  try {
    WriteMapPng(path, 10, 10, std::vector<float>(99, 1.0f), MapPlot{});
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

TEST_F(QuicklookFiles, MissingFolderIsInputError) {
  const std::string path = Path("no_such_folder/map.png");
  for (int which = 0; which < 3; ++which) {
    try {
      if (which == 0) WriteMapPng(path, 2, 2, std::vector<float>(4, 1.0f), MapPlot{});
      if (which == 1) WriteCategoryMapPng(path, 2, 2, std::vector<std::uint8_t>(4, 0), {"valid"}, "t");
      if (which == 2) WriteCurvePng(path, {1, 2}, {3, 4}, CurvePlot{});
      ADD_FAILURE() << "writer " << which << ": no exception";
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path), std::string::npos) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  }
  EXPECT_FALSE(fs::exists(dir_ / "no_such_folder"));
}

}  // namespace
}  // namespace filmcolor
