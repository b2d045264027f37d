// Colorimetry against published values (CIE 015, IEC 61966-2-1, colour-science
// worked examples quoted in tests/data/colour/SOURCES.md).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "common/colour/colour.h"

namespace filmcolor {
namespace {

constexpr double kPublishedTol = 1e-7;   // values quoted to 7-8 digits
constexpr double kRoundTripTol = 1e-12;  // exact inverses in double precision

TEST(XyzToLab, ColourScienceWorkedValue) {
  // colour.XYZ_to_Lab([0.20654008, 0.12197225, 0.05136952]) with white D65
  // xy (0.3127, 0.3290) → (41.5278752, 52.6385830, 26.9231792).
  const Vec3 lab = XyzToLab({20.654008, 12.197225, 5.136952}, SrgbWhiteXyz());
  EXPECT_NEAR(lab[0], 41.5278752, kPublishedTol);
  EXPECT_NEAR(lab[1], 52.6385830, kPublishedTol);
  EXPECT_NEAR(lab[2], 26.9231792, kPublishedTol);
}

TEST(XyzToLab, WhiteIsL100AndBlackIsZero) {
  const Vec3 w = {95.043, 100.0, 108.88};
  const Vec3 white = XyzToLab(w, w);
  EXPECT_DOUBLE_EQ(white[0], 100.0);
  EXPECT_NEAR(white[1], 0.0, 1e-12);
  EXPECT_NEAR(white[2], 0.0, 1e-12);
  const Vec3 black = XyzToLab({0, 0, 0}, w);
  EXPECT_NEAR(black[0], 0.0, 1e-12);
  EXPECT_NEAR(black[1], 0.0, 1e-12);
  EXPECT_NEAR(black[2], 0.0, 1e-12);
}

TEST(XyzToLab, ContinuousAtTheCubeRootJoin) {
  // f(t) switches at (6/29)^3; both branches meet there (CIE 015 eq. 8.4).
  const double eps = std::pow(6.0 / 29.0, 3);
  EXPECT_NEAR(CieLabF(eps * (1 - 1e-12)), CieLabF(eps * (1 + 1e-12)), 1e-11);
  EXPECT_NEAR(CieLabF(eps), 6.0 / 29.0, 1e-15);
}

TEST(LabToXyz, RoundTripOverAGrid) {
  const Vec3 w = {95.043, 100.0, 108.88};
  for (double L = 0; L <= 100; L += 5)
    for (double a = -100; a <= 100; a += 25)
      for (double b = -100; b <= 100; b += 25) {
        const Vec3 xyz = LabToXyz({L, a, b}, w);
        const Vec3 back = XyzToLab(xyz, w);
        EXPECT_NEAR(back[0], L, kRoundTripTol * 100);
        EXPECT_NEAR(back[1], a, kRoundTripTol * 100);
        EXPECT_NEAR(back[2], b, kRoundTripTol * 100);
      }
}

TEST(ScaledXyzToLab, EqualsXyzToLabOfTheScaledXyzOnBothBranches) {
  // The separable path against the direct one, scales from 1e-4 (deep in
  // the linear branch) to 3, colours from near black to beyond the white.
  const Vec3 white = SrgbWhiteXyz();
  for (const Vec3& xyz : std::vector<Vec3>{{20.654008, 12.197225, 5.136952}, {0.05, 0.04, 0.09}, {95, 100, 108}}) {
    const ScalableXyz s = PrepareScalableXyz(xyz, white);
    for (double w : {1e-4, 0.003, 0.2, 1.0, 3.0}) {
      const Vec3 direct = XyzToLab({w * xyz[0], w * xyz[1], w * xyz[2]}, white);
      const Vec3 scaled = ScaledXyzToLab(s, w, std::cbrt(w));
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(scaled[c], direct[c], 1e-11) << w << " " << c;
    }
  }
}

TEST(XyzToXy, D65WhiteAndBlack) {
  const auto xy = XyzToXy(SrgbWhiteXyz());
  EXPECT_NEAR(xy[0], 0.3127, 1e-15);
  EXPECT_NEAR(xy[1], 0.3290, 1e-15);
  const auto none = XyzToXy({0, 0, 0});
  EXPECT_TRUE(std::isnan(none[0]) && std::isnan(none[1]));
}

TEST(SrgbMatrix, MatchesTheNormalisedPrimaryMatrix) {
  // tests/data/colour/SOURCES.md, "Derived here from the primaries".
  const double expected[3][3] = {{0.4123907993, 0.3575843394, 0.1804807884},
                                 {0.2126390059, 0.7151686788, 0.0721923154},
                                 {0.0193308187, 0.1191947798, 0.9505321522}};
  const double expected_inv[3][3] = {{3.2409699419, -1.5373831776, -0.4986107603},
                                     {-0.9692436363, 1.8759675015, 0.0415550574},
                                     {0.0556300797, -0.2039769589, 1.0569715142}};
  const Mat3& m = LinearSrgbToXyzMatrix();
  const Mat3& inv = XyzToLinearSrgbMatrix();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(m[r][c], expected[r][c], 1e-10) << r << "," << c;
      EXPECT_NEAR(inv[r][c], expected_inv[r][c], 1e-10) << r << "," << c;
    }
  // Row sums: RGB = 1 maps to the white (0.3127, 0.3290) with Y = 1.
  const Vec3 w = Multiply(m, {1, 1, 1});
  const Vec3 ref = SrgbWhiteXyz();
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(w[c] * 100, ref[c], 1e-12);
}

TEST(SrgbTransfer, PublishedValuesAndJoin) {
  // colour-science: eotf_inverse_sRGB(0.18) = 0.4613561 (README).
  EXPECT_NEAR(SrgbEncode(0.18), 0.4613561, kPublishedTol);
  EXPECT_NEAR(SrgbEncode(0.0031308), 12.92 * 0.0031308, 1e-15);
  EXPECT_NEAR(SrgbDecode(0.04045), 0.04045 / 12.92, 1e-15);
  EXPECT_DOUBLE_EQ(SrgbEncode(0.0), 0.0);
  EXPECT_NEAR(SrgbEncode(1.0), 1.0, 1e-15);
  EXPECT_TRUE(std::isnan(SrgbEncode(std::nan(""))));
}

TEST(SrgbTransfer, EveryEightBitCodeRoundTrips) {
  for (int code = 0; code <= 255; ++code) {
    const double linear = SrgbDecode8(static_cast<std::uint8_t>(code));
    EXPECT_EQ(SrgbEncode8(linear), code);
  }
}

TEST(SrgbTransfer, SixteenBitCodesRoundTrip) {
  for (int code = 0; code <= 65535; code += 7) {
    const double linear = SrgbDecode16(static_cast<std::uint16_t>(code));
    ASSERT_EQ(SrgbEncode16(linear), code);
  }
  EXPECT_EQ(SrgbEncode16(SrgbDecode16(65535)), 65535);
}

TEST(SrgbTransfer, EncodeClampsOutOfGamut) {
  EXPECT_EQ(SrgbEncode8(-0.5), 0);
  EXPECT_EQ(SrgbEncode8(2.0), 255);
  EXPECT_EQ(SrgbEncode16(1.5), 65535);
}

TEST(DeltaE76Sq, IsTheSquaredEuclideanDistance) {
  EXPECT_DOUBLE_EQ(DeltaE76Sq({50, 1, 2}, {53, 5, 2}), 25.0);
}

}  // namespace
}  // namespace filmcolor
