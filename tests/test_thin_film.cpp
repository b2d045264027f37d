// Tests for common/thin_film: the Airy single-film formula and the
// transfer-matrix routine checked against analytic limits (the project's rule for tests,
// item 2) and against each other:
//   * Airy == transfer matrix (complex r_s, r_p) for one layer, over angle,
//     thickness and wavelength, on a dispersive absorbing (Drude) substrate,
//     with a lossless and a weakly absorbing film;
//   * D = 0 gives the bare interface; N1 = N0 makes the film vanish (R and the
//     phase e^{2iβ} of r); a half-wave layer is absent; a quarter-wave layer
//     gives ((n0 ns − n1²)/(n0 ns + n1²))²; s = p at normal incidence;
//   * lossless stacks conserve energy (R + T = 1), total internal reflection;
//   * a two-layer stack equals the Airy formula applied recursively;
//   * the phasor expansion of |r|² (the fast path) equals |r|² of the Airy
//     amplitudes;
//   * NormalComponent's branch rule; NaN in, NaN out.
// The substrate of the dispersive tests is a Drude metal written here, so
// these tests do not depend on material.cpp.
#include "common/optics/thin_film.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "common/core/units.h"

namespace filmcolor {
namespace {

// Tolerances, one per comparison kind.
// Two exact rearrangements of the same algebra (Airy vs transfer matrix,
// recursive Airy vs matrix product): only rounding differs.  docs/model.md §2.4
// asks for 1e-12.
constexpr double kFormulaAgreementAbs = 1e-12;
// An analytic closed form (bare Fresnel, quarter-wave, half-wave, R + T = 1)
// versus the routine: rounding of a few dozen flops, |values| ≤ 1.
constexpr double kAnalyticAbs = 1e-12;
// NormalComponent: q² must reproduce N² − s² (one sqrt and one square).
constexpr double kSquareRel = 1e-13;

const std::vector<double> kThicknessesNm = {0, 1, 37, 118, 500, 3000};
const std::vector<double> kFilmAnglesDeg = {0, 7.5, 15, 30, 45, 60};

std::vector<double> VisibleWavelengthsNm() {
  std::vector<double> l;
  for (double x = 380; x <= 780; x += 25) l.push_back(x);
  return l;
}

// A Drude metal, ε(ω) = 1 − ωp² / (ω (ω + iγ)), ħω = 1239.84 eV·nm / λ;
// Im ε > 0 (absorbing in the exp(i(kz − ωt)) convention), N = √ε on the
// principal branch (Re N ≥ 0, Im N > 0).  ħωp = 7 eV, ħγ = 0.5 eV give a
// Ti-like N ≈ 0.4 + 3.3i at 620 nm that varies strongly with λ.
ComplexIndex DrudeMetal(double lambda_nm) {
  const double w = 1239.84193 / lambda_nm;
  const double wp = 7.0, gamma = 0.5;
  const Complex eps = 1.0 - wp * wp / (w * (w + Complex(0, gamma)));
  return std::sqrt(eps);
}

std::string Str(Complex z) {
  std::ostringstream os;
  os.precision(17);
  os << "(" << z.real() << (z.imag() < 0 ? " - " : " + ") << std::abs(z.imag()) << "i)";
  return os.str();
}

// Bare-interface reflectance from the angles, written with cosines as in
// docs/model.md §2.4 and independent of NormalComponent: real indices, real angle
// θi in medium i, θj by Snell (must propagate).
struct BareFresnel {
  double r_s, r_p;
};
BareFresnel BareFromAngles(double ni, double nj, double theta_i) {
  const double sin_j = ni * std::sin(theta_i) / nj;
  const double ci = std::cos(theta_i), cj = std::sqrt(1 - sin_j * sin_j);
  return {(ni * ci - nj * cj) / (ni * ci + nj * cj), (nj * ci - ni * cj) / (nj * ci + ni * cj)};
}

// ---------------------------------------------------------------------------
// NormalComponent
// ---------------------------------------------------------------------------

TEST(NormalComponent, AbsorbingMediaDecay) {
  // Catches: the principal square root left unflipped (Im q < 0 when
  // Im(N² − s²) < 0, i.e. a wave growing into the medium).
  const std::vector<ComplexIndex> media = {{2.3, 0.03}, {0.44, 3.3}, {1.0, 1e-6}, DrudeMetal(400)};
  const std::vector<Complex> invariants = {
      {0, 0}, {0.5, 0}, {0.99, 0}, {1.5, 0}, {3.0, 0}, Complex(2.3, 0.03) * std::sin(0.9),
      Complex(2.3, 0.03) * std::sin(0.2), {0.5, -0.2}, {2.0, 0.5}};
  for (const ComplexIndex& N : media)
    for (const Complex& s : invariants) {
      const Complex q = NormalComponent(N, s);
      EXPECT_GE(q.imag(), 0.0) << "N = " << Str(N) << ", s = " << Str(s) << ", q = " << Str(q);
      const Complex want = N * N - s * s;
      EXPECT_NEAR(std::abs(q * q - want), 0.0, kSquareRel * std::abs(want))
          << "q² ≠ N² − s²: N = " << Str(N) << ", s = " << Str(s) << ", q = " << Str(q);
    }
}

TEST(NormalComponent, EvanescentInLosslessMediumDecays) {
  // s > N real: q = +i sqrt(s² − N²) (decaying), not −i.
  for (double N : {1.0, 1.5, 2.5})
    for (double s : {N + 1e-6, N * 1.2, N * 3}) {
      const Complex q = NormalComponent(N, s);
      const double want = std::sqrt(s * s - N * N);
      EXPECT_NEAR(q.real(), 0.0, kAnalyticAbs) << "N = " << N << ", s = " << s << ", q = " << Str(q);
      EXPECT_NEAR(q.imag(), want, kAnalyticAbs * (1 + want)) << "N = " << N << ", s = " << s;
    }
  // A negative zero in the index's imaginary part must not flip the branch.
  const Complex q = NormalComponent(ComplexIndex(1.0, -0.0), Complex(1.5, 0.0));
  EXPECT_GT(q.imag(), 0.0) << Str(q);
}

TEST(NormalComponent, PropagatingInLosslessMediumRunsForward) {
  // Real s < N: q = +sqrt(N² − s²) = N cos θ, positive.
  for (double N : {1.0, 1.5, 2.5})
    for (double theta_deg : {0.0, 10.0, 45.0, 80.0}) {
      const double theta = DegToRad(theta_deg);
      const Complex q = NormalComponent(N, N * std::sin(theta));
      EXPECT_NEAR(q.real(), N * std::cos(theta), kAnalyticAbs) << "N = " << N << ", θ = " << theta_deg << "°";
      EXPECT_EQ(q.imag(), 0.0) << Str(q);
    }
  // Complex s (an absorbing film at θ1 ≠ 0) in a lossless ambient: the
  // propagating wave keeps Re q > 0 (thin_film.h).
  for (const Complex& s : {Complex(0.5, 0.01), Complex(0.5, -0.01), Complex(0.9, 0.05)}) {
    const Complex q = NormalComponent(1.0, s);
    EXPECT_GT(q.real(), 0.0) << "s = " << Str(s) << ", q = " << Str(q);
    EXPECT_NEAR(std::abs(q * q - (1.0 - s * s)), 0.0, kSquareRel) << Str(q);
  }
}

TEST(NormalComponent, NanInNanOut) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Complex q1 = NormalComponent(ComplexIndex(nan, 0), 0.5);
  const Complex q2 = NormalComponent(2.0, Complex(nan, 0));
  EXPECT_TRUE(std::isnan(q1.real()) || std::isnan(q1.imag())) << Str(q1);
  EXPECT_TRUE(std::isnan(q2.real()) || std::isnan(q2.imag())) << Str(q2);
}

// ---------------------------------------------------------------------------
// Fresnel coefficients
// ---------------------------------------------------------------------------

TEST(Fresnel, MatchesCosineFormulasOfModel) {
  // docs/model.md §2.4 written with cos θ (BareFromAngles) vs the q-based routines.
  // Catches: r_p with the opposite sign convention, Ni/Nj swapped in r_p.
  for (double ni : {1.0, 1.5})
    for (double nj : {1.33, 1.5, 2.3})
      for (double deg : {0.0, 20.0, 40.0}) {
        const double th = DegToRad(deg);
        const Complex s = ni * std::sin(th);
        const Complex qi = NormalComponent(ni, s), qj = NormalComponent(nj, s);
        const BareFresnel want = BareFromAngles(ni, nj, th);
        if (ni * std::sin(th) >= nj) continue;
        EXPECT_NEAR(std::abs(FresnelRs(ni, qi, nj, qj) - want.r_s), 0.0, kAnalyticAbs)
            << ni << "→" << nj << " at " << deg << "°: " << Str(FresnelRs(ni, qi, nj, qj)) << " vs " << want.r_s;
        EXPECT_NEAR(std::abs(FresnelRp(ni, qi, nj, qj) - want.r_p), 0.0, kAnalyticAbs)
            << ni << "→" << nj << " at " << deg << "°: " << Str(FresnelRp(ni, qi, nj, qj)) << " vs " << want.r_p;
      }
}

TEST(Fresnel, BrewsterAngleZeroesRp) {
  // tan θB = n2/n1: r_p = 0 (the p formula with the admittance N²/q right).
  const double n1 = 1.0, n2 = 1.52;
  const double thB = std::atan(n2 / n1);
  const Complex s = n1 * std::sin(thB);
  const Complex rp = FresnelRp(n1, NormalComponent(n1, s), n2, NormalComponent(n2, s));
  const Complex rs = FresnelRs(n1, NormalComponent(n1, s), n2, NormalComponent(n2, s));
  EXPECT_NEAR(std::abs(rp), 0.0, kAnalyticAbs) << Str(rp);
  EXPECT_GT(std::abs(rs), 0.1) << Str(rs);
}

// ---------------------------------------------------------------------------
// Airy vs transfer matrix
// ---------------------------------------------------------------------------

// Absolute 1e-12 for |r| ≤ 1.  LOOSER only where |r| > 1: with an absorbing
// film and s > N0 (film angles above asin(1/2.3) = 25.8°) the ambient wave is
// evanescent, the "reflection coefficient" of that non-physical incident wave
// is unbounded (|r|² up to 695 on this grid) and both routines keep ~16
// significant digits, so the bound is 1e-12 · max(1, |r|).
void ExpectAiryEqualsTmm(ComplexIndex N0, ComplexIndex N1, ComplexIndex N2, Complex s, double D, double lambda,
                         const std::string& what) {
  const FilmAmplitudes a = AiryFilmAmplitudes(N0, N1, N2, s, D, lambda);
  const StackResponse t = TransferMatrixResponse(N0, {Layer{N1, D}}, N2, s, lambda);
  const double scale_s = std::max(1.0, std::abs(t.r_s)), scale_p = std::max(1.0, std::abs(t.r_p));
  EXPECT_NEAR(std::abs(a.r_s - t.r_s), 0.0, kFormulaAgreementAbs * scale_s)
      << what << ": Airy r_s " << Str(a.r_s) << " vs TMM " << Str(t.r_s);
  EXPECT_NEAR(std::abs(a.r_p - t.r_p), 0.0, kFormulaAgreementAbs * scale_p)
      << what << ": Airy r_p " << Str(a.r_p) << " vs TMM " << Str(t.r_p);
  EXPECT_NEAR(a.R_s(), t.R_s, kFormulaAgreementAbs * scale_s * scale_s) << what;
  EXPECT_NEAR(a.R_p(), t.R_p, kFormulaAgreementAbs * scale_p * scale_p) << what;
}

TEST(AiryVsTransferMatrix, SingleLayerOnDispersiveAbsorbingSubstrate) {
  // Catches any error in either: phase sign or factor 2 in β, r_p convention,
  // admittance of p, matrix order, cos/sin of δ.  Film angles up to 60° with
  // n1 = 2.3 include s > N0 (evanescent ambient, s ≥ 1 above 25.8°).
  int checked = 0;
  for (const ComplexIndex N1 : {ComplexIndex(2.3, 0.0), ComplexIndex(2.3, 0.03)})
    for (double deg : kFilmAnglesDeg)
      for (double D : kThicknessesNm)
        for (double lambda : VisibleWavelengthsNm()) {
          const Complex s = N1 * std::sin(DegToRad(deg));
          std::ostringstream what;
          what << "N1 = " << Str(N1) << ", θ1 = " << deg << "°, D = " << D << " nm, λ = " << lambda << " nm";
          ExpectAiryEqualsTmm(1.0, N1, DrudeMetal(lambda), s, D, lambda, what.str());
          ++checked;
        }
  EXPECT_EQ(checked, 2 * 6 * 6 * 17);
}

TEST(AiryVsTransferMatrix, DielectricSubstrateAndDenseAmbient) {
  // A second configuration: ambient 1.33 (so N0 is really used), glass
  // substrate, lossy film.
  for (double deg : {0.0, 20.0, 40.0})
    for (double D : kThicknessesNm)
      for (double lambda : {400.0, 550.0, 700.0}) {
        const ComplexIndex N1(1.9, 0.01);
        const Complex s = 1.33 * std::sin(DegToRad(deg));
        std::ostringstream what;
        what << "θ0 = " << deg << "°, D = " << D << ", λ = " << lambda;
        ExpectAiryEqualsTmm(1.33, N1, 1.52, s, D, lambda, what.str());
      }
}

TEST(AiryVsTransferMatrix, TwoLayersEqualRecursiveAiry) {
  // Ambient | A | B | substrate.  The lower film B on the substrate, seen from
  // inside A, has the effective coefficient rB = Airy(NA, NB, Ns, s, dB); then
  // r = (r0A + rB e^{2iβA}) / (1 + r0A rB e^{2iβA}), i.e. Airy again.
  // Catches: layer order reversed in the matrix product, a wrong admittance
  // inside the stack (invisible with one layer when the substrate is the same).
  const ComplexIndex N0 = 1.0;
  for (const ComplexIndex NA : {ComplexIndex(1.46, 0.0), ComplexIndex(2.3, 0.03)})
    for (const ComplexIndex NB : {ComplexIndex(2.3, 0.0), ComplexIndex(1.7, 0.02)})
      for (double deg : {0.0, 15.0, 35.0, 60.0})
        for (double lambda : {380.0, 480.0, 555.0, 650.0, 780.0}) {
          const double dA = 118, dB = 73;
          const ComplexIndex Ns = DrudeMetal(lambda);
          const Complex s = N0 * std::sin(DegToRad(deg));
          const Complex q0 = NormalComponent(N0, s), qA = NormalComponent(NA, s);
          const FilmAmplitudes lower = AiryFilmAmplitudes(NA, NB, Ns, s, dB, lambda);
          const Complex e = std::exp(Complex(0, 2) * (2 * kPi * qA * dA / lambda));
          const Complex r0As = FresnelRs(N0, q0, NA, qA), r0Ap = FresnelRp(N0, q0, NA, qA);
          const Complex want_s = (r0As + lower.r_s * e) / (1.0 + r0As * lower.r_s * e);
          const Complex want_p = (r0Ap + lower.r_p * e) / (1.0 + r0Ap * lower.r_p * e);
          const StackResponse t = TransferMatrixResponse(N0, {Layer{NA, dA}, Layer{NB, dB}}, Ns, s, lambda);
          std::ostringstream what;
          what << "NA = " << Str(NA) << ", NB = " << Str(NB) << ", θ0 = " << deg << "°, λ = " << lambda;
          EXPECT_NEAR(std::abs(t.r_s - want_s), 0.0, kFormulaAgreementAbs)
              << what.str() << ": TMM " << Str(t.r_s) << " vs recursive Airy " << Str(want_s);
          EXPECT_NEAR(std::abs(t.r_p - want_p), 0.0, kFormulaAgreementAbs)
              << what.str() << ": TMM " << Str(t.r_p) << " vs recursive Airy " << Str(want_p);
        }
}

// ---------------------------------------------------------------------------
// AiryPhasorExpansion: |r|² multiplied out in e = e^{2iβ}
// ---------------------------------------------------------------------------

TEST(AiryPhasorExpansion, EqualsSquaredAiryAmplitudes) {
  // The expanded |r01 + r12 e|² / |1 + r01 r12 e|² (thin_film.h) against
  // |r|² of AiryFilmAmplitudes, the complex division.  Catches a conjugate on
  // the wrong factor of the cross term (it differs once r01 is complex: an
  // evanescent ambient above 25.8°, an absorbing film), a missing |e|² (an
  // absorbing film, |e| < 1) or a sign of the round-trip term.
  int checked = 0;
  for (const ComplexIndex N1 : {ComplexIndex(2.3, 0.0), ComplexIndex(2.3, 0.03)})
    for (double deg : kFilmAnglesDeg)
      for (double D : kThicknessesNm)
        for (double lambda : VisibleWavelengthsNm()) {
          const ComplexIndex N0 = 1.0, N2 = DrudeMetal(lambda);
          const Complex s = N1 * std::sin(DegToRad(deg));
          const Complex q0 = NormalComponent(N0, s), q1 = NormalComponent(N1, s), q2 = NormalComponent(N2, s);
          const Complex e = std::exp(Complex(0, 2) * (2 * kPi * q1 * D / lambda));
          AiryPhasorExpansion x;
          x.Resize(2);
          x.Set(0, FresnelRs(N0, q0, N1, q1), FresnelRs(N1, q1, N2, q2));
          x.Set(1, FresnelRp(N0, q0, N1, q1), FresnelRp(N1, q1, N2, q2));
          const AiryPhasorTerms t = x.Terms();
          const FilmAmplitudes want = AiryFilmAmplitudes(N0, N1, N2, s, D, lambda);
          const double e_sq = std::norm(e);
          const double R_s = t.Numerator(0, e.real(), e.imag(), e_sq) / t.Denominator(0, e.real(), e.imag(), e_sq);
          const double R_p = t.Numerator(1, e.real(), e.imag(), e_sq) / t.Denominator(1, e.real(), e.imag(), e_sq);
          // |r|² exceeds 1 only slightly (evanescent ambient); scale as above.
          EXPECT_NEAR(R_s, want.R_s(), kFormulaAgreementAbs * std::max(1.0, want.R_s()))
              << "N1 = " << Str(N1) << ", θ1 = " << deg << "°, D = " << D << " nm, λ = " << lambda << " nm";
          EXPECT_NEAR(R_p, want.R_p(), kFormulaAgreementAbs * std::max(1.0, want.R_p()))
              << "N1 = " << Str(N1) << ", θ1 = " << deg << "°, D = " << D << " nm, λ = " << lambda << " nm";
          ++checked;
        }
  EXPECT_EQ(checked, 2 * 6 * 6 * 17);
}

TEST(AiryPhasorExpansion, DarkEntryReflectsNothingForAnyPhasor) {
  // Trapped light (docs/model.md §2.3): numerator exactly 0, denominator 1.
  AiryPhasorExpansion x;
  x.Resize(1);
  x.Set(0, Complex(0.3, -0.2), Complex(-0.5, 0.4));
  x.SetDark(0);
  const AiryPhasorTerms t = x.Terms();
  for (const Complex e : {Complex(1, 0), Complex(-0.6, 0.8), Complex(0.01, -0.02)}) {
    EXPECT_EQ(t.Numerator(0, e.real(), e.imag(), std::norm(e)), 0.0) << Str(e);
    EXPECT_EQ(t.Denominator(0, e.real(), e.imag(), std::norm(e)), 1.0) << Str(e);
  }
}

// ---------------------------------------------------------------------------
// Analytic limits
// ---------------------------------------------------------------------------

TEST(AiryLimits, ZeroThicknessIsBareInterface) {
  // D = 0: r = (r01 + r12)/(1 + r01 r12) = r02 exactly, complex amplitude.
  for (const ComplexIndex N1 : {ComplexIndex(2.3, 0.0), ComplexIndex(2.3, 0.03)})
    for (double deg : {0.0, 10.0, 30.0, 60.0, 85.0})
      for (double lambda : VisibleWavelengthsNm()) {
        const ComplexIndex N2 = DrudeMetal(lambda);
        const Complex s = std::sin(DegToRad(deg));  // N0 = 1, real invariant
        const Complex q0 = NormalComponent(1.0, s), q2 = NormalComponent(N2, s);
        const Complex rs = FresnelRs(1.0, q0, N2, q2), rp = FresnelRp(1.0, q0, N2, q2);
        const FilmAmplitudes a = AiryFilmAmplitudes(1.0, N1, N2, s, 0.0, lambda);
        EXPECT_NEAR(std::abs(a.r_s - rs), 0.0, kAnalyticAbs) << deg << "°, " << lambda << " nm: " << Str(a.r_s)
                                                              << " vs bare " << Str(rs);
        EXPECT_NEAR(std::abs(a.r_p - rp), 0.0, kAnalyticAbs) << deg << "°, " << lambda << " nm: " << Str(a.r_p)
                                                              << " vs bare " << Str(rp);
        if (deg == 0.0) {
          // Normal incidence, closed form |(1 − N2)/(1 + N2)|².
          const double R = std::norm((1.0 - N2) / (1.0 + N2));
          EXPECT_NEAR(a.R(), R, kAnalyticAbs) << lambda << " nm";
        }
      }
  // The closed cosine form on a dielectric (no shared code with the routine).
  for (double deg : {0.0, 25.0, 50.0, 70.0}) {
    const double th = DegToRad(deg);
    const BareFresnel b = BareFromAngles(1.0, 1.52, th);
    const FilmAmplitudes a = AiryFilmAmplitudes(1.0, 2.3, 1.52, std::sin(th), 0.0, 550);
    EXPECT_NEAR(a.R_s(), b.r_s * b.r_s, kAnalyticAbs) << deg << "°";
    EXPECT_NEAR(a.R_p(), b.r_p * b.r_p, kAnalyticAbs) << deg << "°";
  }
}

TEST(AiryLimits, FilmEqualToAmbientVanishes) {
  // N1 = N0: r01 = 0, so r = r_bare · e^{2iβ} with β = 2π q0 D / λ; for a
  // lossless ambient |r|² = bare R for every D.  The phase check catches a
  // wrong sign or factor in the exponent; N0 = 1.33 catches a hard-coded 1.
  for (double n0 : {1.0, 1.33})
    for (double deg : {0.0, 20.0, 45.0})
      for (double D : kThicknessesNm)
        for (double lambda : {380.0, 550.0, 780.0}) {
          const ComplexIndex N2 = DrudeMetal(lambda);
          const Complex s = n0 * std::sin(DegToRad(deg));
          const Complex q0 = NormalComponent(n0, s), q2 = NormalComponent(N2, s);
          const Complex rs = FresnelRs(n0, q0, N2, q2), rp = FresnelRp(n0, q0, N2, q2);
          const FilmAmplitudes a = AiryFilmAmplitudes(n0, n0, N2, s, D, lambda);
          const Complex phase = std::exp(Complex(0, 4 * kPi * n0 * std::cos(DegToRad(deg)) * D / lambda));
          EXPECT_NEAR(a.R_s(), std::norm(rs), kAnalyticAbs) << n0 << ", " << deg << "°, D = " << D;
          EXPECT_NEAR(a.R_p(), std::norm(rp), kAnalyticAbs) << n0 << ", " << deg << "°, D = " << D;
          EXPECT_NEAR(std::abs(a.r_s - rs * phase), 0.0, kAnalyticAbs)
              << n0 << ", " << deg << "°, D = " << D << ": " << Str(a.r_s) << " vs " << Str(rs * phase);
          EXPECT_NEAR(std::abs(a.r_p - rp * phase), 0.0, kAnalyticAbs)
              << n0 << ", " << deg << "°, D = " << D << ": " << Str(a.r_p) << " vs " << Str(rp * phase);
        }
}

TEST(AiryLimits, ThickAbsorbingFilmIsSemiInfinite) {
  // exp(i(kz − ωt)) with Im N1 > 0: the round trip e^{2iβ} decays, so a film
  // many absorption lengths thick reflects like the bare ambient/film
  // interface.  With e^{−2iβ} (the other convention) it would blow up.
  const ComplexIndex N1(2.3, 0.5);  // 1/e intensity depth λ/(4πk) ≈ 90 nm at 550 nm
  for (double lambda : {450.0, 550.0, 650.0}) {
    const FilmAmplitudes a = AiryFilmAmplitudes(1.0, N1, DrudeMetal(lambda), 0.0, 20000.0, lambda);
    const double R01 = std::norm((1.0 - N1) / (1.0 + N1));
    EXPECT_NEAR(a.R(), R01, kAnalyticAbs) << lambda << " nm";
  }
}

TEST(AiryLimits, HalfWaveLayerIsAbsent) {
  // n1 D = λ/2 at normal incidence: e^{2iβ} = e^{2πi} = 1, r = r02.
  for (double n1 : {1.46, 2.3, 2.7})
    for (double lambda : {400.0, 550.0, 700.0})
      for (const ComplexIndex Ns : {ComplexIndex(1.52, 0.0), DrudeMetal(lambda)})
        for (int order : {1, 3}) {
          const double D = order * lambda / (2 * n1);
          const FilmAmplitudes a = AiryFilmAmplitudes(1.0, n1, Ns, 0.0, D, lambda);
          const Complex r02 = (1.0 - Ns) / (1.0 + Ns);
          EXPECT_NEAR(a.R(), std::norm(r02), kAnalyticAbs)
              << "n1 = " << n1 << ", λ = " << lambda << ", Ns = " << Str(Ns) << ", order " << order;
          EXPECT_NEAR(std::abs(a.r_s - r02), 0.0, kAnalyticAbs) << Str(a.r_s) << " vs " << Str(r02);
          // Off the design wavelength the layer is not absent (the test can fail).
          const FilmAmplitudes off = AiryFilmAmplitudes(1.0, n1, Ns, 0.0, D, lambda * 1.25);
          const Complex r02off = (1.0 - Ns) / (1.0 + Ns);
          EXPECT_GT(std::abs(off.r_s - r02off), 1e-3) << "n1 = " << n1 << ", λ = " << lambda;
        }
}

TEST(AiryLimits, QuarterWaveLayerOnDielectric) {
  // n1 D = λ/4: R = ((n0 ns − n1²)/(n0 ns + n1²))², and r_s has the sign of
  // n0 ns − n1² (r_s = (n0 ns − n1²)/(n0 ns + n1²) exactly).
  struct Case {
    double n0, n1, ns;
  };
  for (const Case c : {Case{1.0, 2.3, 1.52}, Case{1.0, 1.38, 1.52}, Case{1.0, 1.2329, 1.52},
                       Case{1.33, 1.7, 2.3}}) {
    for (double lambda : {400.0, 550.0, 780.0}) {
      const double D = lambda / (4 * c.n1);
      const FilmAmplitudes a = AiryFilmAmplitudes(c.n0, c.n1, c.ns, 0.0, D, lambda);
      const double r = (c.n0 * c.ns - c.n1 * c.n1) / (c.n0 * c.ns + c.n1 * c.n1);
      EXPECT_NEAR(a.R(), r * r, kAnalyticAbs) << "n0 " << c.n0 << ", n1 " << c.n1 << ", ns " << c.ns;
      EXPECT_NEAR(std::abs(a.r_s - r), 0.0, kAnalyticAbs) << Str(a.r_s) << " vs " << r;
      const StackResponse t = TransferMatrixResponse(c.n0, {Layer{c.n1, D}}, c.ns, 0.0, lambda);
      EXPECT_NEAR(t.R_s, r * r, kAnalyticAbs);
      EXPECT_NEAR(t.R_p, r * r, kAnalyticAbs);
    }
  }
}

TEST(AiryLimits, SEqualsPAtNormalIncidence) {
  // At s = 0: R_s = R_p, |r_s| = |r_p|, and with docs/model.md's p sign
  // convention r_p = −r_s.
  for (const ComplexIndex N1 : {ComplexIndex(2.3, 0.0), ComplexIndex(2.3, 0.03)})
    for (double D : kThicknessesNm)
      for (double lambda : VisibleWavelengthsNm()) {
        const FilmAmplitudes a = AiryFilmAmplitudes(1.0, N1, DrudeMetal(lambda), 0.0, D, lambda);
        EXPECT_NEAR(a.R_s(), a.R_p(), kAnalyticAbs) << "D = " << D << ", λ = " << lambda;
        EXPECT_NEAR(std::abs(a.r_s), std::abs(a.r_p), kAnalyticAbs) << "D = " << D << ", λ = " << lambda;
        EXPECT_NEAR(std::abs(a.r_p + a.r_s), 0.0, kAnalyticAbs)
            << "D = " << D << ", λ = " << lambda << ": r_s " << Str(a.r_s) << ", r_p " << Str(a.r_p);
        EXPECT_NEAR(a.R(), a.R_s(), kAnalyticAbs);
        const StackResponse t = TransferMatrixResponse(1.0, {Layer{N1, D}}, DrudeMetal(lambda), 0.0, lambda);
        EXPECT_NEAR(t.R_s, t.R_p, kAnalyticAbs) << "TMM, D = " << D << ", λ = " << lambda;
      }
}

TEST(AiryLimits, NanThicknessGivesNanNotACrash) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const FilmAmplitudes a = AiryFilmAmplitudes(1.0, 2.3, DrudeMetal(550), 0.0, nan, 550);
  EXPECT_TRUE(std::isnan(a.R())) << a.R();
  const FilmAmplitudes b = AiryFilmAmplitudes(1.0, ComplexIndex(2.3, 0.03), DrudeMetal(550), 0.3, nan, 550);
  EXPECT_TRUE(std::isnan(b.R())) << b.R();
  const FilmAmplitudes c = AiryFilmAmplitudes(1.0, 2.3, DrudeMetal(550), 0.0, 100, nan);
  EXPECT_TRUE(std::isnan(c.R())) << c.R();
  const FilmAmplitudes d = AiryFilmAmplitudes(1.0, 2.3, DrudeMetal(550), Complex(nan, 0), 100, 550);
  EXPECT_TRUE(std::isnan(d.R())) << d.R();
  const StackResponse t = TransferMatrixResponse(1.0, {Layer{2.3, nan}}, DrudeMetal(550), 0.0, 550);
  EXPECT_TRUE(std::isnan(t.R_s)) << t.R_s;
  EXPECT_TRUE(std::isnan(t.R_p)) << t.R_p;
  // A lossless film of infinite thickness has no defined phase either.
  const FilmAmplitudes e = AiryFilmAmplitudes(1.0, 2.3, DrudeMetal(550), 0.0,
                                              std::numeric_limits<double>::infinity(), 550);
  EXPECT_TRUE(std::isnan(e.R())) << e.R();
}

