// The whole inversion of one microscope image (docs/model.md §3–§5):
// image → masks → distinct colours → global fits (paper mode) → per-pixel
// nearest table node → maps, plus the height-map analysis when a height map
// is given.  Nothing height-related is computed without one, and fixed
// globals read only their table slices.
#pragma once

#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "common/core/raster.h"
#include "common/colour/camera_profile.h"
#include "common/colour/cie_data.h"
#include "common/io/truth_io.h"
#include "common/table/table.h"
#include "common/table/table_source.h"
#include "invert/ambiguity.h"
#include "invert/field_check.h"
#include "invert/field_fit.h"
#include "invert/facet_length_fit.h"
#include "invert/film_index_fit.h"
#include "invert/flat_field.h"
#include "invert/global_fit.h"
#include "invert/grain_fit.h"
#include "invert/height_analysis.h"
#include "invert/joint_fit.h"
#include "invert/model_check.h"
#include "invert/node_search.h"
#include "invert/noise_model.h"
#include "invert/quantities.h"
#include "invert/specimen_tilt.h"
#include "invert/tilt_scale.h"
#include "invert/truth_compare.h"

namespace filmcolor {

enum class InversionMode { kPaper, kFree, kGrain };

struct InversionOptions {
  InversionMode mode = InversionMode::kPaper;
  // The camera model (docs/model.md §3): codes → XYZ_image for the masks,
  // the colours and the truth's noise floor; the sRGB default unless a
  // profile is given (invert --camera, common/colour/camera_profile.h).
  CameraProfile camera = SrgbCameraProfile();
  // A flat field and/or dark frame of the whole frame (invert/flat_field.h),
  // prepared once (a batch shares one for every frame): each pixel is read
  // through it in linear camera space; unset: none.  The noise estimate,
  // the saturation and near-clip tests look at the raw codes.
  std::shared_ptr<const FlatField> flat_field;
  std::optional<Roi> roi;     // crop before any work
  bool roi_flat = false;      // the largest flat square (needs a height map)
  double pixel_size_nm = 200.0;
  std::optional<double> gain, d0_nm, roughness;  // fixed globals (unset = fitted)
  // The camera noise SD per channel in DN (R, G, B), given instead of the
  // frame's own estimate (noise_model.h; unset = estimated).  A frame whose
  // neighbours share colour across grain boundaries (defocus, demosaicing,
  // JPEG) inflates the estimate: measured 3–9 DN for 1 DN under a 1 px
  // defocus or a Bayer demosaic (docs/validation.md).
  std::optional<std::array<double, 3>> noise_sd_dn;
  // Image L* (gain 1) below this is shadow.  10: a pit lit at 2 % of the
  // terrace radiance (lutgen scene --shadows) has L* ≈ 7, which 5 missed.
  double shadow_l = 10.0;
  // Pixels with a channel at or above this code are masked saturated; 0
  // (the default): exactly full scale; unset (`auto`): full scale less 3 ×
  // the frame's noise SD (noise_model.h), rounded up, at most 5 % of full
  // scale — a channel within 3 σ of full scale has its noise clipped, so its
  // colour is biased.  Not the default: it also masks pixels that are only
  // bright, which moves grain mode's gain (set by the brightest pixels) and
  // every mask that the scene truth counts at full scale.
  std::optional<int> saturation_level = 0;
  std::optional<double> max_de; // pixels whose best ΔE00 exceeds this are masked
  // Paper mode with a noise estimate: the outlier mask and the model check
  // against each pixel's predicted in-model residual (model_check.h).
  ModelCheckOptions model_check;
  // Paper mode, joint fit: is D0 the same over the frame, and the light
  // (field_check.h)?
  FieldCheckOptions field_check;
  // ... and the D0 and gain fields fitted where it calls for them (auto) or
  // as given (field_fit.h); the per-pixel solve then runs at each pixel's
  // own D0 and gain.
  FieldFitOptions field_fit;
  SearchOptions search;
  bool colour_cache = true;     // invert each distinct colour once
  double flat_max_tilt_deg = 3.0;
  double tilt_bin_deg = 0.5;
  // Pixels drawn for the global fits (merged by distinct colour); 0 = the
  // rule FitSamplePixels (the sample grows with the frame).
  std::size_t fit_sample_pixels = 0;
  std::uint64_t seed = 1;
  // Paper mode: how D0, α and g are fitted.  joint (default): all together
  // by the per-pixel objective (invert/joint_fit.h), continuous, with
  // profiles and intervals; sweep: the paper's θm = 0 sweep for D0, then α
  // and g on the table's nodes (global_fit.h).  The sweep's curve is
  // reported either way (in joint mode on the coarse fit sample).
  enum class D0Method { kJoint, kSweep } d0_method = D0Method::kJoint;
  JointFitOptions joint;  // the fixed globals and film-index fields are filled in by the run
  // Paper mode, --d0-method sweep: refine D0 after the sweep by the per-pixel-fit objective
  // within ±d0_refine_window_nm (global_fit.h RefineD0); off = the paper.
  bool d0_refine = false;
  // Refine each pixel's answer continuously with the forward model between
  // the neighbouring nodes (invert/refine.h): θm in paper mode, D0 and θm in
  // free mode, θm at the grain's thickness in grain mode; never worse.
  bool refine = false;
  double d0_refine_window_nm = 2.0;
  // Interference-order check: for each pixel, is a node of another order
  // (thickness differing by at least half the order period λ/2n, λ = 550 nm)
  // within order_de ΔE00 of the answer?  The same search as the ambiguity's
  // with an unbounded θm window (invert/ambiguity.h: exact over small
  // slices, ambiguity_candidates kd-tree candidates over large ones).
  // auto = only when the searched nodes span more than two periods (thick
  // films; the ND-sheet tables span about one).
  enum class OrderCheck { kAuto, kOn, kOff } order_check = OrderCheck::kAuto;
  double order_de = 1.0;
  // Ambiguity (invert/ambiguity.h): the best answer outside the answer's
  // neighbourhood (|ΔD| < half an order period and |Δθm| ≤
  // max(ambiguity_theta_deg, the table's θm step)); pixels whose gap is at
  // most ambiguity_de get mask code kMaskAmbiguous (their answer is kept).
  bool ambiguity = true;
  double ambiguity_de = 1.0;
  double ambiguity_theta_deg = 1.0;
  std::size_t ambiguity_candidates = 64;  // kd-tree candidates on slices above 4096 nodes
  // The exact scans (slices up to 4096 nodes) prove each alternative, of
  // the ambiguity and of the order check, when its gap is at most
  // max(alternative_proof_de, the check's margin); a larger gap is the best
  // found, an upper bound of the true gap, which exceeds the proof
  // (ambiguity.h).  Infinity: every gap proved.
  double alternative_proof_de = 2.0;
  // Paper mode: fit the film index (invert/film_index_fit.h) after the
  // global fit; the per-pixel solve then runs on the regenerated column.
  bool fit_film_index = false;
  FilmIndexFitOptions film_index;
  // Paper mode, joint fit: profile the facet length L (invert/facet_length_fit.h);
  // the per-pixel solve uses the fitted L where it is identifiable.
  bool fit_facet_length = false;
  FacetLengthFitOptions facet_length;
  // Paper mode, joint fit: the facet length L the run uses instead of the
  // table's (the table regenerated on its own axes at this L); what
  // tilt_scale_from_height sets.
  std::optional<double> facet_length_nm;
  // Paper mode, joint fit, with a height map (`--tilt-scale-from-height`):
  // run once at the table's L, then again at L × the ratio of the colour's
  // |θm| RMS to the map's tilt RMS (tilt_scale.h), which assumes that the
  // colour and the map measure the same facets.  Refused where the map's
  // tilt resolution exceeds a third of its RMS tilt, or the ratio is not
  // within [kTiltScaleMinRatio, kTiltScaleMaxRatio].
  bool tilt_scale_from_height = false;
  // Paper mode, joint fit: fit the white balance, the gains w_R and w_B of
  // `camera` with w_G = 1 (invert/joint_fit.h; its range and grid in
  // `joint`); `camera` must have gains 1.  The colours are then recomputed
  // at the fitted gains for the per-pixel solve and the truth's noise floor
  // (the masks stay those of the gains-1 camera).
  bool fit_white_balance = false;
  // The white-balance fit on a table coarser than 0.1° in θm (refused by
  // default: the gains come out biased with narrow intervals; for studies).
  bool white_balance_any_theta_step = false;
  // Grain mode (invert/grain_fit.h): grouping rule and D0 window.
  GrainGroupingOptions grain_grouping;
  double grain_window_nm = 3.0;
  // Paper mode, --d0-method joint: D0 (nm), α and g given as continuous
  // values — not nodes of the table's axes, unlike d0_nm and roughness —
  // e.g. the globals of one joint fit over many frames (invert --images
  // --shared-globals, invert/batch.h).  The run treats them as fixed: the
  // whole table is read, the D0 sweep is skipped, the joint fit only
  // evaluates this image's objective there (no profiles) and the per-pixel
  // solve runs on their θm column.  D0 and α must lie within the table's
  // axes; not with d0_nm, roughness, gain or fit_film_index.
  struct GivenGlobals {
    double d0_nm = 0, roughness = 0, gain = 1;
  };
  std::optional<GivenGlobals> given_globals;
};

// The height-map analysis (docs/model.md §5): per pixel of the region its
// tilt (deg, NaN where undefined) and height (nm), the tilt histogram and its
// two-Gaussian fit, and the flat square (with roi_flat).
struct HeightAnalysisResult {
  std::vector<float> tilt_deg, height_nm;
  TiltHistogram tilt_histogram;
  TwoGaussianFit tilt_fit;
  std::optional<FlatRegion> flat_region;
};

// The interference-order check: per pixel 1 = another order within
// order_de, and the ΔE00 gap to the best answer of another order (NaN: none
// found).
struct OrderCheckResult {
  double period_nm = 0, gap_nm = 0;  // the order period λ/2n and the thickness gap searched beyond (half of it)
  std::size_t ambiguous_pixels = 0;
  std::vector<std::uint8_t> ambiguous;
  std::vector<float> gap_de00;
};

// The ambiguity: per pixel the gap ΔE00(alternative) − ΔE00(answer) and the
// alternative's θm, D and D0 (NaN: no alternative found / masked).
struct AmbiguityResult {
  bool exact = false;  // every alternative from an exact search (not kd-tree candidates)
  Neighbourhood hood;
  double proof_gap_de00 = 0;          // gaps up to this are exact (InversionOptions::alternative_proof_de)
  std::size_t beyond_proof_pixels = 0;  // pixels whose gap is beyond it (an upper bound)
  std::size_t ambiguous_pixels = 0;
  std::vector<float> gap_de00, alternative_theta_m_deg, alternative_thickness_nm, alternative_d0_nm;
};

// --fit white-balance: the same sample fitted without it (the fit assumes
// the profile's matrix; a wrong matrix is partly taken up by the gains).
struct WhiteBalanceCheck {
  double d0_with_nm = 0, d0_without_nm = 0, combined_half_width_nm = 0;
  double largest_gain_change = 0;  // max |w − 1| of w_R, w_B
  bool moves_globals = false;      // |ΔD0| beyond the combined half-widths, or a gain 10 % from 1
};

// The flat field and dark frame a run read its pixels through.
struct FlatFieldApplied {
  std::shared_ptr<const FlatField> field;
  std::size_t distinct_corrections = 0;  // over the region, after quantisation
  double log_flat_step = 0, dark_step = 0;
};

struct InversionResult {
  int width = 0, height = 0;  // of the inverted region
  std::optional<FlatFieldApplied> flat_field;  // with InversionOptions::flat_field
  Roi region;                  // in the input image's pixels
  // Image-shaped maps [y][x]; NaN / -1 where masked.
  std::vector<float> theta_m_deg, thickness_nm, d0_nm, roughness, delta_e00;
  // Per pixel, the SD of θm and of D that the frame's noise gives the
  // answer (pixel_uncertainty.h; paper mode with a noise estimate, else
  // empty): the globals held at their fitted values.
  std::vector<float> theta_m_sd_deg, thickness_sd_nm;
  // Per pixel, its predicted in-model residual RMS ΔE00 (model_check.h;
  // where theta_m_sd_deg is, and also at outliers).
  std::vector<float> predicted_residual_de00;
  ModelCheck model_check;  // ran = false outside paper mode or without a noise estimate
  FieldCheck field_check;  // ran = false outside paper mode's joint fit (reason says why)
  FieldFit field_fit;      // fitted = false: the constant globals stand (reason says why)
  std::vector<float> gain_map;  // with a fitted field: each pixel's exposure gain [y][x] (NaN where masked)
  std::vector<std::int64_t> node_index;
  std::vector<std::uint8_t> mask;
  std::size_t valid_pixels = 0;
  std::map<std::string, std::size_t> masked_by_reason;
  double d0_fit_nm = 0, roughness_fit = 0, gain_fit = 1;
  bool d0_at_table_edge = false, roughness_at_table_edge = false, gain_at_search_bound = false;
  std::optional<D0Sweep> d0_sweep;
  std::optional<RoughnessGainFit> roughness_gain;
  std::optional<D0Refinement> d0_refinement;
  std::optional<JointFit> joint_fit;  // paper mode, --d0-method joint
  std::size_t refined_colours = 0, refine_queries = 0;  // improved / tried (with options.refine)
  double mean_delta_e00 = 0, median_delta_e00 = 0;
  std::size_t distinct_colours = 0, search_points = 0, table_nodes_read = 0;
  // The frame's camera noise (noise_model.h) over the valid pixels, and the
  // predicted RMS ΔE00 of that noise at the fitted gain: the count-weighted
  // median and 10th / 90th percentiles over the distinct colours.
  FrameNoise noise;
  int saturation_code = 0;  // the code at and above which a channel was masked saturated
  double noise_de00_median = std::numeric_limits<double>::quiet_NaN();
  double noise_de00_p10 = std::numeric_limits<double>::quiet_NaN();
  double noise_de00_p90 = std::numeric_limits<double>::quiet_NaN();
  // Valid pixels whose node is proved the exact CIEDE2000 minimum of the
  // searched slice (NodeMatch::exact: the certified search within its limit,
  // or exhaustive; none with the knn method).  Grain mode: of the per-pixel
  // search before each grain's D0 is chosen.
  std::size_t proved_exact_pixels = 0;
  // CIE 1931 chromaticity (x, y) of every inverted pixel, [y][x][2] (NaN
  // where masked before the search), for the report's chromaticity analysis.
  std::vector<float> pixel_xy;
  std::optional<HeightAnalysisResult> height_analysis;  // only with a height map
  std::vector<std::pair<std::string, double>> timings_s;  // stage, seconds (in order)
  std::map<std::string, std::string> table_text_attrs;
  std::map<std::string, double> table_number_attrs;
  double facet_length_nm = 0;  // the L the table assumes (paper eq. 1)
  // The L the solve used: the table's, the fitted one (fit_facet_length) or
  // the one given (InversionOptions::facet_length_nm).
  double used_facet_length_nm = 0;
  // With fit_facet_length: the profile in L and the L the solve used.
  std::optional<FacetLengthFit> facet_length_fit;
  // With tilt_scale_from_height: the first run's check, whose ratio set the L used.
  std::optional<TiltScaleCheck> tilt_scale_first_pass;
  // Paper mode with a height map: the colour's |θm| RMS against the map's
  // tilt RMS over the same pixels (tilt_scale.h; information only).
  std::optional<TiltScaleCheck> tilt_scale;
  // The same map's plane as a turned specimen's bounds on θm and D0
  // (specimen_tilt.h; with tilt_scale).
  std::optional<SpecimenTiltCheck> specimen_tilt;
  std::optional<WhiteBalanceCheck> white_balance_check;  // with fit_white_balance
  std::string mode_name;
  std::optional<TruthComparison> truth;  // with options.truth_path
  std::optional<OrderCheckResult> order_check;  // when it ran
  std::optional<AmbiguityResult> ambiguity;     // when it ran
  // The camera the colours were finally read through: options.camera, or
  // with fit_white_balance the same with the fitted gains.
  CameraProfile camera = SrgbCameraProfile();
  // With fit_film_index: the fit (node_index then refers to the regenerated
  // θm column, not to the table file).
  std::optional<FilmIndexFit> film_index;
  // Grain mode: the grains, their thicknesses and per-grain mean ΔE00.
  std::optional<GrainFit> grains;
  std::size_t pixels_in_grains = 0;
};

// Search indices over slices of one table source, shared by the runs on it
// (invert --images: every frame of a batch searches the same table, and in
// free mode each would otherwise build the same kd-tree over the whole
// table).  An index is built by the first run that asks for it; runs on
// other threads that ask meanwhile wait for it.  Thread-safe.  Only slices
// of the source's table are shared: the joint fit's θm column is
// regenerated at each run's own globals.
class SearchIndexCache {
 public:
  struct Entry {
    SliceNodes slice;
    std::unique_ptr<NodeSearch> search;
  };
  // The read selection (first index and count per axis, as read from the
  // source), the slice within it (unset: every value of the axis) and the
  // search method.
  struct Key {
    std::size_t d0_first = 0, d0_count = 0, alpha_first = 0, alpha_count = 0;
    std::optional<std::size_t> d0_index, alpha_index;
    SearchOptions search;  // the index is built with these
    bool operator<(const Key& other) const;
  };
  // The index of `key`, made by `make` (which returns the slice; the index
  // is built over it) when absent.  An exception from `make` leaves the
  // entry absent (the next caller tries again).
  std::shared_ptr<const Entry> Get(const Key& key, const std::function<SliceNodes()>& make);
  std::size_t size() const;  // indices built

