// The per-pixel uncertainty of θm and D that the frame's camera noise
// gives an answer, with the globals held (noise_model.h gives the noise).
//
// Along the θm column the answer minimises ΔE00(y, c(θ)), ΔE00² ≈ δᵀ G δ
// for small δ (G the CIEDE2000 metric at the answer's colour).  For an
// observed colour y = c(θ) + ε, to first order θ̂ − θ = ⟨c′, ε⟩_G / ⟨c′, c′⟩_G
// (Gauss–Newton), so with the codes' noise independent per channel,
//
//   Var θ̂ = Σ_k ⟨c′, u_k⟩_G² / ⟨c′, c′⟩_G²,
//
// u_k the Lab change of one noise SD on channel k (the camera decode's
// central difference at the pixel's codes, fractional codes interpolated),
// c′ = dLab/dθm from the column's neighbouring nodes (central, or one-sided
// at an end), and the G inner products by polarisation of the exact ΔE00:
// ⟨a, b⟩_G = (ΔE00(L, L + a + b)² − ΔE00(L, L + a − b)²)/4 (Sharma et al.
// 2005; no linearisation of the formula itself).  D = D0 + L tan θm (paper
// eq. 1), so σ_D = L sec²θm σ_θ (rad).  NaN where the column has no
// neighbour or the curve does not move with θm.  invert adds the rounding
// of an unrefined answer to the θm grid, spacing²/12.
#pragma once

#include <array>
#include <cstdint>

#include "common/colour/camera_profile.h"
#include "common/core/units.h"

namespace filmcolor {

struct PixelUncertainty {
  double theta_m_sd_deg, thickness_sd_nm;
};

// `node_lab` the answer's node colour, `tangent_lab_per_deg` dLab/dθm there,
// `codes` the pixel's camera codes, `sigma_dn` the noise SD per channel,
// decoded by `decoder` at exposure gain `gain` relative to `white`.
PixelUncertainty PixelThetaUncertainty(const Vec3& node_lab, const Vec3& tangent_lab_per_deg,
                                       const std::array<std::uint16_t, 3>& codes,
                                       const std::array<double, 3>& sigma_dn, const CameraDecoder& decoder,
                                       double gain, const Vec3& white, double theta_m_deg, double facet_length_nm);

}  // namespace filmcolor
