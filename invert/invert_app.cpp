#include "invert/invert_app.h"

#include <omp.h>

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <optional>
#include <ostream>
#include <set>
#include <sstream>

#include "common/cli/cli_util.h"
#include "common/cli/exit_codes.h"
#include "common/cli/cli_validators.h"
#include "common/cli/run_paths.h"
#include "common/core/atomic_file.h"
#include "common/core/run_id.h"
#include "common/core/run_lock.h"
#include "common/io/camera_profile_io.h"
#include "common/io/image_io.h"
#include "common/io/whole_file.h"
#include "common/core/errors.h"
#include "invert/flat_field.h"
#include "invert/batch.h"
#include "invert/calibrate_app.h"
#include "invert/batch_io.h"
#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "invert/map_export.h"
#include "invert/result_io.h"
#include "common/core/text.h"
#include "common/core/timing.h"

namespace filmcolor {
namespace {

const std::vector<std::string> kSignedValueOptions = {"--d0", "--roughness", "--gain"};


// The flag that sets each quantity the library's messages name.
const FlagsByQuantity kFlagsByQuantity = {
    {kHeightUnitQuantity, "--height-unit"},
    {kHeightScaleQuantity, "--height-scale"},
    {inversion_quantity::kMode, "--mode"},
    {inversion_quantity::kFilmIndexFit, "--fit film-index"},
    {inversion_quantity::kFilmIndexRange, "--film-index-range"},
    {kWhiteBalanceFitQuantity, "--fit white-balance"},
    {kFacetLengthFitQuantity, "--fit facet-length"},
    {inversion_quantity::kFacetLength, "--facet-length"},
    {inversion_quantity::kTiltScaleFromHeight, "--tilt-scale-from-height"},
    {inversion_quantity::kD0Refinement, "--d0-refine"},
    {inversion_quantity::kFixedD0, "--d0"},
    {inversion_quantity::kFixedRoughness, "--roughness"},
    {inversion_quantity::kGain, "--gain"},
    {inversion_quantity::kOrderCheck, "--order-check on"},
    {inversion_quantity::kGrainTolerance, "--grain-tolerance"},
    {inversion_quantity::kGrainMinPixels, "--grain-min-px"},
    {inversion_quantity::kGrainWindow, "--grain-window"},
    {inversion_quantity::kRegion, "--roi"},
    {inversion_quantity::kFlatRegion, "--roi flat"},
    {inversion_quantity::kHeightMap, "--height"},
    {inversion_quantity::kPixelSize, "--pixel-size"},
    {inversion_quantity::kTruth, "--truth"},
    {"camera profile", "--camera"},
    {kFlatFieldQuantity, "--flat-field"},
    {kDarkFrameQuantity, "--dark-frame"},
};

double ParseNumber(const std::string& text, const std::string& option) {
  const std::optional<double> v = ParseWholeNumber(text);
  if (!v) throw InputError(option + ": expected a number, got '" + text + "'");
  return *v;
}
// LO:HI of a range option, both numbers (their own checks are the caller's).
std::pair<double, double> ParseRangeOption(const std::string& text, const std::string& option) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) throw InputError(option + ": expected LO:HI, got " + text);
  return {ParseNumber(text.substr(0, colon), option), ParseNumber(text.substr(colon + 1), option)};
}

// `wall_s`: the whole run, from parsing the command line to the last write.
void PrintSummaryTable(const InversionResult& r, const std::string& dir, bool pngs, double wall_s, std::ostream& out) {
  out << std::setprecision(5);
  out << "mode            " << r.mode_name << "\n"
      << "region          " << r.region.x << "," << r.region.y << " " << r.width << " x " << r.height << " px\n";
  if (r.d0_sweep || r.mode_name == "paper") out << "D0              " << r.d0_fit_nm << " nm" << (r.d0_at_table_edge ? "  (AT THE TABLE EDGE)" : "") << "\n";
  if (r.mode_name != "free") out << "roughness       " << r.roughness_fit << (r.roughness_at_table_edge ? "  (AT THE TABLE EDGE)" : "") << "\n";
  out << "gain            " << r.gain_fit << (r.gain_at_search_bound ? "  (AT THE SEARCH BOUND)" : "") << "\n"
      << "mean dE00       " << r.mean_delta_e00 << "\n"
      << "median dE00     " << r.median_delta_e00 << "\n"
      << "valid pixels    " << r.valid_pixels << "\n";
  if (r.proved_exact_pixels < r.valid_pixels)
    out << "not proved      " << r.valid_pixels - r.proved_exact_pixels
        << " (valid pixels whose node is not proved the exact dE00 minimum: --search kdtree, or beyond "
           "--certify-max-de)\n";
  for (const auto& [reason, n] : r.masked_by_reason)
    if (n) out << "masked " << std::left << std::setw(9) << reason.substr(0, 9) << std::right << n << " (" << reason << ")\n";
  if (r.height_analysis && r.height_analysis->flat_region) {
    const FlatRegion& f = *r.height_analysis->flat_region;
    out << "flat region     " << f.x << "," << f.y << " side " << f.side_px << " px = " << f.side_um
        << " um, height range " << f.height_range_nm << " nm\n";
  }
  if (r.height_analysis) {
    const TwoGaussianFit& t = r.height_analysis->tilt_fit;
    out << "tilt fit        " << t.mean_deg[0] << " / " << t.mean_deg[1] << " deg (sigma " << t.sigma_deg[0] << " / "
        << t.sigma_deg[1] << ", weight " << t.weight[0] << " / " << t.weight[1] << ")\n";
  }
  if (r.order_check)
    out << "order check     " << r.order_check->ambiguous_pixels << " px with another interference order within "
        << "the dE00 margin (thickness gap >= " << r.order_check->gap_nm << " nm)\n";
  if (const auto& a = r.ambiguity)
    out << "ambiguous       " << a->ambiguous_pixels << " px with another answer within the dE00 margin outside "
        << "|dtheta_m| <= " << a->hood.theta_m_deg << " deg, |dD| < " << a->hood.thickness_nm << " nm"
        << (a->exact ? "" : " (kd-tree candidates: a lower bound)") << "\n";
  if (r.film_index)
    out << "film index      " << FilmIndexModelName(r.film_index->model) << " " << r.film_index->parameter
        << " (n(550 nm) = " << r.film_index->index_550 << ", D0 " << r.film_index->d0_nm << " nm; mean dE00 "
        << r.film_index->objective << " vs " << r.film_index->start_objective << " at the table's index)"
        << (r.film_index->at_bound ? "  (AT THE RANGE BOUND)" : "") << "\n";
  if (r.joint_fit && r.joint_fit->white_balance_fitted) {
    const JointFit& f = *r.joint_fit;
    out << "white balance   R " << f.white_balance[0] << ", G 1 (held), B " << f.white_balance[2];
    for (const GlobalProfile& p : f.profiles)
      if (p.parameter == "white_balance_r" || p.parameter == "white_balance_b")
        out << "; " << (p.parameter == "white_balance_r" ? "R" : "B") << " in [" << p.lo << ", " << p.hi << "]"
            << (p.identifiable ? "" : " NOT IDENTIFIABLE");
    out << (f.white_balance_at_bound ? "  (AT THE RANGE BOUND)" : "") << "\n";
  }
  if (r.grains)
    out << "grains          " << r.grains->map.grains() << " grains covering " << r.pixels_in_grains << " px"
        << (r.grains->refined_grains ? ", " + std::to_string(r.grains->refined_grains) + " refined" : "") << "\n";
  if (r.truth)
    out << "truth           theta_m RMS " << r.truth->theta_rms_deg << " deg (p95 " << r.truth->theta_p95_deg
        << "), D RMS " << r.truth->d_rms_nm << " nm, noise floor " << r.truth->noise_floor_de00 << " dE00 over "
        << r.truth->compared_pixels << " px\n";
  double stages = 0;
  for (const auto& [stage, s] : r.timings_s) stages += s;
  out << "time            " << wall_s << " s (reading, solving and writing; the stages on stderr add up to "
      << stages << " s)\n"
      << "outputs         " << dir << (pngs ? "/{result.h5,summary.json,*.png}\n" : "/{result.h5,summary.json}\n");
}

