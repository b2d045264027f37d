// The ambiguity search (invert/ambiguity.h): exact scans against a brute
// force written here, kd-tree candidates against the exact answer, and
// colours that are ambiguous by construction.
#include "invert/ambiguity.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "common/colour/ciede2000.h"
#include "common/optics/facet_model.h"
#include "common/core/units.h"
#include "invert_test_util.h"

namespace filmcolor {
namespace {

using filmcolor_test::FixtureTable;

struct Brute {
  std::uint32_t node = NodeMatch::kNone;
  double de = std::numeric_limits<double>::infinity();
};

// The definition, node by node over the slice.
Brute BruteForce(const Table& t, const SliceNodes& s, const Vec3& lab, double theta, double d, const Neighbourhood& h) {
  Brute b;
  for (std::size_t i = 0; i < s.nodes.size(); ++i) {
    const auto c = t.Coords(s.nodes[i]);
    const double th = t.axes.theta_m_deg[c.iTheta];
    const double dd = LocalThicknessNm(t.axes.d0_nm[c.iD0], DegToRad(th), t.facet_length_nm);
    if (std::abs(dd - d) < h.thickness_nm && std::abs(th - theta) <= h.theta_m_deg) continue;
    const double de = DeltaE2000(lab, {s.lab[3 * i], s.lab[3 * i + 1], s.lab[3 * i + 2]});
    if (de < b.de) b = Brute{s.nodes[i], de};
  }
  return b;
}

// θm and D = D0 + L tan θm of a table node (the "answer" a query came from).
struct NodeAnswer {
  double theta_m_deg, thickness_nm;
};
NodeAnswer GeometryOf(const Table& t, std::uint32_t node) {
  const auto c = t.Coords(node);
  const double th = t.axes.theta_m_deg[c.iTheta];
  return {th, LocalThicknessNm(t.axes.d0_nm[c.iD0], DegToRad(th), t.facet_length_nm)};
}

Vec3 NodeLab(const Table& t, std::size_t node) { return {t.lab[3 * node], t.lab[3 * node + 1], t.lab[3 * node + 2]}; }

TEST(AlternativeFinder, ExactScanEqualsTheDefinitionOnAPaperSlice) {
  const Table& t = FixtureTable();
  const SliceNodes slice = CollectValidNodes(t, t.axes.nD0() / 2, 3);
  const NodeSearch search(slice.lab, slice.nodes, SearchOptions{});
  const AlternativeFinder finder(t, slice, search, 64);
  ASSERT_TRUE(finder.exact());
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-3, 3);
  const Neighbourhood hoods[] = {{50.0, 1.0}, {50.0, std::numeric_limits<double>::infinity()}, {5.0, 0.5}};
  int found = 0;
  for (int q = 0; q < 300; ++q) {
    // A slice colour plus noise; the "answer" is the node it came from.
    const std::size_t i = rng() % slice.nodes.size();
    const Vec3 lab = {slice.lab[3 * i] + u(rng), slice.lab[3 * i + 1] + u(rng), slice.lab[3 * i + 2] + u(rng)};
    const auto [th, d] = GeometryOf(t, slice.nodes[i]);
    for (const Neighbourhood& h : hoods) {
      const Alternative a = finder.Find(lab, th, d, h);
      const Brute b = BruteForce(t, slice, lab, th, d, h);
      ASSERT_EQ(a.node, b.node) << q;
      if (b.node == NodeMatch::kNone) continue;
      ++found;
      EXPECT_DOUBLE_EQ(a.delta_e00, b.de);
      const auto ac = t.Coords(a.node);
      EXPECT_DOUBLE_EQ(a.theta_m_deg, t.axes.theta_m_deg[ac.iTheta]);
      EXPECT_DOUBLE_EQ(a.d0_nm, t.axes.d0_nm[ac.iD0]);
      EXPECT_TRUE(std::abs(a.thickness_nm - d) >= h.thickness_nm || std::abs(a.theta_m_deg - th) > h.theta_m_deg);
    }
  }
  EXPECT_GT(found, 600);
  // Colours anywhere (dark, brighter than white, saturated): the scan with
  // its lower-bound cut-offs must still be the full scan.
  std::uniform_real_distribution<double> l(0, 110), ab(-60, 60);
  for (int q = 0; q < 300; ++q) {
    const Vec3 lab = {l(rng), ab(rng), ab(rng)};
    const auto [th, d] = GeometryOf(t, slice.nodes[rng() % slice.nodes.size()]);
    for (const Neighbourhood& h : hoods) {
      const Alternative a = finder.Find(lab, th, d, h);
      const Brute b = BruteForce(t, slice, lab, th, d, h);
      ASSERT_EQ(a.node, b.node) << q;
      if (b.node != NodeMatch::kNone) {
        EXPECT_DOUBLE_EQ(a.delta_e00, b.de) << q;
      }
    }
  }
}

TEST(AlternativeFinder, AProofLimitProvesEveryAlternativeWithinItAndBoundsTheOthers) {
  // The inversion's use: the limit is the answer's ΔE00 plus the proof gap.
  const Table& t = FixtureTable();
  const SliceNodes slice = CollectValidNodes(t, t.axes.nD0() / 2, 3);
  const NodeSearch search(slice.lab, slice.nodes, SearchOptions{});
  const AlternativeFinder finder(t, slice, search, 64);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-2, 2);
  const Neighbourhood hood{50.0, 1.0};
  int proved = 0, bounded = 0;
  for (int q = 0; q < 400; ++q) {
    const std::size_t i = rng() % slice.nodes.size();
    const Vec3 lab = {slice.lab[3 * i] + u(rng), slice.lab[3 * i + 1] + u(rng), slice.lab[3 * i + 2] + u(rng)};
    const auto [th, d] = GeometryOf(t, slice.nodes[i]);
    const Brute b = BruteForce(t, slice, lab, th, d, hood);
    if (b.node == NodeMatch::kNone) continue;
    for (const double limit : {1.0, 4.0, 10.0}) {
      const Alternative a = finder.Find(lab, th, d, hood, limit);
      ASSERT_NE(a.node, NodeMatch::kNone);
      if (b.de <= limit) {
        ASSERT_TRUE(a.proved);
        ASSERT_EQ(a.node, b.node);
        EXPECT_DOUBLE_EQ(a.delta_e00, b.de);
        ++proved;
      } else {
        ASSERT_FALSE(a.proved);  // the best found: above the limit, at least the minimum
        EXPECT_GT(a.delta_e00, limit);
        EXPECT_GE(a.delta_e00, b.de);
        EXPECT_TRUE(std::abs(a.thickness_nm - d) >= hood.thickness_nm || std::abs(a.theta_m_deg - th) > hood.theta_m_deg);
        ++bounded;
      }
    }
  }
  EXPECT_GT(proved, 200);
  EXPECT_GT(bounded, 100);
}

