#include "invert/field_check.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "common/core/dense_linear.h"
#include "common/core/errors.h"
#include "common/core/statistics.h"
#include "invert/brent_minimum.h"

namespace filmcolor {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr int kBlockPx = 8;  // the standard errors' clusters

}  // namespace

TileSample DrawTileSample(int width, int height, const std::vector<std::uint32_t>& pixel_colour,
                          const std::vector<Vec3>& colour_xyz, const std::vector<std::uint8_t>& usable,
                          const FieldCheckOptions& o) {
  TileSample s;
  const auto W = static_cast<std::size_t>(width);
  const std::uint32_t blocks_x = static_cast<std::uint32_t>((width + kBlockPx - 1) / kBlockPx);
  for (int ty = 0; ty < o.tiles_y; ++ty)
    for (int tx = 0; tx < o.tiles_x; ++tx) {
      FieldTile tile;
      tile.x = static_cast<int>(static_cast<long long>(tx) * width / o.tiles_x);
      tile.y = static_cast<int>(static_cast<long long>(ty) * height / o.tiles_y);
      tile.w = static_cast<int>(static_cast<long long>(tx + 1) * width / o.tiles_x) - tile.x;
      tile.h = static_cast<int>(static_cast<long long>(ty + 1) * height / o.tiles_y) - tile.y;
      const auto usable_at = [&](int x, int y) {
        const std::size_t i = static_cast<std::size_t>(y) * W + static_cast<std::size_t>(x);
        return usable[i] != 0 && pixel_colour[i] != DistinctColours::kNone;
      };
      std::size_t count = 0;
      for (int y = tile.y; y < tile.y + tile.h; ++y)
        for (int x = tile.x; x < tile.x + tile.w; ++x) count += usable_at(x, y);
      s.begin.push_back(s.sample.xyz_image.size());
      if (count >= o.min_pixels_per_tile) {
        const std::size_t stride = (count + o.pixels_per_tile - 1) / o.pixels_per_tile;
        std::size_t seen = 0;
        for (int y = tile.y; y < tile.y + tile.h; ++y)
          for (int x = tile.x; x < tile.x + tile.w; ++x) {
            if (!usable_at(x, y)) continue;
            if (seen++ % stride != 0) continue;
            const std::size_t i = static_cast<std::size_t>(y) * W + static_cast<std::size_t>(x);
            s.sample.xyz_image.push_back(colour_xyz[pixel_colour[i]]);
            s.sample.weight.push_back(1.0);
            s.entry_block.push_back(static_cast<std::uint32_t>(y / kBlockPx) * blocks_x +
                                    static_cast<std::uint32_t>(x / kBlockPx));
          }
      }
      tile.pixels = s.sample.xyz_image.size() - s.begin.back();
      s.tiles.push_back(tile);
    }
  s.begin.push_back(s.sample.xyz_image.size());
  return s;
}

ColumnSource TileColumnSource(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                              const std::vector<double>& theta_m_deg, double min_lightness) {
  return ColumnSource(model, cie, theta_m_deg, fit.film_model, min_lightness);
}

ColumnColours TileColumn(ColumnSource& columns, const JointFit& at) {
  // Without a film-index model the parameter is unused (0: one preparation).
  return columns.Column(at.film_model ? at.film_parameter : 0.0, at.d0_nm, at.roughness);
}

