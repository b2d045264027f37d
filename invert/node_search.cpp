// Nearest table node by CIEDE2000 (docs/model.md §4): FLANN kd-tree candidates by
// Euclidean ΔE*ab, re-ranked by CIEDE2000; the exhaustive scan as reference.
//
// Design choices (measured with bench/bench_node_search.cpp; the numbers are
// in that file's header):
//   - One exact kd-tree (`flann::KDTreeSingleIndexParams`), searched with
//     unlimited checks and eps = 0, so the k candidates are the true k nearest
//     by ΔE*ab (FLANN's squared distances are float); the only approximation
//     is the change of metric ΔE*ab → ΔE00.  It is not small on a table: with
//     knn = 8 the chosen node is the exact ΔE00 minimum for only 72 % / 46 % /
//     37 % of pixel-like queries at noise σ = 1 / 3 / 8 ΔE*ab on a table-like
//     set (tests/test_node_search.cpp, Knn8Agreement...), because many nodes
//     lie within a few ΔE*ab of a query and ΔE00 ranks them differently.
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
//     arrays (group_offsets / group_members).
//   - Non-finite points (invalid nodes hold NaN) are left out of the search:
//     ΔE00 to them is NaN, so the exhaustive scan never picks them either.
//   - Queries with a non-finite component return NodeMatch{} (node = kNone)
//     without touching FLANN.
//   - No FLANN index for an empty point set (FLANN misbehaves on 0 points).
//   - Single queries run FLANN on one thread; the batch form makes one FLANN
//     call for all finite queries on `cores` threads, then re-ranks them in an
//     OpenMP loop.
#include "invert/node_search.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <limits>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"

#include "invert/flann_include.h"

namespace filmcolor {
namespace {

// Maximum number of points in a kd-tree leaf (see the file comment).
constexpr int kLeafMaxSize = 64;

using KdIndex = flann::Index<flann::L2<float>>;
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
  return best.Result();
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

}  // namespace

struct NodeSearch::Impl {
  SearchOptions options;
  std::size_t node_count = 0;
  double build_seconds = 0;
  // Merged search points, [point][3] (L*, a*, b*), in input order of their
  // representative nodes.  FLANN's index points into this array, so it lives
  // as long as the index.
  std::vector<float> lab;
  std::vector<std::uint32_t> node;  // [point] representative (lowest) node
  // CSR group_of: the nodes of point p are
  // group_members[group_offsets[p] .. group_offsets[p + 1]), ascending.
  std::vector<std::size_t> group_offsets;
  std::vector<std::uint32_t> group_members;
  std::unique_ptr<KdIndex> index;  // null for an empty point set

