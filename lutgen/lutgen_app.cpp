#include "lutgen/lutgen_app.h"

#include <omp.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <ostream>
#include <sstream>

#include "lutgen/chart.h"
#include "lutgen/chart_scene.h"
#include "common/cli/cli_util.h"
#include "common/cli/exit_codes.h"
#include "common/cli/run_paths.h"
#include "common/core/atomic_file.h"
#include "common/core/free_space.h"
#include "common/core/input_file.h"
#include "common/core/run_id.h"
#include "common/core/run_lock.h"
#include "common/cli/cli_validators.h"
#include "common/colour/cie_data.h"
#include "common/io/camera_profile_io.h"
#include "common/io/cie_files.h"
#include "common/io/colour_chart_io.h"
#include "common/io/run_manifest.h"
#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/optics/facet_model.h"
#include "lutgen/grid_spec.h"
#include "common/io/material_file.h"
#include "common/optics/material.h"
#include "common/cli/progress.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "common/table/axis_lookup.h"
#include "common/table/table_generator.h"
#include "common/io/table_io.h"
#include "common/core/timing.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

using Clock = std::chrono::steady_clock;

// Options whose values may start with '-' (negative ranges such as
// "--theta -12:12:0.1"); CLI11 would read such a value as an option name.
// `scene`'s numeric options are listed too, so that a negative value reaches
// the range check (one clear line) instead of CLI11's "unknown option".
const std::vector<std::string> kSignedValueOptions = {
    "--theta",         "--d0",         "--roughness",      "--d0-offset",       "--angle",
    "--thickness",     "--voltage",    "--width",          "--height",          "--gain",
    "--noise",         "--noise-correlation", "--bits",       "--grain-size",     "--pixel-size",      "--correlation-length",
    "--slope-fraction", "--slope-tilt", "--slope-tilt-sd", "--terrace-tilt",   "--pit-fraction",
    "--pit-radius",    "--pit-tilt",    "--pit-tilt-sd", "--height-step", "--tilt-centre-weight", "--tilt-centre-sd",
    "--tilt-side-mean", "--tilt-side-sd", "--tilt-positive-fraction", "--tilt-uniform-max", "--cutoff-margin",
    "--thickness-sd",  "--pixel-tilt-jitter",
    "--shadow-tilt",   "--shadow-factor", "--saturate",    "--saturate-level",  "--max-memory",
    "--film-void-fraction", "--d0-gradient", "--d0-gradient-direction", "--tilt-ramp", "--vignetting", "--vignetting-axis-x",
    "--vignetting-axis-y", "--dust", "--dust-radius", "--boundary-fraction", "--boundary-factor", "--vignetting-rgb",
    "--dark-level", "--dark-gradient", "--flat-level"};

std::string MiB(double bytes) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(1) << bytes / (1024.0 * 1024.0) << " MiB";
  return os.str();
}

void CheckOutputFolder(const std::string& path, const std::string& option) {
  if (path.empty()) throw InputError(option + ": an output path is required");
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  if (!parent.empty() && !std::filesystem::is_directory(parent))
    throw InputError(option + ": the output folder '" + parent.string() + "' does not exist");
}

// Options shared by every command that evaluates the forward model.
struct ModelOptions {
  std::string film = "TiO2-Bodurov2016";
  double film_index_scale = 1.0;
  double film_void_fraction = 0.0;
  std::string substrate = "Ti-Rakic1998-LD";
  double ambient_index = 1.0;
  double facet_length_nm = 200.0;
  std::string wavelengths = "380:780:5";
  bool allow_trapped = false;
  std::string colord_dir = kColordDataDir;
  FlagsByQuantity flags;  // the model's checked quantities (n0, L) by flag

  void AddTo(CLI::App* app) {
    app->add_option("--film", film, "Film material: a built-in name or a refractiveindex.info .yml / .csv file")
        ->capture_default_str();
    app->add_option("--film-index-scale", film_index_scale,
                    "Multiply the film's N = n + ik by this factor (anodic films are less dense)")
        ->check(FiniteIn(0.1, 10))
        ->capture_default_str();
    app->add_option("--film-void-fraction", film_void_fraction,
                    "Bruggeman void fraction of the film (porous anodic oxide), mixed with the ambient medium; "
                    "0 = dense")
        ->check(FiniteIn(0, 0.99))
        ->capture_default_str();
    app->add_option("--substrate", substrate, "Substrate material: a built-in name or a .yml / .csv file")
        ->capture_default_str();
    app->add_option("--ambient-index", ambient_index, "Real refractive index of the ambient medium")
        ->check(FiniteIn(1, 10))
        ->capture_default_str();
    flags[kAmbientIndexQuantity] = "--ambient-index";
    app->add_option("--facet-length", facet_length_nm, "Facet length L in nm (paper eq. 1: D = D0 + L tan theta_m)")
        ->capture_default_str();
    flags[kFacetLengthQuantity] = "--facet-length";
    app->add_option("--wavelengths", wavelengths, "Wavelength grid START:END:STEP in nm")->capture_default_str();
    app->add_flag("--allow-trapped", allow_trapped,
                  "Keep facets beyond the escape cutoff as valid nodes (trapped wavelengths give R = 0)");
    app->add_option("--colord-dir", colord_dir, "Folder of Debian's colord-data CIE tables")->capture_default_str();
  }

  FacetModelConfig ToConfig() const {
    FacetModelConfig c;
    c.film = MaterialFromSpec(film, "--film");
    if (!(film_index_scale > 0) || !std::isfinite(film_index_scale))
      throw InputError("--film-index-scale: expected a finite factor > 0, got " + std::to_string(film_index_scale));
    if (film_index_scale != 1.0) c.film = ScaleIndex(c.film, film_index_scale);
    if (!(film_void_fraction >= 0.0 && film_void_fraction < 1.0) || !std::isfinite(film_void_fraction))
      throw InputError("--film-void-fraction: expected a fraction in [0, 1), got " +
                       std::to_string(film_void_fraction));
    // The pores hold the ambient medium: Bruggeman EMA of film and ambient (BruggemanMix).
    if (film_void_fraction != 0.0) c.film = BruggemanMix(c.film, film_void_fraction, ambient_index);
    c.substrate = MaterialFromSpec(substrate, "--substrate");
    c.ambient_index = ambient_index;
    c.facet_length_nm = facet_length_nm;
    c.grid = WavelengthGrid::Parse(wavelengths, "--wavelengths");
    c.allow_trapped = allow_trapped;
    return c;
  }

  // The model of `config` (from ToConfig); an ambient index or facet length
  // out of range is refused under its flag.
  FacetFilmModel Model(const FacetModelConfig& config, const CieData& cie) const {
    return WithFlagNames(flags, [&] { return FacetFilmModel(config, cie); });
  }
};

// The material files the model reads (a built-in name is no file).
void AddModelInputs(const ModelOptions& model, RunPaths& paths) {
  std::error_code ec;
  if (std::filesystem::exists(model.film, ec)) paths.Input("--film", model.film);
  if (std::filesystem::exists(model.substrate, ec)) paths.Input("--substrate", model.substrate);
}

