#include "invert/result_io.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <exception>
#include <fstream>
#include <functional>
#include <stdexcept>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/free_space.h"
#include "common/core/kill_point.h"
#include "common/core/timing.h"
#include "common/io/camera_profile_io.h"
#include "common/io/hdf5_output_file.h"
#include "common/io/hdf5_util.h"
#include "common/io/hdf5_writer.h"
#include "common/io/run_manifest.h"
#include "invert/camera.h"
#include "invert/quicklook.h"

namespace filmcolor {
namespace {

nlohmann::json NumberOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

nlohmann::json WhiteBalanceJson(const JointFit& f, const JointFitOptions& o) {
  nlohmann::json interval = nlohmann::json::object(), identifiable = nlohmann::json::object();
  interval["G"] = {1.0, 1.0};
  identifiable["G"] = true;
  for (const GlobalProfile& p : f.profiles) {
    const std::string channel = p.parameter == "white_balance_r" ? "R" : p.parameter == "white_balance_b" ? "B" : "";
    if (channel.empty()) continue;
    interval[channel] = {p.lo, p.hi};
    identifiable[channel] = p.identifiable;
  }
  return {{"gains", {f.white_balance[0], f.white_balance[1], f.white_balance[2]}},
          {"channels", {"R", "G", "B"}},
          {"held", "G"},
          {"interval", interval},
          {"identifiable", identifiable},
          {"at_bound", f.white_balance_at_bound},
          {"range", {o.white_balance_lo, o.white_balance_hi}},
          {"coarse_grid", o.white_balance_grid},
          {"model", "XYZ_image = M diag(w) linear (+ N roots), XYZ_model = g XYZ_image 100; w_G = 1 because a common "
                    "factor of the gains is the exposure gain g"}};
}

nlohmann::json JointFitJson(const JointFit& f, const JointFitOptions& o) {
  nlohmann::json profiles = nlohmann::json::object();
  bool identifiable = true;
  for (const GlobalProfile& p : f.profiles) {
    profiles[p.parameter] = {{"value", p.value},
                             {"objective", p.objective},
                             {"delta_mean", p.delta_mean},
                             {"delta_se", p.delta_se},
                             {"best", p.best},
                             {"interval", {p.lo, p.hi}},
                             {"interval_open", {p.lo_open, p.hi_open}},
                             {"standard_error", NumberOrNull(p.standard_error)},
                             {"resolution", NumberOrNull(p.resolution)},
                             {"resolution_parts",
                              {{"theta_column", NumberOrNull(p.resolution_theta_column)},
                               {"convergence", NumberOrNull(p.resolution_convergence)}}},
                             {"effective_pixels", NumberOrNull(p.effective_pixels)},
                             {"noise_bias", NumberOrNull(p.noise_bias)},
                             {"noise_bias_sd", NumberOrNull(p.noise_bias_sd)},
                             {"noise_bias_nonlinearity", NumberOrNull(p.noise_bias_nonlinearity)},
                             {"noise_bias_corrected", p.noise_bias_corrected},
                             {"noise_bias_widened", p.noise_bias_widened},
                             {"statistical_interval", {NumberOrNull(p.statistical_lo), NumberOrNull(p.statistical_hi)}},
                             {"simulated_bias", NumberOrNull(p.simulated_bias)},
                             {"simulated_bias_sd", NumberOrNull(p.simulated_bias_sd)},
                             {"simulated_bias_widened", p.simulated_bias_widened},
                             {"identifiable", p.identifiable},
                             {"identifiable_range", {p.identifiable_lo, p.identifiable_hi}},
                             {"interval_kind", p.interval_is_identifiability_range ? "identifiability range"
                                                                                   : "statistical"}};
    identifiable = identifiable && p.identifiable;
  }
  nlohmann::json coarse_objective = nlohmann::json::array();
  for (double v : f.coarse_objective) coarse_objective.push_back(NumberOrNull(v));
  nlohmann::json j = {{"method", "joint"},
                      {"objective", FitObjectiveName(o.objective)},
                      {"trim_fraction", o.objective == FitObjective::kTrimmed ? o.trim_fraction : 0.0},
                      {"objective_value", f.objective},
                      {"d0_nm", f.d0_nm},
                      {"roughness", f.roughness},
                      {"gain", f.gain},
                      {"flags",
                       {{"d0_at_table_edge", f.d0_at_edge},
                        {"roughness_at_table_edge", f.roughness_at_edge},
                        {"gain_at_search_bound", f.gain_at_bound},
                        {"film_index_at_bound", f.film_at_bound},
                        {"white_balance_at_bound", f.white_balance_at_bound},
                        {"model_mismatch", f.model_mismatch},
                        {"identifiable", identifiable}}},
                      {"mismatch_de", o.mismatch_de},
                      {"interval",
                       {{"method", "profile, sandwich threshold"},
                        {"level", o.interval_level},
                        {"z", IntervalZ(o.interval_level)},
                        {"floor_de00", o.interval_min_de},
                        {"identifiable_de00", o.identifiable_de},
                        {"rule",
                         "two-sided interval at `level`: the values whose objective exceeds the optimum's by at most "
                         "z/2 standard errors of the paired per-pixel difference over the fit sample (the sandwich "
                         "Wald interval where the objective is quadratic), standard errors clustered by image tile; "
                         "`resolution` per global is the systematic error of the fit's theta_m column, apart"},
                        {"sampled_pixels", f.sampled_pixels},
                        {"tiles", f.sample_tiles}}},
                      {"covariance",
                       {{"coordinates", f.covariance_coordinates},
                        {"matrix", f.covariance},
                        {"layout", "matrix[i * n + j], the fitted search coordinates (log for the gains)"}}},
                      {"profiles", profiles},
                      {"coarse",
                       {{"d0_nm", f.coarse_d0_nm},
                        {"roughness", f.coarse_roughness},
                        {"objective", coarse_objective},
                        {"layout", "objective[i_d0 * n_roughness + i_roughness]"}}},
                      {"sample_colours", f.sample_colours},
                      {"coarse_colours", f.coarse_colours},
                      {"clipped_pixels_left_out", f.clipped_pixels_left_out},
                      {"near_clip_left_out",
                       {{"applied", f.clip_censoring.applied},
                        {"colours", f.clip_censoring.colours},
                        {"sampled_pixels", f.clip_censoring.pixels},
                        {"share", f.clip_censoring.share},
                        {"margin_sigmas", f.clip_censoring.margin_sigmas},
                        {"rule", "colours whose model code (best node of the fitted theta_m column, through the "
                                 "camera's inverse) lies within margin_sigmas noise SDs of 0 or full scale in a "
                                 "channel, left out and the fit's step 2 run again without them"}}},
                      {"evaluations", f.evaluations},
                      {"evaluations_coarse", f.coarse_evaluations},
                      {"evaluations_local", f.local_evaluations},
                      {"profile_restarts", f.profile_restarts},
                      {"newton_steps", f.newton_steps},
                      {"objective_value_uncorrected", NumberOrNull(f.objective_uncorrected)},
                      {"noise_bias",
                       {{"correction", o.noise_bias_correction},
                        {"mode", o.noise_bias_correction ? "on" : o.noise_bias_widen ? "widen" : "off"},
                        {"sigma_dn", {o.noise_sigma_dn[0], o.noise_sigma_dn[1], o.noise_sigma_dn[2]}},
                        {"replicates", o.noise_bias_replicates},
                        {"identifiable_ratio", o.noise_bias_identifiable_ratio},
                        {"simulated", o.simulated_bias && o.noise_bias_widen && !o.noise_bias_correction},
                        {"method",
                         "first-order SIMEX: the frame's noise added once more to the sample's codes; the Newton "
                         "step on that sample is the bias, subtracted from best, lo and hi (widened by z times its "
                         "replicates' SD)"}}},
                      {"profile_polished_points", f.profile_polished_points},
                      {"seconds", {{"coarse", f.coarse_s}, {"local", f.local_s}, {"profiles", f.profile_s}}},
                      {"node_index", "refers to the theta_m column regenerated at the fitted globals"}};
  if (f.film_model) {
    j["film_index"] = {{"model", FilmIndexModelName(*f.film_model)},
                       {"parameter", f.film_parameter},
                       {"index_550nm", f.film_index_550}};
  }
  if (f.white_balance_fitted) j["white_balance"] = WhiteBalanceJson(f, o);
  return j;
}

// summary.json's blocks of the parts that are types of their own and need
// nothing else (found by nlohmann::json through argument-dependent lookup);
// the blocks that also report options are the functions below.
void to_json(nlohmann::json& j, const FilmIndexFit& f) {
  j = {{"model", FilmIndexModelName(f.model)},
       {"parameter", f.parameter},
       {"at_bound", f.at_bound},
       {"d0_nm", f.d0_nm},
       {"gain", f.gain},
       {"index_550nm", f.index_550},
       {"mean_delta_e00", f.objective},
       {"mean_delta_e00_reference_index", f.start_objective},
       {"evaluations", f.evaluations},
       {"profile", {{"parameter", f.profile_parameter}, {"mean_delta_e00", f.profile_objective}}},
       {"node_index", "refers to the regenerated theta_m column at the fitted index"}};
}

void to_json(nlohmann::json& j, const D0Sweep& s) {
  j = {{"d0_nm", s.d0_nm},
       {"mean_delta_e00", s.mean_delta_e00},
       {"threshold", s.threshold},
       {"below_threshold_nm", {NumberOrNull(s.below_lo_nm), NumberOrNull(s.below_hi_nm)}}};
}

void to_json(nlohmann::json& j, const D0Refinement& d) {
  j = {{"d0_nm", d.d0_nm}, {"mean_delta_e00", d.objective}};
}

void to_json(nlohmann::json& j, const RoughnessGainFit& f) {
  j = {{"roughness", f.roughness}, {"mean_delta_e00", f.objective_per_alpha}, {"gain", f.gain_per_alpha}};
}

void to_json(nlohmann::json& j, const TruthComparison& t) {
  j = {{"compared_pixels", t.compared_pixels},
       {"theta_rms_deg", t.theta_rms_deg},
       {"theta_p95_deg", t.theta_p95_deg},
       {"theta_max_deg", t.theta_max_deg},
       {"d_rms_nm", t.d_rms_nm},
       {"d_p95_nm", t.d_p95_nm},
       {"noise_floor_de00", NumberOrNull(t.noise_floor_de00)},
       {"abs_theta_rms_deg", t.abs_theta_rms_deg},
       {"unambiguous_pixels", t.unambiguous_pixels},
       {"theta_rms_unambiguous_deg", NumberOrNull(t.unambiguous_pixels ? t.theta_rms_unambiguous_deg : NAN)},
       {"d_rms_unambiguous_nm", NumberOrNull(t.unambiguous_pixels ? t.d_rms_unambiguous_nm : NAN)}};
}

namespace {

// summary.json's blocks, one per part of the result (SummaryJson).

nlohmann::json FieldTilesJson(const std::vector<FieldTile>& tiles) {
  nlohmann::json j = nlohmann::json::array();
  for (const FieldTile& tile : tiles)
    j.push_back({{"x", tile.x}, {"y", tile.y}, {"w", tile.w}, {"h", tile.h}, {"pixels", tile.pixels},
                 {"value", NumberOrNull(tile.value)}, {"standard_error", NumberOrNull(tile.standard_error)},
                 {"open", tile.open}, {"identifiable", tile.identifiable}});
  return j;
}

nlohmann::json FieldTestJson(const FieldTest& t) {
  const nlohmann::json tiles = FieldTilesJson(t.tiles);
  return {{"parameter", t.parameter},
          {"tiles", tiles},
          {"systematic", t.systematic},
          {"tiles_used", t.tiles_used},
          {"tiles_identifiable", t.tiles_identifiable},
          {"weighted_mean", NumberOrNull(t.weighted_mean)},
          {"chi_square", t.chi_square},
          {"dof", t.dof},
          {"p_value", t.p_value},
          {"critical_value", NumberOrNull(t.critical_value)},
          {"not_constant", t.not_constant},
          {"plane",
           {{"centre", NumberOrNull(t.plane_centre)},
            {"slope_x", NumberOrNull(t.plane_slope_x)},
            {"slope_y", NumberOrNull(t.plane_slope_y)},
            {"centre_se", NumberOrNull(t.plane_centre_se)},
            {"slope_x_se", NumberOrNull(t.plane_slope_x_se)},
            {"slope_y_se", NumberOrNull(t.plane_slope_y_se)},
            {"layout", "value = centre + slope_x * x + slope_y * y, x and y the region's coordinates scaled to "
                       "[-0.5, 0.5]: a slope is the change across the region"}}},
          {"power_against", t.detect},
          {"power", t.power},
          {"identifiable", t.identifiable}};
}

nlohmann::json FieldSurfaceJson(const FieldSurface& s, const char* unit) {
  nlohmann::json c = nlohmann::json::array(), se = nlohmann::json::array();
  const int terms = s.model == FieldModel::kQuadratic ? 6 : s.model == FieldModel::kPlane ? 3 : 1;
  for (int i = 0; i < terms; ++i) {
    c.push_back(NumberOrNull(s.coefficient[static_cast<std::size_t>(i)]));
    se.push_back(NumberOrNull(s.standard_error[static_cast<std::size_t>(i)]));
  }
  return {{"model", FieldModelName(s.model)},
          {"unit", unit},
          {"coefficients", c},
          {"standard_errors", se},
          {"terms", "1, x, y, x^2, x*y, y^2 (x, y the region's coordinates scaled to [-0.5, 0.5]; as many as the model has)"},
          {"tiles_chi_square", s.chi_square},
          {"tiles_dof", s.dof},
          {"tiles_p_value", s.p_value}};
}

nlohmann::json FieldFitJson(const FieldFit& f) {
  nlohmann::json j = {{"fitted", f.fitted}};
  if (!f.fitted) {
    j["reason"] = f.reason;
    return j;
  }
  j["d0"] = FieldSurfaceJson(f.d0, "nm");
  j["gain"] = FieldSurfaceJson(f.log_gain, "log g");
  j["roughness"] = f.roughness;
  j["roughness_standard_error"] = NumberOrNull(f.roughness_se);
  j["alpha_values"] = f.alpha_values;
  j["alpha_objective"] = f.alpha_objective;
  j["objective_value"] = f.objective;
  j["d0_tiles"] = FieldTilesJson(f.d0_tiles);
  j["gain_tiles"] = FieldTilesJson(f.gain_tiles);
  j["model_columns"] = f.model_columns;
  j["newton_iterations"] = f.stencils;
  j["rule"] =
      "alpha shared, each field-check tile its own D0 and gain (the tiled fit), alpha at the parabola's vertex "
      "of the total objective; each field the weighted least-squares surface of the tiles at that alpha; the "
      "per-pixel solve then at each pixel's own D0 and gain (result.h5 d0_nm, exposure_gain)";
  return j;
}

nlohmann::json FieldCheckJson(const FieldCheck& f) {
  nlohmann::json j = {{"ran", f.ran}};
  if (!f.ran) {
    j["reason"] = f.reason;
    return j;
  }
  j["level"] = f.level;
  j["d0"] = FieldTestJson(f.d0);
  j["gain"] = FieldTestJson(f.gain);
  j["model_columns"] = f.model_columns;
  j["newton_iterations"] = f.stencils;
  j["residual_evaluations"] = f.residual_evaluations;
  j["rule"] =
      "per tile, D0 (then the gain) fitted with the other globals held, its sandwich standard error clustered by "
      "8 x 8 px blocks; chi-square test of one value over the tiles at `level` (not_constant); identifiable when the "
      "test's power against power_against across the region (D0 in nm, the gain as a fraction) is at least 50 %";
  return j;
}

// What the flat field and dark frame applied (invert/flat_field.h); {"applied": false} without.
nlohmann::json FlatFieldJson(const InversionResult& r) {
  if (!r.flat_field || !r.flat_field->field) return {{"applied", false}};
  const FlatField& f = *r.flat_field->field;
  const auto v3 = [](const Vec3& v) { return nlohmann::json{NumberOrNull(v[0]), NumberOrNull(v[1]), NumberOrNull(v[2])}; };
  const auto a3 = [](const std::array<double, 3>& v) {
    return nlohmann::json{NumberOrNull(v[0]), NumberOrNull(v[1]), NumberOrNull(v[2])};
  };
  nlohmann::json j = {
      {"applied", true},
      {"channels", {"R", "G", "B"}},
      {"correction", "corrected_c = (linear_c - dark_c) / F_c in linear camera space (after the profile's tone curve, "
                     "before its gains and matrix); F_c = S_c / S_c(reference), S_c = smooth(flat_c - dark_c), "
                     "dark_c = smooth(dark frame)"},
      {"smoothing", {{"method", "local-linear Gaussian (a plane fitted by Gaussian-weighted least squares; the "
                                "normalised Gaussian filter away from the edges)"},
                     {"sigma_px", f.options.sigma_px},
                     {"noise_factor_interior", f.noise_factor_interior},
                     {"noise_factor_corner", f.noise_factor_corner}}},
      {"reference", FlatReferenceName(f.options.reference)},
      {"reference_level_linear", v3(f.reference_level)},
      {"mean_level_linear", v3(f.mean_level)},
      {"gain_means", f.options.reference == FlatFieldOptions::Reference::kPeak
                         ? "the exposure gain at the flat's brightest point (x, y = reference_x, reference_y; the "
                           "optical axis), in the light there"
                         : "the exposure gain at the flat's mean level over the whole frame"},
      {"quantisation", {{"log_flat_step", r.flat_field->log_flat_step},
                        {"dark_step_linear", r.flat_field->dark_step},
                        {"distinct_corrections", r.flat_field->distinct_corrections}}},
      {"flat_noise_not_in_pixel_noise", "the flat's and dark's smoothed noise (flat_relative_sd) is not added to "
                                        "each pixel's predicted noise"}};
  if (f.has_flat) {
    j["flat"] = {{"file", f.flat_path},
                 {"fnv1a64", f.flat_digest},
                 {"noise_dn", a3(f.flat_noise_dn)},
                 {"min", v3(f.flat_min)},
                 {"max", v3(f.flat_max)},
                 {"flat_relative_sd_interior", v3(f.flat_relative_sd_interior)},
                 {"flat_relative_sd_corner", v3(f.flat_relative_sd_corner)}};
    if (f.reference_x >= 0) {
      j["reference_x"] = f.reference_x;
      j["reference_y"] = f.reference_y;
    }
  } else {
    j["flat"] = nullptr;
  }
  if (f.has_dark) {
    j["dark"] = {{"file", f.dark_path},
                 {"fnv1a64", f.dark_digest},
                 {"noise_dn", a3(f.dark_noise_dn)},
                 {"mean_linear", v3(f.dark_mean_linear)}};
  } else {
    j["dark"] = nullptr;
  }
  return j;
}

// The run: mode, inputs, region, the globals and their flags, the search and the timings.
void RunJson(nlohmann::json& j, const InversionResult& r, const InversionOptions& o, const InversionFiles& files) {
  j["mode"] = r.mode_name;
  j["image"] = files.image;
  j["table"] = files.table;
  j["width"] = r.width;
  j["height"] = r.height;
  j["region"] = {{"x", r.region.x}, {"y", r.region.y}, {"w", r.region.w}, {"h", r.region.h}};
  const bool has_d0 = r.d0_sweep || o.d0_nm || r.joint_fit;
  const bool has_alpha = r.roughness_gain || o.roughness || r.joint_fit;
  j["d0_nm"] = has_d0 ? nlohmann::json(r.d0_fit_nm) : nlohmann::json(nullptr);
  j["roughness"] = has_alpha ? nlohmann::json(r.roughness_fit) : nlohmann::json(nullptr);
  j["gain"] = r.gain_fit;
  j["fitted"] = {{"d0", !o.d0_nm && (r.d0_sweep.has_value() || r.joint_fit.has_value())},
                 {"roughness", !o.roughness && (r.roughness_gain.has_value() || r.joint_fit.has_value())},
                 {"gain", !o.gain}};
  j["d0_at_table_edge"] = r.d0_at_table_edge;
  j["roughness_at_table_edge"] = r.roughness_at_table_edge;
  j["gain_at_search_bound"] = r.gain_at_search_bound;
  if (r.joint_fit) {
    j["global_fit"] = JointFitJson(*r.joint_fit, o.joint);
    j["global_fit"]["fit_sample"] = {
        {"requested", o.fit_sample_pixels > 0 ? nlohmann::json(o.fit_sample_pixels) : nlohmann::json("auto")},
        {"rule", "auto: max(4096, 0.5 % of the valid pixels), at most 65536 pixels, drawn at random (--seed) and "
                 "merged by distinct colour; the intervals narrow as the square root of the sample"}};
  } else if (r.mode_name == "paper") {
    j["global_fit"] = {{"method", "sweep"}};
  }
  j["mean_delta_e00"] = r.mean_delta_e00;
  j["median_delta_e00"] = r.median_delta_e00;
  j["valid_pixels"] = r.valid_pixels;
  j["masked_pixels"] = r.masked_by_reason;
  j["saturation_code"] = r.saturation_code;
  j["distinct_colours"] = r.distinct_colours;
  j["noise"] = {{"sigma_dn", {NumberOrNull(r.noise.sigma_dn[0]), NumberOrNull(r.noise.sigma_dn[1]),
                              NumberOrNull(r.noise.sigma_dn[2])}},
                {"channels", {"R", "G", "B"}},
                {"pairs", r.noise.pairs},
                {"given", r.noise.given},
                {"frame_sigma_dn", {NumberOrNull(r.noise.frame_sigma_dn[0]), NumberOrNull(r.noise.frame_sigma_dn[1]),
                                    NumberOrNull(r.noise.frame_sigma_dn[2])}},
                {"pairs_rejected_as_edges", r.noise.rejected},  // runs left out (edges in any channel)
                {"predicted_delta_e00", {{"median", NumberOrNull(r.noise_de00_median)},
                                         {"p10", NumberOrNull(r.noise_de00_p10)},
                                         {"p90", NumberOrNull(r.noise_de00_p90)}}},
                {"estimator",
                 "per channel, sigma = s / sqrt(2), s the SD of the core of the middle differences of runs of four "
                 "neighbours along rows and columns (valid, no channel at 0 or full scale) whose differences in the "
                 "other two channels all lie within 1.5 of their own SD (runs across mixed pixels move every "
                 "channel and drop out), by iterated truncation at 2.5 s with the truncated normal's variance share "
                 "for whole-code differences, from the MAD's scale, the channels' selections repeated until no "
                 "sigma moves; the predicted dE00 of a colour is sqrt(sum_c sigma_c^2 (dE00 per code of channel "
                 "c)^2) through the camera decode at the fitted gain"}};
  {
    const ModelCheck& m = r.model_check;
    nlohmann::json check = {{"ran", m.ran}};
    if (!m.ran)
      check["reason"] = r.mode_name != "paper" ? "only in paper mode"
                                               : "no noise estimate of the frame (too few neighbour pairs inside "
                                                 "grains, or no noise at all)";
    if (m.ran) {
      check["outlier_k"] = std::isfinite(m.outlier_k) ? nlohmann::json(m.outlier_k) : nlohmann::json("inf");
      check["outlier_pixels"] = m.outlier_pixels;
      check["outlier_grow_k"] = std::isfinite(m.outlier_grow_k) ? nlohmann::json(m.outlier_grow_k) : nlohmann::json("inf");
      check["grown_outlier_pixels"] = m.grown_outlier_pixels;
      check["checked_pixels"] = m.checked_pixels;
      check["unpredicted_pixels"] = m.unpredicted_pixels;
      check["clipped_noise_pixels"] = m.clipped_noise_pixels;
      check["globals_refitted_without_outliers"] = m.refitted_without_outliers;
      check["residual_rms_de00"] = m.residual_rms_de00;
      check["predicted_rms_de00"] = m.predicted_rms_de00;
      check["residual_ratio"] = m.residual_ratio;
      check["residual_ratio_expected"] = 1.0;
      check["residual_ratio_limit"] = m.mismatch_ratio_limit;
      check["model_mismatch"] = m.model_mismatch;
      check["rule"] =
          "a pixel is an outlier (mask 7) when its dE00 exceeds outlier_k times its predicted in-model residual (the "
          "frame's noise orthogonal to the fitted theta_m column, plus the answer's rounding to the theta_m grid), "
          "or outlier_grow_k times it joined to an outlier through 8-connected pixels above outlier_grow_k (mixed "
          "pixels along grain boundaries; grown_outlier_pixels of outlier_pixels); "
          "residual_ratio = RMS dE00 / RMS predicted over the kept pixels, 1 on an in-model frame; above "
          "residual_ratio_limit the frame does not fit the model";
    }
    j["model_check"] = check;
  }
  // The facet length is an assumption of the table, not a fit: colour alone
  // barely tells it (θm → sθm, L → L/s, α → α/s² leaves the colours almost
  // the same), so α and the θm scale hold for this L only.
  j["facet_length"] = {{"assumed_nm", r.facet_length_nm},
                       {"fitted", false},
                       {"note", "the table's facet length L (D = D0 + L tan theta_m) is assumed, not fitted: colour "
                                "alone barely tells it (theta_m -> s theta_m, L -> L/s, alpha -> alpha/s^2 leaves the "
                                "colours almost unchanged), so alpha and the scale of theta_m hold for this L; a table "
                                "made for another L gives another alpha and theta_m scale with the same residual"}};
  j["facet_length"]["used_nm"] = r.used_facet_length_nm;
  if (const auto& t = r.tilt_scale_first_pass) {
    j["facet_length"]["from_height_map"] = {
        {"ratio", t->ratio},
        {"correlation", t->correlation},
        {"colour_theta_m_rms_deg", t->colour_theta_rms_deg},
        {"height_tilt_rms_deg", t->height_tilt_rms_deg},
        {"height_tilt_resolution_deg", t->height_tilt_resolution_deg},
        {"pixels", t->pixels},
        {"rule",
         "--tilt-scale-from-height: a first run at the table's L gave the colour's |theta_m| RMS over the height "
         "map's tilt RMS (its plane removed) on the same pixels; this run used L = the table's L x that ratio "
         "(tan theta_m' = (L_f / L) tan theta_m, paper eq. 1), assuming the colour and the map measure the same "
         "facets"}};
  }
  if (const auto& f = r.facet_length_fit) {
    nlohmann::json& fit = j["facet_length"]["fit"];
    j["facet_length"]["fitted"] = true;
    fit = {{"best_nm", f->best_nm},
           {"lo_nm", f->lo_nm},
           {"hi_nm", f->hi_nm},
           {"lo_open", f->lo_open},
           {"hi_open", f->hi_open},
           {"interval_level", f->interval_level},
           {"identifiable", f->identifiable},
           {"identifiable_lo_nm", f->identifiable_lo_nm},
           {"identifiable_hi_nm", f->identifiable_hi_nm},
           {"identifiable_lo_open", f->identifiable_lo_open},
           {"identifiable_hi_open", f->identifiable_hi_open},
           {"range_nm", {f->range_lo_nm, f->range_hi_nm}},
           {"profile",
            {{"length_nm", f->length_nm},
             {"objective_de00", f->objective},
             {"delta_mean_de00", f->delta_mean},
             {"delta_se_de00", f->delta_se},
             {"d0_nm", f->d0_nm},
             {"roughness", f->roughness},
             {"gain", f->gain},
             {"others_at_table_edge", f->others_at_edge}}},
           {"seconds", f->seconds},
           {"rule",
            "the joint fit (D0, alpha, g) redone at each L of a log-spaced grid on the table's axes; L's interval is "
            "where the paired mean rise of the sampled pixels' residuals over the best L is at most z/2 times its "
            "tile-clustered SE; L is identifiable when that interval and the range of rise <= the identifiability "
            "level are closed inside range_nm; the per-pixel solve uses best_nm when identifiable, else the table's "
            "L (used_nm)"}};
  }
  if (const auto& t = r.tilt_scale)
    j["facet_length"]["height_map"] = {
        {"pixels", t->pixels},
        {"colour_theta_m_rms_deg", NumberOrNull(t->colour_theta_rms_deg)},
        {"height_tilt_rms_deg", NumberOrNull(t->height_tilt_rms_deg)},
        {"ratio", NumberOrNull(t->ratio)},
        {"correlation", NumberOrNull(t->correlation)},
        {"height_tilt_resolution_deg", NumberOrNull(t->height_tilt_resolution_deg)},
        {"map_resolves_tilts", t->map_resolves_tilts},
        {"specimen_tilt_deg", t->specimen_tilt_deg},
        {"note", "information only: the colour's |theta_m| RMS over the height map's tilt RMS on the same pixels, the "
                 "map's best-fit plane (the specimen's tilt) subtracted first; the two measure tilts at different "
                 "scales, and where map_resolves_tilts is false the map's tilts are mostly its quantisation"}};
  if (const auto& t = r.specimen_tilt)
    j["specimen_tilt"] = {
        {"tilt_deg", t->tilt_deg},
        {"direction_deg", t->direction_deg},
        {"theta_m_shift_bound_deg", t->theta_m_shift_bound_deg},
        {"tilt_quantisation_sd_deg", t->tilt_quantisation_sd_deg},
        {"tilt_beyond_quantisation_deg", t->tilt_beyond_quantisation_deg},
        {"d0_shift_bound_nm", t->d0_shift_bound_nm},
        {"d0_interval_half_width_nm", NumberOrNull(t->d0_interval_half_width_nm)},
        {"may_bias_d0", t->may_bias_d0},
        {"note", "the height map's best-fit plane tilts by tilt_deg towards direction_deg (image axes, 0 = +x): in "
                 "the paper's model a turn of the specimen within the plane of its facets' tilts shifts every "
                 "theta_m by the turn and D0 by -L tan(turn) at the same residual, so the colours cannot show it; "
                 "theta_m is the facets' tilt against the microscope's axis and may differ from their tilt against "
                 "the specimen's macro normal by up to theta_m_shift_bound_deg, D0 from the specimen's by up to "
                 "d0_shift_bound_nm; may_bias_d0 when L tan(tilt_beyond_quantisation_deg) exceeds the D0 "
                 "interval's half-width plus its resolution, tilt_beyond_quantisation_deg = max(0, tilt_deg - 2.576 "
                 "tilt_quantisation_sd_deg), the SD the map's height steps leave in its plane"}};
  j["field_check"] = FieldCheckJson(r.field_check);
  j["field_fit"] = FieldFitJson(r.field_fit);
  {
    const FieldCheck& f = r.field_check;
    j["frame_flags"] = {
        {"model_mismatch", r.model_check.model_mismatch || (r.joint_fit && r.joint_fit->model_mismatch)},
        {"outliers", r.model_check.outlier_pixels},
        {"d0_not_constant", f.ran && f.d0.identifiable && f.d0.not_constant},
        {"d0_field_not_identifiable", f.ran && !f.d0.identifiable},
        {"illumination_not_uniform", f.ran && f.gain.not_constant},
        {"illumination_field_not_identifiable", f.ran && !f.gain.identifiable},
        {"white_balance_moves_globals", r.white_balance_check && r.white_balance_check->moves_globals},
        {"specimen_tilt_may_bias_d0", r.specimen_tilt && r.specimen_tilt->may_bias_d0},
        {"facet_length_not_identifiable", r.facet_length_fit && !r.facet_length_fit->identifiable}};
  }
  if (const auto& w = r.white_balance_check)
    j["white_balance_check"] = {
        {"d0_with_nm", w->d0_with_nm},
        {"d0_without_nm", w->d0_without_nm},
        {"combined_half_width_nm", w->combined_half_width_nm},
        {"largest_gain_change", w->largest_gain_change},
        {"moves_globals", w->moves_globals},
        {"note", "the white-balance fit assumes the camera profile's matrix: where D0 with and without it differ by "
                 "more than their intervals combined, or a gain is more than 10 % from 1, the gains are likely "
                 "taking up a wrong matrix (calibrate the camera instead)"}};
  j["flat_field"] = FlatFieldJson(r);
  j["search_points"] = r.search_points;
  j["table_nodes_read"] = r.table_nodes_read;
  const CameraProfileRecord camera = RecordOf(o.camera);
  j["camera_profile"] = {{"id", camera.id},
                         {"hash", camera.hash},
                         {"curve", ToneCurveName(o.camera.curve)},
                         {"gains", {o.camera.gains[0], o.camera.gains[1], o.camera.gains[2]}},
                         {"root_polynomial", o.camera.root_polynomial.has_value()},
                         {"text", camera.text}};
  if (o.camera.curve == ToneCurve::kGamma) j["camera_profile"]["gamma"] = o.camera.gamma;
  j["search"] = {{"method", o.search.exhaustive ? "exhaustive"
                            : o.search.certified ? "certified"
                            : o.search.knn_space == SearchOptions::KnnSpace::kCielab ? "kdtree-lab"
                                                                                     : "kdtree"},
                 {"knn", o.search.knn},
                 {"colour_cache", o.colour_cache},
                 {"proved_exact_pixels", r.proved_exact_pixels}};
  if (o.search.certified && !o.search.exhaustive) {
    const double limit = o.search.certify_max_de00;
    j["search"]["certify_max_de00"] = std::isfinite(limit) ? nlohmann::json(limit) : nlohmann::json("inf");
    j["search"]["certify_every_query_up_to_points"] = o.search.certify_every_query_up_to_points;
    j["search"]["certify_tolerance_de00"] = o.search.certify_tolerance_de00;
  }
  nlohmann::json timings = nlohmann::json::object();
  double total = 0;
  for (const auto& [stage, s] : r.timings_s) {
    timings[stage] = s;
    total += s;
  }
  timings["total"] = total;
  j["timings_s"] = timings;
}

// The paper mode's sweep, the α/gain fit, the D0 refinement and --refine.
void FitsJson(nlohmann::json& j, const InversionResult& r, const InversionOptions& o) {
  if (r.d0_sweep) j["d0_sweep"] = *r.d0_sweep;
  if (o.refine) j["refine"] = {{"colours_tried", r.refine_queries}, {"colours_improved", r.refined_colours}};
  if (r.d0_refinement) j["d0_refinement"] = *r.d0_refinement;
  if (r.roughness_gain) j["roughness_fit"] = *r.roughness_gain;
}

// The order check and the ambiguity.
void AlternativesJson(nlohmann::json& j, const InversionResult& r, const InversionOptions& o) {
  // Fractions of the answered pixels.
  const auto fraction = [&](std::size_t pixels) {
    return r.valid_pixels ? static_cast<double>(pixels) / static_cast<double>(r.valid_pixels) : 0.0;
  };
  j["order_check"] = {{"enabled", r.order_check.has_value()}};
  if (const auto& c = r.order_check) {
    j["order_check"]["period_nm"] = c->period_nm;
    j["order_check"]["thickness_gap_nm"] = c->gap_nm;
    j["order_check"]["delta_e00"] = o.order_de;
    j["order_check"]["ambiguous_pixels"] = c->ambiguous_pixels;
    j["order_check"]["ambiguous_fraction"] = fraction(c->ambiguous_pixels);
  }
  j["ambiguity"] = {{"enabled", r.ambiguity.has_value()}};
  if (const auto& a = r.ambiguity) {
    j["ambiguity"]["delta_e00"] = o.ambiguity_de;
    j["ambiguity"]["neighbourhood_theta_m_deg"] = a->hood.theta_m_deg;
    j["ambiguity"]["neighbourhood_thickness_nm"] = a->hood.thickness_nm;
    j["ambiguity"]["exact"] = a->exact;
    if (a->exact) {  // the exact scan's proof: gaps beyond it are upper bounds
      const double proof = a->proof_gap_de00;
      j["ambiguity"]["proof_gap_de00"] = std::isfinite(proof) ? nlohmann::json(proof) : nlohmann::json("inf");
      j["ambiguity"]["gaps_beyond_proof_pixels"] = a->beyond_proof_pixels;
    }
    j["ambiguity"]["ambiguous_pixels"] = a->ambiguous_pixels;
    j["ambiguity"]["ambiguous_fraction"] = fraction(a->ambiguous_pixels);
  }
}

// Grain mode: the grains and their thickness statistics.
nlohmann::json GrainsJson(const InversionResult& r, const InversionOptions& o) {
  const GrainFit& g = *r.grains;
  const GrainHistogram h = MakeGrainHistogram(g.thickness_nm, 1.0);
  double sum = 0, sq = 0;
  std::size_t fitted = 0;
  for (double d : g.thickness_nm)
    if (std::isfinite(d)) {
      sum += d;
      sq += d * d;
      ++fitted;
    }
  const double mean = fitted ? sum / static_cast<double>(fitted) : 0;
  return {{"count", g.map.grains()},
          {"pixels_in_grains", r.pixels_in_grains},
          {"tolerance_nm", o.grain_grouping.tolerance_nm},
          {"min_pixels", o.grain_grouping.min_pixels},
          {"eight_connected", o.grain_grouping.eight_connected},
          {"window_nm", o.grain_window_nm},
          {"refined_grains", g.refined_grains},
          {"roughness_fitted", r.roughness_gain.has_value()},
          {"thickness_mean_nm", mean},
          {"thickness_sd_nm", fitted > 1 ? std::sqrt(std::max(0.0, (sq - static_cast<double>(fitted) * mean * mean) /
                                                                       static_cast<double>(fitted - 1)))
                                         : 0.0},
          {"thickness_histogram", {{"bin_nm", h.bin_nm}, {"first_edge_nm", h.first_edge_nm}, {"grains", h.count}}}};
}

// The height-map analysis: the flat region and the two-Gaussian tilt fit.
void HeightJson(nlohmann::json& j, const InversionResult& r, const InversionOptions& o) {
  if (!r.height_analysis) return;
  if (r.height_analysis->flat_region) {
    const FlatRegion& f = *r.height_analysis->flat_region;
    j["flat_region"] = {{"x", f.x},
                        {"y", f.y},
                        {"side_px", f.side_px},
                        {"side_um", f.side_um},
                        {"height_range_nm", f.height_range_nm},
                        {"max_tilt_deg", o.flat_max_tilt_deg}};
  }
  {
    const TwoGaussianFit& t = r.height_analysis->tilt_fit;
    j["tilt_fit"] = {{"mean_deg", {t.mean_deg[0], t.mean_deg[1]}},
                     {"sigma_deg", {t.sigma_deg[0], t.sigma_deg[1]}},
                     {"weight", {t.weight[0], t.weight[1]}},
                     {"converged", t.converged},
                     {"samples", r.height_analysis->tilt_histogram.samples}};
  }
}

}  // namespace

nlohmann::json SummaryJson(const InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                           const std::string& run_id) {
  nlohmann::json j;
  if (!run_id.empty()) j["run_id"] = run_id;
  RunJson(j, r, o, files);
  FitsJson(j, r, o);
  AlternativesJson(j, r, o);
  HeightJson(j, r, o);
  if (r.film_index) {
    j["film_index"] = *r.film_index;
    j["film_index"]["range"] = {o.film_index.lo, o.film_index.hi};
  }
  if (r.grains) j["grains"] = GrainsJson(r, o);
  if (r.truth) j["truth"] = *r.truth;
  return j;
}

void WriteResultHdf5(const InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                     const std::string& command_line, const std::string& path, const std::string& run_id) {
  const Hdf5ErrorSilencer silence;
  AtomicOutput out(path, "result file");
  const Hdf5Writer w(OutputPathShown(path));
  {
    Hdf5OutputFile file(out.temp_path(), OutputPathShown(path));  // first declared: closed after every object in it
    const hid_t f = file.get();
    const std::vector<hsize_t> dims = {static_cast<hsize_t>(r.height), static_cast<hsize_t>(r.width)};
    w.Write(f, "theta_m_deg", dims, r.theta_m_deg);
    w.Write(f, "thickness_nm", dims, r.thickness_nm);
    // Paper mode's D0 and α are one value each (root attributes), unless a
    // D0 or gain field was fitted: then D0 (and the gain) per pixel.
    if (r.field_fit.fitted) {
      w.Write(f, "d0_nm", dims, r.d0_nm);
      w.Write(f, "exposure_gain", dims, r.gain_map);
    }
    if (o.mode != InversionMode::kPaper) {
      w.Write(f, "d0_nm", dims, r.d0_nm);
      w.Write(f, "roughness", dims, r.roughness);
    }
    w.Write(f, "delta_e00", dims, r.delta_e00);
    if (!r.theta_m_sd_deg.empty()) {
      w.Write(f, "theta_m_sd_deg", dims, r.theta_m_sd_deg);
      w.Write(f, "thickness_sd_nm", dims, r.thickness_sd_nm);
    }
    if (!r.predicted_residual_de00.empty()) w.Write(f, "predicted_residual_de00", dims, r.predicted_residual_de00);
    w.Write(f, "node_index", dims, r.node_index);
    w.Write(f, "mask", dims, r.mask);
    w.Write(f, "pixel_xy", {dims[0], dims[1], 2}, r.pixel_xy);
    if (r.height_analysis) {
      w.Write(f, "tilt_deg", dims, r.height_analysis->tilt_deg);
      w.Write(f, "height_nm", dims, r.height_analysis->height_nm);
    }
    if (r.order_check) {
      w.Write(f, "order_ambiguous", dims, r.order_check->ambiguous);
      w.Write(f, "order_gap_de00", dims, r.order_check->gap_de00);
    }
    if (const auto& a = r.ambiguity) {
      w.Write(f, "ambiguity_gap_de00", dims, a->gap_de00);
      w.Write(f, "alternative_theta_m_deg", dims, a->alternative_theta_m_deg);
      w.Write(f, "alternative_thickness_nm", dims, a->alternative_thickness_nm);
      w.Write(f, "alternative_d0_nm", dims, a->alternative_d0_nm);
    }
    if (r.grains) {
      const GrainFit& g = *r.grains;
      const hsize_t ng = static_cast<hsize_t>(g.map.grains());
      w.Write(f, "grain_id", dims, g.map.grain_id);
      w.Write(f, "grain_thickness_nm", {ng}, g.thickness_nm);
      w.Write(f, "grain_mean_delta_e00", {ng}, g.mean_delta_e00);
      const std::vector<std::uint64_t> counts(g.map.pixel_count.begin(), g.map.pixel_count.end());
      w.Write(f, "grain_pixel_count", {ng}, counts);
    }
    std::vector<double> sweep;
    if (r.d0_sweep)
      for (std::size_t i = 0; i < r.d0_sweep->d0_nm.size(); ++i) {
        sweep.push_back(r.d0_sweep->d0_nm[i]);
        sweep.push_back(r.d0_sweep->mean_delta_e00[i]);
        sweep.push_back(r.d0_sweep->gain[i]);
      }
    w.Write(f, "d0_sweep", {static_cast<hsize_t>(sweep.size() / 3), 3}, sweep);
    w.Attr(f, "format", "filmcolor-result");
    w.Attr(f, "format_version", 2.0);
    if (!run_id.empty()) w.Attr(f, "run_id", run_id);
    w.Attr(f, "mode", r.mode_name);
    w.Attr(f, "command_line", command_line);
    w.Attr(f, "image", files.image);
    w.Attr(f, "table", files.table);
    w.Attr(f, "height_map", files.height);
    w.Attr(f, "pixel_size_nm", o.pixel_size_nm);
    {
      const CameraProfileRecord camera = RecordOf(o.camera);  // the camera model the codes went through
      w.Attr(f, "camera_profile_id", camera.id);
      w.Attr(f, "camera_profile_hash", camera.hash);
      w.Attr(f, "camera_profile", camera.text);
    }
    w.Attr(f, "region_w", r.region.w);
    w.Attr(f, "region_h", r.region.h);
    w.Attr(f, "mask_codes",
           "0 valid, 1 shadow, 2 saturated, 3 non_finite_height, 4 outside_region, 5 beyond_max_de, "
           "6 ambiguous (answered; another answer within --ambiguity-de), 7 outlier (dE00 beyond --outlier-k "
           "times the pixel's predicted in-model residual; not answered)");
    w.Attr(f, "d0_nm", r.d0_fit_nm);
    w.Attr(f, "roughness", r.roughness_fit);
    w.Attr(f, "gain", r.gain_fit);
    if (r.joint_fit && r.joint_fit->white_balance_fitted) {
      // --fit white-balance: the gains (G held at 1), each fitted one's
      // interval and whether it is identifiable (1) or not (0).
      const JointFit& jf = *r.joint_fit;
      w.Attr(f, "white_balance_gain_r", jf.white_balance[0]);
      w.Attr(f, "white_balance_gain_g", jf.white_balance[1]);
      w.Attr(f, "white_balance_gain_b", jf.white_balance[2]);
      for (const GlobalProfile& p : jf.profiles) {
        if (p.parameter != "white_balance_r" && p.parameter != "white_balance_b") continue;
        const std::string stem = p.parameter == "white_balance_r" ? "white_balance_gain_r" : "white_balance_gain_b";
        w.Attr(f, stem + "_lo", p.lo);
        w.Attr(f, stem + "_hi", p.hi);
        w.AttrInt(f, stem + "_identifiable", p.identifiable ? 1 : 0);
      }
    }
    w.Attr(f, "mean_delta_e00", r.mean_delta_e00);
    w.Attr(f, "median_delta_e00", r.median_delta_e00);
    w.Attr(f, "region_x", r.region.x);
    w.Attr(f, "region_y", r.region.y);
    {
      // summary.json as it is, but for the profile's text: that is the
      // attribute camera_profile already (a LUT profile's text is tens of
      // megabytes, and was stored twice).
      nlohmann::json summary = SummaryJson(r, o, files, run_id);
      summary["camera_profile"].erase("text");
      summary["camera_profile"]["text_in"] = "the result.h5 attribute camera_profile";
      w.Attr(f, "summary_json", summary.dump());
    }
    for (const auto& [stage, s] : r.timings_s) w.Attr(f, "time_" + stage + "_s", s);
    for (const auto& [k, v] : r.table_text_attrs) w.Attr(f, "table_" + k, v);
    for (const auto& [k, v] : r.table_number_attrs) w.Attr(f, "table_" + k, v);
    file.Close();
  }
  out.Commit();
}

const char* QuickLooksName(QuickLooks q) {
  switch (q) {
    case QuickLooks::kNone: return "none";
    case QuickLooks::kBasic: return "basic";
    case QuickLooks::kAll: return "all";
  }
  return "?";
}

namespace {

// A bar chart of (x, y); nothing is written for no bars.
void WriteBarsPng(const std::string& path, const std::vector<double>& x, const std::vector<double>& y,
                  const char* title, const char* x_label, const char* y_label) {
  if (x.empty()) return;
  CurvePlot plot;
  plot.title = title;
  plot.x_label = x_label;
  plot.y_label = y_label;
  plot.bars = true;
  WriteCurvePng(path, x, y, plot);
}

// Histogram of recovered θm (paper Fig. 4.2), one bar per distinct value;
// continuous (refined) values are binned at 0.1°.
void WriteThetaHistogram(const InversionResult& r, const std::string& path) {
  std::vector<double> values;
  for (float t : r.theta_m_deg)
    if (std::isfinite(t)) values.push_back(t);
  std::sort(values.begin(), values.end());
  std::vector<double> x, y;
  std::size_t distinct = 0;
  for (std::size_t i = 0; i < values.size(); ++i) distinct += i == 0 || values[i] != values[i - 1];
  const double bin = distinct > 400 ? 0.1 : 0.0;
  for (std::size_t i = 0; i < values.size();) {
    const double key = bin > 0 ? std::floor(values[i] / bin) : values[i];
    std::size_t j = i;
    while (j < values.size() && (bin > 0 ? std::floor(values[j] / bin) == key : values[j] == values[i])) ++j;
    x.push_back(bin > 0 ? (key + 0.5) * bin : values[i]);
    y.push_back(static_cast<double>(j - i));
    i = j;
  }
  WriteBarsPng(path, x, y, "recovered facet normals (paper Fig. 4.2)", "theta_m (deg)", "pixels");
}

void WriteGrainHistogram(const GrainFit& grains, const std::string& path) {
  const GrainHistogram h = MakeGrainHistogram(grains.thickness_nm, 1.0);
  std::vector<double> gx, gy;
  for (std::size_t b = 0; b < h.count.size(); ++b) {
    gx.push_back(h.first_edge_nm + (static_cast<double>(b) + 0.5) * h.bin_nm);
    gy.push_back(static_cast<double>(h.count[b]));
  }
  WriteBarsPng(path, gx, gy, "grain thickness histogram", "grain thickness (nm)", "grains");
}

void WriteSweepCurve(const D0Sweep& sweep, const std::string& path) {
  CurvePlot sw;
  sw.title = "D0 sweep at theta_m = 0";
  sw.x_label = "D0 (nm)";
  sw.y_label = "mean dE00";
  sw.hlines = {sweep.threshold};
  sw.vlines = {sweep.d0_nm[sweep.best]};
  WriteCurvePng(path, sweep.d0_nm, sweep.mean_delta_e00, sw);
}

// Every quick-look file name (staged in this order).
const std::array<const char*, 8> kQuickLookNames = {
    "theta_m_histogram.png", "d0_sweep.png", "mask.png",      "theta_m.png", "thickness.png",
    "delta_e00.png",         "ambiguity_gap.png", "grain_thickness_histogram.png"};

// Runs independent writes on all threads; the failure of the first failing
// job in order (not in time, so the message does not depend on the schedule)
// is rethrown after every job has finished (each output is atomic on its own).
void RunInParallel(const std::vector<std::function<void()>>& jobs) {
  std::exception_ptr first;
  std::size_t first_at = jobs.size();
#pragma omp parallel for schedule(dynamic)
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    try {
      jobs[i]();
    } catch (...) {
#pragma omp critical(filmcolor_quicklook_error)
      if (i < first_at) {
        first_at = i;
        first = std::current_exception();
      }
    }
  }
  if (first) std::rethrow_exception(first);
}

}  // namespace

void WriteQuickLooks(const InversionResult& r, const std::function<std::string(const char*)>& path_of,
                     QuickLooks which) {
  if (which == QuickLooks::kNone) return;
  std::vector<std::string> paths;  // staged first, on this thread (the stager need not be thread-safe)
  const auto name = [&](const char* file) { return paths.emplace_back(path_of(file)); };
  const auto p = [&](const char* file) -> const std::string& {
    for (std::size_t i = 0; i < kQuickLookNames.size(); ++i)
      if (std::string(kQuickLookNames[i]) == file) return paths[i];
    throw std::logic_error(std::string("not a quick-look: ") + file);
  };
  for (const char* file : kQuickLookNames) name(file);
  std::vector<std::function<void()>> jobs;
  jobs.emplace_back([&] { WriteThetaHistogram(r, p("theta_m_histogram.png")); });
  if (r.d0_sweep) jobs.emplace_back([&] { WriteSweepCurve(*r.d0_sweep, p("d0_sweep.png")); });
  jobs.emplace_back([&] {
    std::vector<std::string> names;
    for (std::uint8_t c = 0; c < kMaskCount; ++c) names.emplace_back(MaskCodeName(c));
    WriteCategoryMapPng(p("mask.png"), r.width, r.height, r.mask, names, "mask");
  });
  if (which == QuickLooks::kAll) {
    jobs.emplace_back([&] {
      WriteMapPng(p("theta_m.png"), r.width, r.height, r.theta_m_deg,
                  MapPlot{"facet tilt theta_m", "deg", ColourMap::kDiverging, 0, 0});
    });
    jobs.emplace_back([&] {
      WriteMapPng(p("thickness.png"), r.width, r.height, r.thickness_nm,
                  MapPlot{"film thickness D = D0 + L tan(theta_m)", "nm", ColourMap::kViridis, 0, 0});
    });
    jobs.emplace_back([&] {
      WriteMapPng(p("delta_e00.png"), r.width, r.height, r.delta_e00,
                  MapPlot{"residual CIEDE2000 dE00", "dE00", ColourMap::kViridis, 0, 0});
    });
    if (r.ambiguity)
      jobs.emplace_back([&] {
        WriteMapPng(p("ambiguity_gap.png"), r.width, r.height, r.ambiguity->gap_de00,
                    MapPlot{"dE00 gap to the best answer outside the neighbourhood", "dE00", ColourMap::kViridis, 0,
                            0});
      });
    if (r.grains && r.grains->map.grains() > 0)
      jobs.emplace_back([&] { WriteGrainHistogram(*r.grains, p("grain_thickness_histogram.png")); });
  }
  RunInParallel(jobs);
}

std::vector<std::string> InversionOutputNames() {
  std::vector<std::string> names(kQuickLookNames.begin(), kQuickLookNames.end());
  const std::vector<std::string> exports = ExportFileNames();
  names.insert(names.end(), exports.begin(), exports.end());
  names.insert(names.end(), {"summary.json", "result.h5", kRunManifestName});
  return names;
}

std::uint64_t InversionOutputBytes(const InversionResult& r, const MapExportOptions& exports) {
  const std::uint64_t pixels = static_cast<std::uint64_t>(r.width) * static_cast<std::uint64_t>(r.height);
  // Always: θm, D, ΔE00 (float32), node_index (int64), mask (uint8), pixel_xy (2 float32).
  std::uint64_t per_pixel = 3 * 4 + 8 + 1 + 2 * 4;
  if (!r.theta_m_sd_deg.empty()) per_pixel += 2 * 4;
  if (!r.predicted_residual_de00.empty()) per_pixel += 4;
  if (r.field_fit.fitted || !r.roughness.empty()) per_pixel += 2 * 4;
  if (r.height_analysis) per_pixel += 2 * 4;
  if (r.order_check) per_pixel += 1 + 4;
  if (r.ambiguity) per_pixel += 4 * 4;
  if (r.grains) per_pixel += 4;
  if (!exports.formats.empty()) per_pixel += 4 * static_cast<std::uint64_t>(ExportFileNames().size());
  constexpr std::uint64_t kQuickLooksAndTextBytes = std::uint64_t{8} << 20;  // PNGs, JSON, attributes
  return pixels * per_pixel + kQuickLooksAndTextBytes;
}

void WriteInversionOutputs(InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                           const std::string& command_line, const std::string& dir, QuickLooks quicklooks,
                           const StageObserver& on_stage, const MapExportOptions& exports,
                           const std::string& run_id) {
  RequireFreeSpace(dir, InversionOutputBytes(r, exports), "--out");
  auto t0 = std::chrono::steady_clock::now();
  const auto done = [&](const std::string& stage) {
    r.timings_s.emplace_back(stage, SecondsSince(t0));
    if (on_stage) on_stage(stage, r.timings_s.back().second);
    t0 = std::chrono::steady_clock::now();
  };
  // Every file is staged and the set moved into place only when all were
  // written, and an earlier run's outputs that this run does not write are
  // removed then: the folder always holds one run.
  StagedOutputs staged;
  const auto final_path = [&](const char* name) { return (std::filesystem::path(dir) / name).string(); };
  const auto stage = [&](const char* name) { return staged.Stage(final_path(name), "output"); };
  WriteQuickLooks(r, stage, quicklooks);
  done("write_quicklooks");
  if (!exports.formats.empty()) {
    WriteMapExports(r, exports, stage);
    done("write_export");
  }
  {
    const std::string text = SummaryJson(r, o, files, run_id).dump(2) + "\n";
    WriteFileBytes(stage("summary.json"), text.data(), text.size(), final_path("summary.json"));
  }
  done("write_summary");
  WriteResultHdf5(r, o, files, command_line, stage("result.h5"), run_id);  // staged last: committed last
  std::vector<std::string> stale;
  for (const std::string& name : InversionOutputNames()) stale.push_back(final_path(name.c_str()));
  // The folder's commit (common/io/run_manifest.h): the earlier run's
  // manifest goes first, so that from the first rename on the folder reads
  // as uncommitted, and this run's is written after the last.
  KillPoint("before_commit");
  WithdrawRunManifest(dir);
  staged.CommitAll(stale);
  KillPoint("before_manifest");
  WriteRunManifest(dir, run_id, "invert", staged.committed());
  done("write_result");
}

}  // namespace filmcolor
