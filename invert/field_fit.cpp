#include "invert/field_fit.h"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "common/core/dense_linear.h"
#include "common/core/errors.h"
#include "common/core/nan_order.h"
#include "common/core/statistics.h"

namespace filmcolor {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

int Terms(FieldModel m) { return m == FieldModel::kQuadratic ? 6 : m == FieldModel::kPlane ? 3 : 1; }

std::array<double, 6> Basis(double xh, double yh) { return {1.0, xh, yh, xh * xh, xh * yh, yh * yh}; }

// The weighted least-squares surface of `model` through the tiles' closed,
// finite estimates (in the test's coordinate: nm, or log g); model kConstant
// is their weighted mean.  Returns false when too few tiles for the terms.
bool FitSurface(const std::vector<FieldTile>& tiles, const std::vector<double>& value, int width, int height,
                FieldModel model, FieldSurface& out) {
  const int p = Terms(model);
  std::vector<double> A(static_cast<std::size_t>(p * p), 0.0), rhs(static_cast<std::size_t>(p), 0.0);
  std::vector<std::size_t> used;
  for (std::size_t t = 0; t < tiles.size(); ++t) {
    const FieldTile& tile = tiles[t];
    if (tile.open || !std::isfinite(value[t]) || !(tile.standard_error > 0) || !std::isfinite(tile.standard_error))
      continue;
    used.push_back(t);
    const auto b = Basis((tile.x + 0.5 * tile.w) / width - 0.5, (tile.y + 0.5 * tile.h) / height - 0.5);
    const double w = 1 / (tile.standard_error * tile.standard_error);
    for (int i = 0; i < p; ++i) {
      rhs[static_cast<std::size_t>(i)] += w * b[static_cast<std::size_t>(i)] * value[t];
      for (int k = 0; k < p; ++k)
        A[static_cast<std::size_t>(i * p + k)] += w * b[static_cast<std::size_t>(i)] * b[static_cast<std::size_t>(k)];
    }
  }
  if (used.size() < static_cast<std::size_t>(p) + 1) return false;
  const std::vector<double> inv = InverseSpd(A, static_cast<std::size_t>(p));
  if (inv.empty()) return false;
  out = FieldSurface{};
  out.model = model;
  out.standard_error.fill(kNan);
  for (int i = 0; i < p; ++i) {
    double c = 0;
    for (int k = 0; k < p; ++k) c += inv[static_cast<std::size_t>(i * p + k)] * rhs[static_cast<std::size_t>(k)];
    out.coefficient[static_cast<std::size_t>(i)] = c;
    out.standard_error[static_cast<std::size_t>(i)] = std::sqrt(inv[static_cast<std::size_t>(i * p + i)]);
  }
  for (std::size_t t : used) {
    const FieldTile& tile = tiles[t];
    const auto b = Basis((tile.x + 0.5 * tile.w) / width - 0.5, (tile.y + 0.5 * tile.h) / height - 0.5);
    double fitted = 0;
    for (int i = 0; i < p; ++i) fitted += out.coefficient[static_cast<std::size_t>(i)] * b[static_cast<std::size_t>(i)];
    const double z = (value[t] - fitted) / tile.standard_error;
    out.chi_square += z * z;
  }
  out.dof = static_cast<double>(used.size()) - p;
  out.p_value = ChiSquareSurvival(out.chi_square, out.dof);
  return true;
}

// auto: the plane, or the quadratic where the tiles reject the plane.
FieldSurface ChooseSurface(const std::vector<FieldTile>& tiles, const std::vector<double>& value, int width,
                           int height, FieldModel model, double level) {
  FieldSurface s;
  if (model == FieldModel::kAuto) {
    if (!FitSurface(tiles, value, width, height, FieldModel::kPlane, s)) return s;
    FieldSurface q;
    if (s.p_value < level && FitSurface(tiles, value, width, height, FieldModel::kQuadratic, q)) return q;
    return s;
  }
  if (!FitSurface(tiles, value, width, height, model, s))
    throw InputError(std::string("the ") + FieldModelName(model) + " field needs more tiles with usable pixels (" +
                     std::to_string(Terms(model) + 1) + ") than the frame has; choose a simpler field or larger tiles");
  return s;
}

// One evaluation of the tiled fit at α: every tile's (D0_t, g_t) from its
// previous estimate; the pixel-weighted total objective and each pixel's
// residual at its tile's optimum.
struct TiledEvaluation {
  double objective = kNan;
  std::vector<TileFit> tiles;
  std::vector<double> residual;  // per entry of the tile sample (NaN where the tile did not converge)
  bool complete = false;         // every tile with pixels converged
};

}  // namespace

