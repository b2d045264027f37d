// Departures of a synthetic scene that mix neighbouring grains' colours or
// turn the whole specimen (`lutgen scene`, scene.h step 7), each off by
// default (every output is then bit for bit as without them):
//
// 1. Defocus: the radiance reaching the camera (linear XYZ, after dust,
//    boundaries, shadows and vignetting, before the camera) convolved with a
//    point-spread function of radius r = defocus_px:
//    - kDisc (the geometric blur circle of a defocused objective): a
//      pillbox of radius r px, each tap the area of its pixel inside the
//      disc (16 × 16 sub-samples per pixel), normalised to sum 1;
//    - kGaussian: a Gaussian of SD r px, separable, each tap the Gaussian
//      integrated over its pixel, Φ((k + ½)/r) − Φ((k − ½)/r), truncated at
//      |k| ≤ ⌈4r⌉ and normalised.
//    Edges are clamped (the frame's outer pixels continue outwards).  Worked
//    value: across a straight boundary at a pixel edge, a pixel whose centre
//    is j + ½ px from it takes the fraction ½ erfc((j + ½)/(r√2)) of the
//    other side (Gaussian), or the circular segment
//    (r² acos(a/r) − a √(r² − a²)) / (π r²), a = j + ½ (disc).
// 2. Bayer demosaicing: the camera's linear RGB (after its matrix, gains and
//    the saturation, before the tone curve) sampled on an RGGB mosaic (R at
//    even rows and columns, B at odd ones, G elsewhere; negative values
//    clipped to 0, as a sensor counts) and demosaiced bilinearly (the
//    missing greens the mean of the 4 edge neighbours; the missing red or
//    blue the mean of the 2 neighbours in line or of the 4 diagonal ones;
//    edges mirrored about the outer pixel, which keeps the mosaic's phase).
//    The camera's noise is added after (on the codes, as without the
//    mosaic), so this departure is the colour mixing alone; noise shared by
//    neighbours is --noise-correlation's departure.
// 3. JPEG 4:2:0: the final 8-bit image (after the noise) encoded by
//    libjpeg-turbo at jpeg_quality (1–100, its standard tables scaled) with
//    the chroma sampled 2 × 2 (luma sampling factors 2 × 2, chroma 1 × 1),
//    the integer DCT, and decoded back with libjpeg's default (fancy)
//    upsampling; image.png holds the decoded frame.  8-bit frames only.
//    A pixel driven to full scale by the round trip is masked saturated.
// 4. Specimen tilt: the whole specimen turned so that its macro normal
//    leans by τ = specimen_tilt_deg towards the in-plane azimuth
//    ψ = specimen_tilt_direction_deg (0: +x; the turn is about the in-plane
//    axis (−sin ψ, cos ψ, 0)).  The scene's facets are V-groove flanks whose
//    normals lie in the specimen's x–z plane (the grooves run along y), a
//    facet of signed tilt θs having the normal (sin θs, 0, cos θs) in the
//    specimen's frame.  What the paper's model (docs/model.md §2) makes of
//    the turn:
//    - the film is grown on the specimen, so its thickness keeps eq. 1 in
//      the specimen's frame, D = D0 + L tan θs;
//    - the coaxial light now meets the flat film top at incidence τ and is
//      refracted to asin(n0 sin τ / n1) (n1 the film's real index at the grid
//      wavelength nearest 555 nm, one angle for every wavelength; over the
//      default film's dispersion, n1 2.735 at 380 nm to 2.451 at 780 nm, the
//      true angle differs from it by −0.061° to +0.024° at τ = 2°), so
//      the angle inside the film at the facet (§2.2, the Airy angle) is that
//      between the refracted ray and the turned facet normal: θs + τ/n1 to
//      first order in the plane of the facets;
//    - the lobe (§2.5) is about the view axis: its angle is that between the
//      turned facet normal and the view, θs + τ in the plane of the facets,
//      acos(cos θs cos τ) across them (ψ = 90°);
//    - the escape test (§2.3) is the model's at the Airy angle (the exact
//      exit angle from the tilted top differs by about τ/n1).
//    At the true globals the colours obey no θm of the model: the hue (set
//    mostly by D) follows θs, the brightness (the lobe) the view angle.  But
//    in the facets' plane (ψ = 0) D = D0 + L tan θs = D0' + L tan(θs + τ)
//    with D0' = D0 − L (tan(θs + τ) − tan θs), which is D0 − L tan τ to
//    within L τ θs² (0.05 nm at τ = 2°, θs = 5°): the untilted model at
//    θm = θs + τ and D0' explains the thickness and the lobe alike, and only
//    the Airy angle (θs + τ/n1 against θs + τ) is left over, a weak term.
//    So a turn in the facets' plane shifts every θm by τ and D0 by −L tan τ
//    (−7.0 nm at 2° for L = 200 nm) and leaves the residual as it was.
//    Across the plane (ψ = 90°) the lobe's cos θ = cos θs cos τ drops every
//    facet's brightness by cos^α τ alike, which the gain takes up.  In
//    general (EquivalentGlobals): D0' = D0 − L tan τ∥, g' = g cos^α τ∥ /
//    cos^α τ, τ∥ = atan(tan τ cos ψ).  The truth records: theta_m_deg, the
//    tilt the colour corresponds to, the θm whose model colour at D0', α and
//    g' is nearest by CIEDE2000 to the rendered colour, searched within 1° of
//    the view tilt atan2(m_x, m_z) (0.1° steps, then golden-section to
//    1e-4°); specimen_theta_m_deg, θs; the attributes equivalent_d0_nm and
//    equivalent_gain.  The
//    height map is that of the turned surface: h − p tan τ · u, u = (x + ½ −
//    W/2) cos ψ + (y + ½ − H/2) sin ψ px (a flat specimen's exact tilt; the
//    lateral foreshortening cos τ ≤ 1.5 % at 10° is not applied), so its
//    best-fit plane is the turn; the macro tilt (and the shadows) follow it.
//    vgroove scenes without --d0-gradient or --tilt-ramp only (one colour
//    per grain).
//
// Mixed pixels (truth dataset `mixed`, bits or-ed): a pixel whose colour
// draws on a pixel of another grain, or on one of another truth mask code
// (dust, a dark boundary, shadow, saturation), through the departure's
// footprint: bit 0 (1) defocus, the PSF's taps of weight ≥ 1e-4 of the
// largest (disc: every pixel the disc reaches; Gaussian: the ⌈4r⌉ box cut
// to the circle of 4.3 r); bit 1 (2) the demosaic's 3 × 3 neighbourhood;
// bit 2 (4) JPEG's chroma, taken as the
// 5 × 5 neighbourhood (the 2 × 2 chroma block and its upsampling
// neighbours; the luma's quantisation error spreads over its 8 × 8 block
// and is not counted as mixing).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/colour/colour.h"
#include "common/core/raster.h"
#include "common/optics/facet_model.h"