// Provenance attributes that every lutgen output carries (the table's root
// attributes, the scene's truth.h5): the materials as used, the colour data,
// the lobe model, the program, its command line and resolved options.
void AddModelProvenance(const FacetModelConfig& config, const ModelOptions& options, const CieData& cie,
                        const std::vector<std::string>& args, const std::string& resolved_config,
                        std::map<std::string, std::string>& text, std::map<std::string, double>& number) {
  text["film"] = config.film->Id();
  text["film_source_hash"] = config.film->SourceHash();
  text["substrate"] = config.substrate->Id();
  text["substrate_source_hash"] = config.substrate->SourceHash();
  text["illuminant"] = cie.illuminant_name;
  text["observer"] = cie.observer_name;
  text["lobe_model"] = "neumann-neumann-ashikhmin-shirley-coaxial: w = cos(theta_m)^alpha";
  text["generator"] = std::string("lutgen ") + FILMCOLOR_VERSION;
  text["command_line"] = JoinArgs(args);
  text["config"] = resolved_config;
  number["film_index_scale"] = options.film_index_scale;
  number["film_void_fraction"] = options.film_void_fraction;
  number["allow_trapped"] = config.allow_trapped ? 1.0 : 0.0;
}

struct TableOptions {
  ModelOptions model;
  std::string out;
  std::string d0, theta = "auto", roughness = "0:60:2";
  double voltage_V = NAN, nm_per_volt = NAN, d0_offset_nm = 0.0, d0_span_nm = NAN, d0_step_nm = NAN;
  double min_lightness = 1.0;
  bool store_reflectance = false;
  double max_memory_gib = 16.0;
  bool strict = false;
  std::size_t step_check_pairs = 256;
  int deflate = 0;  // uncompressed by default: docs/performance.md ("The table's compression")
  int threads = 0;
  unsigned long long seed = 1;
  bool quiet = false;
  std::string chart;
  double chart_roughness = 30.0;
  std::string recipe;  // --config, read as an input
  // The axes' flags by quantity (ValidateAxes); --voltage builds the D0 axis
  // too, but only --d0 can make it non-ascending or negative.
  FlagsByQuantity axis_flags = {
      {kD0AxisQuantity, "--d0"}, {kThetaAxisQuantity, "--theta"}, {kRoughnessAxisQuantity, "--roughness"}};
};

std::vector<double> BuildD0Axis(const TableOptions& o) {
  const bool by_voltage = !std::isnan(o.voltage_V);
  if (by_voltage && !o.d0.empty())
    throw InputError("--d0 and --voltage are alternatives: give one of them");
  if (by_voltage) {
    if (std::isnan(o.nm_per_volt) || std::isnan(o.d0_span_nm) || std::isnan(o.d0_step_nm))
      throw InputError("--voltage needs --nm-per-volt, --d0-span and --d0-step (and optionally --d0-offset)");
    if (!(o.voltage_V > 0)) throw InputError("--voltage: expected a voltage > 0 V");
    if (!(o.nm_per_volt > 0)) throw InputError("--nm-per-volt: expected a growth ratio > 0 nm/V");
    // D0 centre = V · ratio + offset (docs/model.md §2, "Anodizing voltage").
    // The centre is snapped to a multiple of the step so that axis values are
    // round numbers (82.5 V × 1.4303 nm/V = 117.99975 → 118 at 0.5 nm).
    const double centre = o.voltage_V * o.nm_per_volt + o.d0_offset_nm;
    if (!(o.d0_step_nm > 0)) throw InputError("--d0-step: expected a step > 0 nm");
    const double centre_on_grid = std::round(centre / o.d0_step_nm) * o.d0_step_nm;
    auto axis = CentredAxis(centre_on_grid, o.d0_span_nm, o.d0_step_nm, "--d0-span/--d0-step");
    if (axis.front() < 0)
      throw InputError("--voltage: the D0 axis would start at " + std::to_string(axis.front()) +
                       " nm; reduce --d0-span");
    return axis;
  }
  return ParseAxisSpec(o.d0.empty() ? "100:140:0.5" : o.d0, "--d0");
}

std::vector<double> BuildThetaAxis(const std::string& spec, double cutoff_deg) {
  if (spec != "auto") return ParseAxisSpec(spec, "--theta");
  // Default: the escape-limited range at 0.1 deg, symmetric about 0.
  const double limit = std::floor(cutoff_deg * 10.0 + 1e-9) / 10.0;
  return ParseAxisSpec(std::to_string(-limit) + ":" + std::to_string(limit) + ":0.1", "--theta");
}

// The table's axes from the options; InputError naming the flag.
TableSpec BuildTableSpec(const TableOptions& o, const FacetFilmModel& model) {
  TableSpec spec;
  spec.axes.d0_nm = BuildD0Axis(o);
  spec.axes.theta_m_deg = BuildThetaAxis(o.theta, RadToDeg(model.cutoff_rad()));
  spec.axes.roughness = ParseAxisSpec(o.roughness, "--roughness");
  spec.store_reflectance = o.store_reflectance;
  spec.min_lightness = o.min_lightness;
  WithFlagNames(o.axis_flags, [&] { ValidateAxes(spec.axes); });
  return spec;
}

// Estimates memory and file size before any work; refuses past --max-memory.
void CheckTableMemory(const TableOptions& o, const TableSpec& spec, std::size_t n_lambda, std::ostream& err) {
  const double mem_bytes = static_cast<double>(EstimateTableBytes(spec.axes, n_lambda, o.store_reflectance));
  const double max_bytes = o.max_memory_gib * 1024.0 * 1024.0 * 1024.0;
  if (!o.quiet)
    err << "lutgen: " << spec.axes.nD0() << " x " << spec.axes.nTheta() << " x " << spec.axes.nAlpha() << " = "
        << spec.axes.NodeCount() << " nodes, " << spec.axes.SpectrumCount() << " spectra of " << n_lambda
        << " wavelengths; memory " << MiB(mem_bytes) << ", file at most " << MiB(mem_bytes)
        << " before compression\n";
  if (mem_bytes > max_bytes)
    throw InputError("grid too large: the table needs " + MiB(mem_bytes) + " of memory, above --max-memory " +
                     MiB(max_bytes) + "; coarsen --d0/--theta/--roughness or raise --max-memory");
}

// The wavelength-step check: the same nodes at half the step.  A step too
// coarse (> 0.1 ΔE00) is a warning, or an error with --strict.
StepCheckResult CheckTableWavelengthStep(const TableOptions& o, const FacetModelConfig& config, const CieData& cie,
                                         const Table& table, std::ostream& err) {
  StepCheckResult check;
  if (o.step_check_pairs > 0) {
    FacetModelConfig fine = config;
    fine.grid = config.grid.Halved();
    const FacetFilmModel fine_model(fine, cie);
    check = CheckWavelengthStep(table, fine_model, o.step_check_pairs, o.seed);
  }
  const double kStepTolerance = 0.1;  // ΔE00
  if (check.max_delta_e00 > kStepTolerance) {
    std::ostringstream os;
    os << "the wavelength step " << config.grid.step_nm << " nm is too coarse: the largest Delta E00 against half "
       << "the step is " << std::setprecision(3) << check.max_delta_e00 << " (> " << kStepTolerance << ") at D0 = "
       << check.d0_nm_at_max << " nm, theta_m = " << check.theta_m_deg_at_max << " deg, roughness "
       << check.roughness_at_max << "; use a finer --wavelengths step";
    if (o.strict) throw InputError("--strict: " + os.str());
    err << "lutgen: warning: " << os.str() << "\n";
  }
  return check;
}

