// Synthetic microscope scenes (`lutgen scene`): a microscope image, a
// registered height map and the per-pixel truth, rendered from the forward
// model (docs/model.md §2) and the camera model (docs/model.md §3), so that `invert`
// can be validated against known facet tilts and thicknesses.
//
// The generative surface model (every number below is a SceneOptions default;
// the paper's measurements are in docs/model.md §0):
//
// 1. Macro height field h(x, y) (the dull-roll structure the height map sees):
//      h = B(x, y) + s_c · tan θs(x, y) · d(x, y) · p + min(0, pits)
//    - p = pixel pitch (pixel_size_nm, 200 nm = the paper's pixel and facet
//      length L).
//    - Terraces and sloped regions: a smooth random field P (Gaussian-filtered
//      white noise, SmoothRandomField below, filter σ = correlation_length_px
//      = 8 px = 1.6 µm) is thresholded at its (1 − slope_fraction) quantile (slope_fraction = 0.5); pixels above
//      are sloped, the rest are terraces.  d = exact Euclidean distance (px) from
//      a sloped pixel to the nearest terrace pixel (Felzenszwalb & Huttenlocher
//      2012), 0 on terraces, so each 8-connected sloped region is a hill (s_c =
//      +1) or a hollow (s_c = −1, probability ½ each) whose flanks have
//      |∇h| ≈ tan θs and whose rim meets the terrace continuously.
//    - Flank tilt θs = slope_tilt_deg + slope_tilt_sd_deg · A(x, y) = 5° ± 1°
//      (A: a second unit-variance smooth field, σ = correlation_length_px),
//      clamped to [0°, 80°]: the paper's tilt peak near 5°.
//    - Steep pits (the shadowed craters of a real image, what --shadows
//      darkens): Poisson-placed inverted cones covering the area fraction
//      pit_fraction = 0.02, radius uniform in [½, 1½] × pit_radius_px (4 px),
//      wall tilt pit_tilt_deg ± pit_tilt_sd_deg = N(30°, 5°) clamped to
//      [0°, 80°]; where pits overlap the deepest wins (h stays continuous).
//    - B: a gentle undulation everywhere (unit-variance smooth field, σ = 2 ×
//      correlation_length_px) scaled so that its RMS tilt is terrace_tilt_deg =
//      1°: the paper's tilt peak near 0°.
//    - Levelling: h's least-squares plane is subtracted (the specimen is
//      mounted level; a relief that spans the frame has a plane of its own,
//      0.06–0.10° SD per axis on the default scene), before any
//      --specimen-tilt turns it.
//    - The height map is h quantised to height_step_um = 0.1 µm (the paper's
//      stated height resolution): height_um = round(h / step) · step.  This is
//      what makes most terrace pixels exactly flat.
//      Note the arithmetic of the 5-point stencil on a quantised map: with
//      pitch p and step q, |∇h| = q/(2p) · sqrt(a² + b²) for integers a, b, so
//      the smallest non-zero tilt is atan(q / 2p) — 14.04° at q = 0.1 µm,
//      p = 200 nm.  The default map therefore has tilts of exactly 0° or
//      ≥ 14°, never the paper's 5° peak, which the unquantised field
//      (macro_tilt_deg) does show.  The paper's conclusion gives the height
//      resolution as 0.01 µm (and its flat region spans 49 nm, below 0.1 µm):
//      --height-step 0.01 (smallest tilt 1.43°) or a pitch ≳ 0.6 µm reproduces
//      both peaks in the quantised map.  height_step_um = 0 stores h unquantised.
//    - The macro tilt (5-point stencil of the unquantised h,
//      common/core/stencil.h, as invert's ComputeNormals) does not enter the colour (the
//      paper: the height map cannot explain the colours); it decides shadows.
//
// 2. Grains: Voronoi cells of Poisson seeds, round(W·H / grain_size_px²) seeds
//    (grain_size_px = 4: mean cell area 16 px), pixel centres (x + ½, y + ½)
//    assigned to the nearest seed (ties → the lower seed index); cells that
//    own no pixel are dropped and the rest numbered 0.. in raster order of
//    their first pixel (grain_id).  Each grain draws a facet tilt θg from
//    tilt_distribution:
//    - TiltDistribution::kMixture (the default): three Gaussians
//        w · N(0°, sd_c) + (1 − w) · f · N(+μ_s, sd_s) + (1 − w) · (1 − f) · N(−μ_s, sd_s)
//      with w = tilt_centre_weight, sd_c = tilt_centre_sd_deg, μ_s =
//      tilt_side_mean_deg, sd_s = tilt_side_sd_deg, f = tilt_positive_fraction
//      (the share of the side-peak mass on the + peak):
//        0.5 · N(0°, 1.5°) + 0.25 · N(+5°, 1°) + 0.25 · N(−5°, 1°) at the
//      defaults (the paper's Fig. 4.2: symmetric about 0° with two side
//      peaks; f = ½ is the symmetric mixture).  Each attempt draws u ~ U(0, 1)
//      then z ~ N(0, 1): θg = sd_c · z if u < w; +μ_s + sd_s · z if
//      u < w + (1 − w) · f; else −μ_s + sd_s · z.  Worked example, 70 % of the
//      facets on one flank N(+6°, 2°): w = 0.3, sd_c = 1.5°, μ_s = 6°,
//      sd_s = 2°, f = 1.
//    - TiltDistribution::kUniform: θg = −m + 2m · u, u ~ U(0, 1), so θg is
//      uniform on (−m, m) with mean 0 and variance m²/3; m = the |θg| bound
//      below (θmax − cutoff_margin_deg) if tilt_uniform_max_deg = 0, else
//      min(that bound, tilt_uniform_max_deg).  Worked value: the default
//      model (θmax ≈ 10.725°, margin 0.5°) gives m ≈ 10.225°.  The redraw
//      below never fires unless D ≥ 0 cuts into (−m, m) (vgroove with
//      D0 < L tan m), which leaves θg uniform on (−atan(D0/L), m).
//    Either is redrawn (up to 64 times, then clamped) while
//    |θg| > θmax − cutoff_margin_deg (θmax = the model's escape cutoff,
//    docs/model.md §2.3; margin 0.5°) or the film would be thinner than 0, so no
//    pixel is trapped (unless the model allows trapped facets, then the bound
//    is 89° and only D ≥ 0 is enforced; the uniform's m is then ≤ 89°).
//
// 3. Thickness and tilt per pixel:
//    - SceneModel::kVGroove (the paper's): every pixel of a grain has θm = θg
//      and D = D0 + L · tan θm (paper eq. 1), one thickness per grain.
//    - SceneModel::kGrain (the L = 0 hypothesis, the paper's future work): the
//      grain has D_g = D0 + N(0, thickness_sd_nm = 5 nm) (clamped ≥ 0), and each
//      pixel θm = θg + N(0, pixel_tilt_jitter_deg = 1.5°), redrawn (16 times,
//      then clamped) like θg; the colour is that of D_g at the pixel's θm.
//
// 4. Colour, at the exact continuous (D, θm, α = roughness), no table: R(λ)
//    from FacetFilmModel::Reflectance, XYZ = w · Σ R W with w = cos(θm)^α
//    (ReflectanceToXyzScaled, LobeWeight); one spectrum per grain in vgroove
//    mode, one per pixel (OpenMP) in grain mode.  Shadow pixels (shadows on,
//    macro tilt > shadow_tilt_deg = 20°) have XYZ × shadow_factor (0.02).
//    Saturation (saturate_fraction > 0): the brightest fraction of the pixels
//    by Y are scaled so that their largest linear sRGB channel is
//    saturate_level (1.25) × full scale.
//
// 5. Camera (the inverse of invert/camera.h, docs/model.md §3), the sRGB
//    default or the profile `camera` (common/colour/camera_profile.h):
//      XYZ_image = XYZ / (100 · gain);  balanced = M⁻¹ · XYZ_image (sRGB: the
//      sRGB matrix; with root-polynomial terms solved by Newton's method);
//      linear_c = balanced_c / gain_c (white-balance gains, 1 for sRGB);
//      linear < 0 → 0;  V = curve⁻¹(linear) (sRGB: SrgbEncode);
//      code = round(V · (2^bits − 1) + noise_dn · N(0, 1)), clamped to
//      [0, 2^bits − 1]; with noise_correlation_px > 0 the N(0, 1) field of
//      each channel is first filtered by a Gaussian of that SD (truncated at
//      3 SD) and divided by the filter's root sum of squared weights, so each
//      pixel's noise stays N(0, noise_dn²) while neighbours share it.  The sRGB default gives the same bits as before
//      profiles existed.
//    Linear values above 1 are encoded on the continued sRGB curve and clipped
//    only after the noise (a sensor clips after its noise), so a pixel driven
//    above full scale stays at full scale; for linear ≤ 1 this is the same as
//    clipping to [0, 1] first.
//    Mask (truth): kSceneMaskSaturated where any channel is at full scale
//    (the rule of invert's ApplyColourMasks, so it also catches a naturally
//    bright pixel), else kSceneMaskShadow where shadowed, else kSceneMaskValid.
//
// 6. Departures from the model (all off by default; every output is then bit
//    for bit as without them), for testing what invert does with frames
//    that do not obey it:
//    - A D0 plane: D0(x, y) = D0 + d0_gradient_nm · u, u = (x̂ cos φ +
//      ŷ sin φ), x̂ = (x + ½)/W − ½ and ŷ = (y + ½)/H − ½, φ =
//      d0_gradient_direction_deg (0: rising left to right, 90: top to
//      bottom), so D0 rises by d0_gradient_nm from edge to edge along x at
//      φ = 0.  Each pixel's D = D0(x, y) + L tan θm (vgroove; one spectrum per
//      pixel then) or D_g + (D0(x, y) − D0) (grain model); the truth's
//      thickness_nm is that D, grain_thickness_nm stays the grain's at D0.
//    - A true θm ramp (the control a D0 plane must not be confused with):
//      vgroove pixels get θm = θg + tilt_ramp_deg · x̂ (clamped to the
//      grains' tilt bounds) and D = D0 + L tan θm at that θm, so the film
//      obeys the model everywhere while the tilts drift across the frame.
//    - Vignetting: the radiance × (1 − v (r/r_c)²), r the distance of the
//      pixel centre from the optical axis (vignetting_x · W, vignetting_y ·
//      H), r_c half the frame's diagonal, v = vignetting ∈ [0, 0.9]: a
//      centred axis loses v in the corners.
//    - Dust: discs covering about dust_fraction of the frame (Poisson count
//      round(fraction · W · H / (π r̄²)), centres uniform, radius uniform in
//      [½, 1½] r̄, r̄ = dust_radius_px), each a neutral grey of reflectance
//      U(0.05, 0.5) under the model's white; truth mask kSceneMaskOutlier.
//    - Grain-boundary lines: each grain is drawn with probability
//      boundary_fraction (counter-based per grain); a pixel of a drawn
//      grain whose right or lower neighbour lies in another grain has its
//      radiance × boundary_factor (0.5); truth mask kSceneMaskOutlier.
//    The dust and the boundaries are drawn from their own counter-based
//    streams, so the serial draws (and every other pixel) are unchanged.
//
// 7. Departures that mix neighbouring grains' colours (defocus, Bayer
//    demosaicing, JPEG 4:2:0 chroma) or turn the whole specimen, each off by
//    default: scene_mixing.h gives their models, the truth's `mixed` bits and
//    the turned specimen's truth.
//
// Determinism: the surface and grain randomness is drawn serially from
// std::mt19937_64(seed) in a fixed order (the three noise fields, the region
// signs, the pits, the grain seeds, the grain tilts, the grain thicknesses);
// per-pixel randomness (tilt jitter, camera noise) comes from a counter-based
// generator (SplitMix64 of a per-stream key and the pixel index, Box–Muller).
// Parallel loops write disjoint outputs and every sum is reduced in a fixed
// order, so a seed gives the same bits for any thread count.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/colour/colour.h"
#include "common/optics/facet_model.h"
#include "common/io/image_io.h"
#include "common/core/progress_sink.h"
#include "lutgen/scene_mixing.h"

