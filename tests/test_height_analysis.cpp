// Height-map analysis (docs/model.md §5) against constructed height maps with
// known answers: planes and a paraboloid (central differences are exact for
// quadratics), NaN holes, hand-placed histogram values, EM on seeded samples
// from a known two-Gaussian mixture, and the maximal-square DP against an
// exhaustive search.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "common/core/errors.h"
#include "common/core/units.h"
#include "invert/height_analysis.h"

namespace filmcolor {
namespace {

constexpr double kPixelNm = 200.0;  // the paper's pixel pitch (docs/model.md §0, eq. 1)
// Normals and tilts are stored as float: a value computed exactly in double is
// within one float ulp (relative 2^-23) after storage.
constexpr double kFloatStorageRel = 1.0 / 8388608.0;
// Tilts that are exact floats (45°) must come out exact to this.
constexpr double kExactTiltDeg = 1e-9;
// EM on 20000 samples: standard errors are ≈ 0.02° for the means, ≈ 2 % for
// the sigmas and ≈ 0.005 for the weights; the tolerances are several of them.
constexpr double kMeanTolDeg = 0.1;
constexpr double kSigmaRelTol = 0.10;
constexpr double kWeightTol = 0.03;
constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

double FloatTol(double expected) { return std::abs(expected) * kFloatStorageRel + 1e-12; }

std::size_t Index(int x, int y, int width) {
  return static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
}

// h(x, y) = f(x, y) in nm on a width × height grid.
template <typename F>
HeightMap MakeHeights(int width, int height, F f) {
  HeightMap m;
  m.width = width;
  m.height = height;
  m.height_nm.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) m.height_nm[Index(x, y, width)] = static_cast<float>(f(x, y));
  return m;
}

// Expects the pixel's normal and tilt for the gradient (gx, gy).
void ExpectNormal(const NormalMap& n, int x, int y, double gx, double gy) {
  const std::size_t i = Index(x, y, n.width);
  const double len = std::sqrt(1.0 + gx * gx + gy * gy);
  const double tilt = RadToDeg(std::atan(std::hypot(gx, gy)));
  EXPECT_NEAR(n.tilt_deg[i], tilt, FloatTol(tilt)) << "pixel (" << x << ", " << y << ")";
  EXPECT_NEAR(n.nx[i], -gx / len, FloatTol(gx / len)) << "pixel (" << x << ", " << y << ")";
  EXPECT_NEAR(n.ny[i], -gy / len, FloatTol(gy / len)) << "pixel (" << x << ", " << y << ")";
  EXPECT_NEAR(n.nz[i], 1.0 / len, FloatTol(1.0 / len)) << "pixel (" << x << ", " << y << ")";
}

// A NormalMap with only tilts (the flat-square and histogram inputs).
NormalMap MakeTilts(int width, int height, const std::vector<float>& tilt) {
  NormalMap n;
  n.width = width;
  n.height = height;
  n.tilt_deg = tilt;
  n.nx.assign(tilt.size(), 0.f);
  n.ny.assign(tilt.size(), 0.f);
  n.nz.assign(tilt.size(), 1.f);
  return n;
}

// ---------------------------------------------------------------- normals

// Analytic limit: a plane h = a·x·p has ∇h = (a, 0) everywhere, and both the
// central and the one-sided differences are exact for it (heights 50·x nm are
// exact floats), so border pixels too have tilt atan a.
TEST(ComputeNormals, TiltedPlaneExactEverywhereIncludingBorders) {
  const double a = 0.25;
  const HeightMap h = MakeHeights(12, 9, [&](int x, int) { return a * x * kPixelNm; });
  const NormalMap n = ComputeNormals(h, kPixelNm);
  ASSERT_EQ(n.width, 12);
  ASSERT_EQ(n.height, 9);
  ASSERT_EQ(n.tilt_deg.size(), 108u);
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 12; ++x) ExpectNormal(n, x, y, a, 0.0);
  EXPECT_NEAR(n.tilt_deg[0], 14.036243467926479, FloatTol(14.036243467926479));  // atan 0.25 in degrees
}