// ---------------------------------------------------------------------------
// Energy conservation (transfer matrix, lossless)
// ---------------------------------------------------------------------------

TEST(TransferMatrixEnergy, LosslessSingleFilmConservesEnergy) {
  // Catches: T with the wrong admittance (p uses N²/q), a missing Re(η).
  for (double n1 : {1.38, 2.3})
    for (double deg : {0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 89.0})
      for (double D : kThicknessesNm)
        for (double lambda : {380.0, 550.0, 780.0}) {
          const Complex s = std::sin(DegToRad(deg));
          const StackResponse t = TransferMatrixResponse(1.0, {Layer{n1, D}}, 1.52, s, lambda);
          EXPECT_NEAR(t.R_s + t.T_s, 1.0, kAnalyticAbs)
              << "s: n1 = " << n1 << ", " << deg << "°, D = " << D << ", R = " << t.R_s << ", T = " << t.T_s;
          EXPECT_NEAR(t.R_p + t.T_p, 1.0, kAnalyticAbs)
              << "p: n1 = " << n1 << ", " << deg << "°, D = " << D << ", R = " << t.R_p << ", T = " << t.T_p;
          EXPECT_GT(t.T_s, 0.0);
        }
}

TEST(TransferMatrixEnergy, LosslessMultilayersConserveEnergy) {
  // 3–5 layers of random index 1.3–2.6 and thickness 0–400 nm (seeded).
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> index(1.3, 2.6), thick(0.0, 400.0), angle(0.0, 80.0),
      wl(380.0, 780.0);
  for (int trial = 0; trial < 200; ++trial) {
    const int n_layers = 3 + trial % 3;
    std::vector<Layer> layers;
    for (int k = 0; k < n_layers; ++k) layers.push_back(Layer{index(rng), thick(rng)});
    const double ns = index(rng);
    const double deg = angle(rng), lambda = wl(rng);
    const Complex s = std::sin(DegToRad(deg));
    const StackResponse t = TransferMatrixResponse(1.0, layers, ns, s, lambda);
    EXPECT_NEAR(t.R_s + t.T_s, 1.0, kAnalyticAbs) << "trial " << trial << ": R_s " << t.R_s << ", T_s " << t.T_s;
    EXPECT_NEAR(t.R_p + t.T_p, 1.0, kAnalyticAbs) << "trial " << trial << ": R_p " << t.R_p << ", T_p " << t.T_p;
  }
}

