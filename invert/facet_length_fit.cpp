#include "invert/facet_length_fit.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/table/table_generator.h"
#include "invert/paired_stats.h"

namespace filmcolor {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// One point of the profile in L.
struct LengthPoint {
  double length_nm = 0, objective = kInf;
  JointFit fit;
  std::vector<double> residual;  // per sample colour, at this L's optimum
  bool others_at_edge = false;   // D0 or α at an end of the table's axis
};

}  // namespace

void CheckFacetLengthFitOptions(const FacetLengthFitOptions& o, double table_facet_length_nm) {
  if (!(table_facet_length_nm > 0))
    throw QuantityError(kFacetLengthFitQuantity, "the table was made at L = " + FormatNumber(table_facet_length_nm, 6) +
                                                     " nm; expected a table with L > 0 (eq. 1 needs a facet length)");
  const double lo = o.lo_nm > 0 ? o.lo_nm : 0.5 * table_facet_length_nm;
  const double hi = o.hi_nm > 0 ? o.hi_nm : 2.0 * table_facet_length_nm;
  if (!(std::isfinite(lo) && std::isfinite(hi) && lo > 0 && lo < hi))
    throw QuantityError(kFacetLengthFitQuantity, "expected a range LO:HI in nm with 0 < LO < HI, got " +
                                                     FormatNumber(lo, 6) + ":" + FormatNumber(hi, 6));
  if (o.points < 5 || o.points > 33)
    throw QuantityError(kFacetLengthFitQuantity,
                        "expected 5 to 33 grid points, got " + std::to_string(o.points));
}

FacetFilmModel WithFacetLength(const FacetFilmModel& model, const CieData& cie, double facet_length_nm) {
  FacetModelConfig c = model.config();
  c.facet_length_nm = facet_length_nm;
  return FacetFilmModel(c, cie);
}

namespace {

TableSpec SpecOf(const Table& table, double min_lightness) {
  TableSpec spec;
  spec.axes = table.axes;
  const auto ml = table.number_attrs.find("min_lightness");
  spec.min_lightness = ml != table.number_attrs.end() ? ml->second : min_lightness;
  return spec;
}

}  // namespace

Table TableAtFacetLength(const Table& table, const FacetFilmModel& model, const CieData& cie, double facet_length_nm,
                         double min_lightness) {
  return GenerateTable(WithFacetLength(model, cie, facet_length_nm), SpecOf(table, min_lightness));
}