const char* FieldModelName(FieldModel m) {
  switch (m) {
    case FieldModel::kConstant: return "constant";
    case FieldModel::kPlane: return "plane";
    case FieldModel::kQuadratic: return "quadratic";
    case FieldModel::kAuto: return "auto";
  }
  return "";
}

FieldModel ParseFieldModel(const std::string& text, const std::string& option) {
  for (FieldModel m : {FieldModel::kConstant, FieldModel::kPlane, FieldModel::kQuadratic, FieldModel::kAuto})
    if (text == FieldModelName(m)) return m;
  throw InputError(option + ": expected constant, plane, quadratic or auto, got '" + text + "'");
}

void CheckFieldFitOptions(const FieldFitOptions& o) {
  if (!(o.alpha_step > 0) || !std::isfinite(o.alpha_step))
    throw InputError("field fit alpha step: expected a finite number > 0");
  if (!(o.d0_bin_nm > 0 && o.d0_bin_nm <= 1)) throw InputError("field fit D0 bin: expected (0, 1] nm");
}

double FieldSurface::At(double x_px, double y_px, int width, int height) const {
  const auto b = Basis((x_px + 0.5) / width - 0.5, (y_px + 0.5) / height - 0.5);
  double v = 0;
  for (int i = 0; i < Terms(model); ++i) v += coefficient[static_cast<std::size_t>(i)] * b[static_cast<std::size_t>(i)];
  return v;
}

