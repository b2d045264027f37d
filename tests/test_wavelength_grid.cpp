#include <gtest/gtest.h>

#include <cmath>

#include "common/core/errors.h"
#include "common/colour/wavelength_grid.h"

namespace filmcolor {
namespace {

TEST(WavelengthGrid, SizeAndValues) {
  const WavelengthGrid g = WavelengthGrid::Parse("380:780:5", "--wavelengths");
  EXPECT_EQ(g.size(), 81u);
  EXPECT_DOUBLE_EQ(g.at(80), 780.0);
  EXPECT_EQ(WavelengthGrid::Make(380, 1, 780).size(), 401u);
  EXPECT_EQ(g.Halved().size(), 161u);
  EXPECT_EQ(g.ToString(), "380:780:5");
}

TEST(WavelengthGrid, BadGridsAreRefusedNamingTheOption) {
  for (const char* bad : {"380:780:0", "780:380:5", "380:781:5", "380:780", "a:b:c", "380:780:-5", "380:780:5x"}) {
    try {
      WavelengthGrid::Parse(bad, "--wavelengths");
      ADD_FAILURE() << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--wavelengths"), std::string::npos) << e.what();
    }
  }
}

TEST(SampledSpectrum, DifferentGridsAreAnError) {
  EXPECT_THROW(CheckSameGrid(WavelengthGrid::Make(380, 5, 780), WavelengthGrid::Make(380, 1, 780), "x"),
               InputError);
  EXPECT_NO_THROW(CheckSameGrid(WavelengthGrid::Make(380, 5, 780), WavelengthGrid::Make(380, 5, 780), "x"));
}

TEST(TabulatedFunction, LinearInterpolationAndRangeErrors) {
  const TabulatedFunction f({400, 500, 600}, {1, 3, 2}, "test.csv");
  EXPECT_DOUBLE_EQ(f(400), 1.0);
  EXPECT_DOUBLE_EQ(f(450), 2.0);
  EXPECT_DOUBLE_EQ(f(575), 2.25);
  EXPECT_DOUBLE_EQ(f(600), 2.0);
  try {
    f(380);
    FAIL();
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("test.csv"), std::string::npos) << m;
    EXPECT_NE(m.find("380"), std::string::npos) << m;
    EXPECT_NE(m.find("400-600"), std::string::npos) << m;
  }
  EXPECT_THROW(f.Sample(WavelengthGrid::Make(380, 5, 600)), InputError);
  const SampledSpectrum s = f.Sample(WavelengthGrid::Make(400, 50, 600));
  EXPECT_DOUBLE_EQ(s[1], 2.0);
  EXPECT_THROW(TabulatedFunction({400, 400}, {1, 2}, "dup"), InputError);
  EXPECT_THROW(TabulatedFunction({400, 500}, {1, std::nan("")}, "nan"), InputError);
}

}  // namespace
}  // namespace filmcolor
