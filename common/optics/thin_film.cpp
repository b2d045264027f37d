#include "common/optics/thin_film.h"

#include <cmath>

#include "common/core/units.h"

namespace filmcolor {

Complex NormalComponent(ComplexIndex N, Complex s) {
  const Complex q2 = N * N - s * s;
  Complex q = std::sqrt(q2);  // principal root: Re(q) >= 0
  // A propagating wave in a lossless medium (real N, Re(N² − s²) > 0) keeps
  // Re(q) > 0, the direction of energy flow.  This only differs from the
  // Im(q) ≥ 0 rule when s is complex (an absorbing film at θ1 ≠ 0) in the
  // lossless ambient, where Im(q) ≥ 0 would flip the ambient wave backwards
  // and give R > 1.  Everywhere else (absorbing media, evanescent waves) the
  // decaying branch Im(q) ≥ 0 of docs/model.md §2.4 is taken.
  const bool lossless_propagating = N.imag() == 0 && q2.real() > 0;
  if (!lossless_propagating && (q.imag() < 0 || (q.imag() == 0 && q.real() < 0))) q = -q;
  return q;
}

Complex FresnelRs(ComplexIndex /*Ni*/, Complex qi, ComplexIndex /*Nj*/, Complex qj) {
  // Ni cos θi = qi, Nj cos θj = qj.
  return (qi - qj) / (qi + qj);
}

Complex FresnelRp(ComplexIndex Ni, Complex qi, ComplexIndex Nj, Complex qj) {
  // Nj cos θi − Ni cos θj with cos θ = q/N:  (Nj² qi − Ni² qj) / (Ni Nj), the
  // common factor cancels in the ratio.
  const Complex a = Nj * Nj * qi, b = Ni * Ni * qj;
  return (a - b) / (a + b);
}

FilmAmplitudes AiryFilmAmplitudes(ComplexIndex N0, ComplexIndex N1, ComplexIndex N2, Complex s,
                                  double D_nm, double lambda_nm) {
  // Normal components in each medium from Snell's invariant.
  const Complex q0 = NormalComponent(N0, s), q1 = NormalComponent(N1, s), q2 = NormalComponent(N2, s);
  // Phase thickness β = 2π N1 D cos θ1 / λ and the round-trip factor e^{2iβ}.
  const Complex beta = 2.0 * kPi * q1 * D_nm / lambda_nm;
  const Complex e2ib = std::exp(Complex(0, 2) * beta);
  FilmAmplitudes out;
  const Complex r01s = FresnelRs(N0, q0, N1, q1), r12s = FresnelRs(N1, q1, N2, q2);
  const Complex r01p = FresnelRp(N0, q0, N1, q1), r12p = FresnelRp(N1, q1, N2, q2);
  out.r_s = (r01s + r12s * e2ib) / (1.0 + r01s * r12s * e2ib);
  out.r_p = (r01p + r12p * e2ib) / (1.0 + r01p * r12p * e2ib);
  return out;
}

void AiryPhasorExpansion::Resize(std::size_t n) {
  for (std::vector<double>* v : {&r01_sq, &r12_sq, &cross_re, &cross_im, &loop_sq, &loop_re, &loop_im}) v->resize(n);
}

void AiryPhasorExpansion::Set(std::size_t i, Complex r01, Complex r12) {
  // Terms of |r01 + r12 e|² and |1 + r01 r12 e|² (thin_film.h, docs/model.md §2.4).
  const Complex cross = std::conj(r01) * r12, loop = r01 * r12;
  r01_sq[i] = std::norm(r01);
  r12_sq[i] = std::norm(r12);
  cross_re[i] = cross.real();
  cross_im[i] = cross.imag();
  loop_sq[i] = std::norm(loop);
  loop_re[i] = loop.real();
  loop_im[i] = loop.imag();
}

void AiryPhasorExpansion::SetDark(std::size_t i) {
  r01_sq[i] = r12_sq[i] = cross_re[i] = cross_im[i] = loop_sq[i] = loop_re[i] = loop_im[i] = 0.0;
}

AiryPhasorTerms AiryPhasorExpansion::Terms() const {
  return {r01_sq.data(), r12_sq.data(), cross_re.data(), cross_im.data(),
          loop_sq.data(), loop_re.data(), loop_im.data()};
}

namespace {
using Mat2 = Complex[2][2];

struct Pol {
  Complex r, t;
  double R, T;
};

// One polarisation: admittance η(N, q).
template <typename Admittance>
Pol SolveStack(ComplexIndex N0, const std::vector<Layer>& layers, ComplexIndex Ns, Complex s, double lambda_nm,
               Admittance eta) {
  // Product of the layers' characteristic matrices, top to bottom (Macleod eq. 2.100).
  Complex M[2][2] = {{1, 0}, {0, 1}};
  for (const Layer& layer : layers) {
    const Complex q = NormalComponent(layer.N, s);
    const Complex delta = 2.0 * kPi * q * layer.thickness_nm / lambda_nm;
    const Complex e = eta(layer.N, q);
    const Complex c = std::cos(delta), sn = std::sin(delta);
    const Complex L[2][2] = {{c, Complex(0, -1) * sn / e}, {Complex(0, -1) * e * sn, c}};
    Complex P[2][2];
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) P[i][j] = M[i][0] * L[0][j] + M[i][1] * L[1][j];
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) M[i][j] = P[i][j];
  }
  // [B, C] = M · [1, η_s]  (normalised tangential E and H at the top).
  const Complex eta0 = eta(N0, NormalComponent(N0, s));
  const Complex etas = eta(Ns, NormalComponent(Ns, s));
  const Complex B = M[0][0] + M[0][1] * etas, C = M[1][0] + M[1][1] * etas;
  Pol p;
  p.r = (eta0 * B - C) / (eta0 * B + C);
  p.t = 2.0 * eta0 / (eta0 * B + C);
  p.R = std::norm(p.r);
  // Macleod eq. 2.117: T = 4 η0 Re(ηs) / |η0 B + C|² for a lossless ambient.
  p.T = 4.0 * eta0.real() * etas.real() / std::norm(eta0 * B + C);
  return p;
}
}  // namespace

StackResponse TransferMatrixResponse(ComplexIndex N0, const std::vector<Layer>& layers, ComplexIndex Ns,
                                     Complex s, double lambda_nm) {
  const Pol ps = SolveStack(N0, layers, Ns, s, lambda_nm, [](ComplexIndex, Complex q) { return q; });
  const Pol pp =
      SolveStack(N0, layers, Ns, s, lambda_nm, [](ComplexIndex N, Complex q) { return N * N / q; });
  StackResponse out;
  out.r_s = ps.r;
  out.t_s = ps.t;
  out.R_s = ps.R;
  out.T_s = ps.T;
  // The admittance formalism reflects tangential E; for p that is the
  // negative of the Fresnel r_p of docs/model.md §2.4 (cf. FresnelRp).
  out.r_p = -pp.r;
  out.t_p = pp.t;
  out.R_p = pp.R;
  out.T_p = pp.T;
  return out;
}

}  // namespace filmcolor
