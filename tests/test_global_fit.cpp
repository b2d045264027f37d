// The paper-mode global fits on images rendered from known table nodes.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "invert/golden_section.h"
#include "common/io/table_io.h"
#include "common/core/units.h"
#include "common/core/mask_codes.h"
#include "invert/global_fit.h"
#include "invert/inversion.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

// Index of v on the axis; a test failure when absent.
std::size_t Idx(const std::vector<double>& axis, double v) {
  const std::size_t i = filmcolor_test::AxisIndex(axis, v);
  EXPECT_LT(i, axis.size()) << v << " not on the axis";
  return i < axis.size() ? i : 0;
}

using filmcolor_test::InGamut;
using filmcolor_test::ModelXyzToLinearRgb;
using filmcolor_test::NodeXyz;



// A 16-bit image whose pixels are the table nodes (D0, θm_k, α) for the
// in-gamut θm of the axis, each repeated `copies` times, under gain g.
RgbImage RenderSlice(const Table& t, double d0, double alpha, double gain, int copies, double max_abs_theta = 90) {
  const std::size_t id = Idx(t.axes.d0_nm, d0), ia = Idx(t.axes.roughness, alpha);
  RgbImage img;
  img.bits = 16;
  std::vector<std::uint16_t> px;
  for (std::size_t it = 0; it < t.axes.nTheta(); ++it) {
    const std::size_t node = t.NodeIndex(id, it, ia);
    if (!t.valid[node] || std::abs(t.axes.theta_m_deg[it]) > max_abs_theta) continue;
    const Vec3 rgb = ModelXyzToLinearRgb(NodeXyz(t, node), gain);
    if (!InGamut(rgb)) continue;
    for (int c = 0; c < copies; ++c)
      for (double v : rgb) px.push_back(SrgbEncode16(v));
  }
  img.width = static_cast<int>(px.size() / 3);
  img.height = 1;
  img.rgb = px;
  return img;
}

DistinctColours Compact(const RgbImage& img) {
  return CompactColours(img, std::vector<std::uint8_t>(img.pixel_count(), kMaskValid));
}

TEST(GoldenSectionMinimum, FindsTheMinimumToTheTolerance) {
  int evaluations = 0;
  const double x = GoldenSectionMinimum([](double v) { return (v - 0.3) * (v - 0.3); }, 0.0, 1.0, 1e-6, &evaluations);
  EXPECT_NEAR(x, 0.3, 1e-6);
  // The bracket shrinks by 1/φ per evaluation: ln(1e6)/ln(φ) ≈ 29 steps + 2.
  EXPECT_LE(evaluations, 32);
  EXPECT_NEAR(GoldenSectionMinimum([](double v) { return v; }, -1.0, 2.0, 1e-4), -1.0, 1e-4);  // at the bound
}

TEST(FitGain, FindsTheMinimumOfAQuadraticInLogGain) {
  const GainFit f = FitGain([](double g) { return std::pow(std::log(g / 2.5), 2) + 3.0; }, 0.01, 100);
  EXPECT_NEAR(f.gain, 2.5, 2.5e-3);
  EXPECT_NEAR(f.objective, 3.0, 1e-6);
  EXPECT_FALSE(f.at_bound);
  const GainFit edge = FitGain([](double g) { return g; }, 0.01, 100);  // decreasing towards lo
  EXPECT_TRUE(edge.at_bound);
  EXPECT_LT(edge.gain, 0.02);
}

TEST(FitSamplePixels, TheDefaultGrowsWithTheFrameBetweenItsBoundsAndAGivenSizeStands) {
  EXPECT_EQ(FitSamplePixels(0, 100), kFitSampleMinPixels);        // fewer pixels than the sample: MakeFitSample takes all
  EXPECT_EQ(FitSamplePixels(0, 512 * 512), kFitSampleMinPixels);  // 0.5 % of 262 144 is below 4096
  EXPECT_EQ(FitSamplePixels(0, 1600 * 1200), 9600u);
  EXPECT_EQ(FitSamplePixels(0, 100000000), kFitSampleMaxPixels);
  EXPECT_EQ(FitSamplePixels(123, 1600 * 1200), 123u);
}

TEST(MakeFitSample, WeightsAreCountsOrSampledPixels) {
  RgbImage img;
  img.width = 4;
  img.height = 1;
  img.bits = 8;
  img.rgb = {10, 20, 30, 10, 20, 30, 10, 20, 30, 200, 100, 50};
  const DistinctColours c = Compact(img);
  const FitSample all = MakeFitSample(c, 100, 1);
  ASSERT_EQ(all.weight.size(), 2u);
  EXPECT_DOUBLE_EQ(all.weight[0], 3.0);
  EXPECT_DOUBLE_EQ(all.weight[1], 1.0);
  const FitSample some = MakeFitSample(c, 2, 1);
  double total = 0;
  for (double w : some.weight) total += w;
  EXPECT_DOUBLE_EQ(total, 2.0);
}

