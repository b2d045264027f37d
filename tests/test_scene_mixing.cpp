// `lutgen scene`'s mixing departures and a turned specimen
// (lutgen/scene_mixing.h).  Checked against: the analytic mix of a PSF
// across a straight boundary (erfc for the Gaussian, the circular segment for
// the disc), a brute-force convolution of the in-focus radiance, the identity
// of demosaicing a uniform field and the bilinear rule at an edge, the JPEG
// quantisation bound on luma (ITU-T T.81 A.3.3 and the quantisation tables
// libjpeg scales, T.81 K.1), the vector geometry of a turned facet against its
// in-plane and quadrature closed forms, and a flat specimen's height map.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "common/colour/ciede2000.h"
#include "common/colour/colour.h"
#include "common/core/errors.h"
#include "common/core/units.h"
#include "common/io/cie_files.h"
#include "common/io/image_codecs.h"
#include "common/io/image_io.h"
#include "common/io/truth_io.h"
#include "common/optics/facet_model.h"
#include "lutgen/lutgen_app.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "lutgen/scene_mixing.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

const FacetFilmModel& Model() {
  static const FacetFilmModel model(DefaultFacetModelConfig(), LoadCieData());
  return model;
}

// A two-colour field split at x = split (left a, right b), [y][x][3].
std::vector<float> Split(int w, int h, int split, const Vec3& a, const Vec3& b) {
  std::vector<float> f(3 * PixelCount(w, h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        f[3 * (static_cast<std::size_t>(y) * w + x) + c] = static_cast<float>(x < split ? a[c] : b[c]);
  return f;
}

TEST(Defocus, KernelsSumToOne) {
  for (DefocusPsf psf : {DefocusPsf::kDisc, DefocusPsf::kGaussian})
    for (double r : {0.3, 1.0, 2.5, 6.0}) {
      const DefocusKernel k = MakeDefocusKernel(psf, r);
      double sum = 0;
      for (double w : k.taps) {
        EXPECT_GE(w, 0.0);
        sum += w;
      }
      EXPECT_NEAR(sum, 1.0, 1e-12) << DefocusPsfName(psf) << " " << r;
    }
}

TEST(Defocus, TwoGrainsMixAcrossTheirBoundaryAsThePsfIntegralSays) {
  // Grain A (x < 32) and grain B; the pixel whose centre is j + ½ px left of
  // the boundary takes the fraction of the PSF beyond it.
  const int w = 64, h = 40, split = 32;
  const Vec3 a{20, 30, 40}, b{60, 50, 10};
  const std::vector<float> field = Split(w, h, split, a, b);
  for (double r : {1.0, 2.5, 4.0}) {
    // Gaussian of SD r, pixel-integrated: ½ erfc((j + ½)/(r√2)), less the
    // truncation at 4r (< 7e-5 of the total, renormalised).
    const DefocusKernel g = MakeDefocusKernel(DefocusPsf::kGaussian, r);
    const std::vector<float> gb = DefocusRadiance(g, w, h, field);
    // The pillbox of radius r: the circular segment beyond the line at
    // distance d = j + ½, (r² acos(d/r) − d √(r² − d²)) / (π r²); the
    // 16 × 16 sub-samples of the disc's rim cost up to ~1e-3.
    const DefocusKernel d = MakeDefocusKernel(DefocusPsf::kDisc, r);
    const std::vector<float> db = DefocusRadiance(d, w, h, field);
    for (int j = 0; j < 8; ++j) {
      const double dist = j + 0.5;
      const double gauss_frac = 0.5 * std::erfc(dist / (r * std::sqrt(2.0)));
      const double disc_frac =
          dist >= r ? 0.0 : (r * r * std::acos(dist / r) - dist * std::sqrt(r * r - dist * dist)) / (kPi * r * r);
      const std::size_t i = 3 * (static_cast<std::size_t>(h / 2) * w + static_cast<std::size_t>(split - 1 - j));
      for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(gb[i + c], (1 - gauss_frac) * a[c] + gauss_frac * b[c], 1e-4 * 60)
            << "gaussian r " << r << " j " << j << " c " << c;
        EXPECT_NEAR(db[i + c], (1 - disc_frac) * a[c] + disc_frac * b[c], 2e-3 * 60)
            << "disc r " << r << " j " << j << " c " << c;
      }
    }
  }
}

TEST(Defocus, TheSceneIsTheInFocusRadianceThroughThePsf) {
  // The truth colour of a defocused scene is the in-focus one convolved,
  // here by brute force with clamped edges; the truth's mixed bit is set
  // exactly where a tap of another grain (or dust) reaches.
  SceneOptions o;
  o.width = 48;
  o.height = 40;
  o.noise_dn = 0;
  o.dust_fraction = 0.02;
  const Scene sharp = RenderScene(Model(), o);
  o.mixing.defocus_px = 1.5;
  const Scene blurred = RenderScene(Model(), o);
  EXPECT_EQ(sharp.theta_m_deg, blurred.theta_m_deg);
  const DefocusKernel k = MakeDefocusKernel(DefocusPsf::kDisc, 1.5);
  std::size_t mixed = 0;
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) {
      double acc[3] = {0, 0, 0};
      bool other = false;
      const std::size_t i = static_cast<std::size_t>(y) * o.width + x;
      for (int dy = -k.radius; dy <= k.radius; ++dy)
        for (int dx = -k.radius; dx <= k.radius; ++dx) {
          const std::size_t j = static_cast<std::size_t>(std::clamp(y + dy, 0, o.height - 1)) * o.width +
                                static_cast<std::size_t>(std::clamp(x + dx, 0, o.width - 1));
          for (int c = 0; c < 3; ++c) acc[c] += k.At(dx, dy) * sharp.xyz_model[3 * j + c];
          // A pixel's source: dust (all dust alike) or its grain.
          const auto source = [&](std::size_t p) { return sharp.mask[p] == 7 ? -8 : sharp.grain_id[p]; };
          if (k.At(dx, dy) > 0 && source(j) != source(i)) other = true;
        }
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(blurred.xyz_model[3 * i + c], acc[c], 1e-4) << x << "," << y;
      ASSERT_EQ((blurred.mixed[i] & kMixedDefocus) != 0, other) << x << "," << y;
      mixed += other;
    }
  // 4-px grains: most pixels lie within 2 px of another grain.
  EXPECT_GT(mixed, blurred.mixed.size() / 2);
  EXPECT_TRUE(sharp.mixed.empty());
}

