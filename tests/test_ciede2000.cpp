// CIEDE2000 against Sharma, Wu & Dalal (2005) Table 1: all 34 pairs, every
// intermediate term, from tests/data/colour/ciede2000_sharma.csv.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include "common/colour/ciede2000.h"
#include "tests/test_paths.h"

namespace filmcolor {
namespace {

constexpr double kTableTol = 1e-4;  // Table 1 prints 4 decimals (rounding: 5e-5)
// Pairs 21–24 were computed by Sharma from unrounded a2, b2 (README caveat):
// their intermediate h′/C′ from the 4-decimal inputs differ by up to 1.1e-3.
constexpr double kRoundedInputTol = 1.2e-3;

std::vector<std::vector<double>> ReadCsv(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::vector<double>> rows;
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) row.push_back(std::stod(cell));
    rows.push_back(row);
  }
  return rows;
}

TEST(DeltaE2000, SharmaTable1AllPairsAndTerms) {
  const auto rows = ReadCsv(filmcolor_test::DataDir() + "/colour/ciede2000_sharma.csv");
  ASSERT_EQ(rows.size(), 34u);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    const int pair = static_cast<int>(i) + 1;
    const Vec3 lab1 = {r[0], r[1], r[2]}, lab2 = {r[3], r[4], r[5]};
    const DeltaE2000Terms t = DeltaE2000Detailed(lab1, lab2);
    EXPECT_NEAR(t.dE00, r[6], kTableTol) << "pair " << pair;
    const double tol = (pair >= 21 && pair <= 24) ? kRoundedInputTol : kTableTol;
    EXPECT_NEAR(t.a1p, r[7], tol) << "pair " << pair;
    EXPECT_NEAR(t.C1p, r[8], tol) << "pair " << pair;
    EXPECT_NEAR(t.h1p_deg, r[9], tol) << "pair " << pair;
    EXPECT_NEAR(t.a2p, r[10], tol) << "pair " << pair;
    EXPECT_NEAR(t.C2p, r[11], tol) << "pair " << pair;
    EXPECT_NEAR(t.h2p_deg, r[12], tol) << "pair " << pair;
    EXPECT_NEAR(t.hbarp_deg, r[13], tol) << "pair " << pair;
    EXPECT_NEAR(t.G, r[14], kTableTol) << "pair " << pair;
    EXPECT_NEAR(t.T, r[15], kTableTol) << "pair " << pair;
    EXPECT_NEAR(t.SL, r[16], kTableTol) << "pair " << pair;
    EXPECT_NEAR(t.SC, r[17], kTableTol) << "pair " << pair;
    EXPECT_NEAR(t.SH, r[18], kTableTol) << "pair " << pair;
    EXPECT_NEAR(t.RT, r[19], kTableTol) << "pair " << pair;
    // Symmetry: ΔE00(a, b) = ΔE00(b, a).
    EXPECT_NEAR(DeltaE2000(lab2, lab1), t.dE00, 1e-12) << "pair " << pair;
  }
}

TEST(DeltaE2000, SharmaPairs21To24FromFullPrecisionInputs) {
  const auto rows =
      ReadCsv(filmcolor_test::DataDir() + "/colour/ciede2000_sharma_pairs21-24_full_precision.csv");
  ASSERT_EQ(rows.size(), 4u);
  for (const auto& r : rows) {
    const DeltaE2000Terms t = DeltaE2000Detailed({r[1], r[2], r[3]}, {r[4], r[5], r[6]});
    EXPECT_NEAR(t.dE00, r[7], 1e-6) << "pair " << r[0];
    EXPECT_NEAR(t.h2p_deg, r[8], 1e-6) << "pair " << r[0];
    EXPECT_NEAR(t.hbarp_deg, r[9], 1e-6) << "pair " << r[0];
    EXPECT_NEAR(t.C2p, r[10], 1e-6) << "pair " << r[0];
    EXPECT_NEAR(t.a2p, r[11], 1e-6) << "pair " << r[0];
  }
}

TEST(DeltaE2000, Pair14OppositeHuesTakeTheFirstBranch) {
  // Hues exactly 180° apart: Sharma's published h̄′ = 180.0345 and ΔE00 = 4.8045.
  const DeltaE2000Terms t = DeltaE2000Detailed({50, -0.001, 2.49}, {50, 0.001, -2.49});
  EXPECT_NEAR(t.hbarp_deg, 180.0345, 1e-4);
  EXPECT_NEAR(t.dE00, 4.8045, 1e-4);
  // And the same pair mirrored (b signs swapped) gives the same difference.
  EXPECT_NEAR(DeltaE2000({50, 0.001, -2.49}, {50, -0.001, 2.49}), 4.8045, 1e-4);
}

