// Derivation of the bound (Sharma, Wu & Dalal 2005, eqs. 1–22; kL = kC = kH = 1).
//
// ΔE00² = (ΔL′/S_L)² + x² + y² + R_T·x·y with x = ΔC′/S_C, y = ΔH′/S_H
// (eq. 22), L′ = L*.  Every weight is a function of the pair's means, so it
// is bounded over the neighbourhood N = {p : ‖φ(q) − φ(p)‖ ≤ ρ, p in range}:
//   L*:   |Δℓ| ≤ ρ gives L*_p ∈ [L_lo, L_hi], hence L̄′ in an interval and
//         S_L ≤ S_L,max (eq. 19 is increasing in |L̄′ − 50|).  By the mean
//         value theorem Δℓ = ΔL*/(1 + 0.015|ξ − 50|) with ξ between L*_q and
//         L*_p, so (ΔL′/S_L)² ≥ c_L²·Δℓ², c_L = (1 + 0.015 min|ξ − 50|)/S_L,max.
//   C*ab: |Δκ| ≤ ρ gives C*ab,p ∈ [C_lo, C_hi], the mean C̄*ab in an interval,
//         G ∈ [G(C̄_hi), G(C̄_lo)] (eq. 3 decreases in C̄*ab), and
//         C̄′ ≤ (1 + G)·C̄*ab = f(C̄*ab) ≤ f(C̄_hi) (C′ ≤ (1 + G)·C*ab, and
//         f′ = 1.5 − 2.25s + 1.75s³ > 0.5 with s = √(C̄⁷/(C̄⁷ + 25⁷))), so
//         S_C ≤ 1 + 0.045 f(C̄_hi) (eq. 20).
//   hue:  φ keeps the hue angle h of (a*, b*), so |Δh| ≤ asin(ρ/κ_q) when
//         κ_q > ρ.  The primed hues are the images of h under
//         (a, b) ↦ ((1 + G)a, b), monotone in h and in G, so both lie in an arc
//         [A, B] (shorter than 180°), and so does h̄′ (eq. 14, the midpoint of
//         the shorter arc).  T (eq. 15) and Δθ (eq. 18) are bounded over the
//         arc by tables of their maxima per degree; S_H ≤ 1 + 0.015·f(C̄_hi)·T_max
//         (eq. 21) and |R_T| ≤ 2√(C̄′⁷/(C̄′⁷ + 25⁷))·sin(2Δθ_max) (eqs. 16–17).
// Then:
//   R_T·x·y ≥ −(|R_T|/2)(x² + y²), so x² + y² + R_T·x·y ≥ (1 − |R_T|max/2)(x² + y²).
//   ΔC′² + ΔH′² = |(Δa′, Δb)|² ≥ ΔC*ab² + C_q C_p |Δu|² (a′ = (1 + G)a*, G ≥ 0;
//   u the unit hue vector), and ΔH′² ≥ C′_q C′_p sin²Δh′ = (1 + G)² C_q² C_p²
//   sin²Δh / (C′_q C′_p) ≥ C_q C_p sin²Δh = C_q C_p |Δu|² cos²(Δh/2)
//   (2(1 − cos t) ≥ sin²t; the cross product scales by det = 1 + G).  Minimising
//   ΔC′²/S_C² + ΔH′²/S_H² under these two constraints (S_H ≤ S_C as T < 3):
//   x² + y² ≥ ΔC*ab²/S1² + C_q C_p |Δu|²·max(cos²(Δh_max/2)/S_H,max², 1/S1²).
//   In φ, ‖Δφ_ab‖² = Δκ² + κ_q κ_p |Δu|² with Δκ² ≤ ΔC*ab²/(1 + 0.045 C_lo)²
//   and κ_q κ_p ≤ τ(C_q)·τ(C_lo)·C_q C_p, τ(C) = κ/C decreasing.
// Together ΔE00² ≥ c_L²·Δℓ² + c_ab²·‖Δφ_ab‖², c_ab² the lesser of the radial
// and tangential ratios, and so ΔE00² ≥ c²‖Δφ‖² with c = min(c_L, c_ab).
#include "common/colour/ciede2000_bound.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "common/colour/ciede2000_terms.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

