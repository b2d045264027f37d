// Nearest table node by CIEDE2000 (docs/model.md §4): FLANN kd-tree candidates
// re-ranked by CIEDE2000, optionally certified exact by a lower bound; the
// exhaustive scan as reference.
//
// Design choices (measured with bench/bench_node_search.cpp; the numbers are
// in bench/results/node_search.md and that file's header):
//   - One exact kd-tree (`flann::KDTreeSingleIndexParams`), searched with
//     unlimited checks and eps = 0, so the k candidates are the true k nearest
//     in the index space (FLANN's squared distances are float).
//   - Certified: the index space is φ of
//     common/colour/ciede2000_bound.h.  With d* the best re-ranked ΔE00, the
//     radius R = CertifiedRadius(q, d*) contains every point with ΔE00 ≤ d*;
//     it is widened by kRadiusRel and kRadiusAbs for φ's float rounding.  The
//     radius search is skipped when the knn-th candidate already lies beyond
//     R; otherwise the tree is walked over the ellipsoid inside that ball
//     where the bound's per-part weights allow ΔE00 ≤ d* (c_l on ℓ, c_ab on
//     the chroma plane; AxisWeightedL2, CertifiedBall), and each point found
//     is first tested by the per-pair lower bound (Weights::LowerBoundSq,
//     from ΔL*, ΔC*ab and the hue chord, stored per point) and evaluated
//     only if it could beat or tie the best.
//     On a dense table the ball still holds thousands of near-ties, which is
//     why it is slower per query than the knn method
//     (bench/results/node_search.md); it is the default all the same, since
//     its answer is the exhaustive one.
//   - Knn method (certified = false): the only approximation is the change
//     of metric from the index space's Euclidean distance to ΔE00.  In CIELAB
//     (knn_space kCielab) it is not small on a table: with knn = 8 the chosen
//     node is the exact ΔE00 minimum for only 72 % / 46 % / 37 % of
//     pixel-like queries at noise σ = 1 / 3 / 8 ΔE*ab on a table-like set
//     (tests/test_node_search.cpp, Knn8Agreement...), because many nodes lie
//     within a few ΔE*ab of a query and ΔE00, which divides chroma
//     differences by S_C ≈ 1 + 0.045·C̄, ranks them differently.  φ (the
//     default, kCiede2000) compresses L* and C*ab by those weights' slopes,
//     so its neighbours are ΔE00's: 99.5 % / 94 % / 84 % on the same queries
//     (mean excess ΔE00 0.0004 / 0.011 / 0.037 against 0.017 / 0.11 / 0.33).
//   - Leaf size kLeafMaxSize = 64: FLANN's query rate rises with the leaf size
//     up to 64–128 on both the uniform and the table-like 780 840-point sets
//     (one thread, knn = 8, best of 5 interleaved runs: leaf 12 → 273 k/s
//     uniform, 20.5 k/s table; leaf 64 → 401 k/s, 33.6 k/s; 128 → 352 k/s,
//     35.0 k/s), and the build gets cheaper; 64 is within 5 % of the best
//     everywhere.
//   - Identical Lab points are merged before the build (exact float equality
//     of all three components; −0 equals +0).  A table has them wherever
//     w(θm, α) = 1: θm = 0 has one colour for every α.  The merged point
//     carries the lowest node of its group, which is what "ties → lower node"
//     gives on the unmerged set, and the group's members are kept as CSR
//     arrays (group_offsets / group_members).  The merge hashes the colours
//     in two steps (FirstOfEqualColours): the entries are scattered into
//     1024 partitions by the top bits of their hash, in input order, and each
//     partition is deduplicated on its own with a table that stays in cache,
//     on every core.  On the 161 × 481 × 40 table (3.1 M nodes) one hash
//     table over everything took 0.16 s, most of it cache misses, the two
//     steps 0.08 s; a parallel sort and regrouping took four times as long
//     as the one table.
//   - Non-finite points (invalid nodes hold NaN) are left out of the search:
//     ΔE00 to them is NaN, so the exhaustive scan never picks them either.
//   - Queries with a non-finite component return NodeMatch{} (node = kNone)
//     without touching FLANN.
//   - No FLANN index for an empty point set (FLANN misbehaves on 0 points).
//   - Single queries run FLANN on one thread.  The batch form of the knn
//     method makes one FLANN call for all finite queries on `cores` threads,
//     then re-ranks them in an OpenMP loop; the certified batch runs the
//     single-query path in an OpenMP loop (dynamic: the radius search varies).
#include "invert/node_search.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <numeric>

#include "common/colour/ciede2000.h"
#include "common/colour/ciede2000_bound.h"
#include "common/core/errors.h"
#include "common/core/nan_order.h"

#include "invert/flann_include.h"

