#include "common/optics/facet_model.h"

#include <algorithm>
#include <cmath>

#include "common/core/errors.h"
#include "common/core/units.h"

namespace filmcolor {

FacetModelConfig DefaultFacetModelConfig(const WavelengthGrid& grid) {
  FacetModelConfig c;
  c.film = BuiltinMaterial("TiO2-Bodurov2016");
  c.substrate = BuiltinMaterial("Ti-Rakic1998-LD");
  c.grid = grid;
  return c;
}

double LobeWeight(double theta_m_rad, double alpha) {
  // w = cos(θm)^α; pow(c, 0) = 1 covers α = 0 and underflow to 0 is harmless.
  return std::pow(std::cos(theta_m_rad), alpha);
}

double EscapeCutoffRad(double n0, double max_n1) {
  if (max_n1 <= n0) return kPi / 4;
  return 0.5 * std::asin(n0 / max_n1);
}

FacetFilmModel::FacetFilmModel(FacetModelConfig config, const CieData& cie) : config_(std::move(config)) {
  FILMCOLOR_CHECK(config_.film != nullptr);
  FILMCOLOR_CHECK(config_.substrate != nullptr);
  if (!(config_.ambient_index >= 1.0) || !std::isfinite(config_.ambient_index))
    throw QuantityError(kAmbientIndexQuantity,
                        "expected a finite real index >= 1, got " + std::to_string(config_.ambient_index));
  if (!(config_.facet_length_nm >= 0) || !std::isfinite(config_.facet_length_nm))
    throw QuantityError(kFacetLengthQuantity,
                        "expected a finite length >= 0 nm, got " + std::to_string(config_.facet_length_nm));
  weights_ = MakeColorimetricWeights(cie, config_.grid);
  white_ = {weights_.white_xyz[0], weights_.white_xyz[1], weights_.white_xyz[2]};
  N1_ = SampleIndex(*config_.film, config_.grid);
  N2_ = SampleIndex(*config_.substrate, config_.grid);
  lambda_nm_ = config_.grid.Wavelengths();
  for (const ComplexIndex& n : N1_) max_n1_ = std::max(max_n1_, n.real());
  cutoff_rad_ = EscapeCutoffRad(config_.ambient_index, max_n1_);
}

namespace {

// The substrate-reflected ray climbs at 2|θm| in the film and escapes
// through the flat top only while 2|θm| < 90° and n1 sin 2|θm| < n0
// (docs/model.md §2.3).  Past 45° the sine falls again, but the ray then
// heads back into the metal: trapped whatever the index.
bool Trapped(double n1, double n0, double theta_m_rad) {
  const double climb_rad = 2.0 * std::abs(theta_m_rad);
  return climb_rad >= kPi / 2 || n1 * std::sin(climb_rad) >= n0;
}

}  // namespace

bool FacetFilmModel::IsTrapped(std::size_t i, double theta_m_rad) const {
  return Trapped(N1_[i].real(), config_.ambient_index, theta_m_rad);
}

bool FacetFilmModel::IsBeyondCutoff(double theta_m_rad) const {
  // The same test as IsTrapped at the largest film index, so that a node is
  // flagged exactly when some wavelength is trapped (at |θm| = θmax the
  // product rounds to n0 and the first wavelength is already trapped).
  return Trapped(max_n1_, config_.ambient_index, theta_m_rad);
}

void FacetFilmModel::Reflectance(double D_nm, double theta_m_rad, double* out) const {
  const double theta1 = std::abs(theta_m_rad);
  for (std::size_t i = 0; i < lambda_nm_.size(); ++i) {
    if (IsTrapped(i, theta_m_rad)) {
      out[i] = 0;
      continue;
    }
    const Complex s = N1_[i] * std::sin(theta1);  // Snell's invariant from the film angle
    out[i] = AiryFilmAmplitudes(config_.ambient_index, N1_[i], N2_[i], s, D_nm, lambda_nm_[i]).R();
  }
}

FacetColumn FacetFilmModel::PrepareColumn(double theta_m_rad) const {
  FacetColumn c;
  const std::size_t n = lambda_nm_.size();
  c.theta_m_rad = theta_m_rad;
  c.tan_theta_m = std::tan(theta_m_rad);
  c.beyond_cutoff = IsBeyondCutoff(theta_m_rad);
  c.s_equals_p = theta_m_rad == 0;
  c.trapped.assign(n, 0);
  c.phase_rate_re.resize(n);
  c.phase_rate_im.resize(n);
  c.s.Resize(n);
  c.p.Resize(n);
  const double theta1 = std::abs(theta_m_rad);
  const ComplexIndex N0 = config_.ambient_index;
  for (std::size_t i = 0; i < n; ++i) {
    c.trapped[i] = IsTrapped(i, theta_m_rad) ? 1 : 0;
    c.any_trapped = c.any_trapped || c.trapped[i];
    const Complex s = N1_[i] * std::sin(theta1);  // Snell's invariant from the film angle (§2.2)
    const Complex q0 = NormalComponent(N0, s), q1 = NormalComponent(N1_[i], s), q2 = NormalComponent(N2_[i], s);
    // e^{2iβ} with β = 2π q1 D / λ  →  exp((4π i q1 / λ) · D)  (§2.4).
    const Complex rate = Complex(0, 4.0 * kPi) * q1 / lambda_nm_[i];
    c.phase_rate_re[i] = rate.real();
    c.phase_rate_im[i] = rate.imag();
    if (c.trapped[i]) {  // trapped light leaves nothing (§2.3)
      c.s.SetDark(i);
      c.p.SetDark(i);
      continue;
    }
    c.s.Set(i, FresnelRs(N0, q0, N1_[i], q1), FresnelRs(N1_[i], q1, N2_[i], q2));
    c.p.Set(i, FresnelRp(N0, q0, N1_[i], q1), FresnelRp(N1_[i], q1, N2_[i], q2));
  }
  return c;
}

void FacetColumn::Phasor(std::size_t i, double D_nm, double* e_re, double* e_im) const {
  // exp(a + ib) = e^a (cos b + i sin b) with a + ib = phase_rate · D.
  const double magnitude = std::exp(phase_rate_re[i] * D_nm), angle = phase_rate_im[i] * D_nm;
  *e_re = magnitude * std::cos(angle);
  *e_im = magnitude * std::sin(angle);
}

void FacetColumn::ReflectanceFromPhasors(const double* e_re, const double* e_im, double* out) const {
  const AiryPhasorTerms ts = s.Terms(), tp = p.Terms();
  const std::size_t n = phase_rate_re.size();
  if (s_equals_p) {  // normal incidence: |r_p| = |r_s|
#pragma omp simd
    for (std::size_t i = 0; i < n; ++i) {
      const double e_sq = e_re[i] * e_re[i] + e_im[i] * e_im[i];
      out[i] = ts.Numerator(i, e_re[i], e_im[i], e_sq) / ts.Denominator(i, e_re[i], e_im[i], e_sq);
    }
    return;
  }
#pragma omp simd
  for (std::size_t i = 0; i < n; ++i) {
    const double e_sq = e_re[i] * e_re[i] + e_im[i] * e_im[i];
    const double num_s = ts.Numerator(i, e_re[i], e_im[i], e_sq), den_s = ts.Denominator(i, e_re[i], e_im[i], e_sq);
    const double num_p = tp.Numerator(i, e_re[i], e_im[i], e_sq), den_p = tp.Denominator(i, e_re[i], e_im[i], e_sq);
    out[i] = 0.5 * (num_s * den_p + num_p * den_s) / (den_s * den_p);
  }
}

void FacetFilmModel::ColumnReflectance(const FacetColumn& c, double D_nm, double* out) const {
  const std::size_t n = lambda_nm_.size();
  std::vector<double> e_re(n), e_im(n);
  for (std::size_t i = 0; i < n; ++i) c.Phasor(i, D_nm, &e_re[i], &e_im[i]);
  c.ReflectanceFromPhasors(e_re.data(), e_im.data(), out);
}

ColumnSweep::ColumnSweep(const FacetColumn& column, double D_step_nm)
    : column_(&column), D_step_nm_(D_step_nm) {
  const std::size_t n = column.phase_rate_re.size();
  e_re_.assign(n, 1.0);
  e_im_.assign(n, 0.0);
  step_re_.resize(n);
  step_im_.resize(n);
  for (std::size_t i = 0; i < n; ++i) column.Phasor(i, D_step_nm, &step_re_[i], &step_im_[i]);
}

void ColumnSweep::Seek(double D_nm) {
  seek_D_nm_ = D_nm;
  steps_ = 0;
  Seed(D_nm);
}

void ColumnSweep::Seed(double D_nm) {
  steps_since_seed_ = 0;
  for (std::size_t i = 0; i < e_re_.size(); ++i) column_->Phasor(i, D_nm, &e_re_[i], &e_im_[i]);
}

void ColumnSweep::Next(double* out) {
  if (steps_since_seed_ == kReseedSteps) Seed(D_nm());  // bound the recurrence's rounding
  column_->ReflectanceFromPhasors(e_re_.data(), e_im_.data(), out);
  double* const e_re = e_re_.data();
  double* const e_im = e_im_.data();
  const double* const step_re = step_re_.data();
  const double* const step_im = step_im_.data();
#pragma omp simd
  for (std::size_t i = 0; i < e_re_.size(); ++i) {
    // e(D + ΔD) = e(D) · exp(4π i q1 ΔD / λ): the phasor recurrence along D.
    const double next_re = e_re[i] * step_re[i] - e_im[i] * step_im[i];
    e_im[i] = e_re[i] * step_im[i] + e_im[i] * step_re[i];
    e_re[i] = next_re;
  }
  ++steps_since_seed_;
  ++steps_;
}

void FacetFilmModel::PrincipleReflectance(double D_nm, double theta0_rad, double* out) const {
  const Complex s = config_.ambient_index * std::sin(theta0_rad);
  for (std::size_t i = 0; i < lambda_nm_.size(); ++i)
    out[i] = AiryFilmAmplitudes(config_.ambient_index, N1_[i], N2_[i], s, D_nm, lambda_nm_[i]).R();
}

Vec3 FacetFilmModel::ReflectanceToXyzScaled(const double* R, double w) const {
  const auto xyz = ReflectanceToXyz(weights_, R, lambda_nm_.size());
  return {w * xyz[0], w * xyz[1], w * xyz[2]};
}

FacetFilmModel::NodeColour FacetFilmModel::EvaluateNode(double d0_nm, double theta_m_rad, double alpha) const {
  NodeColour nc;
  nc.D_nm = LocalThicknessNm(d0_nm, theta_m_rad, config_.facet_length_nm);
  nc.beyond_cutoff = IsBeyondCutoff(theta_m_rad);
  if (nc.D_nm < 0) {
    nc.negative_thickness = true;
    return nc;
  }
  std::vector<double> R(lambda_nm_.size());
  Reflectance(nc.D_nm, theta_m_rad, R.data());
  for (std::size_t i = 0; i < lambda_nm_.size(); ++i) nc.partly_trapped = nc.partly_trapped || IsTrapped(i, theta_m_rad);
  nc.xyz = ReflectanceToXyzScaled(R.data(), LobeWeight(theta_m_rad, alpha));
  nc.lab = XyzToLab(nc.xyz, white_);
  return nc;
}

}  // namespace filmcolor