 private:
  struct Slot;
  mutable std::mutex mutex_;
  std::map<Key, std::shared_ptr<Slot>> slots_;
};

// What one inversion works on: data, not files (invert/invert_files.h reads
// them).  The table is a source because a run reads only the slices it needs
// (a fixed D0 or α: one slice).
struct InversionInputs {
  const RgbImage& image;                // the whole image (options.roi crops it)
  const TableSource& table;
  const CieData& cie;                   // for the stages that evaluate the forward model
  const HeightMap* heights = nullptr;   // optional: the image's or the ROI's size
  const SceneTruth* truth = nullptr;    // optional: lutgen scene's truth, compared (validation)
  // Optional: indices shared with the other runs on `table` (invert/batch.h).
  SearchIndexCache* search_indices = nullptr;
};

// Called after each stage with its wall time (also in InversionResult::timings_s).
using StageObserver = std::function<void(const std::string& stage, double seconds)>;

// Runs every stage; throws InputError for bad input (one line naming what
// was wrong and what was expected).  Opens no file and prints nothing.
// The fit sample's size for a frame of `valid_pixels`: `requested` when
// given (> 0), else max(kFitSampleMinPixels, kFitSampleFraction of the valid
// pixels), at most kFitSampleMaxPixels — so that a larger frame narrows its
// intervals (as √ of the sample) at a bounded cost.  Measured on a 1600 ×
// 1200 frame (bench/results/fit_sample_intervals.md): 4096 → 16384 pixels
// halves the half-widths and adds 16 % to the whole process, 65536 pixels
// 68 %; the rule gives it 9600.  Frames up to 905 × 905 keep 4096.
inline constexpr std::size_t kFitSampleMinPixels = 4096, kFitSampleMaxPixels = 65536;
inline constexpr double kFitSampleFraction = 0.005;
std::size_t FitSamplePixels(std::size_t requested, std::size_t valid_pixels);

InversionResult Invert(const InversionInputs& inputs, const InversionOptions& options,
                       const StageObserver& on_stage = {});

// The fit samples the paper mode's joint fit of this image would draw (the
// stages of Invert up to "colours", then the samples of FitPaperJoint), for a
// joint fit over several images (invert --images --shared-globals): `sample`
// of options.fit_sample_pixels pixels (seed options.seed) and `coarse` of
// `coarse_pixels` (seed + 1), both without the colours with a channel
// clipped at zero (global_fit.h ChannelClippedAtZero) unless that would
// leave none.  Throws InputError as Invert does (e.g. every pixel masked).
struct JointFitSamples {
  FitSample sample, coarse;
  std::size_t valid_pixels = 0;             // of the region, before the clipped ones are left out
  std::size_t clipped_pixels_left_out = 0;  // valid pixels with a channel at 0, not sampled
  double min_lightness = 1.0;               // the table's (JointFitOptions::min_lightness)
  FrameNoise noise;                         // the frame's camera noise (noise_model.h)
};
JointFitSamples DrawJointFitSamples(const InversionInputs& inputs, const InversionOptions& options,
                                    std::size_t coarse_pixels);

}  // namespace filmcolor