TEST(Bayer, DemosaicingAUniformFieldIsTheIdentity) {
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{2, 2}, {7, 5}, {16, 9}}) {
    std::vector<Vec3> field(PixelCount(w, h), Vec3{0.21, 0.734, 0.0937});
    const std::vector<Vec3> before = field;
    BayerMosaicDemosaic(w, h, field);
    EXPECT_EQ(field, before) << w << "x" << h;
  }
}

TEST(Bayer, ASteppedFieldFollowsTheBilinearRule) {
  // Left (x < 4) a, right b.  (3, 0) is a green site in a red row: its red
  // is the mean of (2, 0) and (4, 0), one from each side; its blue the mean
  // of (3, ±1), mirrored at the top: both a.  (4, 1) is green in a blue row:
  // its blue the mean of (3, 1) and (5, 1).
  const int w = 8, h = 6;
  const Vec3 a{0.1, 0.2, 0.3}, b{0.7, 0.5, 0.4};
  std::vector<Vec3> field(PixelCount(w, h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) field[static_cast<std::size_t>(y) * w + x] = x < 4 ? a : b;
  BayerMosaicDemosaic(w, h, field);
  const auto at = [&](int x, int y) { return field[static_cast<std::size_t>(y) * w + x]; };
  EXPECT_DOUBLE_EQ(at(3, 0)[0], 0.5 * (a[0] + b[0]));
  EXPECT_DOUBLE_EQ(at(3, 0)[1], a[1]);
  EXPECT_DOUBLE_EQ(at(3, 0)[2], a[2]);
  EXPECT_DOUBLE_EQ(at(4, 1)[2], 0.5 * (a[2] + b[2]));
  // (4, 0), a red site on the right: its green the mean of its 4 edge
  // neighbours, one of them (3, 0) on the left.
  EXPECT_DOUBLE_EQ(at(4, 0)[1], 0.25 * (a[1] + 3 * b[1]));
  // Far from the step nothing mixes.
  EXPECT_EQ(at(0, 2), a);
  EXPECT_EQ(at(7, 3), b);
}

TEST(Bayer, AUniformSceneIsUnchangedAndAGrainySceneMixesAtItsBoundaries) {
  SceneOptions o;
  o.width = 40;
  o.height = 32;
  o.noise_dn = 0;
  // Every facet flat: one colour over the whole frame.
  o.tilt_centre_weight = 1;
  o.tilt_centre_sd_deg = 0;
  const Scene plain = RenderScene(Model(), o);
  o.mixing.bayer = true;
  const Scene mosaic = RenderScene(Model(), o);
  EXPECT_EQ(plain.image.rgb, mosaic.image.rgb);
  // The default tilts: boundary pixels change, interior ones (whose 3 × 3
  // neighbourhood is one grain) keep their codes.
  SceneOptions g;
  g.width = 40;
  g.height = 32;
  g.noise_dn = 0;
  g.grain_size_px = 8;
  const Scene sharp = RenderScene(Model(), g);
  g.mixing.bayer = true;
  const Scene demosaiced = RenderScene(Model(), g);
  std::size_t changed_mixed = 0, mixed = 0;
  for (std::size_t i = 0; i < sharp.mask.size(); ++i) {
    const bool is_mixed = (demosaiced.mixed[i] & kMixedDemosaic) != 0;
    bool changed = false;
    for (int c = 0; c < 3; ++c) changed = changed || sharp.image.rgb[3 * i + c] != demosaiced.image.rgb[3 * i + c];
    if (!is_mixed) {
      ASSERT_FALSE(changed) << i;
    }
    mixed += is_mixed;
    changed_mixed += is_mixed && changed;
  }
  EXPECT_GT(mixed, 0u);
  EXPECT_GT(changed_mixed, mixed / 2);
}

// libjpeg's luminance table (T.81 K.1) scaled as jpeg_set_quality does.
std::vector<int> LuminanceTable(int quality) {
  static const int kStd[64] = {16, 11, 10, 16, 24,  40,  51,  61,  12, 12, 14, 19, 26,  58,  60,  55,
                               14, 13, 16, 24, 40,  57,  69,  56,  14, 17, 22, 29, 51,  87,  80,  62,
                               18, 22, 37, 56, 68,  109, 103, 77,  24, 35, 55, 64, 81,  104, 113, 92,
                               49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99};
  const int scale = quality < 50 ? 5000 / quality : 200 - 2 * quality;
  std::vector<int> q(64);
  for (int k = 0; k < 64; ++k) q[k] = std::clamp((kStd[k] * scale + 50) / 100, 1, 255);
  return q;
}

double Luma(const std::uint8_t* rgb) { return 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2]; }
double Cb(const std::uint8_t* rgb) { return -0.168736 * rgb[0] - 0.331264 * rgb[1] + 0.5 * rgb[2]; }

