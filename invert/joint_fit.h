// The joint global fit of paper mode (docs/model.md §4), the default
// `--d0-method joint`: D0, α and the exposure gain g (and, with
// `--fit film-index`, the film-index parameter p; with `--fit white-balance`,
// the channel gains w_R, w_B, below) minimise
//
//   F(D0, α, g[, p][, w]) = robust mean over the fit sample of
//                           min over θm of ΔE00(pixel at g[, w], model(D0, θm, α[, p]))
//
// — the paper's own objective for α (its step 6), here for every global at
// once, so that no assumption about the tilt distribution (the θm = 0 sweep
// assumes most facets are flat) enters the answer.
//
// Algorithm (chosen by measurement; README "The joint global fit"):
//  1. Coarse grid on the table's own nodes (global search): every k-th D0 of
//     the axis (at most coarse_d0_max values) × every m-th α (at most
//     coarse_alpha_max), each with the gain profiled out by Brent's method in
//     log g (warm-started from the neighbouring D0's gain, the bracket from a
//     first wide scan), on a small pixel sample (coarse_pixels).  The best
//     cell (and the best distant one when within 15 %) starts step 2.  Its
//     objective table is returned (the coarse view over the whole axes).
//  2. Local refinement, continuous: Nelder–Mead in (D0, α, log g) — with the
//     film index in (p, T = Re n_p(550 nm)·D0, α, log g), T the optical
//     thickness, which separates p from D0 — on the whole fit sample, with
//     the model's colours computed by the forward model rebuilt from the
//     table's stored optical constants (refine.h ModelFromTable): D0 and α are
//     not confined to the table's nodes.  It converges first on a subsample
//     of ≤ 1024 of the sample's colours, then polishes on the whole sample
//     and restarts once from that optimum (short searches with a smaller
//     simplex).
//  3. Profiles and intervals: for each fitted global, the objective on a
//     grid of values around the optimum with the other globals re-optimised.
//     The re-optimisation uses the local quadratic model of F at the optimum
//     (gradient and Hessian by central differences in the search
//     coordinates): the others are set to the model's conditional minimum
//     d_o = −H_oo⁻¹ (g_o + H_oc Δ) and F is evaluated there, one evaluation
//     per point (D0 with the film index, not a search coordinate there,
//     through its constraint linearised in (p, T)); where the reduced Hessian
//     is not positive definite (a flat valley) each point is re-optimised by
//     Nelder–Mead, and points beyond the grid are polished by a short
//     Nelder–Mead.
//     The interval, at a stated two-sided level (interval_level, 0.95;
//     z = Φ⁻¹((1 + level)/2) = 1.96), is the set of values whose paired
//     rise over the optimum satisfies
//
//       mean(d) ≤ (z/2) · SE(mean d),
//
//     d_i the difference of pixel i's residual at the profile point and at
//     the optimum, interpolated linearly between profile points.  Why z/2:
//     F is an M-estimator's objective, F(θ) = Σ w_i ρ_i(θ) / Σ w_i.  Along
//     the profile (the others re-optimised) mean(d) ≈ ½ H_p Δ² and
//     SE(mean d) ≈ |Δ| σ_s/√n, with H_p the profile's curvature and s_i
//     pixel i's score along the profile's path; the rule then holds for
//     |Δ| ≤ z σ_s/(H_p √n), and σ_s²/(n H_p²) is exactly the sandwich
//     variance (H⁻¹ V H⁻¹)_jj/n of the global (Huber 1967; with H u = H_p e_j
//     for the path's direction u).  So the interval is the sandwich Wald
//     interval where F is quadratic, and follows the profile's own shape
//     where it is not.  (The rule mean(d) ≤ z·SE gives about 2z standard
//     errors.)  The paired difference is far less noisy than either
//     objective, and no refit per replicate is needed (as a bootstrap
//     would).  SE(mean d) is clustered by image tile (FitSample::tiles,
//     the cluster-robust "sandwich" of Liang & Zeger 1986):
//     SE² = T/(T − 1) Σ_t S_t² / n², S_t = Σ_{i in tile t} (d_i − mean d),
//     so that neighbouring pixels that share a grain's colour or demosaiced
//     noise count as what they are; without tiles, the pixels are taken as
//     independent.  The fit sample is every valid pixel up to the frame's
//     sample size (inversion.h FitSamplePixels: it grows with the frame) and,
//     with --shared-globals, every frame's, so the intervals narrow as
//     1/√(pixels) and 1/√(frames).  An interval that reaches
//     the end of its profile is open there (the true interval is wider;
//     the profile is extended by up to four doubling steps first); a global
//     whose interval is open on both sides, or open on a side short of the
//     axis' end, is flagged not identifiable.
//     Also reported per global: its sandwich standard error (the covariance
//     H⁻¹ V H⁻¹ of all fitted coordinates, V the tile-clustered covariance
//     of the per-pixel scores, from the same central differences as H), the
//     effective number of independent pixels of its score (n · iid
//     variance / clustered variance), and its resolution — the systematic
//     error the fit's θm column leaves (the per-pixel minimum runs along
//     chords between θm nodes): one Newton step of the objective on a
//     column with every θm interval halved, δ = −H⁻¹ (∇F_fine − ∇F), is the
//     change the finer column would make; the chord error is O(h²), so the
//     bias of the fit is about 4/3 · |δ| (Richardson), taken twice over
//     (8/3 · |δ|: the one-step δ fell short of the true shift by half on a
//     noise-free frame, joint_fit.cpp kThetaColumnBiasPerStep) as the
//     chord part of the resolution (with H's diagonal where H has no
//     inverse); its other part is the convergence left,
//     the Newton step −H⁻¹ ∇F the quadratic model would still take.  Both
//     are reported, apart from the statistical interval.  D0 and α are
//     continuous in the fit (no node spacing of theirs enters).  Before the
//     profiles, up to two Newton steps on that model are taken where they
//     lower F: Nelder–Mead stops within tolerances that are many standard
//     errors on nearly noise-free (16-bit) frames.
//     Noise bias.  The residual is a distance from a noisy colour to a
//     curve, and its expectation is not least at the true globals: noise of
//     variance σ² moves the optimum by a bias b ∝ σ² (an errors-in-variables
//     bias; measured on one scene at 1.5–6 DN: the gain's shift grew as σ²,
//     about 2 standard errors at every noise level).  It is estimated by
//     simulation–extrapolation (SIMEX, Cook & Stefanski 1994) to first
//     order: noise of the frame's own SD (noise_sigma_dn, estimated from the
//     frame) is added once more to every sampled colour's codes, which are
//     decoded again; one Newton step from the optimum on that sample,
//     δ₁ = −H⁻¹ (∇F₁ − ∇F₀), is the shift that doubling the noise variance
//     makes, so b ≈ δ₁, and the answer extrapolated to no noise is x* − δ₁.
//     The mean over noise_bias_replicates draws is used.  The same draws
//     are added once more (2σ² added) for δ₂; |δ₂ − 2δ₁| is how far the
//     quadratic extrapolant θ₀ − 3δ₁ + δ₂ lies from the linear one, the
//     correction's model error.  z times the SD of the mean and that error,
//     in quadrature, widen the interval on each side.  Only the identifiable
//     globals are solved for (the others held): solving through a nearly
//     singular Hessian for a global the data do not pin down moved the
//     others by their noise.  Best, lo and
//     hi move by the correction; the profile's own points stay as
//     evaluated.  A global whose |b| exceeds noise_bias_identifiable_ratio
//     times its half-width is flagged not identifiable: the noise, not the
//     data, sets it (a flat valley: every facet flat).
//     Simulated bias (with noise_bias_widen, not with the correction):
//     SIMEX adds noise to codes the camera has already rounded, so it cannot
//     see what rounding to whole codes does when the noise barely dithers
//     it (8-bit frames at 0–1 DN), and where the bias does not grow as σ²
//     its one step from σ² to 2σ² misses part of it (measured, 8-bit at
//     0.5 DN: the gain's mean error −1.6e-4 relative, SIMEX's estimate
//     +5e-5).  So the fit's bias at its own answer is also simulated (the
//     parametric bootstrap's bias estimate, Efron & Tibshirani 1993 §10.2):
//     every sampled colour is replaced by the model's colour that answers it
//     at the optimum (its node's or chord's point, so the table's chord
//     error, which `resolution` carries, is not counted twice), taken back
//     through the camera to codes, given the frame's noise and rounded to
//     whole codes; that sample's truth is the optimum, and one Newton step
//     δ_s = −H⁻¹ (∇F_s − ∇F_m) (∇F_m: on the answering colours themselves,
//     what the differences give at an exact fit) is the fit's bias there.
//     The mean over noise_bias_replicates draws and its SD: each
//     identifiable global's interval becomes the hull of the statistical
//     interval and of that one moved by −δ_s and widened in quadrature by
//     z·SD (simulated_bias, simulated_bias_sd, simulated_bias_widened; the
//     statistical interval is kept as statistical_lo/hi).  It replaces
//     SIMEX's hull (noise_bias is still estimated and reported, and still
//     flags a global not identifiable): it estimates the same noise bias and
//     the rounding's, and with both hulls α's intervals came out wider than
//     its errors warrant.  The answer does not move.  Not with the
//     white-balance fit.
//     interval_min_de (0 by default) adds an optional fixed floor: a value is
//     also inside while mean(d) ≤ interval_min_de.
//     Identifiability is a separate test of the model, not of the data: the
//     range of values whose rise is at most identifiable_de (0.005 ΔE00)
//     must be closed.  Where a valley is flatter than that (every facet
//     flat; the white balance over a narrow colour range) its optimum is set
//     by small systematic effects and can be far off with a narrow
//     statistical interval: measured, D0 116–140 nm for 118 on three seeds
//     of an all-flat frame, each interval ±0.03 nm.  The range is reported
//     (identifiable_lo, identifiable_hi) as what to quote for such a global.
//
// White balance (`--fit white-balance`): per-channel gains
// w = (w_R, w_G, w_B) of the camera model (common/colour/camera_profile.h)
//
//   XYZ_image(w) = M · diag(w) · linear  [+ N · roots(diag(w) · linear)]
//   XYZ_model    = g · XYZ_image(w) · 100
//
// as further globals.  g · M · diag(w) = M · diag(c·w) · (g/c) for any c > 0
// (and the root-polynomial terms are of degree one, Finlayson et al. 2015):
// a common factor of the three gains is the exposure gain, so the data fix
// only two ratios.  w_G = 1 is held (green, the channel nearest to Y, leaves
// g its meaning of exposure), and w_R, w_B are fitted in log w, like g, in
// [white_balance_lo, white_balance_hi].  The camera profile must then have
// gains 1 (the fit replaces them; a profile that fixes them contradicts the
// fit: refused).  Each colour of the sample keeps its linear camera RGB
// (M⁻¹ · XYZ_image, or the profile's Newton inverse with N), so each
// evaluation recomputes XYZ and Lab at the trial gains; without the fit
// nothing changes (the cube roots cached per colour, PreparedSample, and
// every number bit for bit as before: tested against stored values).
//  - Step 1 (white_balance_grid = 1, the default): the grid at w = (1, 1, 1),
//    then (g, w_R, w_B) fitted at its best cell's column by Nelder–Mead and
//    the grid once more at those gains, each cell keeping the lower
//    objective (twice step 1's cost).  0: the first grid only; 3..9: a k × k
//    grid of gains (k² × the cost).  Measured (scripts/white_balance_study,
//    16 scenes): on 0.1° θm tables the three reach the same optimum within
//    3e-4 ΔE00 (the local search finds the gains from 1); on a 0.5° table
//    the first grid alone once stopped in a local minimum 0.0066 ΔE00 higher
//    (D0 1.8 nm off), and otherwise the two differ by ≤ 0.0016 either way.
//  - Step 2 as for the other globals, w_R and w_B among the coordinates.
//  - Step 3 profiles w_R and w_B ("white_balance_r", "white_balance_b") with
//    the same paired-test intervals.  Where the film's colours span a narrow
//    range (facets peaked at 0°), D0, g and the two gains trade along a
//    curved valley, which the quadratic model's prediction leaves: every
//    profile point is then also re-optimised by a short Nelder–Mead from the
//    continuation of the profile's path (EvaluateProfilePoint), for every
//    global.  A gain is identifiable when its interval is closed and within a
//    factor 1 ± white_balance_identifiable_width (2 %) of its centre: where
//    the colours determine the gains their intervals are ±0.25–1.44 %, where
//    they do not ±3.2 % and more, with the optimum wandering inside.
//
// The per-pixel minimum over θm screens every valid θm node with the
// CIEDE2000 metric linearised at the node's colour (a quadratic form,
// cheap and vectorisable) and evaluates the exact ΔE00 at the nodes whose
// screen value is within a factor 1.3 of the smallest (at most
// screen_candidates of them); a pixel farther than ≈ 3 ΔE00 from every node
// is compared with every node the lightness bound ΔE00 ≥ |ΔL′|/S_L does not
// rule out (exact); screen_candidates = 0 evaluates every node (exhaustive,
// the reference the screen is tested against).  The minimum is then made
// continuous in θm along the segments to the best node's θm neighbours.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/colour/ciede2000_bound.h"
#include "common/optics/facet_model.h"
#include "common/table/table.h"
#include "invert/column_search.h"
#include "invert/film_index_fit.h"
#include "invert/global_fit.h"

