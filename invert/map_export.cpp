#include "invert/map_export.h"

#include <array>
#include <cmath>
#include <exception>
#include <limits>

#include "common/core/errors.h"
#include "common/core/mask_codes.h"
#include "common/core/text.h"
#include "common/io/tiff_writer.h"

namespace filmcolor {
namespace {

constexpr std::array<ExportFormat, 1> kFormats = {ExportFormat::kTiff};

// Every map an export may hold, in the order of the list in the header.
constexpr std::array<const char*, 19> kMapNames = {
    "theta_m_deg",        "thickness_nm",           "delta_e00",                "mask",
    "theta_m_sd_deg",     "thickness_sd_nm",        "predicted_residual_de00",  "exposure_gain",
    "d0_nm",              "roughness",              "tilt_deg",                 "height_nm",
    "ambiguity_gap_de00", "alternative_theta_m_deg", "alternative_thickness_nm", "alternative_d0_nm",
    "order_gap_de00",     "order_ambiguous",        "grain_id"};

const char* FileExtension(ExportFormat format) {
  switch (format) {
    case ExportFormat::kTiff: return ".tif";
  }
  return "";
}

// "0 valid, 1 shadow, ..." (mask codes, common/core/mask_codes.h).
std::string MaskCodeList() {
  std::string text;
  for (std::uint8_t c = 0; c < kMaskCount; ++c)
    text += (c ? ", " : "") + std::to_string(c) + " " + MaskCodeName(c);
  return text;
}

// The description lines every file of the run shares.
std::vector<std::pair<std::string, std::string>> RunNotes(const InversionResult& r) {
  std::vector<std::pair<std::string, std::string>> notes = {
      {"mode", r.mode_name},
      {"region_xywh", std::to_string(r.region.x) + "," + std::to_string(r.region.y) + "," +
                          std::to_string(r.region.w) + "," + std::to_string(r.region.h)}};
  if (r.mode_name == "paper") {
    notes.emplace_back("d0_nm", FormatNumber(r.d0_fit_nm));
    notes.emplace_back("roughness", FormatNumber(r.roughness_fit));
  }
  notes.emplace_back("gain", FormatNumber(r.gain_fit));
  return notes;
}

TiffMapInfo TiffInfo(const ExportedMap& m, const InversionResult& r, const MapExportOptions& e) {
  TiffMapInfo info;
  info.quantity = m.quantity;
  info.value_unit = m.unit;
  constexpr double kNmPerUm = 1000;
  if (e.pixel_size_nm) info.pixel_size_um = *e.pixel_size_nm / kNmPerUm;
  info.no_pixel_size_reason = "invert was not given --pixel-size";
  info.display_range = m.display_range;
  info.notes.emplace_back("dataset", m.name + " of result.h5");
  if (m.f32) info.notes.emplace_back("nan", m.nan_meaning);
  if (m.name == "mask") info.notes.emplace_back("codes", MaskCodeList());
  for (auto& note : RunNotes(r)) info.notes.push_back(std::move(note));
  info.software = std::string("filmcolor ") + FILMCOLOR_VERSION + " invert";
  return info;
}

}  // namespace

const char* ExportFormatName(ExportFormat format) {
  switch (format) {
    case ExportFormat::kTiff: return "tiff";
  }
  return "?";
}

std::string ExportFormatNames() {
  std::string names;
  for (ExportFormat f : kFormats) names += (names.empty() ? "" : ", ") + std::string(ExportFormatName(f));
  return names;
}

std::vector<ExportFormat> ParseExportFormats(const std::string& text, const std::string& option) {
  if (Trim(text) == "none") return {};
  const InputError refused(option + ": expected none or a comma-separated list of " + ExportFormatNames() +
                           ", got '" + text + "'");
  std::vector<ExportFormat> formats;
  for (const std::string& item : SplitOn(text, ',')) {
    const std::string name = Trim(item);
    bool known = false;
    for (ExportFormat f : kFormats) {
      if (name != ExportFormatName(f)) continue;
      for (ExportFormat seen : formats)
        if (seen == f) throw refused;  // given twice
      formats.push_back(f);
      known = true;
    }
    if (!known) throw refused;
  }
  return formats;
}

std::vector<ExportedMap> ExportedMaps(const InversionResult& r, std::deque<std::vector<float>>& converted) {
  std::vector<ExportedMap> maps;
  constexpr char kMasked[] = "masked pixel";
  const auto f32 = [&](const char* name, const char* quantity, const char* unit, const std::vector<float>& v,
                       const char* nan_meaning) {
    ExportedMap m;
    m.name = name;
    m.quantity = quantity;
    m.unit = unit;
    m.nan_meaning = nan_meaning;
    m.f32 = &v;
    maps.push_back(std::move(m));
  };
  const auto u8 = [&](const char* name, const char* quantity, const std::vector<std::uint8_t>& v, double max_code) {
    ExportedMap m;
    m.name = name;
    m.quantity = quantity;
    m.u8 = &v;
    m.display_range = std::make_pair(0.0, max_code);
    maps.push_back(std::move(m));
  };
  f32("theta_m_deg", "facet tilt theta_m", "deg", r.theta_m_deg, kMasked);
  f32("thickness_nm", "local film thickness D (D0 + L tan theta_m)", "nm", r.thickness_nm, kMasked);
  f32("delta_e00", "residual CIEDE2000 colour difference dE00 between pixel and answer", "", r.delta_e00,
      kMasked);
  u8("mask", "mask code (see codes; 0 valid)", r.mask, kMaskCount - 1);
  if (!r.theta_m_sd_deg.empty()) {
    f32("theta_m_sd_deg", "SD of theta_m from the frame's noise (globals held)", "deg", r.theta_m_sd_deg, kMasked);
    f32("thickness_sd_nm", "SD of D from the frame's noise (globals held)", "nm", r.thickness_sd_nm, kMasked);
  }
  if (!r.predicted_residual_de00.empty())
    f32("predicted_residual_de00", "predicted in-model residual RMS dE00 from the frame's noise", "",
        r.predicted_residual_de00, kMasked);
  if (r.field_fit.fitted) {  // paper mode with a fitted D0 or gain field: D0 and the gain per pixel
    f32("d0_nm", "macro film thickness D0 of the fitted field at the pixel", "nm", r.d0_nm, kMasked);
    f32("exposure_gain", "exposure gain g of the fitted field at the pixel", "", r.gain_map, kMasked);
  }
  if (r.mode_name != "paper") {  // paper mode's D0 and alpha are one value each (the notes)
    f32("d0_nm", "macro film thickness D0 of the answer", "nm", r.d0_nm, kMasked);
    f32("roughness", "lobe exponent alpha of the answer", "", r.roughness, kMasked);
  }
  if (const auto& h = r.height_analysis) {
    f32("tilt_deg", "macro tilt of the height map (5-point stencil)", "deg", h->tilt_deg,
        "undefined (a non-finite height in the stencil)");
    f32("height_nm", "height of the height map", "nm", h->height_nm, "no finite height");
  }
  if (const auto& a = r.ambiguity) {
    constexpr char kNone[] = "masked pixel or no alternative found";
    f32("ambiguity_gap_de00", "dE00 gap to the best answer outside the neighbourhood", "", a->gap_de00, kNone);
    f32("alternative_theta_m_deg", "facet tilt theta_m of the alternative answer", "deg",
        a->alternative_theta_m_deg, kNone);
    f32("alternative_thickness_nm", "local film thickness D of the alternative answer", "nm",
        a->alternative_thickness_nm, kNone);
    f32("alternative_d0_nm", "macro film thickness D0 of the alternative answer", "nm", a->alternative_d0_nm,
        kNone);
  }
  if (const auto& c = r.order_check) {
    f32("order_gap_de00", "dE00 gap to the best answer of another interference order", "", c->gap_de00,
        "masked pixel or no answer of another order found");
    u8("order_ambiguous", "another interference order within the dE00 margin (1 yes, 0 no)", c->ambiguous, 1);
  }
  if (r.grains) {
    // int32 ids (-1 = none) as float32: exact below 2^24 grains.
    std::vector<float>& ids = converted.emplace_back();
    ids.reserve(r.grains->map.grain_id.size());
    for (std::int32_t id : r.grains->map.grain_id)
      ids.push_back(id < 0 ? std::numeric_limits<float>::quiet_NaN() : static_cast<float>(id));
    f32("grain_id", "grain of each pixel (grain mode)", "", ids, "not in a grain");
  }
  return maps;
}

std::vector<std::string> ExportFileNames() {
  std::vector<std::string> names;
  for (ExportFormat f : kFormats)
    for (const char* map : kMapNames)
      names.push_back(std::string(map) + FileExtension(f));
  return names;
}

void WriteMapExports(const InversionResult& r, const MapExportOptions& e,
                     const std::function<std::string(const char*)>& path_of) {
  if (e.formats.empty()) return;
  std::deque<std::vector<float>> converted;
  const std::vector<ExportedMap> maps = ExportedMaps(r, converted);
  struct Job {
    const ExportedMap* map;
    ExportFormat format;
    std::string path;
  };
  std::vector<Job> jobs;  // staged first, on this thread (the stager need not be thread-safe)
  for (ExportFormat f : e.formats)
    for (const ExportedMap& m : maps) jobs.push_back({&m, f, path_of((m.name + FileExtension(f)).c_str())});
  std::exception_ptr first;  // of the first failing job in order, not in time
  std::size_t first_at = jobs.size();
#pragma omp parallel for schedule(dynamic)
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    try {
      const Job& job = jobs[i];
      switch (job.format) {
        case ExportFormat::kTiff: {
          const TiffMapInfo info = TiffInfo(*job.map, r, e);
          if (job.map->f32)
            WriteMapTiff(job.path, r.width, r.height, *job.map->f32, info);
          else
            WriteMapTiff(job.path, r.width, r.height, *job.map->u8, info);
          break;
        }
      }
    } catch (...) {
#pragma omp critical(filmcolor_map_export_error)
      if (i < first_at) {
        first_at = i;
        first = std::current_exception();
      }
    }
  }
  if (first) std::rethrow_exception(first);
}

}  // namespace filmcolor
