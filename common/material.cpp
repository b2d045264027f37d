// Optical materials: built-in dispersion formulas, refractiveindex.info YAML
// files and `wavelength_nm,n,k` CSV files (see material.h).
//
// Conventions (MODEL.md §1): N = n + i·k with k ≥ 0 absorbing, plane-wave phase
// exp(i(k·r − ωt)).  Permittivities are therefore written with Im ε ≥ 0, and
// N = √ε is taken on the branch with Im N ≥ 0.  Wavelengths are nanometres in
// the API; a formula that needs µm or eV converts in a named local.
//
// CSV partial-column rule (LoadNkCsv):
//   * every row must have a wavelength; the wavelengths must be strictly
//     ascending over all rows, also rows whose n or k is empty;
//   * if the k field is empty in EVERY row, the file is "n only" data and
//     k = 0 wherever n is given;
//   * otherwise a row is usable only when both n and k are given;
//   * the usable rows must form one contiguous block: empty rows before the
//     first and after the last usable row only shrink the range (as in the
//     shared reference CSVs, which leave rows outside the source range empty),
//     but an incomplete row between two usable rows is an InputError — data
//     are never interpolated across a hole, and valid rows are never dropped
//     silently;
//   * a file without any usable row is an InputError.
#include "common/material.h"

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

#include <yaml-cpp/yaml.h>

#include "common/errors.h"
#include "common/units.h"