// The table's own provenance beside AddModelProvenance's.
void AddTableProvenance(const TableOptions& o, const CieData& cie, const StepCheckResult& check, Table& table) {
  table.text_attrs["model"] = "microfacet-vgroove-airy";
  table.text_attrs["cie_cmf_file"] = cie.cmf_path;
  table.text_attrs["cie_illuminant_file"] = cie.illuminant_path;
  table.text_attrs["created_utc"] = UtcNowIso8601();
  table.text_attrs["run_id"] = NewRunId();  // which run wrote the file (common/core/run_id.h)
  table.number_attrs["min_lightness"] = o.min_lightness;
  table.number_attrs["step_check_max_delta_e00"] = check.max_delta_e00;
  table.number_attrs["step_check_mean_delta_e00"] = check.mean_delta_e00;
  table.number_attrs["step_check_nodes"] = static_cast<double>(check.nodes_compared);
  if (!std::isnan(o.voltage_V)) {
    table.number_attrs["voltage_V"] = o.voltage_V;
    table.number_attrs["nm_per_volt"] = o.nm_per_volt;
    table.number_attrs["d0_offset_nm"] = o.d0_offset_nm;
    table.number_attrs["d0_centre_nm"] = o.voltage_V * o.nm_per_volt + o.d0_offset_nm;
  }
}

// Seconds per stage of `lutgen table`.
struct TableTimings {
  double generate = 0, step_check = 0, write = 0, chart = 0, total = 0;
};

// The run summary on stdout (data, one "key: value" per line).
void PrintTableSummary(const TableOptions& o, const TableSpec& spec, const Table& table, const StepCheckResult& check,
                       double step_nm, const TableTimings& t, std::ostream& out) {
  const double spectra = static_cast<double>(spec.axes.SpectrumCount());
  const double nodes = static_cast<double>(spec.axes.NodeCount());
  out << std::setprecision(6);
  out << "table: " << o.out << "\n"
      << "nodes: " << spec.axes.NodeCount() << " (" << table.ValidCount() << " valid)\n"
      << "axes: D0 " << spec.axes.d0_nm.front() << ".." << spec.axes.d0_nm.back() << " nm (" << spec.axes.nD0()
      << "), theta_m " << spec.axes.theta_m_deg.front() << ".." << spec.axes.theta_m_deg.back() << " deg ("
      << spec.axes.nTheta() << "), roughness " << spec.axes.roughness.front() << ".." << spec.axes.roughness.back()
      << " (" << spec.axes.nAlpha() << ")\n"
      << "escape_cutoff_deg: " << table.cutoff_deg << "\n"
      << "threads: " << omp_get_max_threads() << "\n"
      << "generate_s: " << t.generate << "\n"
      << "spectra_per_s: " << spectra / t.generate << "\n"
      << "nodes_per_s: " << nodes / t.generate << "\n"
      << "step_check: max Delta E00 " << check.max_delta_e00 << ", mean " << check.mean_delta_e00 << " over "
      << check.nodes_compared << " nodes at " << step_nm / 2 << " nm (" << t.step_check << " s)\n"
      << "write_s: " << t.write << "\n";
  if (!o.chart.empty()) out << "chart: " << o.chart << " (" << t.chart << " s)\n";
  out << "total_s: " << t.total << "\n";
}

int RunTable(const TableOptions& o, const std::vector<std::string>& args, const std::string& resolved_config,
             std::ostream& out, std::ostream& err) {
  const auto t_start = Clock::now();
  RunPaths paths;
  paths.Input("--config", o.recipe).Output("--out", o.out).Output("--chart", o.chart);
  AddModelInputs(o.model, paths);
  paths.Check();
  CheckOutputFolder(o.out, "--out");
  if (!o.chart.empty()) CheckOutputFolder(o.chart, "--chart");
  ApplyThreadCount(o.threads, err, "lutgen");
  if (!(o.min_lightness >= 0 && o.min_lightness < 100)) throw InputError("--min-lightness: expected 0 <= L* < 100");
  if (o.deflate < 0 || o.deflate > 9) throw InputError("--deflate: expected a level 0..9");

  const CieData cie = LoadCieData(o.model.colord_dir);
  const FacetModelConfig config = o.model.ToConfig();
  const FacetFilmModel model = o.model.Model(config, cie);
  const TableSpec spec = BuildTableSpec(o, model);
  CheckTableMemory(o, spec, config.grid.size(), err);
  {
    // The file takes at most the table's memory before compression: refused
    // now, not after the tabulation, when it cannot fit.
    const std::string folder = std::filesystem::path(o.out).parent_path().string();
    RequireFreeSpace(folder.empty() ? "." : folder,
                     EstimateTableBytes(spec.axes, config.grid.size(), o.store_reflectance), "--out " + o.out);
  }

  TableTimings t;
  auto t0 = Clock::now();
  Table table;
  {
    ProgressBar progress("spectra", spec.axes.SpectrumCount(), o.quiet ? 0 : -1);
    table = GenerateTable(model, spec, &progress);
  }
  t.generate = SecondsSince(t0);

  t0 = Clock::now();
  const StepCheckResult check = CheckTableWavelengthStep(o, config, cie, table, err);
  t.step_check = SecondsSince(t0);

  AddModelProvenance(config, o.model, cie, args, resolved_config, table.text_attrs, table.number_attrs);
  AddTableProvenance(o, cie, check, table);

  // The table and its chart appear together or not at all.
  StagedOutputs staged;
  t0 = Clock::now();
  TableWriteOptions wopt;
  wopt.deflate_level = o.deflate;
  try {
    WriteTableHdf5(table, staged.Stage(o.out, "--out"), wopt);
  } catch (const InputError& e) {
    throw InputError("--out: " + std::string(e.what()));  // every failure here is the destination's
  }
  t.write = SecondsSince(t0);

  if (!o.chart.empty()) {
    t0 = Clock::now();
    ChartOptions chart;
    chart.option = "--chart";
    WriteMicrofacetChartPng(table, NearestIndex(table.axes.roughness, o.chart_roughness),
                            staged.Stage(o.chart, "--chart"), chart);
    t.chart = SecondsSince(t0);
  }
  staged.CommitAll();
  t.total = SecondsSince(t_start);
  PrintTableSummary(o, spec, table, check, config.grid.step_nm, t, out);
  return 0;
}

struct ChartOptionsCli {
  ModelOptions model;
  std::string table, out;
  double roughness = 30.0;
  bool principle = false;
  std::string thickness = "0:400:2", angle = "0:80:1";
};