FieldFit FitFields(const FacetFilmModel& model, const CieData& cie, const JointFit& fit, const FieldCheck& check,
                   const std::vector<double>& theta_m_deg, double min_lightness, const Vec3& white, int width,
                   int height, const std::vector<std::uint32_t>& pixel_colour,
                   const std::vector<Vec3>& colour_xyz_image, const std::vector<std::uint8_t>& usable,
                   const FieldCheckOptions& check_options, const FieldFitOptions& o) {
  FieldFit out;
  out.roughness = fit.roughness;
  out.d0.coefficient[0] = fit.d0_nm;
  out.log_gain.coefficient[0] = std::log(fit.gain);
  out.d0.standard_error.fill(kNan);
  out.log_gain.standard_error.fill(kNan);
  const bool want_d0 = o.d0 == FieldModel::kPlane || o.d0 == FieldModel::kQuadratic ||
                       (o.d0 == FieldModel::kAuto && check.ran && check.d0.identifiable && check.d0.not_constant);
  const bool want_gain = o.gain == FieldModel::kPlane || o.gain == FieldModel::kQuadratic ||
                         (o.gain == FieldModel::kAuto && check.ran && check.gain.not_constant);
  if (!want_d0 && !want_gain) {
    out.reason = check.ran ? "one D0 and one gain fit the frame (or a D0 field is not identifiable)"
                           : "no field check: " + check.reason;
    return out;
  }
  if (!check.ran) throw InputError("a D0 or gain field needs the field check, which did not run: " + check.reason);
  const TileSample s = DrawTileSample(width, height, pixel_colour, colour_xyz_image, usable, check_options);
  const std::size_t T = s.tiles.size();
  std::vector<PreparedSample> prepared(T);
  std::vector<std::vector<std::uint32_t>> blocks(T);
  for (std::size_t t = 0; t < T; ++t) {
    FitSample ts;
    ts.xyz_image.assign(s.sample.xyz_image.begin() + static_cast<std::ptrdiff_t>(s.begin[t]),
                        s.sample.xyz_image.begin() + static_cast<std::ptrdiff_t>(s.begin[t + 1]));
    ts.weight.assign(ts.xyz_image.size(), 1.0);
    prepared[t] = PrepareSample(ts, white);
    blocks[t].assign(s.entry_block.begin() + static_cast<std::ptrdiff_t>(s.begin[t]),
                     s.entry_block.begin() + static_cast<std::ptrdiff_t>(s.begin[t + 1]));
  }
  const int threads = omp_get_max_threads();
  // Starts: the field check's tile estimates.
  std::vector<double> start_d(T, fit.d0_nm), start_u(T, std::log(fit.gain));
  for (std::size_t t = 0; t < T; ++t) {
    if (check.d0.tiles[t].identifiable && std::isfinite(check.d0.tiles[t].value) && !check.d0.tiles[t].open)
      start_d[t] = check.d0.tiles[t].value;
    if (std::isfinite(check.gain.tiles[t].value) && !check.gain.tiles[t].open) start_u[t] = std::log(check.gain.tiles[t].value);
  }
  ColumnSource source = TileColumnSource(model, cie, fit, theta_m_deg, min_lightness);
  const auto evaluate = [&](double alpha) {
    TiledEvaluation e;
    if (alpha < 0) {  // beyond the lobe's domain (cos^α, α ≥ 0)
      e.objective = std::numeric_limits<double>::infinity();
      return e;
    }
    JointFit at = fit;
    at.roughness = alpha;
    e.tiles.resize(T);
    e.residual.assign(s.sample.xyz_image.size(), kNan);
    double sum = 0, pixels = 0;
    e.complete = true;
    for (std::size_t t = 0; t < T; ++t) {
      if (s.tiles[t].pixels == 0) continue;
      e.tiles[t] = FitTileGlobals(source, at, prepared[t], blocks[t], check_options, threads, start_d[t], start_u[t],
                                  out.model_columns);
      out.stencils += e.tiles[t].stencils;
      const TileFit& tf = e.tiles[t];
      if (!tf.converged) {
        e.complete = false;
        continue;
      }
      const double n = static_cast<double>(s.tiles[t].pixels);
      sum += n * tf.objective;
      pixels += n;
      for (std::size_t i = 0; i < tf.residual.size(); ++i) e.residual[s.begin[t] + i] = tf.residual[i];
    }
    e.objective = pixels > 0 ? sum / pixels : kNan;
    out.alpha_values.push_back(alpha);
    out.alpha_objective.push_back(e.objective);
    return e;
  };
  // α: three points, shifted while the minimum is at an end.
  const double step = o.alpha_step;
  double centre = fit.roughness;
  TiledEvaluation lo = evaluate(centre - step), mid = evaluate(centre), hi = evaluate(centre + step);
  for (int shift = 0; shift < 4; ++shift) {
    if (lo.objective < mid.objective && lo.objective <= hi.objective && centre - 2 * step >= 0) {
      hi = std::move(mid);
      mid = std::move(lo);
      centre -= step;
      lo = evaluate(centre - step);
    } else if (hi.objective < mid.objective && hi.objective < lo.objective) {
      lo = std::move(mid);
      mid = std::move(hi);
      centre += step;
      hi = evaluate(centre + step);
    } else {
      break;
    }
  }
  if (centre - step < 0) {
    out.reason = "the tiled fit's alpha reaches 0 (the lobe's edge)";
    return out;
  }
  if (!lo.complete || !mid.complete || !hi.complete) {
    out.reason = "the tiled fit did not converge on every tile";
    return out;
  }
  const double curvature = (hi.objective - 2 * mid.objective + lo.objective) / (step * step);
  if (!(curvature > 0)) {
    out.reason = "the tiled fit's objective has no minimum in alpha";
    return out;
  }
  out.roughness = centre - 0.5 * step * (hi.objective - lo.objective) / (step * step * curvature);
  out.roughness = std::clamp(out.roughness, centre - step, centre + step);
  out.objective = mid.objective - 0.125 * (hi.objective - lo.objective) * (hi.objective - lo.objective) /
                                      (step * step * curvature);
  // α's sandwich standard error: per pixel its residual's slope in α (each
  // tile's D0, g re-optimised), clustered by block.
  {
    std::vector<std::pair<std::uint32_t, double>> by_block;
    double mean = 0;
    for (std::size_t i = 0; i < s.sample.xyz_image.size(); ++i) {
      if (!std::isfinite(hi.residual[i]) || !std::isfinite(lo.residual[i])) continue;
      const double score = (hi.residual[i] - lo.residual[i]) / (2 * step);
      by_block.emplace_back(s.entry_block[i], score);
      mean += score;
    }
    const double n = static_cast<double>(by_block.size());
    mean /= n;
    std::sort(by_block.begin(), by_block.end(), NanLast{});
    double sum_sq = 0;
    std::size_t count = 0;
    for (std::size_t i = 0; i < by_block.size();) {
      double sum = 0;
      const std::uint32_t b = by_block[i].first;
      for (; i < by_block.size() && by_block[i].first == b; ++i) sum += by_block[i].second - mean;
      sum_sq += sum * sum;
      ++count;
    }
    if (count > 1)
      out.roughness_se = std::sqrt(static_cast<double>(count) / static_cast<double>(count - 1) * sum_sq) / n / curvature;
  }
  // The tiles at α*, and the surfaces through them.
  for (std::size_t t = 0; t < T; ++t)
    if (mid.tiles[t].converged) {
      start_d[t] = mid.tiles[t].d0_identifiable ? mid.tiles[t].d0_nm : start_d[t];
      start_u[t] = mid.tiles[t].log_gain;
    }
  const TiledEvaluation best = evaluate(out.roughness);
  out.d0_tiles = out.gain_tiles = s.tiles;
  std::vector<double> d0_values(T, kNan), log_gain_values(T, kNan);
  for (std::size_t t = 0; t < T; ++t) {
    const TileFit& tf = best.tiles[t];
    FieldTile& td = out.d0_tiles[t];
    FieldTile& tg = out.gain_tiles[t];
    if (s.tiles[t].pixels == 0 || !tf.converged) {
      td.open = tg.open = s.tiles[t].pixels > 0;
      continue;
    }
    td.identifiable = tf.d0_identifiable;
    if (tf.d0_identifiable) {
      td.value = d0_values[t] = tf.d0_nm;
      td.standard_error = tf.d0_se;
    }
    log_gain_values[t] = tf.log_gain;
    tg.value = std::exp(tf.log_gain);
    tg.standard_error = tg.value * tf.log_gain_se;
  }
  // The gain's tiles carry their SE in log g for the surface.
  std::vector<FieldTile> gain_log = out.gain_tiles;
  for (std::size_t t = 0; t < T; ++t)
    if (std::isfinite(gain_log[t].value)) gain_log[t].standard_error = best.tiles[t].log_gain_se;
  if (want_gain) out.log_gain = ChooseSurface(gain_log, log_gain_values, width, height, o.gain, check_options.level);
  if (want_d0 && want_gain) {
    // Backfitting: each tile's D0 once more with its gain held at the gain
    // surface (far better determined than D0, which a tile's own gain can
    // take up: measured on a frame with a 4 nm gradient and 15 % vignetting,
    // the D0 tiles then bent into a quadratic).
    for (std::size_t t = 0; t < T; ++t) {
      if (s.tiles[t].pixels == 0 || !best.tiles[t].converged || !best.tiles[t].d0_identifiable) continue;
      const FieldTile& tile = s.tiles[t];
      JointFit at = fit;
      at.roughness = out.roughness;
      const double u_t = out.log_gain.At(tile.x + 0.5 * tile.w - 0.5, tile.y + 0.5 * tile.h - 0.5, width, height);
      const TileFit tf = FitTileGlobals(source, at, prepared[t], blocks[t], check_options, threads,
                                        best.tiles[t].d0_nm, u_t, out.model_columns, true);
      out.stencils += tf.stencils;
      if (!tf.converged || !tf.d0_identifiable) continue;
      out.d0_tiles[t].value = d0_values[t] = tf.d0_nm;
      out.d0_tiles[t].standard_error = tf.d0_se;
    }
  }
  if (want_d0) out.d0 = ChooseSurface(out.d0_tiles, d0_values, width, height, o.d0, check_options.level);
  if (!want_gain && want_d0) {
    // A D0 field with one gain: the tiles' own gains' weighted mean.
    FitSurface(gain_log, log_gain_values, width, height, FieldModel::kConstant, out.log_gain);
  }
  if (!want_d0 && want_gain) {
    // One D0 with a gain field: the tiles' own D0's weighted mean where
    // identifiable, else the joint fit's.
    FieldSurface c;
    if (FitSurface(out.d0_tiles, d0_values, width, height, FieldModel::kConstant, c)) out.d0 = c;
  }
  out.fitted = true;
  return out;
}

}  // namespace filmcolor
