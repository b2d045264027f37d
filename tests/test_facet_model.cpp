// Tests for common/facet_model: the microfacet thin-film forward model of
// docs/model.md §2 (paper eq. 1, escape cutoff, Airy reflectance at film angle
// |θm|, the Neumann–Neumann lobe weight, XYZ and CIELAB).  Checked against:
//   * worked values of eq. 1, the lobe and the cutoff;
//   * the reference path Reflectance (AiryFilmAmplitudes per λ) for the fast
//     column path, for the phasor sweep along D and for EvaluateNode;
//   * the bare Ti/air Fresnel reflectance at D = 0, θm = 0;
//   * the principle model (same Airy formula entered from the ambient side);
//   * the CIE D65 white point on 380:780:5 (tests/data/colour/SOURCES.md);
//   * the paper's qualitative claims (hue follows thickness, not angle).
#include "common/optics/facet_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "common/colour/cie_data.h"
#include "common/io/cie_files.h"
#include "common/colour/colour.h"
#include "common/core/errors.h"
#include "common/io/material_file.h"
#include "common/optics/material.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

// Tolerances, one per comparison kind.
// Two algebraically identical evaluations of the Airy formula (fast column
// path vs reference path): rounding only; R ≤ 1 so absolute.
constexpr double kSamePhysicsAbs = 1e-12;
// Quantities that are the same expression evaluated twice (eq. 1, the lobe,
// the cutoff) against an independent evaluation of the formula.
constexpr double kFormulaAbs = 1e-12;
// Separability: XYZ scaled by w vs XYZ computed with w folded in (relative).
constexpr double kScaledRel = 1e-12;
// CIE white point regression values (README gives 4 decimals; docs/model.md 3).
constexpr double kWhitePointAbs = 1e-3;
// A printed worked value with 4–5 decimals.
constexpr double kWorkedValueAbs = 1e-4;

// A constant, possibly absorbing, index over a wide range.
class ConstantMaterial final : public Material {
 public:
  explicit ConstantMaterial(ComplexIndex n) : n_(n) {}
  ComplexIndex Index(double) const override { return n_; }
  std::string Id() const override { return "test:constant"; }
  double MinWavelengthNm() const override { return 200; }
  double MaxWavelengthNm() const override { return 2000; }

 private:
  ComplexIndex n_;
};

// Bodurov 2016 anatase Sellmeier, written here from docs/model.md §2 "Materials"
// (n² = 1 + 4.6796 λ²/(λ² − 0.2002148²), λ in µm) as an independent check.
double BodurovN(double lambda_nm) {
  const double l2 = (lambda_nm / 1000) * (lambda_nm / 1000);
  return std::sqrt(1 + 4.6796 * l2 / (l2 - 0.2002148 * 0.2002148));
}

const CieData& Cie() {
  static const CieData cie = LoadCieData();
  return cie;
}

FacetModelConfig DefaultConfig(const WavelengthGrid& grid = WavelengthGrid{}) {
  FacetModelConfig c = DefaultFacetModelConfig(grid);
  return c;
}

FacetFilmModel DefaultModel(const WavelengthGrid& grid = WavelengthGrid{}) {
  return FacetFilmModel(DefaultConfig(grid), Cie());
}

// CIELAB hue angle h_ab in degrees (0–360) and chroma C*ab.
double HueDeg(const Vec3& lab) {
  const double h = RadToDeg(std::atan2(lab[2], lab[1]));
  return h < 0 ? h + 360 : h;
}
double Chroma(const Vec3& lab) { return std::hypot(lab[1], lab[2]); }

// Signed smallest difference b − a of two hue angles, in (−180, 180].
double HueDiff(double a, double b) {
  double d = std::fmod(b - a, 360.0);
  if (d > 180) d -= 360;
  if (d <= -180) d += 360;
  return d;
}

// ---------------------------------------------------------------------------
// Free functions
// ---------------------------------------------------------------------------