TileFit FitTileGlobals(ColumnSource& source, const JointFit& fit, const PreparedSample& sample,
                       const std::vector<std::uint32_t>& block, const FieldCheckOptions& o, int threads,
                       double start_d0_nm, double start_log_gain, int& columns, bool hold_gain) {
  TileFit out;
  const std::size_t n = sample.xyz.size();
  const double h = o.d0_step_nm, k = o.gain_step;
  double d = start_d0_nm, u = start_log_gain;
  for (int iteration = 0; iteration < o.max_iterations; ++iteration) {
    // r[a][b][i]: D0 offset a − 1, log g offset b − 1.
    std::array<std::array<std::vector<double>, 3>, 3> r;
    ColumnColours centre;
    for (int a = 0; a < 3; ++a) {
      JointFit at = fit;
      at.d0_nm = d + (a - 1) * h;
      if (at.d0_nm < 0) return out;
      ColumnColours column = TileColumn(source, at);
      ++columns;
      for (int b = 0; b < 3; ++b)
        if (!hold_gain || b == 1)
          r[static_cast<std::size_t>(a)][static_cast<std::size_t>(b)] =
              BestResiduals(sample, column, std::exp(u + (b - 1) * k), 8, threads).delta_e00;
      if (hold_gain) {  // no gain differences: the stencil's gain rows are its centre's
        r[static_cast<std::size_t>(a)][0] = r[static_cast<std::size_t>(a)][1];
        r[static_cast<std::size_t>(a)][2] = r[static_cast<std::size_t>(a)][1];
      }
      if (a == 1) centre = std::move(column);
    }
    ++out.stencils;
    // Per pixel gradient and Hessian by central differences; the tile's
    // are their means.
    std::vector<std::array<double, 2>> score(n);
    double H00 = 0, H11 = 0, H01 = 0, g0 = 0, g1 = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const auto R = [&](int a, int b) { return r[static_cast<std::size_t>(a + 1)][static_cast<std::size_t>(b + 1)][i]; };
      const double c = R(0, 0);
      if (!std::isfinite(c)) return out;
      score[i] = {(R(1, 0) - R(-1, 0)) / (2 * h), (R(0, 1) - R(0, -1)) / (2 * k)};
      g0 += score[i][0];
      g1 += score[i][1];
      H00 += (R(1, 0) - 2 * c + R(-1, 0)) / (h * h);
      H11 += (R(0, 1) - 2 * c + R(0, -1)) / (k * k);
      H01 += (R(1, 1) - R(1, -1) - R(-1, 1) + R(-1, -1)) / (4 * h * k);
    }
    const double inv_n = 1.0 / static_cast<double>(n);
    g0 *= inv_n;
    g1 *= inv_n;
    H00 *= inv_n;
    H11 *= inv_n;
    H01 *= inv_n;
    if (hold_gain) {  // the gain given: D0 alone, a 1-D model
      H11 = 1;
      H01 = g1 = 0;
      for (auto& sc : score) sc[1] = 0;
    }
    const double det = H00 * H11 - H01 * H01;
    if (!(H11 > 0)) return out;
    if (!hold_gain && std::abs(g1 / H11) > k) {
      // The gain alone is more than a stencil step from its minimum, where
      // the objective (a mean of distances) is far from quadratic: Brent's
      // line search in log g over the open range, D0 held; then a new stencil.
      const auto mean_at = [&](double log_g) {
        const std::vector<double> ri = BestResiduals(sample, centre, std::exp(log_g), 8, threads).delta_e00;
        double sum = 0;
        for (double v : ri) sum += v;
        return sum / static_cast<double>(n);
      };
      const double u_fit = std::log(fit.gain);
      int evaluations = 0;
      u = BrentMinimum(mean_at, u_fit - o.gain_half_range, u_fit + o.gain_half_range, 0.2 * k, &evaluations).first;
      out.line_search_evaluations += evaluations;
      continue;
    }
    // D0 is identifiable in this tile when the range of D0 whose rise (the
    // gain re-optimised) is at most identifiable_de is within
    // ± d0_identifiable_nm: the profile curvature H00 − H01²/H11, judged
    // where the stencil holds the minimum.  Where it is not (flat facets at
    // low α: a D0 change is taken up by θm), its optimum is set by small
    // systematic effects, so the tile reports the gain alone.
    const bool convex = H00 > 0 && det > 0;
    double step_d = 0, step_u = -g1 / H11;
    if (convex) {
      step_d = -(H11 * g0 - H01 * g1) / det;
      step_u = -(H00 * g1 - H01 * g0) / det;
      if (std::abs(step_d) > h) {
        // Too far for the quadratic model (the objective is far from
        // quadratic away from its minimum): Brent in D0, the gain held.
        const auto mean_at = [&](double d0) {
          JointFit at = fit;
          at.d0_nm = d0;
          ++columns;
          const ColumnColours column = TileColumn(source, at);
          const std::vector<double> ri = BestResiduals(sample, column, std::exp(u), 8, threads).delta_e00;
          double sum = 0;
          for (double v : ri) sum += v;
          return sum / static_cast<double>(n);
        };
        int evaluations = 0;
        d = BrentMinimum(mean_at, std::max(0.0, fit.d0_nm - o.d0_half_range_nm), fit.d0_nm + o.d0_half_range_nm,
                         0.2 * h, &evaluations)
                .first;
        out.line_search_evaluations += evaluations;
        continue;
      }
    }
    if (std::abs(step_u) > k) {
      d += step_d;
      u += step_u;
      continue;
    }
    const double profile_curvature = convex ? H00 - H01 * H01 / H11 : 0.0;
    const bool d0_identifiable =
        convex && std::sqrt(2 * o.identifiable_de / profile_curvature) <= o.d0_identifiable_nm;
    if (d0_identifiable) {
      d += step_d;
      u += step_u;
    } else {
      u += -g1 / H11;
    }
    // Converged: the quadratic model of this stencil holds at its minimum.
    // The scores at the minimum less their mean (the mean Hessian's step
    // cancels); their block-clustered covariance.
    std::vector<std::pair<std::uint32_t, std::array<double, 2>>> by_block(n);
    for (std::size_t i = 0; i < n; ++i) by_block[i] = {block[i], {score[i][0] - g0, score[i][1] - g1}};
    std::sort(by_block.begin(), by_block.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
    double V00 = 0, V11 = 0, V01 = 0;
    std::size_t blocks = 0;
    for (std::size_t i = 0; i < n;) {
      double s0 = 0, s1 = 0;
      const std::uint32_t id = by_block[i].first;
      for (; i < n && by_block[i].first == id; ++i) {
        s0 += by_block[i].second[0];
        s1 += by_block[i].second[1];
      }
      V00 += s0 * s0;
      V11 += s1 * s1;
      V01 += s0 * s1;
      ++blocks;
    }
    if (blocks < 2) return out;
    const double f = static_cast<double>(blocks) / static_cast<double>(blocks - 1) * inv_n * inv_n;
    V00 *= f;
    V11 *= f;
    V01 *= f;
    out.log_gain = u;
    out.d0_identifiable = d0_identifiable;
    // The objective at the minimum by the stencil's quadratic model, and
    // per pixel its residual there to first order.
    const double sd = d0_identifiable ? step_d : 0.0, su = d0_identifiable ? step_u : -g1 / H11;
    out.objective = 0;
    out.residual.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      out.residual[i] = r[1][1][i] + score[i][0] * sd + score[i][1] * su;
      out.objective += r[1][1][i];
    }
    out.objective = out.objective * inv_n + g0 * sd + g1 * su + 0.5 * (H00 * sd * sd + 2 * H01 * sd * su + H11 * su * su);
    if (d0_identifiable) {
      // H⁻¹ V H⁻¹ with H⁻¹ = [H11, −H01; −H01, H00] / det.
      const double a00 = H11 / det, a01 = -H01 / det, a11 = H00 / det;
      const double c00 = a00 * (a00 * V00 + a01 * V01) + a01 * (a00 * V01 + a01 * V11);
      const double c11 = a01 * (a01 * V00 + a11 * V01) + a11 * (a01 * V01 + a11 * V11);
      out.d0_nm = d;
      out.d0_se = std::sqrt(std::max(0.0, c00));
      out.log_gain_se = std::sqrt(std::max(0.0, c11));
    } else {
      out.log_gain_se = std::sqrt(V11) / H11;  // D0 held: the gain's own sandwich
    }
    if (hold_gain) out.log_gain_se = 0;  // given, not fitted
    out.converged = true;
    return out;
  }
  return out;
}

