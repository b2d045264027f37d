// Pixels the model cannot explain, and whether the frame as a whole fits
// the model (paper mode, with a noise estimate of the frame).
//
// Per answered pixel, its ΔE00 to the fitted θm column is compared with the
// residual an in-model pixel of the same codes would show under the
// frame's noise (pixel_uncertainty.h: the noise orthogonal to the column,
// plus the answer's rounding to the θm grid).  That prediction varies about
// 2× along one column (the camera's ΔE00 per code and the column's
// direction both change with θm), so a single threshold in ΔE00 would mask
// the strongly tilted pixels first and cut the tilt histogram's tail.
//
//  - Outliers: a pixel whose ΔE00 exceeds k times its own predicted RMS
//    residual gets mask code kMaskOutlier and no answer (dust, dirt, a
//    shadowed pit that is not dark enough, a pixel mixing two grains).
//    Where the residual is Gaussian in one dimension, an in-model pixel
//    exceeds k = 5 RMS with probability 6e-7 (2e-11 in two); the measured
//    rate on in-model frames is in docs/validation.md.  invert gives no
//    prediction (so no test) to a pixel with a channel within 3 noise SDs
//    of black or of full scale: its noise is clipped and its colour biased
//    (the strongly tilted facets' saturated colours; masking them would cut
//    the tilt histogram's tail).
//  - The model check: the RMS of the kept pixels' ΔE00 over the RMS of
//    their predicted residuals.  Its expected value on an in-model frame is
//    1 (to first order in the noise; the prediction already removes the
//    noise along the curve, which a distance to a curve never shows); a
//    frame whose model departs from the data (a film-thickness gradient,
//    uneven light, another facet length) shows more.  Above
//    `mismatch_ratio` the frame is flagged model_mismatch.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

namespace filmcolor {

struct ModelCheckOptions {
  double outlier_k = 5.0;       // > 0; infinity: no outlier mask
  double mismatch_ratio = 1.5;  // > 1: the residual ratio above which the frame is flagged
  // outlier_growth.h: the mask grows from the outliers into 8-connected
  // pixels above this many predicted residuals; (0, outlier_k],
  // infinity (or outlier_k infinite): no growth.  Grown once, after the
  // globals and fields are final (invert's GrowOutlierMask says why).
  double outlier_grow_k = 2.5;
};

struct ModelCheck {
  bool ran = false;                // paper mode with a noise estimate
  double outlier_k = 0, mismatch_ratio_limit = 0;
  std::size_t checked_pixels = 0;      // answered pixels with a prediction
  std::size_t unpredicted_pixels = 0;  // answered pixels without one (column end, no tangent, clipped noise)
  std::size_t clipped_noise_pixels = 0;  // of those: a channel within 3 noise SDs of black or full scale (set by invert)
  std::size_t outlier_pixels = 0;        // with the grown ones (set by invert)
  double outlier_grow_k = 0;
  std::size_t grown_outlier_pixels = 0;  // of those: added by the growth (outlier_growth.h; set by invert)
  double residual_rms_de00 = 0, predicted_rms_de00 = 0;  // over the kept pixels
  double residual_ratio = 0;                             // their ratio (expected 1 in-model)
  bool model_mismatch = false;
  // Set by invert: the globals were fitted again without the outliers of a
  // first pass (this many pixels); 0: not refitted.
  std::size_t refitted_without_outliers = 0;
};

// Throws InputError for options out of range.
void CheckModelCheckOptions(const ModelCheckOptions& o);

// Over queries (distinct colours or pixels): `delta_e00` the answer's
// ΔE00, `predicted_rms_de00` its predicted residual (NaN: none), `weight`
// its pixel count, `answered` whether it has an answer.  Sets outlier[q] = 1
// for the outliers (resized to the queries).
ModelCheck CheckModel(const std::vector<float>& delta_e00, const std::vector<float>& predicted_rms_de00,
                      const std::vector<double>& weight, const std::vector<std::uint8_t>& answered,
                      const ModelCheckOptions& o, std::vector<std::uint8_t>& outlier);

}  // namespace filmcolor