TEST(LocalThickness, PaperEquationOneWorkedValue) {
  // D0 = 118 nm, L = 200 nm, θm = 5° → 118 + 200 tan 5° = 135.4977 nm.
  const double D = LocalThicknessNm(118, DegToRad(5), 200);
  EXPECT_NEAR(D, 118 + 200 * std::tan(DegToRad(5)), kFormulaAbs);
  EXPECT_NEAR(D, 135.4977, kWorkedValueAbs);
  // Peaks (θm < 0) thin the film by the same amount.
  const double Dm = LocalThicknessNm(118, DegToRad(-5), 200);
  EXPECT_NEAR(Dm, 100.5023, kWorkedValueAbs);
  EXPECT_NEAR(D + Dm, 236, kFormulaAbs);
  // L = 0 (grain mode) keeps D = D0; θm = 0 too.
  EXPECT_EQ(LocalThicknessNm(118, DegToRad(11), 0), 118);
  EXPECT_EQ(LocalThicknessNm(118, 0, 200), 118);
  // The tangent form is the same arithmetic.
  for (const double theta_deg : {-9.5, 0.0, 5.0, 10.25})
    EXPECT_EQ(LocalThicknessFromTanNm(118, std::tan(DegToRad(theta_deg)), 200),
              LocalThicknessNm(118, DegToRad(theta_deg), 200))
        << theta_deg;
}

TEST(LocalThickness, InversesRecoverMacroThicknessAndTilt) {
  // Eq. 1 solved for D0 and for θm: the worked value backwards.
  const double D = LocalThicknessNm(118, DegToRad(5), 200);
  EXPECT_NEAR(MacroThicknessNm(D, DegToRad(5), 200), 118, kFormulaAbs);
  EXPECT_NEAR(RadToDeg(FacetTiltRad(D, 118, 200)), 5, 1e-12);
  // D = 0 on a film of 118 nm: the steepest covered flank, atan(−118/200).
  EXPECT_NEAR(RadToDeg(FacetTiltRad(0, 118, 200)), -30.5406048, 1e-6);
  // Round trips over tilts and thicknesses (analytic identities).
  for (const double theta_deg : {-20.0, -3.5, 0.0, 0.25, 11.0})
    for (const double d0 : {0.0, 80.0, 118.0, 300.0}) {
      const double theta = DegToRad(theta_deg);
      const double d = LocalThicknessNm(d0, theta, 200);
      EXPECT_NEAR(MacroThicknessNm(d, theta, 200), d0, kFormulaAbs) << theta_deg << " " << d0;
      EXPECT_NEAR(FacetTiltRad(d, d0, 200), theta, 1e-12) << theta_deg << " " << d0;
    }
  // L = 0: D0 = D at any tilt.
  EXPECT_EQ(MacroThicknessNm(118, DegToRad(7), 0), 118);
}

TEST(LobeWeight, NeumannNeumannCosinePower) {
  EXPECT_EQ(LobeWeight(0, 30), 1.0);
  EXPECT_EQ(LobeWeight(0, 0), 1.0);
  EXPECT_EQ(LobeWeight(DegToRad(10), 0), 1.0);
  EXPECT_EQ(LobeWeight(DegToRad(-10), 0), 1.0);
  EXPECT_NEAR(LobeWeight(DegToRad(10), 30), std::pow(std::cos(DegToRad(10)), 30), kFormulaAbs);
  EXPECT_NEAR(LobeWeight(DegToRad(10), 30), 0.631748, 1e-6);  // cos(10°)^30, 6 decimals
  // Even in θm (|θm| is the tilt).
  EXPECT_EQ(LobeWeight(DegToRad(-7), 30), LobeWeight(DegToRad(7), 30));
  // Very sharp lobe: underflows to 0, finite and non-negative.
  const double w = LobeWeight(DegToRad(10), 1e4);
  EXPECT_TRUE(std::isfinite(w)) << w;
  EXPECT_GE(w, 0.0);
  EXPECT_LT(w, 1e-60);
  // Monotone in α and in |θm|.
  EXPECT_LT(LobeWeight(DegToRad(10), 40), LobeWeight(DegToRad(10), 30));
  EXPECT_LT(LobeWeight(DegToRad(11), 30), LobeWeight(DegToRad(10), 30));
}

TEST(EscapeCutoff, HalfArcsineOfInverseIndex) {
  EXPECT_NEAR(EscapeCutoffRad(1.0, 2.5), 0.5 * std::asin(1 / 2.5), kFormulaAbs);
  EXPECT_NEAR(RadToDeg(EscapeCutoffRad(1.0, 2.5)), 11.7891, kWorkedValueAbs);
  EXPECT_NEAR(EscapeCutoffRad(1.33, 2.5), 0.5 * std::asin(1.33 / 2.5), kFormulaAbs);
  // Nothing is trapped when the film is not denser than the ambient.
  EXPECT_NEAR(EscapeCutoffRad(1.0, 1.0), kPi / 4, kFormulaAbs);
  EXPECT_NEAR(EscapeCutoffRad(1.5, 1.2), kPi / 4, kFormulaAbs);
}