namespace filmcolor {
namespace {

// Maximum number of points in a kd-tree leaf (see the file comment).
constexpr int kLeafMaxSize = 64;

// Widening of the certified radius for the float rounding of φ and of
// FLANN's float distances (relative and absolute parts; a float φ coordinate
// below 10³ is off by less than 10⁻⁴).
constexpr double kRadiusRel = 1e-5;
constexpr double kRadiusAbs = 1e-3;
// A point is skipped when its lower bound exceeds the best ΔE00 by this much
// (relative), so rounding in the bound never drops a tie.
constexpr double kBoundSlackRel = 1e-9;

// FLANN's squared L2, with a weight per axis while the certified search walks
// the tree (AxisWeightScope): its region is then the ellipsoid
// c_l²·Δℓ² + c_ab²·‖Δ(a_s, b_s)‖² ≤ d*² of Ciede2000LowerBound::Weights
// instead of the ball ‖Δφ‖ ≤ d*/min(c_l, c_ab) that holds it.  FLANN copies
// its functor into the index, so the weights are per thread, not in the
// functor.  Inactive (the default, and the knn method, Ball and every other
// search) it is flann::L2 itself, bit for bit.
struct AxisWeightedL2 {
  typedef bool is_kdtree_distance;
  typedef float ElementType;
  typedef float ResultType;
  struct Weights {
    bool active = false;
    std::array<float, 3> w{1.0f, 1.0f, 1.0f};
  };
  static Weights& Current() {
    thread_local Weights weights;
    return weights;
  }
  template <typename Iterator1, typename Iterator2>
  ResultType operator()(Iterator1 a, Iterator2 b, std::size_t size, ResultType worst_dist = -1) const {
    const Weights& c = Current();
    if (!c.active) return flann::L2<float>()(a, b, size, worst_dist);
    ResultType result = 0;
    for (std::size_t d = 0; d < size; ++d) {
      const ResultType diff = static_cast<ResultType>(a[d] - b[d]);
      result += c.w[d] * (diff * diff);
    }
    return result;
  }
  template <typename U, typename V>
  ResultType accum_dist(const U& a, const V& b, int dim) const {
    const Weights& c = Current();
    const ResultType sq = static_cast<ResultType>((a - b) * (a - b));
    return c.active ? c.w[static_cast<std::size_t>(dim)] * sq : sq;
  }
};

// Turns the weights on for one tree walk on this thread; Set may only raise
// them (FLANN keeps partial distances of cells computed with the earlier
// weights, which then stay lower bounds).
class AxisWeightScope {
 public:
  AxisWeightScope() { AxisWeightedL2::Current().active = true; }
  ~AxisWeightScope() { AxisWeightedL2::Current() = AxisWeightedL2::Weights{}; }
  AxisWeightScope(const AxisWeightScope&) = delete;
  AxisWeightScope& operator=(const AxisWeightScope&) = delete;
  void Set(double c_l, double c_ab) {
    std::array<float, 3>& w = AxisWeightedL2::Current().w;
    w = {static_cast<float>(c_l * c_l), static_cast<float>(c_ab * c_ab), static_cast<float>(c_ab * c_ab)};
  }
};

// The kd-tree itself (not flann::Index's wrapper), so that the certified
// search can hand it a result set of its own (findNeighbors).
using KdIndex = flann::KDTreeSingleIndex<AxisWeightedL2>;
constexpr std::size_t kNoCandidate = std::numeric_limits<std::size_t>::max();

bool IsFinite(const Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

Vec3 PointLab(const float* lab, std::size_t i) {
  return {static_cast<double>(lab[3 * i]), static_cast<double>(lab[3 * i + 1]), static_cast<double>(lab[3 * i + 2])};
}

// The running CIEDE2000 minimum over offered points; ties → lower node.
// Points whose ΔE00 is NaN are never chosen.
class BestMatch {
 public:
  BestMatch(const float* lab, const std::uint32_t* nodes, const Vec3& query) : lab_(lab), nodes_(nodes), query_(query) {}
  void Offer(std::size_t point) {
    const double dE = DeltaE2000(query_, PointLab(lab_, point));
    if (std::isnan(dE)) return;
    const std::uint32_t node = nodes_[point];
    if (best_.node == NodeMatch::kNone || dE < best_.delta_e00 || (dE == best_.delta_e00 && node < best_.node)) {
      best_.node = node;
      best_.delta_e00 = dE;
      point_ = point;
    }
  }
  double delta_e00() const { return best_.delta_e00; }
  NodeMatch Result() const {
    NodeMatch m = best_;
    if (m.node != NodeMatch::kNone) m.delta_e76_sq = DeltaE76Sq(query_, PointLab(lab_, point_));
    return m;
  }

 private:
  const float* lab_;
  const std::uint32_t* nodes_;
  Vec3 query_;
  NodeMatch best_;
  std::size_t point_ = 0;
};

// Exact CIEDE2000 minimum over points [0, n) of `lab` ([n][3]) with nodes
// `nodes` (NodeSearch's exhaustive mode and ExhaustiveNearest).
NodeMatch ScanNearest(const float* lab, const std::uint32_t* nodes, std::size_t n, const Vec3& query) {
  if (!IsFinite(query)) return NodeMatch{};
  BestMatch best(lab, nodes, query);
  for (std::size_t i = 0; i < n; ++i) best.Offer(i);
  NodeMatch m = best.Result();
  m.exact = m.node != NodeMatch::kNone;
  return m;
}

// Re-rank the kd-tree candidates `cand[0..k)` (point indices, kNoCandidate
// for an unfilled slot) by CIEDE2000.
NodeMatch Rerank(const float* lab, const std::uint32_t* nodes, const std::size_t* cand, std::size_t k,
                 const Vec3& query) {
  BestMatch best(lab, nodes, query);
  for (std::size_t j = 0; j < k; ++j)
    if (cand[j] != kNoCandidate) best.Offer(cand[j]);
  return best.Result();
}

int ResolveCores(int cores) { return cores > 0 ? cores : omp_get_max_threads(); }

// Per point of the certified index: C*ab and the unit hue vector, for the
// per-pair lower bound (Ciede2000LowerBound::Weights::LowerBoundSq).
// A hash of three floats' bits (splitmix64's finaliser over their
// concatenation); equal floats other than ±0 have equal bits.
std::size_t LabBitsHash(const std::array<float, 3>& p) {
  std::uint32_t b[3];
  std::memcpy(b, p.data(), sizeof b);
  std::uint64_t x = (static_cast<std::uint64_t>(b[0]) << 32 | b[1]) ^ (static_cast<std::uint64_t>(b[2]) * 0x9e3779b97f4a7c15ull);
  x ^= x >> 30;
  x *= 0xbf58476d1ce4e5b9ull;
  x ^= x >> 27;
  x *= 0x94d049bb133111ebull;
  x ^= x >> 31;
  return static_cast<std::size_t>(x);
}

struct PointPolar {
  double chroma = 0, ux = 0, uy = 0;
};
PointPolar Polar(const Vec3& lab) {
  PointPolar p;
  p.chroma = std::hypot(lab[1], lab[2]);
  if (p.chroma > 0) {
    p.ux = lab[1] / p.chroma;
    p.uy = lab[2] / p.chroma;
  }
  return p;
}

std::array<float, 3> ToFloat(const Vec3& v) {
  return {static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2])};
}

// Sorts (match, point) pairs by ΔE00 then node and keeps the first k.
void SortAndTruncate(std::vector<std::pair<NodeMatch, std::uint32_t>>& found, std::size_t k) {
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
    if (NanLastLess(a.first.delta_e00, b.first.delta_e00)) return true;
    if (NanLastLess(b.first.delta_e00, a.first.delta_e00)) return false;
    return a.first.node < b.first.node;
  });
  if (found.size() > k) found.resize(k);
}

