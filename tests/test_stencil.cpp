// The 5-point stencil (common/core/stencil.h, docs/model.md §5) against
// analytic gradients: planes are exact everywhere (the border's one-sided
// difference included), a quadratic is exact inside, a cubic shows the
// −p²/6 · f''' truncation error; the border and degenerate rasters.
#include "common/core/stencil.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "common/core/units.h"

namespace filmcolor {
namespace {

constexpr double kPitchNm = 200.0;     // the paper's pixel pitch
constexpr double kExactRel = 1e-14;    // differences of exactly representable values

template <typename F>
std::vector<double> Field(int width, int height, F f) {
  std::vector<double> v(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) v[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + x] = f(x, y);
  return v;
}

TEST(FivePointStencil, PointsAndSpansInsideAndAtTheBorder) {
  const FivePointStencil inside = StencilAt(5, 4, 2, 1, kPitchNm);
  EXPECT_EQ(inside.centre, 7u);
  EXPECT_EQ(inside.left, 6u);
  EXPECT_EQ(inside.right, 8u);
  EXPECT_EQ(inside.up, 2u);
  EXPECT_EQ(inside.down, 12u);
  EXPECT_EQ(inside.x_span, 2 * kPitchNm);
  EXPECT_EQ(inside.y_span, 2 * kPitchNm);
  // Top-left corner: the pixel stands in for its missing neighbours and the
  // difference spans one pitch.
  const FivePointStencil corner = StencilAt(5, 4, 0, 0, kPitchNm);
  EXPECT_EQ(corner.left, 0u);
  EXPECT_EQ(corner.up, 0u);
  EXPECT_EQ(corner.right, 1u);
  EXPECT_EQ(corner.down, 5u);
  EXPECT_EQ(corner.x_span, kPitchNm);
  EXPECT_EQ(corner.y_span, kPitchNm);
  const FivePointStencil last = StencilAt(5, 4, 4, 3, kPitchNm);
  EXPECT_EQ(last.right, last.centre);
  EXPECT_EQ(last.down, last.centre);
  EXPECT_EQ(last.left, last.centre - 1);
  EXPECT_EQ(last.up, last.centre - 5);
}

TEST(FivePointStencil, PlaneIsExactEverywhereIncludingBorders) {
  // h = 50 x + 20 y nm at p = 200 nm: ∇h = (0.25, 0.1), the worked value.
  const int W = 6, H = 5;
  const std::vector<double> h = Field(W, H, [](int x, int y) { return 50.0 * x + 20.0 * y; });
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const Gradient g = StencilGradient(h.data(), StencilAt(W, H, x, y, kPitchNm));
      EXPECT_NEAR(g.dx, 0.25, 0.25 * kExactRel) << x << "," << y;
      EXPECT_NEAR(g.dy, 0.1, 0.1 * kExactRel) << x << "," << y;
    }
  const Gradient g = StencilGradient(h.data(), StencilAt(W, H, 2, 2, kPitchNm));
  EXPECT_NEAR(RadToDeg(SurfaceTiltRad(g)), RadToDeg(std::atan(std::hypot(0.25, 0.1))), 1e-12);
  EXPECT_NEAR(RadToDeg(SurfaceTiltRad({0.25, 0})), 14.0362434679, 1e-9);
}

TEST(FivePointStencil, QuadraticExactInsideCubicHasTheTruncationError) {
  const int W = 9, H = 3;
  // f = x² (pitch 1): central difference 2x exactly.
  const std::vector<double> q = Field(W, H, [](int x, int) { return double(x) * x; });
  for (int x = 1; x < W - 1; ++x) EXPECT_EQ(StencilGradient(q.data(), StencilAt(W, H, x, 1, 1.0)).dx, 2.0 * x) << x;
  // f = x³: (f(x+1) − f(x−1)) / 2 = 3x² + 1, i.e. f' + p²/6 · f''' with f''' = 6.
  const std::vector<double> c = Field(W, H, [](int x, int) { return double(x) * x * x; });
  for (int x = 1; x < W - 1; ++x)
    EXPECT_EQ(StencilGradient(c.data(), StencilAt(W, H, x, 1, 1.0)).dx, 3.0 * x * x + 1.0) << x;
}

TEST(FivePointStencil, FloatFieldsAndNonFinitePoints) {
  const int W = 3, H = 3;
  std::vector<float> f(9, 1.0f);
  f[4] = 3.0f;  // the centre is not part of an interior difference
  EXPECT_EQ(StencilGradient(f.data(), StencilAt(W, H, 1, 1, 1.0)).dx, 0.0);
  EXPECT_TRUE(StencilPointsFinite(f.data(), StencilAt(W, H, 1, 1, 1.0)));
  f[4] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(StencilPointsFinite(f.data(), StencilAt(W, H, 1, 1, 1.0)));
  EXPECT_FALSE(StencilPointsFinite(f.data(), StencilAt(W, H, 1, 0, 1.0)));  // the pixel below
  EXPECT_TRUE(StencilPointsFinite(f.data(), StencilAt(W, H, 0, 0, 1.0)));   // a corner not touching it
}

TEST(StencilTiltDeg, PlaneAndOnePixelWideRaster) {
  const int W = 4, H = 3;
  const std::vector<double> h = Field(W, H, [](int x, int) { return 50.0 * x; });
  const std::vector<float> tilt = StencilTiltDeg(W, H, h, kPitchNm);
  ASSERT_EQ(tilt.size(), h.size());
  for (float t : tilt) EXPECT_NEAR(t, 14.0362434679f, 1e-5f);
  // One pixel wide: no x difference, a 0 slope (not NaN).
  const std::vector<float> column = StencilTiltDeg(1, 3, {0.0, 0.0, 0.0}, kPitchNm);
  for (float t : column) EXPECT_EQ(t, 0.0f);
}

// The least-squares plane: exact on a plane (with missing points, on a
// raster whose centre is far from the origin), and not defined by fewer
// than three points.
TEST(FitRasterPlane, ExactOnAPlaneWithMissingPointsAndUndefinedBelowThreePoints) {
  const int W = 301, H = 157;
  std::vector<double> f = Field(W, H, [](int x, int y) { return 1.0e4 - 0.25 * x + 0.0625 * y; });
  f[5] = std::numeric_limits<double>::quiet_NaN();
  f[W * 40 + 7] = std::numeric_limits<double>::infinity();
  const RasterPlane p = FitRasterPlane(W, H, f.data());
  ASSERT_TRUE(p.valid);
  EXPECT_EQ(p.points, static_cast<std::size_t>(W * H - 2));
  EXPECT_NEAR(p.a, 1.0e4, 1e-8);
  EXPECT_NEAR(p.b, -0.25, 1e-12);
  EXPECT_NEAR(p.c, 0.0625, 1e-12);
  EXPECT_NEAR(p.At(200, 100), 1.0e4 - 50 + 6.25, 1e-8);
  // A symmetric bump on top leaves the slopes alone (its moments vanish).
  std::vector<double> bump = Field(W, H, [&](int x, int y) {
    const double u = x - 150.0, v = y - 78.0;
    return -0.25 * x + 0.0625 * y + 40.0 * std::exp(-(u * u + v * v) / 200.0);
  });
  const RasterPlane q = FitRasterPlane(W, H, bump.data());
  EXPECT_NEAR(q.b, -0.25, 1e-12);
  EXPECT_NEAR(q.c, 0.0625, 1e-12);
  std::vector<float> two = {1.0f, 2.0f, std::numeric_limits<float>::quiet_NaN(),
                            std::numeric_limits<float>::quiet_NaN()};
  EXPECT_FALSE(FitRasterPlane(2, 2, two.data()).valid);
}

}  // namespace
}  // namespace filmcolor
