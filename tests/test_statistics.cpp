// common/core/statistics.h against numpy's percentile (definition 7 of
// Hyndman & Fan 1996, numpy's default "linear"), whose values for these
// inputs are worked out by hand below, and against a sort on random data.
#include "common/core/statistics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace filmcolor {
namespace {

TEST(Percentile, LinearBetweenOrderStatistics) {
  // numpy.percentile([1, 2, 3, 4], q) = 1 + 3 q / 100: 95 → 3.85, 50 → 2.5.
  std::vector<double> v = {4, 1, 3, 2};
  EXPECT_DOUBLE_EQ(Percentile(v, 0.95), 3.85);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Percentile(v, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(Percentile(v, 1.0), 4.0);
  std::vector<float> one = {7.0f};
  EXPECT_DOUBLE_EQ(Percentile(one, 0.3), 7.0);
  std::vector<double> none;
  EXPECT_TRUE(std::isnan(Percentile(none, 0.5)));
}

TEST(Percentile, EqualsTheSortedDefinitionOnRandomData) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> value(0.0, 2.0);
  for (int n : {2, 3, 17, 1000}) {
    std::vector<double> v(static_cast<std::size_t>(n));
    for (double& x : v) x = value(rng);
    std::vector<double> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    for (double p : {0.02, 0.25, 0.5, 0.95, 0.98}) {
      const double f = p * (n - 1);
      const auto lo = static_cast<std::size_t>(std::floor(f));
      const double t = f - std::floor(f);
      const double expected = lo + 1 < sorted.size() ? sorted[lo] + t * (sorted[lo + 1] - sorted[lo]) : sorted[lo];
      std::vector<double> copy = v;
      EXPECT_NEAR(Percentile(copy, p), expected, 1e-12) << n << " " << p;
    }
  }
}

}  // namespace
}  // namespace filmcolor
