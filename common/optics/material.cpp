// Optical materials: the built-in dispersion formulas, index scaling and
// the Bruggeman mixture, and materials from samples (see material.h); the
// file formats are read in common/io/material_file.cpp.
//
// Conventions (docs/model.md §1): N = n + i·k with k ≥ 0 absorbing, plane-wave phase
// exp(i(k·r − ωt)).  Permittivities are therefore written with Im ε ≥ 0, and
// N = √ε is taken on the branch with Im N ≥ 0.  Wavelengths are nanometres in
// the API; a formula that needs µm or eV converts in a named local.
#include "common/optics/material.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <optional>
#include <sstream>
#include <utility>

#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

// Same tolerance as TabulatedFunction's range test.
constexpr double kRangeTolNm = 1e-9;
// Photon energy from vacuum wavelength: ħω [eV] = hc / λ = 1239.84193 eV·nm / λ
// (tests/data/optics/SOURCES.md; the refractiveindex.info Rakić scripts use
// h·c = 4.13566733e-15 eV·s × 2.99792458e8 m/s, the same to 8 digits).
constexpr double kHcEvNm = 1239.84193;
constexpr double kNmPerUm = 1000.0;

// √ε on the branch Im N ≥ 0 (absorbing for Im ε ≥ 0, docs/model.md §1).
ComplexIndex IndexFromPermittivity(std::complex<double> epsilon) {
  ComplexIndex n = std::sqrt(epsilon);
  if (n.imag() < 0) n = -n;
  return n;
}

// ---------------------------------------------------------------------------
// Faddeeva function w(z) = exp(−z²) erfc(−iz) for Im z ≥ 0.
//
// J. A. C. Weideman, "Computation of the complex error function", SIAM J.
// Numer. Anal. 31, 1497–1518 (1994), the N-term rational series: with
// L = 2^(−1/4) √N and Z = (L + iz)/(L − iz),
//   w(z) ≈ 1/(√π (L − iz)) + 2/(L − iz)² · Σ_{n=0}^{N−1} a_{n+1} Z^n,
// where a_n are the Fourier coefficients of ψ(θ) = exp(−t²)(L² + t²) with
// t = L tan(θ/2), i.e. a_n = (1/2π) ∫_{−π}^{π} ψ(θ) cos(nθ) dθ (ψ is even).
// They are computed here by the trapezoidal rule on θ_k = kπ/M, M = 2N
// (ψ(±π) = 0).  With N = 40 the relative error against mpmath (30 digits) is
// below 1e-15 at the test points used during development (|z| ≤ 25, Im z ≥ 1e-3).
// ---------------------------------------------------------------------------
constexpr int kWeidemanTerms = 40;

struct WeidemanCoefficients {
  double L = 0;
  std::array<double, kWeidemanTerms + 1> a{};  // a[1..N]; a[0] unused
};

const WeidemanCoefficients& WeidemanFaddeevaCoefficients() {
  static const WeidemanCoefficients coefficients = [] {
    WeidemanCoefficients c;
    constexpr int N = kWeidemanTerms;
    constexpr int M = 2 * N;
    c.L = std::sqrt(N / std::sqrt(2.0));
    for (int n = 1; n <= N; ++n) {
      double sum = 0;
      for (int k = -M + 1; k <= M - 1; ++k) {
        const double theta = k * kPi / M;
        const double t = c.L * std::tan(theta / 2);
        sum += std::exp(-t * t) * (c.L * c.L + t * t) * std::cos(n * theta);
      }
      c.a[n] = sum / (2 * M);
    }
    return c;
  }();
  return coefficients;
}

std::complex<double> FaddeevaW(std::complex<double> z) {
  FILMCOLOR_CHECK(z.imag() >= 0);
  const WeidemanCoefficients& c = WeidemanFaddeevaCoefficients();
  const std::complex<double> iz(-z.imag(), z.real());
  const std::complex<double> Z = (c.L + iz) / (c.L - iz);
  // Horner evaluation of Σ_{n=0}^{N−1} a_{n+1} Z^n
  std::complex<double> poly = 0;
  for (int n = kWeidemanTerms; n >= 1; --n) poly = poly * Z + c.a[n];
  const double inv_sqrt_pi = 1.0 / std::sqrt(kPi);
  return inv_sqrt_pi / (c.L - iz) + 2.0 * poly / ((c.L - iz) * (c.L - iz));
}

// ---------------------------------------------------------------------------
// Built-in dispersion formulas.  Each takes λ in nm.
// ---------------------------------------------------------------------------

