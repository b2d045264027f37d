// A lower bound of CIEDE2000 by a Euclidean distance, for exact nearest-colour
// search (invert/node_search.h, docs/model.md §4).
//
// The search space maps CIELAB (L* 0–100, a*, b* unbounded) to
//   ℓ = 50 + sgn(u)·ln(1 + 0.015|u|)/0.015,   u = L* − 50,
//   κ = ln(1 + 0.045 C*ab)/0.045,              (a_s, b_s) = κ·(a*, b*)/C*ab,
// i.e. L* and C*ab are compressed by the slopes of the CIEDE2000 weights
// S_L ≤ 1 + 0.015|L̄′ − 50| and S_C = 1 + 0.045 C̄′ (Sharma, Wu & Dalal 2005,
// eqs. 19–20) and the hue angle is kept, much as DIN99o does (DIN 6176).
// Worked value: Lab (50, 0, 0) ↦ (50, 0, 0); Lab (80, 30, 40) ↦
// (74.7709…, 15.7154…, 20.9539…).
//
// The bound (derivation in Ciede2000LowerBound::Weights): for colours q, p
// whose L* lies in [l_min, l_max] (p only) and C*ab ≤ c_max (p only), and
// ‖φ(q) − φ(p)‖ ≤ ρ,
//   ΔE00(q, p) ≥ c(q, ρ)·‖φ(q) − φ(p)‖,
// where c comes from upper bounds of S_L, S_C, S_H and |R_T| (eqs. 17–22)
// over every such pair.  It is tested by brute force in
// tests/test_node_search.cpp (Ciede2000Bound.*).
#pragma once

#include "common/colour/colour.h"

namespace filmcolor {

// φ(lab) of the search space above; finite for every finite input.
Vec3 LabToCiede2000SearchSpace(const Vec3& lab);

// The ranges of the point set that the bound may assume for p.
struct LabRange {
  double l_min = 0, l_max = 100;  // L* of every point
  double c_max = 200;             // C*ab of every point
};

class Ciede2000LowerBound {
 public:
  explicit Ciede2000LowerBound(const LabRange& range) : range_(range) {}

  // Upper bounds of the CIEDE2000 weights over the pairs (q, p) with p in
  // the range and ‖φ(q) − φ(p)‖ ≤ rho (rho = ∞: every p of the range).
  struct Weights {
    double inv_sl_sq = 1;      // 1 / S_L,max²
    double inv_s1_sq = 1;      // 1 / max(S_C,max, S_H,max)²
    double tangential = 1;     // max(cos²(Δh_max/2)/S_H,max², 1/S1²)
    double rt_factor = 1;      // 1 − |R_T|max/2 (the rotation term, eq. 22)
    double factor = 0;         // c(q, ρ): ΔE00 ≥ factor·‖Δφ‖
    // The same bound per part of φ = (ℓ, a_s, b_s): ΔE00² ≥ c_l²·Δℓ² +
    // c_ab²·‖Δ(a_s, b_s)‖², factor = min(c_l, c_ab).  Each term bounds its
    // own part of ΔE00² (lightness; chroma and hue), so the c_l of one ρ and
    // the c_ab of another may be combined where both hold.
    double c_l = 0, c_ab = 0;
    // Squared lower bound of ΔE00 from the pair's ΔL*, ΔC*ab and
    // C*ab,q·C*ab,p·|u_q − u_p|² (u the unit hue vectors): sharper than
    // (factor·‖Δφ‖)², same validity.
    double LowerBoundSq(double dL, double dC, double chroma_chord_sq) const {
      return dL * dL * inv_sl_sq + rt_factor * (dC * dC * inv_s1_sq + chroma_chord_sq * tangential);
    }
  };
  Weights Local(const Vec3& q, double rho) const;

  // A radius R in the search space such that every p of the range with
  // ΔE00(q, p) ≤ delta_e00 has ‖φ(q) − φ(p)‖ ≤ R (a few fixed-point steps
  // R ← ΔE00 / c(q, R) from the global bound; each step is valid on its own).
  // `weights`, if given, receives the weights valid within R.  Fewer
  // steps give a larger R, as valid, for fewer evaluations of the weights.
  double CertifiedRadius(const Vec3& q, double delta_e00, Weights* weights = nullptr, int max_steps = 4) const;

 private:
  LabRange range_;
};

}  // namespace filmcolor