namespace filmcolor {

enum class DefocusPsf { kDisc, kGaussian };
const char* DefocusPsfName(DefocusPsf psf);  // "disc", "gaussian"
// "disc" or "gaussian"; anything else is an InputError naming `option`.
DefocusPsf ParseDefocusPsf(const std::string& text, const std::string& option);

struct SceneMixingOptions {
  double defocus_px = 0;  // PSF radius (disc) or SD (Gaussian) in px, [0, 16]; 0 = in focus
  DefocusPsf defocus_psf = DefocusPsf::kDisc;
  bool bayer = false;     // RGGB mosaic and bilinear demosaicing of the linear signal
  int jpeg_quality = 0;   // 0 = none; 1..100: a JPEG 4:2:0 round trip (8-bit frames)
  double specimen_tilt_deg = 0;            // τ, [-10, 10] deg
  double specimen_tilt_direction_deg = 0;  // ψ, the azimuth the macro normal leans to, [-360, 360] deg
};

// The quantities ValidateSceneMixingOptions checks (common/core/errors.h).
namespace scene_quantity {
inline constexpr char kDefocus[] = "defocus radius";
inline constexpr char kJpegQuality[] = "JPEG quality";
inline constexpr char kSpecimenTilt[] = "specimen tilt";
inline constexpr char kSpecimenTiltDirection[] = "specimen tilt direction";
}  // namespace scene_quantity

// QuantityError for a value out of range or a combination not rendered:
// JPEG with bits ≠ 8; a specimen tilt with the grain model, a D0 gradient
// or a tilt ramp (`vgroove`, `per_pixel_colour` say which the scene has).
void ValidateSceneMixingOptions(const SceneMixingOptions& o, int bits, bool vgroove, bool per_pixel_colour);

// Extra peak bytes the departures need for a W × H frame (the blurred
// radiance and its half-filtered copy, the demosaic's linear planes, the
// JPEG's bytes and decoded copy).
double SceneMixingBytes(const SceneMixingOptions& o, int width, int height);

// ---- 1. Defocus --------------------------------------------------------

// The PSF's taps, [dy][dx] over (2R + 1)², R = the returned radius, each
// ≥ 0, summing to 1 (see the file comment).  Gaussian: the outer product
// of the 1-D taps.  r > 0.
struct DefocusKernel {
  int radius = 0;
  std::vector<double> taps;
  double At(int dx, int dy) const {
    return taps[static_cast<std::size_t>(dy + radius) * static_cast<std::size_t>(2 * radius + 1) +
                static_cast<std::size_t>(dx + radius)];
  }
};
DefocusKernel MakeDefocusKernel(DefocusPsf psf, double r_px);

// The radiance `xyz` ([y][x][3], W × H) through the PSF, edges clamped.
std::vector<float> DefocusRadiance(const DefocusKernel& kernel, int width, int height, const std::vector<float>& xyz);

// ---- 2. Bayer demosaicing ------------------------------------------------

// Whether the RGGB mosaic samples channel c (0 R, 1 G, 2 B) at (x, y).
inline bool BayerSamples(int x, int y, int c) {
  const int site = (y % 2) * 2 + (x % 2);  // 0 R, 1 G (red row), 2 G (blue row), 3 B
  return c == 1 ? (site == 1 || site == 2) : site == (c == 0 ? 0 : 3);
}
// `linear` ([y][x], W × H, W, H ≥ 2) sampled on the mosaic (values < 0 as 0)
// and demosaiced bilinearly, in place.
void BayerMosaicDemosaic(int width, int height, std::vector<Vec3>& linear);

// ---- 3. JPEG 4:2:0 -------------------------------------------------------

// The 8-bit `image` through a JPEG 4:2:0 encode at `quality` (1..100) and
// decode, in place (common/io/image_codecs.h, EncodeJpeg).
void JpegRoundTrip(int quality, RgbImage& image);

// ---- 4. Specimen tilt ----------------------------------------------------

// The turn of the whole specimen and the film's refraction of the light.
struct SpecimenTilt {
  double tilt_rad = 0, direction_rad = 0;
  double index_ratio = 1;  // n0 / n1 at the reference wavelength
  bool active() const { return tilt_rad != 0; }
};
// From the options and the model's film and ambient indices.
SpecimenTilt MakeSpecimenTilt(const SceneMixingOptions& o, const FacetFilmModel& model);

// A facet of specimen-frame tilt θs (radians, signed) seen on the turned
// specimen: the Airy angle inside the film and the lobe angle from the view
// (radians, ≥ 0).  Without a tilt both are θs itself, exactly.
struct FacetAngles {
  double airy_rad, lobe_rad;
};
FacetAngles TiltedFacetAngles(const SpecimenTilt& tilt, double theta_s_rad);

// The facet normal's tilt in the facets' (x–z) plane as seen from the view
// axis, atan2(m_x, m_z) (radians, signed); without a tilt θs itself.  In the
// plane (ψ = 0) θs + τ.
double ViewTiltRad(const SpecimenTilt& tilt, double theta_s_rad);

// The globals under which the untilted model explains a turned specimen's
// colours, exactly for a flat facet (file comment, 4): D0' = D0 − L tan τ∥
// and g' = g · cos^α τ∥ / cos^α τ, τ∥ = atan(tan τ cos ψ) the tilt in the
// facets' plane.  No tilt: D0, factor 1, τ∥ = 0.
struct SpecimenTiltEquivalent {
  double d0_nm, gain_factor, in_plane_tilt_rad;
};
SpecimenTiltEquivalent EquivalentGlobals(const SpecimenTilt& tilt, double d0_nm, double alpha,
                                         double facet_length_nm);

// The θm (radians) in [lo, hi] whose model colour at (D0, α) is nearest by
// CIEDE2000 to `xyz` (0–100), searched within centre ± reach (0.1° steps,
// then golden-section to 1e-4°).
double ColourEquivalentTiltRad(const FacetFilmModel& model, double d0_nm, double alpha, const Vec3& xyz,
                               double centre_rad, double reach_rad, double lo_rad, double hi_rad);

// The truth of a turned specimen from its grains' colours (XYZ before
// shadows) and drawn tilts θs (radians): theta_m_deg the colour-equivalent
// tilt (at the equivalent globals, within 1° of the view tilt),
// specimen_theta_m_deg θs, per pixel (deg).  Returns the equivalent globals.
SpecimenTiltEquivalent RecordSpecimenTiltTruth(const FacetFilmModel& model, const SpecimenTilt& tilt, double d0_nm,
                                               double alpha, const std::vector<Vec3>& grain_xyz,
                                               const std::vector<double>& grain_theta_rad,
                                               const std::vector<std::int32_t>& grain_id,
                                               std::vector<float>& theta_m_deg,
                                               std::vector<float>& specimen_theta_m_deg);

// The height field h_nm ([y][x], pitch p nm) of the turned specimen, in place.
void TiltSpecimenHeights(const SceneMixingOptions& o, int width, int height, double pixel_size_nm,
                         std::vector<double>& h_nm);

// ---- Mixed pixels ----------------------------------------------------------

// The truth's `mixed` bits (file comment) from the grain ids and the truth
// mask, [y][x]; all 0 without a mixing departure.
std::vector<std::uint8_t> MixedPixels(const SceneMixingOptions& o, const DefocusKernel& kernel, int width, int height,
                                      const std::vector<std::int32_t>& grain_id,
                                      const std::vector<std::uint8_t>& mask);
inline constexpr std::uint8_t kMixedDefocus = 1, kMixedDemosaic = 2, kMixedJpeg = 4;

}  // namespace filmcolor
