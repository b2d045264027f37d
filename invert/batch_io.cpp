#include "invert/batch_io.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/io/json_input.h"
#include "common/io/whole_file.h"

namespace filmcolor {
namespace {

const char* const kCsvColumns[] = {
    "frame",          "folder",        "image",      "height_map",       "status",           "error",
    "globals",        "mode",          "d0_nm",      "d0_lo_nm",         "d0_hi_nm",         "roughness",
    "roughness_lo",   "roughness_hi",  "gain",       "gain_lo",          "gain_hi",          "valid_pixels",
    "region_pixels",  "valid_fraction", "mean_delta_e00", "median_delta_e00", "seconds",          "run_id"};

const char* StatusOf(const FrameOutcome& f) { return !f.finished ? "pending" : f.ok ? "ok" : "failed"; }

std::string CsvField(const std::string& s) {
  const bool quote = s.find_first_of(",\"\r\n") != std::string::npos ||
                     (!s.empty() && (s.front() == ' ' || s.back() == ' '));
  if (!quote) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  return q + "\"";
}

std::string Number(double v) { return std::isfinite(v) ? FormatNumber(v, 10) : std::string(); }
std::string Number(const std::optional<double>& v) { return v ? Number(*v) : std::string(); }

double ValidFraction(const FrameOutcome& f) {
  return f.region_pixels ? static_cast<double>(f.valid_pixels) / static_cast<double>(f.region_pixels) : NAN;
}

nlohmann::json OrNull(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); }

// NaN (not computed) is stored as null, and read back as NaN.
nlohmann::json FiniteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
double NumberOrNan(const nlohmann::json& j) { return j.is_number() ? j.get<double>() : NAN; }

nlohmann::json IntervalJson(const std::optional<GlobalInterval>& i) {
  if (!i) return nullptr;
  return {{"interval", {i->lo, i->hi}},
          {"interval_open", {i->lo_open, i->hi_open}},
          {"standard_error", FiniteOrNull(i->standard_error)},
          {"resolution", FiniteOrNull(i->resolution)}};
}

std::optional<GlobalInterval> IntervalFromJson(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("interval")) return std::nullopt;
  GlobalInterval i;
  i.lo = j["interval"].at(0).get<double>();
  i.hi = j["interval"].at(1).get<double>();
  i.lo_open = j["interval_open"].at(0).get<bool>();
  i.hi_open = j["interval_open"].at(1).get<bool>();
  i.standard_error = NumberOrNan(j.value("standard_error", nlohmann::json()));
  i.resolution = NumberOrNan(j.value("resolution", nlohmann::json()));
  return i;
}

