#include "invert/inversion.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <tuple>

#include "common/core/errors.h"
#include "common/core/key_index.h"
#include "common/core/nan_order.h"
#include "common/core/text.h"
#include "common/core/units.h"
#include "common/io/image_io.h"
#include "common/optics/facet_model.h"
#include "common/table/axis_lookup.h"
#include "invert/camera.h"
#include "invert/column_search.h"
#include "invert/flat_field.h"
#include "invert/outlier_growth.h"
#include "invert/pixel_uncertainty.h"
#include "invert/refine.h"

namespace filmcolor {
namespace {

// The white-balance fit needs a fine θm axis.  Measured
// (bench/results/white_balance_study.txt): on a table at 0.1° the gains
// (1.08, 1, 0.9) come out within 0.37 % or flagged not identifiable; at 0.5°
// the interpolation between θm nodes biases the residuals along the same
// directions as the gains, and on facets peaked at 0° the fit reported
// R 1.129 in [1.115, 1.146] for 1.08 as identifiable: confidently wrong.
// So a coarser axis is refused rather than answered.
constexpr double kWhiteBalanceMaxThetaStepDeg = 0.1;

void CheckWhiteBalanceThetaStep(const TableAxes& ax) {
  double step = 0;
  for (std::size_t i = 1; i < ax.theta_m_deg.size(); ++i)
    step = std::max(step, ax.theta_m_deg[i] - ax.theta_m_deg[i - 1]);
  if (step > kWhiteBalanceMaxThetaStepDeg * (1 + 1e-9))
    throw QuantityError(kWhiteBalanceFitQuantity,
                        "the table's theta_m step is " + FormatNumber(step) + " deg; expected at most " +
                            FormatNumber(kWhiteBalanceMaxThetaStepDeg) +
                            " deg (on coarser tables the gains come out biased with narrow intervals; "
                            "regenerate the table with --theta ...:0.1)");  // (--white-balance-any-theta-step: studies)
}


namespace q = inversion_quantity;

using Clock = std::chrono::steady_clock;

// Each stage's wall time into the result, and to the observer.
class StageTimer {
 public:
  StageTimer(InversionResult& r, const StageObserver& observer) : result_(r), observer_(observer), last_(Clock::now()) {}
  void Done(const std::string& stage) {
    const auto now = Clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    // A stage run again (the solve on a fitted field) adds to its time.
    const auto same = std::find_if(result_.timings_s.begin(), result_.timings_s.end(),
                                   [&](const auto& entry) { return entry.first == stage; });
    if (same != result_.timings_s.end()) {
      same->second += s;
    } else {
      result_.timings_s.emplace_back(stage, s);
    }
    if (observer_) observer_(stage, s);
    last_ = now;
  }

 private:
  InversionResult& result_;
  const StageObserver& observer_;
  Clock::time_point last_;
};

// Index of the axis value equal to `v` within 1e-6 of the axis step (or of
// |v| for a one-value axis); a QuantityError naming `option` when v is off
// the axis or outside it.
std::size_t AxisIndexOf(const std::vector<double>& axis, double v, const std::string& option,
                        const std::string& table_path) {
  if (!std::isfinite(v)) throw QuantityError(option, "expected a finite number");
  const std::size_t best = NearestIndex(axis, v);
  const double step = axis.size() > 1 ? (axis.back() - axis.front()) / static_cast<double>(axis.size() - 1) : 1.0;
  if (std::abs(axis[best] - v) > 1e-6 * std::max(1.0, std::abs(step))) {
    std::ostringstream os;
    os << v << " is not a node of the table's axis (" << axis.front() << ".." << axis.back()
       << ", " << axis.size() << " values) in " << table_path << "; pick an axis value or regenerate the table";
    throw QuantityError(option, os.str());
  }
  return best;
}

template <typename T>
std::vector<T> CropVector(const std::vector<T>& v, int width, const Roi& roi) {
  std::vector<T> out(static_cast<std::size_t>(roi.w) * static_cast<std::size_t>(roi.h));
  for (int y = 0; y < roi.h; ++y)
    for (int x = 0; x < roi.w; ++x)
      out[static_cast<std::size_t>(y) * roi.w + x] = v[static_cast<std::size_t>(y + roi.y) * width + (x + roi.x)];
  return out;
}

std::string MaskSummary(const std::vector<std::uint8_t>& mask) {
  std::size_t counts[kMaskCount] = {};
  for (std::uint8_t m : mask) ++counts[std::min<std::uint8_t>(m, kMaskCount - 1)];
  std::ostringstream os;
  bool first = true;
  for (std::uint8_t c = 1; c < kMaskCount; ++c)
    if (counts[c]) {
      os << (first ? "" : ", ") << MaskCodeName(c) << " " << counts[c];
      first = false;
    }
  return os.str();
}

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
// More outliers than this share of the answered pixels refit the globals
// without them (RefitWithoutOutliers), and a change of more than it between
// the constant globals' outlier mask and a field's checks the field again.
constexpr double kOutlierRefitShare = 0.005;

// One run of the inversion (Invert), one method per stage in the
// order Run() calls them; each stage leaves its products in the members for
// the stages after it.  Not copyable or movable: the AlternativeFinder keeps
// references to table_, slice_ and *search_ (which a SearchIndexCache may
// share with other runs).
class InversionRun {
 public:
  InversionRun(const InversionInputs& in, const InversionOptions& o, const StageObserver& on_stage);
  InversionRun(const InversionRun&) = delete;
  InversionRun& operator=(const InversionRun&) = delete;
  InversionResult Run();  // every stage in order; the result
  JointFitSamples Samples(std::size_t coarse_pixels);  // the stages up to the colours; the joint fit's samples

 private:
  // The answer for one query (a distinct colour, or a pixel without the cache).
  struct Answer {
    float theta_m_deg, thickness_nm, d0_nm, roughness, delta_e00, x, y;  // x, y: CIE 1931 chromaticity
    std::int64_t node;  // in the whole table file, not the slice read
    std::uint8_t mask;
  };
  // The best answer outside the ambiguity neighbourhood of one query's answer.
  struct QueryAlternative {
    float gap_de00, theta_m_deg, thickness_nm, d0_nm;
    bool proved;  // the exact best outside (Alternative::proved)
  };

  void CheckModeOptions();       // options that do not go with the mode
  void ReadInputs();             // the region of the image and of the optional height map
  void ReadTable();              // the slices needed, the white, grain mode's L = 0 check
  void InitialMasks();           // saturated, shadow, non-finite height
  void AnalyseHeights();         // normals, tilt histogram and fit, --roi flat crop
  void CompactPixelColours();    // the distinct colours of the valid pixels
  void FitGlobals();             // every global fit and the search index
  void EstimateNoise();          // the frame's camera noise (noise_model.h)
  void PredictNoiseDeltaE00();   // ... and its ΔE00 at the fitted gain
  void FitPaperGlobals();        // paper mode: the joint fit, or the sweep, α/g and D0 refinement
  void SweepPaperD0(const FitSample& sample);  // paper mode: the D0 sweep at θm = 0
  void FitPaperJoint();          // paper mode, --d0-method joint: every global at once
  void ApplyWhiteBalance(const Vec3& gains);  // --fit white-balance: the colours at the fitted gains
  void CheckWhiteBalanceMoves(const FacetFilmModel& base, const FitSample& sample, const FitSample& coarse,
                              JointFitOptions jo);  // ... and the globals without it
  JointFitSamples JointSamples(std::size_t coarse_pixels) const;  // the joint fit's samples of the colours
  void FitPaperRoughnessGain();  // paper mode: α and the gain at the swept D0
  void RefinePaperD0();          // paper mode: --d0-refine, then α and g again
  void FitGrainGain();           // grain mode: α (given or fitted) and the gain's valley edge
  void BuildSearch();            // the searched slice and its index
  void FitFreeGain();            // free mode: the gain over the searched slice
  void BuildQueries();           // the Lab of each query and each pixel's query
  void SolvePixels();            // nearest node and Answer per query
  std::vector<std::vector<std::uint32_t>> QueriesByColumn() const;  // on a fitted D0 field
  void RefineAnswers();          // --refine outside grain mode
  void PixelUncertainties();     // paper mode: per query, the SD of θm and D from the frame's noise
  void CheckModelFit();          // paper mode: outliers masked, the residual against the noise's prediction
  void GrowOutlierMask();        // after the last CheckModelFit: the mask grown along mixed pixels
  void SolveAndCheck();          // SolvePixels, RefineAnswers, PixelUncertainties, CheckModelFit, in order
  bool RefitWithoutOutliers();   // paper mode, joint fit: the globals again without the outliers, if many
  void CheckFrameFields();       // paper mode, joint fit: D0 and the gain tile by tile (field_check.h)
  void FitFrameFields();         // ... and the D0 and gain fields they call for (field_fit.h)
  std::vector<std::uint8_t> FieldUsablePixels() const;  // the pixels those two use
  void SolveOnFields();          // the per-pixel solve again, each pixel at its own D0 and gain
  void DecideOrderCheck();       // the order period and whether the order check runs
  void BuildFinder();            // the alternative finder and the ambiguity neighbourhood
  void FindAlternatives();       // order check and ambiguity per query
  void FitGrainsIfAny();         // grain mode: the grains and their thicknesses
  void FillMaps();               // every per-pixel map and the mask counts
  void FillAnswerMaps();         // every pixel copies its query's answer
  void FillOrderMap();           // the order check per pixel
  void FillAmbiguityMap();       // the ambiguity per pixel
  void ApplyGrainAnswers();      // grain pixels: the grain's answer overrides
  void CountMasks();             // masked_by_reason; the mask into the result
  void Statistics();             // mean/median residual, truth, fitted globals

  const CieData& Cie() const { return in_.cie; }
  // The node's index in the whole table file (the slice read is offset).
  std::int64_t FileNode(std::size_t id, std::size_t it, std::size_t ia) const {
    return static_cast<std::int64_t>(((id + d0_offset_) * all_axes_.nTheta() + it) * all_axes_.nAlpha() +
                                     (ia + alpha_offset_));
  }

