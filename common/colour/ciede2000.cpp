#include "common/colour/ciede2000.h"

#include <array>
#include <cmath>

#include "common/colour/ciede2000_terms.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {
namespace terms = ciede2000_terms;

// h' in degrees, 0 ≤ h' < 360; 0 for a′ = b = 0 (Sharma eq. 4).
double HueAngleDeg(double b, double ap) {
  if (b == 0 && ap == 0) return 0.0;
  double h = RadToDeg(std::atan2(b, ap));
  if (h < 0) h += 360.0;
  return h;
}

// Sharma eqs. 2–6: the chroma correction G from the mean C*ab, then a′ and
// C′ of both colours (x^7 by multiplication, hypot → sqrt).
std::array<double, 4> PrimedChroma(double a1, double b1, double a2, double b2) {
  const double Cab = 0.5 * (std::sqrt(a1 * a1 + b1 * b1) + std::sqrt(a2 * a2 + b2 * b2));
  const double G = terms::ChromaG(Cab);
  const double a1p = (1.0 + G) * a1, a2p = (1.0 + G) * a2;
  return {a1p, a2p, std::sqrt(a1p * a1p + b1 * b1), std::sqrt(a2p * a2p + b2 * b2)};
}

// Sharma eqs. 15–21 at the means L̄′, C̄′ and the mean hue h̄′ (degrees,
// with its cosine and sine): S_L, S_C, S_H and R_T.  T from cos h̄′ and
// sin h̄′ by multiple-angle identities; Δθ = 30 exp(−u²) (eq. 18) is below
// 7e-15° for u² > 36 (h̄′ < 125°), where RT (< 3e-16) is left at 0.
struct Weights {
  double SL, SC, SH, RT;
};
Weights WeightsAt(double Lbarp, double Cbarp, double hbarp_deg, double c1, double s1) {
  // T = 1 − 0.17 cos(h − 30°) + 0.24 cos 2h + 0.32 cos(3h + 6°) − 0.20 cos(4h − 63°).
  const double c2 = 2 * c1 * c1 - 1, s2 = 2 * s1 * c1;
  const double c3 = c2 * c1 - s2 * s1, s3 = s2 * c1 + c2 * s1;
  const double c4 = 2 * c2 * c2 - 1, s4 = 2 * s2 * c2;
  static const double cos30 = std::cos(DegToRad(30.0)), sin30 = std::sin(DegToRad(30.0));
  static const double cos6 = std::cos(DegToRad(6.0)), sin6 = std::sin(DegToRad(6.0));
  static const double cos63 = std::cos(DegToRad(63.0)), sin63 = std::sin(DegToRad(63.0));
  const double T = 1.0 - 0.17 * (c1 * cos30 + s1 * sin30) + 0.24 * c2 + 0.32 * (c3 * cos6 - s3 * sin6) -
                   0.20 * (c4 * cos63 + s4 * sin63);
  const double u = (hbarp_deg - 275.0) / 25.0;
  const double RT =
      u * u < 36.0 ? -std::sin(DegToRad(2.0 * terms::DeltaThetaDeg(hbarp_deg))) * terms::RotationRC(Cbarp) : 0.0;
  return {terms::WeightSL(Lbarp), terms::WeightSC(Cbarp), terms::WeightSH(Cbarp, T), RT};
}

// Eq. 22 from the differences ΔL′, ΔC′, ΔH′ and the weights at the means.
double DeltaE2000FromTerms(double dLp, double dCp, double dHp, double Lbarp, double Cbarp, double hbarp_deg,
                           double c1, double s1) {
  const Weights w = WeightsAt(Lbarp, Cbarp, hbarp_deg, c1, s1);
  const double tL = dLp / w.SL, tC = dCp / w.SC, tH = dHp / w.SH;
  return std::sqrt(tL * tL + tC * tC + tH * tH + w.RT * tC * tH);
}
}  // namespace