using ciede2000_terms::ChromaG;
using ciede2000_terms::WeightT;
constexpr double kSlSlope = 0.015;  // S_L ≤ 1 + 0.015|L̄′ − 50| (eq. 19)
constexpr double kScSlope = 0.045;  // S_C = 1 + 0.045 C̄′ (eq. 20)
constexpr double kInf = std::numeric_limits<double>::infinity();

// sin(2Δθ) (eqs. 17–18), h̄′ in [0°, 360°).
double SinTwiceDeltaTheta(double h_deg) { return std::sin(DegToRad(2.0 * ciede2000_terms::DeltaThetaDeg(h_deg))); }

// Maxima of T and of sin(2Δθ) over each 1° bin [k°, k + 1°) of h̄′.  T is
// sampled 64 times per bin and raised by its Lipschitz bound
// |dT/dh| ≤ 0.17 + 0.48 + 0.96 + 0.80 = 2.41 per radian times half the sample
// spacing; Δθ is unimodal with its peak at 275°, so its bin maximum is at the
// bin point nearest 275°.
struct HueTables {
  std::array<double, 360> t_max{}, rt_max{};
  double t_global = 0;
  HueTables() {
    constexpr int kSamples = 64;
    const double margin = 2.41 * (kPi / 180.0) * (0.5 / kSamples);
    for (int k = 0; k < 360; ++k) {
      double t = -kInf;
      for (int s = 0; s <= kSamples; ++s) t = std::max(t, WeightT(k + static_cast<double>(s) / kSamples));
      t_max[k] = t + margin;
      t_global = std::max(t_global, t_max[k]);
      const double nearest = std::clamp(275.0, static_cast<double>(k), static_cast<double>(k + 1));
      rt_max[k] = SinTwiceDeltaTheta(nearest);
    }
  }
};
const HueTables& Tables() {
  static const HueTables tables;
  return tables;
}

double SearchLightness(double L) {
  const double u = L - 50.0;
  return 50.0 + std::copysign(std::log1p(kSlSlope * std::abs(u)) / kSlSlope, u);
}
double SearchLightnessInverse(double l) {
  const double v = l - 50.0;
  return 50.0 + std::copysign(std::expm1(kSlSlope * std::abs(v)) / kSlSlope, v);
}
double SearchChroma(double C) { return std::log1p(kScSlope * C) / kScSlope; }
double SearchChromaInverse(double k) { return k <= 0 ? 0.0 : std::expm1(kScSlope * k) / kScSlope; }
// τ(C) = κ(C)/C, decreasing from 1 at C = 0.
double ChromaRatio(double C) { return C > 1e-9 ? SearchChroma(C) / C : 1.0; }

// The hue of (β·cos h, sin h), unwrapped to within 90° of h (the map keeps quadrants).
double PrimedHue(double h, double beta) {
  const double hp = std::atan2(std::sin(h), beta * std::cos(h));
  return h + std::remainder(hp - h, 2.0 * kPi);
}

}  // namespace

Vec3 LabToCiede2000SearchSpace(const Vec3& lab) {
  const double C = std::hypot(lab[1], lab[2]);
  const double scale = ChromaRatio(C);
  return {SearchLightness(lab[0]), scale * lab[1], scale * lab[2]};
}