  const InversionInputs& in_;
  const InversionOptions& o_;
  InversionResult result_;
  StageTimer timer_;
  const bool grain_mode_;
  // Inputs (ReadInputs, AnalyseHeights).
  RgbImage image_;
  int full_width_ = 0, full_height_ = 0;
  std::optional<HeightMap> heights_;
  Roi region_;
  // The table (ReadTable; replaced by FitPaperFilmIndex).
  TableAxes all_axes_;
  std::size_t d0_offset_ = 0, alpha_offset_ = 0;
  Table table_;
  Vec3 white_{};
  // The flat field and dark frame over the region, quantised (ReadInputs;
  // empty without them).
  RegionCorrections corrections_;
  PixelCorrections RegionCorrection() const { return {&corrections_.index, &corrections_.table}; }
  // Masks and colours.
  std::vector<std::uint8_t> mask_;
  DistinctColours colours_;
  // Globals (FitGlobals).
  std::optional<std::size_t> d0_index_, alpha_index_;
  double gain_ = 1.0;
  FitSample sample_;
  SliceNodes slice_;
  std::shared_ptr<const NodeSearch> search_;
  // The per-pixel solve.
  std::vector<Vec3> query_lab_;
  std::vector<std::uint32_t> pixel_query_;
  std::vector<double> query_weight_;  // pixels per query
  std::vector<NodeMatch> matches_;
  std::vector<Answer> answers_;
  std::vector<float> query_theta_sd_, query_thickness_sd_;  // PixelUncertainties (empty: not computed)
  std::vector<float> query_residual_rms_;                   // ... the predicted in-model residual
  // Per pixel, 1 where the outlier mask grew (outlier_growth.h; empty: none):
  // the pixel is an outlier although its query (colour) is answered.
  std::vector<std::uint8_t> grown_outlier_;
  bool Grown(std::size_t i) const { return !grown_outlier_.empty() && grown_outlier_[i]; }
  // Pixel i has its query's answer: a query, answered, not grown into the mask.
  bool PixelAnswered(std::size_t i) const {
    return pixel_query_[i] != DistinctColours::kNone && answers_[pixel_query_[i]].mask == kMaskValid && !Grown(i);
  }
  std::vector<std::size_t> query_pixel_;  // without the colour cache: each query's pixel
  std::optional<FacetFilmModel> model_;  // with --refine
  std::optional<FacetFilmModel> joint_model_;  // the joint fit's forward model (FitPaperJoint)
  std::optional<Table> facet_length_table_;    // --fit facet-length: the table at the fitted L, where it is used
  // The table as read, kept by FitPaperJoint when it replaces table_ with
  // the fitted column, so that RefitWithoutOutliers can fit again.
  struct ReadTableState {
    Table table;
    TableAxes all_axes;
    std::size_t d0_offset = 0, alpha_offset = 0;
    std::optional<std::size_t> d0_index, alpha_index;
  };
  std::optional<ReadTableState> read_table_;
  std::vector<char> excluded_colours_;  // per distinct colour: left out of the joint fit (outliers)
  bool model_checked_ = false;
  // The last CheckModelFit's per-query inputs, for GrowOutlierMask: ΔE00,
  // the predicted residual (NaN near a clip), answered, outlier.
  std::vector<float> check_de_, check_predicted_;
  std::vector<std::uint8_t> check_answered_, check_outlier_;
  std::size_t first_pass_outliers_ = 0;  // the outlier mask against the first (constant) globals
  double joint_min_lightness_ = 0;
  // With a fitted D0 or gain field (SolveOnFields): per query its gain and
  // its D0 column (an index into table_'s D0 axis, the field's columns).
  std::vector<double> query_gain_;
  std::vector<std::uint32_t> query_column_;
  // Alternatives (after table_, slice_ and search_: destroyed before them).
  std::unique_ptr<AlternativeFinder> finder_;
  double order_period_nm_ = 0;     // λ/2n at 550 nm (DecideOrderCheck)
  Neighbourhood ambiguity_hood_;   // (BuildFinder)
  std::vector<float> query_order_gap_;
  std::vector<QueryAlternative> query_alternative_;
};

InversionRun::InversionRun(const InversionInputs& in, const InversionOptions& o, const StageObserver& on_stage)
    : in_(in), o_(o), timer_(result_, on_stage), grain_mode_(o.mode == InversionMode::kGrain) {}

InversionResult InversionRun::Run() {
  result_.mode_name =
      o_.mode == InversionMode::kPaper ? "paper" : o_.mode == InversionMode::kFree ? "free" : "grain";
  CheckModeOptions();
  result_.camera = o_.camera;
  ReadInputs();
  ReadTable();
  EstimateNoise();
  InitialMasks();
  AnalyseHeights();
  CompactPixelColours();
  FitGlobals();
  PredictNoiseDeltaE00();
  BuildQueries();
  SolveAndCheck();
  CheckFrameFields();
  FitFrameFields();
  // The outliers of a frame that needed a field were found against the
  // constant globals: many of them are the field's, not dust, and leaving
  // them out of the tiles biases the field.  With the field's own outlier
  // mask the field is checked and fitted once more; without a field, many
  // outliers refit the globals instead.
  const std::size_t outliers_before = first_pass_outliers_;
  const double share = kOutlierRefitShare * static_cast<double>(result_.model_check.checked_pixels);
  if (result_.field_fit.fitted &&
      std::abs(static_cast<double>(outliers_before) - static_cast<double>(result_.model_check.outlier_pixels)) > share) {
    CheckFrameFields();
    FitFrameFields();
  } else if (!result_.field_fit.fitted && RefitWithoutOutliers()) {
    CheckFrameFields();
    FitFrameFields();
  }
  GrowOutlierMask();
  DecideOrderCheck();
  BuildFinder();
  FindAlternatives();
  FitGrainsIfAny();
  FillMaps();
  Statistics();
  return std::move(result_);
}

JointFitSamples InversionRun::Samples(std::size_t coarse_pixels) {
  CheckModeOptions();
  ReadInputs();
  ReadTable();
  EstimateNoise();
  InitialMasks();
  if (o_.roi_flat) AnalyseHeights();  // the flat square crops the region; nothing else here needs the heights
  CompactPixelColours();
  JointFitSamples s = JointSamples(coarse_pixels);
  s.noise = result_.noise;
  return s;
}

void InversionRun::CheckModeOptions() {
  ValidateCameraProfile(o_.camera);  // QuantityError "camera profile: ..."
  if (o_.fit_film_index && o_.mode != InversionMode::kPaper)
    throw QuantityError(q::kFilmIndexFit, "needs the paper mode (the index is a global of the paper fit)");
  const bool joint = o_.mode == InversionMode::kPaper && o_.d0_method == InversionOptions::D0Method::kJoint;
  if (o_.fit_film_index && !joint)
    throw QuantityError(q::kFilmIndexFit, "needs the joint D0 method (the index is a coordinate of the joint fit)");
  if (o_.d0_refine && joint)
    throw QuantityError(q::kD0Refinement, "only with the sweep D0 method (the joint fit is continuous in D0 already)");
  if (o_.fit_white_balance && !joint)
    throw QuantityError(kWhiteBalanceFitQuantity, "needs the paper mode and the joint D0 method (the gains are "
                                                  "coordinates of the joint fit)");
  if (o_.fit_facet_length && !joint)
    throw QuantityError(kFacetLengthFitQuantity, "needs the paper mode and the joint D0 method (L is profiled "
                                                 "with the joint fit's globals re-optimised)");
  if ((o_.facet_length_nm || o_.tilt_scale_from_height) && !joint)
    throw QuantityError(o_.tilt_scale_from_height ? q::kTiltScaleFromHeight : q::kFacetLength,
                        "needs the paper mode and the joint D0 method (alpha and D0 are refitted at the new L)");
  if ((o_.facet_length_nm || o_.tilt_scale_from_height) && (o_.fit_facet_length || o_.given_globals))
    throw QuantityError(o_.tilt_scale_from_height ? q::kTiltScaleFromHeight : q::kFacetLength,
                        "not with --fit facet-length or given globals (one source of L at a time; alpha and D0 "
                        "are refitted at the new L)");
  if (o_.facet_length_nm && !(*o_.facet_length_nm > 0 && std::isfinite(*o_.facet_length_nm)))
    throw QuantityError(q::kFacetLength, "expected a finite L > 0 nm");
  if (o_.tilt_scale_from_height && !in_.heights)
    throw QuantityError(q::kTiltScaleFromHeight, "needs a height map");
  if (o_.fit_facet_length && (o_.fit_film_index || o_.fit_white_balance || o_.given_globals))
    throw QuantityError(kFacetLengthFitQuantity, "not with --fit film-index, --fit white-balance or given globals "
                                                 "(one extra global at a time)");
  if (o_.fit_white_balance && o_.given_globals)
    throw QuantityError(kWhiteBalanceFitQuantity, "not with given globals (the gains would be globals of that "
                                                  "other fit too); fit them per image");
  CheckModelCheckOptions(o_.model_check);
  CheckFieldCheckOptions(o_.field_check);
  CheckFieldFitOptions(o_.field_fit);
  if (joint) {
    JointFitOptions jo = o_.joint;
    jo.fit_white_balance = o_.fit_white_balance;
    jo.camera = o_.camera;
    CheckJointFitOptions(jo);  // with the white balance: the profile's gains must be 1
  }
  if (grain_mode_ && o_.d0_nm)
    throw QuantityError(q::kFixedD0, "not in grain mode (every grain fits its own thickness)");
  if (o_.given_globals) {
    const InversionOptions::GivenGlobals& g = *o_.given_globals;
    if (!joint)
      throw InputError("given globals (D0, alpha and gain of another fit) need the paper mode and the joint D0 method");
    if (o_.d0_nm || o_.roughness || o_.gain || o_.fit_film_index)
      throw InputError("given globals (D0, alpha and gain of another fit) do not go with a fixed D0, alpha or gain "
                       "or with the film-index fit");
    if (!std::isfinite(g.d0_nm) || !std::isfinite(g.roughness) || !(g.gain > 0 && std::isfinite(g.gain)))
      throw InputError("given globals: expected a finite D0 and alpha and a gain > 0");
  }
  if (grain_mode_ && o_.order_check == InversionOptions::OrderCheck::kOn)
    throw QuantityError(q::kOrderCheck, "not in grain mode (the ambiguity maps cover the grain slices)");
  // Checked before any work (they are used only at the end of the run).
  if (o_.fit_film_index) CheckFilmIndexRange(o_.film_index);
  if (grain_mode_) {
    const GrainGroupingOptions& g = o_.grain_grouping;
    if (!(g.tolerance_nm >= 0) || !std::isfinite(g.tolerance_nm))
      throw QuantityError(q::kGrainTolerance, "expected a finite thickness >= 0 nm");
    if (g.min_pixels < 1) throw QuantityError(q::kGrainMinPixels, "expected at least 1 pixel");
    if (!(o_.grain_window_nm >= 0) || !std::isfinite(o_.grain_window_nm))
      throw QuantityError(q::kGrainWindow, "expected a finite thickness >= 0 nm");
  }
}

// Inputs: the image, the optional height map, the region.
void InversionRun::ReadInputs() {
  image_ = in_.image;
  full_width_ = image_.width;
  full_height_ = image_.height;
  if (in_.heights) heights_ = *in_.heights;
  if (o_.roi_flat && !heights_) throw QuantityError(q::kFlatRegion, "needs a height map");
  region_ = Roi{0, 0, image_.width, image_.height};
  if (o_.roi) {
    CheckRoi(*o_.roi, image_.width, image_.height, q::kRegion);
    region_ = *o_.roi;
  }
  if (heights_) {
    const bool full = heights_->width == image_.width && heights_->height == image_.height;
    const bool roi_sized = o_.roi && heights_->width == region_.w && heights_->height == region_.h;
    if (!full && !roi_sized) {
      std::ostringstream os;
      os << "the height map is " << heights_->width << " x " << heights_->height << " but the image is "
         << image_.width << " x " << image_.height << (o_.roi ? " (ROI " + std::to_string(region_.w) + " x " +
                                                                  std::to_string(region_.h) + ")" : "")
         << "; they must match pixel for pixel";
      throw QuantityError(q::kHeightMap, os.str());
    }
    if (full && o_.roi) *heights_ = CropHeightMap(*heights_, region_);
  }
  if (o_.flat_field) {
    // The flat and the dark are of the whole frame, cropped as it is.
    CheckFlatFieldMatches(*o_.flat_field, image_);
    corrections_ = QuantiseRegion(*o_.flat_field, o_.camera, region_);
    FlatFieldApplied& applied = result_.flat_field.emplace();
    applied.field = o_.flat_field;
    applied.distinct_corrections = corrections_.table.size();
    applied.log_flat_step = corrections_.log_flat_step;
    applied.dark_step = corrections_.dark_step;
  }
  if (o_.roi) image_ = CropImage(image_, region_);
  if (!(o_.pixel_size_nm > 0)) throw QuantityError(q::kPixelSize, "expected a pixel pitch > 0 nm");
}

// The table: only the slices the run needs (fixed D0 / α → one slice each).
void InversionRun::ReadTable() {
  all_axes_ = in_.table.Axes();
  TableSelection sel;
  sel.read_xyz = false;
  if (o_.d0_nm) {
    d0_offset_ = AxisIndexOf(all_axes_.d0_nm, *o_.d0_nm, q::kFixedD0, in_.table.Name());
    sel.d0_range = std::make_pair(d0_offset_, d0_offset_ + 1);
  }
  if (o_.roughness) {
    alpha_offset_ = AxisIndexOf(all_axes_.roughness, *o_.roughness, q::kFixedRoughness, in_.table.Name());
    sel.alpha_range = std::make_pair(alpha_offset_, alpha_offset_ + 1);
  }
  if (o_.gain && !(*o_.gain > 0 && std::isfinite(*o_.gain)))
    throw QuantityError(q::kGain, "expected a gain > 0 or 'auto'");
  table_ = in_.table.Read(sel);
  result_.table_text_attrs = table_.text_attrs;
  result_.table_number_attrs = table_.number_attrs;
  result_.facet_length_nm = result_.used_facet_length_nm = table_.facet_length_nm;
  result_.table_nodes_read = table_.axes.NodeCount();
  white_ = {table_.white_xyz[0], table_.white_xyz[1], table_.white_xyz[2]};
  if (o_.fit_facet_length) CheckFacetLengthFitOptions(o_.facet_length, table_.facet_length_nm);
  if (grain_mode_ && table_.facet_length_nm != 0)
    throw QuantityError(q::kMode, "grain mode needs a table made at facet length L = 0 (D = D0 per node); " +
                                      in_.table.Name() + " has L = " + std::to_string(table_.facet_length_nm) + " nm");
  timer_.Done("read_table");
}

// Masks: saturated, shadow, non-finite height.
void InversionRun::InitialMasks() {
  mask_.assign(image_.pixel_count(), kMaskValid);
  const int full = image_.max_code();
  int level = full;
  if (o_.saturation_level) {
    if (*o_.saturation_level > 0) level = std::min(full, *o_.saturation_level);
  } else if (result_.noise.estimated()) {
    const double sigma = std::max({result_.noise.sigma_dn[0], result_.noise.sigma_dn[1], result_.noise.sigma_dn[2]});
    level = full - static_cast<int>(std::ceil(std::min(kSaturationMarginSd * sigma, kSaturationMarginMax * full)));
  }
  result_.saturation_code = level;
  ApplyColourMasks(image_, white_, o_.shadow_l, mask_, o_.camera, level, RegionCorrection());
  if (heights_)
    for (std::size_t i = 0; i < mask_.size(); ++i)
      if (mask_[i] == kMaskValid && !std::isfinite(heights_->height_nm[i])) mask_[i] = kMaskNonFiniteHeight;
}

// Height-map analysis (docs/model.md §5), only with a height map; then the
// region's size and heights into the result.
void InversionRun::AnalyseHeights() {
  if (heights_) {
    HeightAnalysisResult& h = result_.height_analysis.emplace();
    const NormalMap normals = ComputeNormals(*heights_, o_.pixel_size_nm);
    std::vector<std::uint8_t> shadow(mask_.size());
    for (std::size_t i = 0; i < mask_.size(); ++i) shadow[i] = mask_[i] == kMaskShadow;
    h.tilt_histogram = MakeTiltHistogram(normals, o_.tilt_bin_deg, shadow);
    std::vector<double> tilts;
    tilts.reserve(normals.tilt_deg.size());
    for (std::size_t i = 0; i < normals.tilt_deg.size(); ++i)
      if (!shadow[i] && std::isfinite(normals.tilt_deg[i])) tilts.push_back(normals.tilt_deg[i]);
    h.tilt_fit = FitTwoGaussians(tilts);
    h.tilt_deg = normals.tilt_deg;
    if (o_.roi_flat) {
      const FlatRegion flat =
          FindLargestFlatSquare(normals, *heights_, shadow, o_.flat_max_tilt_deg, o_.pixel_size_nm);
      if (!flat.found)
        throw QuantityError(q::kFlatRegion, "no pixel has a tilt <= " + std::to_string(o_.flat_max_tilt_deg) +
                                                " deg outside shadow; raise the flat region's largest tilt");
      h.flat_region = flat;
      const Roi square{flat.x, flat.y, flat.side_px, flat.side_px};
      const int w = image_.width;
      image_ = CropImage(image_, square);
      mask_ = CropVector(mask_, w, square);
      corrections_ = CropCorrections(corrections_, w, square);
      h.tilt_deg = CropVector(h.tilt_deg, w, square);
      *heights_ = CropHeightMap(*heights_, square);
      region_ = Roi{region_.x + flat.x, region_.y + flat.y, flat.side_px, flat.side_px};
    }
    timer_.Done("height_analysis");
  }
  result_.width = image_.width;
  result_.height = image_.height;
  result_.region = region_;
  if (heights_) result_.height_analysis->height_nm = heights_->height_nm;
}

// The distinct colours of the valid pixels; InputError when none is left.
void InversionRun::CompactPixelColours() {
  colours_ = CompactColours(image_, mask_, o_.camera, RegionCorrection());
  result_.distinct_colours = colours_.count.size();
  if (colours_.valid_pixels == 0)
    throw InputError("every pixel is masked (" + MaskSummary(mask_) + "); check --shadow-l, --roi and the image");
  timer_.Done("colours");
}

// Global fits and the search set: the mode's fits of D0, α, the gain (and
// the film index), the searched slice and its index.
void InversionRun::FitGlobals() {
  d0_index_ = o_.d0_nm ? std::optional<std::size_t>(0) : std::nullopt;
  alpha_index_ = o_.roughness ? std::optional<std::size_t>(0) : std::nullopt;
  gain_ = o_.gain.value_or(1.0);
  sample_ = MakeFitSample(colours_, FitSamplePixels(o_.fit_sample_pixels, colours_.valid_pixels), o_.seed);
  if (o_.mode == InversionMode::kPaper) FitPaperGlobals();
  if (grain_mode_) FitGrainGain();
  BuildSearch();
  if (o_.mode == InversionMode::kFree && !o_.gain) FitFreeGain();
  result_.gain_fit = gain_;
}

// The frame's noise (noise_model.h) over the region's pixels with no
// channel at 0 or full scale (before the masks, whose saturation level it
// sets): the joint fit's noise-bias estimate uses it too.
void InversionRun::EstimateNoise() {
  result_.noise = EstimateFrameNoise(image_, {});
  if (o_.noise_sd_dn) {  // given (InversionOptions::noise_sd_dn): the frame's estimate kept beside it
    for (std::size_t c = 0; c < 3; ++c)
      result_.noise.frame_sigma_dn[c] = result_.noise.estimated() ? result_.noise.sigma_dn[c] : kNan;
    result_.noise.sigma_dn = *o_.noise_sd_dn;
    result_.noise.given = true;
  }
  timer_.Done("noise");
}

// The noise's predicted ΔE00 per distinct colour at the fitted gain (at
// most 8192 colours, every k-th, weighted by their pixel counts).
void InversionRun::PredictNoiseDeltaE00() {
  if (result_.noise.estimated() && !colours_.rgb.empty()) {
    const CameraDecoder decoder(result_.camera, image_.max_code());
    const std::size_t n = colours_.rgb.size(), stride = std::max<std::size_t>(1, n / 8192);
    std::vector<std::pair<double, double>> de;  // (predicted ΔE00, weight)
    for (std::size_t c = 0; c < n; c += stride)
      de.emplace_back(PredictedDeltaE00Noise(colours_.rgb[c], result_.noise, decoder, gain_, white_,
                                             colours_.CorrectionOf(c)),
                      static_cast<double>(colours_.count[c]));
    std::sort(de.begin(), de.end(), NanLast{});
    double total = 0;
    for (const auto& [v, w] : de) total += w;
    const auto quantile = [&](double q) {
      double seen = 0;
      for (const auto& [v, w] : de)
        if ((seen += w) >= q * total) return v;
      return de.back().first;
    };
    result_.noise_de00_median = quantile(0.5);
    result_.noise_de00_p10 = quantile(0.1);
    result_.noise_de00_p90 = quantile(0.9);
  }
  timer_.Done("noise_delta_e00");
}

// Paper mode: the joint fit (default; with the film index when asked), or
// the paper's sweep for D0 (optionally refined), then α and the gain.
void InversionRun::FitPaperGlobals() {
  if (o_.d0_method == InversionOptions::D0Method::kJoint) {
    FitPaperJoint();
    return;
  }
  if (!d0_index_) SweepPaperD0(sample_);
  FitPaperRoughnessGain();
  if (o_.d0_refine && result_.d0_sweep) RefinePaperD0();
  result_.roughness_at_table_edge = result_.roughness_gain->alpha_at_edge;
  result_.gain_at_search_bound = !o_.gain && result_.roughness_gain->gain_at_bound;
}

// The D0 sweep at θm = 0 (needs θm = 0 on the table's axis) on `sample`.
void InversionRun::SweepPaperD0(const FitSample& sample) {
  const TableAxes& ax = table_.axes;
  const std::size_t theta0 = NearestIndex(ax.theta_m_deg, 0.0);
  if (std::abs(ax.theta_m_deg[theta0]) > 1e-9)
    throw InputError(in_.table.Name() + ": the paper mode's D0 sweep needs theta_m = 0 on the table's axis (nearest: " +
                     std::to_string(ax.theta_m_deg[theta0]) + " deg); regenerate with a theta axis through 0");
  result_.d0_sweep = SweepD0(table_, theta0, sample, o_.gain);
  d0_index_ = result_.d0_sweep->best;
  result_.d0_at_table_edge = result_.d0_sweep->best_at_edge;
  timer_.Done("fit_d0_sweep");
}

// The joint fit (invert/joint_fit.h): the sweep's curve for the record (on
// the coarse sample; skipped without θm = 0 on the axis), then D0, α, g
// (and the film index) together; the per-pixel solve then runs on the θm
// column regenerated at the fitted globals.
void InversionRun::FitPaperJoint() {
  if (read_table_) {  // a second fit (RefitWithoutOutliers): from the table as read
    table_ = std::move(read_table_->table);
    all_axes_ = read_table_->all_axes;
    d0_offset_ = read_table_->d0_offset;
    alpha_offset_ = read_table_->alpha_offset;
    d0_index_ = read_table_->d0_index;
    alpha_index_ = read_table_->alpha_index;
    read_table_.reset();
  }
  JointFitOptions jo = o_.joint;
  jo.d0_nm = o_.d0_nm;
  jo.roughness = o_.roughness;
  jo.gain = o_.gain;
  if (o_.given_globals) {
    const InversionOptions::GivenGlobals& g = *o_.given_globals;
    const TableAxes& ax = table_.axes;
    if (g.d0_nm < ax.d0_nm.front() || g.d0_nm > ax.d0_nm.back() || g.roughness < ax.roughness.front() ||
        g.roughness > ax.roughness.back()) {
      std::ostringstream os;
      os << in_.table.Name() << ": the given globals D0 " << g.d0_nm << " nm, alpha " << g.roughness
         << " lie outside the table's axes (D0 " << ax.d0_nm.front() << ".." << ax.d0_nm.back() << " nm, alpha "
         << ax.roughness.front() << ".." << ax.roughness.back() << ")";
      throw InputError(os.str());
    }
    jo.d0_nm = g.d0_nm;
    jo.roughness = g.roughness;
    jo.gain = g.gain;
  }
  jo.fit_film_index = o_.fit_film_index;
  jo.film_index = o_.film_index;
  jo.fit_white_balance = o_.fit_white_balance;
  jo.camera = o_.camera;
  if (result_.noise.estimated()) jo.noise_sigma_dn = result_.noise.sigma_dn;
  if (o_.fit_white_balance && !o_.white_balance_any_theta_step) CheckWhiteBalanceThetaStep(table_.axes);
  const JointFitSamples samples = JointSamples(jo.coarse_pixels);
  jo.min_lightness = samples.min_lightness;
  const FitSample& sample = samples.sample;
  const FitSample& coarse = samples.coarse;
  const std::size_t clipped_pixels = samples.clipped_pixels_left_out;
  const TableAxes& ax = table_.axes;
  if (!o_.d0_nm && !o_.given_globals && std::abs(ax.theta_m_deg[NearestIndex(ax.theta_m_deg, 0.0)]) <= 1e-9)
    SweepPaperD0(MakeFitSample(colours_, jo.coarse_pixels, o_.seed + 1));
  const CieData& cie = Cie();
  FacetFilmModel model = ModelFromTable(table_, cie);
  if (o_.fit_facet_length && !result_.facet_length_fit) {  // once a run: the refit without outliers keeps the L
    result_.facet_length_fit =
        FitFacetLength(table_, model, cie, sample, coarse, jo, o_.facet_length, &facet_length_table_);
    timer_.Done("fit_facet_length");
  }
  if (o_.facet_length_nm && !facet_length_table_)
    facet_length_table_ = TableAtFacetLength(table_, model, cie, *o_.facet_length_nm, jo.min_lightness);
  if (facet_length_table_) model = WithFacetLength(model, cie, facet_length_table_->facet_length_nm);
  const Table& fit_table = facet_length_table_ ? *facet_length_table_ : table_;
  result_.used_facet_length_nm = fit_table.facet_length_nm;
  const FacetFilmModel& base = joint_model_.emplace(std::move(model));
  joint_min_lightness_ = jo.min_lightness;
  result_.joint_fit = FitJointGlobals(fit_table, base, cie, sample, coarse, jo);
  result_.joint_fit->clipped_pixels_left_out = clipped_pixels;
  const JointFit& f = *result_.joint_fit;
  if (f.white_balance_fitted) CheckWhiteBalanceMoves(base, sample, coarse, jo);
  result_.d0_at_table_edge = f.d0_at_edge;
  result_.roughness_at_table_edge = f.roughness_at_edge;
  result_.gain_at_search_bound = f.gain_at_bound;
  if (f.film_model) {
    FilmIndexFit fi;
    fi.model = *f.film_model;
    fi.parameter = f.film_parameter;
    fi.d0_nm = f.d0_nm;
    fi.gain = f.gain;
    fi.objective = f.objective;
    fi.index_550 = f.film_index_550;
    fi.at_bound = f.film_at_bound;
    fi.evaluations = f.evaluations;
    fi.start_objective = f.start_objective;
    for (const GlobalProfile& p : f.profiles)
      if (p.parameter == "film_index") {
        fi.profile_parameter = p.value;
        fi.profile_objective = p.objective;
      }
    result_.film_index = fi;
  }
  if (f.white_balance_fitted) ApplyWhiteBalance(f.white_balance);
  Table column = JointFitColumn(base, cie, f, ax.theta_m_deg, jo.min_lightness);
  read_table_ = ReadTableState{std::move(table_), all_axes_, d0_offset_, alpha_offset_, d0_index_, alpha_index_};
  table_ = std::move(column);
  all_axes_ = table_.axes;
  d0_offset_ = alpha_offset_ = 0;
  d0_index_ = alpha_index_ = 0;
  gain_ = f.gain;
  timer_.Done("fit_joint");
}

// --fit white-balance: the fit assumes the profile's matrix.  Where the
// matrix is wrong (a non-sRGB frame read as sRGB) the gains take up part of
// the error, lower the residual and move D0 with a narrow interval
// (measured: D0 111.8 in [111.49, 112.15] for 118).  The same sample is
// fitted without the white balance; the flag white_balance_moves_globals is
// set when the two D0 differ by more than their intervals' half-widths
// combined, or a gain is more than 10 % from 1.
void InversionRun::CheckWhiteBalanceMoves(const FacetFilmModel& base, const FitSample& sample,
                                          const FitSample& coarse, JointFitOptions jo) {
  const JointFit& with = *result_.joint_fit;
  jo.fit_white_balance = false;
  const JointFit without = FitJointGlobals(table_, base, Cie(), sample, coarse, jo);
  const auto half_width = [](const JointFit& fit) {
    for (const GlobalProfile& p : fit.profiles)
      if (p.parameter == "d0_nm") return 0.5 * (p.hi - p.lo);
    return 0.0;
  };
  WhiteBalanceCheck& c = result_.white_balance_check.emplace();
  c.d0_without_nm = without.d0_nm;
  c.d0_with_nm = with.d0_nm;
  c.combined_half_width_nm = half_width(with) + half_width(without);
  c.largest_gain_change = std::max({std::abs(with.white_balance[0] - 1), std::abs(with.white_balance[2] - 1)});
  c.moves_globals = std::abs(with.d0_nm - without.d0_nm) > c.combined_half_width_nm || c.largest_gain_change > 0.10;
}

// The fitted white-balance gains into the camera, and every distinct
// colour's XYZ_image recomputed through it (the per-pixel solve and the
// truth's noise floor read the image as the fit did).
void InversionRun::ApplyWhiteBalance(const Vec3& gains) {
  result_.camera.gains = gains;
  const CameraDecoder decoder(result_.camera, image_.max_code());
  const std::size_t n = colours_.rgb.size();
#pragma omp parallel for schedule(static)
  for (std::size_t c = 0; c < n; ++c)
    colours_.xyz_image[c] = decoder.Xyz(colours_.rgb[c][0], colours_.rgb[c][1], colours_.rgb[c][2], colours_.CorrectionOf(c));
}

// The fit leaves out colours with a channel clipped at zero (global_fit.h
// ChannelClippedAtZero) unless that would leave nothing; the pixels are
// still solved.  (The sweep's curve, for the record, keeps the paper's
// sample.)
JointFitSamples InversionRun::JointSamples(std::size_t coarse_pixels) const {
  std::vector<char> clipped = ChannelClippedAtZero(colours_);
  for (std::size_t c = 0; c < excluded_colours_.size(); ++c)
    if (excluded_colours_[c]) clipped[c] = 1;
  std::size_t clipped_pixels = 0;
  for (std::size_t c = 0; c < clipped.size(); ++c)
    if (clipped[c]) clipped_pixels += colours_.count[c];
  if (clipped_pixels == colours_.valid_pixels) {
    clipped.clear();
    clipped_pixels = 0;
  }
  JointFitSamples s;
  s.sample = MakeFitSample(colours_, FitSamplePixels(o_.fit_sample_pixels, colours_.valid_pixels), o_.seed, clipped,
                           image_.width);
  s.coarse = MakeFitSample(colours_, coarse_pixels, o_.seed + 1, clipped);
  s.valid_pixels = colours_.valid_pixels;
  s.clipped_pixels_left_out = clipped_pixels;
  const auto ml = table_.number_attrs.find("min_lightness");
  s.min_lightness = ml != table_.number_attrs.end() ? ml->second : 1.0;
  return s;
}

// α and the gain at the D0 (starting from the sweep's gain there).
void InversionRun::FitPaperRoughnessGain() {
  std::optional<double> gain_hint;
  if (result_.d0_sweep && !o_.gain) gain_hint = result_.d0_sweep->gain[*d0_index_];
  result_.roughness_gain =
      FitRoughnessAndGain(table_, *d0_index_, sample_, alpha_index_, o_.gain, o_.search, gain_hint);
  alpha_index_ = result_.roughness_gain->best_alpha;
  gain_ = result_.roughness_gain->gain;
  timer_.Done("fit_roughness_gain");
}

// --d0-refine: D0 by the per-pixel-fit objective near the sweep's.
void InversionRun::RefinePaperD0() {
  result_.d0_refinement = RefineD0(table_, *d0_index_, *alpha_index_, sample_, o_.gain, result_.roughness_gain->gain,
                                   o_.search, o_.d0_refine_window_nm);
  if (result_.d0_refinement->best != *d0_index_) {
    d0_index_ = result_.d0_refinement->best;
    result_.d0_at_table_edge = result_.d0_refinement->best_at_edge;
    // α and the gain again at the refined D0.
    result_.roughness_gain = FitRoughnessAndGain(table_, *d0_index_, sample_,
                                                 o_.roughness ? alpha_index_ : std::nullopt, o_.gain, o_.search,
                                                 result_.roughness_gain->gain);
    alpha_index_ = result_.roughness_gain->best_alpha;
    gain_ = result_.roughness_gain->gain;
  }
  timer_.Done("fit_d0_refine");
}

// Grain mode: α is global, given or fitted: at L = 0 the colour is w·XYZ(D)
// with w = cos^α θm, so α and |θm| are seen only together (α θm² for small
// θm).  The gain is the edge of its flat valley (GainAtValleyEdge).
void InversionRun::FitGrainGain() {
  if (!alpha_index_ && table_.axes.nAlpha() > 1) {
    // α not given: the one whose colour residual is least over every D0
    // (step 2 of the paper fit, global_fit.h; each α with its valley's gain).
    // It is a fit of the residual, not a measurement of the facets: at L = 0
    // α and |θm| trade (summary.json grains.roughness_fitted).
    result_.roughness_gain = FitRoughnessAndGain(table_, std::nullopt, sample_, std::nullopt, o_.gain, o_.search);
    alpha_index_ = result_.roughness_gain->best_alpha;
    result_.roughness_at_table_edge = result_.roughness_gain->alpha_at_edge;
    timer_.Done("fit_roughness");
  }
  if (!alpha_index_) alpha_index_ = 0;
  if (!o_.gain) {
    const SliceNodes all_d0 = CollectValidNodes(table_, std::nullopt, alpha_index_);
    const NodeSearch fit_search(all_d0.lab, all_d0.nodes, FitSearchOptions(o_.search));
    const auto objective = [&](double gg) { return MeanBestDeltaE00(sample_, gg, fit_search, white_); };
    const GainFit valley = FitGain(objective, kGainSearchLo, kGainSearchHi);
    const GainFit edge = GainAtValleyEdge(objective, valley, kGainSearchHi, kGrainGainMargin);
    gain_ = edge.gain;
    result_.gain_at_search_bound = valley.at_bound || edge.at_bound;
    timer_.Done("fit_gain");
  }
}

// The searched slice (the fitted / fixed D0 and α, or all) and its index;
// a slice of the source's table from the shared indices when there are
// (the joint fit's regenerated column is this run's own).
void InversionRun::BuildSearch() {
  const auto empty_slice = [&] {
    return InputError(in_.table.Name() +
                      ": no valid node in the selected slice; regenerate the table or choose other --d0/--roughness");
  };
  if (in_.search_indices && !result_.joint_fit) {
    SearchIndexCache::Key key;
    key.d0_first = d0_offset_;
    key.d0_count = table_.axes.nD0();
    key.alpha_first = alpha_offset_;
    key.alpha_count = table_.axes.nAlpha();
    key.d0_index = d0_index_;
    key.alpha_index = alpha_index_;
    key.search = o_.search;
    const std::shared_ptr<const SearchIndexCache::Entry> entry = in_.search_indices->Get(key, [&] {
      SliceNodes slice = CollectValidNodes(table_, d0_index_, alpha_index_);
      if (slice.nodes.empty()) throw empty_slice();
      return slice;
    });
    slice_ = entry->slice;
    search_ = std::shared_ptr<const NodeSearch>(entry, entry->search.get());  // keeps the entry alive
  } else {
    slice_ = CollectValidNodes(table_, d0_index_, alpha_index_);
    if (slice_.nodes.empty()) throw empty_slice();
    search_ = std::make_shared<const NodeSearch>(slice_.lab, slice_.nodes, o_.search);
  }
  result_.search_points = search_->point_count();
  timer_.Done("build_index");
}

// Free mode without --gain: the gain minimising the sample's mean best ΔE00.
void InversionRun::FitFreeGain() {
  const GainFit g = FitGain([&](double gg) { return MeanBestDeltaE00(sample_, gg, *search_, white_); },
                            kGainSearchLo, kGainSearchHi);
  gain_ = g.gain;
  result_.gain_at_search_bound = g.at_bound;
  timer_.Done("fit_gain");
}

// Per-pixel solve: each distinct colour once (or, without the cache, each
// pixel), giving one Answer per query; pixels then copy their query's answer.
void InversionRun::BuildQueries() {
  const std::size_t n = image_.pixel_count();
  pixel_query_.assign(n, DistinctColours::kNone);
  query_pixel_.clear();
  query_lab_.clear();
  if (o_.colour_cache) {
    query_lab_ = DistinctLab(colours_, gain_, white_);
    pixel_query_ = colours_.pixel_colour;
    query_weight_.assign(colours_.count.begin(), colours_.count.end());
  } else {
    const CameraDecoder decoder(result_.camera, image_.max_code());
    for (std::size_t i = 0; i < n; ++i)
      if (colours_.pixel_colour[i] != DistinctColours::kNone) {
        pixel_query_[i] = static_cast<std::uint32_t>(query_lab_.size());
        query_pixel_.push_back(i);
        query_lab_.push_back(
            XyzImageToLab(decoder.Xyz(image_.rgb[i * 3], image_.rgb[i * 3 + 1], image_.rgb[i * 3 + 2],
                                      RegionCorrection().At(i)),
                          gain_, white_));
      }
    query_weight_.assign(query_lab_.size(), 1.0);
  }
}

// The nearest node of each query, and its Answer (masked beyond --max-de).
void InversionRun::SolvePixels() {
  // A θm column is a few hundred nodes: the exact column search
  // (column_search.h) answers as the certified or exhaustive search does (the
  // same node, ties to the lower one) at a fraction of the cost; the knn
  // method keeps its kd-tree, and so does a larger slice.
  const bool exact = o_.search.exhaustive || o_.search.certified;
  if (query_column_.empty()) {
    if (exact && o_.mode == InversionMode::kPaper && slice_.nodes.size() <= kColumnSearchMaxNodes)
      matches_ = ExactNearestNodes(SliceColumnColours(table_, slice_), query_lab_);
    else
      matches_ = search_->Nearest(query_lab_);
  } else {
    // Each query on its own D0 column of the field's table.
    matches_.assign(query_lab_.size(), NodeMatch{});
    const std::vector<std::vector<std::uint32_t>> by_column = QueriesByColumn();
    for (std::size_t id = 0; id < by_column.size(); ++id) {
      const std::vector<std::uint32_t>& queries = by_column[id];
      if (queries.empty()) continue;
      const SliceNodes column = CollectValidNodes(table_, id, 0);
      std::vector<Vec3> labs(queries.size());
      for (std::size_t k = 0; k < labs.size(); ++k) labs[k] = query_lab_[queries[k]];
      const std::vector<NodeMatch> found = exact && column.nodes.size() <= kColumnSearchMaxNodes
                                               ? ExactNearestNodes(SliceColumnColours(table_, column), labs)
                                               : NodeSearch(column.lab, column.nodes, o_.search).Nearest(labs);
      for (std::size_t k = 0; k < labs.size(); ++k) matches_[queries[k]] = found[k];
    }
  }
  const TableAxes& ax = table_.axes;
  const double L = table_.facet_length_nm;
  answers_.resize(matches_.size());
#pragma omp parallel for schedule(static)
  for (std::size_t q = 0; q < matches_.size(); ++q) {
    const NodeMatch& m = matches_[q];
    // The query's chromaticity (from its Lab: xy does not depend on the gain).
    const auto xy = XyzToXy(LabToXyz(query_lab_[q], white_));
    if (m.node == NodeMatch::kNone || (o_.max_de && m.delta_e00 > *o_.max_de)) {
      answers_[q] = Answer{kNan, kNan, kNan, kNan, kNan, static_cast<float>(xy[0]), static_cast<float>(xy[1]), -1,
                           kMaskBeyondMaxDe};
      continue;
    }
    const auto [id, it, ia] = table_.Coords(m.node);
    const double theta = ax.theta_m_deg[it], d0 = ax.d0_nm[id];
    answers_[q] = Answer{static_cast<float>(theta),
                         static_cast<float>(LocalThicknessNm(d0, DegToRad(theta), L)),
                         static_cast<float>(d0),
                         static_cast<float>(ax.roughness[ia]),
                         static_cast<float>(m.delta_e00),
                         static_cast<float>(xy[0]),
                         static_cast<float>(xy[1]),
                         FileNode(id, it, ia),
                         kMaskValid};
  }
  timer_.Done("solve_pixels");
}

// On a fitted D0 field: the queries of each D0 column of table_.
std::vector<std::vector<std::uint32_t>> InversionRun::QueriesByColumn() const {
  std::vector<std::vector<std::uint32_t>> by_column(table_.axes.nD0());
  for (std::uint32_t q = 0; q < query_column_.size(); ++q) by_column[query_column_[q]].push_back(q);
  return by_column;
}

// Paper mode with a noise estimate: per query, the SD of θm and D that the
// frame's noise gives its answer (pixel_uncertainty.h), the tangent from
// the searched column's θm neighbours of the answer's node.
void InversionRun::PixelUncertainties() {
  query_theta_sd_.clear();
  query_thickness_sd_.clear();
  query_residual_rms_.clear();
  if (o_.mode != InversionMode::kPaper || !result_.noise.estimated()) return;
  const TableAxes& ax = table_.axes;
  const double L = table_.facet_length_nm;
  const CameraDecoder decoder(result_.camera, image_.max_code());
  query_theta_sd_.assign(answers_.size(), kNan);
  query_thickness_sd_.assign(answers_.size(), kNan);
  query_residual_rms_.assign(answers_.size(), kNan);
  const auto lab_of = [&](std::size_t node) -> std::optional<Vec3> {
    if (!table_.valid.empty() && !table_.valid[node]) return std::nullopt;
    return Vec3{table_.lab[3 * node], table_.lab[3 * node + 1], table_.lab[3 * node + 2]};
  };
#pragma omp parallel for schedule(dynamic, 256)
  for (std::size_t q = 0; q < answers_.size(); ++q) {
    const Answer& a = answers_[q];
    if (a.mask != kMaskValid || matches_[q].node == NodeMatch::kNone) continue;
    const auto [id, it, ia] = table_.Coords(matches_[q].node);
    const std::size_t lo_it = it > 0 ? it - 1 : it, hi_it = it + 1 < ax.nTheta() ? it + 1 : it;
    if (lo_it == hi_it) continue;
    const std::optional<Vec3> lo = lab_of(table_.NodeIndex(id, lo_it, ia)), hi = lab_of(table_.NodeIndex(id, hi_it, ia)),
                              mid = lab_of(table_.NodeIndex(id, it, ia));
    if (!lo || !hi || !mid) continue;
    const double span = ax.theta_m_deg[hi_it] - ax.theta_m_deg[lo_it];
    const Vec3 tangent{((*hi)[0] - (*lo)[0]) / span, ((*hi)[1] - (*lo)[1]) / span, ((*hi)[2] - (*lo)[2]) / span};
    std::array<std::uint16_t, 3> codes;
    LinearCorrection correction;  // the raw codes' noise through the pixel's own flat and dark
    if (query_pixel_.empty()) {
      codes = colours_.rgb[q];
      correction = colours_.CorrectionOf(q);
    } else {
      const std::size_t i = query_pixel_[q];
      codes = {image_.rgb[3 * i], image_.rgb[3 * i + 1], image_.rgb[3 * i + 2]};
      correction = RegionCorrection().At(i);
    }
    const double gain = query_gain_.empty() ? gain_ : query_gain_[q];
    // Without --refine the answer is a node: its rounding to the θm grid
    // adds (spacing)²/12 (uniform within half a spacing either side).
    const double h = 0.5 * span;
    PixelUncertainty u = PixelThetaUncertainty(*mid, tangent, codes, result_.noise.sigma_dn, decoder, gain, white_,
                                               a.theta_m_deg, L, o_.refine ? 0.0 : h, correction);
    query_residual_rms_[q] = static_cast<float>(u.residual_rms_de00);
    if (!o_.refine && std::isfinite(u.theta_m_sd_deg)) {
      const double scale = u.thickness_sd_nm / u.theta_m_sd_deg;
      u.theta_m_sd_deg = std::sqrt(u.theta_m_sd_deg * u.theta_m_sd_deg + h * h / 12.0);
      u.thickness_sd_nm = scale * u.theta_m_sd_deg;
    }
    query_theta_sd_[q] = static_cast<float>(u.theta_m_sd_deg);
    query_thickness_sd_[q] = static_cast<float>(u.thickness_sd_nm);
  }
  timer_.Done("pixel_uncertainty");
}

// The per-pixel solve and what follows it on the same queries: run once,
// and again after the globals are refitted without outliers or a field is
// fitted.
void InversionRun::SolveAndCheck() {
  SolvePixels();
  RefineAnswers();
  PixelUncertainties();
  CheckModelFit();
}

// Paper mode with a noise estimate (model_check.h): answers farther from the
// column than --outlier-k of their predicted residuals are masked outliers
// (no answer, their ΔE00 kept); the kept ones' residual ratio.
void InversionRun::CheckModelFit() {
  if (query_residual_rms_.empty()) return;
  std::vector<float> de(answers_.size()), predicted = query_residual_rms_;
  std::vector<std::uint8_t> answered(answers_.size()), outlier;
  const int max_code = image_.max_code();
  double clipped_noise = 0;
  for (std::size_t q = 0; q < answers_.size(); ++q) {
    de[q] = answers_[q].delta_e00;
    answered[q] = answers_[q].mask == kMaskValid;
    // A channel within kSaturationMarginSd noise SDs of black or of full
    // scale has its noise clipped, so its colour is biased and the
    // prediction does not hold (measured: the strongly tilted facets'
    // saturated colours, codes 1–6 on 8-bit frames): no test.
    const std::array<std::uint16_t, 3> codes =
        query_pixel_.empty() ? colours_.rgb[q]
                             : std::array<std::uint16_t, 3>{image_.rgb[3 * query_pixel_[q]],
                                                            image_.rgb[3 * query_pixel_[q] + 1],
                                                            image_.rgb[3 * query_pixel_[q] + 2]};
    for (int c = 0; c < 3; ++c) {
      const double margin = kSaturationMarginSd * result_.noise.sigma_dn[static_cast<std::size_t>(c)];
      if (codes[static_cast<std::size_t>(c)] <= margin || codes[static_cast<std::size_t>(c)] >= max_code - margin) {
        if (answered[q] && std::isfinite(predicted[q])) clipped_noise += query_weight_[q];
        predicted[q] = kNan;
        break;
      }
    }
  }
  const std::size_t refitted = result_.model_check.refitted_without_outliers;
  result_.model_check = CheckModel(de, predicted, query_weight_, answered, o_.model_check, outlier);
  result_.model_check.refitted_without_outliers = refitted;
  if (!model_checked_) first_pass_outliers_ = result_.model_check.outlier_pixels;
  model_checked_ = true;
  result_.model_check.clipped_noise_pixels = static_cast<std::size_t>(clipped_noise);
  check_de_ = de;
  check_predicted_ = predicted;
  check_answered_ = answered;
  check_outlier_ = outlier;
  for (std::size_t q = 0; q < answers_.size(); ++q) {
    if (!outlier[q]) continue;
    Answer& a = answers_[q];
    a.theta_m_deg = a.thickness_nm = a.d0_nm = a.roughness = kNan;
    a.node = -1;
    a.mask = kMaskOutlier;
  }
  timer_.Done("model_check");
}

// The mask grown along lines of pixels just off the model
// (outlier_growth.h), from the last model check's outliers and residuals.
// Only once the globals and fields are final: grown during the first pass,
// on a vignetted frame before its gain field, the mask took pixels of the
// corner tiles, the tile check then saw a D0 field that is not there and
// the fitted one put θm RMS at 0.088° for an achievable 0.064°.
void InversionRun::GrowOutlierMask() {
  grown_outlier_.clear();
  if (check_answered_.empty() || !std::isfinite(o_.model_check.outlier_grow_k) ||
      !std::isfinite(o_.model_check.outlier_k))
    return;
  // Nothing grows from no outliers (an in-model frame): no pass over the frame.
  if (std::find(check_outlier_.begin(), check_outlier_.end(), 1) == check_outlier_.end()) return;
  const std::size_t n = image_.pixel_count();
  std::vector<float> ratio(n, kNan);
  std::vector<std::uint8_t> seed(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t q = pixel_query_[i];
    if (q == DistinctColours::kNone || !check_answered_[q]) continue;
    if (check_outlier_[q])
      seed[i] = 1;
    else if (check_predicted_[q] > 0 && std::isfinite(check_predicted_[q]))
      ratio[i] = check_de_[q] / check_predicted_[q];
  }
  grown_outlier_ = GrowOutliers(image_.width, image_.height, ratio, seed, o_.model_check.outlier_grow_k);
  std::size_t grown = 0;
  for (std::uint8_t g : grown_outlier_) grown += g;
  result_.model_check.grown_outlier_pixels = grown;
  result_.model_check.outlier_pixels += grown;
  timer_.Done("outlier_growth");
}

// Paper mode, joint fit, no field: where the outlier mask took more than
// kOutlierRefitShare of the answered pixels (dust, dirt, dark boundaries),
// the globals are fitted again without those colours — the trimmed
// objective drops only its worst 5 %, and outliers of the model near that
// share pull α and g (measured: α 3.6 % off with 3 % dust and dark lines on a
// fifth of the grain boundaries) — and the per-pixel solve runs again.  Not
// with the white-balance fit (its colours are already balanced) or given
// globals.
bool InversionRun::RefitWithoutOutliers() {
  const ModelCheck& m = result_.model_check;
  if (!m.ran || !result_.joint_fit || !read_table_ || o_.fit_white_balance || o_.given_globals) return false;
  if (!(static_cast<double>(m.outlier_pixels) > kOutlierRefitShare * static_cast<double>(m.checked_pixels))) return false;
  excluded_colours_.assign(colours_.count.size(), 0);
  for (std::size_t i = 0; i < pixel_query_.size(); ++i)
    if (pixel_query_[i] != DistinctColours::kNone &&
        (answers_[pixel_query_[i]].mask == kMaskOutlier || Grown(i)) &&
        colours_.pixel_colour[i] != DistinctColours::kNone)
      excluded_colours_[colours_.pixel_colour[i]] = 1;
  const std::size_t first_outliers = m.outlier_pixels;
  FitPaperJoint();
  BuildSearch();
  result_.gain_fit = gain_;
  PredictNoiseDeltaE00();
  BuildQueries();
  SolveAndCheck();
  result_.model_check.refitted_without_outliers = first_outliers;
  return true;
}

// The pixels the field check and fit use: answered, not outliers, no
// channel at 0 (the joint fit leaves those out too).
std::vector<std::uint8_t> InversionRun::FieldUsablePixels() const {
  const std::size_t n = image_.pixel_count();
  const std::vector<char> clipped = ChannelClippedAtZero(colours_);
  std::vector<std::uint8_t> usable(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t q = pixel_query_[i], c = colours_.pixel_colour[i];
    usable[i] = q != DistinctColours::kNone && c != DistinctColours::kNone && PixelAnswered(i) && !clipped[c];
  }
  return usable;
}

// Paper mode, joint fit (field_check.h): D0 and the gain tile by tile over
// the answered, non-outlier pixels without a channel at 0, the other globals
// held.
void InversionRun::CheckFrameFields() {
  if (!result_.joint_fit || !joint_model_) {
    result_.field_check.reason = "only in paper mode with the joint fit";
    return;
  }
  const std::vector<std::uint8_t> usable = FieldUsablePixels();
  result_.field_check = CheckFields(*joint_model_, Cie(), *result_.joint_fit, table_.axes.theta_m_deg,
                                    joint_min_lightness_, white_, image_.width, image_.height, colours_.pixel_colour,
                                    colours_.xyz_image, usable, o_.field_check);
  timer_.Done("field_check");
}

// Paper mode, joint fit (field_fit.h): the D0 and gain fields the field
// check calls for (or the options force); then the per-pixel solve again on
// them.
void InversionRun::FitFrameFields() {
  const bool forced = o_.field_fit.d0 == FieldModel::kPlane || o_.field_fit.d0 == FieldModel::kQuadratic ||
                      o_.field_fit.gain == FieldModel::kPlane || o_.field_fit.gain == FieldModel::kQuadratic;
  if (o_.given_globals) {
    // The globals are another fit's, shared over frames of one sample: a
    // field of this frame's own would contradict them.  The field check's
    // flags stand.
    if (forced) throw InputError("a D0 or gain field does not go with given (shared) globals; fit them per frame");
    result_.field_fit.reason = "the globals are given (shared over frames): no field of this frame's own";
    return;
  }
  if (!result_.field_check.ran && !forced) {
    result_.field_fit.reason = "no field check: " + result_.field_check.reason;
    return;
  }
  if (!result_.joint_fit || !joint_model_)
    throw InputError("a D0 or gain field needs the paper mode and the joint D0 method");
  const std::vector<std::uint8_t> usable = FieldUsablePixels();
  FieldFit fitted = FitFields(*joint_model_, Cie(), *result_.joint_fit, result_.field_check, table_.axes.theta_m_deg,
                              joint_min_lightness_, white_, image_.width, image_.height, colours_.pixel_colour,
                              colours_.xyz_image, usable, o_.field_check, o_.field_fit);
  timer_.Done("field_fit");
  // A second round whose fields moved by less than half a standard error in
  // every coefficient keeps the first round's solve (the same answers to
  // well within their noise, at the cost of a whole per-pixel solve).
  const FieldFit& before = result_.field_fit;
  if (before.fitted && fitted.fitted && before.d0.model == fitted.d0.model &&
      before.log_gain.model == fitted.log_gain.model) {
    bool moved = std::abs(fitted.roughness - before.roughness) > 0.5 * fitted.roughness_se;
    for (const auto& [a, b] : {std::pair{&before.d0, &fitted.d0}, std::pair{&before.log_gain, &fitted.log_gain}})
      for (std::size_t k = 0; k < a->coefficient.size(); ++k)
        if (std::isfinite(b->standard_error[k]) &&
            std::abs(b->coefficient[k] - a->coefficient[k]) > 0.5 * b->standard_error[k])
          moved = true;
    if (!moved) return;
  }
  result_.field_fit = std::move(fitted);
  if (result_.field_fit.fitted) SolveOnFields();
}

// Every pixel its own gain (the gain field) and its own D0 column (the D0
// field, on columns d0_bin_nm apart), α the tiled fit's; the per-pixel
// solve, refinement, uncertainties and model check again.
void InversionRun::SolveOnFields() {
  const FieldFit& f = result_.field_fit;
  const std::size_t n = image_.pixel_count();
  const int W = image_.width, H = image_.height;
  std::vector<double> pixel_d0(n), pixel_log_gain(n);
  double d0_lo = std::numeric_limits<double>::infinity(), d0_hi = -d0_lo;
#pragma omp parallel for schedule(static) reduction(min : d0_lo) reduction(max : d0_hi)
  for (std::size_t i = 0; i < n; ++i) {
    const double x = static_cast<double>(i % static_cast<std::size_t>(W)), y = static_cast<double>(i / static_cast<std::size_t>(W));
    pixel_d0[i] = f.d0.At(x, y, W, H);
    pixel_log_gain[i] = f.log_gain.At(x, y, W, H);
    if (pixel_query_[i] != DistinctColours::kNone) {
      d0_lo = std::min(d0_lo, pixel_d0[i]);
      d0_hi = std::max(d0_hi, pixel_d0[i]);
    }
  }
  const double bin = o_.field_fit.d0_bin_nm;
  const double first = bin * std::floor(d0_lo / bin);
  const std::size_t columns = static_cast<std::size_t>(std::ceil((d0_hi - first) / bin)) + 1;
  if (columns > 4000)
    throw InputError("the fitted D0 field spans " + std::to_string(d0_hi - d0_lo) +
                     " nm over the region; expected a few nm (fix D0 or choose --d0-field constant)");
  std::vector<double> d0_axis(columns);
  for (std::size_t k = 0; k < columns; ++k) d0_axis[k] = first + bin * static_cast<double>(k);
  if (d0_axis.front() < 0) throw InputError("the fitted D0 field falls below 0 nm; choose --d0-field constant");
  JointFit at = *result_.joint_fit;
  at.roughness = f.roughness;
  table_ = JointFitTable(*joint_model_, Cie(), at, d0_axis, table_.axes.theta_m_deg, joint_min_lightness_);
  all_axes_ = table_.axes;
  d0_offset_ = alpha_offset_ = 0;
  d0_index_.reset();
  alpha_index_ = 0;
  gain_ = std::exp(f.log_gain.coefficient[0]);
  // The queries: one per (distinct colour, D0 column, gain step), the gain
  // rounded to steps of kGainStep in log g (half a step changes L* by at
  // most (L* + 16)/3 · 5e-4 ≈ 0.02: about 0.012 ΔE00 RMS against pixel noise
  // of 0.3 and more): the colour cache's saving where the fields vary slowly.
  constexpr double kGainStep = 1e-3;
  KeyIndexTable query_of;  // (colour, column, gain step) → query
  pixel_query_.assign(n, DistinctColours::kNone);
  query_pixel_.clear();
  query_lab_.clear();
  query_gain_.clear();
  query_column_.clear();
  query_weight_.clear();
  const std::vector<std::uint32_t>& colour_of = colours_.pixel_colour;
  FILMCOLOR_CHECK_LT(colours_.rgb.size(), std::size_t{1} << 30);
  for (std::size_t i = 0; i < n; ++i) {
    if (colour_of[i] == DistinctColours::kNone) continue;
    const auto column = static_cast<std::uint64_t>(
        std::clamp<long>(std::lround((pixel_d0[i] - first) / bin), 0, static_cast<long>(columns) - 1));
    const long gain_step = std::lround(pixel_log_gain[i] / kGainStep);
    // Colour (< 2^30), column (< 2^14) and gain step (20 bits) side by side.
    const std::uint64_t key = (static_cast<std::uint64_t>(colour_of[i]) << 34) | (column << 20) |
                              static_cast<std::uint64_t>(gain_step & 0xfffff);
    std::uint32_t& query = query_of.FindOrInsert(key);
    if (query == KeyIndexTable::kUnset) {
      query = static_cast<std::uint32_t>(query_lab_.size());
      const double g = std::exp(static_cast<double>(gain_step) * kGainStep);
      query_pixel_.push_back(i);
      query_gain_.push_back(g);
      query_column_.push_back(static_cast<std::uint32_t>(column));
      query_lab_.push_back(XyzImageToLab(colours_.xyz_image[colour_of[i]], g, white_));
      query_weight_.push_back(0.0);
    }
    pixel_query_[i] = query;
    query_weight_[query] += 1;
  }
  // The searched slice (for the ambiguity and order checks): every column.
  slice_ = CollectValidNodes(table_, std::nullopt, alpha_index_);
  search_ = std::make_shared<const NodeSearch>(slice_.lab, slice_.nodes, o_.search);
  result_.search_points = search_->point_count();
  timer_.Done("field_columns");
  SolveAndCheck();
  // The maps' gain per pixel; the globals at the field's centre.
  result_.gain_map.assign(n, kNan);
  for (std::size_t i = 0; i < n; ++i)
    if (pixel_query_[i] != DistinctColours::kNone) result_.gain_map[i] = static_cast<float>(std::exp(pixel_log_gain[i]));
  result_.d0_fit_nm = f.d0.coefficient[0];
  result_.gain_fit = gain_;
}

// Continuous refinement (invert/refine.h): θm in paper mode, D0 and θm
// jointly in free mode (grain mode refines per grain, in FitGrainsIfAny).
void InversionRun::RefineAnswers() {
  if (o_.refine) model_.emplace(ModelFromTable(table_, Cie()));
  if (!o_.refine || grain_mode_) return;
  const TableAxes& ax = table_.axes;
  const double L = table_.facet_length_nm;
  const bool free_d0 = o_.mode == InversionMode::kFree;
  std::size_t improved = 0, tried = 0;
#pragma omp parallel for schedule(dynamic, 64) reduction(+ : improved, tried)
  for (std::size_t q = 0; q < matches_.size(); ++q) {
    if (answers_[q].mask != kMaskValid) continue;
    const auto [id, it, ia] = table_.Coords(matches_[q].node);
    const RefineBox box = NeighbourBox(table_, id, it, ia, free_d0);
    const RefinedAnswer r =
        RefineInBox(*model_, box, ax.d0_nm[id], ax.theta_m_deg[it], matches_[q].delta_e00, query_lab_[q]);
    ++tried;
    if (!r.improved) continue;
    ++improved;
    answers_[q].theta_m_deg = static_cast<float>(r.theta_m_deg);
    answers_[q].d0_nm = static_cast<float>(r.d0_nm);
    answers_[q].thickness_nm = static_cast<float>(LocalThicknessNm(r.d0_nm, DegToRad(r.theta_m_deg), L));
    answers_[q].delta_e00 = static_cast<float>(r.delta_e00);
  }
  result_.refined_colours = improved;
  result_.refine_queries = tried;
  timer_.Done("refine");
}

// Interference-order check (see InversionOptions::order_check): the order
// period and whether the check runs (auto: the searched nodes span more than
// two periods).
void InversionRun::DecideOrderCheck() {
  const TableAxes& ax = table_.axes;
  double max_film_n = 0;
  for (double nf : table_.film.n) max_film_n = std::max(max_film_n, nf);
  order_period_nm_ = max_film_n > 0 ? 550.0 / (2.0 * max_film_n) : 0;
  double d_min = std::numeric_limits<double>::infinity(), d_max = -d_min;
  for (std::uint32_t node : slice_.nodes) {
    const auto [id, it, ia] = table_.Coords(node);
    (void)ia;
    const double d = LocalThicknessNm(ax.d0_nm[id], DegToRad(ax.theta_m_deg[it]), table_.facet_length_nm);
    d_min = std::min(d_min, d);
    d_max = std::max(d_max, d);
  }
  const bool check = o_.order_check == InversionOptions::OrderCheck::kOn ||
                     (o_.order_check == InversionOptions::OrderCheck::kAuto && !grain_mode_ && order_period_nm_ > 0 &&
                      d_max - d_min > 2 * order_period_nm_);
  if (check) {
    result_.order_check.emplace();
    result_.order_check->period_nm = order_period_nm_;
    result_.order_check->gap_nm = order_period_nm_ / 2;
  }
}

// The order check and the ambiguity search share one finder (exact over
// small slices, kd-tree candidates over large ones); the ambiguity
// neighbourhood is at least the table's θm step wide.
void InversionRun::BuildFinder() {
  const TableAxes& ax = table_.axes;
  if (o_.ambiguity || result_.order_check)
    finder_ = std::make_unique<AlternativeFinder>(table_, slice_, *search_, o_.ambiguity_candidates);
  double theta_step = 0;
  for (std::size_t i = 1; i < ax.nTheta(); ++i)
    theta_step = std::max(theta_step, ax.theta_m_deg[i] - ax.theta_m_deg[i - 1]);
  ambiguity_hood_ = Neighbourhood{order_period_nm_ / 2, std::max(o_.ambiguity_theta_deg, theta_step)};
  if (o_.ambiguity) {
    result_.ambiguity.emplace();
    result_.ambiguity->exact = finder_ && finder_->exact();
    result_.ambiguity->hood = ambiguity_hood_;
  }
}

// Per query: the ΔE00 gap to the best answer of another order, and the best
// answer outside the ambiguity neighbourhood.
void InversionRun::FindAlternatives() {
  const Neighbourhood order_hood{order_period_nm_ / 2, std::numeric_limits<double>::infinity()};
  query_order_gap_.assign(matches_.size(), kNan);
  query_alternative_.assign(matches_.size(), QueryAlternative{kNan, kNan, kNan, kNan, true});
  if (!result_.order_check && !result_.ambiguity) return;
  // Each check needs its gaps exactly up to its margin; the proof reaches
  // at least that far (InversionOptions::alternative_proof_de).
  const double order_proof = std::max(o_.alternative_proof_de, o_.order_de);
  const double ambiguity_proof = std::max(o_.alternative_proof_de, o_.ambiguity_de);
  if (result_.ambiguity) result_.ambiguity->proof_gap_de00 = ambiguity_proof;
  const auto find = [&](const AlternativeFinder& finder, std::size_t q) {
    const Answer& a = answers_[q];
    if (a.mask != kMaskValid) return;
    if (result_.order_check) {
      const Alternative alt =
          finder.Find(query_lab_[q], a.theta_m_deg, a.thickness_nm, order_hood, a.delta_e00 + order_proof);
      if (alt.node != NodeMatch::kNone) query_order_gap_[q] = static_cast<float>(alt.delta_e00 - a.delta_e00);
    }
    if (result_.ambiguity) {
      const Alternative alt =
          finder.Find(query_lab_[q], a.theta_m_deg, a.thickness_nm, ambiguity_hood_, a.delta_e00 + ambiguity_proof);
      if (alt.node != NodeMatch::kNone)
        query_alternative_[q] = QueryAlternative{static_cast<float>(alt.delta_e00 - a.delta_e00),
                                                 static_cast<float>(alt.theta_m_deg),
                                                 static_cast<float>(alt.thickness_nm),
                                                 static_cast<float>(alt.d0_nm), alt.proved};
    }
  };
  if (query_column_.empty()) {
#pragma omp parallel for schedule(dynamic, 64)
    for (std::size_t q = 0; q < matches_.size(); ++q) find(*finder_, q);
  } else {
    // On a fitted D0 field each pixel's D0 is given: its alternatives are
    // on its own column (exact: a column is far below the exact scan's
    // limit, and the whole field's slice far above it).
    const std::vector<std::vector<std::uint32_t>> by_column = QueriesByColumn();
    bool exact = true;
    for (std::size_t id = 0; id < by_column.size(); ++id) {
      if (by_column[id].empty()) continue;
      const SliceNodes column = CollectValidNodes(table_, id, 0);
      const NodeSearch search(column.lab, column.nodes, o_.search);
      const AlternativeFinder finder(table_, column, search, o_.ambiguity_candidates);
      exact = exact && finder.exact();
      const std::vector<std::uint32_t>& queries = by_column[id];
#pragma omp parallel for schedule(dynamic, 64)
      for (std::size_t k = 0; k < queries.size(); ++k) find(finder, queries[k]);
    }
    if (result_.ambiguity) result_.ambiguity->exact = exact;
  }
  timer_.Done("ambiguity");
}

// Grain mode: grains from the per-pixel estimates, one thickness each.
void InversionRun::FitGrainsIfAny() {
  if (!grain_mode_) return;
  const std::size_t n = image_.pixel_count();
  std::vector<float> estimate(n, kNan);
  for (std::size_t i = 0; i < n; ++i)
    if (PixelAnswered(i)) estimate[i] = answers_[pixel_query_[i]].thickness_nm;
  GrainFitOptions go;
  go.grouping = o_.grain_grouping;
  go.window_nm = o_.grain_window_nm;
  go.refine = o_.refine;
  go.ambiguity = o_.ambiguity;
  go.ambiguity_hood = ambiguity_hood_;
  result_.grains = FitGrains(table_, image_.width, image_.height, pixel_query_, query_lab_, estimate, alpha_index_,
                             go, o_.search, model_ ? &*model_ : nullptr);
  timer_.Done("grains");
}

// Maps: every pixel copies its answer, then the order and ambiguity maps,
// the grain pixels' answers, and the mask counts.
// Stages "maps" (the answers, the order check), "ambiguity_maps" (part of the
// ambiguity search's cost, so that --no-ambiguity's saving is one sum); the
// grain answers and the mask counts go with the statistics.
void InversionRun::FillMaps() {
  FillAnswerMaps();
  if (result_.order_check) FillOrderMap();
  timer_.Done("maps");
  if (result_.ambiguity) {
    FillAmbiguityMap();
    timer_.Done("ambiguity_maps");
  }
  if (result_.grains) ApplyGrainAnswers();
  CountMasks();
}

// Every pixel copies its query's answer (NaN / -1 where masked).
void InversionRun::FillAnswerMaps() {
  const std::size_t n = image_.pixel_count();
  // The NaN fills are memory-bound and independent: one thread each.
#pragma omp parallel sections
  {
#pragma omp section
    result_.theta_m_deg.assign(n, kNan);
#pragma omp section
    result_.thickness_nm.assign(n, kNan);
#pragma omp section
    result_.d0_nm.assign(n, kNan);
#pragma omp section
    result_.roughness.assign(n, kNan);
#pragma omp section
    result_.delta_e00.assign(n, kNan);
#pragma omp section
    result_.node_index.assign(n, -1);
#pragma omp section
    result_.pixel_xy.assign(2 * n, kNan);  // NaN for masked pixels
#pragma omp section
    if (!query_theta_sd_.empty()) result_.theta_m_sd_deg.assign(n, kNan);
#pragma omp section
    if (!query_thickness_sd_.empty()) result_.thickness_sd_nm.assign(n, kNan);
#pragma omp section
    if (!query_residual_rms_.empty()) result_.predicted_residual_de00.assign(n, kNan);
  }
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    if (pixel_query_[i] == DistinctColours::kNone) continue;
    const Answer& a = answers_[pixel_query_[i]];
    result_.pixel_xy[2 * i] = a.x;
    result_.pixel_xy[2 * i + 1] = a.y;
    result_.delta_e00[i] = a.delta_e00;
    if (!query_residual_rms_.empty() && (a.mask == kMaskValid || a.mask == kMaskOutlier))
      result_.predicted_residual_de00[i] = query_residual_rms_[pixel_query_[i]];
    if (Grown(i)) {  // an outlier by the grown mask: no answer, its ΔE00 kept
      mask_[i] = kMaskOutlier;
      continue;
    }
    mask_[i] = a.mask;
    result_.theta_m_deg[i] = a.theta_m_deg;
    result_.thickness_nm[i] = a.thickness_nm;
    if (!query_theta_sd_.empty() && a.mask == kMaskValid) {
      result_.theta_m_sd_deg[i] = query_theta_sd_[pixel_query_[i]];
      result_.thickness_sd_nm[i] = query_thickness_sd_[pixel_query_[i]];
    }
    result_.d0_nm[i] = a.d0_nm;
    result_.roughness[i] = a.roughness;
    result_.node_index[i] = a.node;
  }
}

// The order check per pixel: the gap, and 1 where another order is within
// --order-de.
void InversionRun::FillOrderMap() {
  const std::size_t n = image_.pixel_count();
  OrderCheckResult& check = *result_.order_check;
  check.ambiguous.assign(n, 0);
  check.gap_de00.assign(n, kNan);
  for (std::size_t i = 0; i < n; ++i) {
    if (!PixelAnswered(i)) continue;
    const float gap = query_order_gap_[pixel_query_[i]];
    check.gap_de00[i] = gap;
    if (gap <= o_.order_de) {  // false for NaN (no other order among the candidates)
      check.ambiguous[i] = 1;
      ++check.ambiguous_pixels;
    }
  }
}

// The ambiguity per pixel: the gap and the alternative; mask code
// kMaskAmbiguous within --ambiguity-de.
void InversionRun::FillAmbiguityMap() {
  const std::size_t n = image_.pixel_count();
  AmbiguityResult& amb = *result_.ambiguity;
  amb.gap_de00.assign(n, kNan);
  amb.alternative_theta_m_deg.assign(n, kNan);
  amb.alternative_thickness_nm.assign(n, kNan);
  amb.alternative_d0_nm.assign(n, kNan);
  std::size_t ambiguous = 0, beyond_proof = 0;
#pragma omp parallel for schedule(static) reduction(+ : ambiguous, beyond_proof)
  for (std::size_t i = 0; i < n; ++i) {
    if (!PixelAnswered(i)) continue;
    const QueryAlternative& alt = query_alternative_[pixel_query_[i]];
    beyond_proof += !alt.proved;
    amb.gap_de00[i] = alt.gap_de00;
    amb.alternative_theta_m_deg[i] = alt.theta_m_deg;
    amb.alternative_thickness_nm[i] = alt.thickness_nm;
    amb.alternative_d0_nm[i] = alt.d0_nm;
    if (alt.gap_de00 <= o_.ambiguity_de) {  // false for NaN (no alternative)
      mask_[i] = kMaskAmbiguous;
      ++ambiguous;
    }
  }
  amb.ambiguous_pixels = ambiguous;
  amb.beyond_proof_pixels = beyond_proof;
}

// Grain pixels: the grain's thickness, their own θm and α at it.  Their
// ambiguity comes from the grain's D0 slice (exact); pixels outside
// grains keep the whole-table search's.
void InversionRun::ApplyGrainAnswers() {
  const std::size_t n = image_.pixel_count();
  const double L = table_.facet_length_nm;
  std::size_t answered_outside = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const GrainPixelAnswer& a = result_.grains->pixel[i];
    if (a.node == NodeMatch::kNone) {
      answered_outside += HasAnswer(mask_[i]) && pixel_query_[i] != DistinctColours::kNone;
      continue;
    }
    ++result_.pixels_in_grains;
    const auto [id, it, ia] = table_.Coords(a.node);
    result_.theta_m_deg[i] = a.theta_m_deg;
    result_.d0_nm[i] = a.d0_nm;
    result_.thickness_nm[i] = static_cast<float>(LocalThicknessNm(a.d0_nm, DegToRad(a.theta_m_deg), L));
    result_.roughness[i] = a.roughness;
    result_.delta_e00[i] = a.delta_e00;
    result_.node_index[i] = FileNode(id, it, ia);
    if (AmbiguityResult* amb = result_.ambiguity ? &*result_.ambiguity : nullptr) {
      if (mask_[i] == kMaskAmbiguous) --amb->ambiguous_pixels;
      mask_[i] = kMaskValid;
      amb->gap_de00[i] = a.gap_de00;
      amb->alternative_theta_m_deg[i] = a.alternative_theta_m_deg;
      amb->alternative_thickness_nm[i] = a.alternative_thickness_nm;
      amb->alternative_d0_nm[i] = a.alternative_d0_nm;
      if (a.gap_de00 <= o_.ambiguity_de) {
        mask_[i] = kMaskAmbiguous;
        ++amb->ambiguous_pixels;
      }
    }
  }
  if (result_.ambiguity) result_.ambiguity->exact = (finder_ && finder_->exact()) || answered_outside == 0;
}