TEST(Jpeg, LumaStaysWithinTheQuantisationBoundAndChromaBlursAtABoundary) {
  // A 32 × 16 frame: colour A left of x = 13 (inside the 2 × 2 chroma block
  // of columns 12–13), colour B right, with a little texture, far from clipping.
  const int w = 32, h = 16, split = 13;
  ImageRaster image = MakeRaster(w, h, 3, SampleType::kUint8);
  const int A[3] = {170, 90, 60}, B[3] = {70, 120, 190};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        image.u8[3 * (static_cast<std::size_t>(y) * w + x) + c] =
            static_cast<std::uint8_t>((x < split ? A[c] : B[c]) + ((x * 7 + y * 3 + c) % 5) - 2);
  for (int quality : {75, 95}) {
    const std::vector<std::uint8_t> file = EncodeJpeg(image, quality);
    const ImageRaster back = DecodeImage(file.data(), file.size(), "test");
    ASSERT_EQ(back.width, w);
    // Luma: each DCT coefficient is off by at most half its step Q_uv, and
    // an orthonormal 8 × 8 basis function is at most C_u C_v / 4 (C_0 = 1/√2,
    // else 1), so |ΔY| ≤ Σ C_u C_v Q_uv / 8, plus 1.5 for the RGB↔YCbCr
    // conversions' rounding (libjpeg's fixed point, ½ each way, and the
    // output's rounding).
    const std::vector<int> q = LuminanceTable(quality);
    double bound = 1.5;
    for (int u = 0; u < 8; ++u)
      for (int v = 0; v < 8; ++v)
        bound += (u ? 1.0 : 1 / std::sqrt(2.0)) * (v ? 1.0 : 1 / std::sqrt(2.0)) * q[8 * u + v] / 8.0;
    double worst = 0;
    for (std::size_t i = 0; i < image.pixel_count(); ++i)
      worst = std::max(worst, std::abs(Luma(&back.u8[3 * i]) - Luma(&image.u8[3 * i])));
    EXPECT_LE(worst, bound) << "quality " << quality;
    // Chroma: the pixel just left of the boundary shares its chroma sample
    // with B's pixel, so its Cb lies well between A's and B's; far from the
    // boundary it keeps its own.
    const std::uint8_t a8[3] = {170, 90, 60}, b8[3] = {70, 120, 190};
    const double cb_a = Cb(a8), cb_b = Cb(b8);
    for (int y = 0; y < h; ++y) {
      const std::size_t edge = 3 * (static_cast<std::size_t>(y) * w + split - 1);
      const double toward_b = (Cb(&back.u8[edge]) - cb_a) / (cb_b - cb_a);
      EXPECT_GT(toward_b, 0.25) << "quality " << quality << " row " << y;
      EXPECT_LT(toward_b, 0.75) << "quality " << quality << " row " << y;
      // Its luma stays A's (within the bound), so the mix is in the chroma.
      const std::size_t far = 3 * (static_cast<std::size_t>(y) * w + 2);
      EXPECT_LT(std::abs((Cb(&back.u8[far]) - cb_a) / (cb_b - cb_a)), 0.15) << "quality " << quality << " row " << y;
    }
  }
}