// Everything the command line sets: the inversion's options and files,
// and the raw values that ApplySettings turns into options.
struct CliSettings {
  InversionOptions o;
  InversionFiles files;
  std::vector<std::string> images;  // --image, once (a single run) or more (a batch)
  std::string image_list;           // --images LIST (a batch)
  bool shared_globals = false, resume = false;
  int frames_at_once = 0;
  bool quiet = false, no_cache = false, no_ambiguity = false;
  int threads = 0;
  double max_memory_gib = 16.0;  // --max-memory: what one file read may hold (ReadLimits)
  std::string out_dir, mode = "paper", roi, gain = "auto", search = "certified", d0, roughness, max_de,
              certify_max_de = FormatNumber(SearchOptions{}.certify_max_de00),
              alternative_proof_de = FormatNumber(InversionOptions{}.alternative_proof_de);
  std::string d0_method = "joint", fit_objective = "trimmed", order_check = "auto", ambiguity = "auto";
  std::string noise_bias = "widen", simulated_bias = "on", near_clip = "on", saturation_level = "0", fit_sample = "auto";
  std::string outlier_k = FormatNumber(ModelCheckOptions{}.outlier_k);
  std::string noise_sd;  // --noise-sd (empty: estimated from the frame)
  std::string outlier_grow_k = FormatNumber(ModelCheckOptions{}.outlier_grow_k);
  CLI::Option* outlier_grow_k_option = nullptr;
  std::string field_check = "on", d0_field = "auto", gain_field = "auto";
  std::string quicklooks = "basic", export_formats = "none";
  std::vector<std::string> fit_extra;  // --fit film-index,white-balance
  std::string film_index_model = "scale", film_index_range, white_balance_range, facet_length_range;
  std::string camera;  // --camera profile.json (empty: the sRGB default)
  std::string flat_field, dark_frame, flat_reference = "peak";  // --flat-field, --dark-frame (empty: none)
  double flat_sigma_px = FlatFieldOptions{}.sigma_px;
  bool gain_field_given = false;  // --gain-field on the command line
};