namespace filmcolor {

// Truth mask codes: the same values as invert/camera.h MaskCode (kMaskValid,
// kMaskShadow, kMaskSaturated), repeated here because common/ does not
// depend on invert/ (tests/test_scene.cpp checks that they agree).
inline constexpr std::uint8_t kSceneMaskValid = 0;
inline constexpr std::uint8_t kSceneMaskShadow = 1;
inline constexpr std::uint8_t kSceneMaskSaturated = 2;
inline constexpr std::uint8_t kSceneMaskOutlier = 7;  // dust, a darkened grain boundary (step 6)

enum class SceneModel {
  kVGroove,  // the paper's V-groove facets: D = D0 + L tan θm per grain
  kGrain,    // L = 0 hypothesis: one thickness per grain, θm varies per pixel
};
const char* SceneModelName(SceneModel model);  // "vgroove", "grain"
// "vgroove" or "grain"; anything else is an InputError naming `option`.
SceneModel ParseSceneModel(const std::string& text, const std::string& option);

// The grains' facet-tilt distribution (step 2 above).
enum class TiltDistribution {
  kMixture,  // w · N(0, sd_c) + (1 − w) · [f · N(+μ_s, sd_s) + (1 − f) · N(−μ_s, sd_s)]
  kUniform,  // U(−m, m)
};
const char* TiltDistributionName(TiltDistribution distribution);  // "mixture", "uniform"
// "mixture" or "uniform"; anything else is an InputError naming `option`.
TiltDistribution ParseTiltDistribution(const std::string& text, const std::string& option);

struct SceneOptions {
  // Image.
  int width = 256, height = 256;  // pixels, 1..65536
  double d0_nm = 118;              // macro thickness D0 (paper: 118 nm), ≥ 0
  double roughness = 30;           // lobe exponent α (paper: 30.0), ≥ 0
  SceneModel model = SceneModel::kVGroove;
  std::uint64_t seed = 1;

