// Fitting what the field check (field_check.h) found: a D0 that varies over
// the frame (a film-thickness gradient) and an exposure gain that varies
// (uneven illumination, vignetting), as low-order surfaces over the region,
// with α refitted under them.
//
// Field models, per global (D0 in nm, the gain in log g), over the region's
// normalised coordinates x̂, ŷ ∈ [−½, ½]:
//   constant   one value (the joint fit's, or for a gain with a D0 field the
//              tiles' precision-weighted mean)
//   plane      c0 + c1 x̂ + c2 ŷ
//   quadratic  c0 + c1 x̂ + c2 ŷ + c3 x̂² + c4 x̂ŷ + c5 ŷ²  (a radial fall-off
//              about any axis is a quadratic in log g)
//   auto       (the default) constant unless the field check rejects one
//              value (d0_not_constant, illumination_not_uniform) and, for D0,
//              the field is identifiable; then the plane, or the quadratic
//              when the tiles' χ² about the plane rejects it at `level`.
//
// Method ("tiled fit"): α is shared; each tile t of the field check has its
// own (D0_t, g_t), fitted as there (FitTileGlobals, from the field check's
// estimates).  The total objective T(α) = Σ_t n_t F_t(α; D0_t, g_t) / Σ n_t
// — the joint fit's objective with per-tile D0 and gain — is evaluated at
// α̂ and α̂ ± alpha_step (α̂ the joint fit's; the three shifted while the
// minimum is at an end, at most 4 times) and α* is the parabola's vertex; its
// standard error is the sandwich √Var(mean s)/T″, s_i = the pixels'
// residual differences across α (envelope theorem: the tiles' own D0_t,
// g_t re-optimised), clustered by 8 × 8 px block.  At α* the tiles are fitted
// once more, and each surface is the weighted least-squares fit of the tile
// estimates (weights 1/SE²), its coefficients' standard errors from
// (XᵀWX)⁻¹, the tiles' χ² about it reported.  With both fields, each tile's
// D0 is fitted once more with its gain held at the gain surface
// (backfitting: the gain is far better determined, and a tile's own gain
// takes up part of its D0 change), and the D0 surface is fitted to those.
// The per-pixel solve then
// searches each pixel's colour at its own gain on the θm column at its own D0
// (inversion.h).
#pragma once

#include <array>
#include <limits>
#include <string>
#include <vector>

#include "invert/field_check.h"

namespace filmcolor {

enum class FieldModel { kConstant, kPlane, kQuadratic, kAuto };
const char* FieldModelName(FieldModel m);  // "constant", "plane", "quadratic", "auto"
// One of those names; anything else is an InputError naming `option`.
FieldModel ParseFieldModel(const std::string& text, const std::string& option);

struct FieldFitOptions {
  FieldModel d0 = FieldModel::kAuto, gain = FieldModel::kAuto;
  double alpha_step = 1.0;  // the tiled fit's α spacing, > 0
  double d0_bin_nm = 0.05;  // the per-pixel solve's D0 columns are this far apart, (0, 1]
};

// Throws InputError for options out of range.
void CheckFieldFitOptions(const FieldFitOptions& o);

struct FieldSurface {
  FieldModel model = FieldModel::kConstant;   // never kAuto once fitted
  std::array<double, 6> coefficient{};        // [1, x̂, ŷ, x̂², x̂ŷ, ŷ²]; unused terms 0
  std::array<double, 6> standard_error{};     // NaN where not fitted
  double chi_square = 0, dof = 0, p_value = 1;  // the tiles about the surface
  // The value at a pixel of a width × height region.
  double At(double x_px, double y_px, int width, int height) const;
};

struct FieldFit {
  bool fitted = false;  // a D0 or gain field was fitted (else the constant globals stand)
  std::string reason;   // why not
  FieldSurface d0, log_gain;
  double roughness = 0, roughness_se = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> alpha_values, alpha_objective;  // the tiled fit's evaluations
  double objective = 0;  // T(α*) by the parabola
  std::vector<FieldTile> d0_tiles, gain_tiles;  // at α* (the gain's in g)
  int model_columns = 0, stencils = 0;
};

// Which fields to fit (auto: from `check`), and the tiled fit if any.  The
// arguments are those of CheckFields; `check` its result on this frame.
FieldFit FitFields(const FacetFilmModel& model, const CieData& cie, const JointFit& fit, const FieldCheck& check,
                   const std::vector<double>& theta_m_deg, double min_lightness, const Vec3& white, int width,
                   int height, const std::vector<std::uint32_t>& pixel_colour,
                   const std::vector<Vec3>& colour_xyz_image, const std::vector<std::uint8_t>& usable,
                   const FieldCheckOptions& check_options, const FieldFitOptions& o);

}  // namespace filmcolor