TEST(MakeFitSample, LeavesOutExcludedColours) {
  RgbImage img;
  img.width = 5;
  img.height = 1;
  img.bits = 8;
  img.rgb = {10, 20, 30, 10, 20, 30, 0, 20, 30, 200, 0, 50, 200, 100, 50};
  const DistinctColours c = Compact(img);
  const std::vector<char> clipped = ChannelClippedAtZero(c);
  ASSERT_EQ(clipped, (std::vector<char>{0, 1, 1, 0}));
  const FitSample all = MakeFitSample(c, 100, 1, clipped);
  ASSERT_EQ(all.xyz_image.size(), 2u);
  EXPECT_DOUBLE_EQ(all.weight[0], 2.0);
  EXPECT_DOUBLE_EQ(all.weight[1], 1.0);
  EXPECT_EQ(all.xyz_image[1], c.xyz_image[3]);
  // Sampled (fewer pixels asked than usable): never an excluded colour.
  const FitSample some = MakeFitSample(c, 2, 7, clipped);
  double total = 0;
  for (std::size_t i = 0; i < some.xyz_image.size(); ++i) {
    total += some.weight[i];
    EXPECT_TRUE(some.xyz_image[i] == c.xyz_image[0] || some.xyz_image[i] == c.xyz_image[3]);
  }
  EXPECT_DOUBLE_EQ(total, 2.0);
}

TEST(MakeFitSample, TilesRecordWhereTheDrawnPixelsLieWithoutChangingTheDraw) {
  // A 100 × 70 frame of 12 colours in horizontal bands (so a colour's
  // pixels lie in known rows), a masked column and an excluded colour.
  RgbImage img;
  img.width = 100;
  img.height = 70;
  img.bits = 8;
  std::mt19937_64 rng(3);
  for (int y = 0; y < 70; ++y)
    for (int x = 0; x < 100; ++x) {
      const auto band = static_cast<std::uint16_t>(10 + 15 * ((y / 6 + (rng() % 2 == 0 && x % 7 == 0)) % 12));
      for (const std::uint16_t v : {band, static_cast<std::uint16_t>(band + 1), static_cast<std::uint16_t>(90)})
        img.rgb.push_back(v);
    }
  std::vector<std::uint8_t> mask(img.pixel_count(), kMaskValid);
  for (int y = 0; y < 70; ++y) mask[static_cast<std::size_t>(y) * 100 + 3] = kMaskShadow;
  const DistinctColours c = CompactColours(img, mask);
  std::vector<char> excluded(c.count.size(), 0);
  excluded[1] = 1;
  const int side = FitTileSidePx(100, 70);
  EXPECT_EQ(side, 10);  // √(7000/64) = 10.5
  for (const std::size_t max_pixels : {std::size_t{500}, std::size_t{1000000}}) {
    const FitSample plain = MakeFitSample(c, max_pixels, 9, excluded);
    const FitSample tiled = MakeFitSample(c, max_pixels, 9, excluded, 100);
    EXPECT_EQ(plain.xyz_image, tiled.xyz_image) << max_pixels;
    EXPECT_EQ(plain.weight, tiled.weight) << max_pixels;
    EXPECT_TRUE(plain.tiles.empty());
    ASSERT_FALSE(tiled.tiles.empty());
    EXPECT_LE(tiled.tile_count, 10u * 7u);
    // Per colour the tiles' counts add up to its weight, and every tile
    // holds pixels of that colour.
    std::vector<double> sum(tiled.weight.size(), 0.0);
    for (const FitSample::TileCount& t : tiled.tiles) {
      ASSERT_LT(t.colour, tiled.weight.size());
      ASSERT_LT(t.tile, tiled.tile_count);
      sum[t.colour] += t.count;
      bool found = false;
      const int tx = static_cast<int>(t.tile % 10), ty = static_cast<int>(t.tile / 10);
      for (int y = ty * side; y < std::min(70, (ty + 1) * side) && !found; ++y)
        for (int x = tx * side; x < std::min(100, (tx + 1) * side) && !found; ++x) {
          const std::uint32_t k = c.pixel_colour[static_cast<std::size_t>(y) * 100 + x];
          found = k != DistinctColours::kNone && c.xyz_image[k] == tiled.xyz_image[t.colour];
        }
      EXPECT_TRUE(found) << "tile " << t.tile;
    }
    for (std::size_t i = 0; i < sum.size(); ++i) EXPECT_DOUBLE_EQ(sum[i], tiled.weight[i]) << i;
  }
}

