#include "invert/ambiguity.h"

#include <algorithm>
#include <cmath>

#include "common/colour/ciede2000.h"
#include "common/core/nan_order.h"
#include "common/optics/facet_model.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

bool OutsideOf(double theta_deg, double thickness_nm, double theta_star_deg, double thickness_star_nm,
               const Neighbourhood& hood) {
  return std::abs(thickness_nm - thickness_star_nm) >= hood.thickness_nm ||
         std::abs(theta_deg - theta_star_deg) > hood.theta_m_deg;
}

}  // namespace

AlternativeFinder::AlternativeFinder(const Table& table, const SliceNodes& slice, const NodeSearch& search,
                                     std::size_t candidates, std::size_t exhaustive_limit)
    : table_(table), slice_(slice), search_(search), candidates_(candidates),
      exact_(slice.nodes.size() <= exhaustive_limit) {
  if (!exact_) return;
  theta_deg_.resize(slice.nodes.size());
  thickness_nm_.resize(slice.nodes.size());
  for (std::size_t i = 0; i < slice.nodes.size(); ++i) {
    double d0 = 0;
    NodeGeometry(slice.nodes[i], theta_deg_[i], thickness_nm_[i], d0);
  }
  // The nodes by L* (ties by position), for the bounded scan in Find.
  for (std::size_t i = 0; i < slice.nodes.size(); ++i)
    if (std::isfinite(slice.lab[3 * i])) order_.push_back(i);
  std::stable_sort(order_.begin(), order_.end(),
                   [&](std::size_t a, std::size_t b) { return NanLastLess(slice.lab[3 * a], slice.lab[3 * b]); });
  for (std::size_t i : order_) sorted_l_.push_back(slice.lab[3 * i]);
}

void AlternativeFinder::NodeGeometry(std::uint32_t node, double& theta_m_deg, double& thickness_nm,
                                     double& d0_nm) const {
  const auto [id, it, ia] = table_.Coords(node);
  (void)ia;
  theta_m_deg = table_.axes.theta_m_deg[it];
  d0_nm = table_.axes.d0_nm[id];
  thickness_nm = LocalThicknessNm(d0_nm, DegToRad(theta_m_deg), table_.facet_length_nm);
}

Alternative AlternativeFinder::Find(const Vec3& lab, double theta_m_deg, double thickness_nm,
                                    const Neighbourhood& hood) const {
  Alternative best;
  if (exact_) {
    // Every node of the slice, visited outward from the query's L* and cut
    // off by a lower bound: CIEDE2000² = (ΔL'/S_L)² + a positive semidefinite
    // form in (ΔC'/S_C, ΔH'/S_H) (|R_T| ≤ 2; Sharma et al. 2005 eqs. 16–22),
    // and L' = L*, so ΔE00 ≥ |ΔL*| / S_L ≥ |ΔL*| / S_max with S_max the
    // largest S_L over the pairs.  Once the nearer unvisited L* is farther
    // than S_max · best, no node left can beat the best (ties → lower node).
    const double lq = lab[0];
    if (!std::isfinite(lq) || order_.empty()) return best;
    const auto s_l = [](double l_mean) {
      const double d2 = (l_mean - 50) * (l_mean - 50);
      return 1 + 0.015 * d2 / std::sqrt(20 + d2);
    };
    const double s_max = std::max(s_l(0.5 * (lq + sorted_l_.front())), s_l(0.5 * (lq + sorted_l_.back())));
    std::size_t up = static_cast<std::size_t>(std::lower_bound(sorted_l_.begin(), sorted_l_.end(), lq) -
                                              sorted_l_.begin());
    std::size_t down = up;  // the next below is down − 1
    while (down > 0 || up < order_.size()) {
      const bool take_up =
          down == 0 || (up < order_.size() && sorted_l_[up] - lq <= lq - sorted_l_[down - 1]);
      const std::size_t k = take_up ? up++ : --down;
      if (best.node != NodeMatch::kNone && std::abs(sorted_l_[k] - lq) > s_max * best.delta_e00) break;
      const std::size_t i = order_[k];
      if (!OutsideOf(theta_deg_[i], thickness_nm_[i], theta_m_deg, thickness_nm, hood)) continue;
      const Vec3 p = {slice_.lab[3 * i], slice_.lab[3 * i + 1], slice_.lab[3 * i + 2]};
      const double de = DeltaE2000(lab, p);
      if (std::isnan(de)) continue;
      if (best.node == NodeMatch::kNone || de < best.delta_e00 ||
          (de == best.delta_e00 && slice_.nodes[i] < best.node)) {
        best.node = slice_.nodes[i];
        best.delta_e00 = de;
      }
    }
  } else {
    // Candidates are sorted by ΔE00: the first node outside is the best of
    // them.  A merged search point stands for every node of identical Lab
    // (e.g. θm and −θm at L = 0), so its members are looked at one by one.
    std::vector<std::uint32_t> points;
    const std::vector<NodeMatch> cands = search_.Candidates(lab, candidates_, &points);
    for (std::size_t c = 0; c < cands.size() && best.node == NodeMatch::kNone; ++c) {
      const auto [first, last] = search_.Members(points[c]);
      for (const std::uint32_t* m = first; m != last; ++m) {
        double th = 0, d = 0, d0 = 0;
        NodeGeometry(*m, th, d, d0);
        if (!OutsideOf(th, d, theta_m_deg, thickness_nm, hood)) continue;
        best.node = *m;
        best.delta_e00 = cands[c].delta_e00;
        break;
      }
    }
  }
  if (best.node != NodeMatch::kNone) NodeGeometry(best.node, best.theta_m_deg, best.thickness_nm, best.d0_nm);
  return best;
}

}  // namespace filmcolor
