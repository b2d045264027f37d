// Grain grouping and the grain thickness histogram (invert/grain.h) against
// constructed thickness maps with known partitions — flat halves, blocky
// checkerboards, diagonal contacts, NaN cuts, islands, a ramp — and against an
// independent breadth-first flood fill on seeded random maps.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "common/core/errors.h"
#include "invert/grain.h"

namespace filmcolor {
namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::size_t Index(int x, int y, int width) {
  return static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
}

// D(x, y) = f(x, y) in nm on a width × height grid.
template <typename F>
std::vector<float> MakeMap(int width, int height, F f) {
  std::vector<float> d(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) d[Index(x, y, width)] = static_cast<float>(f(x, y));
  return d;
}

GrainGroupingOptions Options(double tolerance_nm, int min_pixels, bool eight_connected = false) {
  GrainGroupingOptions o;
  o.tolerance_nm = tolerance_nm;
  o.min_pixels = min_pixels;
  o.eight_connected = eight_connected;
  return o;
}

// The reference: a plain breadth-first flood fill from each unvisited finite
// pixel in raster order, keeping components of at least min_pixels pixels.
GrainMap FloodFill(int width, int height, const std::vector<float>& d, const GrainGroupingOptions& o) {
  GrainMap m;
  m.width = width;
  m.height = height;
  m.grain_id.assign(d.size(), -1);
  std::vector<bool> visited(d.size(), false);
  for (int sy = 0; sy < height; ++sy)
    for (int sx = 0; sx < width; ++sx) {
      const std::size_t s = Index(sx, sy, width);
      if (visited[s] || !std::isfinite(d[s])) continue;
      std::vector<std::size_t> component;
      std::queue<std::pair<int, int>> todo;
      todo.push({sx, sy});
      visited[s] = true;
      while (!todo.empty()) {
        const auto [x, y] = todo.front();
        todo.pop();
        const std::size_t i = Index(x, y, width);
        component.push_back(i);
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if (dx == 0 && dy == 0) continue;
            if (!o.eight_connected && dx != 0 && dy != 0) continue;
            const int nx = x + dx, ny = y + dy;
            if (nx < 0 || ny < 0 || nx >= width || ny >= height) continue;
            const std::size_t j = Index(nx, ny, width);
            if (visited[j] || !std::isfinite(d[j])) continue;
            if (!(std::abs(static_cast<double>(d[i]) - static_cast<double>(d[j])) <= o.tolerance_nm)) continue;
            visited[j] = true;
            todo.push({nx, ny});
          }
      }
      if (component.size() < static_cast<std::size_t>(o.min_pixels)) continue;
      const auto id = static_cast<std::int32_t>(m.pixel_count.size());
      for (const std::size_t i : component) m.grain_id[i] = id;
      m.pixel_count.push_back(component.size());
    }
  return m;
}

// ---------------------------------------------------------------- grouping

// Left half 100 nm, right half 110 nm on 10 x 6: two grains of 30 pixels, id
// 0 the left (its first pixel (0, 0) comes first in raster order).  At
// tolerance 20 nm (and at exactly 10 nm: the rule is ≤) they are one grain.
TEST(GroupGrains, TwoFlatHalvesSplitAndMergeByTolerance) {
  const int w = 10, h = 6;
  const std::vector<float> d = MakeMap(w, h, [](int x, int) { return x < 5 ? 100.0 : 110.0; });
  const GrainMap two = GroupGrains(w, h, d, Options(2.0, 4));
  EXPECT_EQ(two.width, w);
  EXPECT_EQ(two.height, h);
  ASSERT_EQ(two.grains(), 2u);
  EXPECT_EQ(two.pixel_count[0], 30u);
  EXPECT_EQ(two.pixel_count[1], 30u);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_EQ(two.grain_id[Index(x, y, w)], x < 5 ? 0 : 1) << x << "," << y;

  const GrainMap just_below = GroupGrains(w, h, d, Options(9.99, 4));
  EXPECT_EQ(just_below.grains(), 2u);
  for (const double tol : {10.0, 20.0}) {
    const GrainMap one = GroupGrains(w, h, d, Options(tol, 4));
    ASSERT_EQ(one.grains(), 1u) << "tolerance " << tol;
    EXPECT_EQ(one.pixel_count[0], 60u);
    for (const std::int32_t id : one.grain_id) EXPECT_EQ(id, 0);
  }
}