TEST(Jpeg, EncoderRefusesWhatJpegCannotHold) {
  EXPECT_THROW(EncodeJpeg(MakeRaster(4, 4, 3, SampleType::kUint16), 90), InputError);
  EXPECT_THROW(EncodeJpeg(MakeRaster(4, 4, 4, SampleType::kUint8), 90), InputError);
  EXPECT_THROW(EncodeJpeg(MakeRaster(4, 4, 3, SampleType::kUint8), 0), InputError);
  EXPECT_THROW(EncodeJpeg(MakeRaster(4, 4, 3, SampleType::kUint8), 101), InputError);
}

TEST(Jpeg, TheSceneCarriesTheRoundTripAndMarksItsMixedPixels) {
  SceneOptions o;
  o.width = 48;
  o.height = 32;
  const Scene plain = RenderScene(Model(), o);
  o.mixing.jpeg_quality = 90;
  const Scene jpeg = RenderScene(Model(), o);
  // The image is exactly the plain image through the codec.
  ImageRaster raster = MakeRaster(o.width, o.height, 3, SampleType::kUint8);
  for (std::size_t i = 0; i < raster.u8.size(); ++i) raster.u8[i] = static_cast<std::uint8_t>(plain.image.rgb[i]);
  const std::vector<std::uint8_t> file = EncodeJpeg(raster, 90);
  const ImageRaster back = DecodeImage(file.data(), file.size(), "test");
  for (std::size_t i = 0; i < back.u8.size(); ++i) ASSERT_EQ(jpeg.image.rgb[i], back.u8[i]) << i;
  EXPECT_EQ(plain.xyz_model, jpeg.xyz_model);
  // The mixed bit: another grain within 2 px (the 5 × 5 window).
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * o.width + x;
      bool other = false;
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx)
          other = other || plain.grain_id[static_cast<std::size_t>(std::clamp(y + dy, 0, o.height - 1)) * o.width +
                                          static_cast<std::size_t>(std::clamp(x + dx, 0, o.width - 1))] !=
                               plain.grain_id[i];
      ASSERT_EQ(jpeg.mixed[i], other ? kMixedJpeg : 0) << x << "," << y;
    }
}

// ---- A turned specimen -------------------------------------------------------

TEST(SpecimenTilt, AFlatFacetIsSeenAtTheTiltAndTheLightRefractsBySnell) {
  SceneMixingOptions o;
  for (double tau : {0.5, 2.0, -3.0, 10.0})
    for (double psi : {0.0, 37.0, 90.0, 200.0}) {
      o.specimen_tilt_deg = tau;
      o.specimen_tilt_direction_deg = psi;
      const SpecimenTilt t = MakeSpecimenTilt(o, Model());
      const FacetAngles a = TiltedFacetAngles(t, 0.0);
      EXPECT_NEAR(RadToDeg(a.lobe_rad), std::abs(tau), 1e-9) << tau << " " << psi;
      // The flat facet's normal is the macro normal: the ray meets it at
      // the refraction angle, sin θt = (n0/n1) sin τ.
      EXPECT_NEAR(std::sin(a.airy_rad), t.index_ratio * std::sin(DegToRad(std::abs(tau))), 1e-12);
    }
}

