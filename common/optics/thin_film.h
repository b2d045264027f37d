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
#include <cstddef>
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

// The Airy reflectance of one polarisation expanded in the round-trip phasor
// e = e^{2iβ} (docs/model.md §2.4 "The fast path"; Born & Wolf §1.6.4 eq. 58
// with |z|² = z z̄ multiplied out):
//   |r|² = |r01 + r12 e|² / |1 + r01 r12 e|²
//        = (|r01|² + |r12|² |e|² + 2 Re(r̄01 r12 e)) / (1 + |r01 r12|² |e|² + 2 Re(r01 r12 e)).
// Only e depends on D, so a θm column stores these seven real numbers per
// wavelength (structure of arrays, one vector per term, for SIMD loops over
// λ) and |r|² costs multiplications and one division, no complex division.
// Approximation: none (rounding only; the expanded numerator loses relative,
// not absolute, accuracy where |r|² ≈ 0).
struct AiryPhasorTerms;
struct AiryPhasorExpansion {
  std::vector<double> r01_sq, r12_sq;      // |r01|², |r12|²
  std::vector<double> cross_re, cross_im;  // r̄01 r12
  std::vector<double> loop_sq;             // |r01 r12|²
  std::vector<double> loop_re, loop_im;    // r01 r12 (the round trip of the denominator)

  void Resize(std::size_t n);
  // Entry i from the interface coefficients r01 (ambient → film) and r12 (film → substrate).
  void Set(std::size_t i, Complex r01, Complex r12);
  // Entry i reflecting nothing (numerator 0, denominator 1): trapped light.
  void SetDark(std::size_t i);
  AiryPhasorTerms Terms() const;
};

// Raw pointers into an AiryPhasorExpansion for loops over λ under
// `#pragma omp simd`; valid while the expansion is unchanged.
struct AiryPhasorTerms {
  const double *r01_sq, *r12_sq, *cross_re, *cross_im, *loop_sq, *loop_re, *loop_im;
  // |r01 + r12 e|² and |1 + r01 r12 e|² for e = e_re + i e_im, |e|² = e_sq.
  double Numerator(std::size_t i, double e_re, double e_im, double e_sq) const {
    return r01_sq[i] + r12_sq[i] * e_sq + 2.0 * (cross_re[i] * e_re - cross_im[i] * e_im);
  }
  double Denominator(std::size_t i, double e_re, double e_im, double e_sq) const {
    return 1.0 + loop_sq[i] * e_sq + 2.0 * (loop_re[i] * e_re - loop_im[i] * e_im);
  }
};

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