// For entries k = 0 .. n−1 visited in order (entry k is input(k), its
// colour key(input(k))): first[k] = the first k' ≤ k with the same colour
// bits, or kNoPoint when the colour is not finite (NodeSearch's merge).
template <typename Input, typename Key>
std::vector<std::uint32_t> FirstOfEqualColours(std::size_t n, const Input& input, const Key& key, int cores) {
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  constexpr int kPartitionBits = 10;
  constexpr std::size_t kPartitions = std::size_t{1} << kPartitionBits;
  std::vector<std::uint64_t> hash(n);
  std::vector<std::uint32_t> first(n, kNone);
  const int threads = std::max(1, std::min(cores, static_cast<int>(n / 65536) + 1));
  // Counts per (thread, partition) over contiguous ranges of k, then a
  // stable scatter: each partition lists its entries in visiting order.
  std::vector<std::size_t> count(static_cast<std::size_t>(threads) * kPartitions + 1, 0);
  const auto range = [&](int t) {
    return std::pair<std::size_t, std::size_t>{n * static_cast<std::size_t>(t) / static_cast<std::size_t>(threads),
                                               n * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(threads)};
  };
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    const auto [b, e] = range(t);
    for (std::size_t k = b; k < e; ++k) {
      const std::array<float, 3> p = key(input(k));
      if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]))) {
        hash[k] = 0;
        continue;
      }
      first[k] = 0;  // finite
      hash[k] = LabBitsHash(p);
      ++count[1 + (hash[k] >> (64 - kPartitionBits)) * static_cast<std::size_t>(threads) + static_cast<std::size_t>(t)];
    }
  }
  for (std::size_t c = 1; c < count.size(); ++c) count[c] += count[c - 1];  // [partition][thread] starts
  std::vector<std::uint32_t> listed(count.back());
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    const auto [b, e] = range(t);
    for (std::size_t k = b; k < e; ++k) {
      if (first[k] == kNone) continue;
      listed[count[(hash[k] >> (64 - kPartitionBits)) * static_cast<std::size_t>(threads) +
                   static_cast<std::size_t>(t)]++] = static_cast<std::uint32_t>(k);
    }
  }
  // Each counter now holds the end of its (partition, thread) list, so
  // partition q's list ends at count[(q + 1)·threads − 1] and starts where
  // partition q − 1's ends.  Deduplicate each partition in visiting order.
#pragma omp parallel num_threads(threads)
  {
    std::vector<std::uint32_t> slot;
#pragma omp for schedule(dynamic, 8)
    for (std::ptrdiff_t qs = 0; qs < static_cast<std::ptrdiff_t>(kPartitions); ++qs) {
      const std::size_t q = static_cast<std::size_t>(qs);
      const std::size_t b = q == 0 ? 0 : count[q * static_cast<std::size_t>(threads) - 1];
      const std::size_t e = count[(q + 1) * static_cast<std::size_t>(threads) - 1];
      std::size_t capacity = 16;
      while (capacity < 2 * (e - b)) capacity *= 2;  // load ≤ 1/2
      slot.assign(capacity, kNone);
      const std::size_t mask = capacity - 1;
      for (std::size_t j = b; j < e; ++j) {
        const std::uint32_t k = listed[j];
        const std::array<float, 3> p = key(input(k));
        for (std::size_t h = hash[k] & mask;; h = (h + 1) & mask) {
          const std::uint32_t other = slot[h];
          if (other == kNone) {
            slot[h] = first[k] = k;
            break;
          }
          if (hash[other] == hash[k] && key(input(other)) == p) {
            first[k] = other;
            break;
          }
        }
      }
    }
  }
  return first;
}