  // Macro height field (step 1 above).
  double pixel_size_nm = 200;           // pitch p, > 0
  double correlation_length_px = 8;     // σ of the Gaussian filter, > 0
  double slope_fraction = 0.5;          // area fraction of sloped regions, [0, 1)
  double slope_tilt_deg = 5;            // flank tilt, [0, 80]
  double slope_tilt_sd_deg = 1;         // its spread, ≥ 0
  double terrace_tilt_deg = 1;          // RMS tilt of the undulation B, [0, 45]
  double pit_fraction = 0.02;           // area fraction of steep pits, [0, 1]
  double pit_radius_px = 4;             // their mean radius, [1, 1024]
  double pit_tilt_deg = 30;             // their wall tilt, [0, 80]
  double pit_tilt_sd_deg = 5;           // its spread, [0, 45]
  double height_step_um = 0.1;          // height-map quantisation, ≥ 0 (0 = none)

  // Grains and facet tilts (steps 2–3).
  double grain_size_px = 4;             // mean cell area grain_size² px, ≥ 1
  TiltDistribution tilt_distribution = TiltDistribution::kMixture;
  // kMixture:
  double tilt_centre_weight = 0.5;      // weight w of N(0, centre sd), [0, 1]
  double tilt_centre_sd_deg = 1.5;      // [0, 45]
  double tilt_side_mean_deg = 5;        // side peaks at ±this, [0, 45]
  double tilt_side_sd_deg = 1;          // [0, 45]
  double tilt_positive_fraction = 0.5;  // share f of the side mass on +side mean, [0, 1]
  // kUniform: half-width m in deg, [0, 89]; 0 = the |θg| bound θmax − margin,
  // else min(that bound, this).
  double tilt_uniform_max_deg = 0;
  double cutoff_margin_deg = 0.5;       // keep |θm| ≤ θmax − margin, ≥ 0
  double thickness_sd_nm = 5;           // grain model: SD of D_g about D0, ≥ 0
  double pixel_tilt_jitter_deg = 1.5;   // grain model: SD of θm about θg, ≥ 0

