// NodeSearch (docs/model.md §4) against its oracles:
//   - ExhaustiveNearest, the exact CIEDE2000 minimum over every point: the
//     kd-tree path with knn = point count must give the same node;
//   - a brute-force ΔE*ab sort (nanoflann's `L2_vs_bruteforce`): with knn = k
//     the chosen node is the ΔE00 minimum over the true k nearest by ΔE*ab, for
//     every k = 1..8, i.e. FLANN's part is exact;
//   - on a table-like point set, how often knn = 8 + re-rank agrees with the
//     exhaustive minimum (the approximation the design accepts: observed
//     72 % / 46 % / 37 % for query noise σ = 1 / 3 / 8, see below);
//   - the certified method: equal to ExhaustiveNearest on every query (noise
//     levels, in and out of gamut, duplicates, ties), its Candidates equal to
//     a brute-force sort by ΔE00, and its lower bound (ciede2000_bound.h)
//     checked by brute force on random pairs;
//   - ties, duplicates, an empty set, NaN and inf queries, a single point.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <random>
#include <set>
#include <stdexcept>
#include <utility>
#include <vector>

#include "common/colour/ciede2000.h"
#include "common/colour/ciede2000_bound.h"
#include "common/colour/colour.h"
#include "invert/node_search.h"

namespace filmcolor {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
// A brute-force ΔE*ab² rank boundary closer than this (relative) is a near tie
// that FLANN's float distances may order either way; such queries are skipped.
constexpr double kNearTieRel = 1e-4;

struct PointSet {
  std::vector<float> lab;            // [n][3]
  std::vector<std::uint32_t> nodes;  // [n], ascending
  std::size_t size() const { return nodes.size(); }
  Vec3 At(std::size_t i) const {
    return {static_cast<double>(lab[3 * i]), static_cast<double>(lab[3 * i + 1]), static_cast<double>(lab[3 * i + 2])};
  }
};

// Uniform points in L* ∈ [0, 100], a*, b* ∈ [−60, 60]; node i = `node_step`·i.
PointSet UniformSet(std::size_t n, std::uint64_t seed, std::uint32_t node_step = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> L(0.0f, 100.0f), ab(-60.0f, 60.0f);
  PointSet s;
  for (std::size_t i = 0; i < n; ++i) {
    s.lab.push_back(L(rng));
    s.lab.push_back(ab(rng));
    s.lab.push_back(ab(rng));
    s.nodes.push_back(static_cast<std::uint32_t>(i) * node_step);
  }
  return s;
}

std::vector<Vec3> UniformQueries(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> L(-5.0, 105.0), ab(-70.0, 70.0);
  std::vector<Vec3> q(n);
  for (auto& v : q) v = {L(rng), ab(rng), ab(rng)};
  return q;
}

// A table-like set (no physics): axes [iD0][iθ][iα], node = (iD0·nθ + iθ)·nα + iα.
// The local thickness D = D0 + 200 nm · tan θ sets a full-brightness colour on
// a smooth spiral in (a*, b*) with a slowly varying L*; α scales XYZ by
// w = cos(θ)^α, pulling each (D0, θ) colour along a curve toward black.  At
// θ = 0, w = 1 for every α, so those nodes are exact duplicates across α,
// as in a real table.
PointSet TableLikeSet(std::size_t n_d0, std::size_t n_theta, std::size_t n_alpha) {
  const Vec3 white = SrgbWhiteXyz();
  PointSet s;
  for (std::size_t i = 0; i < n_d0; ++i) {
    const double D0 = n_d0 == 1 ? 118.0 : 98.0 + 40.0 * static_cast<double>(i) / static_cast<double>(n_d0 - 1);
    for (std::size_t j = 0; j < n_theta; ++j) {
      const double theta_deg = -12.0 + 24.0 * static_cast<double>(j) / static_cast<double>(n_theta - 1);
      const double theta = theta_deg * (3.14159265358979323846 / 180.0);
      const double D = D0 + 200.0 * std::tan(theta);
      const double phi = 2.0 * 3.14159265358979323846 * D / 90.0;
      const double C = 15.0 + 35.0 * std::clamp((D - 40.0) / 160.0, 0.0, 1.0);
      const double L0 = 55.0 + 12.0 * std::sin(2.0 * 3.14159265358979323846 * D / 140.0);
      const Vec3 xyz0 = LabToXyz({L0, C * std::cos(phi), C * std::sin(phi)}, white);
      for (std::size_t k = 0; k < n_alpha; ++k) {
        const double alpha = 2.0 * static_cast<double>(k);
        const double w = std::pow(std::cos(theta), alpha);
        const Vec3 lab = XyzToLab({w * xyz0[0], w * xyz0[1], w * xyz0[2]}, white);
        for (int c = 0; c < 3; ++c) s.lab.push_back(static_cast<float>(lab[c]));
        s.nodes.push_back(static_cast<std::uint32_t>((i * n_theta + j) * n_alpha + k));
      }
    }
  }
  return s;
}

// Pixel-like queries: a random point of `s` plus Gaussian noise `sigma` per component.
std::vector<Vec3> NearQueries(const PointSet& s, std::size_t n, double sigma, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, s.size() - 1);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Vec3> q(n);
  for (auto& v : q) {
    const Vec3 p = s.At(pick(rng));
    v = {p[0] + noise(rng), p[1] + noise(rng), p[2] + noise(rng)};
  }
  return q;
}

// The approximate knn method (kd-tree over CIELAB, knn re-ranked by ΔE00).
// The knn method in CIELAB (its candidates are the ΔE*ab nearest).
SearchOptions Knn(int knn, int cores = 0) {
  SearchOptions o;
  o.knn = knn;
  o.knn_space = SearchOptions::KnnSpace::kCielab;
  o.certified = false;
  o.cores = cores;
  return o;
}

// The knn method in φ (the default space).
SearchOptions KnnPhi(int knn, int cores = 0) {
  SearchOptions o = Knn(knn, cores);
  o.knn_space = SearchOptions::KnnSpace::kCiede2000;
  return o;
}

// The certified method with `knn` first candidates, proving every answer
// (no certify_max_de00 limit) unless one is given, which then applies to a
// set of any size.
SearchOptions Certified(int knn = 8, int cores = 0,
                        double limit_de00 = std::numeric_limits<double>::infinity()) {
  SearchOptions o;
  o.knn = knn;
  o.certified = true;
  o.certify_max_de00 = limit_de00;
  o.certify_every_query_up_to_points = 0;
  o.cores = cores;
  return o;
}

SearchOptions Exhaustive() {
  SearchOptions o;
  o.exhaustive = true;
  return o;
}

// ---------------------------------------------------------------------------
// Exhaustive search as the oracle.

