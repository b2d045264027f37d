// The nearest colour among a few thousand model colours (one θm column of
// paper mode, one D0 slice of grain mode, a column of a fitted D0 field):
// the joint fit's screened search and an exact search that uses the same
// screen as its starting point.
//
// Screen: CIEDE2000 linearised at each node (LinearisedDeltaE2000,
// common/colour/ciede2000.h), ΔE00² ≈ wL dL² + qaa da² + qab da db + qbb db²,
// in single precision over the whole set at once (vectorised).  Near the
// set it ranks the nodes as ΔE00 does; far from it (a colour the model does
// not explain) it does not.
//
// Exact search (ExactBest): the exact ΔE00 at the node the screen ranks
// first, then every other node unless a lower bound rules it out
// (ColumnBound: the certified radius in the search space φ and the
// ΔL*/ΔC*ab/hue-chord bound of common/colour/ciede2000_bound.h, and the
// lightness term ΔE00 ≥ |ΔL′|/S_L of Sharma, Wu & Dalal 2005 eqs. 8, 15,
// 22).  Its answer is the exhaustive scan's (ties → the lower position),
// whatever the screen's ranking: the screen only decides how soon the
// bound is tight.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "common/colour/ciede2000.h"
#include "common/colour/ciede2000_bound.h"
#include "common/colour/colour.h"
#include "common/table/table.h"
#include "invert/global_fit.h"
#include "invert/node_search.h"

namespace filmcolor {

// The valid model colours of a small node set (a θm column at one D0 and α,
// or any slice), in the set's order: Lab per node, as double and as float
// structure-of-arrays for the screen, with the CIEDE2000 metric linearised
// at the node.  Per node also C*ab and its unit hue vector and φ (the lower
// bounds), and the set's L* and C*ab range.
struct ColumnColours {
  std::vector<Vec3> lab;
  std::vector<float> L, a, b, wL, qaa, qab, qbb;
  std::vector<double> chroma, hue_a, hue_b;
  std::vector<Vec3> phi;  // LabToCiede2000SearchSpace of each node
  std::vector<float> phi_l, phi_a, phi_b;  // the same in single precision (the exact search's pre-test)
  std::vector<std::uint32_t> theta_index;  // into the θm axis
  std::vector<std::uint32_t> node;         // the table node (TableColumnColours, SliceColumnColours)
  LabRange range{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(), 0.0};
  std::size_t size() const { return lab.size(); }
};

// The screen's metric at one node, in single precision.
struct ScreenMetric {
  float wL, qaa, qab, qbb;
};
ScreenMetric ScreenMetricAt(const Vec3& lab);

// Appends one node (its metric computed by the caller, who may have it).
void AddColumnNode(ColumnColours& c, const Vec3& lab, std::uint32_t theta_index, const ScreenMetric& m);

// The table's valid nodes of its (D0 index id, α index ia) column.
ColumnColours TableColumnColours(const Table& table, std::size_t id, std::size_t ia);
// The finite nodes of a slice (CollectValidNodes), in its order.
ColumnColours SliceColumnColours(const Table& table, const SliceNodes& slice);

// The screen of one colour (L, a, b) over every node: q[j] for each,
// returning the smallest.
float ScreenColumn(const ColumnColours& column, float L, float a, float b, float* q);

// The squared single-precision distance in φ from phi_q to every node, into
// d2 (the exact search's pre-test).
void PhiDistanceSq(const ColumnColours& column, const Vec3& phi_q, float* d2);

// The joint fit's screened best node: the screen, then the exact ΔE00 at
// its `candidates` best (every node when candidates = 0); with
// far_exhaustive, a colour the screen puts beyond ≈ 3 ΔE00 from every node
// is compared with every node a lower bound does not rule out.  Returns
// (ΔE00, position); (∞, 0) on an empty set.  Not exact near the set: the
// screen's ranking decides (measured in tests/test_joint_fit.cpp).
std::pair<double, std::uint32_t> ScreenedBestNode(const Vec3& lab, const ColumnColours& column, int candidates,
                                                  bool far_exhaustive, std::vector<float>& q);

// Lower bounds of ΔE00 from one colour to the nodes of a set, valid for
// every node whose ΔE00 is at most `limit`.
class ColumnBound {
 public:
  ColumnBound(const ColumnColours& column, const Vec3& lab, double limit);
  // The same where φ(lab) (LabToCiede2000SearchSpace) is already known.
  ColumnBound(const ColumnColours& column, const Vec3& lab, const Vec3& phi_q, double limit);
  // False only where ΔE00(lab, node j) > best for certain (best ≤ limit).
  bool MayBeat(std::size_t j, double best) const;
  // A node whose single-precision φ distance² (PhiDistanceSq) is
  // above this is beyond the certified radius whatever the rounding (a
  // margin of 1e-4 relative and 1e-3 absolute over the float error of
  // coordinates below 10³).
  float PhiPretestSq() const { return static_cast<float>(radius_sq_ * (1 + 1e-4) + 1e-3); }