  // Camera (steps 4–5).
  CameraProfile camera = SrgbCameraProfile();  // the camera that takes the image (validated)
  double gain = 0.8;                    // exposure gain g, > 0
  double noise_dn = 1;                  // Gaussian noise SD in code values, ≥ 0
  // Noise correlated between neighbours (a demosaiced or blurred sensor):
  // each channel's white noise filtered by a Gaussian of this SD in px and
  // rescaled so that every pixel keeps SD noise_dn; 0: white (the default,
  // bit for bit as before).
  double noise_correlation_px = 0;
  int bits = 8;                         // 8 or 16
  bool shadows = false;
  double shadow_tilt_deg = 20;          // macro tilt above which a pixel is shadowed, (0, 90)
  double shadow_factor = 0.02;          // radiance factor in shadow, [0, 1]
  double saturate_fraction = 0;         // brightest fraction driven past full scale, [0, 1)
  double saturate_level = 1.25;         // their largest linear channel, > 1

  // Departures from the model (step 6; all off by default).
  double d0_gradient_nm = 0;            // D0's rise across the frame, [-100, 100] nm
  double d0_gradient_direction_deg = 0; // its direction (0: left to right, 90: top to bottom), [-360, 360]
  double tilt_ramp_deg = 0;             // vgroove: θm rises by this across the frame (x), [-20, 20]
  double vignetting = 0;                // radiance lost at a centred axis's corners, [0, 0.9]
  double vignetting_x = 0.5, vignetting_y = 0.5;  // the optical axis, fractions of width / height, [-1, 2]
  double dust_fraction = 0;             // area fraction of dust discs, [0, 0.5]
  double dust_radius_px = 3;            // their mean radius, [0.5, 256] px
  double boundary_fraction = 0;         // share of grains with a dark boundary line, [0, 1] (0 = none)
  double boundary_factor = 0.5;         // radiance factor of their boundary pixels, [0, 1]
  // The camera's departures and the frames that correct them (lutgen/scene_flat.h).
  Vec3 vignetting_rgb{0.0, 0.0, 0.0};   // per-channel fall-off of linear camera RGB, each [0, 0.9]
  double dark_level_dn = 0;             // the sensor's dark level in codes, [0, full scale / 4]
  double dark_gradient_dn = 0;          // its rise from left to right edge in codes, |.| <= full scale / 4
  bool flat_frames = false;             // also render flat.png and dark.png
  double flat_level = 0.6;              // the flat's linear level at the axis, (0, 1]
  // Step 7 (scene_mixing.h; all off by default): defocus, Bayer
  // demosaicing, a JPEG 4:2:0 round trip, a turned specimen.
  SceneMixingOptions mixing;