TEST(NodeSearch, FullKnnRerankEqualsExhaustive) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const PointSet s = UniformSet(300 + 100 * seed, seed, static_cast<std::uint32_t>(seed));
    const NodeSearch kd(s.lab, s.nodes, Knn(static_cast<int>(s.size())));
    const NodeSearch ex(s.lab, s.nodes, Exhaustive());
    const auto queries = UniformQueries(200, 100 + seed);
    const auto batch = kd.Nearest(queries);
    const auto batch_ex = ex.Nearest(queries);
    for (std::size_t q = 0; q < queries.size(); ++q) {
      const NodeMatch ref = ExhaustiveNearest(s.lab, s.nodes, queries[q]);
      const NodeMatch got = kd.Nearest(queries[q]);
      ASSERT_NE(ref.node, NodeMatch::kNone);
      EXPECT_EQ(got.node, ref.node) << "seed " << seed << " query " << q;
      EXPECT_EQ(got.delta_e00, ref.delta_e00) << "seed " << seed << " query " << q;
      EXPECT_EQ(got.delta_e76_sq, ref.delta_e76_sq) << "seed " << seed << " query " << q;
      EXPECT_EQ(batch[q].node, ref.node) << "batch, seed " << seed << " query " << q;
      EXPECT_EQ(batch_ex[q].node, ref.node) << "exhaustive batch, seed " << seed << " query " << q;
      EXPECT_EQ(ex.Nearest(queries[q]).node, ref.node) << "exhaustive, seed " << seed << " query " << q;
    }
  }
}

TEST(NodeSearch, FullKnnRerankEqualsExhaustiveOnTableLikeSet) {
  // Duplicates (θ = 0 across α) are merged in NodeSearch, not in
  // ExhaustiveNearest: the lowest-node rule must make them agree.
  const PointSet s = TableLikeSet(4, 9, 5);
  const NodeSearch kd(s.lab, s.nodes, Knn(static_cast<int>(s.size())));
  ASSERT_LT(kd.point_count(), s.size());
  const auto queries = NearQueries(s, 300, 3.0, 7);
  const auto batch = kd.Nearest(queries);
  for (std::size_t q = 0; q < queries.size(); ++q) {
    const NodeMatch ref = ExhaustiveNearest(s.lab, s.nodes, queries[q]);
    EXPECT_EQ(kd.Nearest(queries[q]).node, ref.node) << "query " << q;
    EXPECT_EQ(batch[q].node, ref.node) << "query " << q;
    EXPECT_EQ(batch[q].delta_e00, ref.delta_e00) << "query " << q;
  }
}

// The kd-tree vs brute force (nanoflann's L2_vs_bruteforce): for every
// k = 1..8, the node chosen with knn = k is the ΔE00 minimum over the true
// k nearest points by ΔE*ab (a brute-force sort), and with knn = 1 it is the
// ΔE*ab nearest point itself.  Together these pin FLANN's candidate sets.
TEST(NodeSearch, KdCandidatesAreTrueDeltaE76Nearest) {
  constexpr int kMaxK = 8;
  for (std::uint64_t seed : {11u, 12u}) {
    const PointSet s = UniformSet(2000, seed);
    std::vector<std::unique_ptr<NodeSearch>> kd;
    for (int k = 1; k <= kMaxK; ++k) kd.push_back(std::make_unique<NodeSearch>(s.lab, s.nodes, Knn(k)));
    const auto queries = UniformQueries(500, 200 + seed);
    std::vector<std::vector<NodeMatch>> batch;
    for (int k = 1; k <= kMaxK; ++k) batch.push_back(kd[k - 1]->Nearest(queries));
    std::size_t skipped = 0;
    for (std::size_t q = 0; q < queries.size(); ++q) {
      // Brute force: every point by (ΔE*ab², node).
      std::vector<std::pair<double, std::size_t>> by76;
      for (std::size_t i = 0; i < s.size(); ++i) by76.emplace_back(DeltaE76Sq(queries[q], s.At(i)), i);
      std::partial_sort(by76.begin(), by76.begin() + kMaxK + 1, by76.end());
      for (int k = 1; k <= kMaxK; ++k) {
        const double gap = by76[k].first - by76[k - 1].first;
        if (gap <= kNearTieRel * by76[k].first) {
          ++skipped;
          continue;
        }
        NodeMatch want;
        for (int j = 0; j < k; ++j) {
          const std::size_t i = by76[j].second;
          const double dE = DeltaE2000(queries[q], s.At(i));
          if (want.node == NodeMatch::kNone || dE < want.delta_e00 ||
              (dE == want.delta_e00 && s.nodes[i] < want.node)) {
            want.node = s.nodes[i];
            want.delta_e00 = dE;
          }
        }
        const NodeMatch got = kd[k - 1]->Nearest(queries[q]);
        EXPECT_EQ(got.node, want.node) << "seed " << seed << " query " << q << " knn " << k;
        EXPECT_EQ(got.delta_e00, want.delta_e00) << "seed " << seed << " query " << q << " knn " << k;
        EXPECT_EQ(batch[k - 1][q].node, want.node) << "batch, seed " << seed << " query " << q << " knn " << k;
        if (k == 1) {
          EXPECT_EQ(got.node, s.nodes[by76[0].second]) << "seed " << seed << " query " << q;
          EXPECT_EQ(got.delta_e76_sq, by76[0].first) << "seed " << seed << " query " << q;
        }
      }
    }
    // Near ties at a rank boundary are rare for random floats.
    EXPECT_LT(skipped, queries.size() * kMaxK / 100) << "seed " << seed;
  }
}

// The φ index's candidates are the true nearest in φ: brute force over the
// points mapped by LabToCiede2000SearchSpace (float, as the index stores them),
// ties at the rank boundary skipped; the re-rank of those k equals the
// tree's answer, single and batch.
TEST(NodeSearch, PhiCandidatesAreTrueSearchSpaceNearest) {
  constexpr int kMaxK = 8;
  for (std::uint64_t seed : {13u, 14u}) {
    const PointSet s = UniformSet(2000, seed);
    std::vector<std::array<double, 3>> phi(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      const Vec3 x = LabToCiede2000SearchSpace(s.At(i));
      for (int c = 0; c < 3; ++c) phi[i][c] = static_cast<float>(x[c]);
    }
    const auto queries = UniformQueries(300, 300 + seed);
    std::size_t skipped = 0, checked = 0;
    for (int k : {1, 4, kMaxK}) {
      const NodeSearch kd(s.lab, s.nodes, KnnPhi(k));
      const auto batch = kd.Nearest(queries);
      for (std::size_t q = 0; q < queries.size(); ++q) {
        const Vec3 xq = LabToCiede2000SearchSpace(queries[q]);
        std::array<double, 3> fq;
        for (int c = 0; c < 3; ++c) fq[c] = static_cast<float>(xq[c]);
        std::vector<std::pair<double, std::size_t>> by_phi;
        for (std::size_t i = 0; i < s.size(); ++i) {
          double d = 0;
          for (int c = 0; c < 3; ++c) d += (phi[i][c] - fq[c]) * (phi[i][c] - fq[c]);
          by_phi.emplace_back(d, i);
        }
        std::partial_sort(by_phi.begin(), by_phi.begin() + k + 1, by_phi.end());
        if (by_phi[k].first - by_phi[k - 1].first <= kNearTieRel * by_phi[k].first) {
          ++skipped;
          continue;
        }
        NodeMatch want;
        for (int j = 0; j < k; ++j) {
          const std::size_t i = by_phi[j].second;
          const double dE = DeltaE2000(queries[q], s.At(i));
          if (want.node == NodeMatch::kNone || dE < want.delta_e00 ||
              (dE == want.delta_e00 && s.nodes[i] < want.node)) {
            want.node = s.nodes[i];
            want.delta_e00 = dE;
          }
        }
        ++checked;
        EXPECT_EQ(kd.Nearest(queries[q]).node, want.node) << "seed " << seed << " query " << q << " knn " << k;
        EXPECT_EQ(batch[q].node, want.node) << "batch, seed " << seed << " query " << q << " knn " << k;
      }
    }
    EXPECT_LT(skipped, checked / 50) << "seed " << seed;
  }
}

