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
// at an end), and the G inner products from CIEDE2000's quadratic form at
// the answer's colour (common/colour/ciede2000.h LinearisedDeltaE2000;
// Sharma et al. 2005 with the pair's means at that colour) — not by
// polarisation of the exact ΔE00, which near neutral colours (a few codes
// of noise turn the hue by tens of degrees, and ΔE00's mean hue jumps
// where two hues are 180° apart) broke Cauchy–Schwarz and gave no
// orthogonal part at all.  D = D0 + L tan θm (paper
// eq. 1), so σ_D = L sec²θm σ_θ (rad).  NaN where the column has no
// neighbour or the curve does not move with θm.  invert adds the rounding
// of an unrefined answer to the θm grid, spacing²/12.
//
// The predicted in-model residual.  The answer's ΔE00 is a distance from
// the observed colour to the column (a curve in Lab), so the part of the
// noise along the curve does not count: to first order the squared distance
// is the noise's component orthogonal to c′ in the metric G,
//
//   E[r²] = Σ_k ( ⟨u_k, u_k⟩_G − ⟨c′, u_k⟩_G² / ⟨c′, c′⟩_G ),
//
// and an unrefined answer (a node, not the continuous minimum) adds its
// distance along the curve to the node, uniform within half a θm spacing h
// either side: h² ⟨c′, c′⟩_G / 12 (invert passes h; 0 with --refine).  The
// square root is the RMS ΔE00 an in-model pixel of these codes would show;
// invert's outlier mask and model check compare the answer's ΔE00 with it
// (model_check.h).
#pragma once

#include <array>
#include <cstdint>

#include "common/colour/camera_profile.h"
#include "common/core/units.h"

namespace filmcolor {

struct PixelUncertainty {
  double theta_m_sd_deg, thickness_sd_nm;
  double residual_rms_de00;  // the predicted in-model residual (file comment)
};

// `node_lab` the answer's node colour, `tangent_lab_per_deg` dLab/dθm there,
// `codes` the pixel's camera codes, `sigma_dn` the noise SD per channel,
// decoded by `decoder` at exposure gain `gain` relative to `white`;
// `rounding_spacing_deg` the θm spacing h around an unrefined answer's node
// (0: the answer is continuous), used by the residual only; `correction`
// the pixel's flat field and dark frame (invert/flat_field.h): the noise is
// the raw codes' and goes through the pixel's own decode.
PixelUncertainty PixelThetaUncertainty(const Vec3& node_lab, const Vec3& tangent_lab_per_deg,
                                       const std::array<std::uint16_t, 3>& codes,
                                       const std::array<double, 3>& sigma_dn, const CameraDecoder& decoder,
                                       double gain, const Vec3& white, double theta_m_deg, double facet_length_nm,
                                       double rounding_spacing_deg = 0.0,
                                       const LinearCorrection& correction = {});

}  // namespace filmcolor