FacetLengthFit FitFacetLength(const Table& table, const FacetFilmModel& model, const CieData& cie,
                              const FitSample& sample, const FitSample& coarse, const JointFitOptions& joint,
                              const FacetLengthFitOptions& options, std::optional<Table>* used_table) {
  const auto t0 = std::chrono::steady_clock::now();
  const double assumed = table.facet_length_nm;
  CheckFacetLengthFitOptions(options, assumed);
  FILMCOLOR_CHECK(!joint.fit_film_index && !joint.fit_white_balance);
  FacetLengthFit out;
  out.assumed_nm = assumed;
  out.range_lo_nm = options.lo_nm > 0 ? options.lo_nm : 0.5 * assumed;
  out.range_hi_nm = options.hi_nm > 0 ? options.hi_nm : 2.0 * assumed;
  out.interval_level = joint.interval_level;

  // The grid's fits: the optimum and its paired residuals only.
  JointFitOptions scan = joint;
  scan.resolution = false;
  scan.noise_bias_correction = false;
  scan.noise_bias_widen = false;
  const Vec3 white{table.white_xyz[0], table.white_xyz[1], table.white_xyz[2]};
  const PreparedSample prepared = PrepareSample(sample, white);
  const int threads = omp_get_max_threads();
  const TableSpec spec = SpecOf(table, joint.min_lightness);

  const auto evaluate = [&](double length_nm) {
    LengthPoint p;
    p.length_nm = length_nm;
    const bool own = length_nm == assumed;
    const FacetFilmModel m = own ? model : WithFacetLength(model, cie, length_nm);
    const Table regenerated = own ? Table{} : GenerateTable(m, spec);
    p.fit = FitJointGlobals(own ? table : regenerated, m, cie, sample, coarse, scan);
    const Table column = JointFitColumn(m, cie, p.fit, table.axes.theta_m_deg, joint.min_lightness);
    p.residual = BestResiduals(prepared, TableColumnColours(column, 0, 0), p.fit.gain, joint.screen_candidates,
                               threads)
                     .delta_e00;
    p.objective = RobustMean(p.residual, sample.weight, joint.objective, joint.trim_fraction);
    // The joint fit's own edge flags: the optimum at an axis end or its
    // interval reaching one.
    p.others_at_edge = p.fit.d0_at_edge || p.fit.roughness_at_edge;
    return p;
  };

  // The log-spaced grid with the table's L inserted where it falls inside.
  std::vector<LengthPoint> points;
  std::vector<double> grid;
  const double ratio = out.range_hi_nm / out.range_lo_nm;
  for (int k = 0; k < options.points; ++k)
    grid.push_back(out.range_lo_nm * std::pow(ratio, static_cast<double>(k) / (options.points - 1)));
  if (assumed > out.range_lo_nm && assumed < out.range_hi_nm) {
    // Replace the nearest grid value by L itself (keeps the grid's density).
    std::size_t nearest = 0;
    for (std::size_t k = 1; k < grid.size(); ++k)
      if (std::abs(std::log(grid[k] / assumed)) < std::abs(std::log(grid[nearest] / assumed))) nearest = k;
    if (nearest != 0 && nearest + 1 != grid.size()) grid[nearest] = assumed;
  }
  for (double L : grid) points.push_back(evaluate(L));

  // The parabola in log L through the lowest interior point and its neighbours.
  const auto lowest = [&] {
    std::size_t b = 0;
    for (std::size_t k = 1; k < points.size(); ++k)
      if (points[k].objective < points[b].objective) b = k;
    return b;
  };
  std::size_t b = lowest();
  if (b > 0 && b + 1 < points.size()) {
    const double x0 = std::log(points[b - 1].length_nm), x1 = std::log(points[b].length_nm),
                 x2 = std::log(points[b + 1].length_nm);
    const double f0 = points[b - 1].objective, f1 = points[b].objective, f2 = points[b + 1].objective;
    // Vertex of the parabola through three points (Press et al., Numerical
    // Recipes §10.3, eq. 10.3.1).
    const double num = (x1 - x0) * (x1 - x0) * (f1 - f2) - (x1 - x2) * (x1 - x2) * (f1 - f0);
    const double den = (x1 - x0) * (f1 - f2) - (x1 - x2) * (f1 - f0);
    if (den != 0 && std::isfinite(num / den)) {
      const double x = x1 - 0.5 * num / den;
      const double spacing = std::min(x1 - x0, x2 - x1);
      if (x > x0 && x < x2 && std::abs(x - x1) > 0.02 * spacing) {
        LengthPoint refined = evaluate(std::exp(x));
        const auto at = std::lower_bound(points.begin(), points.end(), refined.length_nm,
                                         [](const LengthPoint& p, double v) { return p.length_nm < v; });
        points.insert(at, std::move(refined));
      }
    }
  }
  b = lowest();
  const LengthPoint& best = points[b];
  out.best_nm = best.length_nm;

  // The paired rise of each L over the best (joint_fit.h step 3's statistic).
  const double cap = joint.objective == FitObjective::kTrimmed
                         ? TrimThreshold(best.residual, sample.weight, joint.trim_fraction)
                         : kInf;
  std::vector<PairedStats> stats(points.size());
  for (std::size_t k = 0; k < points.size(); ++k) {
    stats[k] = k == b ? PairedStats{} : PairedDifference(points[k].residual, best.residual, sample, cap);
    out.length_nm.push_back(points[k].length_nm);
    out.objective.push_back(points[k].objective);
    out.delta_mean.push_back(stats[k].mean);
    out.delta_se.push_back(stats[k].se);
    out.d0_nm.push_back(points[k].fit.d0_nm);
    out.roughness.push_back(points[k].fit.roughness);
    out.gain.push_back(points[k].fit.gain);
    out.others_at_edge.push_back(points[k].others_at_edge ? 1 : 0);
  }
  // Walk outwards from the best point to where r = mean / level first
  // exceeds 1, interpolated linearly in L; open where it never does.
  const double half_z = 0.5 * IntervalZ(joint.interval_level);
  const auto bound = [&](int step, bool systematic, bool& open) {
    double prev_v = best.length_nm, prev_r = 0;
    for (int k = static_cast<int>(b) + step; k >= 0 && k < static_cast<int>(points.size()); k += step) {
      const PairedStats& s = stats[static_cast<std::size_t>(k)];
      const double level = systematic ? joint.identifiable_de : std::max(half_z * s.se, joint.interval_min_de);
      const double r = level > 0 ? s.mean / level : (s.mean > 0 ? kInf : 0.0);
      const double v = points[static_cast<std::size_t>(k)].length_nm;
      // A rise where D0 or α is held at its table axis' end (α > the axis
      // for a long L) tells nothing of L: the identifiability range stays
      // open there (the joint fit's rule for its own profiles).
      if (systematic && r > 1 && points[static_cast<std::size_t>(k)].others_at_edge) {
        open = true;
        return v;
      }
      if (r > 1) {
        open = false;
        return std::isinf(r) ? prev_v : prev_v + (v - prev_v) * (1 - prev_r) / (r - prev_r);
      }
      prev_v = v;
      prev_r = std::max(0.0, r);
    }
    open = true;
    return prev_v;
  };
  out.lo_nm = bound(-1, false, out.lo_open);
  out.hi_nm = bound(+1, false, out.hi_open);
  out.identifiable_lo_nm = bound(-1, true, out.identifiable_lo_open);
  out.identifiable_hi_nm = bound(+1, true, out.identifiable_hi_open);
  out.identifiable = !out.lo_open && !out.hi_open && !out.identifiable_lo_open && !out.identifiable_hi_open;
  out.used_nm = out.identifiable ? out.best_nm : assumed;
  if (used_table && out.used_nm != assumed) used_table->emplace(GenerateTable(WithFacetLength(model, cie, out.used_nm), spec));
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace filmcolor
