// The microfacet thin-film model of the paper (docs/model.md §2): a flat TiO2 top
// surface over V-groove substrate facets, seen by a coaxial microscope.
//
//   D = D0 + L · tan θm                          (paper eq. 1)
//   θ1 = |θm| inside the film                    (coaxial ray, flat top)
//   escape while n1(λ) sin(2|θm|) < n0; θmax = ½ asin(n0 / max_λ n1(λ))
//   R(λ) = Airy(N0, N1(λ), N2(λ); s = N1 sin θ1, D)
//   w(θm, α) = cos(θm)^α                          (Neumann–Neumann lobe, coaxial)
//   XYZ = w · Σ R(λ) W(λ),  Lab relative to the same white (docs/model.md §2.7–8)
//
// Separability: R depends on (D0, θm) only; α only scales XYZ.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/colour/cie_data.h"
#include "common/colour/colour.h"
#include "common/optics/material.h"
#include "common/optics/thin_film.h"

namespace filmcolor {

// ---- Paper eq. 1, D = D0 + L · tan θm (docs/model.md §2.1), and its inverses.
// D local film thickness on the facet (nm), D0 macro thickness (nm), L facet
// length (nm, ≥ 0), θm facet tilt (radians, |θm| < π/2).  Every use of eq. 1
// goes through these four functions.

// Local film thickness on a facet from tan θm, D = D0 + L tan θm (nm), for
// loops over D0 at one θm that hold the tangent (FacetColumn::tan_theta_m).
inline double LocalThicknessFromTanNm(double d0_nm, double tan_theta_m, double facet_length_nm) {
  return d0_nm + facet_length_nm * tan_theta_m;
}
// Local film thickness on a facet, D = D0 + L tan θm (nm).  θm > 0 (groove
// flank) thickens the film.  Worked value: D0 = 118 nm, L = 200 nm, θm = 5°
// → D = 135.498 nm.
inline double LocalThicknessNm(double d0_nm, double theta_m_rad, double facet_length_nm) {
  return LocalThicknessFromTanNm(d0_nm, std::tan(theta_m_rad), facet_length_nm);
}

// Eq. 1 solved for the macro thickness: D0 = D − L tan θm (nm).  Worked
// value: D = 135.498 nm, L = 200 nm, θm = 5° → D0 = 118 nm.
inline double MacroThicknessNm(double D_nm, double theta_m_rad, double facet_length_nm) {
  return D_nm - facet_length_nm * std::tan(theta_m_rad);
}

// Eq. 1 solved for the facet tilt: θm = atan((D − D0) / L) in radians, in
// (−π/2, π/2); L > 0 (at L = 0 the thickness does not depend on θm).
// Worked value: D = 135.498 nm, D0 = 118 nm, L = 200 nm → θm = 5°; D = 0,
// D0 = 118 nm → −30.54°, the steepest flank a film of D0 covers.
inline double FacetTiltRad(double D_nm, double d0_nm, double facet_length_nm) {
  return std::atan((D_nm - d0_nm) / facet_length_nm);
}

// Lobe weight w(θm, α) = cos(θm)^α (docs/model.md §2.5): the isotropic
// Ashikhmin–Shirley lobe as used by Neumann & Neumann, coaxial light and view,
// with (α+1)/(8π) folded into the camera gain.  w(0, α) = 1; α = 0 → 1.
double LobeWeight(double theta_m_rad, double alpha);

// Escape cutoff θmax = ½ asin(n0 / max n1) in radians (docs/model.md §2.3); for
// max n1 ≤ n0 nothing is trapped and π/4 is returned.
double EscapeCutoffRad(double n0, double max_n1);

struct FacetModelConfig {
  std::shared_ptr<const Material> film;       // N1(λ)
  std::shared_ptr<const Material> substrate;  // N2(λ)
  double ambient_index = 1.0;                 // N0 (real)
  double facet_length_nm = 200.0;             // L
  WavelengthGrid grid;                        // spectral sampling
  // Nodes with |θm| > θmax: false → flagged invalid; true → computed with
  // R(λ) = 0 at each trapped wavelength and kept valid (docs/model.md §2.3).
  bool allow_trapped = false;
};
// The quantities FacetFilmModel's constructor checks (n0 ≥ 1 and L ≥ 0,
// finite), as its QuantityErrors name them (common/core/errors.h).
inline constexpr char kAmbientIndexQuantity[] = "ambient index n0";
inline constexpr char kFacetLengthQuantity[] = "facet length L";

// The toolkit's default model, the one `lutgen` uses without options:
// Bodurov 2016 TiO2 on Rakić 1998 Lorentz–Drude Ti, in air, L = 200 nm, on
// `grid` (380–780 nm at 5 nm by default).
FacetModelConfig DefaultFacetModelConfig(const WavelengthGrid& grid = WavelengthGrid::Make(380, 5, 780));

// Per-θm quantities that do not depend on D (docs/model.md §2.4 "The fast
// path"): the trapping mask, the phase rate and the Airy terms of both
// polarisations, one entry per wavelength, stored as structure of arrays so
// that loops over λ vectorise.  Lets a generator evaluate a whole θm column
// of D0 values with one complex exponential (ColumnReflectance) or one
// complex product (ColumnSweep) per wavelength.
struct FacetColumn {
  double theta_m_rad = 0;
  double tan_theta_m = 0;
  bool beyond_cutoff = false;
  bool any_trapped = false;
  bool s_equals_p = false;            // normal incidence: one polarisation suffices
  std::vector<std::uint8_t> trapped;  // per λ
  // e^{2iβ} = exp(phase_rate · D) with phase_rate = 4π i q1 / λ (per nm), per λ.
  std::vector<double> phase_rate_re, phase_rate_im;
  // |r|² terms per polarisation; trapped wavelengths are dark (R = 0).
  AiryPhasorExpansion s, p;

