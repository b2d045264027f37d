// `invert --mode grain` (docs/model.md §4 "grain", the paper's future
// work): one film thickness per grain, one facet tilt per pixel, from a table
// made at facet length L = 0 (D = D0 per node).
//
//  0. α and the gain g are global.  At L = 0 the model colour is
//     w(θm)·XYZ(D) with w = cos^α θm, so α and |θm| are seen only together
//     (α θm² for small θm): α is given (--roughness, e.g. from a calibration)
//     or fitted as the α of least residual over every D0 — a fit of the
//     colour, not a measurement of the facets.  The gain is the upper edge of
//     the objective's flat valley (global_fit.h GainAtValleyEdge: the
//     brightest facets are assumed flat), unless given.
//  1. Per-pixel estimates: every pixel's nearest node over every D0 and θm
//     at that α (free mode's search), so each pixel has an estimate of D.
//  2. Grains: GroupGrains (invert/grain.h) on the estimated D map.
//  3. Per grain, its thickness: the table D0 minimising the summed ΔE00 of
//     its pixels, each pixel taking its best θm node at that D0 (the
//     D0 slice's kd-tree, re-ranked by ΔE00 as everywhere).  The D0 nodes
//     tried are those within [min − window, max + window] of the grain's
//     per-pixel estimates.
//  4. Each pixel of the grain gets θm of its best node at the grain's
//     thickness.  Pixels in no grain keep their per-pixel estimate.
// With refinement (`--refine`), per grain: a golden-section search for the
// thickness on [D0_{i−1}, D0_{i+1}] of the summed ΔE00 with every pixel's
// node θm and α held, then every pixel's θm refined at that thickness
// (invert/refine.h); kept only when the grain's summed ΔE00 does not rise.
// Ambiguity (invert/ambiguity.h) is searched in the grain's D0 slice: at
// L = 0, θm and −θm have the same colour, so a tilted pixel's sign is
// ambiguous by construction.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "common/optics/facet_model.h"
#include "common/table/table.h"
#include "invert/ambiguity.h"
#include "invert/grain.h"
#include "invert/node_search.h"

namespace filmcolor {

struct GrainFitOptions {
  GrainGroupingOptions grouping;
  double window_nm = 3.0;  // D0 nodes tried beyond the grain's range of estimates
  bool refine = false;
  bool ambiguity = true;
  Neighbourhood ambiguity_hood;
};

// One pixel's answer in a grain.
struct GrainPixelAnswer {
  std::uint32_t node = NodeMatch::kNone;  // table node (of the table as read)
  float theta_m_deg = 0, d0_nm = 0, roughness = 0, delta_e00 = 0;
  float gap_de00, alternative_theta_m_deg, alternative_thickness_nm, alternative_d0_nm;  // NaN: none
};

struct GrainFit {
  GrainMap map;
  std::vector<double> thickness_nm, mean_delta_e00;  // per grain
  std::vector<std::uint32_t> d0_index;               // per grain: its table D0 (before refinement)
  std::vector<GrainPixelAnswer> pixel;               // per pixel; node kNone outside grains
  std::size_t refined_grains = 0;
};

// pixel_query[i]: the query (distinct colour) of pixel i or DistinctColours::kNone;
// query_lab: CIELAB of each query under the fitted gain; estimate_nm: the
// per-pixel D estimate (NaN where masked); alpha_index: the global α (unset:
// α per pixel).  `model` is needed only with refine.
GrainFit FitGrains(const Table& table, int width, int height, const std::vector<std::uint32_t>& pixel_query,
                   const std::vector<Vec3>& query_lab, const std::vector<float>& estimate_nm,
                   std::optional<std::size_t> alpha_index,
                   const GrainFitOptions& options, const SearchOptions& search, const FacetFilmModel* model);

}  // namespace filmcolor
