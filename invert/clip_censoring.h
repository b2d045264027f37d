// Pixels near a clipping point, chosen by the model rather than by the
// observation.
//
// A camera code clips at 0 and at full scale.  Leaving out the pixels whose
// *observed* code is clipped (the saturation mask, a channel at 0) keeps the
// pixels just below the clip only when their noise happened to be negative:
// the kept pixels near the clip are biased, and on a frame with many of
// them the globals are too.  Measured (256-step table, 192² frames of D0
// 121 nm, α 30, g 0.72, 1.5 DN, 44 % of the pixels with R ≥ 250, 16 seeds):
// α low by 0.51 and g high by 0.23 %, 7 and 9 standard errors; masking the
// observed codes 3 SDs below full scale only moves the cut (α low by 0.29).
// Adding noise once more (the noise-bias correction) cannot see this bias:
// the censored pixels are gone from its sample.
//
// The fix is a selection that does not depend on the noise: a colour stays
// in the fit when the code the *model* predicts for it (its best node of
// the fitted θm column, through the camera's inverse) lies at least
// k noise SDs inside [0, full scale] in every channel.  Its observed code
// then reaches a clip with probability below Φ(−k) (0.13 % at k = 3), so
// the kept pixels' noise is not truncated.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/core/units.h"
#include "invert/global_fit.h"

namespace filmcolor {

// The noise SDs between a predicted code and a clip below which a colour is
// left out (Φ(−3) = 0.13 % of its pixels then reach the clip by noise).
inline constexpr double kClipMarginSigmas = 3.0;

struct ClipCensoring {
  std::vector<char> censored;    // per colour of the fit sample
  std::size_t colours = 0;       // censored colours
  double pixels = 0;             // their sampled pixels (Σ weights)
  double share = 0;              // of the sample's pixels
  double margin_sigmas = kClipMarginSigmas;
};

// The fitted model's globals that set a colour's predicted code.
struct ClipModel {
  double gain = 1;                     // XYZ_model = g · XYZ_image · 100
  Vec3 white_balance{1.0, 1.0, 1.0};   // w (w_G = 1) with the white-balance fit, else 1
};

// Which of `sample`'s colours the model puts within `margin_sigmas` noise
// SDs (`sigma_dn`, codes) of 0 or of `sample.max_code`: each colour's
// nearest (CIEDE2000) node of the fitted θm column (`column_lab`, Lab
// relative to the table's `white`) at the model's gain, that node's
// XYZ_image through `camera`'s inverse to codes.  Nothing is censored (all
// zero) where the codes' full scale or the noise is not known.
ClipCensoring CensorNearClipping(const FitSample& sample, const std::vector<Vec3>& column_lab, const Vec3& white,
                                 const ClipModel& model, const CameraProfile& camera,
                                 const std::array<double, 3>& sigma_dn, double margin_sigmas = kClipMarginSigmas);

// `sample` without the colours marked in `drop` (their tiles and codes too).
FitSample WithoutColours(const FitSample& sample, const std::vector<char>& drop);

}  // namespace filmcolor