// How often knn = 8 + CIEDE2000 re-rank in CIELAB (and, below, in φ) equals
// the exact CIEDE2000 minimum on a table-like set (30 D0 × 41 θ × 20 α = 24 600 nodes), for pixel-like
// queries (a node plus Gaussian noise σ per Lab component).  Observed with
// this generator and seed:
//
//   σ     same node   mean excess ΔE00   max excess
//   1       72.0 %        0.0166           0.503
//   3       46.0 %        0.1107           1.845
//   8       37.0 %        0.3299           6.611
//
// far below the 90 % one might expect: the table is dense along its curves,
// so many nodes lie within a few ΔE*ab of a query, and ΔE00 (which divides
// chroma differences by S_C ≈ 1 + 0.045·C̄) ranks them differently.  Same-node
// rate by knn (same queries):
//
//   σ    knn 1     8     16    32    64    128   256   1024
//   1     30.5  72.0  83.8  90.5  97.8  100   100   100
//   3     17.5  46.0  58.8  68.2  80.2  91.5  97.5  100
//   8     14.0  37.0  45.0  53.5  64.5  73.2  83.8  97.8
//
// The bounds below guard these numbers against regressions; they are not an
// accuracy claim.
TEST(NodeSearch, Knn8AgreementWithExhaustiveOnTableLikeSet) {
  const PointSet s = TableLikeSet(30, 41, 20);
  const NodeSearch kd(s.lab, s.nodes, Knn(8));
  const NodeSearch kd128(s.lab, s.nodes, Knn(128));
  const NodeSearch phi(s.lab, s.nodes, KnnPhi(8));
  const NodeSearch ex(s.lab, s.nodes, Exhaustive());
  struct Case {
    double sigma;
    double min_agreement;    // knn = 8, observed − ~7 points
    double max_mean_excess;  // knn = 8, observed × ~1.4
  };
  for (const Case c : {Case{1.0, 0.65, 0.025}, Case{3.0, 0.40, 0.15}, Case{8.0, 0.30, 0.45}}) {
    const auto queries = NearQueries(s, 400, c.sigma, 31);
    const auto got = kd.Nearest(queries);
    const auto got128 = kd128.Nearest(queries);
    const auto got_phi = phi.Nearest(queries);
    const auto ref = ex.Nearest(queries);
    std::size_t same = 0, same128 = 0, same_phi = 0;
    double sum_excess_phi = 0;
    double max_excess = 0, sum_excess = 0;
    for (std::size_t q = 0; q < queries.size(); ++q) {
      ASSERT_NE(ref[q].node, NodeMatch::kNone);
      ASSERT_NE(got[q].node, NodeMatch::kNone);
      // The exhaustive minimum is never worse than the kd-tree's choice.
      EXPECT_LE(ref[q].delta_e00, got[q].delta_e00) << "query " << q;
      EXPECT_LE(got128[q].delta_e00, got[q].delta_e00) << "more candidates never do worse, query " << q;
      if (got[q].node == ref[q].node) ++same;
      if (got128[q].node == ref[q].node) ++same128;
      EXPECT_LE(ref[q].delta_e00, got_phi[q].delta_e00) << "query " << q;
      if (got_phi[q].node == ref[q].node) ++same_phi;
      sum_excess_phi += got_phi[q].delta_e00 - ref[q].delta_e00;
      const double excess = got[q].delta_e00 - ref[q].delta_e00;
      max_excess = std::max(max_excess, excess);
      sum_excess += excess;
    }
    const double n = static_cast<double>(queries.size());
    const double agreement = static_cast<double>(same) / n, mean_excess = sum_excess / n;
    const double agreement_phi = static_cast<double>(same_phi) / n, mean_excess_phi = sum_excess_phi / n;
    std::printf("[ knn vs exhaustive ] sigma %.0f: knn=8 same node %.1f %% of %zu queries (mean excess dE00 %.4f, "
                "max %.3f); knn=128 %.1f %%; knn=8 in phi %.1f %% (mean excess %.4f)\n",
                c.sigma, 100.0 * agreement, queries.size(), mean_excess, max_excess,
                100.0 * static_cast<double>(same128) / n, 100.0 * agreement_phi, mean_excess_phi);
    // φ's neighbours are ΔE00's far more often than CIELAB's.
    EXPECT_GT(agreement_phi, agreement + 0.1) << "sigma " << c.sigma;
    EXPECT_LT(mean_excess_phi, 0.5 * mean_excess) << "sigma " << c.sigma;
    EXPECT_GT(agreement, c.min_agreement) << "sigma " << c.sigma;
    EXPECT_LT(mean_excess, c.max_mean_excess) << "sigma " << c.sigma;
    if (c.sigma == 1.0) {
      EXPECT_GE(same128, queries.size() * 97 / 100) << "knn = 128, sigma 1";
    }
  }
}

// ---------------------------------------------------------------------------
// The certified method and its lower bound.

