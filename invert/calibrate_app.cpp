#include "invert/calibrate_app.h"

#include <CLI/CLI.hpp>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>

#include "common/cli/cli_util.h"
#include "common/cli/exit_codes.h"
#include "common/cli/cli_validators.h"
#include "common/cli/run_paths.h"
#include "common/colour/cie_data.h"
#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/run_id.h"
#include "common/core/text.h"
#include "common/io/camera_profile_io.h"
#include "common/io/cie_files.h"
#include "common/io/colour_chart_io.h"
#include "common/io/image_io.h"
#include "common/io/whole_file.h"
#include "invert/calibration.h"
#include "invert/calibration_outputs.h"

namespace filmcolor {
namespace {

namespace q = calibration_quantity;

const FlagsByQuantity kFlags = {
    {q::kCorners, "--corners"},         {q::kImage, "--image"},         {q::kSampleFraction, "--sample-fraction"},
    {q::kGamma, "--gamma"},             {q::kChartGain, "--chart-gain"}, {q::kGains, "--gains"},
    {"camera profile", "--curve-from"},
};

struct CalibrateCli {
  std::string image, corners, out, table, figure, reference = DefaultColorCheckerReferencePath();
  std::string curve = "gamma", gamma = "fit", curve_from, gains = "1,1,1";
  std::string colord_dir = kColordDataDir;
  double sample_fraction = 0.5, chart_gain = 1.0;
  bool root_polynomial = false, no_refine = false, quiet = false;
};

std::vector<double> ParseList(const std::string& text, std::size_t n, const std::string& option,
                              const std::string& expected) {
  std::vector<double> v;
  for (const std::string& field : SplitOn(text, ',')) {
    double x = 0;
    if (ParseNumber(Trim(field), &x) != NumberParse::kOk)
      throw InputError(option + ": '" + Trim(field) + "' is not a finite number; expected " + expected);
    v.push_back(x);
  }
  if (v.size() != n)
    throw InputError(option + ": got " + std::to_string(v.size()) + " numbers; expected " + expected);
  return v;
}

// "DIR/NAME.json" → "DIR/NAME_patches" + suffix.
std::string Beside(const std::string& profile, const std::string& suffix) {
  std::filesystem::path p(profile);
  return (p.parent_path() / (p.stem().string() + suffix)).string();
}

// The chart image was read already (within the default limits): its bytes again.
std::string FileHash(const std::string& path) {
  return Fnv1a64Hex(ReadWholeFile(path, "the chart image", ReadLimits{}));
}

void AddOptions(CLI::App& app, CalibrateCli& c) {
  app.add_option("--image", c.image, "Image of a ColorChecker Classic 24 under the microscope's illumination (RGB)")
      ->required();
  app.add_option("--corners", c.corners,
                 "Centres of the corner patches in px, x0,y0,x1,y1,x2,y2,x3,y3: dark skin (1), bluish green (6), "
                 "black (24), white (19), i.e. clockwise from the top left of the upright chart; a pixel (i, j) "
                 "covers [i, i+1) x [j, j+1)")
      ->required();
  app.add_option("--out", c.out, "The camera profile to write (JSON), for invert --camera and lutgen scene --camera")
      ->required();
  app.add_option("--table", c.table, "Per-patch table (CSV) [default: beside --out, NAME_patches.csv]");
  app.add_option("--figure", c.figure, "Reference vs reproduced patches (PNG) [default: NAME_patches.png]");
  app.add_option("--reference", c.reference, "The chart's spectral reflectances (CSV, tables/colorchecker/)")
      ->capture_default_str();
  app.add_option("--curve", c.curve, "Linearisation: gamma (linear = V^gamma) or srgb (IEC 61966-2-1)")
      ->check(CLI::IsMember({"gamma", "srgb"}))
      ->capture_default_str();
  app.add_option("--gamma", c.gamma, "With --curve gamma: the exponent, or fit")->capture_default_str();
  app.add_option("--curve-from", c.curve_from,
                 "Take the linearisation and gains from this profile (e.g. a measured per-channel LUT) and fit the "
                 "matrix only");
  app.add_flag("--root-polynomial", c.root_polynomial,
               "Also fit the degree-2 root-polynomial terms sqrt(RG), sqrt(GB), sqrt(RB) (Finlayson et al. 2015)");
  app.add_option("--gains", c.gains, "White-balance gains R,G,B written into the profile (the matrix absorbs the rest)")
      ->capture_default_str();
  app.add_option("--chart-gain", c.chart_gain,
                 "Exposure gain g at which the chart was taken, in invert's sense (XYZ_model = g 100 XYZ_image); 1 = "
                 "the sample images' gain is measured against the chart's exposure")
      ->check(FiniteIn(1e-3, 1e3))
      ->capture_default_str();
  app.add_option("--sample-fraction", c.sample_fraction, "Side of the sampled square per patch / patch pitch")
      ->check(FiniteIn(0.01, 1))
      ->capture_default_str();
  app.add_flag("--no-refine", c.no_refine, "Least squares in XYZ only (no CIEDE2000 refinement)");
  app.add_option("--colord-dir", c.colord_dir, "Folder of Debian's colord-data CIE tables")->capture_default_str();
  app.add_flag("--quiet", c.quiet, "Nothing on stderr but errors");
}

int Run(const CalibrateCli& c, const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  const std::string table_path = c.table.empty() ? Beside(c.out, "_patches.csv") : c.table;
  const std::string figure_path = c.figure.empty() ? Beside(c.out, "_patches.png") : c.figure;
  RunPaths paths;
  paths.Input("--image", c.image).Input("--reference", c.reference).Input("--curve-from", c.curve_from);
  paths.Output("--out", c.out).Output("--table", table_path).Output("--figure", figure_path);
  paths.Check();
  CalibrationOptions o;
  const std::vector<double> corners =
      ParseList(c.corners, 8, "--corners", "8 numbers x0,y0,x1,y1,x2,y2,x3,y3 (px)");
  for (std::size_t k = 0; k < 4; ++k) o.corners[k] = {corners[2 * k], corners[2 * k + 1]};
  const std::vector<double> gains = ParseList(c.gains, 3, "--gains", "3 gains R,G,B");
  o.gains = {gains[0], gains[1], gains[2]};
  o.curve = c.curve == "srgb" ? ToneCurve::kSrgb : ToneCurve::kGamma;
  if (c.gamma != "fit") {
    if (c.curve != "gamma") throw InputError("--gamma: only with --curve gamma");
    double g = 0;
    if (ParseNumber(Trim(c.gamma), &g) != NumberParse::kOk)
      throw InputError("--gamma: expected 'fit' or an exponent, got '" + c.gamma + "'");
    o.gamma = g;
  }
  if (!c.curve_from.empty()) {
    try {
      o.curve_from = ReadCameraProfileFile(c.curve_from);
    } catch (const InputError& e) {
      throw InputError("--curve-from: " + std::string(e.what()));
    }
  }
  o.root_polynomial = c.root_polynomial;
  o.chart_gain = c.chart_gain;
  o.sample_fraction = c.sample_fraction;
  o.refine = !c.no_refine;

  StagedOutputs staged;  // checks the folders before any work
  const std::string staged_profile = staged.Stage(c.out, "--out");
  const std::string staged_table = staged.Stage(table_path, "--table");
  const std::string staged_figure = staged.Stage(figure_path, "--figure");

  const RgbImage image = [&] {
    try {
      return LoadRgbImage(c.image);
    } catch (const InputError& e) {
      throw InputError("--image: " + std::string(e.what()));
    }
  }();
  const ColourChartReference chart = [&] {
    try {
      return ReadColorCheckerReference(c.reference);
    } catch (const InputError& e) {
      throw InputError("--reference: " + std::string(e.what()));
    }
  }();
  const CieData cie = LoadCieData(c.colord_dir);
  const ColorimetricWeights weights = MakeColorimetricWeights(cie, chart.grid);
  const std::vector<Vec3> reference_xyz = ChartPatchXyz(chart, weights);
  const Vec3 white = {weights.white_xyz[0], weights.white_xyz[1], weights.white_xyz[2]};
  CalibrationResult r = WithFlagNames(kFlags, [&] { return CalibrateCamera(image, chart, reference_xyz, white, o); });

  nlohmann::json provenance = {
      {"created_by", std::string("invert calibrate ") + FILMCOLOR_VERSION},
      {"created_utc", UtcNowIso8601()},
      {"run_id", NewRunId()},  // which run wrote the profile (common/core/run_id.h)
      {"command_line", JoinArgs(args)},
      {"chart", chart.name},
      {"reference", {{"id", chart.source_id}, {"hash", chart.source_hash}}},
      {"illuminant", cie.illuminant_name},
      {"observer", cie.observer_name},
      {"image", {{"path", c.image}, {"hash", FileHash(c.image)}, {"width", image.width}, {"height", image.height},
                 {"bits", image.bits}}},
      {"corners_px", {corners[0], corners[1], corners[2], corners[3], corners[4], corners[5], corners[6], corners[7]}},
      {"sample_fraction", o.sample_fraction},
      {"chart_gain", o.chart_gain},
      {"calibration", CalibrationJson(r)}};
  r.profile.provenance_json = provenance.dump();

  WriteCameraProfileFile(r.profile, staged_profile, "--out");
  {
    const std::string csv = CalibrationCsv(r);
    WriteFileBytes(staged_table, csv.data(), csv.size(), "--table " + table_path);
  }
  WriteCalibrationFigure(r, "invert calibrate: " + std::filesystem::path(c.image).filename().string() + " (" +
                                ToneCurveName(r.profile.curve) + (o.root_polynomial ? ", root-polynomial" : "") + ")",
                         staged_figure, "--figure");
  staged.CommitAll();

  out << std::fixed << std::setprecision(3);
  out << "patch  name                    dE00   (least squares)\n";
  for (std::size_t i = 0; i < r.patches.size(); ++i)
    out << std::setw(5) << i + 1 << "  " << std::left << std::setw(22) << r.patches[i].name << std::right << " "
        << std::setw(6) << r.patches[i].delta_e00 << "   (" << r.patches[i].least_squares_delta_e00 << ")\n";
  out << "curve           " << ToneCurveName(r.profile.curve);
  if (r.profile.curve == ToneCurve::kGamma)
    out << " " << std::setprecision(5) << r.profile.gamma << (r.gamma_fitted ? " (fitted)" : " (given)");
  out << "\n" << std::setprecision(3) << "mean dE00       " << r.mean_delta_e00 << " (least squares "
      << r.least_squares_mean_delta_e00 << ")\n"
      << "max dE00        " << r.max_delta_e00 << " (least squares " << r.least_squares_max_delta_e00 << ")\n"
      << "outputs         " << c.out << ", " << table_path << ", " << figure_path << "\n";
  if (!r.warning.empty()) err << "invert calibrate: warning: " << r.warning << "\n";
  if (!c.quiet) err << "invert calibrate: " << r.refine_evaluations << " refinement evaluations\n";
  return 0;
}

}  // namespace

int RunCalibrate(const std::vector<std::string>& raw_args, std::ostream& out, std::ostream& err) {
  CLI::App app{"invert calibrate: fits a camera profile (linearisation, matrix to XYZ, optional root-polynomial "
               "terms) to an image of an X-Rite ColorChecker Classic 24 under the tables' illuminant (D65)"};
  app.name("invert calibrate");
  app.footer(ExitCodesHelp(false));
  CalibrateCli c;
  AddOptions(app, c);
  // Drop "calibrate"; CLI11 wants the rest reversed, without argv[0].
  std::vector<std::string> args(raw_args.begin(), raw_args.end());
  if (args.size() > 1) args.erase(args.begin() + 1);
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend() - 1);
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    out << app.help();
    return kExitOk;
  } catch (const CLI::ParseError& e) {  // whatever CLI11's own code: bad input
    err << "invert calibrate: " << e.what() << "\n";
    return kExitBadInput;
  }
  try {
    return Run(c, raw_args, out, err);
  } catch (const InputError& e) {
    err << "invert calibrate: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    err << "invert calibrate: internal error: " << e.what() << "\n";
    return kExitInternalError;
  }
}

}  // namespace filmcolor
