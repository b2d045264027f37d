#include <gtest/gtest.h>

#include "common/core/errors.h"
#include "lutgen/grid_spec.h"

namespace filmcolor {
namespace {

TEST(ParseAxisSpec, RangesIncludeStopOnTheGrid) {
  const auto t = ParseAxisSpec("-12:12:0.1", "--theta");
  ASSERT_EQ(t.size(), 241u);
  EXPECT_DOUBLE_EQ(t.front(), -12.0);
  EXPECT_DOUBLE_EQ(t.back(), 12.0);
  EXPECT_DOUBLE_EQ(t[120], 0.0);
  EXPECT_DOUBLE_EQ(t[123], 0.3);  // start + i·step rounded to 1e-9, not accumulated
  const auto d = ParseAxisSpec("100:140:0.5", "--d0");
  EXPECT_EQ(d.size(), 81u);
  const auto off = ParseAxisSpec("0:10:3", "--d0");  // STOP off the grid: 0, 3, 6, 9
  ASSERT_EQ(off.size(), 4u);
  EXPECT_DOUBLE_EQ(off.back(), 9.0);
}

TEST(ParseAxisSpec, ListsAndSingleValues) {
  const auto l = ParseAxisSpec("0,10,30", "--roughness");
  ASSERT_EQ(l.size(), 3u);
  EXPECT_DOUBLE_EQ(l[2], 30.0);
  const auto one = ParseAxisSpec("118", "--d0");
  ASSERT_EQ(one.size(), 1u);
  EXPECT_DOUBLE_EQ(one[0], 118.0);
  EXPECT_EQ(ParseAxisSpec("5:5:1", "--d0").size(), 1u);
}

TEST(ParseAxisSpec, BadSpecsNameTheOption) {
  for (const char* bad : {"", "10:0:1", "0:10:0", "0:10:-1", "0:10", "a", "1,1", "3,2", "nan", "0:inf:1",
                          "1,,2", "0:10:1:2"}) {
    try {
      ParseAxisSpec(bad, "--d0");
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("--d0", 0), 0u) << e.what();
    }
  }
  EXPECT_THROW(ParseAxisSpec("0:1e9:1", "--d0", 1000), InputError);
}

TEST(CentredAxis, VoltageCentring) {
  // 82.5 V × 1.43 nm/V = 117.975 nm; ±10 nm at 0.5 nm.
  const auto a = CentredAxis(82.5 * 1.43, 20, 0.5, "--d0-span");
  ASSERT_EQ(a.size(), 41u);
  EXPECT_NEAR(a[20], 117.975, 1e-9);
  EXPECT_NEAR(a.front(), 107.975, 1e-9);
  EXPECT_THROW(CentredAxis(100, -1, 0.5, "--d0-span"), InputError);
  EXPECT_THROW(CentredAxis(100, 10, 0, "--d0-span"), InputError);
}

}  // namespace
}  // namespace filmcolor