int RunChart(const ChartOptionsCli& o, std::ostream& out) {
  RunPaths paths;
  paths.Input("--table", o.table).Output("--out", o.out);
  AddModelInputs(o.model, paths);
  paths.Check();
  CheckOutputFolder(o.out, "--out");
  ChartOptions chart;
  chart.option = "--out";
  if (o.principle) {
    if (!o.table.empty()) throw InputError("--principle draws from the model, not a table: drop --table");
    const CieData cie = LoadCieData(o.model.colord_dir);
    const FacetFilmModel model = o.model.Model(o.model.ToConfig(), cie);
    WritePrincipleChartPng(model, ParseAxisSpec(o.thickness, "--thickness"), ParseAxisSpec(o.angle, "--angle"),
                           o.out, chart);
  } else {
    if (o.table.empty()) throw InputError("--table: give the table to draw (or --principle)");
    const Table table = ReadTableHdf5(o.table);
    WriteMicrofacetChartPng(table, NearestIndex(table.axes.roughness, o.roughness), o.out, chart);
  }
  out << "chart: " << o.out << "\n";
  return 0;
}


struct SceneCli {
  ModelOptions model;
  SceneOptions scene;
  std::string out;
  std::string model_name = "vgroove";
  std::string tilt_distribution_name = "mixture";
  std::vector<double> vignetting_rgb;  // --vignetting-rgb R,G,B (empty: none)
  std::string defocus_psf_name = "disc";  // --defocus-psf (scene_mixing.h)
  int threads = 0;
  bool quiet = false;
  FlagsByQuantity flags;  // the scene's checked quantities by flag (scene_quantity)
  std::string camera;     // --camera profile.json (empty: the sRGB default)
  // --chart: a ColorChecker image instead of a film scene (chart_scene.h).
  bool chart = false;
  ChartSceneOptions chart_options;
  std::string chart_reference = DefaultColorCheckerReferencePath();
  std::string recipe;                   // --config, read as an input
  std::vector<CLI::Option*> film_only;  // film-scene options, which --chart excludes
  CLI::Option* gain_option = nullptr;   // --gain (its default differs with --chart)
};

