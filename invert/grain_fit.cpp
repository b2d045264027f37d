#include "invert/grain_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "common/core/errors.h"
#include "invert/golden_section.h"
#include "common/core/units.h"
#include "invert/camera.h"
#include "invert/global_fit.h"
#include "invert/refine.h"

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

}  // namespace

GrainFit FitGrains(const Table& table, int width, int height, const std::vector<std::uint32_t>& pixel_query,
                   const std::vector<Vec3>& query_lab, const std::vector<float>& estimate_nm,
                   std::optional<std::size_t> alpha_index,
                   const GrainFitOptions& options, const SearchOptions& search, const FacetFilmModel* model) {
  FILMCOLOR_CHECK(!options.refine || model != nullptr);
  if (!(options.window_nm >= 0) || !std::isfinite(options.window_nm))
    throw InputError("--grain-window: expected a finite thickness >= 0 nm");
  GrainFit fit;
  fit.map = GroupGrains(width, height, estimate_nm, options.grouping);
  const std::size_t n_grains = fit.map.grains();
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  fit.pixel.assign(n, GrainPixelAnswer{NodeMatch::kNone, nan, nan, nan, nan, nan, nan, nan, nan});
  fit.thickness_nm.assign(n_grains, std::numeric_limits<double>::quiet_NaN());
  fit.mean_delta_e00.assign(n_grains, std::numeric_limits<double>::quiet_NaN());
  fit.d0_index.assign(n_grains, 0);
  if (n_grains == 0) return fit;

  // Pixels of each grain (CSR).
  std::vector<std::size_t> offsets(n_grains + 1, 0);
  for (std::int32_t g : fit.map.grain_id)
    if (g >= 0) ++offsets[static_cast<std::size_t>(g) + 1];
  for (std::size_t g = 0; g < n_grains; ++g) offsets[g + 1] += offsets[g];
  std::vector<std::uint32_t> members(offsets.back());
  {
    std::vector<std::size_t> fill(offsets.begin(), offsets.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      if (fit.map.grain_id[i] >= 0)
        members[fill[static_cast<std::size_t>(fit.map.grain_id[i])]++] = static_cast<std::uint32_t>(i);
  }

  // One kd-tree (and alternative finder) per D0 slice.
  const TableAxes& ax = table.axes;
  std::vector<SliceNodes> slices(ax.nD0());
  std::vector<std::unique_ptr<NodeSearch>> searches(ax.nD0());
  std::vector<std::unique_ptr<AlternativeFinder>> finders(ax.nD0());
  for (std::size_t id = 0; id < ax.nD0(); ++id) {
    slices[id] = CollectValidNodes(table, id, alpha_index);
    searches[id] = std::make_unique<NodeSearch>(slices[id].lab, slices[id].nodes, search);
    if (options.ambiguity)
      finders[id] = std::make_unique<AlternativeFinder>(table, slices[id], *searches[id], 64);
  }
  const double L = table.facet_length_nm;
  std::size_t refined = 0;

#pragma omp parallel for schedule(dynamic, 16) reduction(+ : refined)
  for (std::size_t g = 0; g < n_grains; ++g) {
    std::vector<std::uint32_t> queries;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t k = offsets[g]; k < offsets[g + 1]; ++k) {
      queries.push_back(pixel_query[members[k]]);
      lo = std::min(lo, static_cast<double>(estimate_nm[members[k]]));
      hi = std::max(hi, static_cast<double>(estimate_nm[members[k]]));
    }
    const GrainColours colours = ColoursOf(std::move(queries));
    // The D0 nodes tried: within the estimates' range ± window (at least the nearest).
    std::vector<std::size_t> tried;
    for (std::size_t id = 0; id < ax.nD0(); ++id)
      if (ax.d0_nm[id] >= lo - options.window_nm && ax.d0_nm[id] <= hi + options.window_nm) tried.push_back(id);
    if (tried.empty()) {
      std::size_t nearest = 0;
      for (std::size_t id = 1; id < ax.nD0(); ++id)
        if (std::abs(ax.d0_nm[id] - 0.5 * (lo + hi)) < std::abs(ax.d0_nm[nearest] - 0.5 * (lo + hi))) nearest = id;
      tried.push_back(nearest);
    }
    double best_sum = std::numeric_limits<double>::infinity();
    std::size_t best_id = tried.front();
    std::vector<NodeMatch> best_matches, matches(colours.query.size());
    for (std::size_t id : tried) {
      double sum = 0;
      for (std::size_t c = 0; c < colours.query.size() && sum < best_sum; ++c) {
        matches[c] = searches[id]->Nearest(query_lab[colours.query[c]]);
        sum += matches[c].node == NodeMatch::kNone ? std::numeric_limits<double>::infinity()
                                                   : colours.weight[c] * matches[c].delta_e00;
      }
      if (sum < best_sum) {
        best_sum = sum;
        best_id = id;
        best_matches = matches;
      }
    }
    if (!std::isfinite(best_sum)) continue;  // no valid node at any tried D0: the pixels keep their estimates
    // Per colour: θm, α, ΔE00 (node values, refined below).
    double thickness = ax.d0_nm[best_id];
    std::vector<double> theta(colours.query.size()), de(colours.query.size());
    for (std::size_t c = 0; c < colours.query.size(); ++c) {
      theta[c] = ax.theta_m_deg[table.Coords(best_matches[c].node).iTheta];
      de[c] = best_matches[c].delta_e00;
    }
    if (options.refine) {
      std::vector<double> scratch;
      const auto alpha_of = [&](std::size_t c) { return ax.roughness[table.Coords(best_matches[c].node).iAlpha]; };
      const auto summed = [&](double d0) {
        double s = 0;
        for (std::size_t c = 0; c < colours.query.size(); ++c)
          s += colours.weight[c] * ModelDeltaE00(*model, d0, theta[c], alpha_of(c), query_lab[colours.query[c]],
                                                 scratch);
        return s;
      };
      const double d_lo = best_id > 0 ? ax.d0_nm[best_id - 1] : ax.d0_nm[best_id];
      const double d_hi = best_id + 1 < ax.nD0() ? ax.d0_nm[best_id + 1] : ax.d0_nm[best_id];
      const double d0 = d_hi > d_lo ? GoldenSectionMinimum(summed, d_lo, d_hi, 1e-3) : thickness;
      std::vector<double> theta_r(theta), de_r(de);
      double sum_r = 0;
      for (std::size_t c = 0; c < colours.query.size(); ++c) {
        const auto [id, it, ia] = table.Coords(best_matches[c].node);
        (void)id;
        RefineBox box = NeighbourBox(table, best_id, it, ia, false);
        box.d0_lo_nm = box.d0_hi_nm = d0;
        const Vec3& lab = query_lab[colours.query[c]];
        const double start = ModelDeltaE00(*model, d0, theta[c], box.alpha, lab, scratch);
        const RefinedAnswer r = RefineInBox(*model, box, d0, theta[c], start, lab);
        theta_r[c] = r.theta_m_deg;
        de_r[c] = r.delta_e00;
        sum_r += colours.weight[c] * r.delta_e00;
      }
      if (sum_r <= best_sum) {  // never worse than the grain's node answer
        thickness = d0;
        theta = theta_r;
        de = de_r;
        best_sum = sum_r;
        ++refined;
      }
    }
    // Ambiguity within the grain's D0 slice, then the pixels' answers.
    std::vector<GrainPixelAnswer> answer(colours.query.size());
    for (std::size_t c = 0; c < colours.query.size(); ++c) {
      const auto [id, it, ia] = table.Coords(best_matches[c].node);
      (void)id;
      (void)it;
      GrainPixelAnswer& a = answer[c];
      a = GrainPixelAnswer{best_matches[c].node, static_cast<float>(theta[c]), static_cast<float>(thickness),
                           static_cast<float>(ax.roughness[ia]), static_cast<float>(de[c]), nan, nan, nan, nan};
      if (options.ambiguity) {
        const Alternative alt = finders[best_id]->Find(query_lab[colours.query[c]], theta[c],
                                                       LocalThicknessNm(thickness, DegToRad(theta[c]), L),
                                                       options.ambiguity_hood);
        if (alt.node != NodeMatch::kNone) {
          a.gap_de00 = static_cast<float>(alt.delta_e00 - de[c]);
          a.alternative_theta_m_deg = static_cast<float>(alt.theta_m_deg);
          a.alternative_thickness_nm = static_cast<float>(alt.thickness_nm);
          a.alternative_d0_nm = static_cast<float>(alt.d0_nm);
        }
      }
    }
    for (std::size_t k = offsets[g]; k < offsets[g + 1]; ++k) {
      const std::uint32_t q = pixel_query[members[k]];
      const std::size_t c = static_cast<std::size_t>(
          std::lower_bound(colours.query.begin(), colours.query.end(), q) - colours.query.begin());
      fit.pixel[members[k]] = answer[c];
    }
    fit.thickness_nm[g] = thickness;
    fit.d0_index[g] = static_cast<std::uint32_t>(best_id);
    fit.mean_delta_e00[g] = best_sum / static_cast<double>(offsets[g + 1] - offsets[g]);
  }
  fit.refined_grains = refined;
  return fit;
}

}  // namespace filmcolor
