// Colours near a clip chosen by the model (invert/clip_censoring.h): each
// colour's predicted code against codes worked out by hand, and the sample
// without the censored colours.
#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/colour/colour.h"
#include "invert/camera.h"
#include "invert/clip_censoring.h"

namespace filmcolor {
namespace {

// The Lab (relative to `white`, at gain g) of an 8-bit sRGB code triplet:
// the model colour whose predicted codes are exactly these.
Vec3 LabOfCodes(const std::array<std::uint16_t, 3>& k, double gain, const Vec3& white) {
  return XyzImageToLab(PixelToXyzImage(k[0], k[1], k[2], 255), gain, white);
}

TEST(ClipCensoring, ColoursWithinTheMarginOfEitherClipAreLeftOutByTheirModelCodes) {
  const Vec3 white = SrgbWhiteXyz();
  const double gain = 0.8;
  // Model colours (the column) at codes chosen around the margins: σ = 2 DN,
  // margin 3σ = 6 codes, so 248 is inside and 250 is not; 7 is inside and 5
  // is not (the exact boundaries, 249 and 6, are left to rounding).
  const std::vector<std::array<std::uint16_t, 3>> node_codes = {
      {120, 130, 140}, {248, 200, 100}, {250, 100, 200}, {120, 7, 90}, {60, 5, 180}, {254, 254, 254}};
  const std::vector<bool> expect_censored = {false, false, true, false, true, true};
  std::vector<Vec3> column;
  for (const auto& k : node_codes) column.push_back(LabOfCodes(k, gain, white));
  // The observed colours: each node's codes moved by up to 2 codes (noise;
  // the nodes lie far apart, so the nearest node is its own); the observation itself does not
  // decide (the 250 node's pixel was observed at 248, below the margin).
  const std::vector<std::array<std::uint16_t, 3>> observed = {
      {121, 129, 141}, {250, 199, 101}, {248, 101, 199}, {119, 5, 91}, {61, 7, 179}, {253, 255, 252}};
  FitSample s;
  s.max_code = 255;
  for (const auto& k : observed) {
    s.xyz_image.push_back(PixelToXyzImage(k[0], k[1], k[2], 255));
    s.weight.push_back(2.0);
    s.codes.push_back(k);
  }
  const ClipCensoring c =
      CensorNearClipping(s, column, white, ClipModel{gain, {1.0, 1.0, 1.0}}, SrgbCameraProfile(), {2.0, 2.0, 2.0});
  ASSERT_EQ(c.censored.size(), observed.size());
  for (std::size_t i = 0; i < observed.size(); ++i) EXPECT_EQ(c.censored[i] != 0, expect_censored[i]) << i;
  EXPECT_EQ(c.colours, 3u);
  EXPECT_DOUBLE_EQ(c.pixels, 6.0);
  EXPECT_DOUBLE_EQ(c.share, 0.5);
  // A smaller noise shrinks the margin: at σ = 1 (3 codes) only the node at
  // 254 is within it.
  const ClipCensoring narrow =
      CensorNearClipping(s, column, white, ClipModel{gain, {1.0, 1.0, 1.0}}, SrgbCameraProfile(), {1.0, 1.0, 1.0});
  EXPECT_EQ(narrow.colours, 1u);
  EXPECT_TRUE(narrow.censored[5]);
}

TEST(ClipCensoring, NothingIsLeftOutWithoutTheNoiseOrTheFullScale) {
  const Vec3 white = SrgbWhiteXyz();
  FitSample s;
  s.max_code = 255;
  s.xyz_image.push_back(PixelToXyzImage(255, 255, 255, 255));
  s.weight.push_back(1.0);
  const std::vector<Vec3> column = {LabOfCodes({255, 255, 255}, 1.0, white)};
  EXPECT_EQ(CensorNearClipping(s, column, white, ClipModel{}, SrgbCameraProfile(), {0.0, 1.0, 1.0}).colours, 0u);
  s.max_code = 0;
  EXPECT_EQ(CensorNearClipping(s, column, white, ClipModel{}, SrgbCameraProfile(), {1.0, 1.0, 1.0}).colours, 0u);
}

TEST(ClipCensoring, TheSampleWithoutColoursKeepsTheOthersTilesAndCodes) {
  FitSample s;
  s.max_code = 255;
  s.tile_count = 4;
  for (int c = 0; c < 3; ++c) {
    s.xyz_image.push_back({0.1 * (c + 1), 0.2, 0.3});
    s.weight.push_back(c + 1.0);
    s.codes.push_back({static_cast<std::uint16_t>(10 * c), 1, 2});
  }
  s.tiles = {{0, 0, 1.0}, {1, 1, 1.0}, {1, 2, 1.0}, {2, 3, 3.0}};
  const FitSample out = WithoutColours(s, {0, 1, 0});
  ASSERT_EQ(out.xyz_image.size(), 2u);
  EXPECT_DOUBLE_EQ(out.xyz_image[1][0], 0.3);
  EXPECT_EQ(out.weight, (std::vector<double>{1.0, 3.0}));
  ASSERT_EQ(out.codes.size(), 2u);
  EXPECT_EQ(out.codes[1][0], 20);
  ASSERT_EQ(out.tiles.size(), 2u);
  EXPECT_EQ(out.tiles[1].colour, 1u);  // colour 2 is now the second
  EXPECT_EQ(out.tiles[1].tile, 3u);
  EXPECT_DOUBLE_EQ(out.tiles[1].count, 3.0);
  EXPECT_EQ(out.tile_count, 4u);
  EXPECT_EQ(out.max_code, 255);
}

}  // namespace
}  // namespace filmcolor