// ---------------------------------------------------------------------------
// Model construction
// ---------------------------------------------------------------------------

TEST(FacetFilmModel, DefaultFilmCutoff) {
  // The cutoff is set by the largest n1 on the grid.  Bodurov's anatase is
  // normally dispersive, so the maximum is at 380 nm: n = 2.7346 there.
  const FacetFilmModel m = DefaultModel();
  const double n380 = BodurovN(380);
  EXPECT_NEAR(m.max_film_n(), n380, 1e-9) << "max n1 on 380:780:5";
  EXPECT_NEAR(m.cutoff_rad(), 0.5 * std::asin(1 / n380), kFormulaAbs);
  // docs/model.md §2.3 says "≈ 11–12° for TiO2".  With this Sellmeier formula the
  // cutoff is 10.72° (n1 = 2.735 at 380 nm); 11–12° corresponds to
  // n1 = 2.46–2.67 (Bodurov n1 between ~412 nm and ~760 nm).  The exact value
  // is asserted; the "≈ 11–12°" band holds for the mid-visible index
  // (550 nm: n1 = 2.529, cutoff 11.65°), not for the grid maximum.
  EXPECT_NEAR(RadToDeg(m.cutoff_rad()), 10.72, 0.01) << "cutoff for Bodurov TiO2 on 380–780 nm";
  EXPECT_GE(RadToDeg(EscapeCutoffRad(1.0, BodurovN(550))), 11.0);
  EXPECT_LE(RadToDeg(EscapeCutoffRad(1.0, BodurovN(550))), 12.0);
  // Index data reach the model unchanged.
  ASSERT_EQ(m.film_index().size(), m.grid().size());
  for (std::size_t i = 0; i < m.grid().size(); ++i)
    EXPECT_NEAR(m.film_index()[i].real(), BodurovN(m.grid().at(i)), 1e-12) << m.grid().at(i);
}

TEST(FacetFilmModel, ScaledFilmMovesCutoff) {
  // --film-scale 0.8: max n1 = 0.8 · 2.7346 = 2.188 → cutoff 13.6°.
  FacetModelConfig c = DefaultConfig();
  c.film = ScaleIndex(c.film, 0.8);
  const FacetFilmModel m(c, Cie());
  EXPECT_NEAR(m.cutoff_rad(), 0.5 * std::asin(1 / (0.8 * BodurovN(380))), kFormulaAbs);
}

TEST(FacetFilmModel, RejectsBadConfiguration) {
  FacetModelConfig c = DefaultConfig();
  c.ambient_index = 0.5;
  EXPECT_THROW(FacetFilmModel(c, Cie()), InputError);
  // The model names the quantity, not a command-line flag.
  try {
    FacetFilmModel bad(c, Cie());
    ADD_FAILURE() << "n0 = 0.5 accepted";
  } catch (const QuantityError& e) {
    EXPECT_EQ(e.quantity(), kAmbientIndexQuantity);
    EXPECT_EQ(std::string(e.what()), "ambient index n0: expected a finite real index >= 1, got 0.500000");
  }
  c.ambient_index = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(FacetFilmModel(c, Cie()), InputError);
  c = DefaultConfig();
  c.facet_length_nm = -1;
  EXPECT_THROW(FacetFilmModel(c, Cie()), InputError);
  try {
    FacetFilmModel bad(c, Cie());
    ADD_FAILURE() << "L = -1 accepted";
  } catch (const QuantityError& e) {
    EXPECT_EQ(e.quantity(), kFacetLengthQuantity);
    EXPECT_EQ(e.detail(), "expected a finite length >= 0 nm, got -1.000000");
  }
  c = DefaultConfig();
  c.film = nullptr;
  EXPECT_ANY_THROW(FacetFilmModel(c, Cie()));
}

