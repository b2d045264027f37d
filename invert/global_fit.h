// The paper's global fits (docs/model.md §4, "paper" mode; paper §0 steps 5–6):
//
//  1. D0 by the θm = 0 sweep: for every D0 of the table, the mean ΔE00
//     between the valid pixels and the θm = 0 colour (the same for every α);
//     the whole curve is reported, with the D0 interval where it is below 15.
//  2. α and the exposure gain g by minimising the mean per-pixel ΔE00 of the
//     per-pixel θm fit in the (D0, α) slice: every α of the table's axis is
//     tried, and for each the gain by a bracketing scan plus golden-section
//     search in log g (documented in FitGain).
//
// Fits run on a seeded sample of the valid pixels (weights = pixel counts of
// their distinct colours), so they cost the same for any image size; the
// per-pixel solve afterwards uses every pixel.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "common/table/table.h"
#include "invert/camera.h"
#include "invert/node_search.h"

namespace filmcolor {

// Distinct colours with pixel-count weights (a sample of the valid pixels).
struct FitSample {
  std::vector<Vec3> xyz_image;
  std::vector<double> weight;  // sums to the number of sampled pixels
  // Where the sampled pixels lie, when known: per (colour, tile) the number
  // of sampled pixels of that colour in that square tile of the image
  // (tiles numbered 0 .. tile_count − 1; in a batch, frame after frame).
  // The joint fit's standard errors are clustered by tile (joint_fit.h,
  // step 3): neighbouring pixels share a grain's colour and, on real
  // cameras, demosaiced noise, so they are not independent.
  struct TileCount {
    std::uint32_t colour = 0, tile = 0;
    double count = 0;
  };
  std::vector<TileCount> tiles;
  std::uint32_t tile_count = 0;
  // The camera codes of each colour and their full scale (0: not known):
  // the joint fit's noise-bias estimate adds noise to them.
  std::vector<std::array<std::uint16_t, 3>> codes;
  int max_code = 0;
  // With a flat field or dark frame: each colour's correction (its codes
  // are raw, its xyz_image corrected); empty: none.
  std::vector<LinearCorrection> corrections;
};

// The side of the fit sample's tiles for a width × height frame: about 64
// tiles a frame (enough clusters for a variance), between 8 and 64 px.
int FitTileSidePx(int width, int height);

// Draws up to `max_pixels` valid pixels uniformly (std::mt19937_64 `seed`)
// and merges them by distinct colour; all of them when fewer.  Colours
// marked in `excluded` (one flag per distinct colour; empty: none) are left
// out, as if masked.  With the frame's width (> 0) the sample also records
// the tile of every drawn pixel (FitSample::tiles); the colours drawn and
// their weights are the same either way.
FitSample MakeFitSample(const DistinctColours& colours, std::size_t max_pixels, std::uint64_t seed,
                        const std::vector<char>& excluded = {}, int width = 0);

// Per distinct colour: a channel at code 0.  The camera clipped it, so the
// pixel's colour is not the scene's (a film colour outside the camera's
// gamut — saturated interference colours of strongly tilted, dark facets —
// or below its black level), and its residual to any model colour is
// biased, not noise.  Measured on a scene with facets uniform within the
// escape cutoff at α = 8 (bench/results/error_vs_runtime.txt, row
// uniform-g1.2-sat): 11 % of the pixels, mean ΔE00 2.1 at the true globals
// against 0.38 for the rest, enough to pull the joint fit's D0 by 0.6 nm.
std::vector<char> ChannelClippedAtZero(const DistinctColours& colours);

// Valid nodes of a table slice: D0 index fixed (or all when unset), α index
// fixed (or all), θm all.  lab is [n][3] as the table stores it.
struct SliceNodes {
  std::vector<float> lab;
  std::vector<std::uint32_t> nodes;
};
SliceNodes CollectValidNodes(const Table& table, std::optional<std::size_t> d0_index,
                             std::optional<std::size_t> alpha_index);

// Weighted mean over the sample of ΔE00 to the nearest node at gain g, by
// the knn method on `search`'s index (NodeSearch::NearestKnn; exhaustive
// stays exhaustive).  The global fits score every hypothesis this way, also
// when the per-pixel answers are certified (FitSearchOptions): the fits
// evaluate many wrong hypotheses, where the residuals are large and the
// certified search costs most, and the objective is a mean over thousands
// of colours, which the knn approximation moves by about 10⁻³ ΔE00 (the
// exact answer lowers a pixel's ΔE00 by 0.003 on average where it differs,
// docs/performance.md).
double MeanBestDeltaE00(const FitSample& sample, double gain, const NodeSearch& search, const Vec3& white);

// The options the global fits build their indices with: `search` with the
// certified method off (the knn method at search.knn; exhaustive kept).
SearchOptions FitSearchOptions(const SearchOptions& search);

struct GainFit {
  double gain = 1.0;
  double objective = 0;  // the minimised mean ΔE00
  int evaluations = 0;
  bool at_bound = false;  // the minimum sits at the search range's end
};
// Minimises objective(g) over g in [lo, hi] (0 < lo < hi): `probes`
// log-spaced probes, then golden-section search in log g on the bracket
// around the best probe until the bracket is narrower than 1e-3 in log g
// (0.1 % in g).
GainFit FitGain(const std::function<double(double)>& objective, double lo, double hi, int probes = 17);

inline constexpr double kGainSearchLo = 0.01, kGainSearchHi = 100.0;

// Grain mode's gain (invert/grain_fit.h): at L = 0 the model colour is
// w(θm)·XYZ(D) with w = cos^α θm ≤ 1, so every gain below the true one fits
// as well (the pixels' θm grow to darken the model); only gains above it
// fail, where the brightest pixels would need w > 1.  The objective is flat
// below the true gain and rises above it.  Assuming the brightest facets are
// flat (w = 1), the gain is the upper edge of the flat valley: the largest g
// in [`valley.gain`, hi] with objective(g) ≤ valley.objective + margin,
// found by stepping up by 2 % until the objective exceeds the level and then
// bisecting (in log g, to 1e-4).  `valley` is FitGain's minimum.
GainFit GainAtValleyEdge(const std::function<double(double)>& objective, const GainFit& valley, double hi,
                         double margin);
inline constexpr double kGrainGainMargin = 0.05;  // ΔE00

struct D0Sweep {
  std::vector<double> d0_nm, mean_delta_e00, gain;  // one entry per table D0
  std::size_t best = 0;
  bool best_at_edge = false;  // the minimum is the first or last D0 of the table
  // The contiguous D0 interval around the minimum where the mean is below
  // `threshold` (NaN when the minimum itself is not below it).
  double threshold = 15.0, below_lo_nm = 0, below_hi_nm = 0;
};
// The θm = 0 sweep.  `theta0_index` is the table's θm = 0 (or closest) column.
// gain: fixed, or (unset) fitted per D0 with FitGain.
D0Sweep SweepD0(const Table& table, std::size_t theta0_index, const FitSample& sample, std::optional<double> gain,
                double threshold = 15.0);

struct RoughnessGainFit {
  std::size_t best_alpha = 0;
  double gain = 1.0, objective = 0;
  bool alpha_at_edge = false, gain_at_bound = false;
  std::vector<double> roughness, objective_per_alpha, gain_per_alpha;
};
// Step 2 in the slice at D0 index `d0_index` (unset: every D0, as grain mode
// fits α and g over the whole table).  alpha_index / gain fix either.
// α is searched coarse to fine: every k-th α of the axis (k = ceil(nα / 10)),
// then every α within k of the best coarse one, so about 10 + 2k slices are
// fitted instead of nα.  `gain_hint` (e.g. the D0 sweep's gain) narrows the
// gain search to [hint/8, hint·8]; without it the search spans
// [kGainSearchLo, kGainSearchHi].
RoughnessGainFit FitRoughnessAndGain(const Table& table, std::optional<std::size_t> d0_index, const FitSample& sample,
                                     std::optional<std::size_t> alpha_index, std::optional<double> gain,
                                     const SearchOptions& search, std::optional<double> gain_hint = std::nullopt);

// Refinement of D0 after steps 1–2 (not in the paper; `--d0-refine`): the
// θm = 0 sweep is biased when the facet spread is wide — its minimum need not
// be the D0 whose per-pixel fit is best (on the synthetic ND scene it lands
// 0.5 nm high, which costs 0.28° θm RMS).  With α fixed at step 2's value,
// every table D0 within ±window_nm of `start` gets the step-2 objective
// (mean per-pixel ΔE00, the gain refitted around `gain_hint` or fixed), and
// the best is returned.
struct D0Refinement {
  std::size_t best = 0;
  bool best_at_edge = false;  // at the first or last D0 of the table
  std::vector<double> d0_nm, objective;
};
D0Refinement RefineD0(const Table& table, std::size_t start, std::size_t alpha_index, const FitSample& sample,
                      std::optional<double> gain, double gain_hint, const SearchOptions& search, double window_nm);

}  // namespace filmcolor
