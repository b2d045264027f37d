// The θm scale against the height map (information only).  The facet
// length L is an assumption of the table: θm → sθm, L → L/s, α → α/s²
// leaves the colours almost unchanged, so colour alone does not fix the
// scale of θm.  A height map measures tilts too — of the macro surface at the
// map's own resolution, which the paper's colours and height map do not
// share — so their ratio over the same pixels is reported, not used.
//
// The map's best-fit plane (least squares over its finite heights: the
// specimen's own tilt) is subtracted first; the tilt of what is left is the
// 5-point stencil's (height_analysis.h ComputeNormals).  ratio = RMS of the
// colour's |θm| over the answered pixels with a finite map tilt ÷ RMS of
// that tilt over the same pixels.  The map's tilt resolution, atan(step /
// (2 p)), p the pixel pitch and step the smallest non-zero height
// difference between neighbours, is reported with it: where it exceeds a
// third of the map's RMS tilt, the map's tilts are mostly its quantisation
// (the default lutgen scene map: 0.1 µm steps at 200 nm, 14°).
//
// The plane's precision under that quantisation: each stored height is
// h + e with |e| ≤ step/2.  Over a terrace that the map stores at one
// height, e follows the true surface's small undulation and is strongly
// correlated, so e is taken as one draw, uniform on ±step/2 (variance
// step²/12), per 4-connected region of equal stored height and independent
// between regions — the conservative end (full correlation within a
// region).  The least-squares coefficients β = (XᵀX)⁻¹ Xᵀ h then have the
// covariance (step²/12) (XᵀX)⁻¹ (Σ_r s_r s_rᵀ) (XᵀX)⁻¹, s_r = Σ_{i∈r} x_i
// (x_i = (1, x, y), the cluster sandwich of Liang & Zeger 1986 with a known
// cluster variance), and the tilt's SD is that of the slope along the
// tilt's direction.  Measured on the default scene (levelled, 0.1 µm
// steps): planes of 0.002–0.011° where the surface itself has none.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "common/core/raster.h"

namespace filmcolor {

struct TiltScaleCheck {
  std::size_t pixels = 0;
  double colour_theta_rms_deg = std::numeric_limits<double>::quiet_NaN();
  double height_tilt_rms_deg = std::numeric_limits<double>::quiet_NaN();
  double ratio = std::numeric_limits<double>::quiet_NaN();
  // Pearson correlation of the colour's |θm| with the map's tilt over the
  // same pixels: near 1 where both see the same facets, near 0 where the
  // map sees the macro relief (the paper's case).
  double correlation = std::numeric_limits<double>::quiet_NaN();
  double height_tilt_resolution_deg = std::numeric_limits<double>::quiet_NaN();
  double specimen_tilt_deg = 0;  // of the subtracted plane
  // The SD of specimen_tilt_deg that the map's quantisation leaves (below),
  // along the tilt's direction; 0 on an unquantised map.
  double specimen_tilt_quantisation_sd_deg = 0;
  double specimen_tilt_direction_deg = 0;  // the azimuth its normal leans to (image axes: 0 = +x, 90 = +y)
  bool map_resolves_tilts = false;  // resolution ≤ a third of the map's RMS tilt
};

// `theta_m_deg` and `answered` (1 where the pixel has an answer) per pixel of
// the same region as `heights`.
TiltScaleCheck CheckTiltScale(const HeightMap& heights, double pixel_size_nm, const std::vector<float>& theta_m_deg,
                              const std::vector<std::uint8_t>& answered);

// `--tilt-scale-from-height` (opt-in): the facet length that makes the
// colour's θm scale the map's.  A table made for L answers a frame of
// facets L_f long with tan θm' = (L_f / L) tan θm (paper eq. 1: the colour
// fixes D = D0 + L tan θm), so to first order ratio = θm'/θm = L_f / L and
// L_f = L · ratio.  It assumes that the colour and the map measure the same
// facets, which the paper's do not (its map works at the macro scale).
// Throws a QuantityError (kTiltScaleFromHeight) where the map's tilts are
// mostly its quantisation (map_resolves_tilts false), with fewer than
// kTiltScaleMinPixels pixels, where |θm| and the map's tilt correlate below
// kTiltScaleMinCorrelation pixel by pixel (the map does not see the
// colour's facets: on a default lutgen scene with an unquantised map the
// ratio alone gave L = 143 nm for 200 and α 15 for 30), or where the ratio is outside
// [kTiltScaleMinRatio, kTiltScaleMaxRatio] (α scales as L², so such an L
// needs a table made for it).
inline constexpr double kTiltScaleMinRatio = 0.25, kTiltScaleMaxRatio = 4.0;
inline constexpr std::size_t kTiltScaleMinPixels = 1000;
inline constexpr double kTiltScaleMinCorrelation = 0.5;
double FacetLengthFromTiltScale(const TiltScaleCheck& check, double table_facet_length_nm);

}  // namespace filmcolor