TEST(FacetFilmModel, WhitePointOnDefaultGrid) {
  // Perfect reflector (R = 1, w = 1) on 380:780:5: X = 95.0430, Y = 100,
  // Z = 108.8801 (tests/data/colour/SOURCES.md §2; docs/model.md §2.7).
  const FacetFilmModel m = DefaultModel();
  EXPECT_NEAR(m.weights().white_xyz[0], 95.043, kWhitePointAbs);
  EXPECT_NEAR(m.weights().white_xyz[1], 100.0, kWhitePointAbs);
  EXPECT_NEAR(m.weights().white_xyz[2], 108.880, kWhitePointAbs);
  EXPECT_EQ(m.white_xyz()[0], m.weights().white_xyz[0]);
  EXPECT_EQ(m.white_xyz()[2], m.weights().white_xyz[2]);
  // The same through the model's own integrator.
  const std::vector<double> ones(m.grid().size(), 1.0);
  const Vec3 xyz = m.ReflectanceToXyzScaled(ones.data(), 1.0);
  EXPECT_NEAR(xyz[0], 95.043, kWhitePointAbs);
  EXPECT_NEAR(xyz[1], 100.0, kWhitePointAbs);
  EXPECT_NEAR(xyz[2], 108.880, kWhitePointAbs);
  const Vec3 lab = XyzToLab(xyz, m.white_xyz());
  EXPECT_NEAR(lab[0], 100, 1e-9);
  EXPECT_NEAR(lab[1], 0, 1e-9);
  EXPECT_NEAR(lab[2], 0, 1e-9);
}

// ---------------------------------------------------------------------------
// Reflectance
// ---------------------------------------------------------------------------

TEST(FacetFilmModel, ZeroThicknessFlatFacetIsBareTitanium) {
  // D = 0, θm = 0: R = |(1 − N2)/(1 + N2)|² with N2 the Rakić Ti index.
  const FacetFilmModel m = DefaultModel();
  const auto ti = MaterialFromSpec("Ti-Rakic1998-LD");
  std::vector<double> R(m.grid().size());
  m.Reflectance(0, 0, R.data());
  for (std::size_t i = 0; i < R.size(); ++i) {
    const ComplexIndex N2 = ti->Index(m.grid().at(i));
    const double want = std::norm((1.0 - N2) / (1.0 + N2));
    EXPECT_NEAR(R[i], want, kSamePhysicsAbs) << m.grid().at(i) << " nm";
    EXPECT_GT(R[i], 0.4) << "Ti reflects ~0.5 in the visible";
  }
}

TEST(FacetFilmModel, ColumnPathEqualsReferencePath) {
  // The fast path (prepared Fresnel terms, one exp per λ, s = p shortcut at
  // θm = 0) against AiryFilmAmplitudes per wavelength.  Catches a wrong phase
  // rate, a wrong shortcut (θm = 0.1° must not take it), trapping mismatch.
  for (const WavelengthGrid& grid : {WavelengthGrid{380, 5, 780}, WavelengthGrid{380, 1, 780}}) {
    FacetModelConfig c = DefaultConfig(grid);
    c.allow_trapped = true;
    const FacetFilmModel m(c, Cie());
    std::vector<double> a(grid.size()), b(grid.size());
    for (double deg : {-11.0, -5.0, 0.0, 0.1, 5.0, 11.0}) {
      const FacetColumn col = m.PrepareColumn(DegToRad(deg));
      for (double D : {0.0, 50.0, 135.0, 1000.0, 3000.0}) {
        m.Reflectance(D, DegToRad(deg), a.data());
        m.ColumnReflectance(col, D, b.data());
        double worst = 0;
        for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]));
        EXPECT_LE(worst, kSamePhysicsAbs) << "grid " << grid.ToString() << ", θm = " << deg << "°, D = " << D;
      }
    }
  }
}

TEST(ColumnSweep, LongSweepEqualsReferencePathAtEveryStep) {
  // The phasor recurrence e(D + ΔD) = e(D) · exp(4πi q1 ΔD/λ) over 2001
  // thicknesses (0 … 1000 nm at 0.5 nm, 31 re-seeds) against the reference
  // path (AiryFilmAmplitudes per λ at each D).  Tolerance kSamePhysicsAbs
  // (1e-12): the re-seed every 64 steps bounds the recurrence to ≈ 64 ·
  // 3.6e-16 ≈ 2e-14 relative in e (facet_model.h), and |∂R/∂e| is of order 1
  // here (|r01|, |r12| < 0.8), so the sweep must stay as close to the
  // reference as the one-exponential column path does (measured worst:
  // 1e-14; 8e-14 without the re-seed).  A lossless film (|e| = 1), an
  // absorbing one (|e| decays), and trapped wavelengths.
  struct Case {
    std::shared_ptr<const Material> film;
    double deg;
  };
  const std::vector<Case> cases = {{BuiltinMaterial("TiO2-Bodurov2016"), 0.0},
                                   {BuiltinMaterial("TiO2-Bodurov2016"), -7.0},
                                   {BuiltinMaterial("TiO2-Bodurov2016"), 11.0},
                                   {std::make_shared<ConstantMaterial>(ComplexIndex(2.3, 0.05)), 5.0}};
  constexpr std::size_t kSteps = 2001;
  constexpr double kStepNm = 0.5;
  for (const Case& k : cases) {
    FacetModelConfig c = DefaultConfig();
    c.film = k.film;
    c.allow_trapped = true;
    const FacetFilmModel m(c, Cie());
    const FacetColumn col = m.PrepareColumn(DegToRad(k.deg));
    ColumnSweep sweep(col, kStepNm);
    sweep.Seek(0.0);
    std::vector<double> a(m.grid().size()), b(m.grid().size());
    double worst = 0, D_at_worst = 0;
    for (std::size_t step = 0; step < kSteps; ++step) {
      const double D = kStepNm * static_cast<double>(step);
      ASSERT_NEAR(sweep.D_nm(), D, 1e-12) << "step " << step;
      m.Reflectance(D, DegToRad(k.deg), a.data());
      sweep.Next(b.data());
      for (std::size_t i = 0; i < a.size(); ++i)
        if (std::abs(a[i] - b[i]) > worst) worst = std::abs(a[i] - b[i]), D_at_worst = D;
    }
    EXPECT_LE(worst, kSamePhysicsAbs) << k.film->Id() << ", θm = " << k.deg << "°: worst |ΔR| " << worst
                                      << " at D = " << D_at_worst << " nm";
  }
}

