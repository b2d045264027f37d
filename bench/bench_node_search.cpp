// NodeSearch throughput (docs/model.md §4; docs/performance.md, "invert"):
// queries per second on uniform random Lab points versus a table-like point
// set of the same size (81 D0 × 241 θ × 40 α = 780 840 nodes), knn = 8,
// single queries versus one batch call; the cost of a larger knn; FLANN's
// kd-tree leaf size; the exhaustive reference; the build (merge + kd-tree).
//
//   build/bench/bench_node_search
//   build/bench/bench_node_search --benchmark_filter=Leaf
//
// Query pools: "near" = a random point of the set plus Gaussian noise σ = 3
// per Lab component (pixel-like), "box" = uniform in the set's bounding box.
// The uniform point set fills the table-like set's bounding box.
//
// Results, 2 cores (AMD EPYC VM, shared: runs vary by up to ±25 %), g++ -O2,
// best of 3 repetitions, queries per second:
//
//   set      queries  knn   single (1 thread)   batch, 1 thread   batch, 2 threads
//   uniform  near       8        154 k               224 k              503 k
//   uniform  box        8        179 k               205 k              511 k
//   table    near       8       31.8 k              28.9 k             63.3 k
//   table    box        8        8.9 k               7.8 k             16.4 k
//   table    near      32       20.0 k                 –               48.1 k
//   table    near     128       10.6 k                 –               25.6 k
//   exhaustive CIEDE2000 (one thread): 10.7 /s uniform, 11.9 /s table
//   build (merge + kd-tree): 0.35 s uniform (780 840 points), 0.21 s table
//     (780 840 nodes → 777 681 points: θ = 0 repeats over α)
//
// The table-like set is 5–8× ("near") and 20–30× ("box") slower than uniform
// points of the same size: its points lie on a thin sheet of curves, so the
// ball around an off-sheet query cuts many kd-tree cells.  On uniform points a
// single-query call costs ~2 µs more than a query inside a batch (FLANN's
// OpenMP region and result set per call).
//
// FLANN alone (BM_FlannLeafSize, knn 8, one thread, "near" queries), k/s:
//
//   leaf        4     8     12    16    32    64    128   256
//   uniform   192   263   356   322   377   406   363   322
//   table     8.8  13.9  21.8  19.5  24.0  31.1  38.0  35.9
//
// (best of two sweeps of 3 repetitions; a separate interleaved best-of-5 run of
// 12/32/64/128/256 gave uniform 273/370/401/352/289 k/s, table 20.5/30.2/
// 33.6/35.0/34.6 k/s near and 4.3/7.4/8.3/8.6/8.4 k/s box), hence
// kLeafMaxSize = 64 in invert/node_search.cpp.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "common/colour/colour.h"
#include "invert/node_search.h"

#include "bench/table_like_points.h"
#include "invert/flann_include.h"

