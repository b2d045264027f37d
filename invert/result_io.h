// The result files of `invert` (docs/file-formats.md, "result.h5";
// "Outputs"), all under DIR and each written to a temporary name first:
//   DIR/result.h5     image-shaped maps theta_m_deg, thickness_nm, delta_e00
//                     (float32, NaN masked), d0_nm and roughness (free and
//                     grain modes only: paper mode's are the root
//                     attributes of the same names), node_index
//                     (int64, -1 masked), mask (uint8, MaskCode), pixel_xy
//                     [h, w, 2] (CIE 1931 x, y of each pixel), with a height
//                     map tilt_deg and height_nm (the region's); d0_sweep
//                     [n, 3] (D0 nm, mean ΔE00, gain); attributes: fitted
//                     globals, run times, options, the camera profile
//                     (camera_profile, _id, _hash), with --fit
//                     white-balance white_balance_gain_{r,g,b} and for R
//                     and B _lo, _hi, _identifiable; the table's provenance
//                     (prefixed "table_").
//   DIR/summary.json  the numbers of the run.
//   DIR/*.png         quick-looks (--quicklooks, see QuickLooks below).
//   DIR/*.tif         the maps for Fiji and napari (--export tiff, invert/map_export.h).
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "invert/map_export.h"

namespace filmcolor {

// The joint global fit as summary.json's "global_fit" block.
nlohmann::json JointFitJson(const JointFit& fit, const JointFitOptions& options);
// With the white-balance fit, its "white_balance" member: gains [R, G, B],
// interval and identifiable per channel (G held: [1, 1], true), at_bound.
nlohmann::json WhiteBalanceJson(const JointFit& fit, const JointFitOptions& options);
// summary.json's content.
// summary.json's content; `run_id` (when given) as its "run_id".
nlohmann::json SummaryJson(const InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                           const std::string& run_id = "");

// `run_id` (when given) as the root attribute run_id.  The attribute
// summary_json is summary.json without the profile's text (camera_profile
// holds it once).
void WriteResultHdf5(const InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                     const std::string& command_line, const std::string& path, const std::string& run_id = "");

// Which quick-look PNGs invert writes (--quicklooks).  kBasic: the θm
// histogram (paper Fig. 4.2), the D0 sweep and the mask map;
// kAll: also the full-size θm, thickness, ΔE00 and ambiguity-gap maps and the
// grain histogram.  Encoded in parallel, one PNG per thread.
enum class QuickLooks { kNone, kBasic, kAll };
const char* QuickLooksName(QuickLooks q);
// `path_of(file name)` gives the path to write each PNG to.
void WriteQuickLooks(const InversionResult& r, const std::function<std::string(const char*)>& path_of,
                     QuickLooks which);

// All of the above into `dir` (which must exist), in this order, each write a
// stage of its own appended to r.timings_s and reported to `on_stage`:
// "write_quicklooks", "write_export" (the maps of `exports`, e.g. the TIFFs
// of --export tiff, invert/map_export.h; only when it has a format),
// "write_summary" (summary.json, with the times of the stages before it),
// "write_result" (result.h5; its attributes hold every stage but its own).
// Every file is staged and the set moved into place only when all were
// written (result.h5 last), and an earlier run's quick-looks and exported
// maps that this run does not write are removed: the folder holds one run,
// the earlier one untouched if this one fails.
// The folder's commit is one unit for its readers: the earlier run's
// manifest run.json is removed before the first rename and this run's,
// listing every file with its size and CRC-32, written after the last
// (common/io/run_manifest.h); summary.json and result.h5 record `run_id`.
// Before any write, the folder must have InversionOutputBytes free
// (InputError naming the folder, the bytes needed and available).
// The name of every file WriteInversionOutputs may write into (or, as an
// earlier run's, remove from) its folder.  Files of any other name (the
// user's own) are never touched.
std::vector<std::string> InversionOutputNames();

// An upper bound of the bytes the outputs take: the maps uncompressed (the
// HDF5 datasets are deflated, the TIFFs are not) and 8 MiB for the
// quick-looks, summary.json and the attributes.
std::uint64_t InversionOutputBytes(const InversionResult& r, const MapExportOptions& exports);

void WriteInversionOutputs(InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                           const std::string& command_line, const std::string& dir, QuickLooks quicklooks,
                           const StageObserver& on_stage = {}, const MapExportOptions& exports = {},
                           const std::string& run_id = "");

}  // namespace filmcolor