TEST(ColumnSweep, ReseedingBoundsTheRecurrenceOnAVeryLongSweep) {
  // 200 001 steps of 0.005 nm (0 … 1000 nm): the unbounded recurrence would
  // accumulate about 4e-17 per step in R, i.e. ~8e-12 at the end (measured with
  // the re-seed disabled), beyond kSamePhysicsAbs; the re-seed every 64 steps
  // must keep every sampled step within it.  Sampled every 1000th step
  // against the reference path.
  FacetModelConfig c = DefaultConfig();
  const FacetFilmModel m(c, Cie());
  const double theta = DegToRad(5.0);
  const FacetColumn col = m.PrepareColumn(theta);
  constexpr double kStepNm = 0.005;
  ColumnSweep sweep(col, kStepNm);
  sweep.Seek(0.0);
  std::vector<double> a(m.grid().size()), b(m.grid().size());
  double worst = 0;
  for (std::size_t step = 0; step <= 200000; ++step) {
    const double D = sweep.D_nm();
    sweep.Next(b.data());
    if (step % 1000 != 0) continue;
    m.Reflectance(D, theta, a.data());
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]));
  }
  EXPECT_LE(worst, kSamePhysicsAbs) << "worst |ΔR| over 201 sampled steps";
}

TEST(FacetFilmModel, FacetAngleIsFilmAngle) {
  // With a constant lossless film index n1 the facet model at tilt θm equals
  // the principle model entered from the ambient at θ0 = asin(n1 sin θm / n0)
  // (same Snell invariant s = n1 sin θm).  Catches θ1 = 2|θm|, s = sin θ1
  // without n1, the sign of θm leaking into s.
  for (double n1 : {2.2, 2.5}) {
    FacetModelConfig c = DefaultConfig();
    c.film = std::make_shared<ConstantMaterial>(n1);
    const FacetFilmModel m(c, Cie());
    std::vector<double> a(m.grid().size()), b(m.grid().size());
    for (double deg : {-9.0, 3.0, 9.0})
      for (double D : {0.0, 118.0, 400.0}) {
        m.Reflectance(D, DegToRad(deg), a.data());
        m.PrincipleReflectance(D, std::asin(n1 * std::sin(DegToRad(std::abs(deg)))), b.data());
        for (std::size_t i = 0; i < a.size(); ++i)
          ASSERT_NEAR(a[i], b[i], kSamePhysicsAbs) << "n1 " << n1 << ", θm " << deg << "°, D " << D << ", λ "
                                                   << m.grid().at(i);
      }
  }
}

TEST(FacetFilmModel, PrincipleModelAtNormalIncidenceEqualsFacetModelAtZeroTilt) {
  const FacetFilmModel m = DefaultModel();
  std::vector<double> a(m.grid().size()), b(m.grid().size());
  for (double D : {0.0, 80.0, 118.0, 160.0, 1000.0}) {
    m.Reflectance(D, 0, a.data());
    m.PrincipleReflectance(D, 0, b.data());
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], kSamePhysicsAbs) << D << ", " << i;
  }
  // At oblique incidence the two differ (θ0 = 10° in the ambient is not a 10°
  // facet), so the comparison above can fail.
  m.Reflectance(118, DegToRad(10), a.data());
  m.PrincipleReflectance(118, DegToRad(10), b.data());
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]));
  EXPECT_GT(worst, 1e-3);
}