// The bound of ciede2000_bound.h by brute force: random pairs (q, p), p at
// log-uniform distances 1e-3..10 from q (1 % achromatic), q in and out of
// the set's L* range (the bound assumes the range for p only): ΔE00 is at
// least factor·‖Δφ‖, the per-part bound (c_l on Δℓ, c_ab on the chroma
// plane) and LowerBoundSq with the weights of any ball holding p, and the
// certified radius for ΔE00(q, p) holds p.
TEST(Ciede2000Bound, HoldsOnRandomPairs) {
  constexpr double kRoundingRel = 1e-12;  // double rounding of ΔE00 and of the bound
  const LabRange range{0.0, 100.0, 130.0};
  const Ciede2000LowerBound bound(range);
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double tightest = kInf;
  for (int n = 0; n < 300000; ++n) {
    const double Lq = u(rng) < 0.9 ? 100.0 * u(rng) : 120.0 * u(rng) - 10.0;
    const double Cq = u(rng) < 0.03 ? 0.0 : 140.0 * u(rng) * u(rng), hq = 2.0 * 3.14159265358979323846 * u(rng);
    const Vec3 q = {Lq, Cq * std::cos(hq), Cq * std::sin(hq)};
    const double scale = std::pow(10.0, -3.0 + 4.0 * u(rng));
    Vec3 p;
    do {
      p = {std::clamp(q[0] + scale * (2 * u(rng) - 1), 0.0, 100.0), q[1] + scale * (2 * u(rng) - 1),
           q[2] + scale * (2 * u(rng) - 1)};
      if (u(rng) < 0.01) p[1] = p[2] = 0.0;
    } while (std::hypot(p[1], p[2]) > range.c_max);
    const double rho = std::sqrt(DeltaE76Sq(LabToCiede2000SearchSpace(q), LabToCiede2000SearchSpace(p)));
    const double dE = DeltaE2000(q, p);
    for (const double ball : {rho, 2 * rho + 0.1, kInf}) {
      const Ciede2000LowerBound::Weights w = bound.Local(q, ball);
      ASSERT_GE(dE, w.factor * rho * (1 - kRoundingRel)) << "q " << q[0] << " " << q[1] << " " << q[2] << " p " << p[0]
                                                         << " " << p[1] << " " << p[2] << " ball " << ball;
      // Per part of φ: c_l on Δℓ, c_ab on the chroma plane (the certified search's ellipsoid).
      const Vec3 fq = LabToCiede2000SearchSpace(q), fp = LabToCiede2000SearchSpace(p);
      const Vec3 dphi = {fq[0] - fp[0], fq[1] - fp[1], fq[2] - fp[2]};
      ASSERT_GE(dE * dE, (w.c_l * w.c_l * dphi[0] * dphi[0] + w.c_ab * w.c_ab * (dphi[1] * dphi[1] + dphi[2] * dphi[2])) *
                             (1 - kRoundingRel))
          << "q " << q[0] << " " << q[1] << " " << q[2] << " p " << p[0] << " " << p[1] << " " << p[2] << " ball " << ball;
      ASSERT_EQ(w.factor, std::min(w.c_l, w.c_ab));
      const double Cp = std::hypot(p[1], p[2]);
      double chord_sq = 0;
      if (Cq > 0 && Cp > 0) {
        const double dx = q[1] / Cq - p[1] / Cp, dy = q[2] / Cq - p[2] / Cp;
        chord_sq = Cq * Cp * (dx * dx + dy * dy);
      }
      ASSERT_GE(dE * dE, w.LowerBoundSq(q[0] - p[0], Cq - Cp, chord_sq) * (1 - kRoundingRel))
          << "q " << q[0] << " " << q[1] << " " << q[2] << " p " << p[0] << " " << p[1] << " " << p[2];
      if (ball == rho && rho > 0) tightest = std::min(tightest, dE / (w.factor * rho));
    }
    ASSERT_LE(rho, bound.CertifiedRadius(q, dE) * (1 + kRoundingRel)) << "q " << q[0] << " " << q[1] << " " << q[2];
  }
  // The bound is nearly attained somewhere (it is not vacuous).
  EXPECT_LT(tightest, 1.05);
}

TEST(Ciede2000Bound, SearchSpaceWorkedValues) {
  constexpr double kTol = 1e-4;  // the header's printed digits
  const Vec3 grey = LabToCiede2000SearchSpace({50, 0, 0});
  EXPECT_EQ(grey[0], 50.0);
  EXPECT_EQ(grey[1], 0.0);
  EXPECT_EQ(grey[2], 0.0);
  const Vec3 x = LabToCiede2000SearchSpace({80, 30, 40});
  EXPECT_NEAR(x[0], 74.7709, kTol);
  EXPECT_NEAR(x[1], 15.7154, kTol);
  EXPECT_NEAR(x[2], 20.9539, kTol);
  // Local factors: near 1 for a small ball away from the blue, smaller in
  // the blue (the rotation term R_T) and for the global ball.
  const Ciede2000LowerBound bound(LabRange{});
  EXPECT_GT(bound.Local({60, 30, 20}, 0.1).factor, 0.95);
  EXPECT_LT(bound.Local({50, -10, -40}, 0.1).factor, 0.7);
  EXPECT_LT(bound.Local({60, 30, 20}, kInf).factor, 0.1);
}

// Certified == ExhaustiveNearest (node, ΔE00 and ΔE*ab bitwise) on 3 000
// queries of a table-like set with duplicates: node colours plus noise
// σ = 0.3 / 1 / 3 / 8, uniform queries in and beyond the set's box, and the
// node colours themselves (exact ties with merged duplicates), for knn 1 and 8,
// single and batch.
TEST(NodeSearch, CertifiedEqualsExhaustiveOnEveryQuery) {
  const PointSet s = TableLikeSet(12, 41, 10);
  std::vector<Vec3> queries;
  for (const double sigma : {0.3, 1.0, 3.0, 8.0}) {
    const auto q = NearQueries(s, 500, sigma, 50 + static_cast<std::uint64_t>(sigma * 10));
    queries.insert(queries.end(), q.begin(), q.end());
  }
  const auto box = UniformQueries(800, 61);  // L* −5..105, a*, b* ±70: mostly out of gamut
  queries.insert(queries.end(), box.begin(), box.end());
  for (std::size_t i = 0; i < 200; ++i) queries.push_back(s.At((i * 7919) % s.size()));
  ASSERT_EQ(queries.size(), 3000u);
  std::vector<NodeMatch> ref(queries.size());
  for (std::size_t q = 0; q < queries.size(); ++q) ref[q] = ExhaustiveNearest(s.lab, s.nodes, queries[q]);
  for (const int knn : {1, 8}) {
    const NodeSearch ns(s.lab, s.nodes, Certified(knn));
    ASSERT_LT(ns.point_count(), s.size());
    const auto batch = ns.Nearest(queries);
    for (std::size_t q = 0; q < queries.size(); ++q) {
      const NodeMatch got = ns.Nearest(queries[q]);
      ASSERT_EQ(got.node, ref[q].node) << "knn " << knn << " query " << q;
      EXPECT_EQ(got.delta_e00, ref[q].delta_e00) << "knn " << knn << " query " << q;
      EXPECT_EQ(got.delta_e76_sq, ref[q].delta_e76_sq) << "knn " << knn << " query " << q;
      EXPECT_TRUE(got.exact) << "knn " << knn << " query " << q;
      EXPECT_EQ(batch[q].node, ref[q].node) << "batch, knn " << knn << " query " << q;
    }
  }
}

