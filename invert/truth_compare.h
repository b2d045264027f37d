// Validation against a synthetic scene's truth (`lutgen scene` writes
// DIR/truth.h5): per-pixel errors of the recovered θm and D, and the noise
// floor — CIEDE2000 between the truth colour and the noisy pixel — that no
// table resolution can beat.  `invert --truth DIR/truth.h5` adds the numbers
// to summary.json ("truth").
#pragma once

#include <cstddef>
#include <string>

#include "common/colour/camera_profile.h"
#include "common/colour/colour.h"
#include "common/io/image_io.h"
#include "common/io/truth_io.h"
#include "invert/camera.h"

namespace filmcolor {

struct InversionResult;

struct TruthComparison {
  std::size_t compared_pixels = 0;  // valid in the result and in the truth
  double theta_rms_deg = 0, theta_p95_deg = 0, theta_max_deg = 0;
  double d_rms_nm = 0, d_p95_nm = 0;
  // |θm| error RMS: what a model in which θm and −θm look alike (L = 0, the
  // grain model) can recover.
  double abs_theta_rms_deg = 0;
  // The same θm / D RMS over the unambiguous pixels only (mask valid, not
  // ambiguous) and their count: does the ambiguity flag pick the bad ones?
  std::size_t unambiguous_pixels = 0;
  double theta_rms_unambiguous_deg = 0, d_rms_unambiguous_nm = 0;
  // Mean ΔE00 between the truth colour (truth.h5 `xyz_model`, the forward
  // model before the camera) and the pixel's Lab at the truth gain; NaN
  // when the truth has no `xyz_model`.
  double noise_floor_de00 = 0;
};

// `image` is the inverted region (already cropped), `result.region` says
// where it lies in the truth's full image; `camera` turns its codes into
// XYZ_image for the noise floor (through `corrections`, the region's flat
// field and dark frame, when given).  Throws InputError when the truth's maps do
// not have the full image's size or no pixel is valid in both.
TruthComparison CompareWithTruth(const SceneTruth& truth, int full_width, int full_height, const RgbImage& image,
                                 const InversionResult& result, const Vec3& white,
                                 const CameraProfile& camera = SrgbCameraProfile(),
                                 const PixelCorrections& corrections = {});

}  // namespace filmcolor