TEST(FacetFilmModel, ReflectanceIsEvenInTilt) {
  const FacetFilmModel m = DefaultModel();
  std::vector<double> a(m.grid().size()), b(m.grid().size());
  m.Reflectance(135, DegToRad(7), a.data());
  m.Reflectance(135, DegToRad(-7), b.data());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]) << i;
}

TEST(FacetFilmModel, TrappedWavelengthsReflectNothing) {
  // Between the cutoff (10.72°, set by n1(380 nm)) and ½ asin(1/n1(780 nm))
  // = 12.0°, short wavelengths are trapped and long ones escape.
  FacetModelConfig c = DefaultConfig();
  c.allow_trapped = true;
  const FacetFilmModel m(c, Cie());
  std::vector<double> a(m.grid().size()), b(m.grid().size());
  const double cutoff_deg = RadToDeg(m.cutoff_rad());
  const double all_trapped_deg = RadToDeg(EscapeCutoffRad(1.0, BodurovN(780)));
  ASSERT_LT(cutoff_deg, all_trapped_deg);
  for (double deg : {-11.5, 11.0, 11.5, -11.9, 13.0}) {
    const double th = DegToRad(deg);
    const FacetColumn col = m.PrepareColumn(th);
    EXPECT_TRUE(col.beyond_cutoff) << deg;
    m.Reflectance(135, th, a.data());
    m.ColumnReflectance(col, 135, b.data());
    std::size_t n_trapped = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double n1 = BodurovN(m.grid().at(i));
      const bool want = n1 * std::sin(2 * std::abs(th)) >= 1.0;
      EXPECT_EQ(m.IsTrapped(i, th), want) << deg << "°, " << m.grid().at(i) << " nm";
      EXPECT_EQ(col.trapped[i] != 0, want) << deg << "°, " << m.grid().at(i) << " nm";
      if (want) {
        ++n_trapped;
        EXPECT_EQ(a[i], 0.0) << "reference path, " << deg << "°, " << m.grid().at(i) << " nm";
        EXPECT_EQ(b[i], 0.0) << "column path, " << deg << "°, " << m.grid().at(i) << " nm";
      } else {
        EXPECT_GT(a[i], 0.0) << deg << "°, " << m.grid().at(i) << " nm";
      }
    }
    EXPECT_EQ(col.any_trapped, n_trapped > 0);
    if (std::abs(deg) < all_trapped_deg) {
      EXPECT_GT(n_trapped, 0u) << deg;
      EXPECT_LT(n_trapped, a.size()) << deg;
    } else {
      EXPECT_EQ(n_trapped, a.size()) << deg;
    }
    const FacetFilmModel::NodeColour node = m.EvaluateNode(135 - 200 * std::tan(th), th, 30);
    EXPECT_TRUE(node.beyond_cutoff);
    EXPECT_TRUE(node.partly_trapped);
  }
  // Inside the cutoff nothing is trapped.
  for (double deg : {0.0, 5.0, -10.0, 10.7}) {
    for (std::size_t i = 0; i < m.grid().size(); ++i) EXPECT_FALSE(m.IsTrapped(i, DegToRad(deg))) << deg;
    EXPECT_FALSE(m.PrepareColumn(DegToRad(deg)).beyond_cutoff) << deg;
    EXPECT_FALSE(m.EvaluateNode(118, DegToRad(deg), 30).partly_trapped) << deg;
  }
}

// Sin 2|θm| falls again past 45°, so the bare index test let 80°
// and 85° facets "escape" (Y = 445 and 298 against a white of 100).  Every
// facet steeper than the cutoff is trapped, up to 90°, for any film index
// (an index-matched film, n1 <= n0, has its cutoff at 45°).
TEST(FacetFilmModel, EveryFacetBeyondTheCutoffIsTrappedUpToNinetyDegrees) {
  const FacetFilmModel m = DefaultModel();
  for (double deg : {11.0, 30.0, 44.9, 45.0, 60.0, 80.0, 85.0, 89.9}) {
    const double th = deg * kPi / 180;
    for (double sign : {1.0, -1.0}) {
      EXPECT_TRUE(m.PrepareColumn(sign * th).beyond_cutoff) << deg;
      EXPECT_TRUE(m.EvaluateNode(118, sign * th, 0).beyond_cutoff) << deg;
    }
  }
  FacetModelConfig c = DefaultFacetModelConfig();
  c.ambient_index = 3.0;  // above the film's index: no total reflection, only the 45° limit
  const FacetFilmModel matched(c, LoadCieData());
  EXPECT_FALSE(matched.PrepareColumn(44.0 * kPi / 180).beyond_cutoff);
  EXPECT_TRUE(matched.PrepareColumn(46.0 * kPi / 180).beyond_cutoff);
  EXPECT_TRUE(matched.PrepareColumn(80.0 * kPi / 180).beyond_cutoff);
}

