// Is D0 the same over the whole frame, and is the light?  Paper mode's
// globals assume both; a real frame may have a film-thickness gradient
// (anodizing current density varies over a sample) or uneven illumination
// (vignetting, a tilted lamp).  This module tests each from the data.
//
// Method:
//  1. The region is split into tiles_x × tiles_y tiles; each with at least
//     min_pixels_per_tile usable pixels (answered, not outliers, no channel
//     at 0) draws up to pixels_per_tile of them, every k-th in raster order.
//  2. Each tile fits its own D0 and exposure gain g (α, and with them the
//     film index and white balance, held at the joint fit's values) by
//     minimising the joint fit's objective over its pixels, F_t = mean of
//     min over θm of ΔE00 (joint_fit.h BestResiduals), by Newton's method
//     in (D0, log g) from the joint fit's globals: each iteration
//     evaluates a 3 × 3 stencil (D0 ± d0_step_nm, log g ± gain_step; three
//     model columns, from the joint fit's interpolation lattice in D0,
//     model_columns.h, shared by every tile) and takes the step of its
//     quadratic model; it stops
//     when the step stays inside the stencil.  Where the step would leave
//     the stencil, the objective (a mean of distances, far from quadratic
//     away from its minimum) would make Newton overshoot, so Brent's line
//     search comes first: in log g (D0 held) while the gain alone is more
//     than a stencil step away, else in D0 (the gain held) within
//     ± d0_half_range_nm.
//     Jointly, because either alone takes up the other's change (held
//     gain, a vignetted corner shows as a D0 change).  A tile's D0 is
//     identifiable when the D0 range whose rise (gain re-optimised) is at
//     most identifiable_de lies within ± d0_identifiable_nm (the joint
//     fit's identifiability rule, joint_fit.h); where it is not (flat facets
//     at low α: a D0 change is taken up by θm, and the optimum is set by
//     small systematic effects with a deceptively small standard error),
//     D0 is held and only the gain is fitted.
//  3. Tile estimate Ĝ_t and its sandwich standard error from the last
//     stencil's covariance H⁻¹ V H⁻¹ (Huber 1967), V the covariance of the
//     mean per-pixel score, clustered by 8 × 8 px blocks (Liang & Zeger
//     1986) so that grains and correlated noise count as they are.  A tile
//     that does not converge, or whose D0 leaves ± d0_half_range_nm (the
//     gain ± gain_half_range in log g) of the joint fit's, is open.
//     Each tile's standard error then gets the joint fit's systematic
//     resolution of the global added in quadrature (the θm column's chord
//     error, which the tiles share but not exactly: on 16-bit frames it is
//     larger than their statistical error).
//  4. Per global G ∈ {D0, log g}, a χ² homogeneity test: χ² =
//     Σ (Ĝ_t − Ḡ)²/SE_t², Ḡ the precision-weighted mean, T − 1 degrees of
//     freedom; a constant G is rejected at `level`, or when a tile is open
//     → the flag `d0_not_constant` or `illumination_not_uniform`.  The
//     level is 0.1 %, not 1 %: on in-model frames the tiles' standardised
//     deviations (Ĝ_t − Ḡ)/SE_t have an SD of 1.05–1.12, not 1 (measured
//     over 40 random scenes; α and the θm column's chord error, held or
//     shared, differ slightly in effect from tile to tile), which at 1 %
//     flags 3–5 % of in-model frames; at 0.1 % about 1 %, while a plane of
//     1 nm across a default frame still gives χ² in the hundreds.  The
//     weighted least-squares plane of the tile estimates over the frame's
//     normalised coordinates (x̂, ŷ ∈ [−½, ½]) is reported with standard
//     errors: its slopes are the change across the frame.
//  5. Identifiability: the test's power against a plane that rises by
//     detect_d0_nm across the frame (along x or y, the weaker): its
//     noncentrality λ = Σ w_t (u_t − ū)², w_t = 1/SE_t², u_t the plane at
//     the tile's centre, and the power P(χ²(T−1, λ) > c) by Patnaik's
//     (1949) central approximation.  Below 50 % power the frame is flagged
//     `d0_field_not_identifiable`: its tiles cannot tell a D0 gradient from
//     a change in tilt (flat facets at low α, measured 0.4 nm per 64² tile).
//     The gain's the same against a change of detect_gain across the frame.
//     A rejection in step 4 stands whatever the power.  D0 is also not
//     identifiable when fewer than half its tiles are.
// Without enough tiles (fewer than 4 with their minimum of pixels) the
// check does not run and says why.  Cost: per tile and iteration three
// model columns and nine residual passes over its pixels.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "common/colour/cie_data.h"
#include "common/core/units.h"
#include "common/optics/facet_model.h"
#include "invert/joint_fit.h"
#include "invert/model_columns.h"