// 2 x 2 blocks alternating 100 / 105 nm on 12 x 8 (6 x 4 blocks): with
// 4-connectivity every block is its own grain of 4 pixels, 24 grains, ids in
// raster order of the blocks' top-left pixels.  With 8-connectivity blocks of
// equal thickness touch at their corners, so the 100 nm blocks form one grain
// and the 105 nm blocks another, 48 pixels each.
TEST(GroupGrains, CheckerboardOfBlocksFourVersusEightConnected) {
  const int w = 12, h = 8;
  const std::vector<float> d =
      MakeMap(w, h, [](int x, int y) { return ((x / 2 + y / 2) % 2 == 0) ? 100.0 : 105.0; });
  const GrainMap four = GroupGrains(w, h, d, Options(2.0, 4));
  ASSERT_EQ(four.grains(), 24u);
  for (const std::size_t c : four.pixel_count) EXPECT_EQ(c, 4u);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_EQ(four.grain_id[Index(x, y, w)], (y / 2) * 6 + x / 2) << x << "," << y;
  // Blocks of 4 pixels are dropped at min_pixels 5.
  const GrainMap none = GroupGrains(w, h, d, Options(2.0, 5));
  EXPECT_EQ(none.grains(), 0u);
  for (const std::int32_t id : none.grain_id) EXPECT_EQ(id, -1);

  const GrainMap eight = GroupGrains(w, h, d, Options(2.0, 4, true));
  ASSERT_EQ(eight.grains(), 2u);
  EXPECT_EQ(eight.pixel_count[0], 48u);
  EXPECT_EQ(eight.pixel_count[1], 48u);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      EXPECT_EQ(eight.grain_id[Index(x, y, w)], ((x / 2 + y / 2) % 2 == 0) ? 0 : 1) << x << "," << y;
}

// Two pixels touching only at a corner, the rest NaN: 8-connectivity joins
// them, 4-connectivity does not.  Both diagonals (down-right and down-left)
// are checked, since the union pass looks up-left and up-right separately.
TEST(GroupGrains, DiagonalOnlyContactJoinsOnlyWithEightConnectivity) {
  const std::vector<float> main_diagonal = {100.f, kNaNf, kNaNf, 100.5f};  // (0,0) and (1,1)
  const std::vector<float> anti_diagonal = {kNaNf, 100.f, 100.5f, kNaNf};  // (1,0) and (0,1)
  for (const auto& d : {main_diagonal, anti_diagonal}) {
    const GrainMap four = GroupGrains(2, 2, d, Options(1.0, 1));
    ASSERT_EQ(four.grains(), 2u);
    EXPECT_EQ(four.pixel_count[0], 1u);
    EXPECT_EQ(four.pixel_count[1], 1u);
    const GrainMap eight = GroupGrains(2, 2, d, Options(1.0, 1, true));
    ASSERT_EQ(eight.grains(), 1u);
    EXPECT_EQ(eight.pixel_count[0], 2u);
    for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(eight.grain_id[i], std::isnan(d[i]) ? -1 : 0) << i;
  }
  // A diagonal contact still obeys the tolerance.
  const std::vector<float> far = {100.f, kNaNf, kNaNf, 103.f};
  EXPECT_EQ(GroupGrains(2, 2, far, Options(1.0, 1, true)).grains(), 2u);
}