TEST(AlternativeFinder, KdCandidatesAreABoundAndExactWithEveryPoint) {
  const Table& t = FixtureTable();
  const SliceNodes all = CollectValidNodes(t, std::nullopt, std::nullopt);
  const NodeSearch search(all.lab, all.nodes, SearchOptions{});
  const AlternativeFinder few(t, all, search, 64, 0), every(t, all, search, search.point_count(), 0);
  ASSERT_FALSE(few.exact());
  std::mt19937_64 rng(9);
  const Neighbourhood h{50.0, 1.0};
  int agree = 0, found = 0;
  for (int q = 0; q < 40; ++q) {
    const std::size_t i = rng() % all.nodes.size();
    const Vec3 lab = {all.lab[3 * i], all.lab[3 * i + 1], all.lab[3 * i + 2]};
    const auto [th, d] = GeometryOf(t, all.nodes[i]);
    const Brute b = BruteForce(t, all, lab, th, d, h);
    // With every point as a candidate the kd path is the definition (merged
    // duplicates carry the lowest node, as the brute force's "<" does).
    const Alternative e = every.Find(lab, th, d, h);
    ASSERT_EQ(e.node == NodeMatch::kNone, b.node == NodeMatch::kNone);
    if (b.node == NodeMatch::kNone) continue;
    EXPECT_DOUBLE_EQ(e.delta_e00, b.de) << q;
    // With 64 candidates the gap can only be overestimated (or not found).
    const Alternative a = few.Find(lab, th, d, h);
    if (a.node == NodeMatch::kNone) continue;
    ++found;
    EXPECT_GE(a.delta_e00, b.de - 1e-12) << q;
    agree += a.delta_e00 == b.de;
  }
  EXPECT_GT(found, 20);
  EXPECT_GT(agree, found / 2);
}

// A hand-made table: one D0, θm = −2..2 (1° step), one α, L = 200 nm.
// θm = −2° and +2° are given the same colour by construction (an ambiguous
// pair, the other flank); θm = 0 is far from every other node.
Table HandTable() {
  Table t;
  t.axes.d0_nm = {100};
  t.axes.theta_m_deg = {-2, -1, 0, 1, 2};
  t.axes.roughness = {0};
  t.facet_length_nm = 200;
  t.lab = {60, 20, -10, 40, 5, 5, 80, -30, 40, 45, 8, 2, 60, 20, -10};
  t.valid.assign(5, 1);
  t.flags.assign(5, 0);
  return t;
}