namespace filmcolor {

struct FieldCheckOptions {
  bool enabled = true;
  int tiles_x = 4, tiles_y = 4;             // 1..64 each
  std::size_t pixels_per_tile = 1024;       // drawn per tile (every k-th usable pixel)
  std::size_t min_pixels_per_tile = 256;    // a tile with fewer takes no part
  double level = 0.001;                     // of each homogeneity test, (0, 0.5)
  double d0_step_nm = 0.5, gain_step = 0.01;            // the stencil (gain in log g)
  double d0_half_range_nm = 6.0, gain_half_range = 0.3;  // a tile beyond is open
  int max_iterations = 8;
  double detect_d0_nm = 1.0;      // identifiability: a plane rising this much across the frame
  double detect_gain = 0.02;      // ... and a gain changing by this fraction across it
  // A tile's D0 is identifiable when the D0 range whose objective rise is
  // at most identifiable_de (the joint fit's rule) lies within ±this.
  double identifiable_de = 0.005, d0_identifiable_nm = 1.0;
};

// Throws InputError for options out of range.
void CheckFieldCheckOptions(const FieldCheckOptions& o);

struct FieldTile {
  int x = 0, y = 0, w = 0, h = 0;  // in the region's pixels
  std::size_t pixels = 0;          // drawn
  double value = std::numeric_limits<double>::quiet_NaN();  // Ĝ_t (nm for D0; the gain g)
  double standard_error = std::numeric_limits<double>::quiet_NaN();
  bool open = false;  // no minimum within reach (not converged, or beyond the range)
  bool identifiable = true;  // D0: the tile's valley is narrow enough (step 2); the gain: always
};

struct FieldTest {
  std::string parameter;  // "d0_nm", "gain"
  std::vector<FieldTile> tiles;  // standard_error: the statistical one ⊕ `systematic`
  double systematic = 0;         // the joint fit's resolution of the global (nm; log g)
  std::size_t tiles_used = 0;  // closed, finite estimates in the test
  std::size_t tiles_identifiable = 0;
  double weighted_mean = std::numeric_limits<double>::quiet_NaN();
  double chi_square = 0, dof = 0, p_value = 1, critical_value = 0;
  bool not_constant = false;  // the test rejects a constant value at `level` (or an open tile)
  // The WLS plane value = centre + slope_x x̂ + slope_y ŷ (x̂, ŷ ∈ [−½, ½]).
  double plane_centre = 0, plane_slope_x = 0, plane_slope_y = 0;
  double plane_centre_se = 0, plane_slope_x_se = 0, plane_slope_y_se = 0;
  double detect = 0, power = 0;  // the plane the power refers to, and the power
  bool identifiable = true;      // at least half the tiles identifiable, and rejected or power ≥ 50 %
};

struct FieldCheck {
  bool ran = false;
  std::string reason;  // why it did not run
  double level = 0.001;
  FieldTest d0, gain;
  int model_columns = 0;          // evaluated
  int stencils = 0;               // Newton iterations over all tiles
  std::size_t residual_evaluations = 0;
};

// ---- Building blocks (the field fit, field_fit.h, uses them) ---------------

// The tiles' drawn pixels (step 1) as one sample: entries grouped by tile
// (tile t's are begin[t] .. begin[t + 1]), each with its 8 × 8 px block.
struct TileSample {
  FitSample sample;
  std::vector<FieldTile> tiles;
  std::vector<std::size_t> begin;
  std::vector<std::uint32_t> entry_block;
};
TileSample DrawTileSample(int width, int height, const std::vector<std::uint32_t>& pixel_colour,
                          const std::vector<Vec3>& colour_xyz, const std::vector<std::uint8_t>& usable,
                          const FieldCheckOptions& o);

// One tile's fit (steps 2–3) from (start_d0_nm, start_log_gain), the other
// globals those of `fit`; with hold_gain, the gain is held at
// start_log_gain and D0 alone is fitted (one gain per stencil, a 1-D Newton
// step).  `columns` counts the model columns evaluated.
struct TileFit {
  double d0_nm = std::numeric_limits<double>::quiet_NaN(), log_gain = std::numeric_limits<double>::quiet_NaN();
  double d0_se = std::numeric_limits<double>::quiet_NaN(), log_gain_se = std::numeric_limits<double>::quiet_NaN();
  bool converged = false, d0_identifiable = false;
  int stencils = 0, line_search_evaluations = 0;
  // At the minimum (the last stencil's quadratic model): the tile's mean
  // residual and, to first order, each pixel's.
  double objective = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> residual;
};
// `columns` gives the model's column at each trial D0 (model_columns.h;
// built for `fit`'s film index, if any); `column_count` counts them.
TileFit FitTileGlobals(ColumnSource& columns, const JointFit& fit, const PreparedSample& sample,
                       const std::vector<std::uint32_t>& block, const FieldCheckOptions& o, int threads,
                       double start_d0_nm, double start_log_gain, int& column_count, bool hold_gain = false);
// The source FitTileGlobals takes for `fit` (its film index, if any) and
// its column at (at.d0_nm, at.roughness).
ColumnSource TileColumnSource(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                              const std::vector<double>& theta_m_deg, double min_lightness);
ColumnColours TileColumn(ColumnSource& columns, const JointFit& at);

// `model` the table's forward model (refine.h ModelFromTable) and `fit` the
// joint fit whose globals are held; `theta_m_deg` the table's θm axis and
// `min_lightness` the table's rule; `white` the table's white.  Per pixel of
// the width × height region: `pixel_colour` into `colour_xyz_image`
// (DistinctColours) and `usable` (1: takes part).
FieldCheck CheckFields(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                       const std::vector<double>& theta_m_deg, double min_lightness, const Vec3& white, int width,
                       int height, const std::vector<std::uint32_t>& pixel_colour,
                       const std::vector<Vec3>& colour_xyz_image, const std::vector<std::uint8_t>& usable,
                       const FieldCheckOptions& o);

}  // namespace filmcolor