// With a tolerance E (SearchOptions::certify_tolerance_de00, invert
// --certify-tolerance): every answer is within E of the exhaustive minimum,
// marked proved; at a tolerance wide enough some near-ties are given up
// (another node than the exhaustive one), and the work falls.
TEST(NodeSearch, CertifiedWithAToleranceIsWithinItOfTheMinimum) {
  const PointSet s = TableLikeSet(12, 41, 10);
  std::vector<Vec3> queries;
  for (const double sigma : {0.3, 1.0, 3.0}) {
    const auto q = NearQueries(s, 500, sigma, 70 + static_cast<std::uint64_t>(sigma * 10));
    queries.insert(queries.end(), q.begin(), q.end());
  }
  std::vector<NodeMatch> ref(queries.size());
  for (std::size_t q = 0; q < queries.size(); ++q) ref[q] = ExhaustiveNearest(s.lab, s.nodes, queries[q]);
  std::size_t given_up_at_widest = 0;
  for (const double tolerance : {0.0, 0.01, 0.1, 0.5}) {
    for (const int k : {1, 8}) {
      SearchOptions o = Certified(k);
      o.certify_tolerance_de00 = tolerance;
      const NodeSearch ns(s.lab, s.nodes, o);
      const auto batch = ns.Nearest(queries);
      std::size_t other = 0;
      for (std::size_t q = 0; q < queries.size(); ++q) {
        const NodeMatch got = ns.Nearest(queries[q]);
        EXPECT_EQ(batch[q].node, got.node) << "tolerance " << tolerance << " query " << q;
        EXPECT_TRUE(got.exact) << "tolerance " << tolerance << " query " << q;
        EXPECT_GE(got.delta_e00, ref[q].delta_e00) << "tolerance " << tolerance << " query " << q;
        EXPECT_LE(got.delta_e00, ref[q].delta_e00 + tolerance * (1 + 1e-9)) << "tolerance " << tolerance
                                                                            << " query " << q;
        other += got.node != ref[q].node;
      }
      if (tolerance == 0.0) {
        EXPECT_EQ(other, 0u) << "knn " << k;
      }
      if (tolerance == 0.5 && k == 1) given_up_at_widest = other;
    }
  }
  EXPECT_GT(given_up_at_widest, 0u);  // the tolerance is used, not ignored
  // With a limit as well: a query whose minimum is within the limit is proved
  // within the tolerance, also when the minimum lies within the tolerance
  // of the limit.
  std::size_t near_the_limit = 0;
  for (const int k : {1, 8}) {
    SearchOptions o = Certified(k, 0, 1.0);
    o.certify_tolerance_de00 = 0.3;
    const NodeSearch ns(s.lab, s.nodes, o);
    for (std::size_t q = 0; q < queries.size(); ++q) {
      if (!(ref[q].delta_e00 <= 1.0)) continue;
      near_the_limit += ref[q].delta_e00 > 0.7;
      const NodeMatch got = ns.Nearest(queries[q]);
      EXPECT_TRUE(got.exact) << "limited, query " << q;
      EXPECT_LE(got.delta_e00, ref[q].delta_e00 + 0.3 * (1 + 1e-9)) << "limited, query " << q;
    }
  }
  EXPECT_GT(near_the_limit, 20u);  // minima within the tolerance of the limit occur
}

// With a limit (invert's default, SearchOptions::certify_max_de00): a query
// whose exhaustive minimum is within it gets that node, marked exact; one
// beyond it gets a node no better than the exhaustive one, marked not exact.
// The same queries as above, so both sides of the limit occur; the knn
// method never claims exactness.
TEST(NodeSearch, CertifiedWithALimitProvesExactlyTheAnswersWithinIt) {
  const PointSet s = TableLikeSet(12, 41, 10);
  std::vector<Vec3> queries;
  for (const double sigma : {0.3, 1.0, 3.0}) {
    const auto q = NearQueries(s, 500, sigma, 90 + static_cast<std::uint64_t>(sigma * 10));
    queries.insert(queries.end(), q.begin(), q.end());
  }
  const auto box = UniformQueries(300, 93);
  queries.insert(queries.end(), box.begin(), box.end());
  const double limit = SearchOptions{}.certify_max_de00;
  ASSERT_TRUE(SearchOptions{}.certified);  // the default method
  const NodeSearch knn(s.lab, s.nodes, KnnPhi(8));
  std::vector<NodeMatch> ref(queries.size());
  for (std::size_t q = 0; q < queries.size(); ++q) ref[q] = ExhaustiveNearest(s.lab, s.nodes, queries[q]);
  // knn = 1 leaves most of the proof to the walk of the certified region.
  for (const int k : {1, 8}) {
    const NodeSearch ns(s.lab, s.nodes, Certified(k, 0, limit));
    const auto batch = ns.Nearest(queries);
    std::size_t within = 0, beyond = 0;
    for (std::size_t q = 0; q < queries.size(); ++q) {
      const NodeMatch got = ns.Nearest(queries[q]);
      EXPECT_EQ(batch[q].node, got.node) << "knn " << k << " query " << q;
      EXPECT_EQ(batch[q].exact, got.exact) << "knn " << k << " query " << q;
      if (ref[q].delta_e00 <= limit) {
        ++within;
        EXPECT_TRUE(got.exact) << "knn " << k << " query " << q;
        EXPECT_EQ(got.node, ref[q].node) << "knn " << k << " query " << q;
        EXPECT_EQ(got.delta_e00, ref[q].delta_e00) << "knn " << k << " query " << q;
      } else {
        ++beyond;
        EXPECT_FALSE(got.exact) << "knn " << k << " query " << q;
        EXPECT_GE(got.delta_e00, ref[q].delta_e00) << "knn " << k << " query " << q;
        EXPECT_GT(got.delta_e00, limit) << "knn " << k << " query " << q;
      }
    }
    EXPECT_GT(within, 300u) << "knn " << k;  // both sides are exercised
    EXPECT_GT(beyond, 300u) << "knn " << k;
  }
  for (std::size_t q = 0; q < queries.size(); ++q) EXPECT_FALSE(knn.Nearest(queries[q]).exact) << "query " << q;
}

// The default options on a set no larger than
// certify_every_query_up_to_points (paper mode's θm column): every query is
// proved, also the ones far beyond certify_max_de00, and equals the
// exhaustive answer; one point more and the limit applies again.
TEST(NodeSearch, CertifiedDefaultsProveEveryQueryOnASmallSet) {
  const SearchOptions defaults;
  const PointSet table = TableLikeSet(12, 41, 10);
  PointSet s;
  const std::size_t n = defaults.certify_every_query_up_to_points;
  ASSERT_LT(n, table.size());
  // Every 7th node with θm ≠ 0 (no duplicate colours), n of them, then one more.
  for (std::size_t i = 0; s.size() < n + 1; i += 7) {
    if ((table.nodes[i % table.size()] / 10) % 41 == 20) continue;
    const std::size_t j = i % table.size();
    s.lab.insert(s.lab.end(), table.lab.begin() + 3 * j, table.lab.begin() + 3 * j + 3);
    s.nodes.push_back(table.nodes[j]);
  }
  std::vector<Vec3> queries = UniformQueries(200, 95);  // mostly far from every point
  PointSet small = s;
  small.lab.resize(3 * n);
  small.nodes.resize(n);
  const NodeSearch ns(small.lab, small.nodes, defaults);
  ASSERT_EQ(ns.point_count(), n);
  std::size_t beyond = 0;
  for (const Vec3& q : queries) {
    const NodeMatch got = ns.Nearest(q), ref = ExhaustiveNearest(small.lab, small.nodes, q);
    EXPECT_TRUE(got.exact);
    EXPECT_EQ(got.node, ref.node);
    beyond += ref.delta_e00 > defaults.certify_max_de00;
  }
  EXPECT_GT(beyond, 100u);
  const NodeSearch larger(s.lab, s.nodes, defaults);
  ASSERT_EQ(larger.point_count(), n + 1);
  std::size_t not_proved = 0;
  for (const Vec3& q : queries) not_proved += !larger.Nearest(q).exact;
  EXPECT_GT(not_proved, 100u);
}