std::pair<NodeMatch, std::uint32_t> Evaluate(const float* lab, const std::uint32_t* nodes, const Vec3& q,
                                             std::size_t point) {
  const Vec3 p = PointLab(lab, point);
  return {NodeMatch{nodes[point], DeltaE2000(q, p), DeltaE76Sq(q, p)}, static_cast<std::uint32_t>(point)};
}

}  // namespace

struct NodeSearch::Impl {
  SearchOptions options;
  std::size_t node_count = 0;
  double build_seconds = 0;
  // Merged search points, [point][3] (L*, a*, b*), in input order of their
  // representative nodes.  In the knn method FLANN's index points into this
  // array, so it lives as long as the index.
  std::vector<float> lab;
  std::vector<std::uint32_t> node;  // [point] representative (lowest) node
  // CSR group_of: the nodes of point p are
  // group_members[group_offsets[p] .. group_offsets[p + 1]), ascending.
  std::vector<std::size_t> group_offsets;
  std::vector<std::uint32_t> group_members;
  // Certified index: φ of every point [point][3] (FLANN's data), its polar
  // terms and the bound over the set's L* and C*ab range.
  bool certified = false;
  bool phi_space = false;  // the index over φ: certified, or knn_space kCiede2000
  std::vector<float> space;
  std::vector<PointPolar> polar;
  std::unique_ptr<Ciede2000LowerBound> bound;
  std::unique_ptr<KdIndex> index;  // null for an empty point set

  std::size_t point_count() const { return node.size(); }
  std::size_t Knn() const { return std::min(static_cast<std::size_t>(options.knn), point_count()); }
  flann::SearchParams Params(int cores) const {
    flann::SearchParams p(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
    p.cores = cores;
    return p;
  }
  Vec3 Lab(std::size_t point) const { return PointLab(lab.data(), point); }
  std::array<float, 3> IndexQuery(const Vec3& q) const {
    return phi_space ? ToFloat(LabToCiede2000SearchSpace(q)) : ToFloat(q);
  }
  // The k nearest in the index space: `cand` (kNoCandidate-filled) and
  // squared distances `dist`, both resized to k.
  void Knn(const Vec3& q, std::size_t k, std::vector<std::size_t>& cand, std::vector<float>& dist) const {
    std::array<float, 3> x = IndexQuery(q);
    cand.assign(k, kNoCandidate);
    dist.assign(k, std::numeric_limits<float>::infinity());
    flann::Matrix<float> queries(x.data(), 1, 3);
    flann::Matrix<std::size_t> indices(cand.data(), 1, k);
    flann::Matrix<float> dists(dist.data(), 1, k);
    index->knnSearch(queries, indices, dists, k, Params(1));
  }
  // Every point within `radius` of φ(q) (certified index).
  void Ball(const Vec3& q, double radius, std::vector<std::size_t>& out) const {
    thread_local std::vector<std::vector<std::size_t>> indices(1);
    thread_local std::vector<std::vector<float>> dists(1);
    std::array<float, 3> x = IndexQuery(q);
    flann::Matrix<float> queries(x.data(), 1, 3);
    flann::SearchParams p = Params(1);
    p.sorted = false;
    index->radiusSearch(queries, indices, dists, static_cast<float>(radius * radius), p);
    out.swap(indices[0]);
  }
  // The certified radius for `delta_e00` widened for rounding, and the
  // bound's weights valid within it; infinite when the bound fails.
  double SearchRadius(const Vec3& q, double delta_e00, Ciede2000LowerBound::Weights& w) const {
    const double r = bound->CertifiedRadius(q, delta_e00) * (1 + kRadiusRel) + kRadiusAbs;
    if (!std::isfinite(r)) return r;
    w = bound->Local(q, r);
    return r;
  }
  // The ΔE00 up to which the certified method proves its answers: no limit
  // on a small set (SearchOptions::certify_every_query_up_to_points) or for
  // the exhaustive method, whose Candidates share this code.
  double CertifyLimit() const {
    return options.exhaustive || point_count() <= options.certify_every_query_up_to_points
               ? std::numeric_limits<double>::infinity()
               : options.certify_max_de00;
  }
  // Whether point i could have ΔE00 ≤ delta_e00 to q (by the lower bound).
  bool MayReach(const Ciede2000LowerBound::Weights& w, const Vec3& q, const PointPolar& qp, std::size_t i,
                double delta_e00) const {
    const PointPolar& pp = polar[i];
    const double dx = qp.ux - pp.ux, dy = qp.uy - pp.uy;
    const double lb_sq = w.LowerBoundSq(q[0] - static_cast<double>(lab[3 * i]), qp.chroma - pp.chroma,
                                        qp.chroma * pp.chroma * (dx * dx + dy * dy));
    const double limit = delta_e00 * (1 + kBoundSlackRel);
    return lb_sq <= limit * limit;
  }
  class CertifiedBall;
  NodeMatch CertifiedNearest(const Vec3& q) const;
  std::vector<std::pair<NodeMatch, std::uint32_t>> CertifiedCandidates(const Vec3& q, std::size_t k) const;
  std::vector<std::pair<NodeMatch, std::uint32_t>> KnnCandidates(const Vec3& q, std::size_t k) const;
  std::vector<NodeMatch> KnnBatch(const std::vector<Vec3>& labs, int cores) const;
};

// FLANN result set of the certified search: every point the tree search
// finds within the region is tested by the per-pair bound against the running
// best and, if it may beat or tie it, evaluated on the spot; when the best
// improves, the region shrinks to that of the new best (which the tree search
// sees at its next leaf), so no list of it is built.  The region is the
// ellipsoid c_l²·Δℓ² + c_ab²·‖Δ(a_s, b_s)‖² ≤ (d*(1 + kRadiusRel) +
// max(c_l, c_ab)·kRadiusAbs)² (widened for φ's float rounding as the ball's
// radius is): every point with ΔE00 ≤ d* lies within the certified radius
// R(d*), where the weights of R hold, and so in it.  d* is capped at
// `limit` (SearchOptions::certify_max_de00): the region never grows beyond
// that of the limit, and what it proves is only that every point with ΔE00
// ≤ min(best, limit) is found.  Each part's weight is the largest that a
// radius of this search gave (each holds for the points that matter), so the
// weights only rise.  A knn candidate met again is evaluated again, which
// cannot change the best.
class NodeSearch::Impl::CertifiedBall : public flann::ResultSet<float> {
 public:
  CertifiedBall(const Impl& impl, const Vec3& q, BestMatch& best, double limit, double tolerance,
                const Ciede2000LowerBound::Weights& w, AxisWeightScope& scope)
      : impl_(impl), q_(q), qp_(Polar(q)), best_(best), limit_(limit), tolerance_(tolerance), w_(w), scope_(scope),
        c_l_(w.c_l), c_ab_(w.c_ab) {
    Shrink();
  }
  bool full() const override { return true; }
  float worstDist() const override { return threshold_sq_; }
  void addPoint(float dist, std::size_t point) override {
    if (dist > threshold_sq_ || !impl_.MayReach(w_, q_, qp_, point, Target())) return;
    const double before = Target();
    best_.Offer(point);
    if (Target() < before) {
      Ciede2000LowerBound::Weights w;
      const double r = impl_.SearchRadius(q_, Target(), w);
      if (std::isfinite(r)) {
        w_ = w;
        c_l_ = std::max(c_l_, w.c_l);
        c_ab_ = std::max(c_ab_, w.c_ab);
      }
      Shrink();
    }
  }