// Rakić et al. 1998, Ti parameters (A. D. Rakić, A. B. Djurišić, J. M. Elazar,
// M. L. Majewski, Appl. Opt. 37, 5271–5283 (1998), parameter tables for Ti;
// values as in tests/data/optics/SOURCES.md).  Energies in eV.
constexpr double kRakicTiPlasmaEv = 7.29;  // ωp

// Rakić 1998 Lorentz–Drude model (Sec. 2, "Lorentz–Drude model"), written for
// exp(−iωt), i.e. Im ε ≥ 0:
//   ε(ω) = 1 − f0 ωp² / (ω (ω + iΓ0)) + Σ_{j=1}^{4} fj ωp² / (ωj² − ω² − iωΓj)
// (intraband Drude term with Ωp² = f0 ωp², plus interband Lorentz oscillators);
// N = √ε with Im N ≥ 0.  ħω [eV] = 1239.84193 / λ [nm].
// Valid range: the paper fits 0.1–6 eV, i.e. 206.64 nm – 12.398 µm; the built-in
// uses exactly that range.  Worked value: λ = 550 nm → N ≈ 1.790 + 3.002i
// (refractiveindex.info Rakic-LD table: 1.7897 + 3.0017i).
ComplexIndex RakicLorentzDrudeTi(double lambda_nm) {
  struct Oscillator { double f, gamma_ev, omega_ev; };
  static constexpr double f0 = 0.148, gamma0_ev = 0.082;
  static constexpr std::array<Oscillator, 4> lorentz = {{
      {0.899, 2.276, 0.777}, {0.393, 2.518, 1.545}, {0.187, 1.663, 2.509}, {0.001, 1.762, 19.43}}};
  const double omega_ev = kHcEvNm / lambda_nm;
  const std::complex<double> i(0, 1);
  const double wp2 = kRakicTiPlasmaEv * kRakicTiPlasmaEv;
  // Intraband (Drude) part
  std::complex<double> epsilon = 1.0 - f0 * wp2 / (omega_ev * (omega_ev + i * gamma0_ev));
  // Interband (Lorentz) part
  for (const Oscillator& o : lorentz)
    epsilon += o.f * wp2 / (o.omega_ev * o.omega_ev - omega_ev * omega_ev - i * omega_ev * o.gamma_ev);
  return IndexFromPermittivity(epsilon);
}

// Rakić 1998 Brendel–Bormann model (Sec. 2, "Brendel–Bormann model"; R. Brendel,
// D. Bormann, J. Appl. Phys. 71, 1 (1992)), exp(−iωt) convention:
//   ε(ω) = 1 − f0 ωp² / (ω (ω + iΓ0)) + Σ_{j=1}^{4} χj(ω),
//   χj(ω) = i√π fj ωp² / (2√2 aj σj) · [w((aj − ωj)/(√2 σj)) + w((aj + ωj)/(√2 σj))],
//   aj = √(ω² + iωΓj) with Re aj > 0, Im aj > 0,
// w the Faddeeva function (FaddeevaW above; both arguments have Im > 0).
// χj is a Lorentz oscillator whose resonance ωj is Gaussian-broadened with
// standard deviation σj.  Same valid range as the LD model (0.1–6 eV).
// Worked value: λ = 550 nm → N ≈ 1.874 + 3.020i (refractiveindex.info Rakic-BB).
ComplexIndex RakicBrendelBormannTi(double lambda_nm) {
  struct Oscillator { double f, gamma_ev, omega_ev, sigma_ev; };
  static constexpr double f0 = 0.126, gamma0_ev = 0.067;
  static constexpr std::array<Oscillator, 4> bb = {{{0.427, 1.877, 1.459, 0.463},
                                                    {0.218, 0.100, 2.661, 0.506},
                                                    {0.513, 0.615, 0.805, 0.799},
                                                    {0.0002, 4.109, 19.86, 2.854}}};
  const double omega_ev = kHcEvNm / lambda_nm;
  const std::complex<double> i(0, 1);
  const double wp2 = kRakicTiPlasmaEv * kRakicTiPlasmaEv;
  const double sqrt2 = std::sqrt(2.0);
  std::complex<double> epsilon = 1.0 - f0 * wp2 / (omega_ev * (omega_ev + i * gamma0_ev));
  for (const Oscillator& o : bb) {
    // principal √ of a value with Im > 0 has Re > 0 and Im > 0
    const std::complex<double> a = std::sqrt(omega_ev * omega_ev + i * omega_ev * o.gamma_ev);
    const std::complex<double> prefactor =
        i * std::sqrt(kPi) * o.f * wp2 / (2.0 * sqrt2 * a * o.sigma_ev);
    epsilon += prefactor * (FaddeevaW((a - o.omega_ev) / (sqrt2 * o.sigma_ev)) +
                            FaddeevaW((a + o.omega_ev) / (sqrt2 * o.sigma_ev)));
  }
  return IndexFromPermittivity(epsilon);
}