// Pixels per mask code; the final mask into the result.
void InversionRun::CountMasks() {
  std::size_t code_count[kMaskCount] = {};
  for (std::uint8_t m : mask_) ++code_count[m < kMaskCount ? m : 0];
  // Ambiguous pixels are answered, not masked: they are counted under
  // "ambiguity", not here.
  for (std::uint8_t c = 1; c < kMaskCount; ++c)
    if (c != kMaskAmbiguous) result_.masked_by_reason[MaskCodeName(c)] = code_count[c];
  result_.mask = std::move(mask_);
}

// Mean and median residual over valid pixels (InputError when none is
// left), the truth comparison, the fitted globals.
void InversionRun::Statistics() {
  const std::size_t n = image_.pixel_count();
  // Mean and median residual over valid pixels, from the answers weighted by
  // their pixel counts (no pass over the pixels).
  // (Grain mode: pixels of one colour differ by grain, so from the pixel map.)
  std::vector<std::pair<double, double>> residual_weight;  // (ΔE00, pixels)
  double sum = 0, pixels = 0;
  if (result_.grains) {
    for (std::size_t i = 0; i < n; ++i)
      if (HasAnswer(result_.mask[i])) residual_weight.emplace_back(result_.delta_e00[i], 1.0);
  } else {
    for (std::size_t q = 0; q < answers_.size(); ++q)
      if (answers_[q].mask == kMaskValid) residual_weight.emplace_back(answers_[q].delta_e00, query_weight_[q]);
  }
  for (const auto& [de, w] : residual_weight) {
    sum += de * w;
    pixels += w;
  }
  result_.valid_pixels = static_cast<std::size_t>(pixels);
  double proved = 0;
  for (std::size_t q = 0; q < answers_.size(); ++q)
    if (answers_[q].mask == kMaskValid && matches_[q].exact) proved += query_weight_[q];
  result_.proved_exact_pixels = static_cast<std::size_t>(proved);
  if (residual_weight.empty())
    throw InputError("every pixel is masked (" + MaskSummary(result_.mask) + "); expected at least one answered pixel");
  result_.mean_delta_e00 = sum / pixels;
  std::sort(residual_weight.begin(), residual_weight.end(), NanLast{});
  // The residual at 0-based rank floor(N/2) of the sorted valid pixels (the
  // upper median for even N).
  const double half = std::floor(pixels / 2);
  double seen = 0;
  for (const auto& [de, w] : residual_weight) {
    seen += w;
    if (seen > half) {
      result_.median_delta_e00 = de;
      break;
    }
  }
  if (heights_ && o_.mode == InversionMode::kPaper) {
    std::vector<std::uint8_t> answered(n);
    for (std::size_t i = 0; i < n; ++i) answered[i] = result_.mask[i] == kMaskValid;
    result_.tilt_scale = CheckTiltScale(*heights_, o_.pixel_size_nm, result_.theta_m_deg, answered);
    const GlobalProfile* d0 = nullptr;
    if (result_.joint_fit)
      for (const GlobalProfile& p : result_.joint_fit->profiles)
        if (p.parameter == "d0_nm") d0 = &p;
    result_.specimen_tilt =
        CheckSpecimenTilt(result_.tilt_scale->specimen_tilt_deg, result_.tilt_scale->specimen_tilt_quantisation_sd_deg,
                          result_.tilt_scale->specimen_tilt_direction_deg,
                          result_.used_facet_length_nm,
                          d0 ? d0->lo : kNan, d0 ? d0->hi : kNan, d0 ? d0->resolution : kNan);
  }
  if (in_.truth)
    result_.truth = CompareWithTruth(*in_.truth, full_width_, full_height_, image_, result_, white_, result_.camera,
                                     RegionCorrection());
  const TableAxes& ax = table_.axes;
  if (d0_index_) result_.d0_fit_nm = ax.d0_nm[*d0_index_];
  if (alpha_index_) result_.roughness_fit = ax.roughness[*alpha_index_];
  timer_.Done("statistics");
}

}  // namespace

