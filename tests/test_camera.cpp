// The camera model (invert/camera.h, docs/model.md §3) against the sRGB definition
// (IEC 61966-2-1 white and a colour-science worked value), 8/16-bit
// consistency, and colour compaction against a brute-force oracle.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <vector>

#include "common/colour/colour.h"
#include "common/io/image_io.h"
#include "invert/camera.h"

namespace filmcolor {
namespace {

constexpr double kSrgbPrintedTol = 1e-4;   // IEC white printed to 4 decimals
constexpr double kPublishedTol = 1e-7;     // colour-science values printed to 7 decimals
constexpr double kBitDepthTol = 1e-15;     // code·257/65535 vs code/255: rounding only

RgbImage MakeImage(int width, int height, int bits, const std::vector<std::uint16_t>& rgb) {
  RgbImage image;
  image.width = width;
  image.height = height;
  image.bits = bits;
  image.rgb = rgb;
  return image;
}

// ---------------------------------------------------------------------------
// PixelToXyzImage

TEST(PixelToXyzImage, WhiteIsSrgbD65White) {
  for (const int max_code : {255, 65535}) {
    SCOPED_TRACE(max_code);
    const auto m = static_cast<std::uint16_t>(max_code);
    const Vec3 xyz = PixelToXyzImage(m, m, m, max_code);
    // Row sums of the IEC 4-decimal matrix: (0.9505, 1.0000, 1.0890).
    EXPECT_NEAR(xyz[0], 0.9505, kSrgbPrintedTol);
    EXPECT_NEAR(xyz[2], 1.0890, kSrgbPrintedTol);
    // Y of white is 1 by construction of the normalised primary matrix; the
    // double-precision row sum lands within an ulp (0.99999999999999989).
    EXPECT_DOUBLE_EQ(xyz[1], 1.0);
    // And it is the white the matrix was built from, (0.3127, 0.3290), Y = 1.
    const Vec3 white = SrgbWhiteXyz();
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(xyz[i], white[i] / 100.0, 1e-12) << "component " << i;
  }
}

TEST(PixelToXyzImage, BlackIsZero) {
  for (const int max_code : {255, 65535}) {
    const Vec3 xyz = PixelToXyzImage(0, 0, 0, max_code);
    EXPECT_EQ(xyz[0], 0.0);
    EXPECT_EQ(xyz[1], 0.0);
    EXPECT_EQ(xyz[2], 0.0);
  }
}

TEST(PixelToXyzImage, ColourScienceSrgbToXyz) {
  // colour-science: sRGB_to_XYZ([0.70573936, 0.19248266, 0.22354169]) →
  // (0.2065429, 0.1219794, 0.0513714), computed with the 4-decimal IEC matrix
  // (tests/data/colour/SOURCES.md).
  const double signal[3] = {0.70573936, 0.19248266, 0.22354169};
  const Vec3 expected = {0.2065429, 0.1219794, 0.0513714};
  const Vec3 linear = {SrgbDecode(signal[0]), SrgbDecode(signal[1]), SrgbDecode(signal[2])};

  // With the 4-decimal matrix itself, the decode reproduces the published
  // value to its printed digits.
  const Mat3 iec = {{{0.4124, 0.3576, 0.1805}, {0.2126, 0.7152, 0.0722}, {0.0193, 0.1192, 0.9505}}};
  const Vec3 with_iec = Multiply(iec, linear);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(with_iec[i], expected[i], kPublishedTol) << "component " << i;

  // Our matrix is the full-precision one derived from the primaries; its
  // entries differ from the IEC ones by up to 5e-4 (0.1805 vs 0.18048), which
  // moves XYZ here by ≈1.7e-5.  3e-4 bounds that matrix difference for any
  // colour of this brightness; it is not a precision loss of the pipeline.
  constexpr double kMatrixChoiceTol = 3e-4;
  const Vec3 ours = Multiply(LinearSrgbToXyzMatrix(), linear);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(ours[i], expected[i], kMatrixChoiceTol) << "component " << i;

  // Through PixelToXyzImage on the nearest 16-bit codes: quantisation to
  // 1/65535 moves the signal by ≤ 7.7e-6, the XYZ by ≤ 1e-5.
  constexpr double kQuantisationTol = 1e-5;
  std::uint16_t code[3];
  for (int i = 0; i < 3; ++i) code[i] = static_cast<std::uint16_t>(std::lround(signal[i] * 65535.0));
  const Vec3 pixel = PixelToXyzImage(code[0], code[1], code[2], 65535);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(pixel[i], ours[i], kQuantisationTol) << "component " << i;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(pixel[i], expected[i], kMatrixChoiceTol) << "component " << i;
}

TEST(PixelToXyzImage, EightBitMatchesDecodeDefinition) {
  // The 8-bit lookup table equals SrgbDecode(code / 255) · M for every code.
  for (int c = 0; c < 256; ++c) {
    const auto r = static_cast<std::uint16_t>(c), g = static_cast<std::uint16_t>(255 - c),
               b = static_cast<std::uint16_t>((c * 7) % 256);
    const Vec3 direct = Multiply(LinearSrgbToXyzMatrix(), {SrgbDecode8(static_cast<std::uint8_t>(r)),
                                                           SrgbDecode8(static_cast<std::uint8_t>(g)),
                                                           SrgbDecode8(static_cast<std::uint8_t>(b))});
    const Vec3 xyz = PixelToXyzImage(r, g, b, 255);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(xyz[i], direct[i]) << "code " << c << " component " << i;
  }
}

TEST(PixelToXyzImage, SixteenBitConsistentWithEightBit) {
  // code · 257 / 65535 = code / 255 exactly, so the two paths agree to rounding.
  for (int c = 0; c < 256; ++c) {
    const auto r = static_cast<std::uint16_t>(c), g = static_cast<std::uint16_t>(255 - c),
               b = static_cast<std::uint16_t>((c * 7) % 256);
    const Vec3 xyz8 = PixelToXyzImage(r, g, b, 255);
    const Vec3 xyz16 = PixelToXyzImage(static_cast<std::uint16_t>(r * 257), static_cast<std::uint16_t>(g * 257),
                                       static_cast<std::uint16_t>(b * 257), 65535);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(xyz16[i], xyz8[i], kBitDepthTol) << "code " << c << " component " << i;
  }
}

TEST(PixelToXyzImage, OtherFullScaleDecodesDirectly) {
  // A 12-bit full scale (4095) decodes code / 4095.
  const Vec3 xyz = PixelToXyzImage(4095, 0, 2048, 4095);
  const Vec3 expected = Multiply(LinearSrgbToXyzMatrix(), {1.0, 0.0, SrgbDecode(2048.0 / 4095.0)});
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(xyz[i], expected[i], 1e-15);
}

// ---------------------------------------------------------------------------
// CompactColours

TEST(CompactColours, CountsFirstSeenOrderAndMaskedPixels) {
  // 3x2 image: A B A / C B A with A, B, C distinct; pixel 3 (C) and 5 (A) masked.
  const std::vector<std::uint16_t> a = {10, 20, 30}, b = {10, 20, 31}, c = {200, 0, 7};
  std::vector<std::uint16_t> rgb;
  for (const auto* p : {&a, &b, &a, &c, &b, &a}) rgb.insert(rgb.end(), p->begin(), p->end());
  const RgbImage image = MakeImage(3, 2, 8, rgb);
  const std::vector<std::uint8_t> mask = {kMaskValid, kMaskValid,  kMaskValid,
                                          kMaskShadow, kMaskValid, kMaskSaturated};

  const DistinctColours colours = CompactColours(image, mask);
  ASSERT_EQ(colours.rgb.size(), 2u);
  EXPECT_EQ(colours.rgb[0], (std::array<std::uint16_t, 3>{10, 20, 30}));
  EXPECT_EQ(colours.rgb[1], (std::array<std::uint16_t, 3>{10, 20, 31}));
  EXPECT_EQ(colours.count, (std::vector<std::uint32_t>{2, 2}));
  EXPECT_EQ(colours.valid_pixels, 4u);
  const std::uint32_t none = DistinctColours::kNone;
  EXPECT_EQ(colours.pixel_colour, (std::vector<std::uint32_t>{0, 1, 0, none, 1, none}));
  ASSERT_EQ(colours.xyz_image.size(), 2u);
  for (std::size_t k = 0; k < 2; ++k) {
    const Vec3 expected = PixelToXyzImage(colours.rgb[k][0], colours.rgb[k][1], colours.rgb[k][2], 255);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(colours.xyz_image[k][i], expected[i]);
  }

  // Without a mask (empty = all valid) C appears third, after A and B.
  const DistinctColours all = CompactColours(image, {});
  ASSERT_EQ(all.rgb.size(), 3u);
  EXPECT_EQ(all.rgb[2], (std::array<std::uint16_t, 3>{200, 0, 7}));
  EXPECT_EQ(all.count, (std::vector<std::uint32_t>{3, 2, 1}));
  EXPECT_EQ(all.pixel_colour, (std::vector<std::uint32_t>{0, 1, 0, 2, 1, 0}));
  EXPECT_EQ(all.valid_pixels, 6u);
}

// Brute-force oracle: std::map keyed by the triplet, first-seen order kept in
// a vector.
void ExpectMatchesOracle(const RgbImage& image, const std::vector<std::uint8_t>& mask) {
  const DistinctColours colours = CompactColours(image, mask);
  std::map<std::array<std::uint16_t, 3>, std::uint32_t> index_of;
  std::vector<std::array<std::uint16_t, 3>> order;
  std::vector<std::uint32_t> count;
  std::size_t valid = 0;
  const std::size_t n = image.pixel_count();
  ASSERT_EQ(colours.pixel_colour.size(), n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::array<std::uint16_t, 3> key = {image.rgb[3 * i], image.rgb[3 * i + 1], image.rgb[3 * i + 2]};
    if (mask[i] != kMaskValid) {
      EXPECT_EQ(colours.pixel_colour[i], DistinctColours::kNone) << "pixel " << i;
      continue;
    }
    ++valid;
    auto it = index_of.find(key);
    if (it == index_of.end()) {
      it = index_of.emplace(key, static_cast<std::uint32_t>(order.size())).first;
      order.push_back(key);
      count.push_back(0);
    }
    ++count[it->second];
    ASSERT_EQ(colours.pixel_colour[i], it->second) << "pixel " << i;
    // The mapping reconstructs the image.
    EXPECT_EQ(colours.rgb[colours.pixel_colour[i]], key) << "pixel " << i;
  }
  EXPECT_EQ(colours.rgb, order);
  EXPECT_EQ(colours.count, count);
  EXPECT_EQ(colours.valid_pixels, valid);
  ASSERT_EQ(colours.xyz_image.size(), order.size());
  for (std::size_t k = 0; k < order.size(); ++k) {
    const Vec3 expected = PixelToXyzImage(order[k][0], order[k][1], order[k][2], image.max_code());
    for (int i = 0; i < 3; ++i) EXPECT_EQ(colours.xyz_image[k][i], expected[i]) << "colour " << k;
  }
}

TEST(CompactColours, EightBitRandomImageMatchesOracle) {
  // Few levels per channel, so colours repeat.
  std::mt19937 rng(2024);
  const int width = 37, height = 23;
  std::vector<std::uint16_t> rgb(static_cast<std::size_t>(width * height * 3));
  for (auto& v : rgb) v = static_cast<std::uint16_t>(60 * (rng() % 5));
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width * height));
  for (auto& m : mask) m = (rng() % 4 == 0) ? kMaskOutsideRegion : kMaskValid;
  ExpectMatchesOracle(MakeImage(width, height, 8, rgb), mask);
}