// Bodurov et al. 2016 anatase nanoparticles (I. Bodurov, I. Vlaeva, A. Viraneva,
// T. Yovcheva, S. Sainov, "Modified design of a laser refractometer",
// Nanoscience & Nanotechnology 16, 31–33 (2016); Sellmeier fit as given by
// refractiveindex.info TiO2/nk/Bodurov.yml, formula 1):
//   n² = 1 + 4.6796 λ² / (λ² − 0.2002148²),  λ in µm,  k = 0.
// Measured 405–635 nm; the built-in allows 360–830 nm so that the toolkit's
// 380–780 nm colour range is covered: outside 405–635 nm this EXTRAPOLATES the
// Sellmeier formula (smooth, no pole nearby: the pole is at 200.2 nm).
// Worked value: λ = 550 nm → n = 2.5287.
ComplexIndex BodurovAnataseSellmeier(double lambda_nm) {
  const double lambda_um = lambda_nm / kNmPerUm;
  const double l2 = lambda_um * lambda_um;
  const double c2 = 0.2002148 * 0.2002148;
  return {std::sqrt(1.0 + 4.6796 * l2 / (l2 - c2)), 0.0};
}

// Devore 1951 rutile, ordinary ray (J. R. Devore, "Refractive indices of rutile
// and sphalerite", J. Opt. Soc. Am. 41, 416–419 (1951); as refractiveindex.info
// TiO2/nk/Devore-o.yml, formula 4):
//   n² = 5.913 + 0.2441 / (λ² − 0.0803),  λ in µm,  k = 0.
// Range 430–1530 nm (the YAML's wavelength_range 0.43–1.53 µm).
// Worked value: λ = 550 nm → n = 2.6479.
ComplexIndex DevoreRutileOrdinary(double lambda_nm) {
  const double lambda_um = lambda_nm / kNmPerUm;
  return {std::sqrt(5.913 + 0.2441 / (lambda_um * lambda_um - 0.0803)), 0.0};
}

ComplexIndex Air(double /*lambda_nm*/) { return {1.0, 0.0}; }

// A built-in formula material with a fixed valid range.
class BuiltinFormulaMaterial final : public Material {
 public:
  using IndexFn = ComplexIndex (*)(double lambda_nm);
  BuiltinFormulaMaterial(std::string name, IndexFn fn, double min_nm, double max_nm)
      : name_(std::move(name)), fn_(fn), min_nm_(min_nm), max_nm_(max_nm) {}

  ComplexIndex Index(double lambda_nm) const override {
    if (!(lambda_nm >= min_nm_ - kRangeTolNm && lambda_nm <= max_nm_ + kRangeTolNm))
      throw InputError(Id() + ": wavelength " + FormatNumber(lambda_nm) +
                       " nm is outside the built-in formula's range " + FormatRangeNm(min_nm_, max_nm_));
    return fn_(lambda_nm);
  }
  std::string Id() const override { return "builtin:" + name_; }
  double MinWavelengthNm() const override { return min_nm_; }
  double MaxWavelengthNm() const override { return max_nm_; }

 private:
  std::string name_;
  IndexFn fn_;
  double min_nm_, max_nm_;
};

struct BuiltinEntry {
  const char* name;
  BuiltinFormulaMaterial::IndexFn fn;
  double min_nm, max_nm;
};

const std::vector<BuiltinEntry>& BuiltinTable() {
  // Rakić fit range 0.1–6 eV → λ = hc/E.
  static const std::vector<BuiltinEntry> table = {
      {"Ti-Rakic1998-LD", &RakicLorentzDrudeTi, kHcEvNm / 6.0, kHcEvNm / 0.1},
      {"Ti-Rakic1998-BB", &RakicBrendelBormannTi, kHcEvNm / 6.0, kHcEvNm / 0.1},
      {"TiO2-Bodurov2016", &BodurovAnataseSellmeier, 360.0, 830.0},
      {"TiO2-Devore1951-o", &DevoreRutileOrdinary, 430.0, 1530.0},
      {"air", &Air, 1.0, 1e6},
  };
  return table;
}