DeltaE2000Terms DeltaE2000Detailed(const Vec3& lab1, const Vec3& lab2) {
  DeltaE2000Terms t{};
  const double L1 = lab1[0], a1 = lab1[1], b1 = lab1[2];
  const double L2 = lab2[0], a2 = lab2[1], b2 = lab2[2];
  // Sharma eqs. 2–3: chroma correction G.
  const double Cab = 0.5 * (std::hypot(a1, b1) + std::hypot(a2, b2));
  t.G = terms::ChromaG(Cab);
  // Eqs. 4–7: a′, C′, h′.
  t.a1p = (1.0 + t.G) * a1;
  t.a2p = (1.0 + t.G) * a2;
  t.C1p = std::hypot(t.a1p, b1);
  t.C2p = std::hypot(t.a2p, b2);
  t.h1p_deg = HueAngleDeg(b1, t.a1p);
  t.h2p_deg = HueAngleDeg(b2, t.a2p);
  // Eqs. 8–10: ΔL′, ΔC′, Δh′, ΔH′.
  const double dLp = L2 - L1;
  const double dCp = t.C2p - t.C1p;
  const double CpProduct = t.C1p * t.C2p;
  // The hue branches below compare |h′2 − h′1| with 180°.  In Sharma's pair
  // 14 the two hues are exactly opposite (a′ and b negated), so |Δh| = 180 in
  // exact arithmetic, but atan2 rounding lands it a few ulps either side.
  // Above 180 the mean hue h̄′ jumps by 180° (eq. 14), which changes T and
  // ΔE00 (4.8045 → 4.7461-like values).  We therefore snap |Δh| to exactly
  // 180 when it is within 1e-9° of it and then apply Sharma's rule literally:
  // |Δh| ≤ 180 takes Δh′ = Δh (eq. 10) and h̄′ = (h′1 + h′2)/2 (eq. 14), which
  // is what the published pair-14 values (h̄′ = 180.0345) use.  1e-9° is far
  // below any hue difference that a 4-decimal Lab input can produce.
  double dh = t.h2p_deg - t.h1p_deg;
  double abs_dh = std::abs(dh);
  if (std::abs(abs_dh - 180.0) < 1e-9) abs_dh = 180.0;
  double dhp = 0;
  if (CpProduct != 0) {
    if (abs_dh <= 180.0)
      dhp = dh;
    else if (dh > 180.0)
      dhp = dh - 360.0;
    else
      dhp = dh + 360.0;
  }
  const double dHp = 2.0 * std::sqrt(CpProduct) * std::sin(DegToRad(dhp) / 2.0);
  // Eqs. 11–14: means.
  const double Lbarp = 0.5 * (L1 + L2);
  const double Cbarp = 0.5 * (t.C1p + t.C2p);
  const double hsum = t.h1p_deg + t.h2p_deg;
  if (CpProduct == 0)
    t.hbarp_deg = hsum;
  else if (abs_dh <= 180.0)
    t.hbarp_deg = 0.5 * hsum;
  else if (hsum < 360.0)
    t.hbarp_deg = 0.5 * (hsum + 360.0);
  else
    t.hbarp_deg = 0.5 * (hsum - 360.0);
  // Eqs. 15–21: weighting functions and rotation.
  t.T = terms::WeightT(t.hbarp_deg);
  t.SL = terms::WeightSL(Lbarp);
  t.SC = terms::WeightSC(Cbarp);
  t.SH = terms::WeightSH(Cbarp, t.T);
  t.RT = -std::sin(DegToRad(2.0 * terms::DeltaThetaDeg(t.hbarp_deg))) * terms::RotationRC(Cbarp);
  // Eq. 22.
  const double tL = dLp / t.SL, tC = dCp / t.SC, tH = dHp / t.SH;
  t.dE00 = std::sqrt(tL * tL + tC * tC + tH * tH + t.RT * tC * tH);
  return t;
}

// The same formula as DeltaE2000Detailed, arranged for speed: x^7 by
// multiplication, hypot → sqrt, the hue angles by atan2 — DeltaE2000's path
// for achromatic and nearly opposite pairs.
static double DeltaE2000ByHueAngles(const Vec3& lab1, const Vec3& lab2) {
  const double L1 = lab1[0], a1 = lab1[1], b1 = lab1[2];
  const double L2 = lab2[0], a2 = lab2[1], b2 = lab2[2];
  const auto [a1p, a2p, C1p, C2p] = PrimedChroma(a1, b1, a2, b2);
  const double h1p = HueAngleDeg(b1, a1p), h2p = HueAngleDeg(b2, a2p);
  const double dLp = L2 - L1, dCp = C2p - C1p, CpProduct = C1p * C2p;
  const double dh = h2p - h1p;
  double abs_dh = std::abs(dh);
  if (std::abs(abs_dh - 180.0) < 1e-9) abs_dh = 180.0;  // see DeltaE2000Detailed
  double dhp = 0;
  if (CpProduct != 0) dhp = abs_dh <= 180.0 ? dh : (dh > 180.0 ? dh - 360.0 : dh + 360.0);
  const double dHp = 2.0 * std::sqrt(CpProduct) * std::sin(DegToRad(dhp) * 0.5);
  const double Lbarp = 0.5 * (L1 + L2), Cbarp = 0.5 * (C1p + C2p), hsum = h1p + h2p;
  double hbarp;
  if (CpProduct == 0)
    hbarp = hsum;
  else if (abs_dh <= 180.0)
    hbarp = 0.5 * hsum;
  else
    hbarp = hsum < 360.0 ? 0.5 * (hsum + 360.0) : 0.5 * (hsum - 360.0);
  const double hb = DegToRad(hbarp);
  return DeltaE2000FromTerms(dLp, dCp, dHp, Lbarp, Cbarp, hbarp, std::cos(hb), std::sin(hb));
}