// A NaN column through a 100 nm field on 9 x 5 cuts it into a left grain of
// 4·5 = 20 pixels and a right grain of 4·5 = 20; the NaN pixels are −1.  A
// single NaN pixel inside a grain does not split it (it is walked around).
TEST(GroupGrains, NaNPixelsAreOutsideAndSplitRegions) {
  const int w = 9, h = 5;
  const std::vector<float> d = MakeMap(w, h, [](int x, int) { return x == 4 ? kNaN : 100.0; });
  for (const bool eight : {false, true}) {
    const GrainMap m = GroupGrains(w, h, d, Options(2.0, 4, eight));
    ASSERT_EQ(m.grains(), 2u);
    EXPECT_EQ(m.pixel_count[0], 20u);
    EXPECT_EQ(m.pixel_count[1], 20u);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) EXPECT_EQ(m.grain_id[Index(x, y, w)], x < 4 ? 0 : (x == 4 ? -1 : 1));
  }
  std::vector<float> hole(static_cast<std::size_t>(w * h), 100.f);
  hole[Index(4, 2, w)] = kNaNf;
  const GrainMap m = GroupGrains(w, h, hole, Options(2.0, 4));
  ASSERT_EQ(m.grains(), 1u);
  EXPECT_EQ(m.pixel_count[0], 44u);
  EXPECT_EQ(m.grain_id[Index(4, 2, w)], -1);
  // Infinite estimates are treated like NaN, and an all-NaN map has no grain.
  hole[Index(4, 2, w)] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(GroupGrains(w, h, hole, Options(2.0, 4)).grain_id[Index(4, 2, w)], -1);
  const GrainMap empty = GroupGrains(3, 2, std::vector<float>(6, kNaNf), Options(2.0, 1));
  EXPECT_EQ(empty.grains(), 0u);
  for (const std::int32_t id : empty.grain_id) EXPECT_EQ(id, -1);
}

// A 1-pixel island of 130 nm in a 100 nm field (7 x 7): at min_pixels 4 the
// island is −1 and the field one grain of 48 pixels with id 0.  The island
// placed at (0, 0) comes first in raster order, yet the ids stay dense: the
// field is still 0.  At min_pixels 1 the island is a grain too.
TEST(GroupGrains, MinPixelsDropsOnePixelIslandAndRenumbersDensely) {
  const int w = 7, h = 7;
  for (const auto& [ix, iy] : {std::pair<int, int>{3, 3}, std::pair<int, int>{0, 0}}) {
    std::vector<float> d(static_cast<std::size_t>(w * h), 100.f);
    d[Index(ix, iy, w)] = 130.f;
    const GrainMap m = GroupGrains(w, h, d, Options(2.0, 4));
    ASSERT_EQ(m.grains(), 1u);
    EXPECT_EQ(m.pixel_count[0], 48u);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) EXPECT_EQ(m.grain_id[Index(x, y, w)], (x == ix && y == iy) ? -1 : 0);

    const GrainMap all = GroupGrains(w, h, d, Options(2.0, 1));
    ASSERT_EQ(all.grains(), 2u);
    const std::int32_t island = all.grain_id[Index(ix, iy, w)];
    const std::int32_t field = ix == 0 ? 1 : 0;  // raster order of first pixels
    EXPECT_EQ(island, 1 - field);
    EXPECT_EQ(all.pixel_count[static_cast<std::size_t>(island)], 1u);
    EXPECT_EQ(all.pixel_count[static_cast<std::size_t>(field)], 48u);
  }
  // Exactly min_pixels is enough: a 2 x 2 block at min_pixels 4 is kept.
  const std::vector<float> block = MakeMap(4, 2, [](int x, int) { return x < 2 ? 100.0 : 200.0; });
  const GrainMap m = GroupGrains(4, 2, block, Options(2.0, 4));
  ASSERT_EQ(m.grains(), 2u);
  EXPECT_EQ(m.pixel_count[0], 4u);
  EXPECT_EQ(m.pixel_count[1], 4u);
}

