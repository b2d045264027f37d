// The result files of `invert` (ARCHITECTURE.md, "The result file"; issue 3,
// "Outputs"), all under DIR and each written to a temporary name first:
//   DIR/result.h5     image-shaped maps theta_m_deg, thickness_nm, d0_nm,
//                     roughness, delta_e00 (float32, NaN masked), node_index
//                     (int64, -1 masked), mask (uint8, MaskCode), pixel_xy
//                     [h, w, 2] (CIE 1931 x, y of each pixel), with a height
//                     map tilt_deg and height_nm (the region's); d0_sweep
//                     [n, 3] (D0 nm, mean ΔE00, gain); attributes: fitted
//                     globals, run times, options, the table's provenance
//                     (prefixed "table_").
//   DIR/summary.json  the numbers of the run.
//   DIR/*.png         quick-looks: theta_m, thickness, delta_e00, mask maps,
//                     theta_m histogram (paper Fig. 4.2), D0 sweep.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "invert/invert_files.h"
#include "invert/inversion.h"

namespace filmcolor {

// The joint global fit as summary.json's "global_fit" block.
nlohmann::json JointFitJson(const JointFit& fit, const JointFitOptions& options);
// summary.json's content.
nlohmann::json SummaryJson(const InversionResult& r, const InversionOptions& o, const InversionFiles& files);

void WriteResultHdf5(const InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                     const std::string& command_line, const std::string& path);
void WriteQuickLooks(const InversionResult& r, const std::string& dir);

// All of the above into `dir` (which must exist).
void WriteInversionOutputs(const InversionResult& r, const InversionOptions& o, const InversionFiles& files,
                           const std::string& command_line, const std::string& dir);

}  // namespace filmcolor
