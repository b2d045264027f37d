#include "invert/column_search.h"

#include <algorithm>

#include "common/colour/ciede2000_terms.h"
#include "common/core/nan_order.h"

namespace filmcolor {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr std::size_t kMaxScreenCandidates = 16;

// The nodes whose screen value is ≤ limit, in order, into pick; returns
// their count, or pick.size() + 1 when more pass than pick holds.  Blocks of
// 16 are tested at once (a vectorisable "any"): most hold no candidate.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
std::size_t SelectScreened(const float* q, std::size_t n, float limit,
                           std::array<std::uint32_t, kMaxScreenCandidates>& pick) {
  constexpr std::size_t kBlock = 16;
  std::size_t picked = 0;
  for (std::size_t blk = 0; blk < n; blk += kBlock) {
    const std::size_t end = std::min(n, blk + kBlock);
    if (end - blk == kBlock) {
      int any = 0;
#pragma omp simd reduction(| : any)
      for (std::size_t l = 0; l < kBlock; ++l) any |= q[blk + l] <= limit ? 1 : 0;
      if (!any) continue;
    }
    for (std::size_t j = blk; j < end; ++j) {
      if (q[j] > limit) continue;
      if (picked == pick.size()) return pick.size() + 1;
      pick[picked++] = static_cast<std::uint32_t>(j);
    }
  }
  return picked;
}

}  // namespace

ScreenMetric ScreenMetricAt(const Vec3& lab) {
  const Ciede2000Quadratic q = LinearisedDeltaE2000(lab);
  return {static_cast<float>(q.wL), static_cast<float>(q.qaa), static_cast<float>(q.qab), static_cast<float>(q.qbb)};
}

// The screen of one pixel (L, a, b) over a whole column: q[j] for every
// node, returning the smallest.  The hottest loop of the joint fit, so it is
// also compiled for AVX2 and the variant chosen at run time (GCC function
// multi-versioning): the build stays portable, and both variants compute
// the same single-precision expression.
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
float ScreenColumn(const ColumnColours& column, float L, float a, float b, float* q) {
  const std::size_t n = column.size();
  const float* cL = column.L.data();
  const float* ca = column.a.data();
  const float* cb = column.b.data();
  const float* wL = column.wL.data();
  const float* qaa = column.qaa.data();
  const float* qab = column.qab.data();
  const float* qbb = column.qbb.data();
  float q_min = std::numeric_limits<float>::infinity();
#pragma omp simd reduction(min : q_min)
  for (std::size_t j = 0; j < n; ++j) {
    const float dL = cL[j] - L, da = ca[j] - a, db = cb[j] - b;
    const float v = wL[j] * dL * dL + qaa[j] * da * da + qab[j] * da * db + qbb[j] * db * db;
    q[j] = v;
    q_min = v < q_min ? v : q_min;
  }
  return q_min;
}

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
void PhiDistanceSq(const ColumnColours& column, const Vec3& phi_q, float* d2) {
  const std::size_t n = column.size();
  const float pl = static_cast<float>(phi_q[0]), pa = static_cast<float>(phi_q[1]), pb = static_cast<float>(phi_q[2]);
  const float* fl = column.phi_l.data();
  const float* fa = column.phi_a.data();
  const float* fb = column.phi_b.data();
#pragma omp simd
  for (std::size_t j = 0; j < n; ++j) {
    const float el = fl[j] - pl, ea = fa[j] - pa, eb = fb[j] - pb;
    d2[j] = el * el + ea * ea + eb * eb;
  }
}

void AddColumnNode(ColumnColours& c, const Vec3& lab, std::uint32_t theta_index, const ScreenMetric& m) {
  const double chroma = std::hypot(lab[1], lab[2]);
  c.chroma.push_back(chroma);
  c.hue_a.push_back(chroma > 0 ? lab[1] / chroma : 0.0);
  c.hue_b.push_back(chroma > 0 ? lab[2] / chroma : 0.0);
  c.phi.push_back(LabToCiede2000SearchSpace(lab));
  c.phi_l.push_back(static_cast<float>(c.phi.back()[0]));
  c.phi_a.push_back(static_cast<float>(c.phi.back()[1]));
  c.phi_b.push_back(static_cast<float>(c.phi.back()[2]));
  c.range.l_min = std::min(c.range.l_min, lab[0]);
  c.range.l_max = std::max(c.range.l_max, lab[0]);
  c.range.c_max = std::max(c.range.c_max, chroma);
  c.wL.push_back(m.wL);
  c.qaa.push_back(m.qaa);
  c.qab.push_back(m.qab);
  c.qbb.push_back(m.qbb);
  c.lab.push_back(lab);
  c.L.push_back(static_cast<float>(lab[0]));
  c.a.push_back(static_cast<float>(lab[1]));
  c.b.push_back(static_cast<float>(lab[2]));
  c.theta_index.push_back(theta_index);
}