std::size_t FitSamplePixels(std::size_t requested, std::size_t valid_pixels) {
  if (requested > 0) return requested;
  const auto share = static_cast<std::size_t>(std::ceil(kFitSampleFraction * static_cast<double>(valid_pixels)));
  return std::clamp(share, kFitSampleMinPixels, kFitSampleMaxPixels);
}

InversionResult Invert(const InversionInputs& inputs, const InversionOptions& options, const StageObserver& on_stage) {
  if (!options.tilt_scale_from_height) return InversionRun(inputs, options, on_stage).Run();
  // --tilt-scale-from-height: the first run at the table's L gives the
  // ratio (tilt_scale.h), the second runs at the L it implies.
  InversionOptions first = options;
  first.tilt_scale_from_height = false;
  const InversionResult at_table = InversionRun(inputs, first, on_stage).Run();
  if (!at_table.tilt_scale)
    throw QuantityError(inversion_quantity::kTiltScaleFromHeight, "needs the paper mode with a height map");
  InversionOptions second = first;
  second.facet_length_nm = FacetLengthFromTiltScale(*at_table.tilt_scale, at_table.facet_length_nm);
  InversionResult r = InversionRun(inputs, second, on_stage).Run();
  r.tilt_scale_first_pass = at_table.tilt_scale;
  // The first run's time, as one stage ahead of the second run's.
  double first_seconds = 0;
  for (const auto& [stage, seconds] : at_table.timings_s) first_seconds += seconds;
  r.timings_s.insert(r.timings_s.begin(), {"tilt_scale_first_pass", first_seconds});
  return r;
}

