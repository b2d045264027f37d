// Grain-model inversion: grouping pixels into grains of one film thickness,
// and the histogram of grain thicknesses.
//
// The grain model (README, `lutgen scene --model grain`) says the oxide is
// made of grains, each with one thickness D; the facet tilt θm may vary from
// pixel to pixel inside a grain.  After the per-pixel inversion has estimated
// D at every pixel, GroupGrains recovers the grains as regions of nearly equal
// estimated thickness.
//
// The grouping rule, exactly:
//   - A pixel takes part when its thickness estimate is finite.  NaN (and ±∞)
//     means "no estimate" (masked, shadowed, failed fit): such a pixel is in
//     no grain and also separates grains, since nothing connects through it.
//   - Two taking-part pixels are joined when they are neighbours and their
//     estimates differ by at most the tolerance: |D_i − D_j| ≤ tolerance_nm
//     (inclusive; computed in double from the stored float values).
//     Neighbours are the 4 edge neighbours (left, right, up, down) by default,
//     or also the 4 diagonal ones with eight_connected = true.
//   - A grain is a connected component of the pixels under this "joined"
//     relation (single linkage).  Consequence: the rule is local, not global.
//     A grain may span a range of thickness far larger than tolerance_nm when
//     the thickness changes gradually across it: a ramp rising 0.5 nm per
//     pixel is one grain at tolerance_nm = 1 however long it is.  Conversely
//     two grains of equal thickness that touch only across a masked (NaN) line
//     stay separate.  Use the per-grain spread (e.g. max − min of D over the
//     grain) to spot such drifting grains.
//   - Components of fewer than min_pixels pixels are not grains: their pixels
//     get grain id −1, like the masked ones.  They do not split or join the
//     grains around them (an isolated outlier pixel is simply dropped).
//   - Grain ids run 0, 1, … (dense, no gaps) in raster order ([y][x], rows top
//     to bottom, left to right within a row) of each grain's first pixel.  The
//     result depends only on the input, not on the thread count (the grouping
//     runs serially).
//
// Choosing tolerance_nm: larger than the pixel-to-pixel noise of the
// thickness estimate inside one grain (else grains shatter), smaller than the
// thickness step between neighbouring grains (else they merge).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace filmcolor {

struct GrainGroupingOptions {
  // Neighbours join when their thickness estimates differ by at most this.
  // 0.5 nm: about one D0 step of a typical grain table (estimates are table
  // nodes), well below the grain-to-grain spread of a few nm.
  double tolerance_nm = 0.5;
  int min_pixels = 4;            // components with fewer pixels are not grains (their pixels get id -1)
  bool eight_connected = false;  // 4-connectivity by default
};

struct GrainMap {
  int width = 0, height = 0;
  std::vector<std::int32_t> grain_id;    // [y][x], -1 = not in a grain (masked, or a component below min_pixels)
  std::vector<std::size_t> pixel_count;  // per grain id
  std::size_t grains() const { return pixel_count.size(); }
};

// Groups the pixels of a width × height thickness map ([y][x], nm) into
// grains by the rule above, with union–find (path compression, union by
// size).  Throws InputError unless width, height ≥ 1, thickness_nm has
// width·height values (at most 2^31 − 1, the range of the ids), tolerance_nm
// is finite and ≥ 0 and min_pixels ≥ 1.
GrainMap GroupGrains(int width, int height, const std::vector<float>& thickness_nm,
                     const GrainGroupingOptions& options);

// Histogram of grain thicknesses, counting grains (not pixels).  Bin k is
// [first_edge_nm + k·bin_nm, first_edge_nm + (k+1)·bin_nm) with
// first_edge_nm = floor(min / bin_nm)·bin_nm, k = 0 … up to the bin holding
// the largest thickness; a value is placed consistently with the stored edges.
struct GrainHistogram {
  double bin_nm = 1, first_edge_nm = 0;
  std::vector<std::size_t> count;
};
// NaN thicknesses are skipped; no finite value (or an empty list) → no bins
// (first_edge_nm = 0).  Throws InputError unless bin_nm is finite and > 0, on
// an infinite thickness, and when more than 10^7 bins would be needed.
GrainHistogram MakeGrainHistogram(const std::vector<double>& grain_thickness_nm, double bin_nm);

}  // namespace filmcolor