// A 45° plane (a = 1): the tilt is an exact float, so it must be exact.
TEST(ComputeNormals, FortyFiveDegreePlaneTiltExactTo1e9Deg) {
  const HeightMap h = MakeHeights(7, 5, [](int x, int) { return x * kPixelNm; });
  const NormalMap n = ComputeNormals(h, kPixelNm);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 7; ++x) {
      EXPECT_NEAR(n.tilt_deg[Index(x, y, 7)], 45.0, kExactTiltDeg) << "pixel (" << x << ", " << y << ")";
      ExpectNormal(n, x, y, 1.0, 0.0);
    }
}

// An oblique plane h = (a·x + b·y)·p: ∇h = (a, b), n = (−a, −b, 1)/√(1+a²+b²).
TEST(ComputeNormals, ObliquePlaneExactEverywhere) {
  const double a = 0.25, b = -0.5;
  const HeightMap h = MakeHeights(10, 8, [&](int x, int y) { return (a * x + b * y) * kPixelNm; });
  const NormalMap n = ComputeNormals(h, kPixelNm);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 10; ++x) ExpectNormal(n, x, y, a, b);
}

// Paraboloid h = q·(i² + j²) nm with i = x − cx, j = y − cy:
// ∂h/∂x = 2q·i / p.  The central difference is exact for quadratics in the
// interior; at the border the one-sided difference equals the derivative at
// the half-pixel midpoint, 2q·(i ± ½)/p, also exactly.
TEST(ComputeNormals, ParaboloidMatchesAnalyticGradient) {
  const int w = 21, hgt = 17, cx = 9, cy = 8;
  const double q = 2.0;
  const HeightMap h = MakeHeights(w, hgt, [&](int x, int y) {
    const double i = x - cx, j = y - cy;
    return q * (i * i + j * j);
  });
  const NormalMap n = ComputeNormals(h, kPixelNm);
  const auto grad = [&](int coord, int centre, int size) {
    double i = coord - centre;
    if (coord == 0) i += 0.5;              // (h[1] − h[0]) / p: midpoint 0.5
    if (coord == size - 1) i -= 0.5;       // (h[w−1] − h[w−2]) / p: midpoint w − 1.5
    return 2.0 * q * i / kPixelNm;
  };
  for (int y = 0; y < hgt; ++y)
    for (int x = 0; x < w; ++x) ExpectNormal(n, x, y, grad(x, cx, w), grad(y, cy, hgt));
  // The apex is level.
  EXPECT_EQ(n.tilt_deg[Index(cx, cy, w)], 0.f);
}

// A missing height masks the pixel and its 4 neighbours (they use it in
// their stencil); diagonal neighbours and all others stay finite.  Likewise
// at a corner and for an infinite height.
TEST(ComputeNormals, NaNHoleMasksPixelAndItsFourNeighbours) {
  const int w = 11, hgt = 9;
  HeightMap h = MakeHeights(w, hgt, [](int x, int y) { return 3.0 * x + 2.0 * y; });
  h.height_nm[Index(5, 4, w)] = kNaNf;
  h.height_nm[Index(0, 0, w)] = kNaNf;
  h.height_nm[Index(10, 8, w)] = std::numeric_limits<float>::infinity();
  const NormalMap n = ComputeNormals(h, kPixelNm);
  const auto masked = [&](int x, int y) {
    const auto near = [&](int hx, int hy) { return std::abs(x - hx) + std::abs(y - hy) <= 1; };
    return near(5, 4) || near(0, 0) || near(10, 8);
  };
  int nan_count = 0;
  for (int y = 0; y < hgt; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = Index(x, y, w);
      if (masked(x, y)) {
        ++nan_count;
        EXPECT_TRUE(std::isnan(n.tilt_deg[i])) << "pixel (" << x << ", " << y << ") tilt " << n.tilt_deg[i];
        EXPECT_TRUE(std::isnan(n.nx[i]) && std::isnan(n.ny[i]) && std::isnan(n.nz[i]))
            << "pixel (" << x << ", " << y << ")";
      } else {
        EXPECT_TRUE(std::isfinite(n.tilt_deg[i])) << "pixel (" << x << ", " << y << ")";
        EXPECT_TRUE(std::isfinite(n.nx[i]) && std::isfinite(n.ny[i]) && std::isfinite(n.nz[i]))
            << "pixel (" << x << ", " << y << ")";
      }
    }
  EXPECT_EQ(nan_count, 5 + 3 + 3);  // interior cross, two corner crosses
}