// DeltaE2000 without the two hue angles where they are not needed: for
// C′1 C′2 ≠ 0 and hues not nearly opposite, with unit hue vectors
// u_i = (a′_i, b_i)/C′_i,
//   sin(Δh′/2)·2 = |u1 − u2| (the chord), signed by u1 × u2 (eq. 10's
//   Δh′ ∈ (−180°, 180°] is the signed shorter arc), so
//   ΔH′ = sign(u1 × u2) · sqrt(C′1 C′2) · |u1 − u2|        (eq. 10)
//   h̄′ is the direction of u1 + u2 (eq. 14 is the circular mean), so cos h̄′,
//   sin h̄′ come without a sincos and h̄′ itself (for Δθ, eq. 18) from one
//   atan2.
// Achromatic and nearly opposite pairs (|u1 + u2| < 1e-3, within 0.06° of
// 180°, where eq. 14's branch decides) take DeltaE2000ByHueAngles.  Equal
// to DeltaE2000Detailed to 1e-12 (test_ciede2000).
double DeltaE2000(const Vec3& lab1, const Vec3& lab2) {
  const double L1 = lab1[0], a1 = lab1[1], b1 = lab1[2];
  const double L2 = lab2[0], a2 = lab2[1], b2 = lab2[2];
  const auto [a1p, a2p, C1p, C2p] = PrimedChroma(a1, b1, a2, b2);
  if (!(C1p > 0 && C2p > 0)) return DeltaE2000ByHueAngles(lab1, lab2);  // also NaN
  const double u1x = a1p / C1p, u1y = b1 / C1p, u2x = a2p / C2p, u2y = b2 / C2p;
  const double sx = u1x + u2x, sy = u1y + u2y;
  const double s_norm = std::sqrt(sx * sx + sy * sy);
  if (s_norm < 1e-3) return DeltaE2000ByHueAngles(lab1, lab2);
  const double dx = u1x - u2x, dy = u1y - u2y;
  const double cross = u1x * u2y - u1y * u2x;
  const double dHp = (cross < 0 ? -1.0 : 1.0) * std::sqrt(C1p * C2p) * std::sqrt(dx * dx + dy * dy);
  const double dLp = L2 - L1, dCp = C2p - C1p;
  const double Lbarp = 0.5 * (L1 + L2), Cbarp = 0.5 * (C1p + C2p);
  const double c1 = sx / s_norm, s1 = sy / s_norm;  // cos h̄′, sin h̄′
  double hbarp = RadToDeg(std::atan2(s1, c1));
  if (hbarp < 0) hbarp += 360.0;
  return DeltaE2000FromTerms(dLp, dCp, dHp, Lbarp, Cbarp, hbarp, c1, s1);
}

Ciede2000Quadratic LinearisedDeltaE2000(const Vec3& lab) {
  const double L = lab[0], a = lab[1], b = lab[2];
  // Eqs. 2–3 with both colours at lab: C̄*ab = C*ab, a′ = (1 + G) a.
  const double Cab = std::sqrt(a * a + b * b);
  const double u = 1.0 + terms::ChromaG(Cab);  // 1 + G
  const double ap = u * a, Cp = std::sqrt(ap * ap + b * b);
  const double c = Cp > 0 ? ap / Cp : 1.0, s = Cp > 0 ? b / Cp : 0.0;  // cos h′, sin h′
  const Weights w = WeightsAt(L, Cp, HueAngleDeg(b, ap), c, s);
  // dC′ = (a′ da′ + b db)/C′ and dH′ = C′ dh′ = (a′ db − b da′)/C′ to first
  // order, da′ = (1 + G) da (G held: its change is second order at the
  // pair's own mean): X = dC′/S_C = x1 da + x2 db, Y = dH′/S_H = y1 da + y2 db,
  // ΔE00² = (dL/S_L)² + X² + Y² + R_T X Y.
  const double x1 = c * u / w.SC, x2 = s / w.SC, y1 = -s * u / w.SH, y2 = c / w.SH;
  return {1.0 / (w.SL * w.SL), x1 * x1 + y1 * y1 + w.RT * x1 * y1,
          2.0 * (x1 * x2 + y1 * y2) + w.RT * (x1 * y2 + x2 * y1), x2 * x2 + y2 * y2 + w.RT * x2 * y2};
}

}  // namespace filmcolor