// Documented single-linkage drift: D = 100 + 0.5·x nm on 40 x 3 spans 19.5 nm,
// far beyond tolerance_nm = 1, yet neighbours differ by 0.5 nm, so it is one
// grain of 120 pixels.  At tolerance 0.4 nm each column (3 pixels, constant
// in y) is its own grain, id = x.
TEST(GroupGrains, RampIsOneGrainBySingleLinkageDrift) {
  const int w = 40, h = 3;
  const std::vector<float> d = MakeMap(w, h, [](int x, int) { return 100.0 + 0.5 * x; });
  const GrainMap one = GroupGrains(w, h, d, Options(1.0, 4));
  ASSERT_EQ(one.grains(), 1u);
  EXPECT_EQ(one.pixel_count[0], 120u);
  for (const std::int32_t id : one.grain_id) EXPECT_EQ(id, 0);

  const GrainMap columns = GroupGrains(w, h, d, Options(0.4, 1));
  ASSERT_EQ(columns.grains(), 40u);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_EQ(columns.grain_id[Index(x, y, w)], x);
}

// Seeded random maps against the flood fill: thickness from four levels
// (100, 101.5, 104, 110 nm), each pixel copying its left or upper neighbour's
// level with probability 0.7 so that grains are of several sizes, plus
// uniform noise of ±0.6 nm (or none: exact levels, where tolerance 0 matters)
// and 10 % NaN.  The partitions must agree exactly: same ids and counts.
TEST(GroupGrains, MatchesBreadthFirstFloodFillOnRandomMaps) {
  const std::vector<std::pair<int, int>> sizes = {{1, 1}, {1, 23}, {23, 1}, {2, 2}, {7, 5}, {64, 48}};
  const double levels[] = {100.0, 101.5, 104.0, 110.0};
  std::mt19937 rng(20240611u);
  int cases = 0;
  std::size_t grains_seen = 0;
  for (const auto& [w, h] : sizes)
    for (const double noise_nm : {0.0, 0.6})
      for (int rep = 0; rep < 3; ++rep) {
        std::uniform_int_distribution<int> level(0, 3);
        std::uniform_real_distribution<double> unit(0.0, 1.0);
        std::vector<int> lv(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
        std::vector<float> d(lv.size());
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) {
            const std::size_t i = Index(x, y, w);
            const double u = unit(rng);
            if (u < 0.35 && x > 0)
              lv[i] = lv[i - 1];
            else if (u < 0.7 && y > 0)
              lv[i] = lv[Index(x, y - 1, w)];
            else
              lv[i] = level(rng);
            const double v = levels[lv[i]] + noise_nm * (2.0 * unit(rng) - 1.0);
            d[i] = unit(rng) < 0.1 ? kNaNf : static_cast<float>(v);
          }
        for (const bool eight : {false, true})
          for (const double tol : {0.0, 0.5, 1.2, 3.0, 20.0})
            for (const int min_px : {1, 3, 10}) {
              const GrainGroupingOptions o = Options(tol, min_px, eight);
              const GrainMap got = GroupGrains(w, h, d, o);
              const GrainMap want = FloodFill(w, h, d, o);
              const std::string what = std::to_string(w) + "x" + std::to_string(h) + " noise " +
                                       std::to_string(noise_nm) + " rep " + std::to_string(rep) + " tol " +
                                       std::to_string(tol) + " min " + std::to_string(min_px) +
                                       (eight ? " 8-conn" : " 4-conn");
              ASSERT_EQ(got.width, w) << what;
              ASSERT_EQ(got.height, h) << what;
              ASSERT_EQ(got.pixel_count, want.pixel_count) << what;
              ASSERT_EQ(got.grain_id, want.grain_id) << what;
              ++cases;
              grains_seen += got.grains();
            }
      }
  EXPECT_EQ(cases, 6 * 2 * 3 * 2 * 5 * 3);
  EXPECT_GT(grains_seen, 1000u);  // the comparison is not vacuous
}