TEST(CompactColours, SixteenBitKeepsEveryBit) {
  // Triplets that differ in one low bit, or that would collide if the
  // channels were packed into fewer bits, stay distinct.
  const std::vector<std::uint16_t> rgb = {1000, 2000, 3000, 1000, 2000, 3001, 1, 0,     0, 0, 1,     0,
                                          256,  0,    0,    0,    0,    1,    1000, 2000, 3000, 65535, 65535, 65535};
  const RgbImage image = MakeImage(8, 1, 16, rgb);
  const DistinctColours colours = CompactColours(image, std::vector<std::uint8_t>(8, kMaskValid));
  ASSERT_EQ(colours.rgb.size(), 7u);
  EXPECT_EQ(colours.rgb[1], (std::array<std::uint16_t, 3>{1000, 2000, 3001}));
  EXPECT_EQ(colours.rgb[6], (std::array<std::uint16_t, 3>{65535, 65535, 65535}));
  EXPECT_EQ(colours.count, (std::vector<std::uint32_t>{2, 1, 1, 1, 1, 1, 1}));
  EXPECT_EQ(colours.pixel_colour, (std::vector<std::uint32_t>{0, 1, 2, 3, 4, 5, 0, 6}));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(colours.xyz_image[6][i], SrgbWhiteXyz()[i] / 100.0, 1e-12);

  std::mt19937 rng(99);
  const int width = 29, height = 31;
  std::vector<std::uint16_t> random(static_cast<std::size_t>(width * height * 3));
  for (auto& v : random) v = static_cast<std::uint16_t>(1000 + 16383 * (rng() % 4) + (rng() % 2));
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width * height));
  for (auto& m : mask) m = (rng() % 5 == 0) ? kMaskShadow : kMaskValid;
  ExpectMatchesOracle(MakeImage(width, height, 16, random), mask);
}