TEST(AlternativeFinder, AConstructedFlankPairIsAmbiguousAndAFarColourIsNot) {
  const Table t = HandTable();
  const SliceNodes s = CollectValidNodes(t, 0, 0);
  const NodeSearch search(s.lab, s.nodes, SearchOptions{});
  const AlternativeFinder f(t, s, search, 8);
  const double d_minus2 = LocalThicknessNm(100, DegToRad(-2.0), 200);
  // The pair's colour: answered at −2° (ties → lower node), alternative +2° at gap 0.
  const NodeMatch m = search.Nearest(NodeLab(t, 0));
  ASSERT_EQ(m.node, 0u);
  Alternative a = f.Find(NodeLab(t, 0), -2, d_minus2, Neighbourhood{50, 1});
  EXPECT_EQ(a.node, 4u);
  EXPECT_EQ(a.delta_e00, 0.0);
  EXPECT_EQ(a.theta_m_deg, 2.0);
  EXPECT_NEAR(a.thickness_nm, 100 + 200 * std::tan(DegToRad(2.0)), 1e-9);
  // The far colour: its best alternative is the nearest other node, far away.
  a = f.Find(NodeLab(t, 2), 0, 100, Neighbourhood{50, 1});
  ASSERT_NE(a.node, NodeMatch::kNone);
  EXPECT_GT(a.delta_e00, 20.0);
  EXPECT_DOUBLE_EQ(a.delta_e00, std::min(DeltaE2000(NodeLab(t, 2), NodeLab(t, 0)),
                                         DeltaE2000(NodeLab(t, 2), NodeLab(t, 4))));
  // Order check semantics (θm unbounded): +2° is 13.97 nm thicker than −2°,
  // outside a 5 nm gap but inside a 20 nm one, where nothing is outside.
  a = f.Find(NodeLab(t, 0), -2, d_minus2, Neighbourhood{5, std::numeric_limits<double>::infinity()});
  EXPECT_EQ(a.node, 4u);
  a = f.Find(NodeLab(t, 0), -2, d_minus2, Neighbourhood{20, std::numeric_limits<double>::infinity()});
  EXPECT_EQ(a.node, NodeMatch::kNone);
  EXPECT_TRUE(std::isnan(a.delta_e00));
  // A θm neighbourhood of 4° covers the whole axis: no alternative.
  EXPECT_EQ(f.Find(NodeLab(t, 0), -2, d_minus2, Neighbourhood{50, 4}).node, NodeMatch::kNone);
}

TEST(AlternativeFinder, AMidpointBetweenTwoDistinctNodesHasASmallGap) {
  // Halfway (in Lab) between two nodes more than 3° apart whose colours are
  // within 2 ΔE00 of each other: either answer is as good.  In one paper
  // slice (one D0) no such pair exists (the colour moves monotonically with
  // θm); across D0 (free mode) the same D = D0 + L tan θm is reached by many
  // (D0, θm) splits of nearly the same colour.
  const Table& t = FixtureTable();
  const SliceNodes s = CollectValidNodes(t, std::nullopt, 3);
  const NodeSearch search(s.lab, s.nodes, SearchOptions{});
  const AlternativeFinder f(t, s, search, 64);
  int pairs = 0;
  for (std::size_t i = 0; i < s.nodes.size(); ++i)
    for (std::size_t j = i + 1; j < s.nodes.size(); ++j) {
      const Vec3 a = {s.lab[3 * i], s.lab[3 * i + 1], s.lab[3 * i + 2]};
      const Vec3 b = {s.lab[3 * j], s.lab[3 * j + 1], s.lab[3 * j + 2]};
      const double ti = t.axes.theta_m_deg[t.Coords(s.nodes[i]).iTheta];
      const double tj = t.axes.theta_m_deg[t.Coords(s.nodes[j]).iTheta];
      if (pairs >= 300 || std::abs(ti - tj) <= 3.0 || DeltaE2000(a, b) > 2.0) continue;
      ++pairs;
      const Vec3 mid = {(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2};
      const NodeMatch m = ExhaustiveNearest(s.lab, s.nodes, mid);
      const auto [th, d] = GeometryOf(t, m.node);
      const Alternative alt = f.Find(mid, th, d, Neighbourhood{50, 1});
      ASSERT_NE(alt.node, NodeMatch::kNone);
      // The other end of the pair is outside the answer's neighbourhood, so
      // the gap is at most its ΔE00 minus the answer's.
      const double other = std::abs(th - ti) > 1 ? DeltaE2000(mid, a) : DeltaE2000(mid, b);
      EXPECT_LE(alt.delta_e00 - m.delta_e00, other - m.delta_e00 + 1e-12);
      EXPECT_LT(alt.delta_e00 - m.delta_e00, 1.0);
    }
  EXPECT_EQ(pairs, 300);
}

}  // namespace
}  // namespace filmcolor