TEST(ComputeNormals, RejectsNonPositiveOrNonFinitePixelSize) {
  const HeightMap h = MakeHeights(4, 4, [](int x, int) { return x; });
  EXPECT_THROW(ComputeNormals(h, 0.0), InputError);
  EXPECT_THROW(ComputeNormals(h, -200.0), InputError);
  EXPECT_THROW(ComputeNormals(h, std::numeric_limits<double>::quiet_NaN()), InputError);
  EXPECT_THROW(ComputeNormals(h, std::numeric_limits<double>::infinity()), InputError);
}

// A map 1 pixel wide has no x-difference: NaN throughout; an empty map gives
// an empty normal map.
TEST(ComputeNormals, DegenerateShapes) {
  const NormalMap thin = ComputeNormals(MakeHeights(1, 5, [](int, int y) { return y; }), kPixelNm);
  ASSERT_EQ(thin.tilt_deg.size(), 5u);
  for (float t : thin.tilt_deg) EXPECT_TRUE(std::isnan(t));
  const NormalMap empty = ComputeNormals(HeightMap{}, kPixelNm);
  EXPECT_EQ(empty.width, 0);
  EXPECT_TRUE(empty.tilt_deg.empty());
}

// -------------------------------------------------------------- histogram

TEST(MakeTiltHistogram, CountsSumToFiniteSamples) {
  const int w = 21, hgt = 17;
  HeightMap h = MakeHeights(w, hgt, [](int x, int y) { return 2.0 * ((x - 9) * (x - 9) + (y - 8) * (y - 8)); });
  h.height_nm[Index(4, 4, w)] = kNaNf;
  const NormalMap n = ComputeNormals(h, kPixelNm);
  std::size_t finite = 0;
  for (float t : n.tilt_deg) finite += std::isfinite(t) ? 1 : 0;
  ASSERT_EQ(finite, static_cast<std::size_t>(w * hgt - 5));

  const TiltHistogram hist = MakeTiltHistogram(n, 0.5, {});
  EXPECT_EQ(hist.samples, finite);
  double sum = 0;
  for (double c : hist.count) sum += c;
  EXPECT_EQ(sum, static_cast<double>(finite));
  ASSERT_EQ(hist.bin_start_deg.size(), hist.count.size());
  EXPECT_EQ(hist.bin_width_deg, 0.5);
  for (std::size_t k = 0; k < hist.bin_start_deg.size(); ++k)
    EXPECT_EQ(hist.bin_start_deg[k], 0.5 * static_cast<double>(k)) << "bin " << k;
  EXPECT_GT(hist.count.back(), 0.0);  // the last bin holds the largest tilt

  // Excluding 10 finite pixels removes exactly those samples.
  std::vector<std::uint8_t> exclude(n.tilt_deg.size(), 0);
  for (int x = 0; x < 10; ++x) exclude[Index(x + 10, 0, w)] = 1;
  const TiltHistogram cut = MakeTiltHistogram(n, 0.5, exclude);
  EXPECT_EQ(cut.samples, finite - 10);
  sum = 0;
  for (double c : cut.count) sum += c;
  EXPECT_EQ(sum, static_cast<double>(finite - 10));
}