TEST(CompactColours, EmptyImage) {
  const DistinctColours colours = CompactColours(MakeImage(0, 0, 8, {}), {});
  EXPECT_TRUE(colours.rgb.empty());
  EXPECT_TRUE(colours.pixel_colour.empty());
  EXPECT_EQ(colours.valid_pixels, 0u);
}

// ---------------------------------------------------------------------------
// DistinctLab

TEST(DistinctLab, EqualsXyzImageToLabPerColour) {
  std::mt19937 rng(5);
  const int width = 16, height = 16;
  std::vector<std::uint16_t> rgb(static_cast<std::size_t>(width * height * 3));
  for (auto& v : rgb) v = static_cast<std::uint16_t>(rng() % 256);
  const DistinctColours colours = CompactColours(MakeImage(width, height, 8, rgb), {});
  const Vec3 white = SrgbWhiteXyz();
  const double gain = 0.8;
  const std::vector<Vec3> lab = DistinctLab(colours, gain, white);
  ASSERT_EQ(lab.size(), colours.xyz_image.size());
  for (std::size_t k = 0; k < lab.size(); ++k) {
    const Vec3 expected = XyzImageToLab(colours.xyz_image[k], gain, white);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(lab[k][i], expected[i]) << "colour " << k;
  }
  // Gain 1 white pixel under the sRGB white is L* = 100, a* = b* = 0.
  const DistinctColours w = CompactColours(MakeImage(1, 1, 8, {255, 255, 255}), {});
  const Vec3 lab_white = DistinctLab(w, 1.0, white)[0];
  EXPECT_NEAR(lab_white[0], 100.0, 1e-10);
  EXPECT_NEAR(lab_white[1], 0.0, 1e-10);
  EXPECT_NEAR(lab_white[2], 0.0, 1e-10);
}

