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
// come in lines along grain boundaries, next to each other and to the
// outliers, where in-model pixels above the lower threshold are isolated
// events: so, as in hysteresis thresholding (Canny 1986), a tested pixel
// whose ratio ΔE00 / predicted residual exceeds k_grow (default 2.5) is also
// an outlier when one of its 8 neighbours is an outlier or exceeds k_grow
// too.  Two in-model neighbours both above 2.5 occur with probability about
// 8 · 0.0022² ≈ 4e-5 per pixel, so an in-model frame keeps its answers.
#pragma once

#include <cstdint>
#include <vector>

namespace filmcolor {

// `ratio` per pixel ([y][x], width × height): ΔE00 over the predicted
// residual, NaN where the pixel is not tested; `outlier` per pixel, 1 for
// the per-pixel test's outliers.  Returns 1 for the pixels the growth adds
// (never an outlier already, never an untested pixel).  k_grow > 0
// (infinity: none added).
std::vector<std::uint8_t> GrowOutliers(int width, int height, const std::vector<float>& ratio,
                                       const std::vector<std::uint8_t>& outlier, double k_grow);

}  // namespace filmcolor