// Inputs, outputs, the fixed globals, masks and the search.
void AddInputOptions(CLI::App& app, CliSettings& c) {
  app.add_option("--image", c.images,
                 "Microscope image (PNG/TIFF/BMP/JPEG, 8/16-bit RGB); given more than once, a batch (as --images)")
      ->take_all()
      ->expected(1);
  app.add_option("--table", c.files.table, "Table from `lutgen table` (.h5)")->required();
  app.add_option("--out", c.out_dir, "Output folder (created if missing; its parent must exist)")->required();
  app.add_option("--quicklooks", c.quicklooks,
                 "Quick-look PNGs: none, basic (theta_m histogram, D0 sweep, mask) or all (also the full-size "
                 "theta_m, thickness, dE00 and ambiguity maps); the maps themselves are in result.h5")
      ->check(CLI::IsMember({"none", "basic", "all"}))
      ->capture_default_str();
  app.add_option("--export", c.export_formats,
                 "Maps for Fiji/ImageJ and napari besides result.h5: none, or a comma-separated list of: tiff "
                 "(one float32 TIFF per map, NaN where masked, calibrated in um when --pixel-size is given; "
                 "docs/invert.md)")
      ->check(CLI::Validator(
          [](std::string& text) -> std::string {
            try {
              ParseExportFormats(text, "--export");
              return {};
            } catch (const InputError& e) {  // CLI11 names the option itself
              const std::string message = e.what();
              return message.substr(message.find(": ") + 2);
            }
          },
          "none|" + ExportFormatNames() + "[,...]"))
      ->capture_default_str();
  app.add_option("--mode", c.mode,
                 "paper: global D0, roughness, gain; free: every pixel over all axes; grain: one thickness per "
                 "grain, theta_m per pixel (a table made at --facet-length 0)")
      ->check(CLI::IsMember({"paper", "free", "grain"}))
      ->capture_default_str();
  app.add_option("--roi", c.roi, "Crop x,y,w,h before any work, or 'flat' for the largest flat square");
  app.add_option("--height", c.files.height, "Height map: float TIFF, 16-bit PNG/TIFF, CSV, or file.h5:/dataset");
  app.add_option("--height-unit", c.files.height_options.unit, "Unit of the height values")
      ->check(CLI::IsMember({"um", "nm"}))
      ->capture_default_str();
  app.add_option("--height-scale", c.files.height_options.scale, "Height per code of a 16-bit height image")
      ->capture_default_str();
  app.add_option("--pixel-size", c.o.pixel_size_nm, "Pixel pitch in nm")->check(FiniteIn(1e-3, 1e9))
      ->capture_default_str();
  app.add_option("--max-memory", c.max_memory_gib,
                 "Refuse an input file (table, image, height map, truth) whose sizes would need more memory than "
                 "this to read, before reading it (GiB, per file)")
      ->check(FiniteIn(1e-6, 1e6))
      ->capture_default_str();
  app.add_option("--camera", c.camera,
                 "Camera profile (JSON from `invert calibrate`, docs/file-formats.md): its tone curve, gains and "
                 "matrix turn codes into XYZ_image; default the sRGB camera");
  app.add_option("--flat-field", c.flat_field,
                 "An image of a uniform reference through the same optics and camera (the frame's size before --roi "
                 "and bit depth): each pixel is divided by it, smoothed and normalised, in linear camera space "
                 "(docs/invert.md); the gain field then defaults to constant");
  app.add_option("--dark-frame", c.dark_frame,
                 "A frame taken with no light (the frame's size and bit depth): subtracted, smoothed, from the frame "
                 "and the flat in linear camera space");
  app.add_option("--flat-sigma", c.flat_sigma_px,
                 "The SD in px of the local-linear Gaussian smoothing of the flat and the dark")
      ->check(FiniteIn(0.5, 256))
      ->capture_default_str();
  app.add_option("--flat-reference", c.flat_reference,
                 "Normalise the flat to its value at its brightest point (peak: the optical axis, whose colour and "
                 "exposure are kept; g is the gain there) or to each channel's mean over the frame (mean)")
      ->check(CLI::IsMember({"peak", "mean"}))
      ->capture_default_str();
  app.add_option("--gain", c.gain, "Exposure gain g (XYZ_model = g XYZ_image 100), or auto")->capture_default_str();
  app.add_option("--d0", c.d0, "Fix the macro thickness D0 (nm; a node of the table's axis)");
  app.add_option("--roughness", c.roughness, "Fix the lobe exponent alpha (a node of the table's axis)");
  app.add_option("--shadow-l", c.o.shadow_l, "Pixels with image L* (gain 1) below this are shadow")->capture_default_str();
  app.add_option("--saturation-level", c.saturation_level,
                 "Pixels with a channel at or above this code are saturated: 0 (exactly full scale), a code, or auto "
                 "(full scale less 3 noise SDs of the frame, estimated from it, at most 5 % of full scale)")
      ->capture_default_str();
  app.add_option("--max-de", c.max_de, "Mask pixels whose best dE00 exceeds this (default: none)");
  app.add_option("--knn", c.o.search.knn,
                 "kd-tree candidates re-ranked by CIEDE2000 (certified: the first ones, speed only; kdtree: more "
                 "finds the exact minimum more often, a slower solve; docs/performance.md)")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  app.add_option("--search", c.search,
                 "certified (the exact CIEDE2000 minimum: the kd-tree's --knn candidates, widened until a proved "
                 "bound rules out every other node), kdtree (FLANN over the CIEDE2000-compressed space phi + "
                 "CIEDE2000 re-rank of --knn candidates: approximate, faster in free mode), kdtree-lab (the same "
                 "over CIELAB, as the first releases; less often the exact minimum) or exhaustive (exact CIEDE2000 "
                 "to every node, the reference)")
      ->check(CLI::IsMember({"kdtree", "kdtree-lab", "certified", "exhaustive"}))
      ->capture_default_str();
  app.add_option("--certify-max-de", c.certify_max_de,
                 "certified, on a searched slice of more than " +
                     std::to_string(SearchOptions{}.certify_every_query_up_to_points) +
                     " nodes (free mode's table; a smaller one, as paper mode's, is proved for every pixel): prove "
                     "the answer for pixels whose exact minimum is within this dE00 (inf: every pixel); a pixel "
                     "with no node that close keeps the best found within it, reported as not proved. The "
                     "search's work grows as the cube of this")
      ->capture_default_str();
  app.add_option("--certify-tolerance", c.o.search.certify_tolerance_de00,
                 "certified, free mode's nearest node: prove each answer within this dE00 of the exact minimum "
                 "instead of the minimum itself (0: exact); near-ties closer than this are not told apart, and "
                 "the search's work falls with it")
      ->check(FiniteIn(0, 100))
      ->capture_default_str();
  app.add_flag("--no-colour-cache", c.no_cache, "Invert every pixel, not every distinct colour once (for timing)");
  app.add_option("--flat-max-tilt", c.o.flat_max_tilt_deg, "Largest tilt in the flat region (deg)")->check(FiniteIn(0, 89))
      ->capture_default_str();
  app.add_option("--tilt-bin", c.o.tilt_bin_deg, "Tilt histogram bin width (deg)")->check(FiniteIn(1e-3, 90))
      ->capture_default_str();
  app.add_option("--fit-sample", c.fit_sample,
                 "Pixels sampled for the global fits, or auto: 0.5 % of the valid pixels, at least 4096 and at most "
                 "65536 (the intervals narrow as the square root of the sample)")
      ->capture_default_str();
  app.add_option("--seed", c.o.seed, "Seed of the fit sample")->capture_default_str();
  app.add_option("--threads", c.threads, "OpenMP threads (0 = all cores)")->capture_default_str();
  app.add_flag("--quiet", c.quiet, "No progress on stderr");
}

// Many frames in one process (invert/batch.h, docs/invert.md "Many frames").
void AddBatchOptions(CLI::App& app, CliSettings& c) {
  app.add_option("--images", c.image_list,
                 "A batch: a text file of image[,height-map] lines (blank lines and # comments skipped, paths "
                 "relative to the file's folder); --out then holds one folder per frame and batch_summary.csv/json. "
                 "Exit code 4 when some frames failed");
  app.add_flag("--shared-globals", c.shared_globals,
               "Batch, paper mode: fit D0, roughness and gain once, jointly over a sample of every frame (one "
               "sample, one anodizing run), then invert every frame with them; default: fitted per frame");
  app.add_flag("--resume", c.resume,
               "Batch: finish the interrupted batch in --out (same command line): frames whose folder is still the "
               "run its batch_summary row names are kept, the others run again");
  app.add_option("--frames-at-once", c.frames_at_once,
                 "Batch: frames inverted at once, the threads split between them (0 = one per thread)")
      ->check(CLI::Range(0, 4096))
      ->capture_default_str();
}

