// Nearest table node by CIEDE2000 (docs/model.md §4).
//
// Three methods (SearchOptions):
//   - certified (the default, since 2026-12-22): a FLANN kd-tree
//     (`flann::KDTreeSingleIndexParams`, exact) over the points mapped to the
//     search space φ of common/colour/ciede2000_bound.h, whose Euclidean
//     distance bounds CIEDE2000 from below: ΔE00(q, p) ≥ c(q, ρ)·‖φ(q) − φ(p)‖
//     within ‖Δφ‖ ≤ ρ.  The knn nearest in φ are re-ranked by CIEDE2000,
//     giving d*; every point that could beat d* lies within the certified
//     radius R = d*/c of φ(q), so a radius search (skipped when the knn-th
//     candidate is already beyond R) with a per-point lower bound before each
//     CIEDE2000 evaluation finds the exact CIEDE2000 minimum.  knn only
//     changes the speed.  On a large set the proof is bounded by
//     certify_max_de00: a query with no node within it gets the best found
//     within that radius, marked not exact (NodeMatch::exact); a small set
//     (certify_every_query_up_to_points) is proved for every query.  Per query it runs at 0.25–0.51× the rate of the knn
//     method at knn = 8 on a dense real table (the ball holds thousands of
//     near-ties; bench/results/node_search.md); as a whole free-mode process
//     the ratio is in bench/results/end_to_end.md.  It is the default because
//     the answer must not depend on a speed setting: the fast path as exact
//     as the slow one.
//   - knn (certified = false): the kd-tree over φ (knn_space kCiede2000) or
//     over CIELAB (kCielab), the knn nearest by its Euclidean distance
//     re-ranked by CIEDE2000: an approximation.  On the paper-sized table at
//     knn = 8, 82–90 % of noisy table colours and image colours get the exact
//     node in φ against 29–49 % in CIELAB, with a mean excess ΔE00 of
//     0.0004–0.009 against 0.02–0.06, at about the same query rate
//     (bench/results/node_search.md).  On the 1600 × 1200 end-to-end frame
//     (bench/end_to_end.py) the exact node for 88 / 92 / 95.2 / 97.8 / 99.3 %
//     of the pixels at knn = 8 / 16 / 32 / 64 / 128.
//   - exhaustive: CIEDE2000 to every point, the reference (`ExhaustiveNearest`).
//
// Identical Lab points (θm = 0 has one colour for every α) are merged into
// one search point; the representative node is the lowest node index of the
// group, and `group_of` keeps every member.
// Ties in ΔE00 go to the lower node index.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/colour/colour.h"

namespace filmcolor {

struct NodeMatch {
  static constexpr std::uint32_t kNone = 0xffffffffu;
  std::uint32_t node = kNone;  // table node index (Table::NodeIndex)
  double delta_e00 = 0;        // CIEDE2000 to the query
  double delta_e76_sq = 0;     // squared ΔE*ab to the query
  // Proved the exact CIEDE2000 minimum (exhaustive; certified with
  // delta_e00 ≤ the limit, SearchOptions::certify_max_de00, or any on a
  // small set).  Never for the knn method.
  bool exact = false;
};

struct SearchOptions {
  int knn = 32;             // kd-tree candidates re-ranked by CIEDE2000 (≥ 1); certified: the first ones, speed only
  // The kd-tree's space for the knn method (the certified method is always in φ).
  enum class KnnSpace {
    kCiede2000,  // φ of common/colour/ciede2000_bound.h, L* and C*ab compressed as CIEDE2000 weighs them
    kCielab,     // CIELAB: the candidates are the ΔE*ab nearest
  };
  KnnSpace knn_space = KnnSpace::kCiede2000;
  bool certified = true;    // exact by the certified radius; false: the approximate knn re-rank
  // Certified: the proof covers answers up to this ΔE00.  A query whose exact
  // minimum is at most this gets it (NodeMatch::exact); for one without a
  // node that close the search stops at this radius and returns the best it
  // found (the knn candidates' or better, exact = false).  It bounds the
  // work: the ball grows as the cube of the radius, and a colour far from
  // every node (a model mismatch, a foreign object) would otherwise be
  // compared with most of the table.  Infinity: the proof for every query.
  double certify_max_de00 = 1.0;
  // A set of at most this many points is proved for every query whatever
  // certify_max_de00: the region never holds more points than the set, so
  // the proof costs at most a scan of it (paper mode's θm column, grain
  // mode's D0 slices; on paper-mode frames the solve took the same time with
  // the limit and without it).
  std::size_t certify_every_query_up_to_points = 4096;
  // Certified, the nearest node (not the k nearest): prove the answer within
  // this ΔE00 of the minimum instead of the minimum itself (0: exact).  The
  // region shrinks to that of d* − tolerance, so a node closer than the
  // answer by less than the tolerance may be missed; an answer at most the
  // tolerance away from every possible node is taken as it is.  A proved
  // answer's NodeMatch::exact then means "within the tolerance".
  double certify_tolerance_de00 = 0.0;
  bool exhaustive = false;  // exact by a scan of every point (the reference; overrides `certified`)
  int cores = 0;            // FLANN / OpenMP threads for batch queries (0 = all)
};

class NodeSearch {
 public:
  // `lab` [n][3] float (the table's /lab layout), `nodes[i]` the table node of
  // point i (ascending).  An empty point set is allowed: every query then
  // returns NodeMatch{} (node = kNone).
  NodeSearch(const std::vector<float>& lab, const std::vector<std::uint32_t>& nodes, SearchOptions options);
  ~NodeSearch();
  NodeSearch(const NodeSearch&) = delete;
  NodeSearch& operator=(const NodeSearch&) = delete;

  std::size_t point_count() const;   // after merging duplicates
  std::size_t node_count() const;    // before merging
  double build_seconds() const;

  NodeMatch Nearest(const Vec3& lab) const;
  // k search points (each as its representative node), sorted by CIEDE2000
  // then node: the material for checks beyond the best answer (e.g. another
  // interference order).  Exhaustive: the exact k nearest by CIEDE2000
  // (ties → lower node); certified: the same for every candidate within
  // certify_max_de00 (those are marked exact), the best found beyond;
  // knn method: the k nearest in the index space, re-ranked.
  // Fewer when the set has fewer points; empty for a non-finite query.
  // `points`, if given, receives each candidate's search point (for Members).
  std::vector<NodeMatch> Candidates(const Vec3& lab, std::size_t k, std::vector<std::uint32_t>* points = nullptr) const;
  // Every node merged into search point `point` (identical Lab), ascending;
  // the first is the representative.
  std::pair<const std::uint32_t*, const std::uint32_t*> Members(std::uint32_t point) const;
  // Batch form, parallel over queries.
  std::vector<NodeMatch> Nearest(const std::vector<Vec3>& labs) const;
  // The knn method's answers on this index, whatever its method (the
  // certified index is a φ kd-tree too); an exhaustive search stays
  // exhaustive.  What the global fits score hypotheses with
  // (invert/global_fit.h, MeanBestDeltaE00).
  std::vector<NodeMatch> NearestKnn(const std::vector<Vec3>& labs) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The reference: exact CIEDE2000 minimum over all points (ties → lower node).
NodeMatch ExhaustiveNearest(const std::vector<float>& lab, const std::vector<std::uint32_t>& nodes, const Vec3& query);

}  // namespace filmcolor