TEST(SweepD0, FindsTheRenderedThicknessAndGain) {
  const Table& t = filmcolor_test::FixtureTable();
  const double gain = 0.8;
  // Facets within ±1° (D within ±3.5 nm of D0; at ±3° the mean is already
  // 17.6 because the hue turns ~5° per nm): the θm = 0 colour of the true
  // D0 is then close to every pixel, as in the paper's < 15 band.
  const RgbImage img = RenderSlice(t, 118, 30, gain, 1, 1.0);
  ASSERT_GE(img.width, 5);
  const FitSample s = MakeFitSample(Compact(img), 100000, 1);
  const std::size_t theta0 = Idx(t.axes.theta_m_deg, 0.0);
  const D0Sweep fixed = SweepD0(t, theta0, s, gain);
  ASSERT_EQ(fixed.d0_nm.size(), t.axes.nD0());
  // The θm spread is symmetric about 0, so the θm = 0 colour of the true D0
  // is closest on average; allow one grid step (2 nm), the sweep's resolution.
  EXPECT_NEAR(fixed.d0_nm[fixed.best], 118.0, 2.0);
  EXPECT_FALSE(fixed.best_at_edge);
  EXPECT_LT(fixed.mean_delta_e00[fixed.best], fixed.threshold);
  EXPECT_LE(fixed.below_lo_nm, fixed.d0_nm[fixed.best]);
  EXPECT_GE(fixed.below_hi_nm, fixed.d0_nm[fixed.best]);
  const D0Sweep fitted = SweepD0(t, theta0, s, std::nullopt);
  EXPECT_NEAR(fitted.d0_nm[fitted.best], 118.0, 2.0);
  // The fitted gain is at least as good as the truth, up to the golden-section
  // stopping width (0.1 % in gain).
  EXPECT_LE(fitted.mean_delta_e00[fitted.best], fixed.mean_delta_e00[fixed.best] * (1 + 1e-3));
}

TEST(SweepD0, ReportsAMinimumAtTheTableEdge) {
  const Table& t = filmcolor_test::FixtureTable();
  // Rendered at D0 = 100 nm, the table's first value: the minimum is at the edge.
  const RgbImage img = RenderSlice(t, 100, 30, 1.0, 1);
  const FitSample s = MakeFitSample(Compact(img), 100000, 1);
  const D0Sweep sweep = SweepD0(t, Idx(t.axes.theta_m_deg, 0.0), s, 1.0);
  EXPECT_EQ(sweep.best, 0u);
  EXPECT_TRUE(sweep.best_at_edge);
}

TEST(FitRoughnessAndGain, RecoversAlphaAndGainOnANoiselessRender) {
  const Table& t = filmcolor_test::FixtureTable();
  const double gain = 0.8;
  const RgbImage img = RenderSlice(t, 118, 30, gain, 2);
  const FitSample s = MakeFitSample(Compact(img), 100000, 1);
  SearchOptions so;
  const RoughnessGainFit f = FitRoughnessAndGain(t, Idx(t.axes.d0_nm, 118), s, std::nullopt, std::nullopt, so);
  EXPECT_DOUBLE_EQ(t.axes.roughness[f.best_alpha], 30.0);
  EXPECT_NEAR(f.gain, gain, 0.01 * gain);
  EXPECT_LT(f.objective, 0.05);  // 16-bit quantisation only
  EXPECT_FALSE(f.alpha_at_edge);
  // With the gain fixed at the truth the objective is the quantisation floor.
  const RoughnessGainFit g = FitRoughnessAndGain(t, Idx(t.axes.d0_nm, 118), s, std::nullopt, gain, so);
  EXPECT_DOUBLE_EQ(t.axes.roughness[g.best_alpha], 30.0);
  EXPECT_LT(g.objective, 0.05);
}

TEST(CollectValidNodes, SlicesAndValidity) {
  const Table& t = filmcolor_test::FixtureTable();
  const SliceNodes all = CollectValidNodes(t, std::nullopt, std::nullopt);
  EXPECT_EQ(all.nodes.size(), t.ValidCount());
  const SliceNodes one = CollectValidNodes(t, 3, 2);
  EXPECT_LE(one.nodes.size(), t.axes.nTheta());
  for (std::uint32_t n : one.nodes) {
    EXPECT_EQ(n / (t.axes.nTheta() * t.axes.nAlpha()), 3u);
    EXPECT_EQ(n % t.axes.nAlpha(), 2u);
    EXPECT_EQ(t.valid[n], 1);
  }
  EXPECT_EQ(one.lab.size(), 3 * one.nodes.size());
}

}  // namespace
}  // namespace filmcolor
