#include "invert/paired_stats.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "common/core/nan_order.h"

namespace filmcolor {

PairedStats WeightedMeanAndSe(const std::vector<double>& v, const FitSample& sample) {
  const std::vector<double>& weight = sample.weight;
  double sw = 0, sd = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    sw += weight[i];
    sd += weight[i] * v[i];
  }
  PairedStats s;
  if (!(sw > 1)) return s;
  s.mean = sd / sw;
  if (!sample.tiles.empty()) {
    std::vector<double> sum(sample.tile_count, 0.0);
    std::vector<char> used(sample.tile_count, 0);
    for (const FitSample::TileCount& t : sample.tiles) {
      sum[t.tile] += t.count * (v[t.colour] - s.mean);
      used[t.tile] = 1;
    }
    double ss = 0;
    for (double x : sum) ss += x * x;
    const double tiles = static_cast<double>(std::count(used.begin(), used.end(), 1));
    if (tiles > 1) {
      s.se = std::sqrt(tiles / (tiles - 1) * ss) / sw;
      return s;
    }
  }
  double var = 0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const double d = v[i] - s.mean;
    var += weight[i] * d * d;
  }
  s.se = std::sqrt(var / sw / (sw - 1));
  return s;
}

PairedStats PairedDifference(const std::vector<double>& e, const std::vector<double>& e_best,
                             const FitSample& sample, double cap) {
  std::vector<double> d(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) d[i] = std::min(e[i], cap) - std::min(e_best[i], cap);
  return WeightedMeanAndSe(d, sample);
}

double TrimThreshold(const std::vector<double>& residual, const std::vector<double>& weight, double trim) {
  if (trim <= 0) return std::numeric_limits<double>::infinity();
  std::vector<std::size_t> order(residual.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return NanLastLess(residual[a], residual[b]); });
  const double total = std::accumulate(weight.begin(), weight.end(), 0.0);
  double seen = 0;
  for (std::size_t i : order) {
    seen += weight[i];
    if (seen >= (1 - trim) * total) return residual[i];
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace filmcolor