void AddSceneOptions(CLI::App* app, SceneCli& c) {
  SceneOptions& s = c.scene;
  namespace Q = scene_quantity;
  // An option that ValidateSceneOptions checks: its flag is recorded under
  // the quantity the check names, so that the error names the flag.
  const auto add = [&](const std::string& flag, auto& value, const char* quantity, const std::string& help) {
    c.flags[quantity] = flag;
    return app->add_option(flag, value, help)->capture_default_str();
  };
  app->add_option("--out", c.out, "Output folder (created in an existing parent): image.png, height.tiff, truth.h5 (with --chart: "
                                  "chart.png, chart.json)")
      ->required();
  app->add_option("--camera", c.camera,
                  "Camera profile (JSON, docs/file-formats.md) the image is taken with: XYZ -> matrix^-1 -> gains -> "
                  "tone curve -> codes; default the sRGB camera");
  CLI::Option* chart_flag = app->add_flag("--chart", c.chart,
                "Render a ColorChecker Classic 24 image (patches on a dark surround, D65) through the camera instead "
                "of a film scene: DIR/chart.png and DIR/chart.json (the corners for invert calibrate); uses --camera, "
                "--gain, --noise, --bits, --seed, --chart-patch, --chart-reference, --wavelengths' colour data");
  app->add_option("--chart-patch", c.chart_options.patch_px, "--chart: patch size in px (gap 1/4, margin 1 patch)")
      ->check(CLI::Range(4, 1024))
      ->capture_default_str();
  app->add_option("--chart-reference", c.chart_reference, "--chart: the chart's reflectance file (tables/colorchecker/)")
      ->capture_default_str();
  c.film_only.push_back(add("--width", s.width, Q::kWidth, "Image width in pixels"));
  c.film_only.push_back(add("--height", s.height, Q::kHeight, "Image height in pixels"));
  c.film_only.push_back(add("--d0", s.d0_nm, Q::kD0, "Macro film thickness D0 in nm"));
  c.film_only.push_back(add("--roughness", s.roughness, Q::kRoughness, "Lobe exponent alpha (w = cos(theta_m)^alpha)"));
  c.gain_option = add("--gain", s.gain, Q::kGain,
                      "Camera exposure gain g: XYZ_image = XYZ / (100 g) (--chart: default 1.25, so that the white "
                      "patch stays below full scale)");
  add("--noise", s.noise_dn, Q::kNoise, "Gaussian camera noise SD in code values (DN)");
  c.film_only.push_back(add("--noise-correlation", s.noise_correlation_px, Q::kNoiseCorrelation,
                            "Noise shared by neighbours (a demosaiced or blurred sensor): the SD in px of the Gaussian "
                            "filter of each channel's noise, rescaled to keep --noise per pixel; 0 = white"));
  add("--bits", s.bits, Q::kBits, "Image depth: 8 or 16");
  c.film_only.push_back(
      app->add_option("--model", c.model_name,
                      "vgroove (paper: D = D0 + L tan theta_m per grain) or grain (one D per grain, theta_m per pixel)")
          ->capture_default_str());
  add("--grain-size", s.grain_size_px, Q::kGrainSize, "Mean grain (Voronoi cell) size in px: mean area size^2");
  app->add_option("--seed", s.seed, "Random seed (same seed = same files, any thread count)")->capture_default_str();
  c.model.AddTo(app);
  add("--pixel-size", s.pixel_size_nm, Q::kPixelSize, "Pixel pitch in nm (scales the height map)");
  add("--correlation-length", s.correlation_length_px, Q::kCorrelationLength,
      "Correlation length (Gaussian filter sigma) of the macro height field in px");
  add("--slope-fraction", s.slope_fraction, Q::kSlopeFraction,
      "Area fraction of sloped regions (the rest are terraces)");
  add("--slope-tilt", s.slope_tilt_deg, Q::kSlopeTilt, "Flank tilt of the sloped regions in deg");
  add("--slope-tilt-sd", s.slope_tilt_sd_deg, Q::kSlopeTiltSd, "Spread of the flank tilt in deg");
  add("--terrace-tilt", s.terrace_tilt_deg, Q::kTerraceTilt, "RMS tilt of the gentle undulation everywhere, in deg");
  add("--pit-fraction", s.pit_fraction, Q::kPitFraction,
      "Area fraction of steep conical pits (shadowed with --shadows)");
  add("--pit-radius", s.pit_radius_px, Q::kPitRadius, "Mean pit radius in px");
  add("--pit-tilt", s.pit_tilt_deg, Q::kPitTilt, "Wall tilt of the pits in deg");
  add("--pit-tilt-sd", s.pit_tilt_sd_deg, Q::kPitTiltSd, "Spread of the pits' wall tilt in deg");
  add("--height-step", s.height_step_um, Q::kHeightStep, "Height-map quantisation in um (0 = none)");
  app->add_option("--tilt-distribution", c.tilt_distribution_name,
                  "Grain facet tilts: mixture (w N(0, centre sd) + (1-w) [f N(+side mean, side sd) + (1-f) "
                  "N(-side mean, side sd)]) or uniform (U(-m, m), m = --tilt-uniform-max)")
      ->capture_default_str();
  add("--tilt-centre-weight", s.tilt_centre_weight, Q::kTiltCentreWeight,
      "Weight of the N(0, centre sd) grain-tilt component");
  add("--tilt-centre-sd", s.tilt_centre_sd_deg, Q::kTiltCentreSd, "SD of the central grain-tilt component in deg");
  add("--tilt-side-mean", s.tilt_side_mean_deg, Q::kTiltSideMean, "Grain-tilt side peaks at +-this, in deg");
  add("--tilt-side-sd", s.tilt_side_sd_deg, Q::kTiltSideSd, "SD of each side peak in deg");
  add("--tilt-positive-fraction", s.tilt_positive_fraction, Q::kTiltPositiveFraction,
      "mixture: share f of the side-peak mass on the +side-mean peak (the rest on -side-mean)");
  add("--tilt-uniform-max", s.tilt_uniform_max_deg, Q::kTiltUniformMax,
      "uniform: half-width m in deg (0 = up to the escape cutoff less --cutoff-margin; "
      "a larger value is limited to that)");
  add("--cutoff-margin", s.cutoff_margin_deg, Q::kCutoffMargin,
      "Keep |theta_m| at least this far inside the escape cutoff");
  add("--thickness-sd", s.thickness_sd_nm, Q::kThicknessSd, "grain model: SD of the grain thickness about D0 in nm");
  add("--pixel-tilt-jitter", s.pixel_tilt_jitter_deg, Q::kPixelTiltJitter,
      "grain model: SD of a pixel's theta_m about its grain's, in deg");
  c.film_only.push_back(
      app->add_flag("--shadows", s.shadows, "Darken pixels whose macro tilt exceeds --shadow-tilt (mask 1)"));
  add("--shadow-tilt", s.shadow_tilt_deg, Q::kShadowTilt, "Macro tilt above which a pixel is shadowed, in deg");
  add("--shadow-factor", s.shadow_factor, Q::kShadowFactor, "Radiance factor of shadowed pixels");
  c.film_only.push_back(add("--saturate", s.saturate_fraction, Q::kSaturateFraction,
                            "Drive this fraction of the brightest pixels past full scale (mask 2)"));
  c.film_only.push_back(add("--d0-gradient", s.d0_gradient_nm, Q::kD0Gradient,
                            "Departure: D0 rises by this many nm across the frame (a plane; 0 = none)"));
  c.film_only.push_back(add("--d0-gradient-direction", s.d0_gradient_direction_deg, Q::kD0GradientDirection,
                            "Direction of the D0 rise in deg (0: left to right, 90: top to bottom)"));
  c.film_only.push_back(add("--tilt-ramp", s.tilt_ramp_deg, Q::kTiltRamp,
                            "Control: vgroove theta_m rises by this many deg across the frame (D follows eq. 1)"));
  c.film_only.push_back(add("--vignetting", s.vignetting, Q::kVignetting,
                            "Departure: radiance x (1 - v (r / half-diagonal)^2) about the optical axis (0 = none)"));
  c.film_only.push_back(add("--vignetting-axis-x", s.vignetting_x, Q::kVignettingX,
                            "The optical axis' x as a fraction of the width"));
  c.film_only.push_back(add("--vignetting-axis-y", s.vignetting_y, Q::kVignettingY,
                            "The optical axis' y as a fraction of the height"));
  c.film_only.push_back(add("--dust", s.dust_fraction, Q::kDustFraction,
                            "Departure: grey dust discs over about this area fraction (mask 7 in the truth)"));
  c.film_only.push_back(add("--dust-radius", s.dust_radius_px, Q::kDustRadius, "Mean radius of the dust discs in px"));
  c.film_only.push_back(add("--boundary-fraction", s.boundary_fraction, Q::kBoundaryFraction,
                            "Departure: share of grains whose boundary pixels are darkened (mask 7 in the truth)"));
  c.film_only.push_back(add("--boundary-factor", s.boundary_factor, Q::kBoundaryFactor,
                            "Radiance factor of those boundary pixels"));
  c.flags[Q::kVignettingRgb] = "--vignetting-rgb";
  c.film_only.push_back(app->add_option("--vignetting-rgb", c.vignetting_rgb,
                                        "Departure: per-channel fall-off R,G,B of linear camera RGB, x (1 - v_c (r / "
                                        "half-diagonal)^2) about the optical axis (lutgen/scene_flat.h)")
                            ->delimiter(',')
                            ->expected(3));
  c.film_only.push_back(add("--dark-level", s.dark_level_dn, Q::kDarkLevel,
                            "Departure: the sensor's dark level in codes, added in linear camera space"));
  c.film_only.push_back(add("--dark-gradient", s.dark_gradient_dn, Q::kDarkGradient,
                            "The dark level's rise from the left to the right edge, in codes"));
  c.film_only.push_back(app->add_flag("--flat-frames", s.flat_frames,
                                      "Also write DIR/flat.png (a white diffuser through the same vignetting, dark "
                                      "level and camera, with its own noise) and DIR/dark.png (the dark level)"));
  c.film_only.push_back(add("--flat-level", s.flat_level, Q::kFlatLevel,
                            "The flat's linear level at the optical axis (fraction of full scale)"));
  // Step 7 of scene.h (scene_mixing.h): mixed pixels and a turned specimen.
  c.film_only.push_back(add("--defocus", s.mixing.defocus_px, Q::kDefocus,
                            "Departure: blur the radiance by a PSF of this radius in px (disc radius or Gaussian SD; "
                            "0 = in focus)"));
  c.film_only.push_back(app->add_option("--defocus-psf", c.defocus_psf_name, "The defocus PSF: disc or gaussian")
                            ->capture_default_str());
  c.film_only.push_back(app->add_flag("--bayer", s.mixing.bayer,
                                      "Departure: sample the linear signal on an RGGB mosaic and demosaic it "
                                      "bilinearly"));
  c.film_only.push_back(add("--jpeg-quality", s.mixing.jpeg_quality, Q::kJpegQuality,
                            "Departure: pass the 8-bit image through JPEG 4:2:0 at this quality (1-100; 0 = none)"));
  c.film_only.push_back(add("--specimen-tilt", s.mixing.specimen_tilt_deg, Q::kSpecimenTilt,
                            "Departure: turn the whole specimen so its macro normal leans by this many deg"));
  c.film_only.push_back(add("--specimen-tilt-direction", s.mixing.specimen_tilt_direction_deg,
                            Q::kSpecimenTiltDirection,
                            "Azimuth the macro normal leans towards, in deg (0: +x, the facets' tilt plane; 90: +y)"));
  for (CLI::Option* option : c.film_only) chart_flag->excludes(option);
  add("--saturate-level", s.saturate_level, Q::kSaturateLevel, "Their largest linear channel, in units of full scale");
  add("--max-memory", s.max_memory_gib, Q::kMaxMemory, "Refuse scenes needing more memory than this (GiB)");
  app->add_option("--threads", c.threads, "OpenMP threads (0 = all cores)")->capture_default_str();
  app->add_flag("--quiet", c.quiet, "No progress, memory estimate or time on stderr");
}

