#include "invert/global_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <unordered_map>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "invert/golden_section.h"

namespace filmcolor {
namespace {

Vec3 NodeLab(const Table& t, std::size_t node) {
  return {t.lab[node * 3], t.lab[node * 3 + 1], t.lab[node * 3 + 2]};
}

Vec3 TableWhite(const Table& t) { return {t.white_xyz[0], t.white_xyz[1], t.white_xyz[2]}; }

double WeightedMeanDeltaE00ToColour(const FitSample& sample, double gain, const Vec3& lab, const Vec3& white) {
  double sum = 0, wsum = 0;
  for (std::size_t i = 0; i < sample.xyz_image.size(); ++i) {
    sum += sample.weight[i] * DeltaE2000(XyzImageToLab(sample.xyz_image[i], gain, white), lab);
    wsum += sample.weight[i];
  }
  return wsum > 0 ? sum / wsum : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

std::vector<char> ChannelClippedAtZero(const DistinctColours& colours) {
  std::vector<char> clipped(colours.rgb.size(), 0);
  for (std::size_t c = 0; c < colours.rgb.size(); ++c) {
    const auto& rgb = colours.rgb[c];
    clipped[c] = rgb[0] == 0 || rgb[1] == 0 || rgb[2] == 0;
  }
  return clipped;
}

int FitTileSidePx(int width, int height) {
  const double side = std::sqrt(static_cast<double>(width) * static_cast<double>(height) / 64.0);
  return std::clamp(static_cast<int>(std::floor(side)), 8, 64);
}

FitSample MakeFitSample(const DistinctColours& colours, std::size_t max_pixels, std::uint64_t seed,
                        const std::vector<char>& excluded, int width) {
  FILMCOLOR_CHECK(excluded.empty() || excluded.size() == colours.count.size());
  FILMCOLOR_CHECK(width >= 0);
  const auto count = [&](std::size_t c) -> std::uint64_t { return excluded.empty() || !excluded[c] ? colours.count[c] : 0; };
  std::uint64_t usable = 0;
  for (std::size_t c = 0; c < colours.count.size(); ++c) usable += count(c);
  FitSample s;
  s.max_code = colours.max_code;
  std::unordered_map<std::uint32_t, std::size_t> slot;
  auto add = [&](std::uint32_t colour, double w) {
    auto [it, inserted] = slot.emplace(colour, s.xyz_image.size());
    if (inserted) {
      s.xyz_image.push_back(colours.xyz_image[colour]);
      s.weight.push_back(0);
      if (colour < colours.rgb.size()) s.codes.push_back(colours.rgb[colour]);
      if (!colours.correction_of.empty()) s.corrections.push_back(colours.CorrectionOf(colour));
    }
    s.weight[it->second] += w;
    return static_cast<std::uint32_t>(it->second);
  };
  // Tiles: the drawn pixels' (slot, tile) counts, merged.
  const bool with_tiles = width > 0 && !colours.pixel_colour.empty();
  const std::size_t n_pixels = colours.pixel_colour.size();
  const int height = with_tiles ? static_cast<int>(n_pixels / static_cast<std::size_t>(width)) : 0;
  const int side = with_tiles ? FitTileSidePx(width, height) : 1;
  const std::uint32_t tiles_x = with_tiles ? static_cast<std::uint32_t>((width + side - 1) / side) : 0;
  std::unordered_map<std::uint64_t, std::size_t> tile_slot;
  const auto add_tile = [&](std::uint32_t colour_slot, std::size_t pixel) {
    const auto x = static_cast<std::uint32_t>(pixel % static_cast<std::size_t>(width)) / static_cast<std::uint32_t>(side);
    const auto y = static_cast<std::uint32_t>(pixel / static_cast<std::size_t>(width)) / static_cast<std::uint32_t>(side);
    const std::uint32_t tile = y * tiles_x + x;
    s.tile_count = std::max(s.tile_count, tile + 1);
    const std::uint64_t key = (static_cast<std::uint64_t>(colour_slot) << 32) | tile;
    auto [it, inserted] = tile_slot.emplace(key, s.tiles.size());
    if (inserted) s.tiles.push_back({colour_slot, tile, 0.0});
    s.tiles[it->second].count += 1;
  };
  const auto finish = [&]() {
    if (s.codes.size() != s.xyz_image.size() || s.max_code <= 0) {
      s.codes.clear();
      s.max_code = 0;
    }
  };
  if (usable <= max_pixels) {
    for (std::uint32_t c = 0; c < colours.count.size(); ++c)
      if (count(c) > 0) add(c, static_cast<double>(count(c)));
    if (with_tiles)
      for (std::size_t p = 0; p < n_pixels; ++p) {
        const std::uint32_t c = colours.pixel_colour[p];
        if (c != DistinctColours::kNone && count(c) > 0) add_tile(static_cast<std::uint32_t>(slot.at(c)), p);
      }
    finish();
    return s;
  }
  // Sample pixels (not colours): draw pixel ranks and map them through the
  // cumulative counts of the distinct colours.  The rank within a colour
  // names one of its pixels (in scan order): that pixel's tile.
  std::vector<std::uint64_t> cumulative(colours.count.size());
  std::uint64_t total = 0;
  for (std::size_t c = 0; c < colours.count.size(); ++c) cumulative[c] = (total += count(c));
  std::vector<std::uint32_t> by_colour;  // the usable pixels grouped by colour, scan order within
  if (with_tiles) {
    by_colour.resize(total);
    std::vector<std::uint64_t> next(colours.count.size());
    for (std::size_t c = 0; c < next.size(); ++c) next[c] = cumulative[c] - count(c);
    for (std::size_t p = 0; p < n_pixels; ++p) {
      const std::uint32_t c = colours.pixel_colour[p];
      if (c != DistinctColours::kNone && count(c) > 0) by_colour[next[c]++] = static_cast<std::uint32_t>(p);
    }
  }
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::uint64_t> pick(0, total - 1);
  for (std::size_t i = 0; i < max_pixels; ++i) {
    const std::uint64_t r = pick(rng);
    const auto c = static_cast<std::uint32_t>(std::upper_bound(cumulative.begin(), cumulative.end(), r) -
                                              cumulative.begin());
    const std::uint32_t colour_slot = add(c, 1.0);
    if (with_tiles) add_tile(colour_slot, by_colour[r]);
  }
  finish();
  return s;
}

SliceNodes CollectValidNodes(const Table& table, std::optional<std::size_t> d0_index,
                             std::optional<std::size_t> alpha_index) {
  SliceNodes s;
  const TableAxes& ax = table.axes;
  // Sized first: a whole table's 3 M nodes grown by push_back cost more in
  // reallocation copies than the loop itself.
  std::size_t n_valid = 0;
  for (std::size_t id = 0; id < ax.nD0(); ++id) {
    if (d0_index && id != *d0_index) continue;
    for (std::size_t it = 0; it < ax.nTheta(); ++it)
      for (std::size_t ia = 0; ia < ax.nAlpha(); ++ia)
        if ((!alpha_index || ia == *alpha_index) && table.valid[table.NodeIndex(id, it, ia)]) ++n_valid;
  }
  s.nodes.reserve(n_valid);
  s.lab.reserve(3 * n_valid);
  for (std::size_t id = 0; id < ax.nD0(); ++id) {
    if (d0_index && id != *d0_index) continue;
    for (std::size_t it = 0; it < ax.nTheta(); ++it)
      for (std::size_t ia = 0; ia < ax.nAlpha(); ++ia) {
        if (alpha_index && ia != *alpha_index) continue;
        const std::size_t node = table.NodeIndex(id, it, ia);
        if (!table.valid[node]) continue;
        s.nodes.push_back(static_cast<std::uint32_t>(node));
        for (int c = 0; c < 3; ++c) s.lab.push_back(table.lab[node * 3 + c]);
      }
  }
  return s;
}

SearchOptions FitSearchOptions(const SearchOptions& search) {
  SearchOptions fit = search;
  fit.certified = false;
  return fit;
}

double MeanBestDeltaE00(const FitSample& sample, double gain, const NodeSearch& search, const Vec3& white) {
  std::vector<Vec3> labs(sample.xyz_image.size());
  for (std::size_t i = 0; i < labs.size(); ++i) labs[i] = XyzImageToLab(sample.xyz_image[i], gain, white);
  const std::vector<NodeMatch> matches = search.NearestKnn(labs);
  double sum = 0, wsum = 0;
  for (std::size_t i = 0; i < matches.size(); ++i) {
    if (matches[i].node == NodeMatch::kNone) continue;
    sum += sample.weight[i] * matches[i].delta_e00;
    wsum += sample.weight[i];
  }
  return wsum > 0 ? sum / wsum : std::numeric_limits<double>::infinity();
}

GainFit FitGain(const std::function<double(double)>& objective, double lo, double hi, int probes) {
  FILMCOLOR_CHECK(lo > 0 && hi > lo);
  FILMCOLOR_CHECK(probes >= 3);
  GainFit fit;
  const double a = std::log(lo), b = std::log(hi);
  const int kProbes = probes;
  std::vector<double> f(kProbes), x(kProbes);
  std::size_t best = 0;
  for (int i = 0; i < kProbes; ++i) {
    x[i] = a + (b - a) * i / (kProbes - 1);
    f[i] = objective(std::exp(x[i]));
    ++fit.evaluations;
    if (f[i] < f[best]) best = static_cast<std::size_t>(i);
  }
  // Golden-section search on [x[best-1], x[best+1]] in log g, to 1e-3.
  const double xm = GoldenSectionMinimum([&](double lg) { return objective(std::exp(lg)); },
                                         x[best > 0 ? best - 1 : 0], x[std::min<std::size_t>(best + 1, kProbes - 1)],
                                         1e-3, &fit.evaluations);
  fit.gain = std::exp(xm);
  fit.objective = objective(fit.gain);
  ++fit.evaluations;
  if (f[best] < fit.objective) {  // the probe itself was better (flat or noisy objective)
    fit.gain = std::exp(x[best]);
    fit.objective = f[best];
  }
  const double step = (b - a) / (kProbes - 1);
  fit.at_bound = std::log(fit.gain) < a + 0.5 * step || std::log(fit.gain) > b - 0.5 * step;
  return fit;
}

GainFit GainAtValleyEdge(const std::function<double(double)>& objective, const GainFit& valley, double hi,
                         double margin) {
  FILMCOLOR_CHECK(valley.gain > 0 && hi >= valley.gain && margin >= 0);
  GainFit fit = valley;
  const double level = valley.objective + margin;
  double below = std::log(valley.gain), above = below;
  double f_below = valley.objective;
  for (;;) {  // step up until above the level (or at hi)
    above = std::min(above + std::log(1.02), std::log(hi));
    const double f = objective(std::exp(above));
    ++fit.evaluations;
    if (f > level) break;
    below = above;
    f_below = f;
    if (above >= std::log(hi)) {
      fit.gain = hi;
      fit.objective = f;
      fit.at_bound = true;
      return fit;
    }
  }
  while (above - below > 1e-4) {  // bisection: objective(below) ≤ level < objective(above)
    const double mid = 0.5 * (below + above);
    const double f = objective(std::exp(mid));
    ++fit.evaluations;
    if (f > level) {
      above = mid;
    } else {
      below = mid;
      f_below = f;
    }
  }
  fit.gain = std::exp(below);
  fit.objective = f_below;
  return fit;
}

D0Sweep SweepD0(const Table& table, std::size_t theta0_index, const FitSample& sample, std::optional<double> gain,
                double threshold) {
  const TableAxes& ax = table.axes;
  const Vec3 white = TableWhite(table);
  D0Sweep sweep;
  sweep.threshold = threshold;
  sweep.d0_nm = ax.d0_nm;
  sweep.mean_delta_e00.assign(ax.nD0(), std::numeric_limits<double>::quiet_NaN());
  sweep.gain.assign(ax.nD0(), gain.value_or(std::numeric_limits<double>::quiet_NaN()));
#pragma omp parallel for schedule(dynamic, 1)
  for (std::size_t id = 0; id < ax.nD0(); ++id) {
    // θm = 0 has the same colour for every α (w = 1): take the first valid α.
    std::size_t node = 0;
    bool found = false;
    for (std::size_t ia = 0; ia < ax.nAlpha() && !found; ++ia) {
      node = table.NodeIndex(id, theta0_index, ia);
      found = table.valid[node] != 0;
    }
    if (!found) continue;
    const Vec3 lab = NodeLab(table, node);
    if (gain) {
      sweep.mean_delta_e00[id] = WeightedMeanDeltaE00ToColour(sample, *gain, lab, white);
    } else {
      const GainFit g = FitGain(
          [&](double gg) { return WeightedMeanDeltaE00ToColour(sample, gg, lab, white); }, kGainSearchLo,
          kGainSearchHi);
      sweep.mean_delta_e00[id] = g.objective;
      sweep.gain[id] = g.gain;
    }
  }
  bool any = false;
  for (std::size_t id = 0; id < ax.nD0(); ++id) {
    if (std::isnan(sweep.mean_delta_e00[id])) continue;
    if (!any || sweep.mean_delta_e00[id] < sweep.mean_delta_e00[sweep.best]) sweep.best = id;
    any = true;
  }
  if (!any) throw InputError("the table has no valid theta_m = 0 node: cannot sweep D0");
  sweep.best_at_edge = ax.nD0() > 1 && (sweep.best == 0 || sweep.best + 1 == ax.nD0());
  if (sweep.mean_delta_e00[sweep.best] < threshold) {
    std::size_t lo = sweep.best, hi = sweep.best;
    while (lo > 0 && sweep.mean_delta_e00[lo - 1] < threshold) --lo;
    while (hi + 1 < ax.nD0() && sweep.mean_delta_e00[hi + 1] < threshold) ++hi;
    sweep.below_lo_nm = ax.d0_nm[lo];
    sweep.below_hi_nm = ax.d0_nm[hi];
  } else {
    sweep.below_lo_nm = sweep.below_hi_nm = std::numeric_limits<double>::quiet_NaN();
  }
  return sweep;
}

RoughnessGainFit FitRoughnessAndGain(const Table& table, std::optional<std::size_t> d0_index, const FitSample& sample,
                                     std::optional<std::size_t> alpha_index, std::optional<double> gain,
                                     const SearchOptions& search, std::optional<double> gain_hint) {
  const TableAxes& ax = table.axes;
  const Vec3 white = TableWhite(table);
  RoughnessGainFit fit;
  fit.roughness = ax.roughness;
  fit.objective_per_alpha.assign(ax.nAlpha(), std::numeric_limits<double>::quiet_NaN());
  fit.gain_per_alpha.assign(ax.nAlpha(), std::numeric_limits<double>::quiet_NaN());
  SearchOptions one_thread = FitSearchOptions(search);
  one_thread.cores = 1;  // parallel over α instead
  std::vector<std::uint8_t> gain_at_bound(ax.nAlpha(), 0);
  const double lo = gain_hint ? *gain_hint / 8 : kGainSearchLo, hi = gain_hint ? *gain_hint * 8 : kGainSearchHi;
  const int probes = gain_hint ? 9 : 17;
  auto fit_alphas = [&](const std::vector<std::size_t>& alphas) {
#pragma omp parallel for schedule(dynamic, 1)
    for (std::size_t k = 0; k < alphas.size(); ++k) {
      const std::size_t ia = alphas[k];
      if (!std::isnan(fit.objective_per_alpha[ia])) continue;  // fitted already
      const SliceNodes slice = CollectValidNodes(table, d0_index, ia);
      if (slice.nodes.empty()) continue;
      const NodeSearch index(slice.lab, slice.nodes, one_thread);
      if (gain) {
        fit.objective_per_alpha[ia] = MeanBestDeltaE00(sample, *gain, index, white);
        fit.gain_per_alpha[ia] = *gain;
      } else {
        const GainFit g =
            FitGain([&](double gg) { return MeanBestDeltaE00(sample, gg, index, white); }, lo, hi, probes);
        fit.objective_per_alpha[ia] = g.objective;
        fit.gain_per_alpha[ia] = g.gain;
        gain_at_bound[ia] = g.at_bound;
      }
    }
  };
  auto best_fitted = [&]() {
    std::optional<std::size_t> best;
    for (std::size_t ia = 0; ia < ax.nAlpha(); ++ia)
      if (!std::isnan(fit.objective_per_alpha[ia]) &&
          (!best || fit.objective_per_alpha[ia] < fit.objective_per_alpha[*best]))
        best = ia;
    return best;
  };
  if (alpha_index) {
    fit_alphas({*alpha_index});
  } else {
    // Coarse to fine over the α axis.
    const std::size_t stride = (ax.nAlpha() + 9) / 10;
    std::vector<std::size_t> coarse;
    for (std::size_t ia = 0; ia < ax.nAlpha(); ia += stride) coarse.push_back(ia);
    if (coarse.back() != ax.nAlpha() - 1) coarse.push_back(ax.nAlpha() - 1);
    fit_alphas(coarse);
    if (const auto b = best_fitted()) {
      std::vector<std::size_t> fine;
      for (std::size_t ia = *b >= stride ? *b - stride : 0; ia <= std::min(ax.nAlpha() - 1, *b + stride); ++ia)
        fine.push_back(ia);
      fit_alphas(fine);
    }
  }
  bool any = false;
  for (std::size_t ia = 0; ia < ax.nAlpha(); ++ia) {
    if (std::isnan(fit.objective_per_alpha[ia])) continue;
    if (!any || fit.objective_per_alpha[ia] < fit.objective_per_alpha[fit.best_alpha]) fit.best_alpha = ia;
    any = true;
  }
  if (!any) throw InputError("no valid table node in the chosen D0 slice: cannot fit roughness and gain");
  fit.gain = fit.gain_per_alpha[fit.best_alpha];
  fit.objective = fit.objective_per_alpha[fit.best_alpha];
  fit.gain_at_bound = gain_at_bound[fit.best_alpha] != 0;
  fit.alpha_at_edge = !alpha_index && ax.nAlpha() > 1 && (fit.best_alpha == 0 || fit.best_alpha + 1 == ax.nAlpha());
  return fit;
}

D0Refinement RefineD0(const Table& table, std::size_t start, std::size_t alpha_index, const FitSample& sample,
                      std::optional<double> gain, double gain_hint, const SearchOptions& search, double window_nm) {
  const TableAxes& ax = table.axes;
  std::vector<std::size_t> candidates;
  for (std::size_t id = 0; id < ax.nD0(); ++id)
    if (std::abs(ax.d0_nm[id] - ax.d0_nm[start]) <= window_nm + 1e-9) candidates.push_back(id);
  D0Refinement r;
  r.objective.assign(candidates.size(), std::numeric_limits<double>::quiet_NaN());
#pragma omp parallel for schedule(dynamic, 1)
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    try {
      r.objective[k] =
          FitRoughnessAndGain(table, candidates[k], sample, alpha_index, gain, search, gain_hint).objective;
    } catch (const InputError&) {
      // a D0 without valid nodes at this α stays NaN
    }
  }
  std::optional<std::size_t> best;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    r.d0_nm.push_back(ax.d0_nm[candidates[k]]);
    if (!std::isnan(r.objective[k]) && (!best || r.objective[k] < r.objective[*best])) best = k;
  }
  r.best = best ? candidates[*best] : start;
  r.best_at_edge = ax.nD0() > 1 && (r.best == 0 || r.best + 1 == ax.nD0());
  return r;
}

}  // namespace filmcolor
