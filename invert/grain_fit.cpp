#include "invert/grain_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "common/core/raster.h"
#include "common/core/errors.h"
#include "common/table/axis_lookup.h"
#include "invert/golden_section.h"
#include "common/core/units.h"
#include "invert/camera.h"
#include "invert/global_fit.h"
#include "invert/refine.h"
#include "invert/quantities.h"

namespace filmcolor {
namespace {

// One grain's distinct colours (queries) and their pixel counts.
struct GrainColours {
  std::vector<std::uint32_t> query;
  std::vector<double> weight;
};

GrainColours ColoursOf(std::vector<std::uint32_t> queries) {
  std::sort(queries.begin(), queries.end());
  GrainColours c;
  for (std::uint32_t q : queries) {
    if (!c.query.empty() && c.query.back() == q) {
      c.weight.back() += 1;
    } else {
      c.query.push_back(q);
      c.weight.push_back(1);
    }
  }
  return c;
}

// The pixels of each grain, grain-major (CSR): grain g holds
// members[offsets[g] .. offsets[g + 1]), in raster order.
struct GrainMembers {
  std::vector<std::size_t> offsets;
  std::vector<std::uint32_t> members;
};

GrainMembers MembersOf(const GrainMap& map, std::size_t n_grains) {
  GrainMembers m;
  m.offsets.assign(n_grains + 1, 0);
  for (std::int32_t g : map.grain_id)
    if (g >= 0) ++m.offsets[static_cast<std::size_t>(g) + 1];
  for (std::size_t g = 0; g < n_grains; ++g) m.offsets[g + 1] += m.offsets[g];
  m.members.resize(m.offsets.back());
  std::vector<std::size_t> fill(m.offsets.begin(), m.offsets.end() - 1);
  for (std::size_t i = 0; i < map.grain_id.size(); ++i)
    if (map.grain_id[i] >= 0)
      m.members[fill[static_cast<std::size_t>(map.grain_id[i])]++] = static_cast<std::uint32_t>(i);
  return m;
}

// One kd-tree (and alternative finder) per D0 slice of the table.
struct SliceSearches {
  std::vector<SliceNodes> slices;
  std::vector<std::unique_ptr<NodeSearch>> searches;
  std::vector<std::unique_ptr<AlternativeFinder>> finders;  // with ambiguity only
};

SliceSearches SearchesPerD0(const Table& table, std::optional<std::size_t> alpha_index, const GrainFitOptions& options,
                            const SearchOptions& search) {
  const std::size_t nD0 = table.axes.nD0();
  SliceSearches s;
  s.slices.resize(nD0);
  s.searches.resize(nD0);
  s.finders.resize(nD0);
  for (std::size_t id = 0; id < nD0; ++id) {
    s.slices[id] = CollectValidNodes(table, id, alpha_index);
    s.searches[id] = std::make_unique<NodeSearch>(s.slices[id].lab, s.slices[id].nodes, search);
    if (options.ambiguity)
      s.finders[id] = std::make_unique<AlternativeFinder>(table, s.slices[id], *s.searches[id], 64);
  }
  return s;
}

// Step 3 for one grain: the table D0 minimising the summed (pixel-weighted)
// ΔE00 of its colours, each at its best θm node in that D0 slice.  The D0
// nodes tried are within [lo − window, hi + window] of the grain's per-pixel
// estimates (at least the nearest).  summed_delta_e00 = inf: no valid node
// at any tried D0.
struct GrainD0Choice {
  std::size_t d0_index = 0;
  double summed_delta_e00 = std::numeric_limits<double>::infinity();
  std::vector<NodeMatch> matches;  // per colour
};

GrainD0Choice ChooseGrainD0(const TableAxes& ax, const SliceSearches& s, const GrainColours& colours,
                            const std::vector<Vec3>& query_lab, double lo, double hi, double window_nm) {
  std::vector<std::size_t> tried;
  for (std::size_t id = 0; id < ax.nD0(); ++id)
    if (ax.d0_nm[id] >= lo - window_nm && ax.d0_nm[id] <= hi + window_nm) tried.push_back(id);
  if (tried.empty()) tried.push_back(NearestIndex(ax.d0_nm, 0.5 * (lo + hi)));
  GrainD0Choice best;
  best.d0_index = tried.front();
  std::vector<NodeMatch> matches(colours.query.size());
  for (std::size_t id : tried) {
    double sum = 0;
    for (std::size_t c = 0; c < colours.query.size() && sum < best.summed_delta_e00; ++c) {
      matches[c] = s.searches[id]->Nearest(query_lab[colours.query[c]]);
      sum += matches[c].node == NodeMatch::kNone ? std::numeric_limits<double>::infinity()
                                                 : colours.weight[c] * matches[c].delta_e00;
    }
    if (sum < best.summed_delta_e00) {
      best.summed_delta_e00 = sum;
      best.d0_index = id;
      best.matches = matches;
    }
  }
  return best;
}

// A grain's answer: its thickness, and per colour θm and ΔE00.
struct GrainAnswer {
  double thickness_nm = 0, summed_delta_e00 = 0;
  std::vector<double> theta_m_deg, delta_e00;  // per colour
};

// --refine for one grain (grain_fit.h): the thickness by golden section on
// [D0_{i−1}, D0_{i+1}] with every colour's node θm and α held, then each
// colour's θm at that thickness.  Replaces `answer` and returns true only
// when the summed ΔE00 does not rise.
bool RefineGrain(const Table& table, const FacetFilmModel& model, const GrainColours& colours,
                 const std::vector<Vec3>& query_lab, const GrainD0Choice& choice, GrainAnswer& answer) {
  const TableAxes& ax = table.axes;
  const std::size_t best_id = choice.d0_index;
  std::vector<double> scratch;
  const auto alpha_of = [&](std::size_t c) { return ax.roughness[table.Coords(choice.matches[c].node).iAlpha]; };
  const auto summed = [&](double d0) {
    double s = 0;
    for (std::size_t c = 0; c < colours.query.size(); ++c)
      s += colours.weight[c] * ModelDeltaE00(model, d0, answer.theta_m_deg[c], alpha_of(c),
                                             query_lab[colours.query[c]], scratch);
    return s;
  };
  const double d_lo = best_id > 0 ? ax.d0_nm[best_id - 1] : ax.d0_nm[best_id];
  const double d_hi = best_id + 1 < ax.nD0() ? ax.d0_nm[best_id + 1] : ax.d0_nm[best_id];
  const double d0 = d_hi > d_lo ? GoldenSectionMinimum(summed, d_lo, d_hi, 1e-3) : answer.thickness_nm;
  std::vector<double> theta_r(answer.theta_m_deg), de_r(answer.delta_e00);
  double sum_r = 0;
  for (std::size_t c = 0; c < colours.query.size(); ++c) {
    const auto [id, it, ia] = table.Coords(choice.matches[c].node);
    (void)id;
    RefineBox box = NeighbourBox(table, best_id, it, ia, false);
    box.d0_lo_nm = box.d0_hi_nm = d0;
    const Vec3& lab = query_lab[colours.query[c]];
    const double start = ModelDeltaE00(model, d0, answer.theta_m_deg[c], box.alpha, lab, scratch);
    const RefinedAnswer r = RefineInBox(model, box, d0, answer.theta_m_deg[c], start, lab);
    theta_r[c] = r.theta_m_deg;
    de_r[c] = r.delta_e00;
    sum_r += colours.weight[c] * r.delta_e00;
  }
  if (!(sum_r <= answer.summed_delta_e00)) return false;  // never worse than the grain's node answer
  answer.thickness_nm = d0;
  answer.theta_m_deg = theta_r;
  answer.delta_e00 = de_r;
  answer.summed_delta_e00 = sum_r;
  return true;
}

// Step 4 for one grain: each colour's answer, with the ambiguity search in
// the grain's D0 slice.
std::vector<GrainPixelAnswer> ColourAnswers(const Table& table, const SliceSearches& s, const GrainColours& colours,
                                            const std::vector<Vec3>& query_lab, const GrainD0Choice& choice,
                                            const GrainAnswer& answer, const GrainFitOptions& options) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<GrainPixelAnswer> out(colours.query.size());
  for (std::size_t c = 0; c < colours.query.size(); ++c) {
    const std::size_t ia = table.Coords(choice.matches[c].node).iAlpha;
    const double theta = answer.theta_m_deg[c];
    GrainPixelAnswer& a = out[c];
    a = GrainPixelAnswer{choice.matches[c].node, static_cast<float>(theta), static_cast<float>(answer.thickness_nm),
                         static_cast<float>(table.axes.roughness[ia]), static_cast<float>(answer.delta_e00[c]),
                         nan, nan, nan, nan};
    if (!options.ambiguity) continue;
    const Alternative alt =
        s.finders[choice.d0_index]->Find(query_lab[colours.query[c]], theta,
                                         LocalThicknessNm(answer.thickness_nm, DegToRad(theta), table.facet_length_nm),
                                         options.ambiguity_hood);
    if (alt.node != NodeMatch::kNone) {
      a.gap_de00 = static_cast<float>(alt.delta_e00 - answer.delta_e00[c]);
      a.alternative_theta_m_deg = static_cast<float>(alt.theta_m_deg);
      a.alternative_thickness_nm = static_cast<float>(alt.thickness_nm);
      a.alternative_d0_nm = static_cast<float>(alt.d0_nm);
    }
  }
  return out;
}

}  // namespace

