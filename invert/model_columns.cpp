#include "invert/model_columns.h"

#include <omp.h>

#include <cmath>

#include "common/core/units.h"

namespace filmcolor {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

double ColumnSource::FilmIndex550(double p) {
  Select(p);
  return model_->config().film->Index(550.0).real();
}

void ColumnSource::SetThickness(double p, double d0_nm) {
  Select(p);
  if (!(d0_nm == d0_nm_)) {
    if (film_model_) {
      xyz_r_ = ExactXyz(d0_nm);  // p changes with every trial: no lattice to reuse
    } else {
      InterpolateXyz(d0_nm);
    }
    d0_nm_ = d0_nm;
  }
  const std::size_t nT = theta_m_deg_.size();
  lab_.resize(nT);
  metric_.resize(nT);
  ok_.resize(nT);
}

void ColumnSource::ColumnAt(double alpha, ColumnColours& c) {
  const Vec3& white = model_->white_xyz();
  const std::size_t nT = theta_m_deg_.size();
#pragma omp for schedule(static)
  for (std::size_t it = 0; it < nT; ++it) {
    ok_[it] = 0;
    if (std::isnan(xyz_r_[it][0])) continue;
    const double w = LobeWeight(DegToRad(theta_m_deg_[it]), alpha);
    lab_[it] = XyzToLab({w * xyz_r_[it][0], w * xyz_r_[it][1], w * xyz_r_[it][2]}, white);
    if (!(lab_[it][0] >= min_lightness_) || !std::isfinite(lab_[it][1]) || !std::isfinite(lab_[it][2])) continue;
    metric_[it] = ScreenMetricAt(lab_[it]);
    ok_[it] = 1;
  }
#pragma omp single
  {
    c = ColumnColours{};
    for (std::size_t it = 0; it < nT; ++it)
      if (ok_[it]) AddColumnNode(c, lab_[it], static_cast<std::uint32_t>(it), metric_[it]);
  }
}

std::vector<Vec3> ColumnSource::ExactXyz(double d0_nm) const {
  const double L = model_->config().facet_length_nm;
  const bool allow_trapped = model_->config().allow_trapped;
  const std::size_t nT = theta_m_deg_.size();
  std::vector<Vec3> xyz(nT, Vec3{kNaN, kNaN, kNaN});
#pragma omp parallel if (omp_get_level() == 0)
  {
    std::vector<double> R(model_->grid().size());
#pragma omp for schedule(static)
    for (std::size_t it = 0; it < nT; ++it) {
      const FacetColumn& col = prepared_[it];
      const double D_nm = LocalThicknessFromTanNm(d0_nm, col.tan_theta_m, L);  // paper eq. 1
      if (D_nm < 0 || (col.beyond_cutoff && !allow_trapped)) continue;
      model_->ColumnReflectance(col, D_nm, R.data());
      xyz[it] = model_->ReflectanceToXyzScaled(R.data(), 1.0);
    }
  }
  return xyz;
}

void ColumnSource::InterpolateXyz(double d0_nm) {
  const double u = d0_nm / kLatticeNm;
  const long k0 = static_cast<long>(std::floor(u));
  const double t = u - static_cast<double>(k0);
  // Lagrange weights at nodes k0−1, k0, k0+1, k0+2.
  const double w[4] = {-t * (t - 1) * (t - 2) / 6, (t + 1) * (t - 1) * (t - 2) / 2, -(t + 1) * t * (t - 2) / 2,
                       (t + 1) * t * (t - 1) / 6};
  const std::vector<Vec3>* nodes[4];
  for (int m = 0; m < 4; ++m) {
    const long k = k0 - 1 + m;
    auto it = lattice_.find(k);
    if (it == lattice_.end()) it = lattice_.emplace(k, ExactXyz(static_cast<double>(k) * kLatticeNm)).first;
    nodes[m] = &it->second;
  }
  const std::size_t nT = theta_m_deg_.size();
  xyz_r_.assign(nT, Vec3{kNaN, kNaN, kNaN});
  std::vector<std::size_t> exact;
  for (std::size_t it = 0; it < nT; ++it) {
    bool all = true;
    for (int m = 0; m < 4; ++m) all = all && !std::isnan((*nodes[m])[it][0]);
    if (!all) {
      exact.push_back(it);
      continue;
    }
    for (int c = 0; c < 3; ++c)
      xyz_r_[it][c] = w[0] * (*nodes[0])[it][c] + w[1] * (*nodes[1])[it][c] + w[2] * (*nodes[2])[it][c] +
                      w[3] * (*nodes[3])[it][c];
  }
  if (!exact.empty()) {
    const std::vector<Vec3> e = ExactXyz(d0_nm);
    for (std::size_t it : exact) xyz_r_[it] = e[it];
  }
}

void ColumnSource::Select(double p) {
  if (model_ && p == p_) return;
  if (film_model_) {
    FacetModelConfig c = base_.config();
    c.film = FilmVariant(c.film, *film_model_, p, c.ambient_index);
    owned_ = std::make_unique<FacetFilmModel>(c, cie_);
    model_ = owned_.get();
  } else {
    model_ = &base_;
  }
  prepared_.resize(theta_m_deg_.size());
#pragma omp parallel for schedule(static) if (omp_get_level() == 0)
  for (std::size_t it = 0; it < theta_m_deg_.size(); ++it)
    prepared_[it] = model_->PrepareColumn(DegToRad(theta_m_deg_[it]));
  lattice_.clear();
  p_ = p;
  d0_nm_ = kNaN;
}

ColumnColours ColumnSource::Column(double p, double d0_nm, double alpha) {
  SetThickness(p, d0_nm);
  ColumnColours c;
#pragma omp parallel
  ColumnAt(alpha, c);
  return c;
}

}  // namespace filmcolor