 private:
  // The ΔE00 the region is for: the current best less the tolerance
  // (SearchOptions::certify_tolerance_de00), capped at the limit (so that
  // every minimum within the limit is found to within the tolerance).
  double Target() const { return std::max(0.0, std::min(best_.delta_e00() - tolerance_, limit_)); }
  // The region of the current target and weights.
  void Shrink() {
    scope_.Set(c_l_, c_ab_);
    const double t = Target() * (1 + kRadiusRel) + std::max(c_l_, c_ab_) * kRadiusAbs;
    threshold_sq_ = static_cast<float>(t * t);
  }
  const Impl& impl_;
  Vec3 q_;
  PointPolar qp_;
  BestMatch& best_;
  double limit_, tolerance_;
  Ciede2000LowerBound::Weights w_;  // the per-pair bound's, of the current target
  AxisWeightScope& scope_;
  double c_l_, c_ab_;               // the tree walk's weights
  float threshold_sq_ = 0;
};

// The exact ΔE00 minimum: knn candidates in φ re-ranked, then, unless they
// cover the certified ball, every point of the certified region that the
// per-pair bound cannot rule out (against the running best; CertifiedBall).
// The ball is that of min(d*, CertifyLimit()); the answer is proved (exact)
// when its ΔE00 is within the limit.
// Neither a second stage of 8·knn candidates nor visiting the ball in order
// of the bound was faster on a real table.
NodeMatch NodeSearch::Impl::CertifiedNearest(const Vec3& q) const {
  const std::size_t k = Knn();
  thread_local std::vector<std::size_t> cand;
  thread_local std::vector<float> dist;
  Knn(q, k, cand, dist);
  BestMatch best(lab.data(), node.data(), q);
  for (const std::size_t c : cand)
    if (c != kNoCandidate) best.Offer(c);
  NodeMatch m = best.Result();
  const double limit = CertifyLimit();
  // With a tolerance only a node closer than the best by more than it must be
  // found: the ball of min(d* − tolerance, limit) (none when that is ≤ 0).
  // An answer within limit + tolerance is then proved within the tolerance:
  // any node closer by more lies within the limit and so in the ball.
  const double tolerance = options.exhaustive ? 0.0 : options.certify_tolerance_de00;
  Ciede2000LowerBound::Weights w;
  const double target = m.node == NodeMatch::kNone ? 0.0 : std::min(m.delta_e00 - tolerance, limit);
  const double radius = m.node == NodeMatch::kNone || target <= 0 ? 0.0 : SearchRadius(q, target, w);
  // No candidate (FLANN's float distance overflowed) or no finite bound: scan.
  if (m.node == NodeMatch::kNone || !std::isfinite(radius))
    return ScanNearest(lab.data(), node.data(), point_count(), q);
  if (k == point_count() || target <= 0) {  // every point was a candidate, or none can be closer by the tolerance
    m.exact = k == point_count() || m.delta_e00 <= limit + tolerance;
    return m;
  }
  if (static_cast<double>(dist[k - 1]) <= radius * radius) {  // the knn do not cover the ball: walk it
    AxisWeightScope scope;
    CertifiedBall region(*this, q, best, limit, tolerance, w, scope);
    const std::array<float, 3> x = IndexQuery(q);
    index->findNeighbors(region, x.data(), Params(1));
    m = best.Result();
  }
  m.exact = m.delta_e00 <= limit + tolerance;
  return m;
}

// The exact k nearest by ΔE00: the k-th best of max(k, knn) candidates in φ,
// capped at CertifyLimit(), sets the certified radius; every point of the
// ball that may beat it is evaluated.  Every point within the limit that
// belongs among the k is then found, so those candidates are exact.
std::vector<std::pair<NodeMatch, std::uint32_t>> NodeSearch::Impl::CertifiedCandidates(const Vec3& q,
                                                                                       std::size_t k) const {
  std::vector<std::pair<NodeMatch, std::uint32_t>> found;
  const std::size_t kk = std::min(std::max(k, Knn()), point_count());
  std::vector<std::size_t> cand, ball;
  std::vector<float> dist;
  Knn(q, kk, cand, dist);
  for (const std::size_t c : cand)
    if (c != kNoCandidate) found.push_back(Evaluate(lab.data(), node.data(), q, c));
  found.erase(std::remove_if(found.begin(), found.end(), [](const auto& f) { return std::isnan(f.first.delta_e00); }),
              found.end());
  SortAndTruncate(found, k);
  const double limit = CertifyLimit();
  // Within the limit the order is proved; every point was a candidate: all.
  const auto mark_exact = [&](double up_to) {
    for (auto& f : found) f.first.exact = f.first.delta_e00 <= up_to;
    return found;
  };
  if (kk == point_count()) return mark_exact(std::numeric_limits<double>::infinity());
  Ciede2000LowerBound::Weights w;
  const double radius = found.size() < k ? std::numeric_limits<double>::infinity()
                                         : SearchRadius(q, std::min(found.back().first.delta_e00, limit), w);
  if (std::isfinite(radius) && static_cast<double>(dist[kk - 1]) > radius * radius)
    return mark_exact(limit);  // the candidates cover the ball
  if (std::isfinite(radius)) {
    Ball(q, radius, ball);
  } else {
    ball.resize(point_count());  // too few finite candidates or no bound: every point
    std::iota(ball.begin(), ball.end(), std::size_t{0});
  }
  const bool bounded = std::isfinite(radius);  // w holds only then
  const double kth = bounded ? std::min(found.back().first.delta_e00, limit) : 0.0;
  std::sort(cand.begin(), cand.end());
  const PointPolar qp = Polar(q);
  for (const std::size_t i : ball) {
    if (std::binary_search(cand.begin(), cand.end(), i)) continue;
    if (bounded && !MayReach(w, q, qp, i, kth)) continue;
    const auto f = Evaluate(lab.data(), node.data(), q, i);
    if (!std::isnan(f.first.delta_e00)) found.push_back(f);
  }
  SortAndTruncate(found, k);
  return mark_exact(bounded ? limit : std::numeric_limits<double>::infinity());  // unbounded: every point seen
}

// The k nearest by ΔE*ab (knn method), sorted by ΔE00.
std::vector<std::pair<NodeMatch, std::uint32_t>> NodeSearch::Impl::KnnCandidates(const Vec3& q,
                                                                                 std::size_t k) const {
  std::vector<std::size_t> cand;
  std::vector<float> dist;
  Knn(q, k, cand, dist);
  std::vector<std::pair<NodeMatch, std::uint32_t>> found;
  for (const std::size_t c : cand) {
    if (c == kNoCandidate) continue;
    const auto f = Evaluate(lab.data(), node.data(), q, c);
    if (!std::isnan(f.first.delta_e00)) found.push_back(f);
  }
  SortAndTruncate(found, k);
  return found;
}

NodeSearch::NodeSearch(const std::vector<float>& lab, const std::vector<std::uint32_t>& nodes, SearchOptions options)
    : impl_(std::make_unique<Impl>()) {
  FILMCOLOR_CHECK_EQ(lab.size(), 3 * nodes.size());
  FILMCOLOR_CHECK_LE(1, options.knn);
  FILMCOLOR_CHECK_LE(0, options.cores);
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  m.options = options;
  m.node_count = nodes.size();
  m.certified = options.certified || options.exhaustive;
  m.phi_space = m.certified || options.knn_space == SearchOptions::KnnSpace::kCiede2000;
  // Merge identical points: a point's first node in ascending node order is
  // its lowest, the representative, and the points come out numbered in that
  // order of their representatives.  Nodes out of order (outside the
  // header's contract, but the rule is on the node, not the position) are
  // visited in ascending node order.
  std::vector<std::size_t> order;
  if (!std::is_sorted(nodes.begin(), nodes.end())) {
    order.resize(nodes.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return nodes[x] < nodes[y]; });
  }
  const auto input = [&](std::size_t k) { return order.empty() ? k : order[k]; };
  constexpr std::uint32_t kNoPoint = std::numeric_limits<std::uint32_t>::max();
  FILMCOLOR_CHECK_LE(nodes.size(), static_cast<std::size_t>(kNoPoint));
  // + 0.0f turns −0 into +0: equal floats, equal bits, equal hash.
  const auto key = [&](std::size_t i) -> std::array<float, 3> {
    return {lab[3 * i] + 0.0f, lab[3 * i + 1] + 0.0f, lab[3 * i + 2] + 0.0f};
  };
  // first[k]: the position (in visiting order) of the first entry with the
  // colour of entry k (k itself for a representative), kNoPoint for a
  // non-finite one.  Found by hashing in two steps, because one hash table
  // over all 3 M colours of a large table spends its time in cache misses
  // (0.16 s of the build there): the entries are first scattered, in
  // visiting order, into kPartitions partitions by the top bits of their
  // hash (equal colours, equal partition), then each partition is
  // deduplicated with a small table that stays in cache, on every core.
  const std::vector<std::uint32_t> first = FirstOfEqualColours(nodes.size(), input, key,
                                                               ResolveCores(options.cores));
  std::vector<std::uint32_t> point_of(nodes.size(), kNoPoint);  // per input entry
  m.lab.reserve(3 * nodes.size());
  m.node.reserve(nodes.size());
  std::size_t n_merged = 0;  // finite entries
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    if (first[k] == kNoPoint) continue;
    ++n_merged;
    const std::size_t i = input(k);
    if (first[k] == k) {
      point_of[i] = static_cast<std::uint32_t>(m.node.size());
      const std::array<float, 3> p = key(i);
      m.lab.insert(m.lab.end(), p.begin(), p.end());
      m.node.push_back(nodes[i]);
    } else {
      point_of[i] = point_of[input(first[k])];  // an earlier entry: numbered already
    }
  }
  const std::size_t n_points = m.node.size();
  // The groups as CSR, members ascending.
  m.group_offsets.assign(n_points + 1, 0);
  for (const std::uint32_t q : point_of)
    if (q != kNoPoint) ++m.group_offsets[q + 1];
  for (std::size_t q = 0; q < n_points; ++q) m.group_offsets[q + 1] += m.group_offsets[q];
  m.group_members.resize(n_merged);
  {
    std::vector<std::size_t> cursor(m.group_offsets.begin(), m.group_offsets.end() - 1);
    for (std::size_t k = 0; k < nodes.size(); ++k) {
      const std::size_t i = input(k);
      if (point_of[i] != kNoPoint) m.group_members[cursor[point_of[i]]++] = nodes[i];
    }
  }

  // Build the exact kd-tree over the merged points, in φ or CIELAB.
  if (n_points > 0) {
    float* data = m.lab.data();
    if (m.phi_space) {
      m.space.resize(3 * n_points);
      // φ of every point on every core (two logarithms and a square root
      // each), and for the certified method the polar terms and the bound.
      if (m.certified) m.polar.resize(n_points);
      double l_min = std::numeric_limits<double>::infinity(), l_max = -l_min, c_max = 0.0;
      const std::ptrdiff_t n_signed = static_cast<std::ptrdiff_t>(n_points);
#pragma omp parallel for schedule(static) num_threads(ResolveCores(options.cores)) \
    reduction(min : l_min) reduction(max : l_max, c_max)
      for (std::ptrdiff_t ps = 0; ps < n_signed; ++ps) {
        const std::size_t p = static_cast<std::size_t>(ps);
        const Vec3 x = m.Lab(p);
        const std::array<float, 3> s = ToFloat(LabToCiede2000SearchSpace(x));
        std::copy(s.begin(), s.end(), m.space.begin() + static_cast<std::ptrdiff_t>(3 * p));
        if (!m.certified) continue;
        m.polar[p] = Polar(x);
        l_min = std::min(l_min, x[0]);
        l_max = std::max(l_max, x[0]);
        c_max = std::max(c_max, m.polar[p].chroma);
      }
      if (m.certified) m.bound = std::make_unique<Ciede2000LowerBound>(LabRange{l_min, l_max, c_max});
      data = m.space.data();
    }
      const flann::Matrix<float> points(data, n_points, 3);
    m.index = std::make_unique<KdIndex>(points, flann::KDTreeSingleIndexParams(kLeafMaxSize));
    m.index->buildIndex();
  }
  m.build_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