// `lutgen scene --chart`: DIR/chart.png and its sidecar DIR/chart.json
// (docs/file-formats.md, "Chart scenes"), staged and committed together.
int RunChartScene(SceneCli& c, const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  const auto t_start = Clock::now();
  ChartSceneOptions o = c.chart_options;
  o.gap_px = std::max(1, o.patch_px / 4);
  o.margin_px = o.patch_px;
  o.camera = c.scene.camera;
  if (c.gain_option->count() > 0) o.gain = c.scene.gain;  // else ChartSceneOptions' 1.25
  o.noise_dn = c.scene.noise_dn;
  o.bits = c.scene.bits;
  o.seed = c.scene.seed;
  const ColourChartReference chart = [&] {
    try {
      return ReadColorCheckerReference(c.chart_reference);
    } catch (const InputError& e) {
      throw InputError("--chart-reference: " + std::string(e.what()));
    }
  }();
  const CieData cie = LoadCieData(c.model.colord_dir);
  const ChartScene scene = WithFlagNames(c.flags, [&] { return RenderChartScene(chart, cie, o); });

  std::ostringstream corners;
  corners << std::setprecision(10);
  for (std::size_t k = 0; k < 4; ++k)
    corners << (k ? "," : "") << scene.corners[k][0] << "," << scene.corners[k][1];
  const CameraProfileRecord camera = RecordOf(o.camera);
  nlohmann::json j;
  j["format"] = "filmcolor-chart-scene";
  j["version"] = 1;
  j["chart"] = chart.name;
  j["image"] = "chart.png";
  j["width"] = scene.image.width;
  j["height"] = scene.image.height;
  j["corners"] = nlohmann::json::array();
  for (const auto& xy : scene.corners) j["corners"].push_back({xy[0], xy[1]});
  j["corners_option"] = corners.str();
  j["corner_patches"] = {chart.patch_names[0], chart.patch_names[5], chart.patch_names[23], chart.patch_names[18]};
  j["patch_px"] = o.patch_px;
  j["gap_px"] = o.gap_px;
  j["margin_px"] = o.margin_px;
  j["surround_reflectance"] = o.surround_reflectance;
  j["gain"] = o.gain;
  j["noise_dn"] = o.noise_dn;
  j["bits"] = o.bits;
  j["seed"] = o.seed;
  j["illuminant"] = cie.illuminant_name;
  j["observer"] = cie.observer_name;
  j["reference"] = {{"id", chart.source_id}, {"hash", chart.source_hash}};
  j["camera_profile"] = {{"id", camera.id}, {"hash", camera.hash}, {"text", camera.text}};
  j["command_line"] = JoinArgs(args);
  j["patches"] = nlohmann::json::array();
  for (std::size_t p = 0; p < chart.patches(); ++p)
    j["patches"].push_back({{"name", chart.patch_names[p]},
                            {"row", p / 6},
                            {"column", p % 6},
                            {"centre_px", {scene.centres[p][0], scene.centres[p][1]}},
                            {"xyz", {scene.patch_xyz[p][0], scene.patch_xyz[p][1], scene.patch_xyz[p][2]}},
                            {"clipped_channels", scene.patch_clipped[p]}});

  const std::string dir = c.out;
  const std::string png = (std::filesystem::path(dir) / "chart.png").string();
  const std::string sidecar = (std::filesystem::path(dir) / "chart.json").string();
  StagedOutputs staged;
  WriteRgbPng(staged.Stage(png, "--out"), scene.image, "--out");
  {
    const std::string path = staged.Stage(sidecar, "--out");
    const std::string text = j.dump(2) + "\n";
    WriteFileBytes(path, text.data(), text.size(), "--out " + sidecar);
  }
  staged.CommitAll();

  int clipped = 0, below_zero = 0;
  for (int n : scene.patch_clipped) clipped += n > 0;
  for (int n : scene.patch_below_zero) below_zero += n > 0;
  out << "chart: " << png << " (" << scene.image.width << " x " << scene.image.height << ", " << o.bits
      << "-bit), sidecar " << sidecar << "\n"
      << "corners: " << corners.str() << "\n"
      << "camera: " << camera.id << " (" << camera.hash << ")\n"
      << "clipped_patches: " << clipped << "\n";
  // The same words as invert calibrate's: a channel below 0 is outside the
  // camera's gamut (no exposure brings it in; calibrate leaves at most
  // kChartMaxClippedPatches such patches out of its fit), one at full scale is
  // over-exposed (calibrate refuses it).
  if (below_zero && !c.quiet)
    err << "lutgen: warning: " << below_zero << " patches have a channel at zero (outside the camera's gamut); "
        << "invert calibrate leaves up to " << kChartMaxClippedPatches << " such patches out of its fit\n";
  if (clipped > below_zero && !c.quiet)
    err << "lutgen: warning: " << clipped - below_zero << " patches reach full scale at gain " << o.gain
        << " (saturated; invert calibrate refuses them): raise --gain to darken the chart\n";
  if (!c.quiet) err << "lutgen: chart written in " << std::setprecision(3) << SecondsSince(t_start) << " s\n";
  return 0;
}

// The scene's inputs against the files it writes into --out.
void CheckScenePaths(const SceneCli& c) {
  RunPaths paths;
  paths.Input("--config", c.recipe).Input("--camera", c.camera);
  if (c.chart) {
    paths.Input("--chart-reference", c.chart_reference);
    for (const char* name : {"chart.png", "chart.json"})
      paths.Output("--out", (std::filesystem::path(c.out) / name).string());
  } else {
    const SceneFilePaths files = SceneFiles(c.out);
    paths.Output("--out", files.image).Output("--out", files.height).Output("--out", files.truth);
    paths.Output("--out", files.flat).Output("--out", files.dark);
    paths.Output("--out", (std::filesystem::path(c.out) / kRunManifestName).string());
  }
  paths.Output("--out", (std::filesystem::path(c.out) / kRunLockName).string());
  AddModelInputs(c.model, paths);
  paths.Check();
}

constexpr std::uint64_t kSceneFileBytesPerPixel = 48;  // RunScene's free-space check, an upper bound