// A 64 x 48 map where the flood fill is checked to produce both kept and
// dropped components at once, with 8-connectivity making a difference.
TEST(GroupGrains, RandomMapExercisesDroppedComponentsAndConnectivity) {
  const int w = 64, h = 48;
  std::mt19937 rng(7u);
  std::uniform_int_distribution<int> level(0, 2);
  std::vector<float> d(static_cast<std::size_t>(w * h));
  for (float& v : d) v = static_cast<float>(100.0 + 5.0 * level(rng));
  const GrainMap four = GroupGrains(w, h, d, Options(1.0, 3));
  const GrainMap eight = GroupGrains(w, h, d, Options(1.0, 3, true));
  EXPECT_EQ(four.grain_id, FloodFill(w, h, d, Options(1.0, 3)).grain_id);
  EXPECT_EQ(eight.grain_id, FloodFill(w, h, d, Options(1.0, 3, true)).grain_id);
  std::size_t dropped = 0, kept = 0;
  for (const std::int32_t id : four.grain_id) (id < 0 ? dropped : kept) += 1;
  EXPECT_GT(dropped, 0u);
  EXPECT_GT(kept, 0u);
  EXPECT_LT(eight.grains(), four.grains());
}

TEST(GroupGrains, BadInputsThrowInputError) {
  const std::vector<float> d(6, 100.f);
  EXPECT_THROW(GroupGrains(0, 6, {}, Options(2.0, 1)), InputError);
  EXPECT_THROW(GroupGrains(6, -1, d, Options(2.0, 1)), InputError);
  EXPECT_THROW(GroupGrains(2, 3, std::vector<float>(5, 100.f), Options(2.0, 1)), InputError);
  try {
    GroupGrains(2, 3, std::vector<float>(5, 100.f), Options(2.0, 1));
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("grain grouping: the thickness map has 5 values but the image is 2 x 3"), std::string::npos)
        << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  EXPECT_THROW(GroupGrains(2, 3, d, Options(kNaN, 1)), InputError);
  EXPECT_THROW(GroupGrains(2, 3, d, Options(std::numeric_limits<double>::infinity(), 1)), InputError);
  EXPECT_THROW(GroupGrains(2, 3, d, Options(-0.1, 1)), InputError);
  EXPECT_THROW(GroupGrains(2, 3, d, Options(2.0, 0)), InputError);
  EXPECT_THROW(GroupGrains(2, 3, d, Options(2.0, -3)), InputError);
  EXPECT_NO_THROW(GroupGrains(2, 3, d, Options(0.0, 1)));
}

// ---------------------------------------------------------------- histogram

// {100.2, 100.9, 101.0, 103.7, NaN, 99.5} at 1 nm: first edge floor(99.5) =
// 99, bins [99,100) [100,101) [101,102) [102,103) [103,104) hold 1 2 1 0 1
// (101.0 sits on an edge and goes up; the NaN is skipped).
TEST(MakeGrainHistogram, CountsGrainsOnKnownList) {
  const GrainHistogram hist = MakeGrainHistogram({100.2, 100.9, 101.0, 103.7, kNaN, 99.5}, 1.0);
  EXPECT_EQ(hist.bin_nm, 1.0);
  EXPECT_EQ(hist.first_edge_nm, 99.0);
  EXPECT_EQ(hist.count, (std::vector<std::size_t>{1, 2, 1, 0, 1}));
}

// Negative values and a non-unit bin: {−1.2, −0.3, 0.0, 0.4} at 0.5 nm, first
// edge floor(−2.4)·0.5 = −1.5, bins [−1.5,−1) [−1,−0.5) [−0.5,0) [0,0.5).
// Exact edges at 2.5 nm: {0, 5, 7.5} → [0,2.5) [2.5,5) [5,7.5) [7.5,10).
TEST(MakeGrainHistogram, NegativeStartAndValuesOnEdges) {
  const GrainHistogram a = MakeGrainHistogram({-1.2, -0.3, 0.0, 0.4}, 0.5);
  EXPECT_EQ(a.first_edge_nm, -1.5);
  EXPECT_EQ(a.count, (std::vector<std::size_t>{1, 0, 1, 2}));
  const GrainHistogram b = MakeGrainHistogram({7.5, 0.0, 5.0}, 2.5);
  EXPECT_EQ(b.first_edge_nm, 0.0);
  EXPECT_EQ(b.count, (std::vector<std::size_t>{1, 0, 1, 1}));
  const GrainHistogram one = MakeGrainHistogram({118.3}, 2.0);
  EXPECT_EQ(one.first_edge_nm, 118.0);
  EXPECT_EQ(one.count, (std::vector<std::size_t>{1}));
}