// The global fits (joint and sweep) and --refine.
void AddFitOptions(CLI::App& app, CliSettings& c) {
  app.add_option("--d0-method", c.d0_method,
                 "Paper mode: joint (D0, roughness and gain together by the per-pixel fit, continuous, with "
                 "profiles and intervals) or sweep (the paper's theta_m = 0 sweep for D0, then roughness and gain)")
      ->check(CLI::IsMember({"joint", "sweep"}))
      ->capture_default_str();
  app.add_option("--fit-objective", c.fit_objective,
                 "Joint fit: mean of the per-pixel dE00 (the paper's) or trimmed (the best 1 - --fit-trim of the "
                 "sampled pixels, so that outliers do not drag the globals)")
      ->check(CLI::IsMember({"mean", "trimmed"}))
      ->capture_default_str();
  app.add_option("--fit-trim", c.o.joint.trim_fraction, "Joint fit: share of the worst sampled pixels left out")
      ->check(CLI::Range(0.0, 0.49))
      ->capture_default_str();
  app.add_option("--interval-level", c.o.joint.interval_level,
                 "Joint fit: the two-sided confidence level of every global's interval (profile rule with the "
                 "sandwich threshold, standard errors clustered by image tile)")
      ->check(CLI::Range(0.5, 0.9999))
      ->capture_default_str();
  app.add_option("--noise-sd", c.noise_sd,
                 "The camera noise SD in DN, one value or R,G,B, instead of the frame's own estimate (which "
                 "neighbours that share colour across grain boundaries inflate: defocus, demosaicing, JPEG)");
  app.add_option("--noise-bias", c.noise_bias,
                 "Joint fit: the bias that the frame's noise gives a distance objective, estimated by SIMEX with "
                 "the noise estimated from the frame: 'widen' (the default) leaves the answer and widens each "
                 "interval to also cover the corrected one; 'on' corrects D0, roughness and gain (on 8-bit frames "
                 "at 0.5-3 DN its own variance exceeded the bias it removes); 'off' neither")
      ->check(CLI::IsMember({"on", "off", "widen"}))
      ->capture_default_str();
  app.add_option("--simulated-bias", c.simulated_bias,
                 "Joint fit, with --noise-bias widen: widen each interval to cover the fit's bias at its own "
                 "answer, simulated by taking each sampled colour's model answer through the camera with the "
                 "frame's noise and rounding to whole codes, in place of SIMEX's estimate (which cannot see the "
                 "rounding: on 8-bit frames at 0.5 DN it had the wrong sign), or off (SIMEX's widening)")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  app.add_option("--near-clip", c.near_clip,
                 "Joint fit: leave out the colours whose model code lies within --near-clip-margin noise SDs of 0 "
                 "or full scale (the observed clip alone biases the pixels kept just below it), or off")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  app.add_option("--near-clip-margin", c.o.joint.clip_margin_sigmas,
                 "Joint fit: the margin of --near-clip in noise SDs of the frame")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_option("--interval-de", c.o.joint.interval_min_de,
                 "Joint fit: an optional floor: a value is also inside its interval while its objective rise is at "
                 "most this dE00 (0: the data alone set the interval)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  app.add_option("--mismatch-de", c.o.joint.mismatch_de,
                 "Joint fit: a fitted mean dE00 above this is flagged as model mismatch")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--outlier-k", c.outlier_k,
                 "Paper mode: mask a pixel as an outlier (code 7, no answer) when its dE00 exceeds this many times "
                 "its predicted in-model residual from the frame's noise; inf = no outlier mask")
      ->capture_default_str();
  c.outlier_grow_k_option =
      app.add_option("--outlier-grow-k", c.outlier_grow_k,
                     "Paper mode: grow the outlier mask from its outliers into 8-connected pixels whose dE00 exceeds "
                     "this many times their predicted residual (mixed pixels along grain boundaries); at most "
                     "--outlier-k (a larger default is lowered to it); inf = no growth")
          ->capture_default_str();
  app.add_option("--mismatch-ratio", c.o.model_check.mismatch_ratio,
                 "Paper mode: flag model_mismatch when the RMS residual of the kept pixels exceeds this many times "
                 "the RMS the frame's noise predicts (1 on an in-model frame)")
      ->check(CLI::Range(1.0001, 1e6))
      ->capture_default_str();
  app.add_option("--field-check", c.field_check,
                 "Paper mode, joint fit: test per tile whether D0 and the light are the same over the frame "
                 "(flags d0_not_constant, illumination_not_uniform), or off")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  app.add_option("--d0-field", c.d0_field,
                 "Paper mode, joint fit: D0 over the frame: constant, plane, quadratic, or auto (a plane or quadratic "
                 "where the field check finds D0 not constant and identifiable)")
      ->capture_default_str();
  app.add_option("--gain-field", c.gain_field,
                 "Paper mode, joint fit: the exposure gain over the frame (uneven light): constant, plane, quadratic "
                 "(in log g; covers a radial fall-off), or auto (where the field check finds it not uniform)")
      ->capture_default_str();
  app.add_option("--field-tiles", c.o.field_check.tiles_x, "The field check's tiles per side (N x N)")
      ->check(CLI::Range(2, 64))
      ->capture_default_str();
  app.add_option("--field-pixels", c.o.field_check.pixels_per_tile, "The field check's pixels drawn per tile")
      ->check(CLI::Range(16, 1 << 20))
      ->capture_default_str();
  app.add_option("--profile-points", c.o.joint.profile_points, "Joint fit: points per global's profile (odd)")
      ->check(CLI::Range(3, 41))
      ->capture_default_str();
  app.add_flag("--d0-refine", c.o.d0_refine,
               "Paper mode, --d0-method sweep: refine D0 after the sweep by the per-pixel fit (see README)");
  app.add_option("--d0-refine-window", c.o.d0_refine_window_nm, "Half-width of the D0 refinement (nm)")
      ->check(FiniteIn(0, 1e4))
      ->capture_default_str();
  app.add_flag("--refine", c.o.refine,
               "Refine each pixel's answer continuously with the forward model between the neighbouring table "
               "nodes: theta_m (paper), D0 and theta_m (free), the grain thickness and theta_m (grain); never "
               "worse than the node");
}

