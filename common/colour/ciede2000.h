// CIEDE2000 colour difference (CIE 142-2001; Sharma, Wu & Dalal, Color Res.
// Appl. 30, 21–30 (2005), eqs. 1–22), parametric factors kL = kC = kH = 1.
#pragma once

#include "common/colour/colour.h"

namespace filmcolor {

// Intermediate terms, for tests against Sharma's Table 1.
struct DeltaE2000Terms {
  double a1p, C1p, h1p_deg, a2p, C2p, h2p_deg, hbarp_deg, G, T, SL, SC, SH, RT, dE00;
};

// ΔE00 between two CIELAB colours (L* 0–100).  Sharma pair 1:
// (50, 2.6772, −79.7751) vs (50, 0, −82.7485) → 2.0425.
double DeltaE2000(const Vec3& lab1, const Vec3& lab2);
DeltaE2000Terms DeltaE2000Detailed(const Vec3& lab1, const Vec3& lab2);

// CIEDE2000 linearised at one colour: for a small difference d = (dL, da,
// db) from `lab`,
//   ΔE00(lab, lab + d)² ≈ wL dL² + qaa da² + qab da db + qbb db²,
// Sharma eqs. 2–22 with the pair's means taken at `lab` (a quadratic form;
// the joint fit's screen of a θm column, invert/joint_fit.h).
struct Ciede2000Quadratic {
  double wL, qaa, qab, qbb;
};
Ciede2000Quadratic LinearisedDeltaE2000(const Vec3& lab);

}  // namespace filmcolor