namespace {

// Tile centre in the frame's normalised coordinates, [−½, ½].
std::array<double, 2> TileCentre(const FieldTile& t, int width, int height) {
  return {(t.x + 0.5 * t.w) / width - 0.5, (t.y + 0.5 * t.h) / height - 0.5};
}

// Steps 4–5 of the header over the tiles' estimates (in the test's
// coordinate: nm for D0, log g for the gain).
void TestTiles(FieldTest& test, int width, int height, double level, double detect) {
  std::vector<std::size_t> used;
  bool any_open = false;
  for (std::size_t t = 0; t < test.tiles.size(); ++t) {
    const FieldTile& tile = test.tiles[t];
    any_open = any_open || tile.open;
    if (!tile.open && std::isfinite(tile.value) && tile.standard_error > 0 && std::isfinite(tile.standard_error))
      used.push_back(t);
  }
  test.tiles_used = used.size();
  test.detect = detect;
  if (used.size() < 2) {
    test.identifiable = false;
    for (const FieldTile& tile : test.tiles) test.tiles_identifiable += tile.pixels > 0 && tile.identifiable;
    test.not_constant = any_open;
    return;
  }
  double sw = 0, swx = 0;
  for (std::size_t t : used) {
    const double w = 1 / (test.tiles[t].standard_error * test.tiles[t].standard_error);
    sw += w;
    swx += w * test.tiles[t].value;
  }
  test.weighted_mean = swx / sw;
  test.chi_square = 0;
  for (std::size_t t : used) {
    const double z = (test.tiles[t].value - test.weighted_mean) / test.tiles[t].standard_error;
    test.chi_square += z * z;
  }
  test.dof = static_cast<double>(used.size() - 1);
  test.p_value = ChiSquareSurvival(test.chi_square, test.dof);
  test.critical_value = ChiSquareUpperQuantile(level, test.dof);
  test.not_constant = any_open || test.p_value < level;
  // The weighted least-squares plane [1, x̂, ŷ].
  std::vector<double> A(9, 0.0);
  std::array<double, 3> rhs{};
  for (std::size_t t : used) {
    const auto c = TileCentre(test.tiles[t], width, height);
    const std::array<double, 3> row{1.0, c[0], c[1]};
    const double w = 1 / (test.tiles[t].standard_error * test.tiles[t].standard_error);
    for (int i = 0; i < 3; ++i) {
      rhs[static_cast<std::size_t>(i)] += w * row[static_cast<std::size_t>(i)] * test.tiles[t].value;
      for (int k = 0; k < 3; ++k)
        A[static_cast<std::size_t>(i * 3 + k)] += w * row[static_cast<std::size_t>(i)] * row[static_cast<std::size_t>(k)];
    }
  }
  if (used.size() >= 3 && !(A = InverseSpd(A, 3)).empty()) {
    std::array<double, 3> beta{};
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k)
        beta[static_cast<std::size_t>(i)] += A[static_cast<std::size_t>(i * 3 + k)] * rhs[static_cast<std::size_t>(k)];
    test.plane_centre = beta[0];
    test.plane_slope_x = beta[1];
    test.plane_slope_y = beta[2];
    test.plane_centre_se = std::sqrt(A[0]);
    test.plane_slope_x_se = std::sqrt(A[4]);
    test.plane_slope_y_se = std::sqrt(A[8]);
  } else {
    test.plane_centre = test.weighted_mean;
    test.plane_slope_x = test.plane_slope_y = kNan;
    test.plane_centre_se = std::sqrt(1 / sw);
    test.plane_slope_x_se = test.plane_slope_y_se = kNan;
  }
  // The power against a plane rising by `detect` across the frame along x
  // or along y (the weaker): noncentrality λ = Σ w (u − ū)², Patnaik's
  // approximation χ²(k, λ) ≈ ρ χ²(ν).
  double lambda = std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < 2; ++axis) {
    double su = 0;
    for (std::size_t t : used) {
      const double w = 1 / (test.tiles[t].standard_error * test.tiles[t].standard_error);
      su += w * detect * TileCentre(test.tiles[t], width, height)[static_cast<std::size_t>(axis)];
    }
    const double mean_u = su / sw;
    double l = 0;
    for (std::size_t t : used) {
      const double w = 1 / (test.tiles[t].standard_error * test.tiles[t].standard_error);
      const double u = detect * TileCentre(test.tiles[t], width, height)[static_cast<std::size_t>(axis)] - mean_u;
      l += w * u * u;
    }
    // A direction without tiles apart (one row or column) cannot be seen.
    lambda = std::min(lambda, l);
  }
  const double k = test.dof;
  const double rho = (k + 2 * lambda) / (k + lambda), nu = (k + lambda) * (k + lambda) / (k + 2 * lambda);
  test.power = lambda > 0 ? ChiSquareSurvival(test.critical_value / rho, nu) : level;
  std::size_t with_pixels = 0, tile_identifiable = 0;
  for (const FieldTile& tile : test.tiles) {
    with_pixels += tile.pixels > 0;
    tile_identifiable += tile.pixels > 0 && tile.identifiable;
  }
  test.tiles_identifiable = tile_identifiable;
  // A rejection stands whatever the power; a non-rejection says something
  // only where the test could have seen the plane.
  test.identifiable = 2 * tile_identifiable >= with_pixels && (test.not_constant || test.power >= 0.5);
}

}  // namespace

