// Colour charts (PNG quick-looks) of the simulated thin-film colours:
//
//   WriteMicrofacetChartPng  the paper's Fig. 4.1: a table's colours for one
//                            roughness α over (θm across, D0 down);
//   WritePrincipleChartPng   the paper's Fig. 2.5: the "principle model" (a
//                            parallel film, mirror interfaces) over (incidence
//                            angle θ0 across, thickness D down).
//
// Each grid node is one cell of the plot area; rows run downward with the
// ascending row axis, columns to the right with the ascending column axis.
// When a cell would be an integer number of pixels wide (tall) and the plot
// stays within 0.8–1.25 × the requested size, every cell has that integer
// size; otherwise the plot has exactly the requested size and each pixel shows
// its nearest node (so nodes may be smaller than a pixel).
//
// Colour (Lab → display): Lab → XYZ relative to the chart's white → XYZ / Y_white
// (white Y = 1) → linear sRGB with XyzToLinearSrgbMatrix() → clipped to [0, 1] →
// IEC 61966-2-1 8-bit code.  No chromatic adaptation is applied: the table's
// white is D65 computed from the CIE tables (e.g. x, y = 0.31272, 0.32903 at
// 380–780 nm, 5 nm) and sRGB's white is D65 (0.3127, 0.3290); the tiny
// difference between the two D65 whites is ignored for a quick-look.  Out-of-
// gamut colours are clipped per channel (hue may shift; these are quick-looks,
// not colorimetric output).
//
// Text uses OpenCV's Hershey fonts, which have no Greek or other non-ASCII
// glyphs: θm is written "theta_m", α "alpha"; non-ASCII characters in ids
// become '?'.
//
// Files are written through AtomicOutput (temporary name, then rename), so a
// failed write leaves no file under the final name.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/colour/colour.h"
#include "common/optics/facet_model.h"
#include "common/table/table.h"

namespace filmcolor {

struct ChartOptions {
  // Requested plot-area size in pixels (the colour cells only, without axes,
  // labels and margins); each must be in [64, 8192].  The actual size is
  // within 0.8–1.25 × these (see the header comment); ComputeChartGeometry
  // gives it.
  int plot_width_px = 720;
  int plot_height_px = 540;
  // First title line; empty → a default naming the figure ("Microfacet
  // thin-film model (paper Fig. 4.1)" / "Principle model ... (paper Fig. 2.5)").
  // The second title line (α, film and substrate ids) is always drawn.
  std::string title;
  // What names the output in error messages and AtomicOutput (the CLI
  // passes its flag: "--out" for lutgen chart, "--chart" for lutgen table).
  std::string option = "chart";
};

// Where a chart's plot area lies in the image, for a grid of n_rows × n_cols
// nodes.  All in pixels, x to the right, y downward, origin top-left.
struct ChartGeometry {
  int image_width = 0, image_height = 0;
  int plot_x = 0, plot_y = 0;  // top-left pixel of the plot area
  int plot_width = 0, plot_height = 0;
  std::size_t n_rows = 0, n_cols = 0;

  // Node shown by plot pixel column x (image coordinates, inside the plot).
  std::size_t ColumnAt(int x) const;
  std::size_t RowAt(int y) const;
  // Centre pixel of node column j / row i's cell (image coordinates).  For
  // n_cols ≤ plot_width this pixel shows node j (ColumnAt(CellCentreX(j)) == j).
  int CellCentreX(std::size_t j) const;
  int CellCentreY(std::size_t i) const;
};

// The layout both writers use for these axes (values in the axis units: nm and
// degrees) and options.  Throws InputError for empty or non-ascending axes or
// plot sizes outside [64, 8192].
ChartGeometry ComputeChartGeometry(const std::vector<double>& row_values,
                                   const std::vector<double>& col_values, const ChartOptions& opt = {});

// Writes the paper's Fig. 4.1 for roughness index `alpha_index` of `table`:
// D0 (nm) down, θm (deg) across, each node's table.lab converted as described
// above relative to table.white_xyz.  Invalid nodes (valid == 0, or a
// non-finite Lab) are drawn mid-grey with a dark diagonal hatch, explained in a
// legend line.  The second title line gives α and the film/substrate ids from
// table.text_attrs ("film", "substrate"), else table.film.id / substrate.id.
// Throws InputError (one line, naming opt.option and `path`) if alpha_index ≥
// nα, the table is empty or inconsistent, the folder is not writable, or PNG
// encoding or writing fails; then no file is left at `path`.
void WriteMicrofacetChartPng(const Table& table, std::size_t alpha_index, const std::string& path,
                             const ChartOptions& opt = {});

// Writes the paper's Fig. 2.5: model.PrincipleReflectance(D, θ0) for every
// thickness D (nm, rows, ascending, finite, ≥ 0) and incidence angle θ0 (deg,
// columns, ascending, in (−90, 90)), converted XYZ (ReflectanceToXyzScaled with
// w = 1) → Lab relative to model.white_xyz() → sRGB as described above.
// Computed with OpenMP over rows.  Throws InputError for empty or invalid axes
// and for the write errors of WriteMicrofacetChartPng.
void WritePrincipleChartPng(const FacetFilmModel& model, const std::vector<double>& thickness_nm,
                            const std::vector<double>& incidence_deg, const std::string& path,
                            const ChartOptions& opt = {});

// 8-bit sRGB code values (R, G, B) of CIELAB `lab` relative to `white_xyz`
// (0–100 XYZ, Y > 0): the conversion described above.  The white itself gives
// (255, 255, 255), Lab (0, 0, 0) gives (0, 0, 0).  Worked value: Lab
// (41.5278752, 52.6385830, 26.9231792) with white D65 (0.3127, 0.3290), Y = 100
// → XYZ (20.654008, 12.197225, 5.136952) → (180, 49, 57).
std::array<std::uint8_t, 3> LabToSrgb8(const Vec3& lab, const Vec3& white_xyz);
// The same from XYZ: XYZ / white_Y → linear sRGB → clip → 8-bit code.
std::array<std::uint8_t, 3> XyzToSrgb8(const Vec3& xyz, double white_Y);

// "Nice" axis ticks: multiples of a step 1, 2 or 5 × 10^k, the smallest such
// step giving at most `max_ticks` ticks (≥ 2) inside [lo, hi] (inclusive, to
// 1e-9 of the step).  lo == hi gives {lo}.  Worked value: (−12, 12, 7) →
// −10, −5, 0, 5, 10.
std::vector<double> NiceTicks(double lo, double hi, int max_ticks);
// A tick label with as many decimals as `step` needs ("-0" printed as "0"):
// (2.5, 0.5) → "2.5", (120, 20) → "120".
std::string FormatTick(double value, double step);

}  // namespace filmcolor