NodeSearch::~NodeSearch() = default;

std::size_t NodeSearch::point_count() const { return impl_->point_count(); }
std::size_t NodeSearch::node_count() const { return impl_->node_count; }
double NodeSearch::build_seconds() const { return impl_->build_seconds; }

NodeMatch NodeSearch::Nearest(const Vec3& lab) const {
  const Impl& m = *impl_;
  if (m.point_count() == 0 || !IsFinite(lab)) return NodeMatch{};
  if (m.options.exhaustive) return ScanNearest(m.lab.data(), m.node.data(), m.point_count(), lab);
  if (m.certified) return m.CertifiedNearest(lab);

  // Knn method: k nearest by ΔE*ab (exact kd-tree search), then CIEDE2000.
  const std::size_t k = m.Knn();
  // Per-thread buffers: no allocation per query once they have grown to k.
  thread_local std::vector<std::size_t> cand;
  thread_local std::vector<float> dist;
  m.Knn(lab, k, cand, dist);
  const NodeMatch r = Rerank(m.lab.data(), m.node.data(), cand.data(), k, lab);
  // FLANN finds nothing when the float squared distance overflows (|Lab| ≳
  // 1e19); the scan still gives the ΔE00 minimum if there is a finite one.
  return r.node != NodeMatch::kNone ? r : ScanNearest(m.lab.data(), m.node.data(), m.point_count(), lab);
}