  // e^{2iβ} = exp(phase_rate · D) at wavelength i, thickness D (nm), exactly.
  void Phasor(std::size_t i, double D_nm, double* e_re, double* e_im) const;
  // Unpolarised R(λ) = (|r_s|² + |r_p|²) / 2 at every wavelength from the
  // phasors e = e_re + i e_im (docs/model.md §2.4), as ½ (N_s D_p + N_p D_s) /
  // (D_s D_p): one division per wavelength, vectorised over λ.
  void ReflectanceFromPhasors(const double* e_re, const double* e_im, double* out) const;
};

// Reflectance spectra of one prepared column at equally spaced local
// thicknesses D_k = D_seek + k·ΔD (a table's uniform D0 axis at one θm, by
// paper eq. 1), with e^{2iβ} advanced by the phasor recurrence
//   e(D + ΔD) = e(D) · exp(4π i q1 ΔD / λ)
// (one complex product per wavelength instead of an exponential) and
// re-seeded exactly, e = exp(4π i q1 D / λ), every kReseedSteps steps.  Each
// product adds at most about 3.6e-16 relative error to e (the complex
// product's √5·2⁻⁵³ plus the step factor's own rounding, ≤ 1 ulp); the
// re-seed bounds the sum to 64 · 3.6e-16 ≈ 2e-14, whatever the axis length, so R(λ)
// agrees with ColumnReflectance to rounding (tests/test_facet_model.cpp,
// 2001 steps).  Holds a pointer to `column`, which must outlive it.
class ColumnSweep {
 public:
  static constexpr std::size_t kReseedSteps = 64;
  // ΔD in nm, ≥ 0 (for D ≥ 0 an absorbing film only damps e).
  ColumnSweep(const FacetColumn& column, double D_step_nm);
  // Starts the sweep at thickness D (nm, ≥ 0), seeding e exactly.
  void Seek(double D_nm);
  // Thickness of the next spectrum, D_seek + k·ΔD (nm).
  double D_nm() const { return seek_D_nm_ + static_cast<double>(steps_) * D_step_nm_; }
  // R(λ) at D_nm() into `out` (grid size entries), then one step on.
  void Next(double* out);

 private:
  void Seed(double D_nm);
  const FacetColumn* column_;
  double D_step_nm_;
  double seek_D_nm_ = 0;
  std::size_t steps_ = 0, steps_since_seed_ = 0;  // since Seek, since the last exact seed
  std::vector<double> e_re_, e_im_;        // e^{2iβ} at D_nm(), per λ
  std::vector<double> step_re_, step_im_;  // exp(4π i q1 ΔD / λ), per λ
};

class FacetFilmModel {
 public:
  FacetFilmModel(FacetModelConfig config, const CieData& cie);

  const FacetModelConfig& config() const { return config_; }
  const WavelengthGrid& grid() const { return config_.grid; }
  const ColorimetricWeights& weights() const { return weights_; }
  const Vec3& white_xyz() const { return white_; }
  const std::vector<ComplexIndex>& film_index() const { return N1_; }
  const std::vector<ComplexIndex>& substrate_index() const { return N2_; }
  double max_film_n() const { return max_n1_; }
  double cutoff_rad() const { return cutoff_rad_; }

  // Whether wavelength i is trapped at tilt θm: n1 sin 2|θm| ≥ n0.
  bool IsTrapped(std::size_t i, double theta_m_rad) const;
  // Whether any wavelength is trapped: max n1 · sin 2|θm| ≥ n0 (|θm| ≥ θmax).
  bool IsBeyondCutoff(double theta_m_rad) const;

  // Reference evaluation, wavelength by wavelength through
  // AiryFilmAmplitudes: R(λ) for local thickness D (nm) at tilt θm.
  // Trapped wavelengths give R = 0.  `out` has grid().size() entries.
  void Reflectance(double D_nm, double theta_m_rad, double* out) const;

  // Fast path: the same numbers (to rounding) from a prepared column, one
  // exponential per wavelength; ColumnSweep replaces it by a product along D.
  FacetColumn PrepareColumn(double theta_m_rad) const;
  void ColumnReflectance(const FacetColumn& column, double D_nm, double* out) const;

  // The paper's "principle model" (§2.4 of the paper, Fig. 2.5): a parallel
  // film lit from the ambient at incidence θ0 (s = N0 sin θ0), no facets, no
  // lobe.  R(λ) for thickness D.
  void PrincipleReflectance(double D_nm, double theta0_rad, double* out) const;

  // XYZ (0–100) of a reflectance spectrum scaled by the lobe weight w.
  Vec3 ReflectanceToXyzScaled(const double* R, double w) const;

  struct NodeColour {
    Vec3 xyz{}, lab{};
    double D_nm = 0;
    bool negative_thickness = false, beyond_cutoff = false, partly_trapped = false;
  };
  // The whole forward model for one node (D0, θm, α), the straightforward
  // way: thickness, reflectance, weight, XYZ, Lab.  Negative thickness gives
  // xyz = lab = 0 and the flag.
  NodeColour EvaluateNode(double d0_nm, double theta_m_rad, double alpha) const;

 private:
  FacetModelConfig config_;
  ColorimetricWeights weights_;
  Vec3 white_{};
  std::vector<ComplexIndex> N1_, N2_;
  std::vector<double> lambda_nm_;
  double max_n1_ = 0, cutoff_rad_ = 0;
};

}  // namespace filmcolor
