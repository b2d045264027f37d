// The outlier mask grown along lines of pixels just off the model
// (paper mode with a noise estimate; model_check.h tests each pixel alone).
//
// A pixel that mixes two grains' colours (a defocused objective, a Bayer
// sensor's demosaicing, JPEG's chroma) lies between the two colours, off the
// θm column by a few of its predicted residuals.  The per-pixel test at
// k = 5 (model_check.h) masks the far ones but answers those 3–5 residuals
// off (measured on a 1 px defocus: half of the pixels whose noise-free colour
// is ≥ 3 residuals from the model), and a lower k for every pixel would mask
// in-model pixels too (measured on in-model 256² frames: 0.22 % exceed 2.5
// residuals, 0.026 % exceed 3; a Gaussian residual in the two dimensions
// across the column exceeds t RMS with probability exp(−t²)).  Mixed pixels
// come in lines along grain boundaries, connected to the outliers of the
// same boundary, where in-model pixels above a lower threshold are isolated
// events: so, as in hysteresis thresholding (Canny 1986), the mask grows from
// the per-pixel test's outliers into every 8-connected tested pixel whose
// ratio ΔE00 / predicted residual exceeds k_grow (default 2.5), and on
// through those.  A frame without outliers grows nothing, so an in-model
// frame keeps its answers.  (A rule that also joined two neighbours both
// above k_grow without an outlier masked 8 % of a refined in-model frame on a
// 1° table, whose predicted residuals are too small there; measured on a 1 px
// defocus with the camera's noise given, the flood fill masks 98.9 % of the
// pixels 3 or more residuals off, and 0.3 % of the clean ones.)
#pragma once

#include <cstdint>
#include <vector>

namespace filmcolor {

// `ratio` per pixel ([y][x], width × height): ΔE00 over the predicted
// residual, NaN where the pixel is not tested; `outlier` per pixel, 1 for
// the per-pixel test's outliers.  Returns 1 for the pixels the growth adds:
// those above k_grow joined to an outlier by 8-connected pixels above k_grow
// (never an outlier already, never an untested pixel).  k_grow > 0
// (infinity: none added).
std::vector<std::uint8_t> GrowOutliers(int width, int height, const std::vector<float>& ratio,
                                       const std::vector<std::uint8_t>& outlier, double k_grow);

}  // namespace filmcolor