namespace filmcolor {
namespace {

// Same tolerance as TabulatedFunction's range test.
constexpr double kRangeTolNm = 1e-9;
// Photon energy from vacuum wavelength: ħω [eV] = hc / λ = 1239.84193 eV·nm / λ
// (../reference/optics/README.md; the refractiveindex.info Rakić scripts use
// h·c = 4.13566733e-15 eV·s × 2.99792458e8 m/s, the same to 8 digits).
constexpr double kHcEvNm = 1239.84193;
constexpr double kNmPerUm = 1000.0;

std::string FormatNumber(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

// "405-635 nm"
std::string FormatRangeNm(double min_nm, double max_nm) {
  return FormatNumber(min_nm) + "-" + FormatNumber(max_nm) + " nm";
}

std::string Trim(const std::string& s) {
  const auto not_space = [](unsigned char c) { return !std::isspace(c); };
  auto b = std::find_if(s.begin(), s.end(), not_space);
  auto e = std::find_if(s.rbegin(), s.rend(), not_space).base();
  return b < e ? std::string(b, e) : std::string();
}

std::vector<std::string> SplitWhitespace(const std::string& s) {
  std::istringstream is(s);
  return {std::istream_iterator<std::string>(is), std::istream_iterator<std::string>()};
}

// Splits on '\n', dropping a trailing '\r' from each line (CRLF files).
std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(std::move(line));
    start = end + 1;
  }
  return lines;
}

enum class NumberParse { kOk, kNotANumber, kNotFinite };

// Parses the whole token as a double (locale-independent).  NaN and ±inf are
// reported as kNotFinite, anything else that is not a number as kNotANumber.
NumberParse ParseNumber(const std::string& token, double* value) {
  const char* first = token.data();
  const char* last = token.data() + token.size();
  if (first != last && *first == '+') ++first;  // from_chars rejects a leading '+'
  if (first == last) return NumberParse::kNotANumber;
  auto [ptr, ec] = std::from_chars(first, last, *value);
  if (ec == std::errc::result_out_of_range) return NumberParse::kNotFinite;  // beyond double's range
  if (ec != std::errc() || ptr != last) return NumberParse::kNotANumber;
  return std::isfinite(*value) ? NumberParse::kOk : NumberParse::kNotFinite;
}

std::string ReadFileBytes(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError(path + ": no such file");
  if (std::filesystem::is_directory(path, ec)) throw InputError(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file for reading");
  std::ostringstream os;
  os << in.rdbuf();
  if (in.bad()) throw InputError(path + ": read error");
  return os.str();
}

// √ε on the branch Im N ≥ 0 (absorbing for Im ε ≥ 0, MODEL.md §1).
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
// values as in ../reference/optics/README.md).  Energies in eV.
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

// ---------------------------------------------------------------------------
// File materials (YAML and CSV): an n part and an optional k part.
// ---------------------------------------------------------------------------
struct IndexPart {
  std::string what;                        // e.g. "tabulated nk", "formula 1"
  std::function<double(double)> value;     // λ [nm] → n or k; may throw InputError
  double min_nm = 0, max_nm = 0;
};

class FileMaterial final : public Material {
 public:
  FileMaterial(std::string path, std::string hash, IndexPart n, std::optional<IndexPart> k)
      : path_(std::move(path)), hash_(std::move(hash)), n_(std::move(n)), k_(std::move(k)) {
    min_nm_ = n_.min_nm;
    max_nm_ = n_.max_nm;
    if (k_) {
      min_nm_ = std::max(min_nm_, k_->min_nm);
      max_nm_ = std::min(max_nm_, k_->max_nm);
      if (!(min_nm_ <= max_nm_))
        throw InputError(path_ + ": the n data (" + n_.what + ", " + FormatRangeNm(n_.min_nm, n_.max_nm) +
                         ") and the k data (" + k_->what + ", " + FormatRangeNm(k_->min_nm, k_->max_nm) +
                         ") do not overlap");
    }
  }

  ComplexIndex Index(double lambda_nm) const override {
    if (!(lambda_nm >= min_nm_ - kRangeTolNm && lambda_nm <= max_nm_ + kRangeTolNm))
      throw InputError(path_ + ": wavelength " + FormatNumber(lambda_nm) + " nm is outside the range " +
                       FormatRangeNm(min_nm_, max_nm_) + " of this material (" + RangeDetail() + ")");
    const double n = n_.value(lambda_nm);
    const double k = k_ ? k_->value(lambda_nm) : 0.0;
    return {n, k};
  }
  std::string Id() const override { return "file:" + path_; }
  std::string SourceHash() const override { return hash_; }
  double MinWavelengthNm() const override { return min_nm_; }
  double MaxWavelengthNm() const override { return max_nm_; }

 private:
  std::string RangeDetail() const {
    if (k_ && k_->what == n_.what && k_->min_nm == n_.min_nm && k_->max_nm == n_.max_nm)
      return "n and k: " + n_.what;
    std::string s = "n: " + n_.what + ", " + FormatRangeNm(n_.min_nm, n_.max_nm) + "; k: ";
    if (k_) return s + k_->what + ", " + FormatRangeNm(k_->min_nm, k_->max_nm);
    return s + "not given, taken as 0";
  }

  std::string path_, hash_;
  IndexPart n_;
  std::optional<IndexPart> k_;
  double min_nm_ = 0, max_nm_ = 0;
};

IndexPart TabulatedPart(std::string what, std::vector<double> lambda_nm, std::vector<double> values,
                        const std::string& source) {
  auto table = std::make_shared<TabulatedFunction>(std::move(lambda_nm), std::move(values), source);
  IndexPart part;
  part.what = std::move(what);
  part.min_nm = table->min_x();
  part.max_nm = table->max_x();
  part.value = [table](double x) { return (*table)(x); };
  return part;
}

// ---------------------------------------------------------------------------
// refractiveindex.info dispersion formulas 1–5, λ in µm, C[1..] 1-based
// (M. N. Polyanskiy, "Refractiveindex.info database of optical constants",
// Sci. Data 11, 94 (2024), and the database's "Dispersion formulas" document):
//   1 Sellmeier:        n² − 1 = C1 + Σ_{i=2,4,..} C_i λ² / (λ² − C_{i+1}²)
//   2 Sellmeier-2:      n² − 1 = C1 + Σ_{i=2,4,..} C_i λ² / (λ² − C_{i+1})
//   3 Polynomial:       n²     = C1 + Σ_{i=2,4,..} C_i λ^C_{i+1}
//   4 RefractiveIndex.INFO:
//                       n²     = C1 + C2 λ^C3 / (λ² − C4^C5) + C6 λ^C7 / (λ² − C8^C9)
//                                   + Σ_{i=10,12,..} C_i λ^C_{i+1}
//   5 Cauchy:           n      = C1 + Σ_{i=2,4,..} C_i λ^C_{i+1}
// Missing trailing coefficients are 0; terms with C_i = 0 are skipped (so that
// 0·λ^x or 0/0 never arises).  Formulas give n only.
// ---------------------------------------------------------------------------
std::size_t MaxFormulaCoefficients(int formula) { return formula == 5 ? 11 : 17; }

// Returns n, or NaN if n² < 0 or the formula hits a pole.
double EvaluateRefractiveIndexInfoFormula(int formula, const std::vector<double>& coefficients,
                                          double lambda_um) {
  std::array<double, 18> C{};  // C[1..17]
  for (std::size_t i = 0; i < coefficients.size(); ++i) C[i + 1] = coefficients[i];
  const double l = lambda_um;
  const double l2 = l * l;
  double sum = 0;
  switch (formula) {
    case 1:
      sum = 1 + C[1];
      for (int i = 2; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * l2 / (l2 - C[i + 1] * C[i + 1]);
      break;
    case 2:
      sum = 1 + C[1];
      for (int i = 2; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * l2 / (l2 - C[i + 1]);
      break;
    case 3:
      sum = C[1];
      for (int i = 2; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * std::pow(l, C[i + 1]);
      break;
    case 4:
      sum = C[1];
      if (C[2] != 0) sum += C[2] * std::pow(l, C[3]) / (l2 - std::pow(C[4], C[5]));
      if (C[6] != 0) sum += C[6] * std::pow(l, C[7]) / (l2 - std::pow(C[8], C[9]));
      for (int i = 10; i <= 16; i += 2)
        if (C[i] != 0) sum += C[i] * std::pow(l, C[i + 1]);
      break;
    case 5: {
      double n = C[1];
      for (int i = 2; i <= 10; i += 2)
        if (C[i] != 0) n += C[i] * std::pow(l, C[i + 1]);
      return n;
    }
    default:
      FILMCOLOR_CHECK(formula >= 1 && formula <= 5);
  }
  if (!(sum >= 0)) return std::nan("");
  return std::sqrt(sum);
}

IndexPart FormulaPart(const std::string& path, const std::string& entry_name, int formula,
                      std::vector<double> coefficients, double min_um, double max_um) {
  IndexPart part;
  part.what = "formula " + std::to_string(formula);
  part.min_nm = min_um * kNmPerUm;
  part.max_nm = max_um * kNmPerUm;
  part.value = [path, entry_name, formula, coefficients = std::move(coefficients)](double lambda_nm) {
    const double lambda_um = lambda_nm / kNmPerUm;
    const double n = EvaluateRefractiveIndexInfoFormula(formula, coefficients, lambda_um);
    if (!std::isfinite(n))
      throw InputError(path + ": " + entry_name + " (formula " + std::to_string(formula) +
                       ") gives no real n at " + FormatNumber(lambda_nm) +
                       " nm (negative n² or a pole of the formula)");
    return n;
  };
  return part;
}

// Numbers from a YAML scalar "a b c" (or a YAML sequence of numbers).
std::vector<double> YamlNumbers(const YAML::Node& node, const std::string& path, const std::string& where) {
  std::vector<std::string> tokens;
  if (node.IsScalar()) {
    tokens = SplitWhitespace(node.Scalar());
  } else if (node.IsSequence()) {
    for (const YAML::Node& item : node) {
      if (!item.IsScalar()) throw InputError(path + ": " + where + ": expected numbers, found a nested structure");
      tokens.push_back(Trim(item.Scalar()));
    }
  } else {
    throw InputError(path + ": " + where + ": expected a list of numbers");
  }
  std::vector<double> numbers;
  for (const std::string& t : tokens) {
    double v = 0;
    switch (ParseNumber(t, &v)) {
      case NumberParse::kOk: numbers.push_back(v); break;
      case NumberParse::kNotFinite:
        throw InputError(path + ": " + where + ": non-finite value '" + t + "' (NaN, infinity or out of range)");
      case NumberParse::kNotANumber:
        throw InputError(path + ": " + where + ": '" + t + "' is not a number");
    }
  }
  return numbers;
}

std::string NormalizeSpaces(const std::string& s) {
  std::string out;
  for (const std::string& w : SplitWhitespace(s)) out += (out.empty() ? "" : " ") + w;
  return out;
}

// Rows "λ v1 [v2]" of a `tabulated ...` entry: λ in µm → nm, strictly ascending.
void ParseYamlTable(const std::string& data, std::size_t columns, const std::string& path,
                    const std::string& entry_name, std::vector<double>* lambda_nm,
                    std::vector<std::vector<double>>* values) {
  values->assign(columns - 1, {});
  std::size_t row = 0;
  for (const std::string& line : SplitLines(data)) {
    const std::vector<std::string> tokens = SplitWhitespace(line);
    if (tokens.empty()) continue;
    ++row;
    const std::string where = entry_name + ", data row " + std::to_string(row);
    if (tokens.size() != columns)
      throw InputError(path + ": " + where + ": expected " + std::to_string(columns) + " numbers (" +
                       (columns == 3 ? "wavelength_um n k" : "wavelength_um value") + "), got " +
                       std::to_string(tokens.size()) + " in '" + Trim(line) + "'");
    std::vector<double> v(columns);
    for (std::size_t c = 0; c < columns; ++c) {
      switch (ParseNumber(tokens[c], &v[c])) {
        case NumberParse::kOk: break;
        case NumberParse::kNotFinite:
          throw InputError(path + ": " + where + ": non-finite value '" + tokens[c] + "' (NaN, infinity or out of range)");
        case NumberParse::kNotANumber:
          throw InputError(path + ": " + where + ": '" + tokens[c] + "' is not a number");
      }
    }
    if (!(v[0] > 0))
      throw InputError(path + ": " + where + ": wavelength " + tokens[0] + " um must be > 0");
    const double x_nm = v[0] * kNmPerUm;
    if (!lambda_nm->empty() && !(x_nm > lambda_nm->back()))
      throw InputError(path + ": " + where + ": wavelength " + tokens[0] +
                       " um does not exceed the previous row's " + FormatNumber(lambda_nm->back() / kNmPerUm) +
                       " um (wavelengths must be strictly ascending)");
    lambda_nm->push_back(x_nm);
    for (std::size_t c = 1; c < columns; ++c) (*values)[c - 1].push_back(v[c]);
  }
  if (row == 0) throw InputError(path + ": " + entry_name + ": the data block has no rows");
}

std::shared_ptr<const Material> ParseRefractiveIndexInfoYaml(const std::string& path, const std::string& bytes) {
  YAML::Node root;
  try {
    root = YAML::Load(bytes);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ": not valid YAML: " + e.msg + " (line " + std::to_string(e.mark.line + 1) +
                     ", column " + std::to_string(e.mark.column + 1) + ")");
  }
  if (!root.IsMap())
    throw InputError(path + ": not a refractiveindex.info data file (expected a YAML mapping with a DATA list)");
  const YAML::Node data = root["DATA"];
  if (!data) throw InputError(path + ": no DATA key (expected a refractiveindex.info data file)");
  if (!data.IsSequence() || data.size() == 0)
    throw InputError(path + ": DATA must be a non-empty list of entries with a 'type'");

  std::optional<IndexPart> n_part, k_part;
  const auto set_part = [&](std::optional<IndexPart>* slot, IndexPart part, const char* quantity,
                            const std::string& entry_name) {
    if (*slot)
      throw InputError(path + ": " + entry_name + " (" + part.what + ") gives " + quantity +
                       " a second time (already from " + (*slot)->what + ")");
    *slot = std::move(part);
  };

  for (std::size_t e = 0; e < data.size(); ++e) {
    const YAML::Node entry = data[e];
    const std::string entry_name = "DATA entry " + std::to_string(e + 1);
    if (!entry.IsMap() || !entry["type"] || !entry["type"].IsScalar())
      throw InputError(path + ": " + entry_name + ": expected a mapping with a 'type' key");
    const std::string type = NormalizeSpaces(entry["type"].Scalar());

    if (type == "tabulated nk" || type == "tabulated n" || type == "tabulated k") {
      const YAML::Node table = entry["data"];
      if (!table || !table.IsScalar())
        throw InputError(path + ": " + entry_name + " (" + type + "): missing 'data' block");
      const std::size_t columns = type == "tabulated nk" ? 3 : 2;
      std::vector<double> lambda_nm;
      std::vector<std::vector<double>> values;
      ParseYamlTable(table.Scalar(), columns, path, entry_name + " (" + type + ")", &lambda_nm, &values);
      if (type == "tabulated nk") {
        set_part(&n_part, TabulatedPart(type, lambda_nm, values[0], path + " (n)"), "n", entry_name);
        set_part(&k_part, TabulatedPart(type, lambda_nm, values[1], path + " (k)"), "k", entry_name);
      } else if (type == "tabulated n") {
        set_part(&n_part, TabulatedPart(type, lambda_nm, values[0], path + " (n)"), "n", entry_name);
      } else {
        set_part(&k_part, TabulatedPart(type, lambda_nm, values[0], path + " (k)"), "k", entry_name);
      }
      continue;
    }

    int formula = 0;
    if (type.size() == 9 && type.compare(0, 8, "formula ") == 0 && type[8] >= '1' && type[8] <= '5')
      formula = type[8] - '0';
    if (formula == 0)
      throw InputError(path + ": " + entry_name + ": unsupported type '" + type +
                       "' (supported: tabulated nk, tabulated n, tabulated k, formula 1 to formula 5)");
    const std::string where = entry_name + " (" + type + ")";
    if (!entry["coefficients"]) throw InputError(path + ": " + where + ": missing 'coefficients'");
    if (!entry["wavelength_range"]) throw InputError(path + ": " + where + ": missing 'wavelength_range'");
    std::vector<double> coefficients = YamlNumbers(entry["coefficients"], path, where + " coefficients");
    const std::vector<double> range_um = YamlNumbers(entry["wavelength_range"], path, where + " wavelength_range");
    if (coefficients.empty() || coefficients.size() > MaxFormulaCoefficients(formula))
      throw InputError(path + ": " + where + ": expected 1 to " +
                       std::to_string(MaxFormulaCoefficients(formula)) + " coefficients, got " +
                       std::to_string(coefficients.size()));
    if (range_um.size() != 2 || !(range_um[0] > 0) || !(range_um[1] > range_um[0]))
      throw InputError(path + ": " + where + ": wavelength_range must be two numbers 0 < min < max (um)");
    set_part(&n_part, FormulaPart(path, entry_name, formula, std::move(coefficients), range_um[0], range_um[1]),
             "n", entry_name);
  }
  if (!n_part) throw InputError(path + ": DATA gives no n (only a tabulated k entry)");
  return std::make_shared<FileMaterial>(path, Fnv1a64Hex(bytes), std::move(*n_part), std::move(k_part));
}

// Splits a CSV line on ',' keeping empty fields ("360,," → {"360", "", ""}).
std::vector<std::string> SplitCsvFields(const std::string& line) {
  std::vector<std::string> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(Trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

struct CsvRow {
  std::size_t line = 0;
  double lambda_nm = 0;
  std::optional<double> n, k;
};

std::shared_ptr<const Material> ParseNkCsv(const std::string& path, const std::string& bytes) {
  std::vector<std::string> lines = SplitLines(bytes);
  if (!lines.empty() && lines[0].compare(0, 3, "\xEF\xBB\xBF") == 0) lines[0].erase(0, 3);  // UTF-8 BOM

  std::size_t i = 0;
  while (i < lines.size() && Trim(lines[i]).empty()) ++i;
  if (i == lines.size()) throw InputError(path + ": empty file (expected the header 'wavelength_nm,n,k')");
  const std::vector<std::string> header = SplitCsvFields(lines[i]);
  if (header != std::vector<std::string>{"wavelength_nm", "n", "k"})
    throw InputError(path + ": line " + std::to_string(i + 1) + ": expected the header 'wavelength_nm,n,k', got '" +
                     Trim(lines[i]) + "'");

  std::vector<CsvRow> rows;
  for (++i; i < lines.size(); ++i) {
    if (Trim(lines[i]).empty()) continue;
    const std::string where = path + ": line " + std::to_string(i + 1);
    const std::vector<std::string> fields = SplitCsvFields(lines[i]);
    if (fields.size() != 3)
      throw InputError(where + ": expected 3 comma-separated fields (wavelength_nm,n,k), got " +
                       std::to_string(fields.size()));
    CsvRow row;
    row.line = i + 1;
    const char* names[3] = {"wavelength_nm", "n", "k"};
    std::array<std::optional<double>, 3> v;
    for (std::size_t c = 0; c < 3; ++c) {
      if (fields[c].empty()) continue;
      double x = 0;
      switch (ParseNumber(fields[c], &x)) {
        case NumberParse::kOk: v[c] = x; break;
        case NumberParse::kNotFinite:
          throw InputError(where + ": " + names[c] + " is '" + fields[c] + "' (NaN, infinity or out-of-range values are not allowed)");
        case NumberParse::kNotANumber:
          throw InputError(where + ": " + names[c] + " '" + fields[c] + "' is not a number");
      }
    }
    if (!v[0]) throw InputError(where + ": the wavelength_nm field is empty");
    if (!(*v[0] > 0)) throw InputError(where + ": wavelength " + fields[0] + " nm must be > 0");
    if (!rows.empty() && !(*v[0] > rows.back().lambda_nm))
      throw InputError(where + ": wavelength " + fields[0] + " nm does not exceed the previous row's " +
                       FormatNumber(rows.back().lambda_nm) + " nm (wavelengths must be strictly ascending)");
    row.lambda_nm = *v[0];
    row.n = v[1];
    row.k = v[2];
    rows.push_back(row);
  }
  if (rows.empty()) throw InputError(path + ": no data rows after the header");

  // Partial-column rule: see the comment at the top of this file.
  const bool n_only = std::none_of(rows.begin(), rows.end(), [](const CsvRow& r) { return r.k.has_value(); });
  const auto usable = [n_only](const CsvRow& r) { return r.n.has_value() && (n_only || r.k.has_value()); };
  const auto first = std::find_if(rows.begin(), rows.end(), usable);
  if (first == rows.end())
    throw InputError(path + (n_only ? ": no row has an n value" : ": no row has both n and k"));
  const auto last_rev = std::find_if(rows.rbegin(), rows.rend(), usable);
  const auto last = std::prev(last_rev.base());
  const auto hole = std::find_if_not(first, last, usable);
  if (hole != last)
    throw InputError(path + ": line " + std::to_string(hole->line) + " (" + FormatNumber(hole->lambda_nm) +
                     " nm) lacks " + (hole->n ? "k" : "n") + " between complete rows at lines " +
                     std::to_string(first->line) + " and " + std::to_string(last->line) +
                     " (complete rows must form one contiguous block)");

  std::vector<double> lambda_nm, n, k;
  for (auto it = first; it != std::next(last); ++it) {
    lambda_nm.push_back(it->lambda_nm);
    n.push_back(*it->n);
    if (!n_only) k.push_back(*it->k);
  }
  IndexPart n_part = TabulatedPart("CSV n", lambda_nm, std::move(n), path + " (n)");
  std::optional<IndexPart> k_part;
  if (!n_only) k_part = TabulatedPart("CSV k", std::move(lambda_nm), std::move(k), path + " (k)");
  return std::make_shared<FileMaterial>(path, Fnv1a64Hex(bytes), std::move(n_part), std::move(k_part));
}

std::string LowercaseExtension(const std::string& spec) {
  std::string ext = std::filesystem::path(spec).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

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

std::vector<std::string> BuiltinMaterialNames() {
  std::vector<std::string> names;
  for (const BuiltinEntry& e : BuiltinTable()) names.emplace_back(e.name);
  return names;
}

std::shared_ptr<const Material> MaterialFromSpec(const std::string& spec, const std::string& option) {
  for (const BuiltinEntry& e : BuiltinTable())
    if (spec == e.name) return std::make_shared<BuiltinFormulaMaterial>(e.name, e.fn, e.min_nm, e.max_nm);

  const std::string ext = LowercaseExtension(spec);
  const bool yaml = ext == ".yml" || ext == ".yaml";
  if (!yaml && ext != ".csv") {
    std::string names;
    for (const BuiltinEntry& e : BuiltinTable()) names += std::string(names.empty() ? "" : ", ") + e.name;
    throw InputError(option + ": unknown material '" + spec + "' (expected one of: " + names +
                     " or a .yml/.yaml/.csv path)");
  }
  std::error_code ec;
  if (!std::filesystem::exists(spec, ec))
    throw InputError(option + ": material file '" + spec + "' does not exist");
  try {
    return yaml ? LoadRefractiveIndexInfoYaml(spec) : LoadNkCsv(spec);
  } catch (const InputError& e) {
    throw InputError(option + ": " + e.what());
  }
}

std::shared_ptr<const Material> LoadRefractiveIndexInfoYaml(const std::string& path) {
  const std::string bytes = ReadFileBytes(path);
  try {
    return ParseRefractiveIndexInfoYaml(path, bytes);
  } catch (const YAML::Exception& e) {  // e.g. a conversion error deep in the tree
    throw InputError(path + ": malformed refractiveindex.info file: " + e.msg);
  }
}

std::shared_ptr<const Material> LoadNkCsv(const std::string& path) {
  return ParseNkCsv(path, ReadFileBytes(path));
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
  }
  return index;
}

std::string Fnv1a64Hex(const std::string& bytes) {
  // FNV-1a 64-bit (Fowler–Noll–Vo): offset basis 0xcbf29ce484222325, prime 2^40 + 2^8 + 0xb3.
  std::uint64_t hash = 0xcbf29ce484222325ULL;
  for (unsigned char c : bytes) {
    hash ^= c;
    hash *= 0x100000001b3ULL;
  }
  static const char* digits = "0123456789abcdef";
  std::string hex(16, '0');
  for (int i = 15; i >= 0; --i) {
    hex[static_cast<std::size_t>(i)] = digits[hash & 0xf];
    hash >>= 4;
  }
  return hex;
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