// The order check, the ambiguity, grain mode, the film index and the truth.
void AddAnalysisOptions(CLI::App& app, CliSettings& c) {
  app.add_option("--order-check", c.order_check,
                 "Report pixels where a node of another interference order is within --order-de (auto: when the "
                 "searched nodes span more than two orders)")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  app.add_option("--order-de", c.o.order_de, "dE00 margin of the order check")->check(FiniteIn(0, 100))
      ->capture_default_str();
  app.add_option("--ambiguity", c.ambiguity,
                 "The ambiguity search (ambiguity maps, mask code 'ambiguous'): auto = on in paper and grain modes, "
                 "off in free mode (where D0 and theta_m trade along the table and nearly every pixel is ambiguous)")
      ->check(CLI::IsMember({"auto", "on", "off"}))
      ->capture_default_str();
  app.add_flag("--no-ambiguity", c.no_ambiguity, "The same as --ambiguity off");
  app.add_option("--ambiguity-de", c.o.ambiguity_de,
                 "Pixels whose best answer outside the neighbourhood is within this dE00 of the answer are marked "
                 "'ambiguous' (mask 6; the answer is kept)")
      ->check(FiniteIn(0, 100))
      ->capture_default_str();
  app.add_option("--ambiguity-theta", c.o.ambiguity_theta_deg,
                 "Neighbourhood half-width in theta_m (deg; at least the table's theta_m step)")
      ->check(FiniteIn(0, 90))
      ->capture_default_str();
  app.add_option("--alternative-proof-de", c.alternative_proof_de,
                 "The ambiguity's and the order check's alternatives are proved the best outside the neighbourhood "
                 "when their gap is at most this dE00 (and at least up to the check's margin); a larger gap is the "
                 "best found, an upper bound (inf: prove every gap)")
      ->capture_default_str();
  app.add_option("--ambiguity-candidates", c.o.ambiguity_candidates,
                 "kd-tree candidates for the ambiguity search on slices above 4096 nodes")
      ->check(CountIn(1, 65536))
      ->capture_default_str();
  app.add_option("--grain-tolerance", c.o.grain_grouping.tolerance_nm,
                 "Grain mode: neighbours join a grain when their thickness estimates differ by at most this (nm)")
      ->check(FiniteIn(0, 1e4))
      ->capture_default_str();
  app.add_option("--grain-min-px", c.o.grain_grouping.min_pixels,
                 "Grain mode: smaller connected regions are not grains (their pixels keep per-pixel answers)")
      ->check(CountIn(1, 1000000000))
      ->capture_default_str();
  app.add_flag("--grain-8-connected", c.o.grain_grouping.eight_connected, "Grain mode: join diagonal neighbours too");
  app.add_option("--grain-window", c.o.grain_window_nm,
                 "Grain mode: table D0 values tried beyond a grain's range of per-pixel estimates (nm)")
      ->check(FiniteIn(0, 1e4))
      ->capture_default_str();
  app.add_option("--fit", c.fit_extra,
                 "Extra globals to fit in paper mode's joint fit, comma-separated: 'film-index' (the film's index "
                 "scale or void fraction, see --film-index-model), 'white-balance' (the camera's red and blue "
                 "channel gains, green held at 1; the camera profile's gains must be 1), 'facet-length' (the "
                 "facet length L of D = D0 + L tan theta_m, profiled over --facet-length-range; used only where "
                 "identifiable, which colour alone seldom makes it)")
      ->delimiter(',')
      ->check(CLI::IsMember({"film-index", "white-balance", "facet-length"}));
  app.add_option("--facet-length-range", c.facet_length_range,
                 "--fit facet-length: LO:HI of L in nm (default half to twice the table's L)");
  app.add_option("--facet-length-points", c.o.facet_length.points,
                 "--fit facet-length: log-spaced values of L profiled (each a joint fit)")
      ->check(CLI::Range(5, 33))
      ->capture_default_str();
  app.add_option("--facet-length", c.o.facet_length_nm,
                 "Paper mode: use this facet length L (nm) instead of the table's; the table is regenerated on its "
                 "axes at L and the globals fitted there")
      ->check(FiniteIn(1e-3, 1e9));
  app.add_flag("--tilt-scale-from-height", c.o.tilt_scale_from_height,
               "Paper mode with --height: invert once at the table's L, then again at L times the ratio of the "
               "colour's |theta_m| RMS to the height map's tilt RMS (its plane removed). Assumes both measure the "
               "same facets (the paper's map works at a coarser scale); refused where the map's tilt resolution "
               "exceeds a third of its RMS tilt");
  app.add_option("--white-balance-range", c.white_balance_range,
                 "LO:HI of each fitted channel gain (default 0.5:2; LO < 1 < HI)");
  app.add_flag("--white-balance-any-theta-step", c.o.white_balance_any_theta_step,
               "--fit white-balance on a table coarser than 0.1 deg in theta_m, which is refused otherwise: the gains "
               "come out biased with narrow intervals there (for studies of that effect)");
  app.add_option("--white-balance-grid", c.o.joint.white_balance_grid,
                 "--fit white-balance, the joint fit's coarse grid: 0 = at gains 1 only; 1 = at gains 1, then again "
                 "at the gains fitted at its best cell (2 x its cost); 3, 5, 7, 9 = that many gains per channel "
                 "within 0.87..1.15 (e.g. 3: 9 x its cost)")
      ->check(CLI::IsMember({0, 1, 3, 5, 7, 9}))
      ->capture_default_str();
  app.add_option("--film-index-model", c.film_index_model,
                 "scale: N -> s N; void: Bruggeman mixture with a void fraction of the ambient")
      ->check(CLI::IsMember({"scale", "void"}))
      ->capture_default_str();
  app.add_option("--film-index-range", c.film_index_range,
                 "LO:HI of the fitted parameter (default 0.8:1.1 for scale, 0:0.6 for void)");
  app.add_option("--truth", c.files.truth, "Compare with a synthetic scene's truth.h5 (lutgen scene); adds \"truth\" to summary.json");

}

// --flat-field and --dark-frame read (the frame's reader and limits) and
// prepared once through the camera's tone curve, with each file's digest.
std::shared_ptr<const FlatField> ReadFlatField(const CliSettings& c) {
  const auto load = [&](const std::string& path, const char* option) {
    try {
      return LoadRgbImage(path, c.files.limits);
    } catch (const InputError& e) {
      throw InputError(std::string(option) + ": " + e.what());
    }
  };
  std::optional<RgbImage> flat, dark;
  if (!c.flat_field.empty()) flat = load(c.flat_field, "--flat-field");
  if (!c.dark_frame.empty()) dark = load(c.dark_frame, "--dark-frame");
  FlatFieldOptions fo;
  fo.sigma_px = c.flat_sigma_px;
  fo.reference = c.flat_reference == "mean" ? FlatFieldOptions::Reference::kMean : FlatFieldOptions::Reference::kPeak;
  FlatField f = WithFlagNames(kFlagsByQuantity, [&] {
    return PrepareFlatField(flat ? &*flat : nullptr, dark ? &*dark : nullptr, c.o.camera, fo);
  });
  const auto digest = [&](const std::string& path) {
    return Fnv1a64Hex(ReadWholeFile(path, "the image", c.files.limits));
  };
  if (flat) {
    f.flat_path = c.flat_field;
    f.flat_digest = digest(c.flat_field);
  }
  if (dark) {
    f.dark_path = c.dark_frame;
    f.dark_digest = digest(c.dark_frame);
  }
  return std::make_shared<const FlatField>(std::move(f));
}