std::vector<NodeMatch> NodeSearch::Candidates(const Vec3& lab, std::size_t k,
                                              std::vector<std::uint32_t>* points) const {
  const Impl& m = *impl_;
  std::vector<NodeMatch> out;
  if (points) points->clear();
  if (m.point_count() == 0 || !IsFinite(lab) || k == 0) return out;
  k = std::min(k, m.point_count());
  const auto found = m.certified ? m.CertifiedCandidates(lab, k) : m.KnnCandidates(lab, k);
  out.reserve(found.size());
  for (const auto& [match, point] : found) {
    out.push_back(match);
    if (points) points->push_back(point);
  }
  return out;
}

std::pair<const std::uint32_t*, const std::uint32_t*> NodeSearch::Members(std::uint32_t point) const {
  const Impl& m = *impl_;
  FILMCOLOR_CHECK(point < m.point_count());
  return {m.group_members.data() + m.group_offsets[point], m.group_members.data() + m.group_offsets[point + 1]};
}

std::vector<NodeMatch> NodeSearch::Nearest(const std::vector<Vec3>& labs) const {
  const Impl& m = *impl_;
  std::vector<NodeMatch> out(labs.size());
  if (m.point_count() == 0 || labs.empty()) return out;
  const int cores = ResolveCores(m.options.cores);
  const std::ptrdiff_t n_queries = static_cast<std::ptrdiff_t>(labs.size());

  if (m.options.exhaustive || m.certified) {
#pragma omp parallel for num_threads(cores) schedule(dynamic, 16)
    for (std::ptrdiff_t i = 0; i < n_queries; ++i) out[i] = Nearest(labs[i]);
    return out;
  }
  return m.KnnBatch(labs, cores);
}

