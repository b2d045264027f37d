#include "invert/ambiguity.h"

#include <algorithm>
#include <cmath>

#include "common/optics/facet_model.h"
#include "common/core/units.h"
#include "invert/column_search.h"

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
    : table_(table), search_(search), candidates_(candidates),
      exact_(slice.nodes.size() <= exhaustive_limit) {
  if (!exact_) return;
  // The slice's finite nodes as a column (column_search.h), each with its
  // θm and local thickness.
  colours_ = SliceColumnColours(table, slice);
  theta_deg_.resize(colours_.size());
  thickness_nm_.resize(colours_.size());
  for (std::size_t k = 0; k < colours_.size(); ++k) {
    double d0 = 0;
    NodeGeometry(colours_.node[k], theta_deg_[k], thickness_nm_[k], d0);
  }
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
                                    const Neighbourhood& hood, double limit_de00) const {
  Alternative best;
  if (exact_) {
    // Every node of the slice outside the neighbourhood, by the exact
    // column search (column_search.h): the full scan's answer wherever it
    // lies within limit_de00, the best found (proved = false) beyond.
    thread_local std::vector<float> scratch;
    const auto [e, k] = ExactBest(
        lab, colours_,
        [&](std::size_t j) { return OutsideOf(theta_deg_[j], thickness_nm_[j], theta_m_deg, thickness_nm, hood); },
        scratch, limit_de00);
    if (k != kNoNode) {
      best.node = colours_.node[k];
      best.delta_e00 = e;
      best.proved = e <= limit_de00;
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