// The raw values into options; InputError naming the flag for a bad one.
void ApplySettings(CliSettings& c) {
  c.files.limits = ReadLimits::FromGiB(c.max_memory_gib);
  if (!c.camera.empty()) {
    try {
      c.o.camera = ReadCameraProfileFile(c.camera);
    } catch (const InputError& e) {
      throw InputError("--camera: " + std::string(e.what()));
    }
  }
  if (!c.flat_field.empty() || !c.dark_frame.empty()) c.o.flat_field = ReadFlatField(c);
  c.o.mode = c.mode == "free"    ? InversionMode::kFree
             : c.mode == "grain" ? InversionMode::kGrain
                                 : InversionMode::kPaper;
  if (c.roi == "flat")
    c.o.roi_flat = true;
  else if (!c.roi.empty())
    c.o.roi = ParseRoi(c.roi, "--roi");
  if (c.gain != "auto") c.o.gain = ParseNumber(c.gain, "--gain");
  if (c.o.gain && !(*c.o.gain >= 1e-3 && *c.o.gain <= 1e3))
    throw InputError("--gain: expected auto or a gain within 0.001 .. 1000, got " + c.gain);
  if (!c.d0.empty()) c.o.d0_nm = ParseNumber(c.d0, "--d0");
  if (!c.roughness.empty()) c.o.roughness = ParseNumber(c.roughness, "--roughness");
  if (!c.max_de.empty()) c.o.max_de = ParseNumber(c.max_de, "--max-de");
  if (c.o.max_de && !(*c.o.max_de >= 0 && std::isfinite(*c.o.max_de)))
    throw InputError("--max-de: expected a finite dE00 >= 0, got " + c.max_de);
  if (c.outlier_k == "inf") {
    c.o.model_check.outlier_k = std::numeric_limits<double>::infinity();
  } else {
    c.o.model_check.outlier_k = ParseNumber(c.outlier_k, "--outlier-k");
    if (!(c.o.model_check.outlier_k > 0 && std::isfinite(c.o.model_check.outlier_k)))
      throw InputError("--outlier-k: expected a number > 0 or inf, got " + c.outlier_k);
  }
  // The growth (outlier_growth.h): off without an outlier mask; its default
  // is lowered to a smaller --outlier-k, a larger value given is refused.
  if (c.outlier_grow_k == "inf" || !std::isfinite(c.o.model_check.outlier_k)) {
    c.o.model_check.outlier_grow_k = std::numeric_limits<double>::infinity();
  } else {
    const double k = ParseNumber(c.outlier_grow_k, "--outlier-grow-k");
    if (!(k > 0 && std::isfinite(k)))
      throw InputError("--outlier-grow-k: expected a number > 0 or inf, got " + c.outlier_grow_k);
    if (k > c.o.model_check.outlier_k && c.outlier_grow_k_option->count() > 0)
      throw InputError("--outlier-grow-k: expected at most --outlier-k (" + c.outlier_k + "), got " +
                       c.outlier_grow_k);
    c.o.model_check.outlier_grow_k = std::min(k, c.o.model_check.outlier_k);
  }
  c.o.field_check.enabled = c.field_check == "on";
  c.o.field_fit.d0 = ParseFieldModel(c.d0_field, "--d0-field");
  c.o.field_fit.gain = ParseFieldModel(c.gain_field, "--gain-field");
  // A flat field corrects the light: no gain field unless asked for.
  if (!c.flat_field.empty() && !c.gain_field_given) c.o.field_fit.gain = FieldModel::kConstant;
  c.o.field_check.tiles_y = c.o.field_check.tiles_x;
  c.o.search.exhaustive = c.search == "exhaustive";
  c.o.search.certified = c.search == "certified";
  if (c.certify_max_de == "inf") {
    c.o.search.certify_max_de00 = std::numeric_limits<double>::infinity();
  } else {
    c.o.search.certify_max_de00 = ParseNumber(c.certify_max_de, "--certify-max-de");
    if (!(c.o.search.certify_max_de00 > 0 && std::isfinite(c.o.search.certify_max_de00)))
      throw InputError("--certify-max-de: expected a dE00 > 0 or inf, got " + c.certify_max_de);
  }
  if (c.alternative_proof_de == "inf") {
    c.o.alternative_proof_de = std::numeric_limits<double>::infinity();
  } else {
    c.o.alternative_proof_de = ParseNumber(c.alternative_proof_de, "--alternative-proof-de");
    if (!(c.o.alternative_proof_de >= 0 && std::isfinite(c.o.alternative_proof_de)))
      throw InputError("--alternative-proof-de: expected a dE00 >= 0 or inf, got " + c.alternative_proof_de);
  }
  c.o.search.knn_space =
      c.search == "kdtree-lab" ? SearchOptions::KnnSpace::kCielab : SearchOptions::KnnSpace::kCiede2000;
  c.o.colour_cache = !c.no_cache;
  c.o.order_check = c.order_check == "on"    ? InversionOptions::OrderCheck::kOn
                    : c.order_check == "off" ? InversionOptions::OrderCheck::kOff
                                             : InversionOptions::OrderCheck::kAuto;
  if (!(c.o.shadow_l >= 0 && c.o.shadow_l < 100)) throw InputError("--shadow-l: expected 0 <= L* < 100");
  if (c.no_ambiguity) c.ambiguity = "off";
  c.o.ambiguity = c.ambiguity == "on" || (c.ambiguity == "auto" && c.o.mode != InversionMode::kFree);
  const auto fits = [&](const char* name) {
    return std::find(c.fit_extra.begin(), c.fit_extra.end(), name) != c.fit_extra.end();
  };
  c.o.fit_film_index = fits("film-index");
  c.o.fit_white_balance = fits("white-balance");
  c.o.fit_facet_length = fits("facet-length");
  if (!c.facet_length_range.empty()) {
    std::tie(c.o.facet_length.lo_nm, c.o.facet_length.hi_nm) =
        ParseRangeOption(c.facet_length_range, "--facet-length-range");
    if (!(c.o.facet_length.lo_nm > 0 && c.o.facet_length.lo_nm < c.o.facet_length.hi_nm &&
          std::isfinite(c.o.facet_length.hi_nm)))
      throw InputError("--facet-length-range: expected LO:HI with 0 < LO < HI, got " + c.facet_length_range);
  }
  if (!c.white_balance_range.empty()) {
    std::tie(c.o.joint.white_balance_lo, c.o.joint.white_balance_hi) =
        ParseRangeOption(c.white_balance_range, "--white-balance-range");
    if (!(c.o.joint.white_balance_lo > 0 && c.o.joint.white_balance_lo < 1 && c.o.joint.white_balance_hi > 1 &&
          std::isfinite(c.o.joint.white_balance_hi)))
      throw InputError("--white-balance-range: expected LO:HI with 0 < LO < 1 < HI, got " + c.white_balance_range);
  }
  c.o.d0_method = c.d0_method == "sweep" ? InversionOptions::D0Method::kSweep : InversionOptions::D0Method::kJoint;
  c.o.joint.objective = c.fit_objective == "mean" ? FitObjective::kMean : FitObjective::kTrimmed;
  c.o.joint.noise_bias_correction = c.noise_bias == "on";
  c.o.joint.noise_bias_widen = c.noise_bias == "widen";
  c.o.joint.simulated_bias = c.simulated_bias == "on";
  if (!c.noise_sd.empty()) {
    std::vector<double> v;
    std::string item;
    std::istringstream in(c.noise_sd);
    while (std::getline(in, item, ',')) v.push_back(ParseNumber(item, "--noise-sd"));
    if (v.size() == 1) v.assign(3, v[0]);
    if (v.size() != 3 || !std::all_of(v.begin(), v.end(), [](double x) { return x > 0 && std::isfinite(x); }))
      throw InputError("--noise-sd: expected one SD or R,G,B, each a finite number > 0 DN, got " + c.noise_sd);
    c.o.noise_sd_dn = std::array<double, 3>{v[0], v[1], v[2]};
  }
  c.o.joint.censor_near_clipping = c.near_clip == "on";
  if (c.saturation_level == "auto") {
    c.o.saturation_level.reset();
  } else {
    const std::optional<double> v = ParseWholeNumber(c.saturation_level);
    if (!v || !std::isfinite(*v) || *v < 0 || *v > 65535 || *v != std::floor(*v))
      throw InputError("--saturation-level: expected auto or a code 0..65535 (0: exactly full scale), got '" +
                       c.saturation_level + "'");
    c.o.saturation_level = static_cast<int>(*v);
  }
  c.o.film_index.model = c.film_index_model == "void" ? FilmIndexModel::kVoidFraction : FilmIndexModel::kScale;
  if (c.o.film_index.model == FilmIndexModel::kVoidFraction) {
    c.o.film_index.lo = 0.0;
    c.o.film_index.hi = 0.6;
  }
  if (!c.film_index_range.empty())
    std::tie(c.o.film_index.lo, c.o.film_index.hi) = ParseRangeOption(c.film_index_range, "--film-index-range");
  if (!(c.o.ambiguity_de >= 0) || !std::isfinite(c.o.ambiguity_de))
    throw InputError("--ambiguity-de: expected a finite dE00 >= 0");
  if (!(c.o.ambiguity_theta_deg >= 0) || !std::isfinite(c.o.ambiguity_theta_deg))
    throw InputError("--ambiguity-theta: expected a finite angle >= 0 deg");
  if (c.o.ambiguity_candidates == 0) throw InputError("--ambiguity-candidates: expected at least 1");
  if (c.fit_sample != "auto") {
    const double n = ParseNumber(c.fit_sample, "--fit-sample");
    if (!(n >= 1 && n <= 1e8 && n == std::floor(n)))
      throw InputError("--fit-sample: expected auto or a whole number of pixels from 1 to 100000000, got " +
                       c.fit_sample);
    c.o.fit_sample_pixels = static_cast<std::size_t>(n);
  }
}