std::vector<NodeMatch> NodeSearch::NearestKnn(const std::vector<Vec3>& labs) const {
  const Impl& m = *impl_;
  if (m.options.exhaustive || m.point_count() == 0 || labs.empty()) return Nearest(labs);
  return m.KnnBatch(labs, ResolveCores(m.options.cores));
}

// The knn method for a batch: one FLANN call for every finite query, then
// the CIEDE2000 re-rank in parallel.
std::vector<NodeMatch> NodeSearch::Impl::KnnBatch(const std::vector<Vec3>& labs, int cores) const {
  const Impl& m = *this;
  std::vector<NodeMatch> out(labs.size());
  // Only finite queries go to FLANN; the others stay NodeMatch{}.
  std::vector<std::size_t> finite;
  finite.reserve(labs.size());
  for (std::size_t i = 0; i < labs.size(); ++i)
    if (IsFinite(labs[i])) finite.push_back(i);
  if (finite.empty()) return out;
  const std::size_t n = finite.size();
  std::vector<float> q(3 * n);
  for (std::size_t j = 0; j < n; ++j) {
    const std::array<float, 3> x = m.IndexQuery(labs[finite[j]]);
    for (int c = 0; c < 3; ++c) q[3 * j + c] = x[c];
  }

  // One FLANN call for every query (FLANN runs it on `cores` OpenMP threads).
  const std::size_t k = m.Knn();
  std::vector<std::size_t> cand(n * k, kNoCandidate);
  std::vector<float> dist(n * k);
  flann::Matrix<float> queries(q.data(), n, 3);
  flann::Matrix<std::size_t> indices(cand.data(), n, k);
  flann::Matrix<float> dists(dist.data(), n, k);
  m.index->knnSearch(queries, indices, dists, k, m.Params(cores));

  // Re-rank by CIEDE2000 in parallel.
  const std::ptrdiff_t n_finite = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for num_threads(cores) schedule(static)
  for (std::ptrdiff_t j = 0; j < n_finite; ++j) {
    const std::size_t i = finite[j];
    out[i] = Rerank(m.lab.data(), m.node.data(), cand.data() + static_cast<std::size_t>(j) * k, k, labs[i]);
    if (out[i].node == NodeMatch::kNone) out[i] = ScanNearest(m.lab.data(), m.node.data(), m.point_count(), labs[i]);
  }
  return out;
}

NodeMatch ExhaustiveNearest(const std::vector<float>& lab, const std::vector<std::uint32_t>& nodes, const Vec3& query) {
  FILMCOLOR_CHECK_EQ(lab.size(), 3 * nodes.size());
  return ScanNearest(lab.data(), nodes.data(), nodes.size(), query);
}

}  // namespace filmcolor