std::optional<double> OptionalNumber(const nlohmann::json& row, const char* key) {
  const auto it = row.find(key);
  if (it == row.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

nlohmann::json FrameJson(const FrameOutcome& f, bool shared) {
  nlohmann::json j = {{"frame", f.index + 1},
                      {"folder", f.folder},
                      {"image", f.frame.image},
                      {"height_map", f.frame.height.empty() ? nlohmann::json(nullptr) : nlohmann::json(f.frame.height)},
                      {"list_line", f.frame.line ? nlohmann::json(f.frame.line) : nlohmann::json(nullptr)},
                      {"status", StatusOf(f)},
                      {"error", !f.finished || f.ok ? nlohmann::json(nullptr) : nlohmann::json(f.error)},
                      {"input_stamp", f.input_stamp},
                      {"run_id", f.ok ? nlohmann::json(f.run_id) : nlohmann::json(nullptr)},
                      {"resumed", f.resumed},
                      {"seconds", f.seconds}};
  if (!f.finished || !f.ok) return j;
  j["globals"] = shared ? "shared" : "frame";
  j["mode"] = f.mode;
  j["d0_nm"] = OrNull(f.d0_nm);
  j["roughness"] = OrNull(f.roughness);
  j["gain"] = OrNull(f.gain);
  j["intervals"] = {{"d0_nm", IntervalJson(f.d0_interval)},
                    {"roughness", IntervalJson(f.roughness_interval)},
                    {"gain", IntervalJson(f.gain_interval)}};
  j["valid_pixels"] = f.valid_pixels;
  j["region_pixels"] = f.region_pixels;
  j["valid_fraction"] = ValidFraction(f);
  j["mean_delta_e00"] = f.mean_delta_e00;
  j["median_delta_e00"] = f.median_delta_e00;
  return j;
}

void WriteText(const std::string& path, const std::string& text, const std::string& shown) {
  WriteFileBytes(path, text.data(), text.size(), "--out " + shown);
}

}  // namespace

std::string BatchSummaryCsv(const BatchResult& r) {
  std::ostringstream os;
  bool first = true;
  for (const char* c : kCsvColumns) {
    os << (first ? "" : ",") << c;
    first = false;
  }
  os << "\n";
  const bool shared = r.shared.has_value();
  for (const FrameOutcome& f : r.frames) {
    const bool done = f.finished && f.ok;
    const auto lo = [](const std::optional<GlobalInterval>& i) { return i ? Number(i->lo) : std::string(); };
    const auto hi = [](const std::optional<GlobalInterval>& i) { return i ? Number(i->hi) : std::string(); };
    const std::vector<std::string> fields = {
        std::to_string(f.index + 1),
        f.folder,
        f.frame.image,
        f.frame.height,
        StatusOf(f),
        f.finished && !f.ok ? f.error : std::string(),
        done ? (shared ? "shared" : "frame") : "",
        done ? f.mode : "",
        done ? Number(f.d0_nm) : "",
        lo(f.d0_interval),
        hi(f.d0_interval),
        done ? Number(f.roughness) : "",
        lo(f.roughness_interval),
        hi(f.roughness_interval),
        done ? Number(f.gain) : "",
        lo(f.gain_interval),
        hi(f.gain_interval),
        done ? std::to_string(f.valid_pixels) : "",
        done ? std::to_string(f.region_pixels) : "",
        done ? Number(ValidFraction(f)) : "",
        done ? Number(f.mean_delta_e00) : "",
        done ? Number(f.median_delta_e00) : "",
        f.finished ? Number(f.seconds) : "",
        done ? f.run_id : ""};
    for (std::size_t k = 0; k < fields.size(); ++k) os << (k ? "," : "") << CsvField(fields[k]);
    os << "\n";
  }
  return os.str();
}

nlohmann::json BatchSummaryJson(const BatchResult& r, const BatchOptions& o) {
  std::size_t ok = 0, failed = 0, pending = 0;
  for (const FrameOutcome& f : r.frames) (!f.finished ? pending : f.ok ? ok : failed) += 1;
  nlohmann::json j = {{"format", kBatchSummaryFormat},
                      {"format_version", kBatchSummaryVersion},
                      {"run_id", o.run_id},
                      {"resume_key", o.resume_key},
                      {"complete", r.complete},
                      {"table", o.table},
                      {"out", o.out_dir},
                      {"command_line", o.command_line},
                      {"frames_total", r.frames.size()},
                      {"frames_ok", ok},
                      {"frames_failed", failed},
                      {"frames_pending", pending},
                      {"globals", o.shared_globals ? "shared" : "per_frame"},
                      {"schedule", {{"frames_at_once", r.workers}, {"threads_per_frame", r.threads_per_worker}}},
                      {"search_indices_built", r.search_indices_built},
                      {"seconds", {{"read_table", r.read_table_s}, {"total", r.total_s}}}};
  if (r.shared) {
    const SharedGlobalsFit& s = *r.shared;
    // As each frame's (IntervalJson): the statistical interval, its standard
    // error and the systematic resolution, which frames of one sample share
    // and which the shared fit does not divide by √frames.
    const auto interval = [&](const char* parameter) -> nlohmann::json {
      for (const GlobalProfile& p : s.fit.profiles)
        if (p.parameter == parameter)
          return IntervalJson(GlobalInterval{p.lo, p.hi, p.lo_open, p.hi_open, p.standard_error, p.resolution,
                                             p.noise_bias_error});
      return nullptr;
    };
    j["shared_globals"] = {
        {"d0_nm", s.fit.d0_nm},
        {"roughness", s.fit.roughness},
        {"gain", s.fit.gain},
        {"fitted", {{"d0", !s.options.d0_nm}, {"roughness", !s.options.roughness}, {"gain", !s.options.gain}}},
        {"intervals", {{"d0_nm", interval("d0_nm")}, {"roughness", interval("roughness")}, {"gain", interval("gain")}}},
        {"frames", s.frames},
        {"sampled_pixels", s.sampled_pixels},
        {"coarse_pixels_per_frame", s.coarse_pixels_per_frame},
        {"weighting",
         "each frame contributes the sample a single run of it draws (--fit-sample pixels, --seed; all its valid "
         "pixels when fewer); identical colours merged, weights = sampled pixels"},
        {"seconds", {{"sampling", s.sampling_s}, {"fit", s.fit_s}, {"homogeneity", s.homogeneity_s}}},
        {"global_fit", JointFitJson(s.fit, s.options)}};
  } else {
    j["shared_globals"] = nullptr;
  }
  if (r.homogeneity) {
    const Homogeneity& h = *r.homogeneity;
    nlohmann::json tests = nlohmann::json::object();
    for (const HomogeneityTest& t : h.tests)
      tests[t.parameter] = {{"frames", t.frames},
                            {"weighted_mean", t.weighted_mean},
                            {"chi_square", t.chi_square},
                            {"degrees_of_freedom", t.degrees_of_freedom},
                            {"p_value", t.p_value},
                            {"rejected", t.rejected}};
    j["homogeneity"] = {{"frames_not_one_sample", h.frames_not_one_sample},
                        {"level", h.level},
                        {"per_test_level", h.per_test_level},
                        {"tests", tests},
                        {"method",
                         "chi-square of each global's frame estimates about their precision-weighted mean, variance "
                         "per frame = standard_error^2 + resolution^2, K - 1 degrees of freedom, Bonferroni over the "
                         "globals tested"}};
  } else {
    j["homogeneity"] = nullptr;
  }
  nlohmann::json frames = nlohmann::json::array();
  for (const FrameOutcome& f : r.frames) frames.push_back(FrameJson(f, r.shared.has_value()));
  j["frames"] = frames;
  return j;
}

FrameOutcome FrameFromSummaryJson(const nlohmann::json& row) {
  FrameOutcome f;
  const std::string status = row.value("status", "");
  f.finished = status == "ok" || status == "failed";
  f.ok = status == "ok";
  f.error = row.value("error", nlohmann::json()).is_string() ? row["error"].get<std::string>() : "";
  f.run_id = row.value("run_id", nlohmann::json()).is_string() ? row["run_id"].get<std::string>() : "";
  f.input_stamp = row.value("input_stamp", "");
  f.folder = row.value("folder", "");
  f.frame.image = row.value("image", "");
  f.frame.height = row.value("height_map", nlohmann::json()).is_string() ? row["height_map"].get<std::string>() : "";
  f.seconds = row.value("seconds", 0.0);
  if (!f.ok) return f;
  f.mode = row.value("mode", "");
  f.d0_nm = OptionalNumber(row, "d0_nm");
  f.roughness = OptionalNumber(row, "roughness");
  f.gain = OptionalNumber(row, "gain");
  if (const auto it = row.find("intervals"); it != row.end() && it->is_object()) {
    f.d0_interval = IntervalFromJson(it->value("d0_nm", nlohmann::json()));
    f.roughness_interval = IntervalFromJson(it->value("roughness", nlohmann::json()));
    f.gain_interval = IntervalFromJson(it->value("gain", nlohmann::json()));
  }
  f.valid_pixels = row.value("valid_pixels", std::size_t{0});
  f.region_pixels = row.value("region_pixels", std::size_t{0});
  f.mean_delta_e00 = NumberOrNan(row.value("mean_delta_e00", nlohmann::json()));
  f.median_delta_e00 = NumberOrNan(row.value("median_delta_e00", nlohmann::json()));
  return f;
}

std::optional<nlohmann::json> ReadBatchSummaryJson(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string path = (fs::path(dir) / kBatchSummaryJson).string();
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::nullopt;
  // A summary of a hundred thousand frames is tens of megabytes.
  constexpr std::uint64_t kMaxSummaryBytes = std::uint64_t{1} << 30;
  nlohmann::json j = ParseJsonDocument(
      ReadWholeFile(path, "the batch summary", kMaxSummaryBytes, "the size limit of a batch summary"), path + ": ");
  if (!j.is_object() || j.value("format", "") != kBatchSummaryFormat || !j.contains("format_version") ||
      j["format_version"] != kBatchSummaryVersion || !j.contains("frames") || !j["frames"].is_array())
    throw InputError(path + ": not a " + std::string(kBatchSummaryFormat) + " version " +
                     std::to_string(kBatchSummaryVersion) + " file; expected the summary of an invert --images run");
  return j;
}

void WriteBatchSummary(const BatchResult& r, const BatchOptions& o, const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string csv_path = (fs::path(dir) / kBatchSummaryCsv).string();
  const std::string json_path = (fs::path(dir) / kBatchSummaryJson).string();
  StagedOutputs staged;
  const std::string csv_temp = staged.Stage(csv_path, "--out");
  const std::string json_temp = staged.Stage(json_path, "--out");
  WriteText(csv_temp, BatchSummaryCsv(r), csv_path);
  const nlohmann::json j = BatchSummaryJson(r, o);
  WriteText(json_temp, j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n", json_path);
  staged.CommitAll();
}

}  // namespace filmcolor