// Hand-placed tilts: bins are [k·w, (k+1)·w); edges go to the right bin.
TEST(MakeTiltHistogram, KnownBinPlacement) {
  const std::vector<float> tilt = {0.f, 0.5f, 0.99f, 1.f, 1.5f, kNaNf, 3.f, 3.25f, 2.f};
  const NormalMap n = MakeTilts(3, 3, tilt);
  const TiltHistogram hist = MakeTiltHistogram(n, 1.0, {});
  ASSERT_EQ(hist.count.size(), 4u);  // [0,1) [1,2) [2,3) [3,4): max 3.25
  EXPECT_EQ(hist.count[0], 3.0);
  EXPECT_EQ(hist.count[1], 2.0);
  EXPECT_EQ(hist.count[2], 1.0);
  EXPECT_EQ(hist.count[3], 2.0);
  EXPECT_EQ(hist.samples, 8u);
  EXPECT_EQ(hist.bin_start_deg[3], 3.0);

  // 0.25° bins: 0.5 lies on an edge (bin 2), 3.25 is the 14th bin's left edge.
  const TiltHistogram fine = MakeTiltHistogram(n, 0.25, {});
  ASSERT_EQ(fine.count.size(), 14u);
  EXPECT_EQ(fine.count[0], 1.0);   // 0
  EXPECT_EQ(fine.count[2], 1.0);   // 0.5
  EXPECT_EQ(fine.count[3], 1.0);   // 0.99
  EXPECT_EQ(fine.count[4], 1.0);   // 1
  EXPECT_EQ(fine.count[13], 1.0);  // 3.25

  // A bin width that does not divide the edges exactly (0.1): every sample
  // lies inside its bin's stored edges.
  const TiltHistogram odd = MakeTiltHistogram(MakeTilts(1, 4, {0.3f, 0.7f, 0.6f, 0.9f}), 0.1, {});
  double total = 0;
  for (std::size_t k = 0; k < odd.count.size(); ++k) total += odd.count[k];
  EXPECT_EQ(total, 4.0);
  const double values[] = {0.3f, 0.7f, 0.6f, 0.9f};
  for (double t : values) {
    std::size_t k = 0;
    while (k + 1 < odd.bin_start_deg.size() && odd.bin_start_deg[k + 1] <= t) ++k;
    EXPECT_GE(odd.count[k], 1.0) << "tilt " << t << " bin " << k;
  }

  // Excluding the two largest tilts shrinks the histogram to 3 bins.
  std::vector<std::uint8_t> exclude(9, 0);
  exclude[6] = exclude[7] = 1;
  const TiltHistogram cut = MakeTiltHistogram(n, 1.0, exclude);
  ASSERT_EQ(cut.count.size(), 3u);
  EXPECT_EQ(cut.samples, 6u);
}

TEST(MakeTiltHistogram, NoSamplesGivesNoBins) {
  const TiltHistogram hist = MakeTiltHistogram(MakeTilts(2, 1, {kNaNf, kNaNf}), 1.0, {});
  EXPECT_EQ(hist.samples, 0u);
  EXPECT_TRUE(hist.count.empty());
  EXPECT_TRUE(hist.bin_start_deg.empty());
}

TEST(MakeTiltHistogram, RejectsBadBinWidthAndMaskSize) {
  const NormalMap n = MakeTilts(2, 2, {0.f, 1.f, 2.f, 3.f});
  EXPECT_THROW(MakeTiltHistogram(n, 0.0, {}), InputError);
  EXPECT_THROW(MakeTiltHistogram(n, -1.0, {}), InputError);
  EXPECT_THROW(MakeTiltHistogram(n, std::numeric_limits<double>::quiet_NaN(), {}), InputError);
  EXPECT_THROW(MakeTiltHistogram(n, 1e-12, {}), InputError);  // 3e12 bins
  EXPECT_THROW(MakeTiltHistogram(n, 1.0, std::vector<std::uint8_t>(3, 0)), InputError);
}

// ---------------------------------------------------------- two Gaussians

std::vector<double> MixtureSamples(std::uint64_t seed, std::size_t count) {
  std::mt19937_64 rng(seed);
  std::bernoulli_distribution second(0.4);
  std::normal_distribution<double> g0(0.8, 0.5), g1(5.0, 1.5);
  std::vector<double> s(count);
  for (double& v : s) v = second(rng) ? g1(rng) : g0(rng);
  return s;
}

// 0.6·N(0.8°, 0.5°) + 0.4·N(5°, 1.5°), 20000 seeded samples.
TEST(FitTwoGaussians, RecoversKnownMixture) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const TwoGaussianFit fit = FitTwoGaussians(MixtureSamples(seed, 20000));
    EXPECT_TRUE(fit.converged) << "seed " << seed << " after " << fit.iterations << " iterations";
    EXPECT_NEAR(fit.mean_deg[0], 0.8, kMeanTolDeg) << "seed " << seed;
    EXPECT_NEAR(fit.mean_deg[1], 5.0, kMeanTolDeg) << "seed " << seed;
    EXPECT_NEAR(fit.sigma_deg[0], 0.5, kSigmaRelTol * 0.5) << "seed " << seed;
    EXPECT_NEAR(fit.sigma_deg[1], 1.5, kSigmaRelTol * 1.5) << "seed " << seed;
    EXPECT_NEAR(fit.weight[0], 0.6, kWeightTol) << "seed " << seed;
    EXPECT_NEAR(fit.weight[1], 0.4, kWeightTol) << "seed " << seed;
    EXPECT_NEAR(fit.weight[0] + fit.weight[1], 1.0, 1e-12) << "seed " << seed;
    EXPECT_GT(fit.iterations, 0);
    EXPECT_LE(fit.iterations, 500);
    EXPECT_TRUE(std::isfinite(fit.log_likelihood));
  }
}