// ---------------------------------------------------------------------------
// ApplyColourMasks

TEST(ApplyColourMasks, SaturatedShadowAndPresetCodes) {
  const Vec3 white = SrgbWhiteXyz();
  // Grey 10: signal 10/255 ≤ 0.04045 decodes linearly to 0.0030353, Y = 0.30353
  // on 0–100, below (6/29)^3, so L* = 903.3 · Y/100 = 2.7418 (CIE 015 eq. 8.1,
  // linear branch: 116 · 841/108 = 24389/27).
  const double l_grey10 = XyzImageToLab(PixelToXyzImage(10, 10, 10, 255), 1.0, white)[0];
  EXPECT_NEAR(l_grey10, 24389.0 / 27.0 * (10.0 / 255.0 / 12.92), 1e-9);
  ASSERT_LT(l_grey10, 5.0);
  const double l_grey30 = XyzImageToLab(PixelToXyzImage(30, 30, 30, 255), 1.0, white)[0];
  ASSERT_GT(l_grey30, 5.0);

  // Pixels: saturated red channel, dark grey 10, grey 30, pre-set outside
  // region (and saturated), white (saturated), near-saturated 254.
  const RgbImage image = MakeImage(6, 1, 8, {255, 10, 10, 10, 10, 10, 30, 30, 30, 0, 255, 0, 255, 255, 255, 254, 254, 254});
  std::vector<std::uint8_t> mask = {kMaskValid, kMaskValid, kMaskValid, kMaskOutsideRegion};  // shorter: resized
  ApplyColourMasks(image, white, 5.0, mask);
  EXPECT_EQ(mask, (std::vector<std::uint8_t>{kMaskSaturated, kMaskShadow, kMaskValid, kMaskOutsideRegion,
                                             kMaskSaturated, kMaskValid}));

  // Saturation wins over shadow: pure blue (L* ≈ 32.3) is both below
  // shadow_l 50 and saturated.
  std::vector<std::uint8_t> blue_mask;
  ApplyColourMasks(MakeImage(1, 1, 8, {0, 0, 255}), white, 50.0, blue_mask);
  EXPECT_EQ(blue_mask, (std::vector<std::uint8_t>{kMaskSaturated}));
  std::vector<std::uint8_t> dark_blue_mask;
  ApplyColourMasks(MakeImage(1, 1, 8, {0, 0, 254}), white, 50.0, dark_blue_mask);
  EXPECT_EQ(dark_blue_mask, (std::vector<std::uint8_t>{kMaskShadow}));
}