namespace filmcolor {

// How the per-pixel residuals are averaged.
enum class FitObjective {
  kMean,     // the weighted mean (the paper's)
  kTrimmed,  // the weighted mean of the best (1 − trim) share of the sampled pixels
};
const char* FitObjectiveName(FitObjective o);  // "mean", "trimmed"

// The quantity the white-balance fit's messages name (QuantityError).
inline constexpr char kWhiteBalanceFitQuantity[] = "white-balance fit";

struct JointFitOptions {
  std::optional<double> d0_nm, roughness, gain;  // fixed globals (unset = fitted)
  FitObjective objective = FitObjective::kTrimmed;
  double trim_fraction = 0.05;  // [0, 0.5)
  bool fit_film_index = false;
  FilmIndexFitOptions film_index;
  // White balance (file comment): w_R and w_B fitted, w_G = 1, each within
  // [white_balance_lo, white_balance_hi] (0 < lo < 1 < hi).  `camera` is the
  // profile the sample's XYZ_image came through; its gains must be 1.
  bool fit_white_balance = false;
  CameraProfile camera = SrgbCameraProfile();
  double white_balance_lo = 0.5, white_balance_hi = 2.0;
  // The white balance in step 1: 0 = the grid at w = (1, 1, 1) only; 1 =
  // that, then w fitted at its best cell's column and the grid once more at
  // that w (2 × step 1's cost); k = 3, 5, 7, 9: w_R, w_B each on k log-spaced
  // values within ±white_balance_grid_span of 1 (k² × step 1's cost).
  int white_balance_grid = 1;
  double white_balance_grid_span = 0.15;
  // A gain is identifiable when its interval is closed (step 3's rule) and
  // within a factor 1 ± this of its centre (2 %: twice the 1 %
  // target; see Profiles in joint_fit.cpp for the measurement).
  double white_balance_identifiable_width = 0.02;
  std::size_t coarse_pixels = 256;
  std::size_t coarse_d0_max = 14, coarse_alpha_max = 5;
  int profile_points = 5;  // per global, odd, ≥ 3 (more where the interval is still open)
  // The intervals' two-sided confidence level, in (0, 1) (step 3).
  double interval_level = 0.95;
  // An optional floor: a value is also inside the interval while its
  // objective rise is at most this (ΔE00).  0 (the default): the data alone
  // set the interval; the systematic part is reported apart (resolution).
  double interval_min_de = 0.0;
  // Identifiability (step 3): a global is identifiable when the range of
  // values whose rise is at most this (ΔE00) is closed (and, for a
  // white-balance gain, narrow).  It is a test of the model, not of the
  // data: where a valley of the objective is flatter than this, its
  // optimum is set by small systematic effects (a wrong answer with a
  // narrow statistical interval, seen with every facet flat and with the
  // white balance over a narrow colour range), so the global is flagged.
  double identifiable_de = 0.005;
  // Step 3's resolution estimate (one Newton step on a θm column twice as
  // fine, about 2·n + 1 evaluations at twice a column's cost).
  bool resolution = true;
  // The noise bias (step 3, "Noise bias"): the frame's camera noise per
  // channel in codes (noise_model.h; 0 or NaN: not known, no correction),
  // whether to correct the globals for it, the replicates of added noise
  // it averages, and the sensitivity beyond which a global is flagged not
  // identifiable (the estimated bias above this many of its half-widths).
  std::array<double, 3> noise_sigma_dn{0.0, 0.0, 0.0};
  bool noise_bias_correction = false;  // invert --noise-bias on (docs/invert.md says why it is not the default)
  // invert --noise-bias widen: the bias estimated as for the correction but
  // the optimum not moved; each interval becomes the hull of itself and of
  // the interval the correction would give (shifted by −b and widened by
  // the correction's error), so that it covers the truth on either reading
  // without the correction's variance in the answer.  Ignored with the
  // correction.  The default (invert --noise-bias widen): measured over 200
  // random 8-bit frames it brought g's coverage from 84 % to 93.5 %.
  bool noise_bias_widen = true;
  // With noise_bias_widen (not with the correction): the fit's bias at its
  // own answer, by simulation through the camera (step 3, "Simulated
  // bias"), widens each interval in place of SIMEX's estimate
  // (invert --simulated-bias).
  bool simulated_bias = true;
  int noise_bias_replicates = 4;
  double noise_bias_identifiable_ratio = 3.0;
  std::uint64_t noise_bias_seed = 1;
  // Colours whose model code lies within clip_margin_sigmas noise SDs of 0
  // or full scale are left out of the fit and step 2 runs again without
  // them (clip_censoring.h: the observed clip alone biases the kept pixels).
  bool censor_near_clipping = true;
  double clip_margin_sigmas = 3.0;
  double mismatch_de = 2.0;  // objective above this: model_mismatch
  int screen_candidates = 8;
  double min_lightness = 1.0;  // model nodes darker than this L* are not candidates (the table's rule)
};

// One global's profile: the objective with the other fitted globals
// re-optimised at each value, and its interval.
struct GlobalProfile {
  std::string parameter;  // "d0_nm", "roughness", "gain", "film_index", "white_balance_r", "white_balance_b"
  std::vector<double> value, objective;
  std::vector<double> delta_mean, delta_se;  // paired difference to the optimum and its standard error
  double best = 0, lo = 0, hi = 0;           // the optimum and its interval
  bool lo_open = false, hi_open = false;     // the interval reaches the profile's end there
  bool identifiable = true;                  // see the file comment, step 3
  // The identifiability range (rise ≤ JointFitOptions::identifiable_de);
  // where the global is not identifiable, the answer may be anywhere in it
  // (it, not the statistical interval, is then the range to quote).
  double identifiable_lo = 0, identifiable_hi = 0;
  bool identifiable_lo_open = false, identifiable_hi_open = false;
  bool interval_is_identifiability_range = false;  // not identifiable: lo, hi are that range
  // Step 3, in the global's own unit (NaN where not computed): the sandwich
  // standard error, the θm column's systematic resolution (8/3 |δ|) and
  // the effective number of independent pixels of the global's score.
  double standard_error = std::numeric_limits<double>::quiet_NaN();
  double resolution = std::numeric_limits<double>::quiet_NaN();
  // Its two parts: the θm column's chord error (8/3 |δ|) and the
  // convergence left (the Newton step the quadratic model would still take).
  double resolution_theta_column = std::numeric_limits<double>::quiet_NaN();
  double resolution_convergence = std::numeric_limits<double>::quiet_NaN();
  // The noise bias (step 3): the estimated bias of the uncorrected optimum
  // (uncorrected − corrected, in the global's unit; NaN where not
  // estimated), the SD of that estimate over the replicates' mean, and
  // whether `best`, `lo`, `hi` were corrected by it.
  double noise_bias = std::numeric_limits<double>::quiet_NaN();
  double noise_bias_sd = std::numeric_limits<double>::quiet_NaN();
  // The simulated bias (step 3): the fit's bias at its own answer (the
  // answer less the answer moved by −δ_s, in the global's unit), the SD of
  // that estimate over the replicates' mean, and whether it widened the
  // interval (NaN / false where not estimated).
  // The statistical interval before the noise bias and the simulated bias
  // widened it (lo, hi above are the interval at its level, after them).
  double statistical_lo = std::numeric_limits<double>::quiet_NaN();
  double statistical_hi = std::numeric_limits<double>::quiet_NaN();
  double simulated_bias = std::numeric_limits<double>::quiet_NaN();
  double simulated_bias_sd = std::numeric_limits<double>::quiet_NaN();
  bool simulated_bias_widened = false;
  // |δ₂ − 2δ₁|: the quadratic extrapolant through noise variances σ², 2σ²,
  // 3σ² less the linear one, the correction's model error (step 3).
  double noise_bias_nonlinearity = std::numeric_limits<double>::quiet_NaN();
  // The correction's error as an SD, hypot(noise_bias_sd, nonlinearity / z):
  // what widens the interval, over z (0 where not corrected).
  double noise_bias_error = 0;
  bool noise_bias_corrected = false;
  bool noise_bias_widened = false;  // --noise-bias widen: lo, hi are the hull (best not moved)
  double effective_pixels = std::numeric_limits<double>::quiet_NaN();
};

// The z of a two-sided level: Φ⁻¹((1 + level)/2).
double IntervalZ(double level);

struct JointFit {
  double d0_nm = 0, roughness = 0, gain = 1, objective = 0;
  double start_objective = 0;  // at the best coarse cell (the table's index), on the whole sample
  // With the film index: its model, parameter and Re n at 550 nm.
  std::optional<FilmIndexModel> film_model;
  double film_parameter = 0, film_index_550 = 0;
  // With the white balance: the fitted gains (R, G, B), w_G = 1 held.
  bool white_balance_fitted = false;
  Vec3 white_balance{1.0, 1.0, 1.0};
  // At the edge: the optimum at an axis end, or its interval reaching one.
  bool d0_at_edge = false, roughness_at_edge = false, gain_at_bound = false, film_at_bound = false;
  bool white_balance_at_bound = false;  // w_R or w_B (or its interval) at the search range's end
  bool model_mismatch = false;
  std::vector<GlobalProfile> profiles;
  // Step 3's sandwich covariance H⁻¹ V H⁻¹ of the fitted search coordinates
  // (names in covariance_coordinates: "film_parameter", "d0_nm" or, with the
  // film index, "optical_thickness_nm", "roughness", "log_gain",
  // "log_white_balance_r", "log_white_balance_b"), row-major; empty where
  // the Hessian is not positive definite.
  std::vector<std::string> covariance_coordinates;
  std::vector<double> covariance;
  double sampled_pixels = 0;       // Σ of the sample's weights
  std::uint32_t sample_tiles = 0;  // tiles the sample's pixels lie in (0: not known, taken as independent)
  // Step 1: the coarse grid, objective [iD0][iα] (NaN where not evaluated) and its gains.
  std::vector<double> coarse_d0_nm, coarse_roughness, coarse_objective, coarse_gain;
  std::size_t sample_colours = 0, coarse_colours = 0;
  std::size_t clipped_pixels_left_out = 0;  // valid pixels with a channel at 0, not sampled (set by the caller)
  int evaluations = 0, coarse_evaluations = 0, local_evaluations = 0;  // objective evaluations (all, steps 1, 2)
  // Step 3: profile points re-optimised where the quadratic model was poor
  // (with the white balance: every point, by continuation).
  int profile_polished_points = 0;
  int newton_steps = 0;      // step 3: Newton steps on the quadratic model taken before the profiles
  double objective_uncorrected = std::numeric_limits<double>::quiet_NaN();  // F at the optimum before the noise-bias correction
  int profile_restarts = 0;  // step 3 found a lower point and the fit moved there (at most 2)
  double coarse_s = 0, local_s = 0, profile_s = 0;                     // wall time per step
  // The colours the model put near a clip and left out (clip_censoring.h).
  struct ClipCensoringSummary {
    bool applied = false;
    std::size_t colours = 0;
    double pixels = 0, share = 0;  // sampled pixels left out and their share of the sample
    double margin_sigmas = 0;
  };
  ClipCensoringSummary clip_censoring;
};

// Throws InputError (naming the quantity) for options out of range.
void CheckJointFitOptions(const JointFitOptions& options);

// Fits.  `table` supplies the axes, the coarse grid's colours and the
// bounds; `model` is the table's forward model (refine.h ModelFromTable);
// `sample` the fit sample, `coarse_sample` a smaller one for step 1.
JointFit FitJointGlobals(const Table& table, const FacetFilmModel& model, const CieData& cie,
                         const FitSample& sample, const FitSample& coarse_sample, const JointFitOptions& options);

// One sample's own globals near another fit's (a frame of a shared fit,
// for the batch's homogeneity test): a short Nelder–Mead from `start` (60
// evaluations on the local subsample, 30 on the whole sample), Newton steps
// on the sample's quadratic model, the sandwich standard errors, the
// convergence left as the resolution and the noise-bias correction, with
// the Wald intervals best ± z·SE in `profiles`; no coarse grid and no
// profile points.  Neither the film index nor the white balance.
JointFit FitJointGlobalsNear(const Table& table, const FacetFilmModel& model, const CieData& cie,
                             const FitSample& sample, const JointFit& start, const JointFitOptions& options);

// The θm column (one D0, one α; the table's θm axis) of the fitted model:
// what the per-pixel solve then searches.
Table JointFitColumn(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                     const std::vector<double>& theta_m_deg, double min_lightness);
// The same at several D0 values (ascending; fit.d0_nm is not used): the
// columns of a D0 field (field_fit.h).
Table JointFitTable(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                    const std::vector<double>& d0_nm, const std::vector<double>& theta_m_deg, double min_lightness);

// ---- Building blocks (exposed for tests) -----------------------------------

// ColumnColours and TableColumnColours: invert/column_search.h.

// Per-pixel residuals of a sample against one column at gain g: best ΔE00
// over the column (its best node, screened or exhaustive with candidates =
// 0, then the segments to the neighbouring θm nodes, so that θm is
// continuous); infinity where the column is empty.  With far_exhaustive, a
// pixel whose screen puts it more than ≈ 3 ΔE00 from every node is compared
// with every node a lower bound does not rule out (the linearised
// metric is exact only near the column); without, its screened value (an
// upper bound) is kept.
struct SampleResiduals {
  std::vector<double> delta_e00;
};
// A fit sample with the cube roots of its XYZ (relative to the table's
// white) taken once: Lab at any gain g is then ScaledXyzToLab(·, g, ∛g).
// With the white-balance fit also each colour's linear camera RGB at gains 1
// (`linear_rgb`, XyzToBalanced of its XYZ_image through `camera`), from which
// every evaluation recomputes XYZ at its trial gains.
struct PreparedSample {
  std::vector<ScalableXyz> xyz;  // XYZ_model / white at g = 1
  std::vector<double> weight;
  std::vector<Vec3> linear_rgb;  // empty without the white-balance fit
};
PreparedSample PrepareSample(const FitSample& sample, const Vec3& white);
// The same with linear_rgb through `camera` (whose gains must be 1).
PreparedSample PrepareSample(const FitSample& sample, const Vec3& white, const CameraProfile& camera);
// Trial white-balance gains for BestResiduals: XYZ_image = the camera's
// BalancedToXyz of diag(gains) · linear_rgb, Lab relative to `white`.
struct WhiteBalanceTrial {
  const CameraProfile* camera = nullptr;
  Vec3 gains{1.0, 1.0, 1.0};
  Vec3 white{};
};
SampleResiduals BestResiduals(const PreparedSample& sample, const ColumnColours& column, double gain, int candidates,
                              int threads, bool far_exhaustive = true, const WhiteBalanceTrial* white_balance = nullptr);

// The robust mean of residuals with the sample's weights.
double RobustMean(const std::vector<double>& residual, const std::vector<double>& weight, FitObjective objective,
                  double trim_fraction);

}  // namespace filmcolor
