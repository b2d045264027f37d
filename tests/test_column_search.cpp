// The exact column search (invert/column_search.h) against a scan of every
// node written here and against the exhaustive search of node_search.h:
// colours near the column and anywhere in the gamut, with and without a
// filter, ties, a proof limit.
#include "invert/column_search.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "common/colour/ciede2000.h"
#include "invert_test_util.h"

namespace filmcolor {
namespace {

using filmcolor_test::FixtureTable;

constexpr double kInf = std::numeric_limits<double>::infinity();

// The definition: the least ΔE00 over the kept nodes, ties → lower position.
template <typename Keep>
std::pair<double, std::size_t> Scan(const Vec3& lab, const ColumnColours& c, Keep keep) {
  double best = kInf;
  std::size_t best_j = kNoNode;
  for (std::size_t j = 0; j < c.size(); ++j) {
    if (!keep(j)) continue;
    const double e = DeltaE2000(lab, c.lab[j]);
    if (e < best) {
      best = e;
      best_j = j;
    }
  }
  return {best, best_j};
}

// Colours near the column's (jittered by up to a few ΔE00) and anywhere.
std::vector<Vec3> Queries(const ColumnColours& c, int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> jitter(0, 1.0);
  std::uniform_real_distribution<double> L(5, 95), ab(-60, 60);
  std::vector<Vec3> q;
  for (int i = 0; i < n; ++i) {
    if (i % 3 == 2) {
      q.push_back({L(rng), ab(rng), ab(rng)});
    } else {
      const Vec3& p = c.lab[static_cast<std::size_t>(i * 7) % c.size()];
      const double s = i % 2 ? 0.3 : 3.0;
      q.push_back({p[0] + s * jitter(rng), p[1] + s * jitter(rng), p[2] + s * jitter(rng)});
    }
  }
  return q;
}

TEST(ExactBest, EqualsTheScanOnEveryColumnOfTheFixtureTable) {
  const Table& t = FixtureTable();
  std::vector<float> scratch;
  std::size_t checked = 0;
  for (std::size_t id = 0; id < t.axes.nD0(); id += 3)
    for (std::size_t ia = 0; ia < t.axes.nAlpha(); ia += 2) {
      const ColumnColours c = TableColumnColours(t, id, ia);
      ASSERT_GT(c.size(), 10u);
      for (const Vec3& q : Queries(c, 60, 100 * id + ia)) {
        const auto all = [](std::size_t) { return true; };
        const auto [e, j] = ExactBest(q, c, all, scratch);
        const auto [e_ref, j_ref] = Scan(q, c, all);
        ASSERT_EQ(j, j_ref) << "query " << q[0] << " " << q[1] << " " << q[2];
        ASSERT_EQ(e, e_ref);
        ++checked;
      }
    }
  EXPECT_GT(checked, 1000u);
}

TEST(ExactBest, EqualsTheScanUnderAFilter) {
  // The ambiguity's use: every node outside a window of θm positions.
  const Table& t = FixtureTable();
  const ColumnColours c = TableColumnColours(t, t.axes.nD0() / 2, 1);
  std::vector<float> scratch;
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<std::size_t> pos(0, c.size() - 1);
  for (const Vec3& q : Queries(c, 300, 9)) {
    const std::size_t centre = pos(rng), half = 1 + pos(rng) % 12;
    const auto outside = [&](std::size_t j) { return j + half < centre || j > centre + half; };
    const auto [e, j] = ExactBest(q, c, outside, scratch);
    const auto [e_ref, j_ref] = Scan(q, c, outside);
    ASSERT_EQ(j, j_ref);
    ASSERT_EQ(e, e_ref);
  }
  // Nothing kept: no node.
  const auto none = [](std::size_t) { return false; };
  EXPECT_EQ(ExactBest(Vec3{50, 0, 0}, c, none, scratch).second, kNoNode);
}

TEST(ExactBest, TiesGoToTheLowerPositionAndBadInputGivesNoNode) {
  ColumnColours c;
  for (const Vec3& lab : {Vec3{60, 20, -30}, Vec3{40, 10, 10}, Vec3{40, 10, 10}, Vec3{70, -5, 5}})
    AddColumnNode(c, lab, 0, ScreenMetricAt(lab));
  std::vector<float> scratch;
  const auto all = [](std::size_t) { return true; };
  EXPECT_EQ(ExactBest(Vec3{41, 10, 10}, c, all, scratch).second, 1u);
  // With position 1 filtered out the twin at 2 answers.
  EXPECT_EQ(ExactBest(Vec3{41, 10, 10}, c, [](std::size_t j) { return j != 1; }, scratch).second, 2u);
  EXPECT_EQ(ExactBest(Vec3{std::nan(""), 0, 0}, c, all, scratch).second, kNoNode);
  EXPECT_EQ(ExactBest(Vec3{50, 0, 0}, ColumnColours{}, all, scratch).second, kNoNode);
}

TEST(ExactBest, ALimitProvesMinimaUpToItAndBoundsTheRest) {
  const Table& t = FixtureTable();
  const ColumnColours c = TableColumnColours(t, t.axes.nD0() / 3, 2);
  std::vector<float> scratch;
  std::size_t within = 0, beyond = 0;
  for (const Vec3& q : Queries(c, 600, 21)) {
    const auto all = [](std::size_t) { return true; };
    const auto [e_ref, j_ref] = Scan(q, c, all);
    for (const double limit : {0.5, 2.0, 8.0}) {
      const auto [e, j] = ExactBest(q, c, all, scratch, limit);
      ASSERT_NE(j, kNoNode);
      ASSERT_EQ(e, DeltaE2000(q, c.lab[j]));  // always a real node's value
      if (e_ref <= limit) {
        ASSERT_EQ(j, j_ref);  // within the limit: the exact minimum
        ++within;
      } else {
        ASSERT_GT(e, limit);  // beyond it: the best found, above the limit
        ASSERT_GE(e, e_ref);
        ++beyond;
      }
    }
  }
  EXPECT_GT(within, 200u);
  EXPECT_GT(beyond, 200u);
}

TEST(ExactNearestNode, EqualsTheExhaustiveSearchOnASlice) {
  const Table& t = FixtureTable();
  const SliceNodes slice = CollectValidNodes(t, t.axes.nD0() / 2, 0);
  const ColumnColours c = SliceColumnColours(t, slice);
  ASSERT_EQ(c.size(), slice.nodes.size());
  std::vector<float> scratch;
  for (const Vec3& q : Queries(c, 400, 4)) {
    const NodeMatch m = ExactNearestNode(q, c, scratch);
    const NodeMatch ref = ExhaustiveNearest(slice.lab, slice.nodes, q);
    ASSERT_EQ(m.node, ref.node);
    ASSERT_EQ(m.delta_e00, ref.delta_e00);
    EXPECT_TRUE(m.exact);
  }
}

}  // namespace
}  // namespace filmcolor