TEST(SpecimenTilt, FacetAnglesInAndAcrossTheFacetPlane) {
  SceneMixingOptions o;
  o.specimen_tilt_deg = 2;
  const SpecimenTilt in_plane = MakeSpecimenTilt(o, Model());
  o.specimen_tilt_direction_deg = 90;
  const SpecimenTilt across = MakeSpecimenTilt(o, Model());
  const double tau = DegToRad(2.0), tau1 = std::asin(in_plane.index_ratio * std::sin(tau));
  // The index the refraction uses: the film's at 555 nm (Bodurov's
  // Sellmeier at 0.555 µm: 2.5258).
  EXPECT_NEAR(1 / in_plane.index_ratio, 2.5258, 1e-3);
  for (double deg : {-8.0, -3.0, 0.0, 1.0, 5.0, 9.5}) {
    const double ts = DegToRad(deg);
    // In the plane of the facets the tilts add: lobe |θs + τ|, Airy |θs + τ1|.
    const FacetAngles a = TiltedFacetAngles(in_plane, ts);
    EXPECT_NEAR(a.lobe_rad, std::abs(ts + tau), 1e-12) << deg;
    EXPECT_NEAR(a.airy_rad, std::abs(ts + tau1), 1e-12) << deg;
    // Across it they add in quadrature: cos θ = cos θs cos τ.
    const FacetAngles b = TiltedFacetAngles(across, ts);
    EXPECT_NEAR(std::cos(b.lobe_rad), std::cos(ts) * std::cos(tau), 1e-12) << deg;
    EXPECT_NEAR(std::cos(b.airy_rad), std::cos(ts) * std::cos(tau1), 1e-12) << deg;
  }
  // No tilt: the angles are θs itself, bit for bit.
  const FacetAngles none = TiltedFacetAngles(MakeSpecimenTilt(SceneMixingOptions{}, Model()), DegToRad(-4.0));
  EXPECT_EQ(none.lobe_rad, DegToRad(-4.0));
  EXPECT_EQ(none.airy_rad, DegToRad(-4.0));
}

TEST(SpecimenTilt, EquivalentGlobalsInAndAcrossTheFacetPlane) {
  SceneMixingOptions o;
  o.specimen_tilt_deg = 3;
  const double tau = DegToRad(3.0);
  // In the plane: D0 − L tan τ, the gain unchanged.
  SpecimenTiltEquivalent e = EquivalentGlobals(MakeSpecimenTilt(o, Model()), 118, 30, 200);
  EXPECT_NEAR(e.d0_nm, 118 - 200 * std::tan(tau), 1e-9);
  EXPECT_NEAR(e.gain_factor, 1.0, 1e-12);
  // Across: D0 unchanged, every facet's brightness × cos^α τ, so g' = g / cos^α τ.
  o.specimen_tilt_direction_deg = 90;
  e = EquivalentGlobals(MakeSpecimenTilt(o, Model()), 118, 30, 200);
  EXPECT_NEAR(e.d0_nm, 118, 1e-9);
  EXPECT_NEAR(e.gain_factor, 1 / std::pow(std::cos(tau), 30), 1e-12);
  // At 60°: τ∥ = atan(tan τ cos 60°).
  o.specimen_tilt_direction_deg = 60;
  e = EquivalentGlobals(MakeSpecimenTilt(o, Model()), 118, 30, 200);
  EXPECT_NEAR(e.in_plane_tilt_rad, std::atan(std::tan(tau) * 0.5), 1e-12);
  EXPECT_NEAR(e.d0_nm, 118 - 200 * std::tan(tau) * 0.5, 1e-9);
}

TEST(SpecimenTilt, TheColourEquivalentTiltOfAModelColourIsItsOwn) {
  for (double deg : {-6.0, 0.0, 2.5, 7.0}) {
    const FacetFilmModel::NodeColour c = Model().EvaluateNode(118, DegToRad(deg), 30);
    const double found = ColourEquivalentTiltRad(Model(), 118, 30, c.xyz, DegToRad(deg + 0.7), DegToRad(1.0),
                                                 -Model().cutoff_rad(), Model().cutoff_rad());
    EXPECT_NEAR(RadToDeg(found), deg, 2e-4) << deg;
  }
}