// Mirroring the data (t → −t) mirrors the fit and swaps the components:
// component 0 is always the one with the lower mean.
TEST(FitTwoGaussians, ComponentsOrderedByMeanUnderMirroring) {
  std::vector<double> s = MixtureSamples(7, 5000);
  const TwoGaussianFit fit = FitTwoGaussians(s);
  for (double& v : s) v = -v;
  const TwoGaussianFit mirrored = FitTwoGaussians(s);
  EXPECT_LT(fit.mean_deg[0], fit.mean_deg[1]);
  EXPECT_LT(mirrored.mean_deg[0], mirrored.mean_deg[1]);
  // Loose: EM's path differs by rounding only, but stops at a 1e-9 relative gain.
  EXPECT_NEAR(mirrored.mean_deg[0], -fit.mean_deg[1], 1e-3);
  EXPECT_NEAR(mirrored.sigma_deg[0], fit.sigma_deg[1], 1e-3);
  EXPECT_NEAR(mirrored.weight[0], fit.weight[1], 1e-3);
  EXPECT_NEAR(mirrored.log_likelihood, fit.log_likelihood, 1e-6 * std::abs(fit.log_likelihood));
}

// One Gaussian: two components are not identifiable, but the result must be
// finite and sensible (weights sum to 1, positive sigmas, means in range).
TEST(FitTwoGaussians, SingleGaussianSampleGivesFiniteParameters) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(2.0, 1.0);
  std::vector<double> s(5000);
  for (double& v : s) v = g(rng);
  const TwoGaussianFit fit = FitTwoGaussians(s);
  for (int k = 0; k < 2; ++k) {
    EXPECT_TRUE(std::isfinite(fit.mean_deg[k])) << "component " << k;
    EXPECT_TRUE(std::isfinite(fit.sigma_deg[k])) << "component " << k;
    EXPECT_GT(fit.sigma_deg[k], 0.0) << "component " << k;
    EXPECT_GE(fit.weight[k], 0.0) << "component " << k;
    EXPECT_GT(fit.mean_deg[k], -3.0) << "component " << k;
    EXPECT_LT(fit.mean_deg[k], 7.0) << "component " << k;
  }
  EXPECT_LE(fit.mean_deg[0], fit.mean_deg[1]);
  EXPECT_NEAR(fit.weight[0] + fit.weight[1], 1.0, 1e-12);
  EXPECT_TRUE(std::isfinite(fit.log_likelihood));
  // The mixture mean is the sample mean (an EM fixed-point property).
  EXPECT_NEAR(fit.weight[0] * fit.mean_deg[0] + fit.weight[1] * fit.mean_deg[1], 2.0, 0.05);
}

TEST(FitTwoGaussians, FewerThanFourSamplesNotConverged) {
  EXPECT_FALSE(FitTwoGaussians({}).converged);
  EXPECT_FALSE(FitTwoGaussians({1.0}).converged);
  EXPECT_FALSE(FitTwoGaussians({1.0, 2.0, 3.0}).converged);
  // Non-finite samples are ignored: 3 finite values are still too few.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const TwoGaussianFit fit = FitTwoGaussians({1.0, nan, 2.0, 3.0, nan});
  EXPECT_FALSE(fit.converged);
  EXPECT_EQ(fit.iterations, 0);
  // Four samples are enough to run EM.
  EXPECT_GT(FitTwoGaussians({1.0, 2.0, 3.0, 4.0}).iterations, 0);
}