// A batch: --images, or --image more than once.
bool IsBatch(const CliSettings& c) { return !c.image_list.empty() || c.images.size() > 1; }

// The options that do not go with a batch, or that a batch needs.
void CheckBatchOptions(const CliSettings& c, const CLI::App& app) {
  if (!c.image_list.empty() && !c.images.empty())
    throw InputError("--images: not with --image (list every frame in the file)");
  if (app.count("--height") > 0)
    throw InputError("--height: not in a batch; give each frame's height map in the --images list "
                     "(image,height-map)");
  if (!c.files.truth.empty()) throw InputError("--truth: not in a batch (one truth belongs to one image)");
  if (c.shared_globals && std::find(c.fit_extra.begin(), c.fit_extra.end(), "facet-length") != c.fit_extra.end())
    throw InputError("--fit facet-length: not with --shared-globals; profile L per frame without --shared-globals");
  if (c.shared_globals && std::find(c.fit_extra.begin(), c.fit_extra.end(), "white-balance") != c.fit_extra.end())
    throw InputError("--fit white-balance: not with --shared-globals (the gains would be shared globals too); fit "
                     "them per frame without --shared-globals");
}

// What a resumed batch must share with the interrupted one
// (BatchOptions::resume_key): its command line without the options that do
// not change the outputs, and the table file's size and modification time.
std::string ResumeKey(const std::vector<std::string>& args, const std::string& table) {
  const std::set<std::string> dropped_flags = {"--resume", "--quiet"};
  const std::set<std::string> dropped_options = {"--threads", "--frames-at-once"};
  std::string kept;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (dropped_flags.count(a)) continue;
    if (dropped_options.count(a)) {
      ++i;  // and its value
      continue;
    }
    const std::size_t eq = a.find('=');
    if (eq != std::string::npos && dropped_options.count(a.substr(0, eq))) continue;
    kept += a;
    kept += '\0';
  }
  return Fnv1a64Hex(kept + "table " + FileStamp(table));
}

// The frames of --images LIST or of the --image values.
std::vector<BatchFrame> BatchFrames(const CliSettings& c) {
  if (!c.image_list.empty()) return ReadImageList(c.image_list);
  std::vector<BatchFrame> frames;
  for (const std::string& image : c.images) frames.push_back(BatchFrame{image, "", 0});
  return frames;
}

// The inputs every run reads besides its frames.
RunPaths SharedInputs(const CliSettings& c) {
  RunPaths paths;
  paths.Input("--table", c.files.table).Input("--camera", c.camera);
  paths.Input("--flat-field", c.flat_field).Input("--dark-frame", c.dark_frame);
  return paths;
}

// Every file one run writes into (or removes from) `dir`.
void AddRunOutputs(const std::string& dir, RunPaths& paths) {
  for (const std::string& name : InversionOutputNames())
    paths.Output("--out", (std::filesystem::path(dir) / name).string());
  paths.Output("--out", (std::filesystem::path(dir) / kRunLockName).string());
}

// One image: its inputs against the files of its --out folder.
void CheckSinglePaths(const CliSettings& c) {
  RunPaths paths = SharedInputs(c);
  paths.Input("--image", c.files.image).Input("--height", HeightMapFile(c.files.height)).Input("--truth", c.files.truth);
  AddRunOutputs(c.out_dir, paths);
  paths.Check();
}

// A batch: every frame's files against every frame's outputs and the batch
// summary.
void CheckBatchPaths(const CliSettings& c, const std::vector<BatchFrame>& frames) {
  RunPaths paths = SharedInputs(c);
  paths.Input("--images", c.image_list);
  for (const BatchFrame& f : frames) {
    const std::string option = f.line > 0 ? "--images line " + std::to_string(f.line) : std::string("--image");
    paths.Input(option, f.image).Input(option, HeightMapFile(f.height));
  }
  const std::filesystem::path out(c.out_dir);
  for (const std::string& folder : FrameFolderNames(frames)) AddRunOutputs((out / folder).string(), paths);
  paths.Output("--out", (out / kBatchSummaryCsv).string()).Output("--out", (out / kBatchSummaryJson).string());
  paths.Check();
}

// One line per frame, then the batch's totals.
void PrintBatchTable(const BatchResult& r, const std::string& dir, std::ostream& out) {
  std::size_t width = 5;
  for (const FrameOutcome& f : r.frames) width = std::max(width, f.folder.size());
  const auto value = [](const std::optional<double>& v, int precision) {
    std::ostringstream os;
    if (v) os << std::setprecision(precision) << *v;
    else os << "-";
    return os.str();
  };
  out << std::left << std::setw(static_cast<int>(width) + 2) << "frame" << std::setw(8) << "status" << std::setw(10)
      << "D0 nm" << std::setw(10) << "alpha" << std::setw(10) << "gain" << std::setw(11) << "mean dE00"
      << std::setw(9) << "valid" << "time s\n";
  for (const FrameOutcome& f : r.frames) {
    out << std::left << std::setw(static_cast<int>(width) + 2) << f.folder << std::setw(8) << (f.ok ? "ok" : "failed");
    if (!f.ok) {
      out << f.error << "\n";
      continue;
    }
    const double pixels = static_cast<double>(f.region_pixels);
    std::ostringstream valid;
    valid << std::fixed << std::setprecision(1)
          << (f.region_pixels ? 100.0 * static_cast<double>(f.valid_pixels) / pixels : 0.0) << "%";
    out << std::setw(10) << value(f.d0_nm, 5) << std::setw(10) << value(f.roughness, 5) << std::setw(10)
        << value(f.gain, 5) << std::setw(11) << value(f.mean_delta_e00, 4) << std::setw(9) << valid.str()
        << std::setprecision(3) << f.seconds << "\n";
  }
  out << std::right << std::setprecision(5);
  if (r.shared) {
    const JointFit& s = r.shared->fit;
    out << "shared globals  D0 " << s.d0_nm << " nm, alpha " << s.roughness << ", gain " << s.gain << " from "
        << r.shared->frames << " frames (intervals in batch_summary.json)\n";
  }
  const double total = r.total_s;
  out << "batch           " << r.frames.size() << " frames, " << r.failed() << " failed, " << std::setprecision(4)
      << total << " s (" << (total > 0 ? static_cast<double>(r.frames.size()) / total : 0.0) << " frames/s), "
      << r.workers << " at once x " << r.threads_per_worker << " thread(s)\n"
      << "outputs         " << dir << "/{<frame>/, " << kBatchSummaryCsv << ", " << kBatchSummaryJson << "}\n";
}