ColumnColours TableColumnColours(const Table& t, std::size_t id, std::size_t ia) {
  ColumnColours c;
  for (std::size_t it = 0; it < t.axes.nTheta(); ++it) {
    const std::size_t node = t.NodeIndex(id, it, ia);
    if (!t.valid[node]) continue;
    const Vec3 lab{t.lab[node * 3], t.lab[node * 3 + 1], t.lab[node * 3 + 2]};
    AddColumnNode(c, lab, static_cast<std::uint32_t>(it), ScreenMetricAt(lab));
    c.node.push_back(static_cast<std::uint32_t>(node));
  }
  return c;
}

ColumnColours SliceColumnColours(const Table& t, const SliceNodes& slice) {
  ColumnColours c;
  for (std::size_t i = 0; i < slice.nodes.size(); ++i) {
    const Vec3 lab{slice.lab[3 * i], slice.lab[3 * i + 1], slice.lab[3 * i + 2]};
    if (!std::isfinite(lab[0]) || !std::isfinite(lab[1]) || !std::isfinite(lab[2])) continue;
    const auto [id, it, ia] = t.Coords(slice.nodes[i]);
    (void)id;
    (void)ia;
    AddColumnNode(c, lab, static_cast<std::uint32_t>(it), ScreenMetricAt(lab));
    c.node.push_back(slice.nodes[i]);
  }
  return c;
}

NodeMatch ExactNearestNode(const Vec3& lab, const ColumnColours& column, std::vector<float>& q) {
  const auto [e, j] = ExactBest(lab, column, [](std::size_t) { return true; }, q);
  NodeMatch m;
  if (j == kNoNode) return m;
  const Vec3& p = column.lab[j];
  m.node = column.node[j];
  m.delta_e00 = e;
  m.delta_e76_sq = (p[0] - lab[0]) * (p[0] - lab[0]) + (p[1] - lab[1]) * (p[1] - lab[1]) +
                   (p[2] - lab[2]) * (p[2] - lab[2]);
  m.exact = true;
  return m;
}

ColumnBound::ColumnBound(const ColumnColours& column, const Vec3& lab, double limit)
    : ColumnBound(column, lab, LabToCiede2000SearchSpace(lab), limit) {}

ColumnBound::ColumnBound(const ColumnColours& column, const Vec3& lab, const Vec3& phi_q, double limit)
    : c_(column), lab_(lab), phi_q_(phi_q) {
  // The global bound's radius, without the fixed-point steps that shrink it
  // (ciede2000_bound.h): behind the single-precision pre-test a larger
  // radius costs little, and each step is an evaluation of the weights
  // (measured on a 1600 x 1200 gradient frame: the field's solve 0.61 s
  // with four steps, 0.44 s with none).
  const double radius = Ciede2000LowerBound(column.range).CertifiedRadius(lab, limit, &w_, 0);
  radius_sq_ = radius * radius * (1 + 1e-6) + 1e-9;
  cq_ = std::hypot(lab[1], lab[2]);
  uq_a_ = cq_ > 0 ? lab[1] / cq_ : 0.0;
  uq_b_ = cq_ > 0 ? lab[2] / cq_ : 0.0;
}

// The three tests in the order of their cost; each holds on its own, with a
// relative margin of 1e-9 for the rounding of ΔE00 itself, so a node whose
// ΔE00 ties the best is never ruled out (ties go to the lower position).
bool ColumnBound::MayBeat(std::size_t j, double best) const {
  // Beyond the certified radius of `limit` (in φ): ΔE00 > limit ≥ best.
  const Vec3& phi_p = c_.phi[j];
  const double d0 = phi_p[0] - phi_q_[0], d1 = phi_p[1] - phi_q_[1], d2 = phi_p[2] - phi_q_[2];
  if (d0 * d0 + d1 * d1 + d2 * d2 > radius_sq_) return false;
  // Within it, the bound from ΔL*, ΔC*ab and the hue chord with the weights
  // valid there (common/colour/ciede2000_bound.h).
  const double dL = c_.lab[j][0] - lab_[0];
  const double du_a = c_.hue_a[j] - uq_a_, du_b = c_.hue_b[j] - uq_b_;
  const double chord_sq = cq_ * c_.chroma[j] * (du_a * du_a + du_b * du_b);
  const double margin = 1 + 1e-9;
  if (w_.LowerBoundSq(dL, c_.chroma[j] - cq_, chord_sq) > best * best * margin) return false;
  // The lightness term alone: ΔE00 ≥ |ΔL′|/S_L with the pair's own S_L
  // (Sharma, Wu & Dalal 2005 eqs. 8, 15, 22; the other terms form a positive
  // semi-definite form for |R_T| < 2), L′ = L*.
  return std::abs(dL) <= best * ciede2000_terms::WeightSL(0.5 * (c_.lab[j][0] + lab_[0])) * margin;
}