// NearestKnn, the global fits' answers: on a certified index, the knn method
// in φ (the same nodes as a knn index's Nearest); on an exhaustive one, the
// exhaustive answers.
TEST(NodeSearch, NearestKnnIsTheKnnMethodOnAnyIndexExceptTheExhaustive) {
  const PointSet s = TableLikeSet(12, 41, 10);
  const auto queries = NearQueries(s, 600, 3.0, 88);
  const NodeSearch certified(s.lab, s.nodes, Certified(8));
  const NodeSearch knn(s.lab, s.nodes, KnnPhi(8));
  const NodeSearch exhaustive(s.lab, s.nodes, Exhaustive());
  const auto a = certified.NearestKnn(queries), b = knn.Nearest(queries), c = knn.NearestKnn(queries);
  const auto exact = certified.Nearest(queries), e = exhaustive.NearestKnn(queries);
  std::size_t differ = 0;
  for (std::size_t q = 0; q < queries.size(); ++q) {
    EXPECT_EQ(a[q].node, b[q].node) << q;
    EXPECT_EQ(a[q].delta_e00, b[q].delta_e00) << q;
    EXPECT_EQ(c[q].node, b[q].node) << q;
    EXPECT_FALSE(a[q].exact) << q;
    EXPECT_EQ(e[q].node, exact[q].node) << q;
    EXPECT_TRUE(e[q].exact) << q;
    differ += a[q].node != exact[q].node;
  }
  EXPECT_GT(differ, 0u);  // the knn method is not the certified one here
}

// Certified Candidates(k) are the k nearest by (ΔE00, node) of a brute-force
// sort, each with its search point.
TEST(NodeSearch, CertifiedCandidatesAreTheExactKNearestByDeltaE00) {
  const PointSet s = UniformSet(3000, 71, 2);
  const NodeSearch ns(s.lab, s.nodes, Certified());
  for (const Vec3& q : UniformQueries(100, 72)) {
    std::vector<std::pair<double, std::uint32_t>> all;
    for (std::size_t i = 0; i < s.size(); ++i) all.emplace_back(DeltaE2000(q, s.At(i)), s.nodes[i]);
    std::sort(all.begin(), all.end());
    for (const std::size_t k : {std::size_t{1}, std::size_t{5}, std::size_t{64}}) {
      std::vector<std::uint32_t> points;
      const std::vector<NodeMatch> c = ns.Candidates(q, k, &points);
      ASSERT_EQ(c.size(), k);
      ASSERT_EQ(points.size(), k);
      for (std::size_t j = 0; j < k; ++j) {
        EXPECT_EQ(c[j].node, all[j].second) << "k " << k << " rank " << j;
        EXPECT_EQ(c[j].delta_e00, all[j].first) << "k " << k << " rank " << j;
        EXPECT_EQ(*ns.Members(points[j]).first, c[j].node) << "k " << k << " rank " << j;
      }
    }
  }
  EXPECT_EQ(ns.Candidates(Vec3{50, 0, 0}, 5000).size(), s.size());
  EXPECT_TRUE(ns.Candidates(Vec3{kNaN, 0, 0}, 5).empty());
}

// With a limit, every candidate within it is the brute-force one of its rank
// and marked exact; the ones beyond it are marked not exact and are no
// closer than the brute-force one of their rank.
TEST(NodeSearch, CertifiedCandidatesWithALimitAreExactWithinIt) {
  // The table-like set without its duplicate colours, so that ranks are
  // points (Candidates returns one per merged point).
  const PointSet table = TableLikeSet(12, 41, 10);
  PointSet s;
  std::set<std::array<float, 3>> seen;
  for (std::size_t i = 0; i < table.size(); ++i) {
    const std::array<float, 3> p{table.lab[3 * i], table.lab[3 * i + 1], table.lab[3 * i + 2]};
    if (!seen.insert(p).second) continue;
    s.lab.insert(s.lab.end(), p.begin(), p.end());
    s.nodes.push_back(table.nodes[i]);
  }
  ASSERT_LT(s.size(), table.size());
  const double limit = 2.0;
  const NodeSearch ns(s.lab, s.nodes, Certified(8, 0, limit));
  std::size_t exact = 0, not_exact = 0;
  for (const Vec3& q : NearQueries(s, 60, 1.0, 97)) {
    std::vector<std::pair<double, std::uint32_t>> all;
    for (std::size_t i = 0; i < s.size(); ++i) all.emplace_back(DeltaE2000(q, s.At(i)), s.nodes[i]);
    std::sort(all.begin(), all.end());
    const std::size_t k = 40;
    const std::vector<NodeMatch> c = ns.Candidates(q, k);
    ASSERT_EQ(c.size(), k);
    for (std::size_t j = 0; j < k; ++j) {
      EXPECT_EQ(c[j].exact, c[j].delta_e00 <= limit) << "rank " << j;
      if (c[j].exact) {
        ++exact;
        EXPECT_EQ(c[j].node, all[j].second) << "rank " << j;
        EXPECT_EQ(c[j].delta_e00, all[j].first) << "rank " << j;
      } else {
        ++not_exact;
        EXPECT_GE(c[j].delta_e00, all[j].first) << "rank " << j;
      }
    }
  }
  std::cout << "candidates within / beyond the limit: " << exact << " / " << not_exact << "\n";
  EXPECT_GT(exact, 100u);
  EXPECT_GT(not_exact, 100u);
}

// ---------------------------------------------------------------------------
// Ties.

TEST(NodeSearch, IdenticalPointsMergeToLowerNode) {
  // Two identical points, the higher node first in the arrays.
  const std::vector<float> lab = {50, 10, -5, 60, 0, 0, 50, 10, -5};
  const std::vector<std::uint32_t> nodes = {7, 8, 3};
  const NodeSearch kd(lab, nodes, Knn(8));
  const NodeSearch kd1(lab, nodes, Knn(1));
  const NodeSearch ex(lab, nodes, Exhaustive());
  EXPECT_EQ(NodeSearch(lab, nodes, Certified(1)).Nearest(Vec3{49, 9, -4}).node, 3u);
  EXPECT_EQ(kd.point_count(), 2u);
  EXPECT_EQ(kd.node_count(), 3u);
  const Vec3 q = {49, 9, -4};
  EXPECT_EQ(kd.Nearest(q).node, 3u);
  EXPECT_EQ(kd1.Nearest(q).node, 3u);
  EXPECT_EQ(ex.Nearest(q).node, 3u);
  EXPECT_EQ(ExhaustiveNearest(lab, nodes, q).node, 3u);
  EXPECT_EQ(kd.Nearest(std::vector<Vec3>{q})[0].node, 3u);
}