QuickLooks ParseQuickLooks(const std::string& text) {
  return text == "none" ? QuickLooks::kNone : text == "all" ? QuickLooks::kAll : QuickLooks::kBasic;
}

// A batch (invert/batch.h): exit 0 when every frame succeeded, 4 when some
// failed (each with its error in the batch summary), 1 when the batch itself
// is bad, 3 on an internal error (common/cli/exit_codes.h).
int RunInvertBatch(CliSettings& c, const CLI::App& app, const std::vector<std::string>& args, std::ostream& out,
                   std::ostream& err) {
  try {
    ApplyThreadCount(c.threads, err, "invert");
    CheckBatchOptions(c, app);
    const std::vector<BatchFrame> frames = BatchFrames(c);
    CheckBatchPaths(c, frames);
    OutputFolderGuard folder(c.out_dir, "--out");  // a folder this run creates goes again if the batch itself fails
    c.gain_field_given = app.count("--gain-field") > 0;
    const std::string run_id = NewRunId();
    const RunLock lock(c.out_dir, "--out", run_id);  // one batch at a time in the folder
    ApplySettings(c);
    BatchOptions b;
    b.inversion = c.o;
    b.height_options = c.files.height_options;
    b.table = c.files.table;
    b.limits = c.files.limits;
    b.out_dir = c.out_dir;
    b.quicklooks = ParseQuickLooks(c.quicklooks);
    b.exports = MapExportOptions{ParseExportFormats(c.export_formats), std::nullopt};
    if (app.count("--pixel-size") > 0) b.exports.pixel_size_nm = c.o.pixel_size_nm;
    b.command_line = JoinArgs(args);
    b.run_id = run_id;
    b.resume = c.resume;
    b.resume_key = ResumeKey(args, c.files.table);
    b.shared_globals = c.shared_globals;
    b.workers = c.frames_at_once;
    b.flags = kFlagsByQuantity;
    b.flags[inversion_quantity::kHeightMap] = "height map";  // from the list, not --height
    const bool terminal = &err == &std::cerr && isatty(STDERR_FILENO) != 0;
    const BatchResult r = InvertBatch(frames, b, BatchProgressPrinter(err, terminal, c.quiet));
    folder.Keep();
    PrintBatchTable(r, c.out_dir, out);
    if (r.failed() == 0) return kExitOk;
    err << "invert: " << r.failed() << " of " << r.frames.size() << " frames failed; see "
        << (std::filesystem::path(c.out_dir) / kBatchSummaryCsv).string() << "\n";
    return kExitFramesFailed;
  } catch (const InputError& e) {
    err << "invert: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    err << "invert: internal error: " << e.what() << "\n";
    return kExitInternalError;
  }
}

// One image: exit 0, 1 for bad input, 3 on an internal error.  `start`: when the command line was received (the
// printed time is the whole run).
int RunInvertSingle(CliSettings& c, const CLI::App& app, const std::vector<std::string>& args, std::ostream& out,
                    std::ostream& err, std::chrono::steady_clock::time_point start) {
  if (c.shared_globals || c.resume) {
    err << "invert: error: " << (c.shared_globals ? "--shared-globals" : "--resume")
        << ": needs a batch (--images LIST or several --image)\n";
    return kExitBadInput;
  }
  c.files.image = c.images.front();
  try {
    ApplyThreadCount(c.threads, err, "invert");
    CheckSinglePaths(c);
    OutputFolderGuard folder(c.out_dir, "--out");  // a folder this run creates goes again if the run fails
    c.gain_field_given = app.count("--gain-field") > 0;
    const std::string run_id = NewRunId();
    const RunLock lock(c.out_dir, "--out", run_id);  // one run at a time in the folder
    ApplySettings(c);
    const StageObserver print_stage = [&](const std::string& stage, double seconds) {
      if (!c.quiet) err << "invert: " << stage << " " << seconds << " s\n";
    };
    InversionResult r = WithFlagNames(kFlagsByQuantity, [&] { return InvertFiles(c.files, c.o, print_stage); });
    const QuickLooks quicklooks = ParseQuickLooks(c.quicklooks);
    MapExportOptions exports{ParseExportFormats(c.export_formats), std::nullopt};
    if (app.count("--pixel-size") > 0) exports.pixel_size_nm = c.o.pixel_size_nm;  // the default is not a calibration
    WriteInversionOutputs(r, c.o, c.files, JoinArgs(args), c.out_dir, quicklooks, print_stage, exports, run_id);
    folder.Keep();
    PrintSummaryTable(r, c.out_dir, quicklooks != QuickLooks::kNone, SecondsSince(start), out);
    return kExitOk;
  } catch (const InputError& e) {
    err << "invert: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    err << "invert: internal error: " << e.what() << "\n";
    return kExitInternalError;
  }
}

// Parses `args` into `c`; an exit code when the run ends here: 0 for
// --help and --version, bad input for a command line CLI11 refuses
// (whatever its own code).
std::optional<int> ParseCommandLine(CLI::App& app, CliSettings& c, const std::vector<std::string>& args,
                                    std::ostream& out, std::ostream& err) {
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend() - 1);
    app.parse(reversed);
    if (c.images.empty() && c.image_list.empty()) throw CLI::RequiredError("--image or --images");
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return kExitOk;
  } catch (const CLI::CallForVersion&) {
    out << "invert " << FILMCOLOR_VERSION << "\n";
    return kExitOk;
  } catch (const CLI::ParseError& e) {
    err << "invert: " << e.what() << "\n";
    return kExitBadInput;
  }
  return std::nullopt;
}

}  // namespace

int RunInvert(const std::vector<std::string>& raw_args, std::ostream& out, std::ostream& err) {
  // `invert calibrate ...` is a command line of its own (invert/calibrate_app.h).
  if (raw_args.size() > 1 && raw_args[1] == "calibrate") return RunCalibrate(raw_args, out, err);
  const auto start = std::chrono::steady_clock::now();
  CLI::App app{"invert: maps every pixel of a microscope image of anodized titanium to the nearest simulated "
               "table colour (CIEDE2000) and recovers facet tilt theta_m and film thickness D"};
  app.footer(std::string("Subcommand: `invert calibrate --help` fits a camera profile (--camera) to a ColorChecker "
                         "image.\n") + ExitCodesHelp(true));
  app.set_version_flag("--version", std::string("invert ") + FILMCOLOR_VERSION);
  CliSettings c;
  AddInputOptions(app, c);
  AddFitOptions(app, c);
  AddAnalysisOptions(app, c);
  AddBatchOptions(app, c);
  const std::vector<std::string> args = JoinNegativeValues(raw_args, kSignedValueOptions);
  if (const std::optional<int> code = ParseCommandLine(app, c, args, out, err)) return *code;
  if (IsBatch(c)) return RunInvertBatch(c, app, args, out, err);
  return RunInvertSingle(c, app, args, out, err, start);
}

}  // namespace filmcolor
