// The tabulation path (column-prepared reflectance, separable α, float
// storage) against the straightforward per-node forward model, and the stiff
// and extreme cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "common/table/table_generator.h"
#include "common/core/units.h"
#include "common/io/cie_files.h"

namespace filmcolor {
namespace {

// Float32 storage of Lab (|Lab| ≤ ~130) is exact to ~1e-5.
constexpr double kFloatStorageTol = 2e-5;

FacetModelConfig DefaultConfig(const std::string& grid = "380:780:5") {
  FacetModelConfig c = DefaultFacetModelConfig(WavelengthGrid::Parse(grid, "--wavelengths"));
  return c;
}

const CieData& Cie() {
  static const CieData cie = LoadCieData();
  return cie;
}

TableSpec SmallSpec() {
  TableSpec s;
  s.axes.d0_nm = {0, 20, 118, 300, 3000};
  s.axes.theta_m_deg = {-14, -10, -5, -0.1, 0, 3, 10, 14};
  s.axes.roughness = {0, 30, 1000, 1e4};
  return s;
}

TEST(GenerateTable, EveryNodeMatchesTheStraightforwardModel) {
  const FacetFilmModel model(DefaultConfig(), Cie());
  const TableSpec spec = SmallSpec();
  const Table t = GenerateTable(model, spec);
  const TableAxes& ax = t.axes;
  for (std::size_t id = 0; id < ax.nD0(); ++id)
    for (std::size_t it = 0; it < ax.nTheta(); ++it)
      for (std::size_t ia = 0; ia < ax.nAlpha(); ++ia) {
        const std::size_t node = t.NodeIndex(id, it, ia);
        const auto ref = model.EvaluateNode(ax.d0_nm[id], DegToRad(ax.theta_m_deg[it]), ax.roughness[ia]);
        for (int c = 0; c < 3; ++c) {
          ASSERT_TRUE(std::isfinite(t.lab[node * 3 + c]));
          ASSERT_TRUE(std::isfinite(t.xyz[node * 3 + c]));
          EXPECT_NEAR(t.lab[node * 3 + c], ref.lab[c], kFloatStorageTol * 10) << id << "," << it << "," << ia;
          EXPECT_NEAR(t.xyz[node * 3 + c], ref.xyz[c], kFloatStorageTol * 10) << id << "," << it << "," << ia;
        }
        EXPECT_EQ((t.flags[node] & kNodeNegativeThickness) != 0, ref.negative_thickness);
        EXPECT_EQ((t.flags[node] & kNodeBeyondCutoff) != 0, ref.beyond_cutoff);
        EXPECT_EQ(t.valid[node] == 1, (t.flags[node] & 0x7f) == 0);
      }
}

// The worst |ΔLab| and |ΔXYZ| over every node of `t` against EvaluateNode.
struct WorstNode {
  double lab = 0, xyz = 0;
  std::size_t node = 0;
};
WorstNode WorstAgainstStraightforward(const FacetFilmModel& model, const Table& t) {
  WorstNode worst;
  const TableAxes& ax = t.axes;
  for (std::size_t id = 0; id < ax.nD0(); ++id)
    for (std::size_t it = 0; it < ax.nTheta(); ++it)
      for (std::size_t ia = 0; ia < ax.nAlpha(); ++ia) {
        const std::size_t node = t.NodeIndex(id, it, ia);
        const auto ref = model.EvaluateNode(ax.d0_nm[id], DegToRad(ax.theta_m_deg[it]), ax.roughness[ia]);
        for (int c = 0; c < 3; ++c) {
          const double lab = std::abs(t.lab[node * 3 + c] - ref.lab[c]);
          if (lab > worst.lab) worst.lab = lab, worst.node = node;
          worst.xyz = std::max(worst.xyz, std::abs(t.xyz[node * 3 + c] - ref.xyz[c]));
        }
      }
  return worst;
}

std::vector<double> UniformAxis(double start, double step, std::size_t n) {
  std::vector<double> v(n);
  for (std::size_t k = 0; k < n; ++k) v[k] = start + step * static_cast<double>(k);
  return v;
}

TEST(GenerateTable, LongD0AxisWorstNodeMatchesTheStraightforwardModel) {
  // A uniform D0 axis of 2001 values (0 … 1000 nm at 0.5) is swept by the
  // phasor recurrence (31 re-seeds per θm column); θm = −10° puts D < 0 below
  // D0 = 35.3 nm, so each column's sweep starts after a negative prefix.  The
  // worst node must agree with EvaluateNode to float32 storage,
  // kFloatStorageTol (2e-5): Lab and XYZ (|v| < 128) round to float within
  // 3.8e-6, while the recurrence adds < 1e-12 to R (test_facet_model) and so
  // < 1e-10 to XYZ (Σ W_y = 100).
  const FacetFilmModel model(DefaultConfig(), Cie());
  TableSpec spec;
  spec.axes.d0_nm = UniformAxis(0, 0.5, 2001);
  spec.axes.theta_m_deg = {-10, -3, 0, 5, 10};
  spec.axes.roughness = {0, 30};
  const Table t = GenerateTable(model, spec);
  const WorstNode worst = WorstAgainstStraightforward(model, t);
  const Table::NodeCoords at = t.Coords(worst.node);
  EXPECT_LE(worst.lab, kFloatStorageTol) << "worst node D0 = " << spec.axes.d0_nm[at.iD0]
                                         << " nm, θm = " << spec.axes.theta_m_deg[at.iTheta] << "°";
  EXPECT_LE(worst.xyz, kFloatStorageTol);
}

TEST(GenerateTable, NearlyUniformD0AxisIsEvaluatedExactly) {
  // One value 1e-3 nm off the lattice: the generator must not sweep this axis
  // by the recurrence (which would place that node at the lattice value, a
  // colour error of ~1e-3 in Lab, 50 × kFloatStorageTol) and must instead
  // agree with EvaluateNode to storage precision.
  const FacetFilmModel model(DefaultConfig(), Cie());
  TableSpec spec;
  spec.axes.d0_nm = UniformAxis(100, 0.5, 161);
  spec.axes.d0_nm[10] += 1e-3;
  spec.axes.theta_m_deg = {-5, 0, 5};
  spec.axes.roughness = {0};
  const WorstNode worst = WorstAgainstStraightforward(model, GenerateTable(model, spec));
  EXPECT_LE(worst.lab, kFloatStorageTol);
  EXPECT_LE(worst.xyz, kFloatStorageTol);
}

TEST(GenerateTable, InvalidReasons) {
  const FacetFilmModel model(DefaultConfig(), Cie());
  const Table t = GenerateTable(model, SmallSpec());
  const double cutoff_deg = RadToDeg(model.cutoff_rad());
  // Bodurov's TiO2 peaks at n1 = 2.72 (380 nm): θmax = ½ asin(1/2.72) ≈ 10.7°.
  ASSERT_GT(cutoff_deg, 10.0);
  ASSERT_LT(cutoff_deg, 12.0);
  // D0 = 0, θm = −5°: D = −17.5 nm < 0 → negative thickness, zeros stored.
  const std::size_t neg = t.NodeIndex(0, 2, 0);
  EXPECT_TRUE(t.flags[neg] & kNodeNegativeThickness);
  EXPECT_EQ(t.valid[neg], 0);
  EXPECT_EQ(t.lab[neg * 3], 0.0f);
  // θm = ±14° is beyond the cutoff; ±10° is inside.
  EXPECT_TRUE(t.flags[t.NodeIndex(2, 0, 0)] & kNodeBeyondCutoff);
  EXPECT_TRUE(t.flags[t.NodeIndex(2, 7, 0)] & kNodeBeyondCutoff);
  EXPECT_EQ(t.valid[t.NodeIndex(2, 6, 0)], 1);
  // α = 10⁴ at 10°: w = cos(10°)^1e4 underflows to 0 → black, finite, dark.
  const std::size_t black = t.NodeIndex(2, 6, 3);
  EXPECT_EQ(t.lab[black * 3], 0.0f);
  EXPECT_TRUE(t.flags[black] & kNodeDark);
  EXPECT_EQ(t.valid[black], 0);
  // θm = 0 is the same colour for every α (w = 1).
  for (std::size_t ia = 1; ia < 4; ++ia)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(t.lab[t.NodeIndex(2, 4, ia) * 3 + c], t.lab[t.NodeIndex(2, 4, 0) * 3 + c]);
  // α = 0 keeps the full brightness at every tilt.
  EXPECT_NEAR(t.xyz[t.NodeIndex(2, 3, 0) * 3 + 1],
              model.EvaluateNode(118, DegToRad(-0.1), 0).xyz[1], kFloatStorageTol);
}

TEST(GenerateTable, AllowTrappedKeepsNodesValidWithTrappedWavelengthsDark) {
  FacetModelConfig c = DefaultConfig();
  c.allow_trapped = true;
  const FacetFilmModel model(c, Cie());
  TableSpec spec;
  spec.axes.d0_nm = {118};
  // At 11° (beyond the 10.7° cutoff; sin 22° = 0.375) wavelengths with
  // n1 ≥ 2.67 (the violet end) are trapped, the rest escape: the node is
  // partly trapped, not black.  (At 12° 73 of 81 wavelengths are trapped.)
  spec.axes.theta_m_deg = {10.5, 11};
  spec.axes.roughness = {0};
  spec.store_reflectance = true;
  const Table t = GenerateTable(model, spec);
  EXPECT_EQ(t.valid[t.NodeIndex(0, 1, 0)], 1);
  EXPECT_TRUE(t.flags[t.NodeIndex(0, 1, 0)] & kNodePartlyTrappedInfo);
  // Every wavelength with n1 sin 22° ≥ 1 is trapped → R = 0 there.
  const std::size_t nL = t.grid.size();
  int trapped = 0;
  for (std::size_t l = 0; l < nL; ++l)
    if (model.IsTrapped(l, DegToRad(11))) {
      EXPECT_EQ(t.reflectance[(0 * 2 + 1) * nL + l], 0.0f);
      ++trapped;
    }
  EXPECT_GT(trapped, 0);
  EXPECT_LT(trapped, static_cast<int>(nL));
}

TEST(ScaledXyzToLab, SeparablePathEqualsDirectLab) {
  const Vec3 white = {95.043, 100, 108.88};
  for (const Vec3 xyz0 : {Vec3{20, 30, 40}, Vec3{0.5, 0.2, 0.01}, Vec3{90, 100, 100}})
    for (double w : {1.0, 0.7, 0.01, 1e-4, 1e-9, 0.0}) {
      const Vec3 a = ScaledXyzToLab(xyz0, w, white);
      const Vec3 b = XyzToLab({w * xyz0[0], w * xyz0[1], w * xyz0[2]}, white);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-12) << w;
    }
}

TEST(GenerateTable, SingleNodeAxes) {
  const FacetFilmModel model(DefaultConfig(), Cie());
  TableSpec spec;
  spec.axes.d0_nm = {118};
  spec.axes.theta_m_deg = {0};
  spec.axes.roughness = {30};
  const Table t = GenerateTable(model, spec);
  ASSERT_EQ(t.lab.size(), 3u);
  const auto ref = model.EvaluateNode(118, 0, 30);
  EXPECT_NEAR(t.lab[0], ref.lab[0], kFloatStorageTol);
  EXPECT_EQ(t.valid[0], 1);
}

TEST(GenerateTable, BadAxesAreRefused) {
  const FacetFilmModel model(DefaultConfig(), Cie());
  TableSpec spec = SmallSpec();
  spec.axes.roughness = {-1, 0};
  EXPECT_THROW(GenerateTable(model, spec), InputError);
  spec = SmallSpec();
  spec.axes.d0_nm = {};
  EXPECT_THROW(GenerateTable(model, spec), InputError);
  spec = SmallSpec();
  spec.axes.theta_m_deg = {0, std::nan("")};
  EXPECT_THROW(GenerateTable(model, spec), InputError);
  // Each refusal names the axis (the quantity), not a command-line flag.
  const auto quantity_of = [](const TableAxes& axes) {
    try {
      ValidateAxes(axes);
    } catch (const QuantityError& e) {
      return e.quantity();
    }
    return std::string("(accepted)");
  };
  TableAxes axes = SmallSpec().axes;
  axes.roughness = {-1, 0};
  EXPECT_EQ(quantity_of(axes), kRoughnessAxisQuantity);
  axes = SmallSpec().axes;
  axes.d0_nm = {-2, 0};
  EXPECT_EQ(quantity_of(axes), kD0AxisQuantity);
  axes = SmallSpec().axes;
  axes.theta_m_deg = {-89, 0};
  EXPECT_EQ(quantity_of(axes), kThetaAxisQuantity);
}

TEST(CheckWavelengthStep, ThinFilmsPassAndThickFilmsFail) {
  // ~120 nm films oscillate slowly in λ: 5 nm sampling agrees with 2.5 nm to
  // well under 0.1 ΔE00.  3 µm films oscillate with a ~20 nm period: 5 nm
  // sampling is far off, and the check must say so.
  FacetModelConfig c = DefaultConfig();
  const FacetFilmModel model(c, Cie());
  FacetModelConfig fine = c;
  fine.grid = c.grid.Halved();
  const FacetFilmModel fine_model(fine, Cie());
  TableSpec thin;
  thin.axes.d0_nm = {80, 100, 118, 140, 160};
  thin.axes.theta_m_deg = {-10, -5, 0, 5, 10};
  thin.axes.roughness = {0, 30};
  const StepCheckResult ok = CheckWavelengthStep(GenerateTable(model, thin), fine_model, 64, 7);
  EXPECT_GT(ok.nodes_compared, 0u);
  EXPECT_LT(ok.max_delta_e00, 0.1);
  TableSpec thick = thin;
  thick.axes.d0_nm = {2900, 3000};
  const StepCheckResult bad = CheckWavelengthStep(GenerateTable(model, thick), fine_model, 16, 7);
  EXPECT_GT(bad.max_delta_e00, 0.1);
  EXPECT_GE(bad.d0_nm_at_max, 2900);
}

}  // namespace
}  // namespace filmcolor
