#include "invert/inversion.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <sstream>

#include "common/errors.h"
#include "common/facet_model.h"
#include "common/table_io.h"
#include "common/units.h"
#include "invert/camera.h"
#include "invert/refine.h"

namespace filmcolor {
namespace {

using Clock = std::chrono::steady_clock;

class StageTimer {
 public:
  StageTimer(InversionResult& r, bool quiet) : result_(r), quiet_(quiet), last_(Clock::now()) {}
  void Done(const std::string& stage) {
    const auto now = Clock::now();
    const double s = std::chrono::duration<double>(now - last_).count();
    result_.timings_s.emplace_back(stage, s);
    if (!quiet_) std::cerr << "invert: " << stage << " " << s << " s\n";
    last_ = now;
  }

 private:
  InversionResult& result_;
  bool quiet_;
  Clock::time_point last_;
};

// Index of the axis value equal to `v` within 1e-6 of the axis step (or of
// |v| for a one-value axis); InputError naming `option` when v is off the
// axis or outside it.
std::size_t AxisIndexOf(const std::vector<double>& axis, double v, const std::string& option,
                        const std::string& table_path) {
  if (!std::isfinite(v)) throw InputError(option + ": expected a finite number");
  std::size_t best = 0;
  for (std::size_t i = 1; i < axis.size(); ++i)
    if (std::abs(axis[i] - v) < std::abs(axis[best] - v)) best = i;
  const double step = axis.size() > 1 ? (axis.back() - axis.front()) / static_cast<double>(axis.size() - 1) : 1.0;
  if (std::abs(axis[best] - v) > 1e-6 * std::max(1.0, std::abs(step))) {
    std::ostringstream os;
    os << option << ": " << v << " is not a node of the table's axis (" << axis.front() << ".." << axis.back()
       << ", " << axis.size() << " values) in " << table_path << "; pick an axis value or regenerate the table";
    throw InputError(os.str());
  }
  return best;
}

std::size_t NearestIndex(const std::vector<double>& axis, double v) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < axis.size(); ++i)
    if (std::abs(axis[i] - v) < std::abs(axis[best] - v)) best = i;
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

}  // namespace

