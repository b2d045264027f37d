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

bool FacetFilmModel::IsTrapped(std::size_t i, double theta_m_rad) const {
  // The substrate-reflected ray climbs at 2|θm| in the film and escapes
  // through the flat top only while n1 sin 2|θm| < n0 (docs/model.md §2.3).
  return N1_[i].real() * std::sin(2.0 * std::abs(theta_m_rad)) >= config_.ambient_index;
}

bool FacetFilmModel::IsBeyondCutoff(double theta_m_rad) const {
  // The same test as IsTrapped at the largest film index, so that a node is
  // flagged exactly when some wavelength is trapped (at |θm| = θmax the
  // product rounds to n0 and the first wavelength is already trapped).
  return max_n1_ * std::sin(2.0 * std::abs(theta_m_rad)) >= config_.ambient_index;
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
  c.phase_rate.resize(n);
  c.r01s.resize(n);
  c.r12s.resize(n);
  c.r01p.resize(n);
  c.r12p.resize(n);
  const double theta1 = std::abs(theta_m_rad);
  const ComplexIndex N0 = config_.ambient_index;
  for (std::size_t i = 0; i < n; ++i) {
    c.trapped[i] = IsTrapped(i, theta_m_rad) ? 1 : 0;
    c.any_trapped = c.any_trapped || c.trapped[i];
    const Complex s = N1_[i] * std::sin(theta1);
    const Complex q0 = NormalComponent(N0, s), q1 = NormalComponent(N1_[i], s), q2 = NormalComponent(N2_[i], s);
    // e^{2iβ} with β = 2π q1 D / λ  →  exp((4π i q1 / λ) · D).
    c.phase_rate[i] = Complex(0, 4.0 * kPi) * q1 / lambda_nm_[i];
    c.r01s[i] = FresnelRs(N0, q0, N1_[i], q1);
    c.r12s[i] = FresnelRs(N1_[i], q1, N2_[i], q2);
    c.r01p[i] = FresnelRp(N0, q0, N1_[i], q1);
    c.r12p[i] = FresnelRp(N1_[i], q1, N2_[i], q2);
  }
  return c;
}

void FacetFilmModel::ColumnReflectance(const FacetColumn& c, double D_nm, double* out) const {
  const std::size_t n = lambda_nm_.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (c.trapped[i]) {
      out[i] = 0;
      continue;
    }
    // e = e^{2iβ}; |r|² = |r01 + r12 e|² / |1 + r01 r12 e|² (Airy, no complex division).
    const Complex e = std::exp(c.phase_rate[i] * D_nm);
    const Complex ns = c.r01s[i] + c.r12s[i] * e, ds = 1.0 + c.r01s[i] * c.r12s[i] * e;
    const double Rs = std::norm(ns) / std::norm(ds);
    if (c.s_equals_p) {
      out[i] = Rs;
      continue;
    }
    const Complex np = c.r01p[i] + c.r12p[i] * e, dp = 1.0 + c.r01p[i] * c.r12p[i] * e;
    out[i] = 0.5 * (Rs + std::norm(np) / std::norm(dp));
  }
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
