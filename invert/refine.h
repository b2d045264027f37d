// Continuous refinement beyond the table's grid (`invert --refine`):
// the forward model itself, rebuilt from the optical constants and wavelength
// grid stored in the table, is evaluated between the neighbouring nodes of a
// pixel's answer, minimising ΔE00(pixel, Lab(D0, θm, α)) with
// D = D0 + L tan θm (paper eq. 1) and α the answer's (a global in paper mode).
//
// The box is the answer's neighbouring cells: θm in [θ_{j−1}, θ_{j+1}] and,
// where D0 is free, D0 in [D0_{i−1}, D0_{i+1}] (clamped to the axes and to
// valid θm nodes).
//   - θm alone (paper mode, grain mode at the grain's thickness):
//     golden-section search (Kiefer 1953) on θm until the bracket is narrower
//     than 1e-4°.
//   - θm and D0 jointly (free mode): cyclic coordinate descent in (D, θm) —
//     the colour depends mostly on D, so D and θm are far less coupled than
//     D0 and θm — alternating a golden-section search on D at fixed θm
//     (bracket 1e-3 nm; D0 = D − L tan θm kept in its box) and on θm at fixed
//     D (1e-4°; θm restricted so that D0 stays in its box).  Each step is
//     kept only when it lowers ΔE00; the descent stops after a cycle that
//     gains less than 1e-4 ΔE00, or after 4 cycles.
// The refined answer is kept only when its ΔE00 is not above the node's, so
// refinement is never worse than the table.
#pragma once

#include <vector>

#include "common/colour/cie_data.h"
#include "common/optics/facet_model.h"
#include "common/table/table.h"

namespace filmcolor {

// The forward model a table was made with (materials from /materials, the
// table's grid, facet length, ambient index).
FacetFilmModel ModelFromTable(const Table& table, const CieData& cie);

struct RefineBox {
  double d0_lo_nm = 0, d0_hi_nm = 0;        // equal: D0 fixed
  double theta_lo_deg = 0, theta_hi_deg = 0;
  double alpha = 0;
};
// The neighbouring cells of node (d0_index, theta_index, alpha_index); D0
// fixed at its node value unless `free_d0`.
RefineBox NeighbourBox(const Table& table, std::size_t d0_index, std::size_t theta_index, std::size_t alpha_index,
                       bool free_d0);

struct RefinedAnswer {
  double d0_nm = 0, theta_m_deg = 0, delta_e00 = 0;
  bool improved = false;  // false: the start was kept
  int evaluations = 0;    // forward-model evaluations
};

// ΔE00 between `lab` and the model's colour at (D0, θm, α); +∞ where D < 0.
double ModelDeltaE00(const FacetFilmModel& model, double d0_nm, double theta_m_deg, double alpha, const Vec3& lab,
                     std::vector<double>& scratch);

// Refines from (start_d0_nm, start_theta_deg) with ΔE00 `start_delta_e00`
// inside `box` (see the file comment).
RefinedAnswer RefineInBox(const FacetFilmModel& model, const RefineBox& box, double start_d0_nm,
                          double start_theta_deg, double start_delta_e00, const Vec3& lab);

}  // namespace filmcolor