TEST(NodeSearch, EqualDeltaE00GoesToLowerNode) {
  // (50, ±10, 0) are at equal ΔE00 (and ΔE*ab) from the achromatic (50, 0, 0):
  // with C′1·C′2 = 0, ΔH′ = 0 and the hue-dependent T, R_T drop out.
  const Vec3 q = {50, 0, 0};
  const Vec3 plus = {50, 10, 0}, minus = {50, -10, 0};
  const double dPlus = DeltaE2000(q, plus), dMinus = DeltaE2000(q, minus);
  ASSERT_EQ(dPlus, dMinus) << "the construction must give bitwise-equal ΔE00";
  ASSERT_EQ(DeltaE76Sq(q, plus), DeltaE76Sq(q, minus));
  // Both orders of the two points, with a far third point.
  for (const bool plus_first : {true, false}) {
    const Vec3 first = plus_first ? plus : minus, second = plus_first ? minus : plus;
    std::vector<float> lab;
    for (const Vec3& p : {first, second, Vec3{90, 40, 40}})
      for (double c : p) lab.push_back(static_cast<float>(c));
    const std::vector<std::uint32_t> nodes = {4, 9, 12};
    for (const SearchOptions& o : {Knn(2), Knn(3), Knn(8), Exhaustive(), Certified(1), Certified(8)}) {
      const NodeSearch s(lab, nodes, o);
      const NodeMatch m = s.Nearest(q);
      EXPECT_EQ(m.node, 4u) << "plus_first " << plus_first << " knn " << o.knn << " exhaustive " << o.exhaustive;
      EXPECT_EQ(m.delta_e00, dPlus);
      EXPECT_EQ(m.delta_e76_sq, 100.0);
      EXPECT_EQ(s.Nearest(std::vector<Vec3>{q, q})[1].node, 4u);
    }
    EXPECT_EQ(ExhaustiveNearest(lab, nodes, q).node, 4u);
    // Nodes given in descending order (outside the header's contract): the
    // rule is on the node index, not the array position.
    const std::vector<std::uint32_t> desc = {9, 4, 2};
    EXPECT_EQ(NodeSearch(lab, desc, Knn(8)).Nearest(q).node, 4u);
    EXPECT_EQ(ExhaustiveNearest(lab, desc, q).node, 4u);
  }
}

// ---------------------------------------------------------------------------
// Edge cases: empty, NaN/inf, a single point, knn > point count, bad sizes.

TEST(NodeSearch, EmptySetReturnsNone) {
  for (const SearchOptions& o : {Knn(8), Exhaustive(), Certified()}) {
    const NodeSearch s({}, {}, o);
    EXPECT_EQ(s.point_count(), 0u);
    EXPECT_EQ(s.node_count(), 0u);
    EXPECT_GE(s.build_seconds(), 0.0);
    EXPECT_EQ(s.Nearest(Vec3{50, 0, 0}).node, NodeMatch::kNone);
    const auto batch = s.Nearest(std::vector<Vec3>{{50, 0, 0}, {kNaN, 0, 0}});
    ASSERT_EQ(batch.size(), 2u);
    EXPECT_EQ(batch[0].node, NodeMatch::kNone);
    EXPECT_EQ(batch[1].node, NodeMatch::kNone);
    EXPECT_TRUE(s.Nearest(std::vector<Vec3>{}).empty());
  }
  EXPECT_EQ(ExhaustiveNearest({}, {}, Vec3{50, 0, 0}).node, NodeMatch::kNone);
}

TEST(NodeSearch, NonFiniteQueriesReturnNone) {
  const PointSet s = UniformSet(100, 5);
  const std::vector<Vec3> bad = {{kNaN, 0, 0}, {50, kNaN, 0}, {50, 0, kNaN}, {kNaN, kNaN, kNaN},
                                 {kInf, 0, 0}, {50, -kInf, 0}};
  for (const SearchOptions& o : {Knn(8), Knn(1), Exhaustive(), Certified()}) {
    const NodeSearch ns(s.lab, s.nodes, o);
    // All queries non-finite.
    const auto batch = ns.Nearest(bad);
    ASSERT_EQ(batch.size(), bad.size());
    for (std::size_t i = 0; i < bad.size(); ++i) {
      EXPECT_EQ(batch[i].node, NodeMatch::kNone) << "query " << i;
      EXPECT_EQ(ns.Nearest(bad[i]).node, NodeMatch::kNone) << "query " << i;
    }
    // Mixed with finite ones: the finite queries are unaffected.
    const std::vector<Vec3> mixed = {{kNaN, 0, 0}, {50, 5, 5}, {kInf, 0, 0}, {20, -30, 10}};
    const auto m = ns.Nearest(mixed);
    EXPECT_EQ(m[0].node, NodeMatch::kNone);
    EXPECT_EQ(m[2].node, NodeMatch::kNone);
    EXPECT_EQ(m[1].node, ns.Nearest(mixed[1]).node);
    EXPECT_EQ(m[3].node, ns.Nearest(mixed[3]).node);
    EXPECT_NE(m[1].node, NodeMatch::kNone);
  }
  EXPECT_EQ(ExhaustiveNearest(s.lab, s.nodes, bad[0]).node, NodeMatch::kNone);
}

TEST(NodeSearch, HugeFiniteQueriesStillMatch) {
  // FLANN's float squared distance overflows here and it returns no
  // candidate; the result must still be the exhaustive minimum.
  const PointSet s = UniformSet(50, 6);
  const std::vector<Vec3> huge = {{1e30, 0, 0}, {50, -1e25, 3}};
  for (const SearchOptions& o : {Knn(8), Exhaustive(), Certified()}) {
    const NodeSearch ns(s.lab, s.nodes, o);
    const auto batch = ns.Nearest(huge);
    for (std::size_t i = 0; i < huge.size(); ++i) {
      const NodeMatch ref = ExhaustiveNearest(s.lab, s.nodes, huge[i]);
      ASSERT_NE(ref.node, NodeMatch::kNone) << "query " << i;
      EXPECT_EQ(ns.Nearest(huge[i]).node, ref.node) << "query " << i;
      EXPECT_EQ(batch[i].node, ref.node) << "query " << i;
    }
  }
}

TEST(NodeSearch, NonFinitePointsAreNeverChosen) {
  // An invalid node's NaN colour is left out of the search.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> lab = {nan, nan, nan, 50, 0, 0, 50, nan, 0};
  const std::vector<std::uint32_t> nodes = {0, 1, 2};
  for (const SearchOptions& o : {Knn(8), Exhaustive(), Certified()}) {
    const NodeSearch s(lab, nodes, o);
    EXPECT_EQ(s.point_count(), 1u);
    EXPECT_EQ(s.node_count(), 3u);
    EXPECT_EQ(s.Nearest(Vec3{0, 0, 0}).node, 1u);
  }
  EXPECT_EQ(ExhaustiveNearest(lab, nodes, Vec3{0, 0, 0}).node, 1u);
}

TEST(NodeSearch, SinglePoint) {
  const std::vector<float> lab = {40, 20, -10};
  const std::vector<std::uint32_t> nodes = {17};
  for (const SearchOptions& o : {Knn(1), Knn(8), Exhaustive(), Certified(1)}) {
    const NodeSearch s(lab, nodes, o);
    EXPECT_EQ(s.point_count(), 1u);
    for (const Vec3& q : {Vec3{40, 20, -10}, Vec3{0, 0, 0}, Vec3{100, -80, 80}}) {
      const NodeMatch m = s.Nearest(q);
      EXPECT_EQ(m.node, 17u);
      EXPECT_EQ(m.delta_e00, DeltaE2000(q, {40, 20, -10}));
      EXPECT_EQ(m.delta_e76_sq, DeltaE76Sq(q, {40, 20, -10}));
    }
    EXPECT_EQ(s.Nearest(Vec3{40, 20, -10}).delta_e00, 0.0);
  }
}