InversionResult RunInversion(const InversionOptions& o) {
  InversionResult result;
  StageTimer timer(result, o.quiet);
  result.mode_name = o.mode == InversionMode::kPaper ? "paper" : o.mode == InversionMode::kFree ? "free" : "grain";
  const bool grain_mode = o.mode == InversionMode::kGrain;
  if (o.fit_film_index && o.mode != InversionMode::kPaper)
    throw InputError("--fit film-index: needs --mode paper (the index is a global of the paper fit)");
  if (grain_mode && o.d0_nm) throw InputError("--d0: not with --mode grain (every grain fits its own thickness)");
  if (grain_mode && o.order_check == InversionOptions::OrderCheck::kOn)
    throw InputError("--order-check on: not with --mode grain (the ambiguity maps cover the grain slices)");

  // Inputs: the image, the optional height map, the region.
  RgbImage image = LoadRgbImage(o.image_path);
  const int full_width = image.width, full_height = image.height;
  std::optional<HeightMap> heights;
  if (!o.height_spec.empty()) heights = LoadHeightMap(o.height_spec, o.height_options);
  if (o.roi_flat && !heights) throw InputError("--roi flat: needs a height map (--height)");
  Roi region{0, 0, image.width, image.height};
  if (o.roi) {
    CheckRoi(*o.roi, image.width, image.height, "--roi");
    region = *o.roi;
  }
  if (heights) {
    const bool full = heights->width == image.width && heights->height == image.height;
    const bool roi_sized = o.roi && heights->width == region.w && heights->height == region.h;
    if (!full && !roi_sized) {
      std::ostringstream os;
      os << "--height: the height map is " << heights->width << " x " << heights->height << " but the image is "
         << image.width << " x " << image.height << (o.roi ? " (ROI " + std::to_string(region.w) + " x " +
                                                               std::to_string(region.h) + ")" : "")
         << "; they must match pixel for pixel";
      throw InputError(os.str());
    }
    if (full && o.roi) *heights = CropHeightMap(*heights, region);
  }
  if (o.roi) image = CropImage(image, region);
  if (!(o.pixel_size_nm > 0)) throw InputError("--pixel-size: expected a pixel pitch > 0 nm");
  timer.Done("read_image");

  // The table: only the slices the run needs (fixed D0 / α → one slice each).
  TableAxes all_axes = ReadTableAxes(o.table_path);
  TableSelection sel;
  sel.read_xyz = false;
  std::size_t d0_offset = 0, alpha_offset = 0;
  if (o.d0_nm) {
    d0_offset = AxisIndexOf(all_axes.d0_nm, *o.d0_nm, "--d0", o.table_path);
    sel.d0_range = std::make_pair(d0_offset, d0_offset + 1);
  }
  if (o.roughness) {
    alpha_offset = AxisIndexOf(all_axes.roughness, *o.roughness, "--roughness", o.table_path);
    sel.alpha_range = std::make_pair(alpha_offset, alpha_offset + 1);
  }
  if (o.gain && !(*o.gain > 0 && std::isfinite(*o.gain))) throw InputError("--gain: expected a gain > 0 or 'auto'");
  Table table = ReadTableHdf5(o.table_path, sel);
  result.table_text_attrs = table.text_attrs;
  result.table_number_attrs = table.number_attrs;
  result.table_nodes_read = table.axes.NodeCount();
  const Vec3 white = {table.white_xyz[0], table.white_xyz[1], table.white_xyz[2]};
  if (grain_mode && table.facet_length_nm != 0)
    throw InputError("--mode grain: needs a table made at --facet-length 0 (D = D0 per node); " + o.table_path +
                     " has L = " + std::to_string(table.facet_length_nm) + " nm");
  timer.Done("read_table");

  // Masks: saturated, shadow, non-finite height.
  std::vector<std::uint8_t> mask(image.pixel_count(), kMaskValid);
  ApplyColourMasks(image, white, o.shadow_l, mask);
  if (heights)
    for (std::size_t i = 0; i < mask.size(); ++i)
      if (mask[i] == kMaskValid && !std::isfinite(heights->height_nm[i])) mask[i] = kMaskNonFiniteHeight;

  // Height-map analysis (MODEL.md §5), only with a height map.
  if (heights) {
    result.has_height = true;
    const NormalMap normals = ComputeNormals(*heights, o.pixel_size_nm);
    std::vector<std::uint8_t> shadow(mask.size());
    for (std::size_t i = 0; i < mask.size(); ++i) shadow[i] = mask[i] == kMaskShadow;
    result.tilt_histogram = MakeTiltHistogram(normals, o.tilt_bin_deg, shadow);
    std::vector<double> tilts;
    tilts.reserve(normals.tilt_deg.size());
    for (std::size_t i = 0; i < normals.tilt_deg.size(); ++i)
      if (!shadow[i] && std::isfinite(normals.tilt_deg[i])) tilts.push_back(normals.tilt_deg[i]);
    result.tilt_fit = FitTwoGaussians(tilts);
    result.tilt_deg = normals.tilt_deg;
    if (o.roi_flat) {
      const FlatRegion flat = FindLargestFlatSquare(normals, *heights, shadow, o.flat_max_tilt_deg, o.pixel_size_nm);
      if (!flat.found)
        throw InputError("--roi flat: no pixel has a tilt <= " + std::to_string(o.flat_max_tilt_deg) +
                         " deg outside shadow; raise --flat-max-tilt");
      result.flat_region = flat;
      const Roi square{flat.x, flat.y, flat.side_px, flat.side_px};
      const int w = image.width;
      image = CropImage(image, square);
      mask = CropVector(mask, w, square);
      result.tilt_deg = CropVector(result.tilt_deg, w, square);
      *heights = CropHeightMap(*heights, square);
      region = Roi{region.x + flat.x, region.y + flat.y, flat.side_px, flat.side_px};
    }
    timer.Done("height_analysis");
  }
  result.width = image.width;
  result.height = image.height;
  result.region = region;
  if (heights) result.height_nm = heights->height_nm;


  const DistinctColours colours = CompactColours(image, mask);
  result.distinct_colours = colours.count.size();
  if (colours.valid_pixels == 0)
    throw InputError("every pixel is masked (" + MaskSummary(mask) + "); check --shadow-l, --roi and the image");
  timer.Done("colours");

  // Global fits and the search set.
  const TableAxes& ax = table.axes;
  std::optional<std::size_t> d0_index = o.d0_nm ? std::optional<std::size_t>(0) : std::nullopt;
  std::optional<std::size_t> alpha_index = o.roughness ? std::optional<std::size_t>(0) : std::nullopt;
  double gain = o.gain.value_or(1.0);
  const FitSample sample = MakeFitSample(colours, o.fit_sample_pixels, o.seed);
  if (o.mode == InversionMode::kPaper) {
    if (!d0_index) {
      const std::size_t theta0 = NearestIndex(ax.theta_m_deg, 0.0);
      if (std::abs(ax.theta_m_deg[theta0]) > 1e-9)
        throw InputError(o.table_path + ": the paper mode's D0 sweep needs theta_m = 0 on the table's axis (nearest: " +
                         std::to_string(ax.theta_m_deg[theta0]) + " deg); regenerate with a theta axis through 0");
      result.d0_sweep = SweepD0(table, theta0, sample, o.gain);
      d0_index = result.d0_sweep->best;
      result.d0_at_table_edge = result.d0_sweep->best_at_edge;
      timer.Done("fit_d0_sweep");
    }
    std::optional<double> gain_hint;
    if (result.d0_sweep && !o.gain) gain_hint = result.d0_sweep->gain[*d0_index];
    result.roughness_gain =
        FitRoughnessAndGain(table, *d0_index, sample, alpha_index, o.gain, o.search, gain_hint);
    alpha_index = result.roughness_gain->best_alpha;
    gain = result.roughness_gain->gain;
    timer.Done("fit_roughness_gain");
    if (o.d0_refine && result.d0_sweep) {
      result.d0_refinement = RefineD0(table, *d0_index, *alpha_index, sample, o.gain, result.roughness_gain->gain,
                                      o.search, o.d0_refine_window_nm);
      if (result.d0_refinement->best != *d0_index) {
        d0_index = result.d0_refinement->best;
        result.d0_at_table_edge = result.d0_refinement->best_at_edge;
        // α and the gain again at the refined D0.
        result.roughness_gain = FitRoughnessAndGain(table, *d0_index, sample, o.roughness ? alpha_index : std::nullopt,
                                                    o.gain, o.search, result.roughness_gain->gain);
        alpha_index = result.roughness_gain->best_alpha;
        gain = result.roughness_gain->gain;
      }
      timer.Done("fit_d0_refine");
    }
    result.roughness_at_table_edge = result.roughness_gain->alpha_at_edge;
    result.gain_at_search_bound = !o.gain && result.roughness_gain->gain_at_bound;
    if (o.fit_film_index) {
      // The film index with D0 and g; then the solve runs on the θm column
      // regenerated with the fitted film (node indices refer to it).
      const CieData cie = LoadCieData();
      const FacetFilmModel base = ModelFromTable(table, cie);
      FilmIndexFitOptions fo = o.film_index;
      fo.fixed_gain = o.gain.has_value();
      const double alpha = ax.roughness[*alpha_index];
      result.film_index = FitFilmIndex(base, cie, ax.theta_m_deg, alpha, ax.d0_nm[*d0_index], gain, sample, fo,
                                       o.search);
      table = FilmIndexColumn(base, cie, *result.film_index, ax.theta_m_deg, alpha);
      all_axes = table.axes;
      d0_offset = alpha_offset = 0;
      d0_index = alpha_index = 0;
      gain = result.film_index->gain;
      result.d0_at_table_edge = false;
      timer.Done("fit_film_index");
    }
  }

  if (grain_mode) {
    // α is global and given: at L = 0 the colour is w·XYZ(D) with
    // w = cos^α θm, so α and |θm| are seen only together (α θm² for small
    // θm).  The gain is the edge of its flat valley (GainAtValleyEdge).
    if (!alpha_index && ax.nAlpha() > 1)
      throw InputError("--mode grain: give --roughness (at L = 0 the lobe exponent and |theta_m| are degenerate: "
                       "only cos(theta_m)^alpha is seen), e.g. the paper-mode fit's value");
    if (!alpha_index) alpha_index = 0;
    if (!o.gain) {
      const SliceNodes all_d0 = CollectValidNodes(table, std::nullopt, alpha_index);
      const NodeSearch fit_search(all_d0.lab, all_d0.nodes, o.search);
      const auto objective = [&](double gg) { return MeanBestDeltaE00(sample, gg, fit_search, white); };
      const GainFit valley = FitGain(objective, kGainSearchLo, kGainSearchHi);
      const GainFit edge = GainAtValleyEdge(objective, valley, kGainSearchHi, kGrainGainMargin);
      gain = edge.gain;
      result.gain_at_search_bound = valley.at_bound || edge.at_bound;
      timer.Done("fit_gain");
    }
  }
  const SliceNodes slice = CollectValidNodes(table, d0_index, alpha_index);
  if (slice.nodes.empty())
    throw InputError(o.table_path + ": no valid node in the selected slice; regenerate the table or choose other --d0/--roughness");
  const NodeSearch search(slice.lab, slice.nodes, o.search);
  result.search_points = search.point_count();
  timer.Done("build_index");
  if (o.mode == InversionMode::kFree && !o.gain) {
    const GainFit g =
        FitGain([&](double gg) { return MeanBestDeltaE00(sample, gg, search, white); }, kGainSearchLo, kGainSearchHi);
    gain = g.gain;
    result.gain_at_search_bound = g.at_bound;
    timer.Done("fit_gain");
  }
  result.gain_fit = gain;

  // Per-pixel solve: each distinct colour once (or, without the cache, each
  // pixel), giving one Answer per query; pixels then copy their query's answer.
  const std::size_t n = image.pixel_count();
  std::vector<Vec3> query_lab;
  std::vector<std::uint32_t> pixel_query(n, DistinctColours::kNone);
  std::vector<double> query_weight;  // pixels per query
  if (o.colour_cache) {
    query_lab = DistinctLab(colours, gain, white);
    pixel_query = colours.pixel_colour;
    query_weight.assign(colours.count.begin(), colours.count.end());
  } else {
    for (std::size_t i = 0; i < n; ++i)
      if (colours.pixel_colour[i] != DistinctColours::kNone) {
        pixel_query[i] = static_cast<std::uint32_t>(query_lab.size());
        query_lab.push_back(XyzImageToLab(
            PixelToXyzImage(image.rgb[i * 3], image.rgb[i * 3 + 1], image.rgb[i * 3 + 2], image.max_code()), gain,
            white));
      }
    query_weight.assign(query_lab.size(), 1.0);
  }
  const std::vector<NodeMatch> matches = search.Nearest(query_lab);

  struct Answer {
    float theta_m_deg, thickness_nm, d0_nm, roughness, delta_e00, x, y;  // x, y: CIE 1931 chromaticity
    std::int64_t node;  // in the whole table file, not the slice read
    std::uint8_t mask;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const double L = table.facet_length_nm;
  std::vector<Answer> answers(matches.size());
#pragma omp parallel for schedule(static)
  for (std::size_t q = 0; q < matches.size(); ++q) {
    const NodeMatch& m = matches[q];
    // The query's chromaticity (from its Lab: xy does not depend on the gain).
    const auto xy = XyzToXy(LabToXyz(query_lab[q], white));
    if (m.node == NodeMatch::kNone || (o.max_de && m.delta_e00 > *o.max_de)) {
      answers[q] = Answer{nan, nan, nan, nan, nan, static_cast<float>(xy[0]), static_cast<float>(xy[1]), -1,
                          kMaskBeyondMaxDe};
      continue;
    }
    const auto [id, it, ia] = table.Coords(m.node);
    const double theta = ax.theta_m_deg[it], d0 = ax.d0_nm[id];
    answers[q] = Answer{static_cast<float>(theta),
                        static_cast<float>(LocalThicknessNm(d0, DegToRad(theta), L)),
                        static_cast<float>(d0),
                        static_cast<float>(ax.roughness[ia]),
                        static_cast<float>(m.delta_e00),
                        static_cast<float>(xy[0]),
                        static_cast<float>(xy[1]),
                        static_cast<std::int64_t>(((id + d0_offset) * all_axes.nTheta() + it) * all_axes.nAlpha() +
                                                  (ia + alpha_offset)),
                        kMaskValid};
  }
  timer.Done("solve_pixels");

  // Continuous refinement (invert/refine.h): θm in paper mode, D0 and θm
  // jointly in free mode (grain mode refines per grain, below).
  std::optional<FacetFilmModel> model;
  if (o.refine) model.emplace(ModelFromTable(table, LoadCieData()));
  if (o.refine && !grain_mode) {
    const bool free_d0 = o.mode == InversionMode::kFree;
    std::size_t improved = 0, tried = 0;
#pragma omp parallel for schedule(dynamic, 64) reduction(+ : improved, tried)
    for (std::size_t q = 0; q < matches.size(); ++q) {
      if (answers[q].mask != kMaskValid) continue;
      const auto [id, it, ia] = table.Coords(matches[q].node);
      const RefineBox box = NeighbourBox(table, id, it, ia, free_d0);
      const RefinedAnswer r =
          RefineInBox(*model, box, ax.d0_nm[id], ax.theta_m_deg[it], matches[q].delta_e00, query_lab[q]);
      ++tried;
      if (!r.improved) continue;
      ++improved;
      answers[q].theta_m_deg = static_cast<float>(r.theta_m_deg);
      answers[q].d0_nm = static_cast<float>(r.d0_nm);
      answers[q].thickness_nm = static_cast<float>(LocalThicknessNm(r.d0_nm, DegToRad(r.theta_m_deg), L));
      answers[q].delta_e00 = static_cast<float>(r.delta_e00);
    }
    result.refined_colours = improved;
    result.refine_queries = tried;
    timer.Done("refine");
  }

  // Interference-order check (see InversionOptions::order_check).
  double max_film_n = 0;
  for (double nf : table.film.n) max_film_n = std::max(max_film_n, nf);
  result.order_period_nm = max_film_n > 0 ? 550.0 / (2.0 * max_film_n) : 0;
  result.order_gap_nm = result.order_period_nm / 2;
  double d_min = std::numeric_limits<double>::infinity(), d_max = -d_min;
  for (std::uint32_t node : slice.nodes) {
    const auto [id, it, ia] = table.Coords(node);
    (void)ia;
    const double d = LocalThicknessNm(ax.d0_nm[id], DegToRad(ax.theta_m_deg[it]), table.facet_length_nm);
    d_min = std::min(d_min, d);
    d_max = std::max(d_max, d);
  }
  result.order_checked = o.order_check == InversionOptions::OrderCheck::kOn ||
                         (o.order_check == InversionOptions::OrderCheck::kAuto && !grain_mode &&
                          result.order_period_nm > 0 && d_max - d_min > 2 * result.order_period_nm);
  // The order check and the ambiguity search share one finder (exact over
  // small slices, kd-tree candidates over large ones).
  const std::size_t finder_candidates = std::max(o.order_candidates, o.ambiguity_candidates);
  const AlternativeFinder finder(table, slice, search, finder_candidates);
  double theta_step = 0;
  for (std::size_t i = 1; i < ax.nTheta(); ++i)
    theta_step = std::max(theta_step, ax.theta_m_deg[i] - ax.theta_m_deg[i - 1]);
  result.ambiguity_checked = o.ambiguity;
  result.ambiguity_exact = finder.exact();
  result.ambiguity_hood = Neighbourhood{result.order_gap_nm, std::max(o.ambiguity_theta_deg, theta_step)};
  const Neighbourhood order_hood{result.order_gap_nm, std::numeric_limits<double>::infinity()};
  std::vector<float> query_order_gap(matches.size(), nan);
  struct QueryAlternative {
    float gap_de00, theta_m_deg, thickness_nm;
  };
  std::vector<QueryAlternative> query_alternative(matches.size(), QueryAlternative{nan, nan, nan});
  if (result.order_checked || result.ambiguity_checked) {
#pragma omp parallel for schedule(dynamic, 64)
    for (std::size_t q = 0; q < matches.size(); ++q) {
      const Answer& a = answers[q];
      if (a.mask != kMaskValid) continue;
      if (result.order_checked) {
        const Alternative alt = finder.Find(query_lab[q], a.theta_m_deg, a.thickness_nm, order_hood);
        if (alt.node != NodeMatch::kNone) query_order_gap[q] = static_cast<float>(alt.delta_e00 - a.delta_e00);
      }
      if (result.ambiguity_checked) {
        const Alternative alt = finder.Find(query_lab[q], a.theta_m_deg, a.thickness_nm, result.ambiguity_hood);
        if (alt.node != NodeMatch::kNone)
          query_alternative[q] = QueryAlternative{static_cast<float>(alt.delta_e00 - a.delta_e00),
                                                  static_cast<float>(alt.theta_m_deg),
                                                  static_cast<float>(alt.thickness_nm)};
      }
    }
    timer.Done("ambiguity");
  }

  // Grain mode: grains from the per-pixel estimates, one thickness each.
  if (grain_mode) {
    std::vector<float> estimate(n, nan);
    for (std::size_t i = 0; i < n; ++i)
      if (pixel_query[i] != DistinctColours::kNone && answers[pixel_query[i]].mask == kMaskValid)
        estimate[i] = answers[pixel_query[i]].thickness_nm;
    GrainFitOptions go;
    go.grouping = o.grain_grouping;
    go.window_nm = o.grain_window_nm;
    go.refine = o.refine;
    go.ambiguity = o.ambiguity;
    go.ambiguity_hood = result.ambiguity_hood;
    result.grains = FitGrains(table, image.width, image.height, pixel_query, query_lab, estimate, alpha_index, go,
                              o.search, model ? &*model : nullptr);
    timer.Done("grains");
  }

  // Maps: every pixel copies its answer.
  // The NaN fills are memory-bound and independent: one thread each.
#pragma omp parallel sections
  {
#pragma omp section
    result.theta_m_deg.assign(n, nan);
#pragma omp section
    result.thickness_nm.assign(n, nan);
#pragma omp section
    result.d0_nm.assign(n, nan);
#pragma omp section
    result.roughness.assign(n, nan);
#pragma omp section
    result.delta_e00.assign(n, nan);
#pragma omp section
    result.node_index.assign(n, -1);
#pragma omp section
    result.pixel_xy.assign(2 * n, nan);  // NaN for masked pixels
  }
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    if (pixel_query[i] == DistinctColours::kNone) continue;
    const Answer& a = answers[pixel_query[i]];
    result.pixel_xy[2 * i] = a.x;
    result.pixel_xy[2 * i + 1] = a.y;
    mask[i] = a.mask;
    result.theta_m_deg[i] = a.theta_m_deg;
    result.thickness_nm[i] = a.thickness_nm;
    result.d0_nm[i] = a.d0_nm;
    result.roughness[i] = a.roughness;
    result.delta_e00[i] = a.delta_e00;
    result.node_index[i] = a.node;
  }
  if (result.order_checked) {
    result.order_ambiguous.assign(n, 0);
    result.order_gap_de00.assign(n, nan);
    for (std::size_t i = 0; i < n; ++i) {
      if (pixel_query[i] == DistinctColours::kNone || answers[pixel_query[i]].mask != kMaskValid) continue;
      const float gap = query_order_gap[pixel_query[i]];
      result.order_gap_de00[i] = gap;
      if (gap <= o.order_de) {  // false for NaN (no other order among the candidates)
        result.order_ambiguous[i] = 1;
        ++result.order_ambiguous_pixels;
      }
    }
  }
  if (result.ambiguity_checked) {
    result.ambiguity_gap_de00.assign(n, nan);
    result.alternative_theta_m_deg.assign(n, nan);
    result.alternative_thickness_nm.assign(n, nan);
    for (std::size_t i = 0; i < n; ++i) {
      if (pixel_query[i] == DistinctColours::kNone || answers[pixel_query[i]].mask != kMaskValid) continue;
      const QueryAlternative& alt = query_alternative[pixel_query[i]];
      result.ambiguity_gap_de00[i] = alt.gap_de00;
      result.alternative_theta_m_deg[i] = alt.theta_m_deg;
      result.alternative_thickness_nm[i] = alt.thickness_nm;
      if (alt.gap_de00 <= o.ambiguity_de) {  // false for NaN (no alternative)
        mask[i] = kMaskAmbiguous;
        ++result.ambiguous_pixels;
      }
    }
  }
  if (result.grains) {
    // Grain pixels: the grain's thickness, their own θm and α at it.
    for (std::size_t i = 0; i < n; ++i) {
      const GrainPixelAnswer& a = result.grains->pixel[i];
      if (a.node == NodeMatch::kNone) continue;
      ++result.pixels_in_grains;
      const auto [id, it, ia] = table.Coords(a.node);
      result.theta_m_deg[i] = a.theta_m_deg;
      result.d0_nm[i] = a.d0_nm;
      result.thickness_nm[i] = static_cast<float>(LocalThicknessNm(a.d0_nm, DegToRad(a.theta_m_deg), L));
      result.roughness[i] = a.roughness;
      result.delta_e00[i] = a.delta_e00;
      result.node_index[i] = static_cast<std::int64_t>(((id + d0_offset) * all_axes.nTheta() + it) * all_axes.nAlpha() +
                                                       (ia + alpha_offset));
      if (result.ambiguity_checked) {
        if (mask[i] == kMaskAmbiguous) --result.ambiguous_pixels;
        mask[i] = kMaskValid;
        result.ambiguity_gap_de00[i] = a.gap_de00;
        result.alternative_theta_m_deg[i] = a.alternative_theta_m_deg;
        result.alternative_thickness_nm[i] = a.alternative_thickness_nm;
        if (a.gap_de00 <= o.ambiguity_de) {
          mask[i] = kMaskAmbiguous;
          ++result.ambiguous_pixels;
        }
      }
    }
  }
  std::size_t code_count[kMaskCount] = {};
  for (std::uint8_t m : mask) ++code_count[m < kMaskCount ? m : 0];
  for (std::uint8_t c = 1; c < kMaskCount; ++c) result.masked_by_reason[MaskCodeName(c)] = code_count[c];
  result.mask = std::move(mask);
  // Mean and median residual over valid pixels, from the answers weighted by
  // their pixel counts (no pass over the pixels).
  // (Grain mode: pixels of one colour differ by grain, so from the pixel map.)
  std::vector<std::pair<double, double>> residual_weight;  // (ΔE00, pixels)
  double sum = 0, pixels = 0;
  if (result.grains) {
    for (std::size_t i = 0; i < n; ++i)
      if (HasAnswer(result.mask[i])) residual_weight.emplace_back(result.delta_e00[i], 1.0);
  } else {
    for (std::size_t q = 0; q < answers.size(); ++q)
      if (answers[q].mask == kMaskValid) residual_weight.emplace_back(answers[q].delta_e00, query_weight[q]);
  }
  for (const auto& [de, w] : residual_weight) {
    sum += de * w;
    pixels += w;
  }
  result.valid_pixels = static_cast<std::size_t>(pixels);
  if (residual_weight.empty())
    throw InputError("every pixel is masked (" + MaskSummary(result.mask) + "); check --max-de");
  result.mean_delta_e00 = sum / pixels;
  std::sort(residual_weight.begin(), residual_weight.end());
  // The residual at 0-based rank floor(N/2) of the sorted valid pixels (the
  // upper median for even N).
  const double half = std::floor(pixels / 2);
  double seen = 0;
  for (const auto& [de, w] : residual_weight) {
    seen += w;
    if (seen > half) {
      result.median_delta_e00 = de;
      break;
    }
  }
  if (!o.truth_path.empty())
    result.truth = CompareWithTruth(o.truth_path, full_width, full_height, image, result, white);
  if (d0_index) result.d0_fit_nm = ax.d0_nm[*d0_index];
  if (alpha_index) result.roughness_fit = ax.roughness[*alpha_index];
  timer.Done("maps");
  return result;
}

}  // namespace filmcolor
