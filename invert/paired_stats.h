// Paired comparisons of per-pixel residuals over a fit sample: the joint
// fit's profiles (joint_fit.h step 3) and the facet-length profile
// (facet_length_fit.h) judge a value by the mean rise of each sampled
// pixel's residual over the optimum's, with a standard error clustered by
// image tile.
#pragma once

#include <vector>

#include "invert/global_fit.h"

namespace filmcolor {

struct PairedStats {
  double mean = 0, se = 0;
};

// The mean over the sample of per-colour values v (the sample's weights)
// and its standard error: clustered by tile where the sample knows its
// pixels' tiles (SE² = T/(T − 1) Σ_t S_t² / W², S_t = Σ_{pixels in t}
// (v − mean), T the tiles with pixels; Liang & Zeger 1986), else with the
// pixels independent (SE² = Σ w (v − mean)² / (W (W − 1))).
PairedStats WeightedMeanAndSe(const std::vector<double>& v, const FitSample& sample);

// Paired difference of two residual vectors, each capped at `cap` (the trim
// threshold at the optimum; +∞ for the plain mean), with its standard error
// (WeightedMeanAndSe).
PairedStats PairedDifference(const std::vector<double>& e, const std::vector<double>& e_best, const FitSample& sample,
                             double cap);

// The residual below which the (1 − trim) share of the weight lies (+∞ for
// trim ≤ 0): the trimmed objective's cap.
double TrimThreshold(const std::vector<double>& residual, const std::vector<double>& weight, double trim);

}  // namespace filmcolor