TEST(FacetFilmModel, TrappingStartsStrictlyBeyondCutoff) {
  // facet_model.h: nodes with |θm| > θmax are the ones flagged; trapped
  // wavelengths are the documented behaviour of those nodes only.  So a node
  // that is not beyond the cutoff must not have a trapped wavelength, also at
  // |θm| = θmax itself and one ulp either side.  (The table generator keeps
  // such a node valid with allow_trapped = false.)
  const FacetFilmModel m = DefaultModel();
  std::vector<double> thetas;
  double t = m.cutoff_rad();
  for (int k = 0; k < 3; ++k) t = std::nextafter(t, 0.0);
  for (int k = 0; k < 7; ++k, t = std::nextafter(t, 1.0)) thetas.push_back(t);
  for (double th : thetas)
    for (double sign : {1.0, -1.0}) {
      const FacetFilmModel::NodeColour node = m.EvaluateNode(118, sign * th, 30);
      const FacetColumn col = m.PrepareColumn(sign * th);
      EXPECT_EQ(node.beyond_cutoff, col.beyond_cutoff);
      if (!node.beyond_cutoff) {
        EXPECT_FALSE(node.partly_trapped)
            << "θm = " << sign * th << " rad (cutoff " << m.cutoff_rad() << " rad, Δ = " << th - m.cutoff_rad()
            << "): not beyond the cutoff, yet λ = " << m.grid().at(0) << " nm is trapped (n1 sin 2|θm| = "
            << m.film_index()[0].real() * std::sin(2 * th) << ")";
        EXPECT_FALSE(col.any_trapped) << "θm = " << sign * th;
      } else {
        EXPECT_TRUE(node.partly_trapped) << "θm = " << sign * th;
      }
    }
}

// ---------------------------------------------------------------------------
// EvaluateNode
// ---------------------------------------------------------------------------

TEST(FacetFilmModel, EvaluateNodeIsReflectanceWeightXyzLab) {
  const FacetFilmModel m = DefaultModel();
  std::vector<double> R(m.grid().size());
  for (double deg : {-8.0, 0.0, 4.0}) {
    const double th = DegToRad(deg);
    const FacetFilmModel::NodeColour node = m.EvaluateNode(118, th, 30);
    const double D = 118 + 200 * std::tan(th);
    EXPECT_NEAR(node.D_nm, D, kFormulaAbs);
    m.Reflectance(D, th, R.data());
    const auto xyz = ReflectanceToXyz(m.weights(), R.data(), R.size());
    const double w = std::pow(std::cos(th), 30);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(node.xyz[k], w * xyz[k], kScaledRel * xyz[k]) << deg << ", " << k;
    const Vec3 lab = XyzToLab(node.xyz, m.white_xyz());
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(node.lab[k], lab[k], 1e-12) << deg << ", " << k;
    EXPECT_FALSE(node.negative_thickness);
    EXPECT_FALSE(node.beyond_cutoff);
  }
}

TEST(FacetFilmModel, LobeOnlyScalesXyz) {
  // Separability (docs/model.md §2): xyz(D0, θm, α) = w(θm, α) · xyz(D0, θm, 0).
  const FacetFilmModel m = DefaultModel();
  for (double deg : {-10.0, -3.0, 0.0, 2.5, 10.0})
    for (double alpha : {1.0, 30.0, 100.0}) {
      const double th = DegToRad(deg);
      const Vec3 a = m.EvaluateNode(118, th, alpha).xyz;
      const Vec3 b = m.EvaluateNode(118, th, 0).xyz;
      const double w = LobeWeight(th, alpha);
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(a[k], w * b[k], kScaledRel * std::abs(w * b[k]))
            << "θm " << deg << "°, α " << alpha << ", component " << k;
    }
  // α changes lightness, not chromaticity: same xy.
  const Vec3 a = m.EvaluateNode(118, DegToRad(8), 30).xyz, b = m.EvaluateNode(118, DegToRad(8), 0).xyz;
  EXPECT_LT(a[1], b[1]);
  EXPECT_NEAR(XyzToXy(a)[0], XyzToXy(b)[0], 1e-12);
  EXPECT_NEAR(XyzToXy(a)[1], XyzToXy(b)[1], 1e-12);
}