void CheckFieldCheckOptions(const FieldCheckOptions& o) {
  if (o.tiles_x < 1 || o.tiles_x > 64 || o.tiles_y < 1 || o.tiles_y > 64 || o.tiles_x * o.tiles_y < 4)
    throw InputError("field-check tiles: expected 1..64 per side and at least 4 in all");
  if (o.pixels_per_tile < 16 || o.min_pixels_per_tile < 16)
    throw InputError("field-check pixels per tile: expected at least 16");
  if (!(o.level > 0 && o.level < 0.5)) throw InputError("field-check level: expected a probability in (0, 0.5)");
  if (!(o.d0_step_nm > 0) || !(o.d0_half_range_nm >= 2 * o.d0_step_nm) || !(o.d0_half_range_nm <= 50))
    throw InputError("field-check D0 stencil: expected a step > 0 nm and a range of 2 steps .. 50 nm");
  if (!(o.gain_step > 0) || !(o.gain_half_range >= 2 * o.gain_step) || !(o.gain_half_range <= 1))
    throw InputError("field-check gain stencil: expected a step > 0 and a range of 2 steps .. 1 (in log g)");
  if (o.max_iterations < 1 || o.max_iterations > 20)
    throw InputError("field-check iterations: expected 1..20");
  if (!(o.identifiable_de > 0) || !(o.d0_identifiable_nm > 0))
    throw InputError("field-check identifiability: expected a dE00 > 0 and a D0 range > 0 nm");
  if (!(o.detect_d0_nm > 0) || !(o.detect_gain > 0))
    throw InputError("field-check detectable plane: expected a D0 rise > 0 nm and a gain change > 0");
}