  std::size_t point_count() const { return node.size(); }
  std::size_t Knn() const { return std::min(static_cast<std::size_t>(options.knn), point_count()); }
  flann::SearchParams Params(int cores) const {
    flann::SearchParams p(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
    p.cores = cores;
    return p;
  }
};

NodeSearch::NodeSearch(const std::vector<float>& lab, const std::vector<std::uint32_t>& nodes, SearchOptions options)
    : impl_(std::make_unique<Impl>()) {
  FILMCOLOR_CHECK_EQ(lab.size(), 3 * nodes.size());
  FILMCOLOR_CHECK_LE(1, options.knn);
  FILMCOLOR_CHECK_LE(0, options.cores);
  const auto t0 = std::chrono::steady_clock::now();
  Impl& m = *impl_;
  m.options = options;
  m.node_count = nodes.size();

  // Sort the finite points by (L*, a*, b*, node) so that identical points are
  // adjacent, their lowest node first.
  struct Entry {
    std::array<float, 3> lab;
    std::uint32_t node;
    std::size_t index;  // position in the input arrays
  };
  std::vector<Entry> entries;
  entries.reserve(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const std::array<float, 3> p = {lab[3 * i], lab[3 * i + 1], lab[3 * i + 2]};
    if (std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])) entries.push_back({p, nodes[i], i});
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& x, const Entry& y) {
    if (x.lab != y.lab) return x.lab < y.lab;
    return x.node != y.node ? x.node < y.node : x.index < y.index;
  });

  // Group identical points: group g spans entries[starts[g] .. starts[g + 1]),
  // its representative (lowest node) first.
  std::vector<std::size_t> starts;
  for (std::size_t e = 0; e < entries.size(); ++e)
    if (e == 0 || entries[e].lab != entries[e - 1].lab) starts.push_back(e);
  const std::size_t n_points = starts.size();
  starts.push_back(entries.size());

  // Number the merged points in input order of their representatives
  // (ascending node for the header's ascending `nodes`).
  constexpr std::size_t kNoGroup = std::numeric_limits<std::size_t>::max();
  std::vector<std::size_t> group_of_input(nodes.size(), kNoGroup);  // set at representatives only
  for (std::size_t g = 0; g < n_points; ++g) group_of_input[entries[starts[g]].index] = g;
  std::vector<std::size_t> groups;
  groups.reserve(n_points);
  for (const std::size_t g : group_of_input)
    if (g != kNoGroup) groups.push_back(g);
  m.lab.resize(3 * n_points);
  m.node.resize(n_points);
  m.group_offsets.resize(n_points + 1);
  m.group_members.resize(entries.size());
  std::size_t filled = 0;
  for (std::size_t p = 0; p < n_points; ++p) {
    const std::size_t g = groups[p];
    const Entry& rep = entries[starts[g]];
    for (int c = 0; c < 3; ++c) m.lab[3 * p + c] = rep.lab[c];
    m.node[p] = rep.node;
    m.group_offsets[p] = filled;
    for (std::size_t e = starts[g]; e < starts[g + 1]; ++e) m.group_members[filled++] = entries[e].node;
  }
  m.group_offsets[n_points] = filled;

  // Build the exact kd-tree over the merged points.
  if (n_points > 0) {
    const flann::Matrix<float> points(m.lab.data(), n_points, 3);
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

  // k nearest by ΔE*ab (exact kd-tree search), then CIEDE2000.
  const std::size_t k = m.Knn();
  std::array<float, 3> q = {static_cast<float>(lab[0]), static_cast<float>(lab[1]), static_cast<float>(lab[2])};
  // Per-thread buffers: no allocation per query once they have grown to k.
  thread_local std::vector<std::size_t> cand;
  thread_local std::vector<float> dist;
  cand.assign(k, kNoCandidate);
  dist.resize(k);
  flann::Matrix<float> queries(q.data(), 1, 3);
  flann::Matrix<std::size_t> indices(cand.data(), 1, k);
  flann::Matrix<float> dists(dist.data(), 1, k);
  m.index->knnSearch(queries, indices, dists, k, m.Params(1));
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
  std::array<float, 3> q = {static_cast<float>(lab[0]), static_cast<float>(lab[1]), static_cast<float>(lab[2])};
  std::vector<std::size_t> cand(k, kNoCandidate);
  std::vector<float> dist(k);
  flann::Matrix<float> queries(q.data(), 1, 3);
  flann::Matrix<std::size_t> indices(cand.data(), 1, k);
  flann::Matrix<float> dists(dist.data(), 1, k);
  m.index->knnSearch(queries, indices, dists, k, m.Params(1));
  std::vector<std::pair<NodeMatch, std::uint32_t>> found;
  for (std::size_t c : cand) {
    if (c == kNoCandidate) continue;
    const Vec3 p = PointLab(m.lab.data(), c);
    const double de = DeltaE2000(lab, p);
    if (!std::isnan(de)) found.emplace_back(NodeMatch{m.node[c], de, DeltaE76Sq(lab, p)}, static_cast<std::uint32_t>(c));
  }
  std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
    return a.first.delta_e00 < b.first.delta_e00 ||
           (a.first.delta_e00 == b.first.delta_e00 && a.first.node < b.first.node);
  });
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

  if (m.options.exhaustive) {
#pragma omp parallel for num_threads(cores) schedule(dynamic, 16)
    for (std::ptrdiff_t i = 0; i < n_queries; ++i)
      out[i] = ScanNearest(m.lab.data(), m.node.data(), m.point_count(), labs[i]);
    return out;
  }

  // Only finite queries go to FLANN; the others stay NodeMatch{}.
  std::vector<std::size_t> finite;
  finite.reserve(labs.size());
  for (std::size_t i = 0; i < labs.size(); ++i)
    if (IsFinite(labs[i])) finite.push_back(i);
  if (finite.empty()) return out;
  const std::size_t n = finite.size();
  std::vector<float> q(3 * n);
  for (std::size_t j = 0; j < n; ++j)
    for (int c = 0; c < 3; ++c) q[3 * j + c] = static_cast<float>(labs[finite[j]][c]);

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