namespace filmcolor {
namespace {

constexpr std::size_t kPoolSize = 1 << 14;  // queries per pool (and per batch)

struct PointSet {
  std::vector<float> lab;            // [n][3]
  std::vector<std::uint32_t> nodes;  // [n], ascending
  std::size_t size() const { return nodes.size(); }
};

// The shared table-like point set (bench/table_like_points.h).
PointSet TableLikeSet(std::size_t n_d0, std::size_t n_theta, std::size_t n_alpha) {
  SliceNodes t = TableLikePoints(n_d0, n_theta, n_alpha);
  PointSet s;
  s.lab = std::move(t.lab);
  s.nodes = std::move(t.nodes);
  return s;
}

std::array<std::array<float, 2>, 3> BoundingBox(const PointSet& s) {
  std::array<std::array<float, 2>, 3> box;
  for (int c = 0; c < 3; ++c) box[c] = {s.lab[c], s.lab[c]};
  for (std::size_t i = 0; i < s.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      box[c][0] = std::min(box[c][0], s.lab[3 * i + c]);
      box[c][1] = std::max(box[c][1], s.lab[3 * i + c]);
    }
  return box;
}

PointSet UniformSet(std::size_t n, const std::array<std::array<float, 2>, 3>& box, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  PointSet s;
  s.lab.resize(3 * n);
  for (std::size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) s.lab[3 * i + c] = std::uniform_real_distribution<float>(box[c][0], box[c][1])(rng);
  s.nodes.resize(n);
  for (std::size_t i = 0; i < n; ++i) s.nodes[i] = static_cast<std::uint32_t>(i);
  return s;
}

enum SetKind { kUniform = 0, kTable = 1 };
enum QueryKind { kNear = 0, kBox = 1 };

const PointSet& Set(int kind) {
  static const PointSet table = TableLikeSet(81, 241, 40);
  static const PointSet uniform = UniformSet(table.size(), BoundingBox(table), 2);
  return kind == kTable ? table : uniform;
}

const std::vector<Vec3>& Queries(int set, int kind) {
  static std::array<std::array<std::vector<Vec3>, 2>, 2> pools;
  std::vector<Vec3>& q = pools[set][kind];
  if (q.empty()) {
    const PointSet& s = Set(set);
    std::mt19937_64 rng(100 + 10 * static_cast<std::uint64_t>(set) + static_cast<std::uint64_t>(kind));
    q.resize(kPoolSize);
    if (kind == kNear) {
      std::uniform_int_distribution<std::size_t> pick(0, s.size() - 1);
      std::normal_distribution<double> noise(0.0, 3.0);
      for (auto& v : q) {
        const std::size_t i = pick(rng);
        for (int c = 0; c < 3; ++c) v[c] = static_cast<double>(s.lab[3 * i + c]) + noise(rng);
      }
    } else {
      const auto box = BoundingBox(s);
      for (auto& v : q)
        for (int c = 0; c < 3; ++c) v[c] = std::uniform_real_distribution<double>(box[c][0], box[c][1])(rng);
    }
  }
  return q;
}

const char* SetName(int set) { return set == kTable ? "table" : "uniform"; }
const char* QueryName(int kind) { return kind == kNear ? "near" : "box"; }

// Cached searchers, one per (set, knn, exhaustive, cores).
const NodeSearch& Searcher(int set, int knn, bool exhaustive, int cores) {
  struct Entry {
    int set, knn;
    bool exhaustive;
    int cores;
    std::unique_ptr<NodeSearch> search;
  };
  static std::vector<Entry> cache;
  for (const Entry& e : cache)
    if (e.set == set && e.knn == knn && e.exhaustive == exhaustive && e.cores == cores) return *e.search;
  SearchOptions o;
  o.knn = knn;
  o.certified = false;  // the knn method (or the exhaustive reference)
  o.exhaustive = exhaustive;
  o.cores = cores;
  cache.push_back({set, knn, exhaustive, cores, std::make_unique<NodeSearch>(Set(set).lab, Set(set).nodes, o)});
  return *cache.back().search;
}

// Build: merge identical points + FLANN kd-tree.  Args: set.
void BM_Build(benchmark::State& state) {
  const int set = static_cast<int>(state.range(0));
  const PointSet& s = Set(set);
  double build_s = 0;
  std::size_t points = 0;
  for (auto _ : state) {
    SearchOptions knn;
    knn.certified = false;  // the kd-tree alone, without the certified method's per-point terms
    const NodeSearch ns(s.lab, s.nodes, knn);
    build_s = ns.build_seconds();
    points = ns.point_count();
    benchmark::DoNotOptimize(points);
  }
  state.SetLabel(SetName(set));
  state.counters["nodes"] = static_cast<double>(s.size());
  state.counters["points"] = static_cast<double>(points);
  state.counters["build_s"] = build_s;
}
BENCHMARK(BM_Build)->Arg(kUniform)->Arg(kTable)->Unit(benchmark::kMillisecond)->UseRealTime();

// One query per call, single thread.  Args: set, query kind, knn.
void BM_Single(benchmark::State& state) {
  const int set = static_cast<int>(state.range(0)), kind = static_cast<int>(state.range(1));
  const int knn = static_cast<int>(state.range(2));
  const NodeSearch& ns = Searcher(set, knn, false, 1);
  const std::vector<Vec3>& q = Queries(set, kind);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ns.Nearest(q[i]));
    i = (i + 1) % q.size();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.SetLabel(std::string(SetName(set)) + "/" + QueryName(kind) + "/knn" + std::to_string(knn));
}
BENCHMARK(BM_Single)
    ->ArgsProduct({{kUniform, kTable}, {kNear, kBox}, {8}})
    ->Args({kTable, kNear, 32})
    ->Args({kTable, kNear, 128})
    ->Unit(benchmark::kMicrosecond)
    ->UseRealTime();

// One batch call of kPoolSize queries.  Args: set, query kind, knn, cores (0 = all).
void BM_Batch(benchmark::State& state) {
  const int set = static_cast<int>(state.range(0)), kind = static_cast<int>(state.range(1));
  const int knn = static_cast<int>(state.range(2)), cores = static_cast<int>(state.range(3));
  const NodeSearch& ns = Searcher(set, knn, false, cores);
  const std::vector<Vec3>& q = Queries(set, kind);
  for (auto _ : state) benchmark::DoNotOptimize(ns.Nearest(q).data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * q.size()));
  state.SetLabel(std::string(SetName(set)) + "/" + QueryName(kind) + "/knn" + std::to_string(knn));
  state.counters["threads"] = cores > 0 ? cores : omp_get_max_threads();
}
BENCHMARK(BM_Batch)
    ->ArgsProduct({{kUniform, kTable}, {kNear, kBox}, {8}, {1, 0}})
    ->Args({kTable, kNear, 32, 0})
    ->Args({kTable, kNear, 128, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The exhaustive CIEDE2000 reference, one query per call.  Args: set.
void BM_ExhaustiveSingle(benchmark::State& state) {
  const int set = static_cast<int>(state.range(0));
  const NodeSearch& ns = Searcher(set, 8, true, 1);
  const std::vector<Vec3>& q = Queries(set, kNear);
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ns.Nearest(q[i]));
    i = (i + 1) % q.size();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.SetLabel(SetName(set));
}
BENCHMARK(BM_ExhaustiveSingle)->Arg(kUniform)->Arg(kTable)->Iterations(5)->Unit(benchmark::kMillisecond)->UseRealTime();

// FLANN alone (no merge, no re-rank): the kd-tree leaf size.  One batch
// knnSearch (knn = 8, one thread) over the "near" pool.  Args: set, leaf size.
void BM_FlannLeafSize(benchmark::State& state) {
  const int set = static_cast<int>(state.range(0));
  const int leaf = static_cast<int>(state.range(1));
  const PointSet& s = Set(set);
  std::vector<float> points = s.lab;  // FLANN keeps a pointer to the data
  const flann::Matrix<float> data(points.data(), s.size(), 3);
  flann::Index<flann::L2<float>> index(data, flann::KDTreeSingleIndexParams(leaf));
  const auto t0 = std::chrono::steady_clock::now();
  index.buildIndex();
  const double build_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::vector<Vec3>& q = Queries(set, kNear);
  std::vector<float> qf(3 * q.size());
  for (std::size_t i = 0; i < q.size(); ++i)
    for (int c = 0; c < 3; ++c) qf[3 * i + c] = static_cast<float>(q[i][c]);
  constexpr std::size_t k = 8;
  std::vector<std::size_t> idx(q.size() * k);
  std::vector<float> dist(q.size() * k);
  flann::Matrix<float> queries(qf.data(), q.size(), 3);
  flann::Matrix<std::size_t> indices(idx.data(), q.size(), k);
  flann::Matrix<float> dists(dist.data(), q.size(), k);
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  params.cores = 1;
  for (auto _ : state) {
    index.knnSearch(queries, indices, dists, k, params);
    benchmark::DoNotOptimize(idx.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * q.size()));
  state.SetLabel(std::string(SetName(set)) + "/leaf" + std::to_string(leaf));
  state.counters["build_s"] = build_s;
}
BENCHMARK(BM_FlannLeafSize)
    ->ArgsProduct({{kUniform, kTable}, {4, 8, 12, 16, 32, 64, 128, 256}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace filmcolor

BENCHMARK_MAIN();
