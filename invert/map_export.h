// invert --export: the result's maps as files the field's viewers open
// (docs/invert.md, "Maps for Fiji and napari").  Each map is one file named as its result.h5 dataset and holding
// the same values: every image-shaped scalar map of result.h5 except
// node_index (an index into the table, not a measurement):
//   always                 theta_m_deg (deg), thickness_nm (nm), delta_e00,
//                          mask (uint8 MaskCode)
//   paper mode, noise      theta_m_sd_deg (deg), thickness_sd_nm (nm): the
//   estimated              answer's SD from the frame's noise;
//                          predicted_residual_de00: the in-model residual
//                          the noise predicts (model_check.h)
//   free and grain modes   d0_nm (nm), roughness (the lobe exponent α)
//   a fitted field         d0_nm (nm) and exposure_gain per pixel (paper mode)
//   with a height map      tilt_deg (deg), height_nm (nm)
//   the ambiguity search   ambiguity_gap_de00, alternative_theta_m_deg,
//                          alternative_thickness_nm, alternative_d0_nm
//   the order check        order_gap_de00, order_ambiguous (uint8, 1 = another order)
//   grain mode             grain_id (float32; NaN = no grain; exact below 2^24)
// Float maps are float32 with NaN where result.h5 has NaN (masked pixels).
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "invert/inversion.h"

namespace filmcolor {

// The formats --export writes; a new one is a value here, a name in
// ExportFormatName and a writer in WriteMapExports.
enum class ExportFormat {
  kTiff,  // float32/uint8 TIFF, one per map, calibrated for Fiji/ImageJ and tifffile (common/io/tiff_writer.h)
};
const char* ExportFormatName(ExportFormat format);  // "tiff"
// Every format's name, for --help and messages: "tiff".
std::string ExportFormatNames();

// "none" → {}; a name or a comma-separated list of names ("tiff") → those
// formats, each once, in the order given.  InputError "OPTION: expected none
// or a comma-separated list of tiff, got 'TEXT'" for anything else (an
// unknown or repeated name, an empty item, "none" in a list).
std::vector<ExportFormat> ParseExportFormats(const std::string& text, const std::string& option = "--export");

struct MapExportOptions {
  std::vector<ExportFormat> formats;  // empty: nothing exported
  // The pixel pitch (nm, > 0) when the user gave it; unset: not known, and
  // the files carry no physical pixel size (the TIFFs' descriptions say so).
  std::optional<double> pixel_size_nm;
};

// One map of the result as it is exported.
struct ExportedMap {
  std::string name;      // the result.h5 dataset, and the files' stem: "theta_m_deg"
  std::string quantity;  // printable ASCII: "facet tilt theta_m"
  std::string unit;      // of the values: "deg", "nm"; empty = dimensionless
  std::string nan_meaning;  // float maps: what NaN stands for ("masked pixel")
  const std::vector<float>* f32 = nullptr;         // exactly one of f32 and u8
  const std::vector<std::uint8_t>* u8 = nullptr;
  std::optional<std::pair<double, double>> display_range;  // for the codes of uint8 maps
};

// The maps `r` holds, in the order listed at the top of this file.
// `converted` receives maps that are not float32 or uint8 in the result
// (grain_id) and must outlive the returned pointers (a deque: appending
// keeps the earlier elements in place).
std::vector<ExportedMap> ExportedMaps(const InversionResult& r, std::deque<std::vector<float>>& converted);

// Every file name an export of any format may write, in a fixed order
// ("theta_m_deg.tif", ...): the files of an earlier run in the same folder
// that this run does not write are among them (stale).
std::vector<std::string> ExportFileNames();

// Writes every map of `r` in each of `e.formats`; `path_of(file name)` gives
// the path to write each file to (called once per file, on this thread,
// before any is written).  The files are written in parallel, one per
// thread; the first failure is rethrown after all have finished.
void WriteMapExports(const InversionResult& r, const MapExportOptions& e,
                     const std::function<std::string(const char*)>& path_of);

}  // namespace filmcolor