TEST(NodeSearch, KnnLargerThanPointCount) {
  const PointSet s = UniformSet(5, 9);
  const NodeSearch kd(s.lab, s.nodes, Knn(1000));
  const auto queries = UniformQueries(50, 10);
  const auto batch = kd.Nearest(queries);
  for (std::size_t q = 0; q < queries.size(); ++q) {
    const NodeMatch ref = ExhaustiveNearest(s.lab, s.nodes, queries[q]);
    EXPECT_EQ(kd.Nearest(queries[q]).node, ref.node) << "query " << q;
    EXPECT_EQ(batch[q].node, ref.node) << "query " << q;
  }
}

TEST(NodeSearch, SizeMismatchIsAProgrammingError) {
  const std::vector<float> lab = {50, 0, 0, 60};
  const std::vector<std::uint32_t> nodes = {0};
  EXPECT_THROW(NodeSearch(lab, nodes, Knn(8)), std::logic_error);
  EXPECT_THROW(ExhaustiveNearest(lab, nodes, Vec3{50, 0, 0}), std::logic_error);
  EXPECT_THROW(NodeSearch({50, 0, 0}, {0}, Knn(0)), std::logic_error);
}

// ---------------------------------------------------------------------------
// Merging, result fields, batch vs single, threads.

TEST(NodeSearch, DuplicateMergingReducesPointCount) {
  // 30 × 41 × 20 table-like set: θ = 0 repeats one colour over the 20 α for
  // each of the 30 D0, so 30 · 19 points merge away.
  const PointSet s = TableLikeSet(30, 41, 20);
  const NodeSearch kd(s.lab, s.nodes, Knn(8));
  EXPECT_EQ(kd.node_count(), s.size());
  EXPECT_EQ(kd.point_count(), s.size() - 30u * 19u);
  EXPECT_GT(kd.build_seconds(), 0.0);
  // Explicit duplicates: three copies of one point and -0 == +0.
  const std::vector<float> lab = {50, 0, 1, 50, -0.0f, 1, 50, 0, 1, 51, 0, 1};
  const NodeSearch d(lab, {2, 5, 6, 8}, Knn(8));
  EXPECT_EQ(d.point_count(), 2u);
  EXPECT_EQ(d.node_count(), 4u);
  EXPECT_EQ(d.Nearest(Vec3{50, 0, 1}).node, 2u);
  EXPECT_EQ(d.Nearest(Vec3{51, 0, 1}).node, 8u);
}

// The merge on a set large enough to be partitioned and deduplicated on
// several threads: 300 000 entries drawn from 40 000 colours (−0 and +0
// mixed, NaN entries among them), against a std::map of the colours' bits:
// one point per distinct colour, its representative the lowest node, its
// members every node of that colour, ascending.
TEST(NodeSearch, MergeOfALargeSetEqualsAMapOfTheColours) {
  constexpr std::size_t kEntries = 300000, kColours = 40000;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<float> l(0, 100), ab(-60, 60);
  std::vector<std::array<float, 3>> colours(kColours);
  for (auto& c : colours) c = {l(rng), ab(rng), ab(rng)};
  colours[0] = {50, 0.0f, 0.0f};
  std::uniform_int_distribution<std::size_t> pick(0, kColours - 1);
  std::vector<float> lab(3 * kEntries);
  std::vector<std::uint32_t> nodes(kEntries);
  std::map<std::array<std::uint32_t, 3>, std::vector<std::uint32_t>> groups;
  for (std::size_t i = 0; i < kEntries; ++i) {
    nodes[i] = static_cast<std::uint32_t>(3 * i + 1);
    std::array<float, 3> c = colours[pick(rng)];
    if (i % 997 == 0) c = {std::numeric_limits<float>::quiet_NaN(), 0, 0};
    if (c[0] == 50 && c[1] == 0 && i % 2 == 1) c[1] = -0.0f;  // −0 merges with +0
    std::copy(c.begin(), c.end(), lab.begin() + static_cast<std::ptrdiff_t>(3 * i));
    if (std::isnan(c[0])) continue;
    std::array<std::uint32_t, 3> bits;
    const std::array<float, 3> plus = {c[0] + 0.0f, c[1] + 0.0f, c[2] + 0.0f};
    std::memcpy(bits.data(), plus.data(), sizeof bits);
    groups[bits].push_back(nodes[i]);
  }
  for (const SearchOptions& o : {Knn(8, 2), Certified(8, 2)}) {
    const NodeSearch ns(lab, nodes, o);
    EXPECT_EQ(ns.point_count(), groups.size());
    EXPECT_EQ(ns.node_count(), kEntries);
    std::size_t checked = 0;
    for (const auto& [bits, members] : groups) {
      if (checked++ % 40 != 0) continue;  // 1000 of the colours
      std::array<float, 3> c;
      std::memcpy(c.data(), bits.data(), sizeof c);
      const Vec3 q = {c[0], c[1], c[2]};
      std::vector<std::uint32_t> points;
      const std::vector<NodeMatch> m = ns.Candidates(q, 1, &points);
      ASSERT_EQ(m.size(), 1u);
      EXPECT_EQ(m[0].node, members.front());
      EXPECT_EQ(m[0].delta_e00, 0.0);
      const auto [b, e] = ns.Members(points[0]);
      EXPECT_EQ(std::vector<std::uint32_t>(b, e), members);
    }
  }
}

TEST(NodeSearch, MatchFieldsAreTheNodesDifferences) {
  const PointSet s = UniformSet(500, 21);
  const NodeSearch kd(s.lab, s.nodes, Knn(8));
  const auto queries = UniformQueries(100, 22);
  for (const Vec3& q : queries) {
    const NodeMatch m = kd.Nearest(q);
    ASSERT_LT(m.node, s.size());
    const Vec3 p = s.At(m.node);  // node i is point i here
    EXPECT_EQ(m.delta_e00, DeltaE2000(q, p));
    EXPECT_EQ(m.delta_e76_sq, DeltaE76Sq(q, p));
  }
}

TEST(NodeSearch, BatchEqualsSingleForAnyCores) {
  const PointSet s = TableLikeSet(6, 21, 8);
  const auto queries = NearQueries(s, 1000, 4.0, 41);
  for (const bool exhaustive : {false, true}) {
    std::vector<std::vector<NodeMatch>> results;
    for (const int cores : {1, 2, 0}) {
      SearchOptions o = Knn(8, cores);
      o.exhaustive = exhaustive;
      const NodeSearch ns(s.lab, s.nodes, o);
      results.push_back(ns.Nearest(queries));
      for (std::size_t q = 0; q < queries.size(); q += 37) {
        const NodeMatch m = ns.Nearest(queries[q]);
        EXPECT_EQ(results.back()[q].node, m.node) << "exhaustive " << exhaustive << " cores " << cores;
        EXPECT_EQ(results.back()[q].delta_e00, m.delta_e00);
        EXPECT_EQ(results.back()[q].delta_e76_sq, m.delta_e76_sq);
      }
    }
    for (std::size_t q = 0; q < queries.size(); ++q) {
      EXPECT_EQ(results[0][q].node, results[1][q].node) << "exhaustive " << exhaustive << " query " << q;
      EXPECT_EQ(results[0][q].node, results[2][q].node) << "exhaustive " << exhaustive << " query " << q;
    }
  }
}

}  // namespace
}  // namespace filmcolor