Ciede2000LowerBound::Weights Ciede2000LowerBound::Local(const Vec3& q, double rho) const {
  const HueTables& tables = Tables();
  const double Lq = q[0], Cq = std::hypot(q[1], q[2]);
  const double lq = SearchLightness(Lq), kq = SearchChroma(Cq);

  // L*: the range of L*_p, S_L,max and c_L.
  double L_lo = std::max(range_.l_min, SearchLightnessInverse(lq - rho));
  double L_hi = std::min(range_.l_max, SearchLightnessInverse(lq + rho));
  if (L_lo > L_hi) L_lo = L_hi = std::clamp(Lq, range_.l_min, range_.l_max);  // empty: any bound holds
  const double sl_max = std::max(ciede2000_terms::WeightSL(0.5 * (Lq + L_lo)), ciede2000_terms::WeightSL(0.5 * (Lq + L_hi)));
  const double xi_lo = std::min(Lq, L_lo), xi_hi = std::max(Lq, L_hi);
  const double u_min =
      (xi_lo <= 50.0 && 50.0 <= xi_hi) ? 0.0 : std::min(std::abs(xi_lo - 50.0), std::abs(xi_hi - 50.0));
  const double c_l = (1.0 + kSlSlope * u_min) / sl_max;

  // C*ab: the range of C*ab,p, the mean C̄′ and S_C,max.
  double C_hi = std::min(range_.c_max, SearchChromaInverse(kq + rho));
  double C_lo = std::min(SearchChromaInverse(kq - rho), C_hi);
  C_hi = std::max(C_hi, C_lo);
  const double cab_lo = 0.5 * (Cq + C_lo), cab_hi = 0.5 * (Cq + C_hi);
  const double cbarp_max = (1.0 + ChromaG(cab_hi)) * cab_hi;
  const double sc_max = ciede2000_terms::WeightSC(cbarp_max);

  // Hue: the arc of h̄′, T_max and sin(2Δθ)_max over it.
  double t_max = tables.t_global, rt_sin_max = std::sin(kPi / 3.0), hue_cos2 = 0;
  if (kq > rho) {
    const double dh = std::asin(rho / kq);
    const double hq = std::atan2(q[2], q[1]);
    const double beta_lo = 1.0 + ChromaG(cab_hi), beta_hi = 1.0 + ChromaG(cab_lo);
    const double A = std::min(PrimedHue(hq - dh, beta_lo), PrimedHue(hq - dh, beta_hi));
    const double B = std::max(PrimedHue(hq + dh, beta_lo), PrimedHue(hq + dh, beta_hi));
    if (B - A < 0.99 * kPi) {
      hue_cos2 = std::cos(0.5 * dh) * std::cos(0.5 * dh);
      t_max = -kInf;
      rt_sin_max = 0;
      const long k_end = static_cast<long>(std::floor(B * (180.0 / kPi)));
      for (long k = static_cast<long>(std::floor(A * (180.0 / kPi))); k <= k_end; ++k) {
        const long bin = ((k % 360) + 360) % 360;
        t_max = std::max(t_max, tables.t_max[bin]);
        rt_sin_max = std::max(rt_sin_max, tables.rt_max[bin]);
      }
    }
  }
  const double sh_max = ciede2000_terms::WeightSH(cbarp_max, std::max(t_max, 0.0));
  const double s1 = std::max(sc_max, sh_max);
  const double rt_abs_max = ciede2000_terms::RotationRC(cbarp_max) * rt_sin_max;

  Weights w;
  w.inv_sl_sq = 1.0 / (sl_max * sl_max);
  w.inv_s1_sq = 1.0 / (s1 * s1);
  w.tangential = std::max(hue_cos2 / (sh_max * sh_max), w.inv_s1_sq);
  w.rt_factor = 1.0 - 0.5 * rt_abs_max;
  // Coefficient ratios of ΔE00² over ‖Δφ‖²: lightness, radial, tangential.
  const double kappa_slope_max = 1.0 / (1.0 + kScSlope * C_lo);
  const double tau_max = ChromaRatio(Cq) * ChromaRatio(C_lo);
  const double c_rad_sq = w.rt_factor * w.inv_s1_sq / (kappa_slope_max * kappa_slope_max);
  const double c_tan_sq = w.rt_factor * w.tangential / tau_max;
  w.c_l = c_l;
  w.c_ab = std::sqrt(std::min(c_rad_sq, c_tan_sq));
  w.factor = std::min(w.c_l, w.c_ab);
  return w;
}

double Ciede2000LowerBound::CertifiedRadius(const Vec3& q, double delta_e00, Weights* weights, int max_steps) const {
  double radius = delta_e00 / Local(q, kInf).factor;
  for (int step = 0; step < max_steps && std::isfinite(radius); ++step) {
    const double next = delta_e00 / Local(q, radius).factor;
    if (!(next < radius)) break;
    const bool converged = next > 0.98 * radius;
    radius = next;
    if (converged) break;
  }
  if (weights) *weights = Local(q, radius);
  return radius;
}

}  // namespace filmcolor