// Best ΔE00 of one pixel over the column's nodes: screen, then exact at the
// candidates (every node when candidates = 0).
std::pair<double, std::uint32_t> ScreenedBestNode(const Vec3& lab, const ColumnColours& column, int candidates,
                                                  bool far_exhaustive, std::vector<float>& q) {
  const std::size_t n = column.size();
  if (n == 0) return {kInf, 0};
  double best = kInf;
  std::uint32_t best_node = 0;
  const auto exhaustive = [&]() -> std::pair<double, std::uint32_t> {
    for (std::size_t j = 0; j < n; ++j) {
      const double e = DeltaE2000(lab, column.lab[j]);
      if (e < best) {
        best = e;
        best_node = static_cast<std::uint32_t>(j);
      }
    }
    return {best, best_node};
  };
  if (candidates <= 0 || static_cast<std::size_t>(candidates) >= n) return exhaustive();
  q.resize(n);
  float* qq = q.data();
  const float q_min = ScreenColumn(column, static_cast<float>(lab[0]), static_cast<float>(lab[1]),
                                   static_cast<float>(lab[2]), qq);
  // Squared values: the exact ΔE00 within ≈ 1.14× of the screen's best.
  // Measured on test_joint_fit's screen test (4500 pixels up to σ = 1.5 Lab
  // units off the column, and anywhere): 1.0 misses the exact minimum on
  // 2 % of them, 1.05 on 1 in 4500, 1.15 and above on none; 1.3 keeps a
  // margin, with fewer exact evaluations per pixel than the former 1.5.
  constexpr float kScreenRatio = 1.3f;
  const float limit = q_min * kScreenRatio + 1e-6f;
  std::array<std::uint32_t, kMaxScreenCandidates> pick;
  std::size_t picked = SelectScreened(qq, n, limit, pick);
  const bool overflow = picked > pick.size();
  if (overflow) {  // rare: the smallest `candidates` by a partial sort of the indices
    std::vector<std::uint32_t> all;
    for (std::size_t j = 0; j < n; ++j)
      if (qq[j] <= limit) all.push_back(static_cast<std::uint32_t>(j));
    std::partial_sort(all.begin(), all.begin() + static_cast<long>(pick.size()), all.end(),
                      [&](std::uint32_t x, std::uint32_t y) { return NanLastLess(qq[x], qq[y]); });
    std::copy(all.begin(), all.begin() + static_cast<long>(pick.size()), pick.begin());
    picked = pick.size();
  }
  const std::size_t keep = std::min<std::size_t>(picked, static_cast<std::size_t>(candidates));
  if (keep < picked)
    std::partial_sort(pick.begin(), pick.begin() + static_cast<long>(keep), pick.begin() + static_cast<long>(picked),
                      [&](std::uint32_t x, std::uint32_t y) { return NanLastLess(qq[x], qq[y]); });
  picked = keep;
  for (std::size_t c = 0; c < picked; ++c) {
    const double e = DeltaE2000(lab, column.lab[pick[c]]);
    if (e < best) {
      best = e;
      best_node = pick[c];
    }
  }
  // Far from every node the linearisation fails (tested: the screen is exact
  // for colours within a few ΔE00 of the column, not for arbitrary ones):
  // beyond kFarScreen (ΔE00 ≈ 3) every other node is checked against the
  // best so far, skipped where the lightness term alone rules it out
  // (ΔE00 ≥ |ΔL′|/S_L, Sharma eqs. 8, 15, 22, since the other terms are a
  // positive semi-definite form for |RT| < 2), so the answer is exact.
  // Then two bounds of common/colour/ciede2000_bound.h: nodes beyond the
  // certified radius of the best so far (in its search space φ), and
  // within it the bound from ΔL*, ΔC*ab and the hue chord with the weights
  // valid there.  Measured on the study's row bimodal-d0-103-g1.2-sat (3 DN,
  // 5 % saturated; 1.7 % of the pixel evaluations far, 211 nodes each): the
  // lightness test alone evaluated 36 % of their nodes, and the fit's local
  // and profile steps took 0.65 s against 0.42 s with the bounds (0.26 s
  // without the fallback, which is not exact); the answers are identical.
  constexpr float kFarScreen = 9.0f;
  if (far_exhaustive && q_min > kFarScreen) {
    const ColumnBound bound(column, lab, best);
    for (std::size_t j = 0; j < n; ++j) {
      if (!bound.MayBeat(j, best)) continue;
      const double e = DeltaE2000(lab, column.lab[j]);
      if (e < best) {
        best = e;
        best_node = static_cast<std::uint32_t>(j);
      }
    }
  }
  return {best, best_node};
}
std::vector<NodeMatch> ExactNearestNodes(const ColumnColours& column, const std::vector<Vec3>& labs) {
  std::vector<NodeMatch> out(labs.size());
#pragma omp parallel
  {
    std::vector<float> scratch;
#pragma omp for schedule(dynamic, 64)
    for (std::size_t k = 0; k < labs.size(); ++k) out[k] = ExactNearestNode(labs[k], column, scratch);
  }
  return out;
}

}  // namespace filmcolor
