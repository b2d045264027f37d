// NearestIndex (common/table/axis_lookup.h) against an exhaustive search,
// with ties, values off both ends, a one-value axis and NaN.
#include "common/table/axis_lookup.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

namespace filmcolor {
namespace {

TEST(NearestIndex, WorkedValuesTiesAndEnds) {
  const std::vector<double> axis = {0, 10, 20};
  EXPECT_EQ(NearestIndex(axis, 14.9), 1u);
  EXPECT_EQ(NearestIndex(axis, 15), 1u);  // a tie goes to the lower index
  EXPECT_EQ(NearestIndex(axis, 15.1), 2u);
  EXPECT_EQ(NearestIndex(axis, -100), 0u);
  EXPECT_EQ(NearestIndex(axis, 1e9), 2u);
  EXPECT_EQ(NearestIndex({118}, 3), 0u);
  EXPECT_EQ(NearestIndex(axis, std::numeric_limits<double>::quiet_NaN()), 0u);
  EXPECT_THROW(NearestIndex({}, 1.0), std::logic_error);
}

TEST(NearestIndex, AgreesWithExhaustiveSearchOnANonUniformAxis) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> step(0.1, 3.0), query(-5.0, 80.0);
  std::vector<double> axis = {-2.0};
  while (axis.size() < 40) axis.push_back(axis.back() + step(rng));
  for (int q = 0; q < 2000; ++q) {
    const double v = query(rng);
    std::size_t best = 0;
    for (std::size_t i = 0; i < axis.size(); ++i)
      if (std::abs(axis[i] - v) < std::abs(axis[best] - v)) best = i;
    ASSERT_EQ(NearestIndex(axis, v), best) << v;
  }
}

TEST(AxisDefect, NamesWhatKeepsAnAxisFromBeingATableAxis) {
  EXPECT_EQ(AxisDefect({1.0}), "");
  EXPECT_EQ(AxisDefect({-1.0, 0.0, 2.5}), "");
  EXPECT_EQ(AxisDefect({}), "has no values");
  EXPECT_EQ(AxisDefect({0.0, std::numeric_limits<double>::quiet_NaN()}), "has a non-finite value at index 1");
  EXPECT_EQ(AxisDefect({std::numeric_limits<double>::infinity()}), "has a non-finite value at index 0");
  EXPECT_EQ(AxisDefect({0.0, 1.5, 1.5}), "is not strictly ascending at index 2 (1.5 then 1.5)");
  EXPECT_EQ(AxisDefect({3.0, 2.0}), "is not strictly ascending at index 1 (3 then 2)");
}

}  // namespace
}  // namespace filmcolor