TEST(SpecimenTilt, TheSceneHasTheTurnedColoursTheirTruthAndTheTurnedSurface) {
  SceneOptions o;
  o.width = 40;
  o.height = 32;
  o.noise_dn = 0;
  // A flat specimen: no undulation, slopes or pits; unquantised heights.
  o.terrace_tilt_deg = 0;
  o.slope_fraction = 0;
  o.pit_fraction = 0;
  o.height_step_um = 0;
  const Scene flat = RenderScene(Model(), o);
  o.mixing.specimen_tilt_deg = 2;
  const Scene turned = RenderScene(Model(), o);
  // The height map is the plane of the turn: its stencil tilt is τ
  // everywhere, falling towards +x.
  for (std::size_t i = 0; i < turned.macro_tilt_deg.size(); ++i) {
    ASSERT_NEAR(turned.macro_tilt_deg[i], 2.0, 1e-3) << i;
    const double x = static_cast<double>(i % 40) + 0.5 - 20;
    ASSERT_NEAR(turned.height_um[i] - flat.height_um[i], -x * 0.2 * std::tan(DegToRad(2.0)), 1e-5) << i;
  }
  // The colours: D from θs (eq. 1 in the specimen's frame), the Airy angle
  // θs + τ1 and the lobe at θs + τ, computed here from the closed forms.
  const SpecimenTilt t = MakeSpecimenTilt(o.mixing, Model());
  const double tau = DegToRad(2.0), tau1 = std::asin(t.index_ratio * std::sin(tau));
  std::vector<double> R(Model().grid().size());
  double worst_shift_error = 0, worst_de = 0;
  for (std::size_t i = 0; i < turned.mask.size(); ++i) {
    const double ts = DegToRad(turned.specimen_theta_m_deg[i]);
    ASSERT_EQ(turned.specimen_theta_m_deg[i], flat.theta_m_deg[i]) << i;
    ASSERT_EQ(turned.thickness_nm[i], flat.thickness_nm[i]) << i;
    Model().Reflectance(LocalThicknessNm(118, ts, 200), std::abs(ts + tau1), R.data());
    const Vec3 xyz = Model().ReflectanceToXyzScaled(R.data(), LobeWeight(ts + tau, 30));
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(turned.xyz_model[3 * i + c], xyz[c], 1e-4 * std::max(1.0, xyz[c])) << i;
    // The truth θm is the colour-equivalent tilt at D0' = D0 − L tan τ (in
    // the facets' plane the gain is unchanged): no other θm of the untilted
    // model is nearer (a 0.01° grid about it), and it is the view tilt
    // θs + τ to within what the Airy angle's τ − τ1 moves the colour.
    const Vec3 lab = XyzToLab(xyz, Model().white_xyz());
    const double d0_equivalent = 118 - 200 * std::tan(tau);
    const double eq = DegToRad(turned.theta_m_deg[i]);
    const double at_eq = DeltaE2000(lab, Model().EvaluateNode(d0_equivalent, eq, 30).lab);
    for (double d = -0.5; d <= 0.5; d += 0.01)
      // (the search stops within 1e-4°, worth < 1e-3 ΔE00 on the column)
      ASSERT_GE(DeltaE2000(lab, Model().EvaluateNode(d0_equivalent, eq + DegToRad(d), 30).lab) + 1e-3, at_eq)
          << i << " " << d;
    worst_shift_error = std::max(worst_shift_error, std::abs(turned.theta_m_deg[i] - turned.specimen_theta_m_deg[i] - 2.0));
    // The untilted model at (θs + τ, D0') is within a fraction of a ΔE00.
    worst_de = std::max(worst_de, at_eq);
  }
  EXPECT_LT(worst_shift_error, 0.2);
  EXPECT_LT(worst_de, 1.0);
  EXPECT_NEAR(turned.stats.specimen_tilt_equivalent.d0_nm, 118 - 200 * std::tan(tau), 1e-9);
  EXPECT_DOUBLE_EQ(turned.stats.specimen_tilt_equivalent.gain_factor, 1.0);
}

// ---- The command line ----------------------------------------------------------

class SceneMixingCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("fc_mixing_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  int Scene(const std::string& sub, std::vector<std::string> args) {
    fs::create_directories(dir_ / sub);
    args.insert(args.begin(), {"lutgen", "scene", "--out", (dir_ / sub).string(), "--quiet", "--width", "48",
                               "--height", "32"});
    out_.str("");
    err_.str("");
    return RunLutgen(args, out_, err_);
  }
  std::size_t FileCount(const std::string& sub) const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir_ / sub), fs::directory_iterator()));
  }
  SceneTruth Truth(const std::string& sub) const { return ReadSceneTruthHdf5(SceneFiles((dir_ / sub).string()).truth); }
  RgbImage Image(const std::string& sub) const { return LoadRgbImage(SceneFiles((dir_ / sub).string()).image); }
  fs::path dir_;
  std::ostringstream out_, err_;
};

TEST_F(SceneMixingCli, OffGivesTheSameBitsAndEachOptionReachesTheRenderer) {
  ASSERT_EQ(Scene("plain", {}), 0) << err_.str();
  ASSERT_EQ(Scene("off", {"--defocus", "0", "--defocus-psf", "gaussian", "--jpeg-quality", "0", "--specimen-tilt", "0",
                          "--specimen-tilt-direction", "45"}),
            0)
      << err_.str();
  EXPECT_EQ(Image("plain").rgb, Image("off").rgb);
  const SceneTruth plain = Truth("plain"), off = Truth("off");
  EXPECT_EQ(plain.theta_m_deg, off.theta_m_deg);
  EXPECT_EQ(plain.xyz_model, off.xyz_model);
  EXPECT_EQ(plain.macro_height_um, off.macro_height_um);
  EXPECT_TRUE(off.mixed.empty());
  EXPECT_TRUE(off.specimen_theta_m_deg.empty());
  EXPECT_EQ(off.number_attrs.at("defocus_px"), 0);
  for (const auto& [name, args] : std::vector<std::pair<std::string, std::vector<std::string>>>{
           {"defocus", {"--defocus", "1.2", "--defocus-psf", "gaussian"}},
           {"bayer", {"--bayer"}},
           {"jpeg", {"--jpeg-quality", "80"}},
           {"tilt", {"--specimen-tilt", "1.5", "--specimen-tilt-direction", "30"}}}) {
    ASSERT_EQ(Scene(name, args), 0) << name << ": " << err_.str();
    EXPECT_NE(Image(name).rgb, Image("plain").rgb) << name;
    const SceneTruth t = Truth(name);
    EXPECT_EQ(t.mixed.empty(), name == "tilt") << name;
    EXPECT_EQ(t.specimen_theta_m_deg.empty(), name != "tilt") << name;
    if (name != "tilt") {
      EXPECT_GT(t.number_attrs.at("mixed_pixels"), 0) << name;
    }
  }
  EXPECT_EQ(Truth("defocus").text_attrs.at("defocus_psf"), "gaussian");
  EXPECT_EQ(Truth("tilt").number_attrs.at("specimen_tilt_direction_deg"), 30);
}

TEST_F(SceneMixingCli, BadValuesAndCombinationsAreRefusedUnderTheirFlag) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"--defocus", "17"}, "--defocus: expected "},
      {{"--jpeg-quality", "101"}, "--jpeg-quality: expected "},
      {{"--jpeg-quality", "90", "--bits", "16"}, "--jpeg-quality: expected 0 with a 16-bit image"},
      {{"--specimen-tilt", "11"}, "--specimen-tilt: expected "},
      {{"--specimen-tilt-direction", "400"}, "--specimen-tilt-direction: expected "},
      {{"--specimen-tilt", "1", "--model", "grain"}, "--specimen-tilt: expected 0 with the grain model"},
      {{"--specimen-tilt", "1", "--d0-gradient", "2"}, "--specimen-tilt: expected 0 with the grain model"},
      {{"--defocus-psf", "box"}, "--defocus-psf: expected 'disc' or 'gaussian', got 'box'"},
  };
  for (const auto& [args, message] : bad) {
    EXPECT_NE(Scene("bad", args), 0) << args[0];
    const std::string e = err_.str();
    EXPECT_EQ(e.rfind("lutgen: error: " + message, 0), 0u) << args[0] << ": " << e;
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
    EXPECT_EQ(FileCount("bad"), 0u) << args[0];
  }
}

}  // namespace
}  // namespace filmcolor