FieldCheck CheckFields(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                       const std::vector<double>& theta_m_deg, double min_lightness, const Vec3& white, int width,
                       int height, const std::vector<std::uint32_t>& pixel_colour,
                       const std::vector<Vec3>& colour_xyz_image, const std::vector<std::uint8_t>& usable,
                       const FieldCheckOptions& o) {
  FieldCheck out;
  out.level = o.level;
  out.d0.parameter = "d0_nm";
  out.gain.parameter = "gain";
  if (!o.enabled) {
    out.reason = "switched off";
    return out;
  }
  const TileSample s = DrawTileSample(width, height, pixel_colour, colour_xyz_image, usable, o);
  std::size_t tiles_with_pixels = 0;
  for (const FieldTile& t : s.tiles) tiles_with_pixels += t.pixels > 0;
  out.d0.tiles = out.gain.tiles = s.tiles;
  if (tiles_with_pixels < 4) {
    out.reason = "fewer than 4 tiles with " + std::to_string(o.min_pixels_per_tile) + " usable pixels";
    return out;
  }
  out.ran = true;
  const int threads = omp_get_max_threads();
  ColumnSource source = TileColumnSource(model, cie, fit, theta_m_deg, min_lightness);
  const double d0_lo = fit.d0_nm - o.d0_half_range_nm, d0_hi = fit.d0_nm + o.d0_half_range_nm;
  const double u_fit = std::log(fit.gain);
  for (std::size_t t = 0; t < s.tiles.size(); ++t) {
    if (s.tiles[t].pixels == 0) continue;
    FitSample tile_sample;
    tile_sample.xyz_image.assign(s.sample.xyz_image.begin() + static_cast<std::ptrdiff_t>(s.begin[t]),
                                 s.sample.xyz_image.begin() + static_cast<std::ptrdiff_t>(s.begin[t + 1]));
    tile_sample.weight.assign(tile_sample.xyz_image.size(), 1.0);
    const std::vector<std::uint32_t> block(s.entry_block.begin() + static_cast<std::ptrdiff_t>(s.begin[t]),
                                           s.entry_block.begin() + static_cast<std::ptrdiff_t>(s.begin[t + 1]));
    const TileFit tf = FitTileGlobals(source, fit, PrepareSample(tile_sample, white), block, o, threads, fit.d0_nm,
                                      std::log(fit.gain), out.model_columns, false);
    out.stencils += tf.stencils;
    out.residual_evaluations +=
        static_cast<std::size_t>(9 * tf.stencils + tf.line_search_evaluations) * tile_sample.xyz_image.size();
    FieldTile& td = out.d0.tiles[t];
    FieldTile& tg = out.gain.tiles[t];
    if (!tf.converged) {
      td.open = tg.open = true;  // no minimum within reach: not the fitted globals'
      continue;
    }
    td.identifiable = tf.d0_identifiable;
    td.value = tf.d0_nm;
    td.standard_error = tf.d0_se;
    td.open = tf.d0_identifiable && (tf.d0_nm < d0_lo || tf.d0_nm > d0_hi);
    tg.value = tf.log_gain;
    tg.standard_error = tf.log_gain_se;
    tg.open = std::abs(tf.log_gain - u_fit) > o.gain_half_range;
  }
  // The tiles share the θm column's chord error, but not exactly (their
  // tilts differ): the joint fit's systematic resolution of each global is
  // added in quadrature to every tile's standard error.  Measured: on 16-bit
  // frames the gain tiles' statistical SE (2e-6) was a third of the
  // resolution (7e-6), and the test flagged 2 of 20 in-model frames.
  for (const GlobalProfile& p : fit.profiles) {
    if (!std::isfinite(p.resolution)) continue;
    if (p.parameter == "d0_nm") out.d0.systematic = p.resolution;
    if (p.parameter == "gain") out.gain.systematic = p.resolution / fit.gain;  // in log g
  }
  for (FieldTest* test : {&out.d0, &out.gain})
    for (FieldTile& t : test->tiles)
      if (std::isfinite(t.standard_error))
        t.standard_error = std::hypot(t.standard_error, test->systematic);
  TestTiles(out.d0, width, height, o.level, o.detect_d0_nm);
  // The gain's test in log g (a fall-off is a factor); the report in g.
  TestTiles(out.gain, width, height, o.level, o.detect_gain);
  for (FieldTile& t : out.gain.tiles) {
    t.value = std::exp(t.value);
    t.standard_error *= t.value;
  }
  const double g0 = std::exp(out.gain.plane_centre);
  out.gain.weighted_mean = std::exp(out.gain.weighted_mean);
  out.gain.plane_centre = g0;
  out.gain.plane_centre_se *= g0;
  out.gain.plane_slope_x *= g0;
  out.gain.plane_slope_x_se *= g0;
  out.gain.plane_slope_y *= g0;
  out.gain.plane_slope_y_se *= g0;
  return out;
}

}  // namespace filmcolor