  double max_memory_gib = 4;            // refuse scenes needing more (EstimateSceneBytes)
};

// The quantities ValidateSceneOptions checks, one per SceneOptions member in
// its order, as its QuantityErrors name them (common/core/errors.h); the
// command line shows each under its flag.
namespace scene_quantity {
inline constexpr char kWidth[] = "image width";
inline constexpr char kHeight[] = "image height";
inline constexpr char kD0[] = "macro thickness D0";
inline constexpr char kRoughness[] = "lobe exponent alpha";
inline constexpr char kPixelSize[] = "pixel pitch p";
inline constexpr char kCorrelationLength[] = "correlation length";
inline constexpr char kSlopeFraction[] = "slope fraction";
inline constexpr char kSlopeTilt[] = "flank tilt";
inline constexpr char kSlopeTiltSd[] = "flank tilt spread";
inline constexpr char kTerraceTilt[] = "terrace tilt";
inline constexpr char kPitFraction[] = "pit fraction";
inline constexpr char kPitRadius[] = "pit radius";
inline constexpr char kPitTilt[] = "pit wall tilt";
inline constexpr char kPitTiltSd[] = "pit wall tilt spread";
inline constexpr char kHeightStep[] = "height step";
inline constexpr char kGrainSize[] = "grain size";
inline constexpr char kTiltCentreWeight[] = "tilt centre weight w";
inline constexpr char kTiltCentreSd[] = "tilt centre SD";
inline constexpr char kTiltSideMean[] = "tilt side mean";
inline constexpr char kTiltSideSd[] = "tilt side SD";
inline constexpr char kTiltPositiveFraction[] = "tilt positive fraction f";
inline constexpr char kTiltUniformMax[] = "uniform tilt half-width m";
inline constexpr char kCutoffMargin[] = "cutoff margin";
inline constexpr char kThicknessSd[] = "grain thickness SD";
inline constexpr char kPixelTiltJitter[] = "pixel tilt jitter";
inline constexpr char kGain[] = "exposure gain g";
inline constexpr char kNoise[] = "camera noise SD";
inline constexpr char kNoiseCorrelation[] = "camera noise correlation length";
inline constexpr char kBits[] = "image bit depth";
inline constexpr char kShadowTilt[] = "shadow tilt";
inline constexpr char kShadowFactor[] = "shadow factor";
inline constexpr char kSaturateFraction[] = "saturated fraction";
inline constexpr char kSaturateLevel[] = "saturation level";
inline constexpr char kD0Gradient[] = "D0 gradient";
inline constexpr char kD0GradientDirection[] = "D0 gradient direction";
inline constexpr char kTiltRamp[] = "tilt ramp";
inline constexpr char kVignetting[] = "vignetting";
inline constexpr char kVignettingX[] = "vignetting axis x";
inline constexpr char kVignettingY[] = "vignetting axis y";
inline constexpr char kDustFraction[] = "dust fraction";
inline constexpr char kDustRadius[] = "dust radius";
inline constexpr char kBoundaryFraction[] = "grain-boundary fraction";
inline constexpr char kBoundaryFactor[] = "grain-boundary factor";
inline constexpr char kVignettingRgb[] = "per-channel vignetting";
inline constexpr char kDarkLevel[] = "dark level";
inline constexpr char kDarkGradient[] = "dark gradient";
inline constexpr char kFlatLevel[] = "flat level";
inline constexpr char kMaxMemory[] = "memory limit";
}  // namespace scene_quantity

// Throws a QuantityError (one line: the quantity, what was expected, the
// value found) for any value outside the ranges of SceneOptions.
void ValidateSceneOptions(const SceneOptions& o);

// Peak bytes RenderScene plus writing the outputs needs (an upper estimate:
// the per-pixel arrays, the padded noise field of the widest filter, the
// grain tables and the encoders' copies); n_lambda = the model's grid size.
// Worked value: 4096 × 4096 vgroove, defaults: 816 MiB (measured peak
// resident size of `lutgen scene`: 793 MiB, during the TIFF encoding).
std::size_t EstimateSceneBytes(const SceneOptions& o, std::size_t n_lambda);

struct SceneStats {
  std::size_t grains = 0;      // non-empty Voronoi cells
  std::size_t spectra = 0;     // reflectance spectra computed
  std::size_t sloped_regions = 0, pits = 0;
  std::size_t shadow_pixels = 0, saturated_pixels = 0;  // by final mask code
  std::size_t outlier_pixels = 0, dust_discs = 0;       // step 6: dust and boundary pixels (final mask), discs drawn
  double theta_m_min_deg = 0, theta_m_max_deg = 0;      // over pixels
  double thickness_min_nm = 0, thickness_max_nm = 0;    // over pixels
  double macro_tilt_max_deg = 0;
  double escape_cutoff_deg = 0;  // the model's θmax
  double grain_tilt_max_deg = 0;  // the |θg| bound of step 2 (θmax − margin, or 89° if trapped facets are allowed)
  double tilt_uniform_half_width_deg = 0;  // kUniform: the m used (deg); kMixture: 0
  std::map<std::string, double> seconds;  // per stage: surface, grains, colour, camera
  // Step 7, a turned specimen: the globals its colours correspond to (scene_mixing.h).
  SpecimenTiltEquivalent specimen_tilt_equivalent{0, 1, 0};
};

// One rendered scene.  Every image-shaped array is [y][x], width × height.
struct Scene {
  int width = 0, height = 0;
  RgbImage image;                        // the microscope image (bits 8 or 16)
  // With SceneOptions::flat_frames: the flat and dark frames (lutgen/scene_flat.h); else empty.
  RgbImage flat_frame, dark_frame;
  std::vector<float> height_um;          // height map, quantised (µm)
  std::vector<float> macro_height_um;    // h before quantisation (µm)
  std::vector<float> macro_tilt_deg;     // 5-point-stencil tilt of h (deg)
  std::vector<float> theta_m_deg;        // facet tilt θm per pixel (deg)
  std::vector<float> thickness_nm;       // local film thickness D per pixel (nm)
  std::vector<std::int32_t> grain_id;    // 0 .. grains − 1
  std::vector<std::uint8_t> mask;        // kSceneMask* codes
  // The truth colour: the forward-model XYZ (0–100) reaching the camera
  // (shadow factor included, before saturation and the camera), [y][x][3];
  // invert --truth measures the noise floor against it.
  std::vector<float> xyz_model;
  // Per grain (index = grain_id): the grain's drawn tilt θg and its thickness
  // (vgroove: D0 + L tan θg; grain model: D_g).
  std::vector<float> grain_theta_m_deg, grain_thickness_nm;
  // Step 7: the mixed-pixel bits (scene_mixing.h), [y][x], empty without
  // defocus, demosaicing or JPEG; with a turned specimen θs per pixel (deg;
  // theta_m_deg is then the colour-equivalent tilt), else empty.
  std::vector<std::uint8_t> mixed;
  std::vector<float> specimen_theta_m_deg;
  SceneStats stats;
};

// Renders a scene.  The options must have passed ValidateSceneOptions; a
// cutoff margin that leaves no tilt inside the model's escape cutoff is a
// QuantityError (scene_quantity::kCutoffMargin).
// `progress` (may be null) advances once per spectrum.  Uses OpenMP's current
// thread count; the result does not depend on it.
Scene RenderScene(const FacetFilmModel& model, const SceneOptions& o, ProgressSink* progress = nullptr);

// ---- Building blocks (exposed for tests and for the inverse camera) -------

// The camera's linear sRGB (unclipped) of a model XYZ (0–100) under gain g:
// M⁻¹ · XYZ / (100 g).  Worked value: the perfect white (95.043, 100,
// 108.880) at g = 1 gives ≈ (1, 1, 1).
Vec3 ModelXyzToLinearSrgb(const Vec3& xyz, double gain);

// SplitMix64 output function (Steele, Lea & Flood 2014; constants of Vigna's
// reference splitmix64.c): x + golden ratio, then two xor-shift-multiplies.
inline std::uint64_t SplitMix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
// Counter-based uniform on the open interval (0, 1): the n-th output of the
// SplitMix64 stream keyed by `key`, top 53 bits, offset by half a step.
double CounterUniform(std::uint64_t key, std::uint64_t n);
// Counter-based standard normal (Box–Muller on uniforms 2n and 2n + 1).
double CounterNormal(std::uint64_t key, std::uint64_t n);

// Serial normal draws from std::mt19937_64 by Box–Muller on 53-bit uniforms
// (not std::normal_distribution, whose algorithm differs between standard
// libraries), both values of each pair used.
class SerialRandom {
 public:
  explicit SerialRandom(std::uint64_t seed) : engine_(seed) {}
  double Uniform();  // (0, 1)
  double Normal();   // N(0, 1)
  std::uint64_t Bits() { return engine_(); }

 private:
  std::mt19937_64 engine_;
  bool have_spare_ = false;
  double spare_ = 0;
};

// White noise (independent uniform values on (−½, ½): the filter averages
// ~4πσ² of them, so the field is Gaussian by the central limit theorem at a
// tenth of the cost of normal draws) drawn serially in raster order on the
// grid padded by ⌈3σ⌉ on every side, filtered by a separable Gaussian of σ px
// (σ = 0: the noise itself) and normalised to zero mean and unit variance.
// [y][x].
std::vector<float> SmoothRandomField(int width, int height, double sigma_px, SerialRandom& rng);

// Exact Euclidean distance (px, centre to centre) from every pixel to the
// nearest pixel with inside[i] == 0 (Felzenszwalb & Huttenlocher 2012, two
// 1-D lower-envelope passes); 0 where inside[i] == 0, +inf if there is none.
std::vector<float> DistanceToOutside(int width, int height, const std::vector<std::uint8_t>& inside);

}  // namespace filmcolor