// Every value lands in a bin whose edges enclose it, and the total is the
// number of finite values, for values at awkward bin widths.
TEST(MakeGrainHistogram, EveryValueInsideItsBinEdges) {
  std::mt19937 rng(3u);
  std::uniform_real_distribution<double> u(95.0, 140.0);
  for (const double bin : {0.1, 0.3, 0.7, 1.0, 2.5}) {
    std::vector<double> v(500);
    for (double& x : v) x = std::round(u(rng) * 10.0) / 10.0;  // many values near edges
    const GrainHistogram hist = MakeGrainHistogram(v, bin);
    std::size_t total = 0;
    for (const std::size_t c : hist.count) total += c;
    EXPECT_EQ(total, v.size()) << "bin " << bin;
    // Recount with the same edges, by search.
    std::vector<std::size_t> recount(hist.count.size(), 0);
    for (const double x : v) {
      std::size_t k = 0;
      while (k + 1 < hist.count.size() && x >= hist.first_edge_nm + static_cast<double>(k + 1) * bin) ++k;
      ++recount[k];
    }
    EXPECT_EQ(hist.count, recount) << "bin " << bin;
  }
}

TEST(MakeGrainHistogram, EmptyAndAllNaNGiveNoBins) {
  const GrainHistogram empty = MakeGrainHistogram({}, 1.0);
  EXPECT_TRUE(empty.count.empty());
  EXPECT_EQ(empty.first_edge_nm, 0.0);
  EXPECT_EQ(empty.bin_nm, 1.0);
  EXPECT_TRUE(MakeGrainHistogram({kNaN, kNaN}, 0.5).count.empty());
}

TEST(MakeGrainHistogram, BadInputsThrowInputError) {
  EXPECT_THROW(MakeGrainHistogram({100.0}, 0.0), InputError);
  EXPECT_THROW(MakeGrainHistogram({100.0}, -1.0), InputError);
  EXPECT_THROW(MakeGrainHistogram({100.0}, kNaN), InputError);
  EXPECT_THROW(MakeGrainHistogram({100.0}, std::numeric_limits<double>::infinity()), InputError);
  EXPECT_THROW(MakeGrainHistogram({}, 0.0), InputError);  // bin_nm is checked even with nothing to count
  EXPECT_THROW(MakeGrainHistogram({100.0, std::numeric_limits<double>::infinity()}, 1.0), InputError);
  EXPECT_THROW(MakeGrainHistogram({0.0, 1e6}, 1e-3), InputError);  // 10^9 bins
}

// Histogram of the grains found on a map: three flat bands 100, 104, 111 nm
// give one grain each; with their thicknesses the histogram at 5 nm has
// bins [100,105) [105,110) [110,115) holding 2 0 1.
TEST(MakeGrainHistogram, OfGroupedGrains) {
  const int w = 9, h = 4;
  const std::vector<float> d =
      MakeMap(w, h, [](int x, int) { return x < 3 ? 100.0 : (x < 6 ? 104.0 : 111.0); });
  const GrainMap m = GroupGrains(w, h, d, Options(2.0, 4));
  ASSERT_EQ(m.grains(), 3u);
  std::vector<double> thickness(m.grains(), 0.0);  // mean D per grain: sums of 12 exact values, then divided
  for (std::size_t i = 0; i < d.size(); ++i) thickness[static_cast<std::size_t>(m.grain_id[i])] += d[i];
  for (std::size_t g = 0; g < m.grains(); ++g) thickness[g] /= static_cast<double>(m.pixel_count[g]);
  EXPECT_EQ(thickness, (std::vector<double>{100.0, 104.0, 111.0}));
  const GrainHistogram hist = MakeGrainHistogram(thickness, 5.0);
  EXPECT_EQ(hist.first_edge_nm, 100.0);
  EXPECT_EQ(hist.count, (std::vector<std::size_t>{2, 0, 1}));
}

}  // namespace
}  // namespace filmcolor