JointFitSamples DrawJointFitSamples(const InversionInputs& inputs, const InversionOptions& options,
                                    std::size_t coarse_pixels) {
  return InversionRun(inputs, options, {}).Samples(coarse_pixels);
}

bool SearchIndexCache::Key::operator<(const Key& o) const {
  // Every search option that changes the index or its answers; not `cores`
  // (threads of a batch query), so frames given different thread counts
  // share an index.
  const auto tie = [](const Key& k) {
    const SearchOptions& s = k.search;
    return std::tie(k.d0_first, k.d0_count, k.alpha_first, k.alpha_count, k.d0_index, k.alpha_index, s.knn,
                    s.knn_space, s.certified, s.exhaustive, s.certify_max_de00, s.certify_every_query_up_to_points,
                    s.certify_tolerance_de00);
  };
  return tie(*this) < tie(o);
}

// One key's index: built once under its own lock, so that runs asking for
// other keys do not wait for it.
struct SearchIndexCache::Slot {
  std::mutex mutex;
  std::shared_ptr<const Entry> entry;
};

std::shared_ptr<const SearchIndexCache::Entry> SearchIndexCache::Get(const Key& key,
                                                                     const std::function<SliceNodes()>& make) {
  std::shared_ptr<Slot> slot;
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    std::shared_ptr<Slot>& s = slots_[key];
    if (!s) s = std::make_shared<Slot>();
    slot = s;
  }
  const std::lock_guard<std::mutex> lock(slot->mutex);
  if (!slot->entry) {
    auto entry = std::make_shared<Entry>();
    entry->slice = make();
    entry->search = std::make_unique<NodeSearch>(entry->slice.lab, entry->slice.nodes, key.search);
    slot->entry = std::move(entry);
  }
  return slot->entry;
}

std::size_t SearchIndexCache::size() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  std::size_t n = 0;
  for (const auto& [key, slot] : slots_) {
    const std::lock_guard<std::mutex> slot_lock(slot->mutex);
    n += slot->entry != nullptr;
  }
  return n;
}

}  // namespace filmcolor