int RunScene(SceneCli& c, const std::vector<std::string>& args, const std::string& resolved_config,
             std::ostream& out, std::ostream& err) {
  const auto t_start = Clock::now();
  // Everything is checked before anything is written.
  if (c.out.empty()) throw InputError("--out: an output folder is required");
  CheckScenePaths(c);
  if (std::filesystem::exists(c.out) && !std::filesystem::is_directory(c.out))
    throw InputError("--out: '" + c.out + "' is not a folder (scene writes image.png, height.tiff and truth.h5 into it)");
  OutputFolderGuard folder(c.out, "--out");  // a new folder in an existing parent; removed if the run fails
  const std::string run_id = NewRunId();
  const RunLock lock(c.out, "--out", run_id);  // one run at a time in the folder
  ApplyThreadCount(c.threads, err, "lutgen");
  if (!c.camera.empty()) {
    try {
      c.scene.camera = ReadCameraProfileFile(c.camera);
    } catch (const InputError& e) {
      throw InputError("--camera: " + std::string(e.what()));
    }
  }
  if (c.chart) {
    const int rc = RunChartScene(c, args, out, err);
    folder.Keep();
    return rc;
  }
  c.scene.model = ParseSceneModel(c.model_name, "--model");
  c.scene.tilt_distribution = ParseTiltDistribution(c.tilt_distribution_name, "--tilt-distribution");
  if (!c.vignetting_rgb.empty()) c.scene.vignetting_rgb = {c.vignetting_rgb[0], c.vignetting_rgb[1], c.vignetting_rgb[2]};
  c.scene.mixing.defocus_psf = ParseDefocusPsf(c.defocus_psf_name, "--defocus-psf");
  WithFlagNames(c.flags, [&] { ValidateSceneOptions(c.scene); });
  const SceneOptions& s = c.scene;

  const FacetModelConfig config = c.model.ToConfig();
  const double mem_bytes = static_cast<double>(EstimateSceneBytes(s, config.grid.size()));
  const double max_bytes = s.max_memory_gib * 1024.0 * 1024.0 * 1024.0;
  if (!c.quiet)
    err << "lutgen: scene " << s.width << " x " << s.height << " (" << SceneModelName(s.model) << ", "
        << s.bits << "-bit), estimated memory " << MiB(mem_bytes) << "\n";
  if (mem_bytes > max_bytes)
    throw InputError("scene too large: " + std::to_string(s.width) + " x " + std::to_string(s.height) + " needs " +
                     MiB(mem_bytes) + " of memory, above --max-memory " + MiB(max_bytes) +
                     "; make it smaller or raise --max-memory");
  // The files take at most this before compression (truth.h5 ~33 bytes a
  // pixel in its seven maps, the image up to 6, height.tiff 4): refused now,
  // not after the render, when the folder cannot hold them.
  RequireFreeSpace(c.out, kSceneFileBytesPerPixel * static_cast<std::uint64_t>(s.width) *
                              static_cast<std::uint64_t>(s.height),
                   "--out " + c.out);

  const CieData cie = LoadCieData(c.model.colord_dir);
  const FacetFilmModel model = c.model.Model(config, cie);
  const auto t_render = Clock::now();
  Scene scene;
  {
    // vgroove: one spectrum per grain (the seed count bounds it); grain: per pixel.
    const std::size_t pixels = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height);
    const std::size_t spectra =
        s.model == SceneModel::kVGroove
            ? static_cast<std::size_t>(std::max(1.0, std::round(static_cast<double>(pixels) /
                                                                 (s.grain_size_px * s.grain_size_px))))
            : pixels;
    ProgressBar progress("spectra", spectra, c.quiet ? 0 : -1);
    scene = WithFlagNames(c.flags, [&] { return RenderScene(model, s, &progress); });
  }
  const double render_s = SecondsSince(t_render);

  SceneProvenance prov;
  AddModelProvenance(config, c.model, cie, args, resolved_config, prov.text, prov.number);
  prov.text["wavelengths"] = config.grid.ToString();
  const CameraProfileRecord camera = RecordOf(s.camera);
  prov.text["camera_profile_id"] = camera.id;
  prov.text["camera_profile_hash"] = camera.hash;
  prov.text["camera_profile"] = camera.text;
  prov.number["facet_length_nm"] = config.facet_length_nm;
  prov.number["ambient_index"] = config.ambient_index;
  prov.text["run_id"] = run_id;

  const auto t_write = Clock::now();
  WriteSceneFiles(scene, s, prov, c.out, "--out", run_id);
  folder.Keep();
  const double write_s = SecondsSince(t_write);
  const double total_s = SecondsSince(t_start);

  const SceneStats& st = scene.stats;
  const std::size_t pixels = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height);
  out << std::setprecision(6);
  out << "scene: " << c.out << " (image.png, height.tiff, truth.h5)\n"
      << "size: " << s.width << " x " << s.height << ", " << s.bits << "-bit, model " << SceneModelName(s.model)
      << ", seed " << s.seed << "\n"
      << "grains: " << st.grains << " (mean area " << static_cast<double>(pixels) / static_cast<double>(st.grains)
      << " px)\n"
      << "tilt_distribution: " << TiltDistributionName(s.tilt_distribution);
  if (s.tilt_distribution == TiltDistribution::kUniform)
    out << " (half-width " << st.tilt_uniform_half_width_deg << " deg)";
  out << "\n"
      << "theta_m_deg: " << st.theta_m_min_deg << " .. " << st.theta_m_max_deg << " (escape cutoff "
      << st.escape_cutoff_deg << ")\n"
      << "thickness_nm: " << st.thickness_min_nm << " .. " << st.thickness_max_nm << "\n"
      << "macro_tilt_max_deg: " << st.macro_tilt_max_deg << " (" << st.sloped_regions << " sloped regions, "
      << st.pits << " pits)\n"
      << "masked_pixels: " << st.shadow_pixels + st.saturated_pixels << " (shadow " << st.shadow_pixels
      << ", saturated " << st.saturated_pixels << ")\n"
      << "spectra: " << st.spectra << "\n"
      << "threads: " << omp_get_max_threads() << "\n"
      << "render_s: " << render_s << " (surface " << st.seconds.at("surface") << ", grains "
      << st.seconds.at("grains") << ", colour " << st.seconds.at("colour") << ", camera " << st.seconds.at("camera")
      << ")\n"
      << "write_s: " << write_s << "\n"
      << "total_s: " << total_s << "\n";
  if (!c.quiet) err << "lutgen: scene written in " << std::setprecision(3) << total_s << " s\n";
  return 0;
}
}  // namespace

// `lutgen table`'s options into `t`; a recipe (tables/*.toml) holds them
// under a [table] section.
CLI::App* AddTableOptions(CLI::App& app, TableOptions& t) {
  CLI::App* table = app.add_subcommand("table", "Tabulate the forward model into an HDF5 table");
  // A recipe (tables/*.toml) holds the options of `table` under a [table]
  // section; --config belongs to the top-level app and falls through from the
  // subcommand so that `lutgen table --config R.toml` reads it.
  app.set_config("--config", "", "Read options from a TOML recipe with a [table] section (see tables/)");
  // A mistyped key or section is an error, not silently the default axes.
  app.allow_config_extras(CLI::config_extras_mode::error);
  table->allow_config_extras(CLI::config_extras_mode::error);
  table->fallthrough();
  table->add_option("--out", t.out, "Output table (.h5)")->required();
  table->add_option("--d0", t.d0, "Macro film thickness axis D0 in nm: START:STOP:STEP, a list or a value "
                                  "[default 100:140:0.5]");
  table->add_option("--voltage", t.voltage_V, "Anodizing voltage V: centre D0 on V * nm-per-volt + d0-offset")
      ->check(FiniteIn(0, 1e4));
  table->add_option("--nm-per-volt", t.nm_per_volt, "Film growth ratio in nm/V (paper: 118 nm / 82.5 V = 1.43)")
      ->check(FiniteIn(0, 1e3));
  table->add_option("--d0-offset", t.d0_offset_nm, "Thickness offset in nm added to V * ratio")
      ->check(FiniteIn(-1e6, 1e6))
      ->capture_default_str();
  table->add_option("--d0-span", t.d0_span_nm, "Total width of the D0 axis in nm (with --voltage)")
      ->check(FiniteIn(0, 1e6));
  table->add_option("--d0-step", t.d0_step_nm, "D0 step in nm (with --voltage)")->check(FiniteIn(0, 1e6));
  table->add_option("--theta", t.theta, "Facet tilt axis theta_m in degrees; 'auto' = +-escape cutoff at 0.1 deg")
      ->capture_default_str();
  table->add_option("--roughness", t.roughness, "Lobe exponent axis alpha (paper: 30)")->capture_default_str();
  t.model.AddTo(table);
  table->add_option("--min-lightness", t.min_lightness, "Nodes darker than this L* are flagged dark (invalid)")
      ->check(FiniteIn(0, 99.999))
      ->capture_default_str();
  table->add_flag("--store-reflectance", t.store_reflectance, "Also store R(lambda) per (D0, theta_m)");
  table->add_option("--max-memory", t.max_memory_gib, "Refuse grids needing more memory than this (GiB)")
      ->check(FiniteIn(1e-6, 1e6))
      ->capture_default_str();
  table->add_flag("--strict", t.strict, "Fail (instead of warn) when the wavelength step check exceeds 0.1 dE00");
  table->add_option("--step-check-pairs", t.step_check_pairs,
                    "(D0, theta_m) pairs re-evaluated at half the wavelength step (0 = skip)")
      ->check(CountIn(0, 1000000))
      ->capture_default_str();
  table->add_option("--deflate", t.deflate,
                    "HDF5 deflate level 0..9 (0 = uncompressed: fastest to write and to read; 1 makes the file about "
                    "2/3 the size, for shared storage or archives)")
      ->capture_default_str();
  table->add_option("--threads", t.threads, "OpenMP threads (0 = all cores)")->capture_default_str();
  table->add_option("--seed", t.seed, "Seed for the step-check sample")->capture_default_str();
  table->add_flag("--quiet", t.quiet, "No progress or estimates on stderr");
  table->add_option("--chart", t.chart, "Also write the theta_m x D0 colour chart (PNG)");
  table->add_option("--chart-roughness", t.chart_roughness, "alpha of the chart (nearest axis value)")
      ->check(FiniteIn(0, 1e6))
      ->capture_default_str();
  return table;
}