TEST(FacetFilmModel, NegativeThicknessNodeIsFlaggedZero) {
  // D0 = 10, θm = −10°, L = 200: D = 10 − 35.27 = −25.27 nm.
  const FacetFilmModel m = DefaultModel();
  const FacetFilmModel::NodeColour node = m.EvaluateNode(10, DegToRad(-10), 30);
  EXPECT_TRUE(node.negative_thickness);
  EXPECT_NEAR(node.D_nm, 10 - 200 * std::tan(DegToRad(10)), kFormulaAbs);
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(std::isfinite(node.xyz[k]));
    EXPECT_EQ(node.xyz[k], 0.0) << k;
    EXPECT_TRUE(std::isfinite(node.lab[k]));
    EXPECT_EQ(node.lab[k], 0.0) << k;
  }
  // The mirror node (groove) is fine, and D = 0 exactly is a valid node (the
  // bare substrate), not a negative one.
  EXPECT_FALSE(m.EvaluateNode(10, DegToRad(10), 30).negative_thickness);
  const FacetFilmModel::NodeColour bare = m.EvaluateNode(0, 0, 30);
  EXPECT_FALSE(bare.negative_thickness);
  EXPECT_GT(bare.xyz[1], 40.0) << "bare Ti, Y ≈ 50";
}

// ---------------------------------------------------------------------------
// The paper's claims (section 0, item 3)
// ---------------------------------------------------------------------------

TEST(FacetFilmModel, PaperFilmIsChromaticAndHueFollowsThickness) {
  const FacetFilmModel m = DefaultModel();
  const FacetFilmModel::NodeColour node = m.EvaluateNode(118, 0, 0);
  EXPECT_GT(Chroma(node.lab), 10.0) << "Lab " << node.lab[0] << ", " << node.lab[1] << ", " << node.lab[2];
  // Unwrapped hue over D = 80…160 nm in 1 nm steps.  The unwrapping is only
  // meaningful if hue moves little per step (C*ab stays ≥ 6 on this range,
  // steps are ~5°), so that is asserted too.
  double hue = HueDeg(m.EvaluateNode(80, 0, 0).lab), lo = hue, hi = hue;
  for (double D = 81; D <= 160; D += 1) {
    const double h = HueDeg(m.EvaluateNode(D, 0, 0).lab);
    EXPECT_LT(std::abs(HueDiff(hue, h)), 30.0) << "hue jump at D = " << D << " nm";
    hue += HueDiff(hue, h);
    lo = std::min(lo, hue);
    hi = std::max(hi, hue);
  }
  EXPECT_GE(hi - lo, 60.0) << "hue range over D = 80–160 nm: " << lo << "° … " << hi << "°";
  std::printf("  D0 = 118 nm, θm = 0: L* %.2f a* %.2f b* %.2f, C*ab %.2f, h_ab %.1f°\n", node.lab[0],
              node.lab[1], node.lab[2], Chroma(node.lab), HueDeg(node.lab));
  std::printf("  hue over D = 80–160 nm spans %.1f° (unwrapped %.1f° … %.1f°)\n", hi - lo, lo, hi);
}

TEST(FacetFilmModel, PaperHueDependsLittleOnIncidence) {
  // Principle model, D = 118 nm, incidence 0–30°: hue moves < 25°.
  const FacetFilmModel m = DefaultModel();
  std::vector<double> R(m.grid().size());
  m.PrincipleReflectance(118, 0, R.data());
  const double h0 = HueDeg(XyzToLab(m.ReflectanceToXyzScaled(R.data(), 1), m.white_xyz()));
  double worst = 0, worst_deg = 0;
  for (double deg = 1; deg <= 30; deg += 1) {
    m.PrincipleReflectance(118, DegToRad(deg), R.data());
    const double h = HueDeg(XyzToLab(m.ReflectanceToXyzScaled(R.data(), 1), m.white_xyz()));
    if (std::abs(HueDiff(h0, h)) > worst) {
      worst = std::abs(HueDiff(h0, h));
      worst_deg = deg;
    }
  }
  EXPECT_LT(worst, 25.0) << "largest hue change " << worst << "° at θ0 = " << worst_deg << "°";
  std::printf("  D = 118 nm, θ0 = 0–30°: largest hue change %.2f° (at %.0f°), h(0°) = %.1f°\n", worst, worst_deg,
              h0);
}

}  // namespace
}  // namespace filmcolor