TEST(DeltaE2000, IdenticalAndAchromaticColours) {
  EXPECT_DOUBLE_EQ(DeltaE2000({50, 10, -10}, {50, 10, -10}), 0.0);
  EXPECT_DOUBLE_EQ(DeltaE2000({0, 0, 0}, {0, 0, 0}), 0.0);
  // Two greys differ by lightness only: ΔE00 = ΔL / SL.
  const double L1 = 40, L2 = 60, Lbar = 50;
  const double SL = 1 + 0.015 * (Lbar - 50) * (Lbar - 50) / std::sqrt(20 + (Lbar - 50) * (Lbar - 50));
  EXPECT_NEAR(DeltaE2000({L1, 0, 0}, {L2, 0, 0}), (L2 - L1) / SL, 1e-12);
}

TEST(DeltaE2000, FastFormEqualsTheDetailedFormula) {
  // DeltaE2000 (the search's inner loop) against DeltaE2000Detailed (the
  // term-by-term transcription checked against Sharma's Table 1).
  std::mt19937_64 rng(2005);
  std::uniform_real_distribution<double> L(0, 100), ab(-128, 128), small(-3, 3);
  for (int i = 0; i < 200000; ++i) {
    const Vec3 a = {L(rng), ab(rng), ab(rng)};
    // Half the pairs near each other (the search's regime), half anywhere.
    const Vec3 b = (i % 2) ? Vec3{a[0] + small(rng), a[1] + small(rng), a[2] + small(rng)}
                           : Vec3{L(rng), ab(rng), ab(rng)};
    const double ref = DeltaE2000Detailed(a, b).dE00;
    ASSERT_NEAR(DeltaE2000(a, b), ref, 1e-12 * std::max(1.0, ref)) << i;
  }
  // Achromatic and opposite-hue cases.
  for (const auto& [a, b] : std::vector<std::pair<Vec3, Vec3>>{
           {{50, 0, 0}, {60, 0, 0}}, {{50, 0, 0}, {50, 3, -2}}, {{50, -0.001, 2.49}, {50, 0.001, -2.49}}})
    EXPECT_NEAR(DeltaE2000(a, b), DeltaE2000Detailed(a, b).dE00, 1e-12);
}

TEST(DeltaE2000, NaNPropagates) {
  EXPECT_TRUE(std::isnan(DeltaE2000({std::nan(""), 0, 0}, {50, 0, 0})));
  EXPECT_TRUE(std::isnan(DeltaE2000({50, 0, 0}, {50, std::nan(""), 1})));
}

// The linearised metric against the exact formula: for a difference d of
// size h from a colour, ΔE00² − dᵀQd is O(h³), so their ratio tends to 1
// as h shrinks (checked at h = 1e-4: within 1e-3), for colours across the
// space, a neutral one and the blue region where R_T matters.
TEST(DeltaE2000, LinearisedMetricIsTheExactFormulasSecondOrderTerm) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> unit(0.0, 1.0);
  const std::vector<Vec3> colours = {{50, 2.6772, -79.7751}, {50, 0, 0},      {61, 40, 35},
                                     {30, -20, 10},          {80, -5, 60},    {45, 10, -45},
                                     {90, 1, 1},             {20, 60, -20}};
  for (const Vec3& lab : colours) {
    const Ciede2000Quadratic q = LinearisedDeltaE2000(lab);
    for (int k = 0; k < 20; ++k) {
      const double h = 1e-4;
      const Vec3 d{h * unit(rng), h * unit(rng), h * unit(rng)};
      const Vec3 other{lab[0] + d[0], lab[1] + d[1], lab[2] + d[2]};
      const double exact = DeltaE2000(lab, other);
      const double quadratic = q.wL * d[0] * d[0] + q.qaa * d[1] * d[1] + q.qab * d[1] * d[2] + q.qbb * d[2] * d[2];
      ASSERT_GT(quadratic, 0);
      EXPECT_NEAR(exact * exact / quadratic, 1.0, 1e-3) << lab[0] << " " << lab[1] << " " << lab[2];
    }
  }
}

}  // namespace
}  // namespace filmcolor
