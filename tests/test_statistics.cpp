// common/core/statistics.h against numpy's percentile (definition 7 of
// Hyndman & Fan 1996, numpy's default "linear"), whose values for these
// inputs are worked out by hand below, and against a sort on random data;
// the normal quantile and the χ² tail against published tables and their
// closed forms.
#include "common/core/statistics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <random>
#include <vector>

namespace filmcolor {
namespace {

// NaN among the values: ordered after every number (a plain `<` is no strict
// weak order then, and the standard algorithms may read past their range).
TEST(NanLast, SortsEveryNanAfterTheNumbers) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> v;
  for (int i = 0; i < 200; ++i) v.push_back(i % 3 == 0 ? nan : static_cast<double>((i * 37) % 101));
  std::sort(v.begin(), v.end(), NanLast{});
  const auto first_nan = std::find_if(v.begin(), v.end(), [](double x) { return std::isnan(x); });
  EXPECT_EQ(first_nan - v.begin(), 133);
  EXPECT_TRUE(std::is_sorted(v.begin(), first_nan));
  EXPECT_TRUE(std::all_of(first_nan, v.end(), [](double x) { return std::isnan(x); }));
  EXPECT_FALSE(NanLastLess(nan, nan));
  EXPECT_TRUE(NanLastLess(1e300, nan));
  EXPECT_FALSE(NanLastLess(nan, -1e300));
  // Pairs: by the first member, NaN last, then the second.
  EXPECT_TRUE(NanLastLess(std::pair<double, double>{1, nan}, std::pair<double, double>{nan, 0}));
  EXPECT_TRUE(NanLastLess(std::pair<double, double>{1, 2}, std::pair<double, double>{1, nan}));
}

TEST(Percentile, NanValuesCountAsTheLargest) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> v = {nan, 3, nan, 1, 2, nan};
  EXPECT_EQ(Percentile(v, 0.0), 1.0);
  std::vector<double> w = {nan, 3, 1, 2, nan};
  EXPECT_EQ(Percentile(w, 0.25), 2.0);  // order 1 of [1, 2, 3, NaN, NaN]
}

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

TEST(NormalQuantile, PublishedValuesAndSymmetry) {
  // Φ⁻¹ at the usual levels (Abramowitz & Stegun 1964, table 26.5, to the
  // digits given there and beyond by the identity Φ(Φ⁻¹(p)) = p below).
  EXPECT_NEAR(NormalQuantile(0.975), 1.959963984540054, 1e-13);
  EXPECT_NEAR(NormalQuantile(0.995), 2.575829303548901, 1e-13);
  EXPECT_NEAR(NormalQuantile(0.5), 0.0, 1e-15);
  EXPECT_NEAR(NormalQuantile(0.841344746068543), 1.0, 1e-12);
  for (const double p : {1e-12, 1e-6, 0.01, 0.3, 0.7, 0.99, 1 - 1e-9}) {
    const double x = NormalQuantile(p);
    EXPECT_NEAR(0.5 * std::erfc(-x / std::sqrt(2.0)), p, 1e-14 + 1e-12 * p) << p;
    // (1 − p is exact in double only where p is not tiny.)
    if (p >= 1e-6 && p <= 1 - 1e-6) {
      EXPECT_NEAR(NormalQuantile(1 - p), -x, 1e-9 * std::max(1.0, std::abs(x))) << p;
    }
  }
  EXPECT_TRUE(std::isnan(NormalQuantile(0.0)));
  EXPECT_TRUE(std::isnan(NormalQuantile(1.0)));
  EXPECT_TRUE(std::isnan(NormalQuantile(std::nan(""))));
}

TEST(ChiSquareSurvival, ClosedFormsAndPublishedCriticalValues) {
  // k = 2: Q = exp(−x/2); k = 1: Q = erfc(√(x/2)).
  for (const double x : {0.1, 1.0, 4.0, 20.0}) {
    EXPECT_NEAR(ChiSquareSurvival(x, 2), std::exp(-x / 2), 1e-13) << x;
    EXPECT_NEAR(ChiSquareSurvival(x, 1), std::erfc(std::sqrt(x / 2)), 1e-13) << x;
  }
  // Critical values at 5 % and 1 % (NIST/SEMATECH e-Handbook, table 1.3.6.7.4).
  EXPECT_NEAR(ChiSquareSurvival(3.841, 1), 0.05, 1e-4);
  EXPECT_NEAR(ChiSquareSurvival(11.345, 3), 0.01, 1e-4);
  EXPECT_NEAR(ChiSquareSurvival(23.209, 10), 0.01, 1e-4);
  EXPECT_NEAR(ChiSquareSurvival(67.505, 50), 0.05, 1e-4);
  EXPECT_DOUBLE_EQ(ChiSquareSurvival(0.0, 4), 1.0);
  EXPECT_TRUE(std::isnan(ChiSquareSurvival(1.0, 0.0)));
}

TEST(ChiSquareUpperQuantile, PublishedCriticalValuesAndTheInverse) {
  // NIST/SEMATECH e-Handbook, table 1.3.6.7.4 (3 decimals).
  EXPECT_NEAR(ChiSquareUpperQuantile(0.01, 3), 11.345, 1e-3);
  EXPECT_NEAR(ChiSquareUpperQuantile(0.01, 15), 30.578, 1e-3);
  EXPECT_NEAR(ChiSquareUpperQuantile(0.05, 1), 3.841, 1e-3);
  EXPECT_NEAR(ChiSquareUpperQuantile(0.05, 50), 67.505, 1e-3);
  for (const double k : {0.5, 2.0, 13.0, 400.0})
    for (const double q : {1e-6, 0.01, 0.5, 0.99})
      EXPECT_NEAR(ChiSquareSurvival(ChiSquareUpperQuantile(q, k), k), q, 1e-9 * std::max(1.0, q)) << k << " " << q;
  EXPECT_TRUE(std::isnan(ChiSquareUpperQuantile(0.0, 3)));
  EXPECT_TRUE(std::isnan(ChiSquareUpperQuantile(0.5, -1)));
}

}  // namespace
}  // namespace filmcolor
