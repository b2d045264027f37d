// Per-pixel ambiguity: the best answer outside the neighbourhood of
// the chosen one, and its CIEDE2000 gap to it.
//
// A table node (D0, θm, α) with local thickness D = D0 + L tan θm (paper
// eq. 1) is inside the neighbourhood of an answer (D*, θm*) when
//
//     |D − D*| < thickness_nm   and   |θm − θm*| ≤ theta_m_deg.
//
// Everything else is a distinct explanation of the colour: another
// interference order (|ΔD| of half an order period or more), the other flank
// of the V-groove (θm of the other sign), or, in free mode, another split of
// the same D into D0 and θm.  α alone never makes a node distinct (it scales
// the brightness).  The interference-order check is the special case
// theta_m_deg = ∞.
//
// The alternative is the node of least ΔE00 outside the neighbourhood, found
//   - exactly, over every node of the searched slice, when the slice has at
//     most `exhaustive_limit` nodes (paper mode: one θm column; grain mode:
//     one D0 slice) — by the exact column search of column_search.h (the
//     screen's best outside node, then every node its lower bounds do not
//     rule out), so the answer is the full scan's — or
//   - among the `candidates` nearest nodes by ΔE*ab from the kd-tree (free
//     mode's whole table), re-ranked by ΔE00; when none of them is outside
//     the neighbourhood the pixel has no alternative (gap NaN, not
//     ambiguous), so on large slices the ambiguity fraction is a lower bound.
// The gap is ΔE00(alternative node) − ΔE00(answer); the answer may be a
// refined (continuous) one, the alternative is always a table node.
//
// The proof's limit: on a dense column the best outside is nearly always
// the answer's own neighbour just beyond the θm window, several ΔE00 away,
// with a run of near-ties behind it that the lower bounds cannot rule out
// (about 120 exact evaluations a pixel on a 0.05° column).  A caller that
// needs only small gaps exactly (the ambiguity margin) passes a limit: the
// scan then proves every alternative within it and stops there.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "common/colour/colour.h"
#include "common/table/table.h"
#include "invert/global_fit.h"
#include "invert/column_search.h"
#include "invert/node_search.h"

namespace filmcolor {

struct Neighbourhood {
  double thickness_nm = std::numeric_limits<double>::infinity();
  double theta_m_deg = std::numeric_limits<double>::infinity();
};

struct Alternative {
  std::uint32_t node = NodeMatch::kNone;  // table node, kNone = none found
  double delta_e00 = std::numeric_limits<double>::quiet_NaN();
  double theta_m_deg = std::numeric_limits<double>::quiet_NaN(), thickness_nm = theta_m_deg, d0_nm = theta_m_deg;
  // The exact best outside (false: the exact scan's proof stopped at its
  // limit and found none within it; the kd-tree candidates' method).
  bool proved = false;
};

class AlternativeFinder {
 public:
  // `slice` the searched nodes (as CollectValidNodes gives them), `search`
  // the kd-tree over the same nodes (used only above exhaustive_limit).
  AlternativeFinder(const Table& table, const SliceNodes& slice, const NodeSearch& search, std::size_t candidates,
                    std::size_t exhaustive_limit = 4096);
  bool exact() const { return exact_; }
  // The best node outside `hood` of the answer (theta_m_deg, thickness_nm)
  // for the colour `lab` (CIELAB of the pixel under the fitted gain).  The
  // exact scan proves alternatives up to `limit_de00`: beyond it the best
  // found (proved = false), and no node outside the neighbourhood lies
  // within the limit.
  Alternative Find(const Vec3& lab, double theta_m_deg, double thickness_nm, const Neighbourhood& hood,
                   double limit_de00 = std::numeric_limits<double>::infinity()) const;

 private:
  void NodeGeometry(std::uint32_t node, double& theta_m_deg, double& thickness_nm, double& d0_nm) const;
  const Table& table_;
  const NodeSearch& search_;
  std::size_t candidates_;
  bool exact_;
  ColumnColours colours_;                         // the slice's finite nodes (exact scan)
  std::vector<double> theta_deg_, thickness_nm_;  // per node of colours_
};

}  // namespace filmcolor