// ---------------------------------------------------------------------------
// ScaleIndex
// ---------------------------------------------------------------------------
class ScaledMaterial final : public Material {
 public:
  ScaledMaterial(std::shared_ptr<const Material> base, double scale)
      : base_(std::move(base)), scale_(scale) {}
  // Both n and k are multiplied: N·s = s·n + i·s·k.
  ComplexIndex Index(double lambda_nm) const override { return base_->Index(lambda_nm) * scale_; }
  std::string Id() const override { return base_->Id() + "*scale=" + FormatNumber(scale_); }
  std::string SourceHash() const override { return base_->SourceHash(); }
  double MinWavelengthNm() const override { return base_->MinWavelengthNm(); }
  double MaxWavelengthNm() const override { return base_->MaxWavelengthNm(); }

 private:
  std::shared_ptr<const Material> base_;
  double scale_;
};

// ---------------------------------------------------------------------------
// BruggemanMix
// ---------------------------------------------------------------------------
class BruggemanMaterial final : public Material {
 public:
  BruggemanMaterial(std::shared_ptr<const Material> base, double void_fraction, double void_index)
      : base_(std::move(base)), void_fraction_(void_fraction), void_index_(void_index) {}

  // Two-phase Bruggeman EMA (Bruggeman 1935, Ann. Phys. 416, 636, eq. for
  // spherical inclusions in a self-consistent host):
  //   f (ε_v − ε)/(ε_v + 2ε) + (1 − f)(ε_b − ε)/(ε_b + 2ε) = 0,
  // ε_b = N_base², ε_v = void_index², f = void fraction.  Clearing the
  // denominators gives 2ε² − bε − ε_b ε_v = 0 with
  //   b = (3f − 1) ε_v + (2 − 3f) ε_b,   ε = (b ± √(b² + 8 ε_b ε_v)) / 4.
  // Root choice: the physical root is the one with Im ε ≥ 0 (a mixture of
  // passive media is passive).  Since ε₊ − ε₋ = √(…)/2, taking the square root
  // in the upper half-plane (Im √ ≥ 0, and √ ≥ 0 when it is real) picks the
  // root with the larger Im ε; for lossless phases (all real) it is the
  // positive root.  The principal root alone would be wrong for metals: at
  // f = 0 it can give −ε_v/2 instead of ε_b when Re(2ε_b + ε_v) < 0.  For
  // Im ε_b ≥ 0 and real ε_v the product of the roots, −ε_b ε_v / 2, has
  // Im ≤ 0; the other root was found in the lower half-plane in a scan of
  // n ∈ (0, 10], k ∈ [0, 10], void_index ∈ [1, 3], f ∈ [0, 1], and this branch
  // is the root continuous in f from ε_b (f = 0) to ε_v (f = 1).  Re N ≥ 0
  // follows from Im ε ≥ 0 and the principal √ε.
  ComplexIndex Index(double lambda_nm) const override {
    const ComplexIndex N_base = base_->Index(lambda_nm);
    if (void_fraction_ == 0.0) return N_base;  // exact limit, no round-off
    const double f = void_fraction_;
    const ComplexIndex eps_b = N_base * N_base;
    const double eps_v = void_index_ * void_index_;
    const ComplexIndex b = (3.0 * f - 1.0) * eps_v + (2.0 - 3.0 * f) * eps_b;
    ComplexIndex root = std::sqrt(b * b + 8.0 * eps_b * eps_v);
    if (root.imag() < 0.0 || (root.imag() == 0.0 && root.real() < 0.0)) root = -root;
    ComplexIndex eps = (b + root) / 4.0;
    // Im ε < 0 can only be round-off here (a few ulp); clamp it so that
    // N = √ε lands on the branch Im N ≥ 0, Re N ≥ 0 (principal square root).
    if (eps.imag() < 0.0) eps.imag(0.0);
    return std::sqrt(eps);
  }
  std::string Id() const override {
    std::string id = base_->Id() + "*bruggeman(void=" + FormatNumber(void_fraction_);
    if (void_index_ != 1.0) id += ",void_index=" + FormatNumber(void_index_);
    return id + ")";
  }
  std::string SourceHash() const override { return base_->SourceHash(); }
  double MinWavelengthNm() const override { return base_->MinWavelengthNm(); }
  double MaxWavelengthNm() const override { return base_->MaxWavelengthNm(); }

 private:
  std::shared_ptr<const Material> base_;
  double void_fraction_;
  double void_index_;
};

}  // namespace