// Constant data would collapse σ to 0; the floor keeps everything finite.
TEST(FitTwoGaussians, ConstantDataStaysFinite) {
  const TwoGaussianFit fit = FitTwoGaussians(std::vector<double>(100, 1.5));
  EXPECT_TRUE(fit.converged);
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(fit.mean_deg[k], 1.5) << "component " << k;
    EXPECT_GT(fit.sigma_deg[k], 0.0) << "component " << k;
    EXPECT_TRUE(std::isfinite(fit.sigma_deg[k])) << "component " << k;
  }
  EXPECT_TRUE(std::isfinite(fit.log_likelihood));

  // Half the data on one value, half spread: the σ floor is 1e-6 of the range.
  std::vector<double> s(200, 0.0);
  for (int i = 0; i < 100; ++i) s[static_cast<std::size_t>(i)] = 1.0 + 0.04 * i;
  const TwoGaussianFit spike = FitTwoGaussians(s);
  const double range = 1.0 + 0.04 * 99;
  EXPECT_GE(spike.sigma_deg[0], 1e-6 * range * (1 - 1e-12));
  EXPECT_TRUE(std::isfinite(spike.log_likelihood));
}

// ----------------------------------------------------------- flat square

// A 9×9 plateau h = 2x + 3y nm (tilt ≈ 1.03°) at x = 5…13, y = 4…12 inside a
// steep ramp h = 5000 + 1000·x nm (tilt 78.7°): the plateau's rim sees the
// ramp in its stencil, so the flat square is the 7×7 at (6, 5).
constexpr int kW = 20, kH = 16;
HeightMap PlateauInRamp() {
  return MakeHeights(kW, kH, [](int x, int y) {
    const bool plateau = x >= 5 && x <= 13 && y >= 4 && y <= 12;
    return plateau ? 2.0 * x + 3.0 * y : 5000.0 + 1000.0 * x;
  });
}
constexpr double kMaxTiltDeg = 3.0;  // the paper's flat-region criterion

TEST(FindLargestFlatSquare, PlateauInRampGivesKnown7x7) {
  const HeightMap h = PlateauInRamp();
  const NormalMap n = ComputeNormals(h, kPixelNm);
  const FlatRegion r = FindLargestFlatSquare(n, h, {}, kMaxTiltDeg, kPixelNm);
  ASSERT_TRUE(r.found);
  EXPECT_EQ(r.x, 6);
  EXPECT_EQ(r.y, 5);
  EXPECT_EQ(r.side_px, 7);
  EXPECT_DOUBLE_EQ(r.side_um, 7 * 200.0 / 1000.0);
  // max − min of 2x + 3y over x = 6…12, y = 5…11: (24 + 33) − (12 + 15).
  EXPECT_EQ(r.height_range_nm, 30.0);
  // A 90° threshold admits every finite tilt: the whole map's height is the side.
  const FlatRegion all = FindLargestFlatSquare(n, h, {}, 90.0, kPixelNm);
  EXPECT_EQ(all.side_px, kH);
  EXPECT_EQ(all.x, 0);
  EXPECT_EQ(all.y, 0);
}

// Excluding the square's pixel (local column 1, row 1) leaves 5×5 squares at
// local (2, 0), (0, 2) and (2, 2): topmost wins over leftmost → (8, 5).
TEST(FindLargestFlatSquare, ExclusionMaskCutsTheSquare) {
  const HeightMap h = PlateauInRamp();
  const NormalMap n = ComputeNormals(h, kPixelNm);
  std::vector<std::uint8_t> exclude(n.tilt_deg.size(), 0);
  exclude[Index(6 + 1, 5 + 1, kW)] = 1;
  const FlatRegion r = FindLargestFlatSquare(n, h, exclude, kMaxTiltDeg, kPixelNm);
  ASSERT_TRUE(r.found);
  EXPECT_EQ(r.side_px, 5);
  EXPECT_EQ(r.x, 8);
  EXPECT_EQ(r.y, 5);
  EXPECT_DOUBLE_EQ(r.side_um, 1.0);
  EXPECT_EQ(r.height_range_nm, 2.0 * 4 + 3.0 * 4);
}

// A NaN height at the square's centre masks a cross of 5 pixels; every 4×4
// inside the 7×7 contains the centre, so the answer is the 3×3 at (6, 5).
TEST(FindLargestFlatSquare, NaNHoleCutsTheSquare) {
  HeightMap h = PlateauInRamp();
  h.height_nm[Index(9, 8, kW)] = kNaNf;
  const NormalMap n = ComputeNormals(h, kPixelNm);
  const FlatRegion r = FindLargestFlatSquare(n, h, {}, kMaxTiltDeg, kPixelNm);
  ASSERT_TRUE(r.found);
  EXPECT_EQ(r.side_px, 3);
  EXPECT_EQ(r.x, 6);
  EXPECT_EQ(r.y, 5);
  EXPECT_EQ(r.height_range_nm, 2.0 * 2 + 3.0 * 2);
}