 private:
  const ColumnColours& c_;
  Vec3 lab_;
  Ciede2000LowerBound::Weights w_;
  double radius_sq_;
  Vec3 phi_q_;
  double cq_, uq_a_, uq_b_;
};

// The exact CIEDE2000 minimum over the nodes j with keep(j): (ΔE00,
// position), ties → the lower position; (∞, npos) when no node is kept or
// the colour is not finite.  `q` is scratch (the screen's values).  With a
// finite `limit` the proof covers minima up to it: a returned ΔE00 above
// the limit is the best found, and no kept node is within the limit (the
// minimum lies between the two).
constexpr std::size_t kNoNode = static_cast<std::size_t>(-1);
template <typename Keep>
std::pair<double, std::size_t> ExactBest(const Vec3& lab, const ColumnColours& column, Keep keep,
                                         std::vector<float>& q,
                                         double limit = std::numeric_limits<double>::infinity()) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const std::size_t n = column.size();
  if (n == 0 || !std::isfinite(lab[0]) || !std::isfinite(lab[1]) || !std::isfinite(lab[2])) return {kInf, kNoNode};
  // q holds the screen's values, then the φ distances² (the pre-test).
  q.resize(2 * n);
  const Vec3 phi_q = LabToCiede2000SearchSpace(lab);
  float* d2 = q.data() + n;
  ScreenColumn(column, static_cast<float>(lab[0]), static_cast<float>(lab[1]), static_cast<float>(lab[2]), q.data());
  PhiDistanceSq(column, phi_q, d2);
  // The start: the kept node the screen ranks first, and with a finite
  // limit its next three (the best found beyond the limit is then the
  // exact minimum far more often: on a 0.05° column, outside a ±1° window,
  // 99.9 % of pixels against 97.3 % from one start).
  constexpr std::size_t kMaxStart = 4;
  const std::size_t n_start = std::isfinite(limit) ? kMaxStart : 1;
  std::array<std::size_t, kMaxStart> start{};
  std::array<float, kMaxStart> q_start{};
  std::size_t started = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (!keep(j) || (started == n_start && !(q[j] < q_start[n_start - 1]))) continue;
    std::size_t k = started < n_start ? started++ : n_start - 1;
    for (; k > 0 && q[j] < q_start[k - 1]; --k) {
      start[k] = start[k - 1];
      q_start[k] = q_start[k - 1];
    }
    start[k] = j;
    q_start[k] = q[j];
  }
  if (started == 0) return {kInf, kNoNode};
  double best = kInf;
  std::size_t best_j = kNoNode;
  const auto consider = [&](std::size_t j) {
    const double e = DeltaE2000(lab, column.lab[j]);
    if (e < best || (e == best && j < best_j)) {
      best = e;
      best_j = j;
    }
  };
  for (std::size_t k = 0; k < started; ++k) consider(start[k]);
  const auto started_at = [&](std::size_t j) {
    for (std::size_t k = 0; k < started; ++k)
      if (start[k] == j) return true;
    return false;
  };
  if (!std::isfinite(best)) {  // no bound to start from: every kept node
    for (std::size_t j = 0; j < n; ++j)
      if (keep(j) && !started_at(j)) consider(j);
    return {best, best_j};
  }
  const ColumnBound bound(column, lab, phi_q, std::min(best, limit));
  const float pretest = bound.PhiPretestSq();
  for (std::size_t j = 0; j < n; ++j)
    if (d2[j] <= pretest && keep(j) && bound.MayBeat(j, std::min(best, limit)) && !started_at(j)) consider(j);
  return {best, best_j};
}

// The exact nearest node of the set as a NodeMatch (exact = true; node =
// kNone on an empty set or a colour that is not finite).
NodeMatch ExactNearestNode(const Vec3& lab, const ColumnColours& column, std::vector<float>& q);
// The same for every colour, in parallel.
std::vector<NodeMatch> ExactNearestNodes(const ColumnColours& column, const std::vector<Vec3>& labs);
// The sets the inversion searches this way (the exact scan's limit of the
// ambiguity and of NodeSearch's certify_every_query_up_to_points).
inline constexpr std::size_t kColumnSearchMaxNodes = 4096;

}  // namespace filmcolor