std::shared_ptr<const Material> ScaleIndex(std::shared_ptr<const Material> base, double scale) {
  FILMCOLOR_CHECK(base != nullptr);
  if (!std::isfinite(scale) || !(scale > 0))
    throw InputError("index scale factor for " + base->Id() + " must be a finite number > 0, got " +
                     FormatNumber(scale));
  return std::make_shared<ScaledMaterial>(std::move(base), scale);
}

std::shared_ptr<const Material> BruggemanMix(std::shared_ptr<const Material> base, double void_fraction,
                                             double void_index) {
  FILMCOLOR_CHECK(base != nullptr);
  if (!std::isfinite(void_fraction) || !(void_fraction >= 0.0 && void_fraction < 1.0))
    throw InputError("Bruggeman void fraction for " + base->Id() + " must be a finite fraction in [0, 1), got " +
                     FormatNumber(void_fraction));
  if (!std::isfinite(void_index) || !(void_index >= 1.0))
    throw InputError("Bruggeman void index for " + base->Id() + " must be a finite real index >= 1, got " +
                     FormatNumber(void_index));
  return std::make_shared<BruggemanMaterial>(std::move(base), void_fraction, void_index);
}

std::shared_ptr<const Material> BuiltinMaterial(const std::string& name) {
  for (const BuiltinEntry& e : BuiltinTable())
    if (name == e.name) return std::make_shared<BuiltinFormulaMaterial>(e.name, e.fn, e.min_nm, e.max_nm);
  return nullptr;
}

std::vector<std::string> BuiltinMaterialNames() {
  std::vector<std::string> names;
  for (const BuiltinEntry& e : BuiltinTable()) names.emplace_back(e.name);
  return names;
}

std::vector<ComplexIndex> SampleIndex(const Material& m, const WavelengthGrid& grid) {
  const double min_nm = m.MinWavelengthNm(), max_nm = m.MaxWavelengthNm();
  if (grid.start_nm < min_nm - kRangeTolNm || grid.end_nm > max_nm + kRangeTolNm)
    throw InputError(m.Id() + ": the wavelength grid " + FormatRangeNm(grid.start_nm, grid.end_nm) +
                     " leaves the material's range " + FormatRangeNm(min_nm, max_nm));
  std::vector<ComplexIndex> index(grid.size());
  for (std::size_t i = 0; i < index.size(); ++i) {
    const double lambda_nm = grid.at(i);
    index[i] = m.Index(lambda_nm);
    if (!std::isfinite(index[i].real()) || !std::isfinite(index[i].imag()))
      throw InputError(m.Id() + ": N = " + FormatNumber(index[i].real()) + " + " +
                       FormatNumber(index[i].imag()) + "i at " + FormatNumber(lambda_nm) +
                       " nm is not finite");
    // A physical medium: n > 0, and k >= 0 (absorbing; k < 0 would amplify
    // the light, giving reflectances above 1 and L* far above 100).
    if (!(index[i].real() > 0) || index[i].imag() < 0)
      throw InputError(m.Id() + ": N = " + FormatNumber(index[i].real()) + " + " + FormatNumber(index[i].imag()) +
                       "i at " + FormatNumber(lambda_nm) + " nm; expected n > 0 and k >= 0");
  }
  return index;
}


namespace {

class SampledMaterial final : public Material {
 public:
  SampledMaterial(std::string id, std::string hash, TabulatedFunction n, TabulatedFunction k)
      : id_(std::move(id)), hash_(std::move(hash)), n_(std::move(n)), k_(std::move(k)) {}
  ComplexIndex Index(double lambda_nm) const override { return {n_(lambda_nm), k_(lambda_nm)}; }
  std::string Id() const override { return id_; }
  std::string SourceHash() const override { return hash_; }
  double MinWavelengthNm() const override { return n_.min_x(); }
  double MaxWavelengthNm() const override { return n_.max_x(); }

 private:
  std::string id_, hash_;
  TabulatedFunction n_, k_;
};

}  // namespace

std::shared_ptr<const Material> MaterialFromSamples(const std::string& id, const std::string& source_hash,
                                                    const std::vector<double>& wavelength_nm,
                                                    const std::vector<double>& n, const std::vector<double>& k) {
  return std::make_shared<SampledMaterial>(id, source_hash, TabulatedFunction(wavelength_nm, n, id + " (n)"),
                                           TabulatedFunction(wavelength_nm, k, id + " (k)"));
}

}  // namespace filmcolor