// `lutgen chart`'s options into `c`.
CLI::App* AddChartOptions(CLI::App& app, ChartOptionsCli& c) {
  CLI::App* chart = app.add_subcommand("chart", "Draw a colour chart (PNG) of a table or of the principle model");
  chart->add_option("--table", c.table, "Table (.h5) to draw: theta_m across, D0 down, one alpha");
  chart->add_option("--out", c.out, "Output PNG")->required();
  chart->add_option("--roughness", c.roughness, "alpha to draw (nearest axis value)")
      ->check(FiniteIn(0, 1e6))
      ->capture_default_str();
  chart->add_flag("--principle", c.principle,
                  "Draw the principle model (parallel film, incidence angle x thickness; paper Fig. 2.5)");
  chart->add_option("--thickness", c.thickness, "Thickness axis in nm for --principle")->capture_default_str();
  chart->add_option("--angle", c.angle, "Incidence angle axis in degrees for --principle")->capture_default_str();
  c.model.AddTo(chart);
  return chart;
}

// Parses `args` (argv[0] first); an exit code when the run ends here (help,
// version, or a parse error reported on `err`), nothing to go on.
using ParseOutcome = std::optional<int>;
// A recipe is a few hundred bytes of TOML; CLI11 reads the --config file
// itself, without a limit, so it is checked first: a regular file within
// this size (a device or an endless pipe would be read without end).
constexpr std::uintmax_t kMaxRecipeBytes = std::uintmax_t{1} << 20;
void CheckRecipeFiles(const std::vector<std::string>& args) {
  for (std::size_t i = 1; i < args.size(); ++i) {
    std::string path;
    if (args[i] == "--config" && i + 1 < args.size()) path = args[i + 1];
    else if (args[i].rfind("--config=", 0) == 0) path = args[i].substr(9);
    else continue;
    if (const std::string problem = InputFileProblem(path); !problem.empty())
      throw InputError("--config: '" + path + "' " + problem + "; expected a TOML recipe file (see tables/)");
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      throw InputError("--config: '" + path + "' is not a regular file (a device or a pipe); expected a TOML "
                       "recipe file (see tables/)");
    const std::uintmax_t bytes = std::filesystem::file_size(path, ec);
    if (ec || bytes > kMaxRecipeBytes)
      throw InputError("--config: '" + path + "' holds " + (ec ? std::string("an unknown number of") : std::to_string(bytes)) +
                       " bytes; expected a TOML recipe of at most " + std::to_string(kMaxRecipeBytes) + " bytes");
  }
}
ParseOutcome Parse(CLI::App& app, const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  try {
    CheckRecipeFiles(args);
  } catch (const InputError& e) {
    err << "lutgen: error: " << e.what() << "\n";
    return ParseOutcome{kExitBadInput};
  }
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend() - 1);  // CLI11 wants reverse order, no argv[0]
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return ParseOutcome{kExitOk};
  } catch (const CLI::CallForAllHelp&) {
    out << app.help("", CLI::AppFormatMode::All);
    return ParseOutcome{kExitOk};
  } catch (const CLI::CallForVersion&) {
    out << "lutgen " << FILMCOLOR_VERSION << "\n";
    return ParseOutcome{kExitOk};
  } catch (const CLI::ConfigError& e) {
    // CLI11 says "INI was not able to parse KEY"; say what a recipe holds.
    std::string key = e.what();
    const std::string prefix = "INI was not able to parse ";
    if (key.rfind(prefix, 0) == 0) key = key.substr(prefix.size());
    err << "lutgen: --config: unknown key or section '" << key
        << "'; expected the options of `lutgen table` or `lutgen scene` under [table] or [scene] (see tables/)\n";
    return ParseOutcome{kExitBadInput};
  } catch (const CLI::ParseError& e) {  // whatever CLI11's own code: bad input
    err << "lutgen: " << e.what() << "\n";
    return ParseOutcome{kExitBadInput};
  }
  return std::nullopt;
}

int RunLutgen(const std::vector<std::string>& raw_args, std::ostream& out, std::ostream& err) {
  CLI::App app{"lutgen: tabulates simulated CIELAB colours of anodized titanium (TiO2 on Ti) over film "
               "thickness D0, facet tilt theta_m and lobe roughness alpha"};
  app.require_subcommand(1);
  app.footer(ExitCodesHelp(false));
  app.set_version_flag("--version", std::string("lutgen ") + FILMCOLOR_VERSION);

  TableOptions t;
  CLI::App* table = AddTableOptions(app, t);
  ChartOptionsCli c;
  CLI::App* chart = AddChartOptions(app, c);
  SceneCli sc;
  CLI::App* scene = app.add_subcommand(
      "scene", "Render a synthetic microscope image, height map and truth from the forward model (for invert)");
  AddSceneOptions(scene, sc);
  scene->allow_config_extras(CLI::config_extras_mode::error);

  const std::vector<std::string> args = JoinNegativeValues(raw_args, kSignedValueOptions);
  if (const ParseOutcome done = Parse(app, args, out, err)) return *done;
  const CLI::Option* config = app.get_config_ptr();
  t.recipe = sc.recipe = config && config->count() > 0 ? config->as<std::string>() : std::string();
  try {
    if (table->parsed()) return RunTable(t, args, table->config_to_str(true, false), out, err);
    if (chart->parsed()) return RunChart(c, out);
    if (scene->parsed()) return RunScene(sc, args, scene->config_to_str(true, false), out, err);
  } catch (const InputError& e) {
    err << "lutgen: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    err << "lutgen: internal error: " << e.what() << "\n";
    return kExitInternalError;
  }
  return kExitBadInput;  // unreachable: CLI11 requires one subcommand
}

}  // namespace filmcolor
