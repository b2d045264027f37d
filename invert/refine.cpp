#include "invert/refine.h"

#include <cmath>
#include <limits>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "invert/golden_section.h"
#include "common/core/units.h"

namespace filmcolor {

FacetFilmModel ModelFromTable(const Table& table, const CieData& cie) {
  FacetModelConfig c;
  c.film = MaterialFromSamples(table.film.id, table.film.source_hash, table.film.wavelength_nm, table.film.n,
                               table.film.k);
  c.substrate = MaterialFromSamples(table.substrate.id, table.substrate.source_hash, table.substrate.wavelength_nm,
                                    table.substrate.n, table.substrate.k);
  c.ambient_index = table.ambient_index;
  c.facet_length_nm = table.facet_length_nm;
  c.grid = table.grid;
  const auto allow = table.number_attrs.find("allow_trapped");
  c.allow_trapped = allow != table.number_attrs.end() && allow->second != 0;
  return FacetFilmModel(c, cie);
}

RefineBox NeighbourBox(const Table& table, std::size_t d0_index, std::size_t theta_index, std::size_t alpha_index,
                       bool free_d0) {
  const TableAxes& ax = table.axes;
  RefineBox box;
  box.alpha = ax.roughness[alpha_index];
  box.d0_lo_nm = box.d0_hi_nm = ax.d0_nm[d0_index];
  if (free_d0) {
    if (d0_index > 0) box.d0_lo_nm = ax.d0_nm[d0_index - 1];
    if (d0_index + 1 < ax.nD0()) box.d0_hi_nm = ax.d0_nm[d0_index + 1];
  }
  // θm neighbours that are valid nodes (validity does not depend on D0 except
  // through D < 0, which the objective rejects).
  const auto valid = [&](std::size_t it) { return table.valid[table.NodeIndex(d0_index, it, alpha_index)] != 0; };
  box.theta_lo_deg = box.theta_hi_deg = ax.theta_m_deg[theta_index];
  if (theta_index > 0 && valid(theta_index - 1)) box.theta_lo_deg = ax.theta_m_deg[theta_index - 1];
  if (theta_index + 1 < ax.nTheta() && valid(theta_index + 1)) box.theta_hi_deg = ax.theta_m_deg[theta_index + 1];
  return box;
}

double ModelDeltaE00(const FacetFilmModel& model, double d0_nm, double theta_m_deg, double alpha, const Vec3& lab,
                     std::vector<double>& scratch) {
  const double theta = DegToRad(theta_m_deg);
  const double D = LocalThicknessNm(d0_nm, theta, model.config().facet_length_nm);
  if (!(D >= 0)) return std::numeric_limits<double>::infinity();
  scratch.resize(model.grid().size());
  model.Reflectance(D, theta, scratch.data());
  const Vec3 xyz = model.ReflectanceToXyzScaled(scratch.data(), LobeWeight(theta, alpha));
  return DeltaE2000(lab, XyzToLab(xyz, model.white_xyz()));
}

RefinedAnswer RefineInBox(const FacetFilmModel& model, const RefineBox& box, double start_d0_nm,
                          double start_theta_deg, double start_delta_e00, const Vec3& lab) {
  constexpr double kThetaTolDeg = 1e-4, kThicknessTolNm = 1e-3, kCycleGain = 1e-4;
  constexpr int kMaxCycles = 4;
  std::vector<double> scratch;
  RefinedAnswer best{start_d0_nm, start_theta_deg, start_delta_e00, false, 0};
  const double L = model.config().facet_length_nm;
  int evals = 0;
  const auto at = [&](double d0, double theta) {
    ++evals;
    return ModelDeltaE00(model, d0, theta, box.alpha, lab, scratch);
  };
  const auto try_point = [&](double d0, double theta) {
    const double f = at(d0, theta);
    if (f < best.delta_e00) best = RefinedAnswer{d0, theta, f, true, 0};
  };
  const auto theta_step = [&](double d_nm, bool d_fixed) {
    // θm with D fixed (free D0) or D0 fixed.
    double lo = box.theta_lo_deg, hi = box.theta_hi_deg;
    if (d_fixed && L > 0) {
      // The tilts at which D0 = D − L tan θm stays in [d0_lo, d0_hi] (eq. 1 for θm).
      lo = std::max(lo, RadToDeg(FacetTiltRad(d_nm, box.d0_hi_nm, L)));
      hi = std::min(hi, RadToDeg(FacetTiltRad(d_nm, box.d0_lo_nm, L)));
    }
    if (!(hi > lo)) return;
    const auto d0_of = [&](double th) { return d_fixed ? MacroThicknessNm(d_nm, DegToRad(th), L) : best.d0_nm; };
    const double th = GoldenSectionMinimum([&](double t) { return at(d0_of(t), t); }, lo, hi, kThetaTolDeg, &evals);
    try_point(d0_of(th), th);
  };
  if (!(box.d0_hi_nm > box.d0_lo_nm)) {
    theta_step(0, false);  // θm alone
  } else {
    for (int cycle = 0; cycle < kMaxCycles; ++cycle) {
      const double before = best.delta_e00;
      // D at fixed θm: D0 = D − L tan θm in [d0_lo, d0_hi], i.e. D in
      // [D(d0_lo), D(d0_hi)] by eq. 1.
      const double theta_now = best.theta_m_deg;
      // Along D at fixed θm the Fresnel coefficients are fixed: one prepared
      // column (FacetFilmModel's fast path) serves the whole search.
      const FacetColumn column = model.PrepareColumn(DegToRad(theta_now));
      const double w = LobeWeight(DegToRad(theta_now), box.alpha);
      const auto along_d = [&](double dd) {
        ++evals;
        if (!(dd >= 0)) return std::numeric_limits<double>::infinity();
        scratch.resize(model.grid().size());
        model.ColumnReflectance(column, dd, scratch.data());
        return DeltaE2000(lab, XyzToLab(model.ReflectanceToXyzScaled(scratch.data(), w), model.white_xyz()));
      };
      const double d = GoldenSectionMinimum(along_d, LocalThicknessNm(box.d0_lo_nm, DegToRad(theta_now), L),
                                            LocalThicknessNm(box.d0_hi_nm, DegToRad(theta_now), L), kThicknessTolNm,
                                            &evals);
      try_point(MacroThicknessNm(d, DegToRad(theta_now), L), theta_now);
      theta_step(LocalThicknessNm(best.d0_nm, DegToRad(best.theta_m_deg), L), true);
      if (before - best.delta_e00 < kCycleGain) break;
    }
  }
  best.evaluations = evals;
  return best;
}

}  // namespace filmcolor