TEST(ApplyColourMasks, SixteenBitFullScale) {
  const RgbImage image = MakeImage(3, 1, 16, {65535, 30000, 30000, 65534, 65534, 65534, 257 * 10, 2570, 2570});
  std::vector<std::uint8_t> mask;
  ApplyColourMasks(image, SrgbWhiteXyz(), 5.0, mask);
  EXPECT_EQ(mask, (std::vector<std::uint8_t>{kMaskSaturated, kMaskValid, kMaskShadow}));
}

TEST(MaskCodeName, NamesEveryCode) {
  EXPECT_STREQ(MaskCodeName(kMaskValid), "valid");
  EXPECT_STREQ(MaskCodeName(kMaskShadow), "shadow");
  EXPECT_STREQ(MaskCodeName(kMaskSaturated), "saturated");
  EXPECT_STREQ(MaskCodeName(kMaskNonFiniteHeight), "non_finite_height");
  EXPECT_STREQ(MaskCodeName(kMaskOutsideRegion), "outside_region");
  EXPECT_STREQ(MaskCodeName(kMaskBeyondMaxDe), "beyond_max_de");
  EXPECT_STREQ(MaskCodeName(kMaskAmbiguous), "ambiguous");
  EXPECT_STREQ(MaskCodeName(kMaskOutlier), "outlier");
  EXPECT_STREQ(MaskCodeName(kMaskCount), "unknown");
}

}  // namespace
}  // namespace filmcolor