// Tilt maps drawn by hand: '.' flat (0°), '#' steep (10°).
NormalMap Drawn(const std::vector<std::string>& rows) {
  const int w = static_cast<int>(rows[0].size()), h = static_cast<int>(rows.size());
  std::vector<float> tilt;
  for (const std::string& row : rows)
    for (char c : row) tilt.push_back(c == '.' ? 0.f : 10.f);
  return MakeTilts(w, h, tilt);
}
HeightMap ZeroHeights(const NormalMap& n) {
  return MakeHeights(n.width, n.height, [](int, int) { return 0.0; });
}

TEST(FindLargestFlatSquare, TiesGoTopmostThenLeftmost) {
  // Two 3×3 squares on the same rows: the leftmost.
  const NormalMap same_row = Drawn({
      "##########",
      "#...##...#",
      "#...##...#",
      "#...##...#",
      "##########",
  });
  FlatRegion r = FindLargestFlatSquare(same_row, ZeroHeights(same_row), {}, kMaxTiltDeg, kPixelNm);
  EXPECT_EQ(r.side_px, 3);
  EXPECT_EQ(r.x, 1);
  EXPECT_EQ(r.y, 1);
  // A higher square to the right beats a lower one to the left.
  const NormalMap stepped = Drawn({
      "######...#",
      "######...#",
      "#...##...#",
      "#...######",
      "#...######",
  });
  r = FindLargestFlatSquare(stepped, ZeroHeights(stepped), {}, kMaxTiltDeg, kPixelNm);
  EXPECT_EQ(r.side_px, 3);
  EXPECT_EQ(r.x, 6);
  EXPECT_EQ(r.y, 0);
  // A 3×4 flat rectangle holds two 3×3 squares: the upper one.
  const NormalMap tall = Drawn({
      "#####",
      "#...#",
      "#...#",
      "#...#",
      "#...#",
  });
  r = FindLargestFlatSquare(tall, ZeroHeights(tall), {}, kMaxTiltDeg, kPixelNm);
  EXPECT_EQ(r.side_px, 3);
  EXPECT_EQ(r.x, 1);
  EXPECT_EQ(r.y, 1);
}

TEST(FindLargestFlatSquare, NoFlatPixelNotFound) {
  const HeightMap ramp = MakeHeights(8, 6, [](int x, int) { return 1000.0 * x; });
  const NormalMap n = ComputeNormals(ramp, kPixelNm);
  const FlatRegion r = FindLargestFlatSquare(n, ramp, {}, kMaxTiltDeg, kPixelNm);
  EXPECT_FALSE(r.found);
  EXPECT_EQ(r.side_px, 0);
  // All-NaN tilts and an empty map: nothing found either.
  const NormalMap nan_map = MakeTilts(3, 2, std::vector<float>(6, kNaNf));
  EXPECT_FALSE(FindLargestFlatSquare(nan_map, ZeroHeights(nan_map), {}, kMaxTiltDeg, kPixelNm).found);
  EXPECT_FALSE(FindLargestFlatSquare(NormalMap{}, HeightMap{}, {}, kMaxTiltDeg, kPixelNm).found);
  // A single flat pixel is a 1×1 square.
  const NormalMap one = Drawn({"###", "#.#"});
  const FlatRegion single = FindLargestFlatSquare(one, ZeroHeights(one), {}, kMaxTiltDeg, kPixelNm);
  EXPECT_TRUE(single.found);
  EXPECT_EQ(single.side_px, 1);
  EXPECT_EQ(single.x, 1);
  EXPECT_EQ(single.y, 1);
  EXPECT_EQ(single.height_range_nm, 0.0);
}

// The height range skips non-finite heights (normals from another source).
TEST(FindLargestFlatSquare, HeightRangeOverFiniteHeightsOnly) {
  const NormalMap n = MakeTilts(3, 3, std::vector<float>(9, 0.f));
  HeightMap h = MakeHeights(3, 3, [](int x, int y) { return 10.0 * x - 4.0 * y; });
  h.height_nm[Index(2, 0, 3)] = kNaNf;  // would be the maximum, 20
  const FlatRegion r = FindLargestFlatSquare(n, h, {}, kMaxTiltDeg, kPixelNm);
  EXPECT_EQ(r.side_px, 3);
  EXPECT_EQ(r.height_range_nm, 16.0 - (-8.0));  // max at (2, 1), min at (0, 2)
}

