// Thin-film optics: complex Fresnel coefficients, the Airy single-film
// reflectance and a general transfer-matrix routine that cross-checks it.
//
// Convention (material.h): N = n + i k, k ≥ 0, phase exp(i(k·r − ωt)).  Every
// angle enters through Snell's invariant s = Nj sin θj (complex in absorbing
// media); the normal component in medium j is qj = Nj cos θj = sqrt(Nj² − s²)
// on the branch Im(qj) ≥ 0 (Re(qj) ≥ 0 when Im(qj) = 0), so that waves decay
// into absorbing or evanescent media (docs/model.md §2.4) — except for a
// propagating wave in a lossless medium, which keeps Re(qj) > 0 (see
// NormalComponent; the two rules agree whenever s is real).
#pragma once

#include <complex>
#include <vector>

#include "common/optics/material.h"

namespace filmcolor {

using Complex = std::complex<double>;

// qj = Nj cos θj for invariant s on the decaying branch.
Complex NormalComponent(ComplexIndex N, Complex s);

// Fresnel amplitude coefficients at the interface i → j (Born & Wolf §1.5.2,
// with the p sign convention of docs/model.md §2.4):
//   r_s = (Ni cos θi − Nj cos θj) / (Ni cos θi + Nj cos θj)
//   r_p = (Nj cos θi − Ni cos θj) / (Nj cos θi + Ni cos θj)
// Arguments are the indices and the normal components qi = Ni cos θi.
Complex FresnelRs(ComplexIndex Ni, Complex qi, ComplexIndex Nj, Complex qj);
Complex FresnelRp(ComplexIndex Ni, Complex qi, ComplexIndex Nj, Complex qj);

struct FilmAmplitudes {
  Complex r_s, r_p;
  double R_s() const { return std::norm(r_s); }
  double R_p() const { return std::norm(r_p); }
  // Unpolarised reflectance (|r_s|² + |r_p|²)/2 (docs/model.md §2.4).
  double R() const { return 0.5 * (R_s() + R_p()); }
};

// Airy single-film reflection, ambient N0 | film N1 of thickness D | substrate
// N2 (Born & Wolf §1.6.4 eq. 58; Heavens 1955 §4.4):
//   β = 2π N1 D cos θ1 / λ,   r = (r01 + r12 e^{2iβ}) / (1 + r01 r12 e^{2iβ}).
// `s` is Snell's invariant; D and λ in nm, D ≥ 0.
FilmAmplitudes AiryFilmAmplitudes(ComplexIndex N0, ComplexIndex N1, ComplexIndex N2, Complex s,
                                  double D_nm, double lambda_nm);

// One layer of a stack for the transfer-matrix routine.
struct Layer {
  ComplexIndex N;
  double thickness_nm;
};

struct StackResponse {
  Complex r_s, r_p;  // docs/model.md sign convention (same as AiryFilmAmplitudes)
  Complex t_s, t_p;  // transmitted tangential-field amplitudes
  double R_s, R_p;   // |r|²
  double T_s, T_p;   // transmittance into the substrate (lossless ambient)
};

// Characteristic-matrix (transfer-matrix) evaluation of ambient N0 | layers |
// substrate Ns (Macleod, Thin-Film Optical Filters, 4th ed., §2.2, eqs. 2.100
// and 2.117, complex-conjugated for the exp(i(kz − ωt)) convention: each
// layer maps the tangential fields at its bottom to its top by
//   M = [[cos δ, −i sin δ/η], [−i η sin δ, cos δ]],  δ = 2π q d / λ,
// with tilted admittances η_s = q and η_p = N²/q; [B, C] = Π M · [1, η_sub]).  Used to cross-check the
// Airy formula; works for any number of layers.  N0 must be real for T.
StackResponse TransferMatrixResponse(ComplexIndex N0, const std::vector<Layer>& layers, ComplexIndex Ns,
                                     Complex s, double lambda_nm);

}  // namespace filmcolor