GrainFit FitGrains(const Table& table, int width, int height, const std::vector<std::uint32_t>& pixel_query,
                   const std::vector<Vec3>& query_lab, const std::vector<float>& estimate_nm,
                   std::optional<std::size_t> alpha_index,
                   const GrainFitOptions& options, const SearchOptions& search, const FacetFilmModel* model) {
  FILMCOLOR_CHECK(!options.refine || model != nullptr);
  if (!(options.window_nm >= 0) || !std::isfinite(options.window_nm))
    throw QuantityError(inversion_quantity::kGrainWindow, "expected a finite thickness >= 0 nm");
  GrainFit fit;
  fit.map = GroupGrains(width, height, estimate_nm, options.grouping);
  const std::size_t n_grains = fit.map.grains();
  const std::size_t n = PixelCount(width, height);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  fit.pixel.assign(n, GrainPixelAnswer{NodeMatch::kNone, nan, nan, nan, nan, nan, nan, nan, nan});
  fit.thickness_nm.assign(n_grains, std::numeric_limits<double>::quiet_NaN());
  fit.mean_delta_e00.assign(n_grains, std::numeric_limits<double>::quiet_NaN());
  fit.d0_index.assign(n_grains, 0);
  if (n_grains == 0) return fit;

  const GrainMembers grains = MembersOf(fit.map, n_grains);
  const SliceSearches slices = SearchesPerD0(table, alpha_index, options, search);
  const TableAxes& ax = table.axes;
  std::size_t refined = 0;

#pragma omp parallel for schedule(dynamic, 16) reduction(+ : refined)
  for (std::size_t g = 0; g < n_grains; ++g) {
    // The grain's distinct colours and the range of its per-pixel estimates.
    std::vector<std::uint32_t> queries;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t k = grains.offsets[g]; k < grains.offsets[g + 1]; ++k) {
      const std::uint32_t i = grains.members[k];
      queries.push_back(pixel_query[i]);
      lo = std::min(lo, static_cast<double>(estimate_nm[i]));
      hi = std::max(hi, static_cast<double>(estimate_nm[i]));
    }
    const GrainColours colours = ColoursOf(std::move(queries));
    const GrainD0Choice choice = ChooseGrainD0(ax, slices, colours, query_lab, lo, hi, options.window_nm);
    if (!std::isfinite(choice.summed_delta_e00)) continue;  // no valid node at any tried D0: pixels keep estimates
    // Per colour: θm and ΔE00 of the node, refined if asked.
    GrainAnswer answer;
    answer.thickness_nm = ax.d0_nm[choice.d0_index];
    answer.summed_delta_e00 = choice.summed_delta_e00;
    for (std::size_t c = 0; c < colours.query.size(); ++c) {
      answer.theta_m_deg.push_back(ax.theta_m_deg[table.Coords(choice.matches[c].node).iTheta]);
      answer.delta_e00.push_back(choice.matches[c].delta_e00);
    }
    if (options.refine && RefineGrain(table, *model, colours, query_lab, choice, answer)) ++refined;
    const std::vector<GrainPixelAnswer> by_colour =
        ColourAnswers(table, slices, colours, query_lab, choice, answer, options);
    for (std::size_t k = grains.offsets[g]; k < grains.offsets[g + 1]; ++k) {
      const std::uint32_t q = pixel_query[grains.members[k]];
      const std::size_t c = static_cast<std::size_t>(
          std::lower_bound(colours.query.begin(), colours.query.end(), q) - colours.query.begin());
      fit.pixel[grains.members[k]] = by_colour[c];
    }
    fit.thickness_nm[g] = answer.thickness_nm;
    fit.d0_index[g] = static_cast<std::uint32_t>(choice.d0_index);
    fit.mean_delta_e00[g] = answer.summed_delta_e00 / static_cast<double>(grains.offsets[g + 1] - grains.offsets[g]);
  }
  fit.refined_grains = refined;
  return fit;
}

}  // namespace filmcolor