// Exhaustive search as the oracle: the largest side first, then row-major
// top-left corners.
FlatRegion BruteForceSquare(const NormalMap& n, double max_tilt) {
  FlatRegion r;
  const auto flat = [&](int x, int y) {
    const float t = n.tilt_deg[Index(x, y, n.width)];
    return std::isfinite(t) && t <= max_tilt;
  };
  for (int s = std::min(n.width, n.height); s >= 1; --s)
    for (int ty = 0; ty + s <= n.height; ++ty)
      for (int tx = 0; tx + s <= n.width; ++tx) {
        bool all = true;
        for (int y = ty; y < ty + s && all; ++y)
          for (int x = tx; x < tx + s && all; ++x) all = flat(x, y);
        if (all) {
          r.found = true;
          r.x = tx;
          r.y = ty;
          r.side_px = s;
          return r;
        }
      }
  return r;
}

TEST(FindLargestFlatSquare, MatchesExhaustiveSearchOnRandomMaps) {
  std::mt19937_64 rng(2024);
  for (int trial = 0; trial < 200; ++trial) {
    std::uniform_int_distribution<int> size(1, 24);
    const int w = size(rng), h = size(rng);
    const double p_flat = 0.5 + 0.45 * (trial % 10) / 9.0;
    std::bernoulli_distribution is_flat(p_flat), is_nan(0.03);
    std::vector<float> tilt(static_cast<std::size_t>(w * h));
    for (float& t : tilt) t = is_nan(rng) ? kNaNf : (is_flat(rng) ? 1.f : 5.f);
    const NormalMap n = MakeTilts(w, h, tilt);
    const FlatRegion dp = FindLargestFlatSquare(n, ZeroHeights(n), {}, kMaxTiltDeg, kPixelNm);
    const FlatRegion oracle = BruteForceSquare(n, kMaxTiltDeg);
    ASSERT_EQ(dp.found, oracle.found) << "trial " << trial << " (" << w << " x " << h << ")";
    EXPECT_EQ(dp.side_px, oracle.side_px) << "trial " << trial;
    EXPECT_EQ(dp.x, oracle.x) << "trial " << trial;
    EXPECT_EQ(dp.y, oracle.y) << "trial " << trial;
  }
}

TEST(FindLargestFlatSquare, RejectsBadArguments) {
  const NormalMap n = MakeTilts(2, 2, std::vector<float>(4, 0.f));
  const HeightMap h = ZeroHeights(n);
  EXPECT_THROW(FindLargestFlatSquare(n, h, {}, kMaxTiltDeg, 0.0), InputError);
  EXPECT_THROW(FindLargestFlatSquare(n, h, {}, kMaxTiltDeg, -1.0), InputError);
  EXPECT_THROW(FindLargestFlatSquare(n, h, {}, std::numeric_limits<double>::quiet_NaN(), kPixelNm), InputError);
  EXPECT_THROW(FindLargestFlatSquare(n, h, {}, -1.0, kPixelNm), InputError);
  EXPECT_THROW(FindLargestFlatSquare(n, h, std::vector<std::uint8_t>(5, 0), kMaxTiltDeg, kPixelNm), InputError);
}

TEST(FitTwoGaussians, EqualQuartilesStillSeparateTheComponents) {
  // 80 % exactly 0° (a quantised height map's flat pixels) and 20 % near 14°:
  // both quartiles are 0, the symmetric start, which EM cannot leave.
  std::vector<double> t(8000, 0.0);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> side(14.0, 1.0);
  for (int i = 0; i < 2000; ++i) t.push_back(side(rng));
  const TwoGaussianFit f = FitTwoGaussians(t);
  EXPECT_NEAR(f.mean_deg[0], 0.0, 0.05);
  EXPECT_NEAR(f.mean_deg[1], 14.0, 0.1);
  EXPECT_NEAR(f.weight[0], 0.8, 0.01);
}

}  // namespace
}  // namespace filmcolor