TEST(TransferMatrixEnergy, TotalInternalReflection) {
  // Glass ambient, air substrate beyond the critical angle: R = 1, T = 0,
  // also through a lossless film (frustrated only if the film were a gap).
  const double n0 = 1.52, crit = std::asin(1.0 / n0);
  for (double extra_deg : {1.0, 10.0, 30.0}) {
    const Complex s = n0 * std::sin(crit + DegToRad(extra_deg));
    const StackResponse t = TransferMatrixResponse(n0, {Layer{2.0, 150}}, 1.0, s, 550);
    EXPECT_NEAR(t.R_s, 1.0, kAnalyticAbs) << extra_deg;
    EXPECT_NEAR(t.R_p, 1.0, kAnalyticAbs) << extra_deg;
    EXPECT_NEAR(t.T_s, 0.0, kAnalyticAbs) << extra_deg;
    EXPECT_NEAR(t.T_p, 0.0, kAnalyticAbs) << extra_deg;
  }
}

TEST(TransferMatrixEnergy, AbsorbingFilmLosesEnergy) {
  // With k > 0 in the film R + T < 1 (absorption A = 1 − R − T > 0).
  const StackResponse t = TransferMatrixResponse(1.0, {Layer{ComplexIndex(2.3, 0.03), 500}}, 1.52, 0.3, 450);
  EXPECT_LT(t.R_s + t.T_s, 1.0 - 1e-3) << t.R_s << " + " << t.T_s;
  EXPECT_LT(t.R_p + t.T_p, 1.0 - 1e-3) << t.R_p << " + " << t.T_p;
}

TEST(TransferMatrix, NoLayersIsBareInterface) {
  for (double deg : {0.0, 30.0, 60.0}) {
    const double lambda = 500;
    const ComplexIndex Ns = DrudeMetal(lambda);
    const Complex s = std::sin(DegToRad(deg));
    const Complex q0 = NormalComponent(1.0, s), qs = NormalComponent(Ns, s);
    const StackResponse t = TransferMatrixResponse(1.0, {}, Ns, s, lambda);
    EXPECT_NEAR(std::abs(t.r_s - FresnelRs(1.0, q0, Ns, qs)), 0.0, kAnalyticAbs) << deg;
    EXPECT_NEAR(std::abs(t.r_p - FresnelRp(1.0, q0, Ns, qs)), 0.0, kAnalyticAbs) << deg;
  }
}

}  // namespace
}  // namespace filmcolor
