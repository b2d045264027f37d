// The camera model of docs/model.md §3: pixel → linear RGB → XYZ → CIELAB.
//
//   linear = SrgbDecode(code / max_code)           (IEC 61966-2-1)
//   XYZ_image = M_sRGB · linear                      (Y = 1 for RGB = 1)
//   XYZ_model = g · XYZ_image · 100                  (g: global exposure gain)
//   Lab = XyzToLab(XYZ_model, table white)
//
// That is the sRGB default; a characterised camera (invert --camera, a
// profile of common/colour/camera_profile.h) replaces the first two lines
// with its tone curve, white-balance gains and matrix.
//
// An 8-bit image has far fewer distinct colours than pixels: pixels are
// compacted to their distinct RGB triplets first and everything per colour is
// computed once.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "common/colour/camera_profile.h"
#include "common/colour/colour.h"
#include "common/core/mask_codes.h"
#include "common/io/image_io.h"

namespace filmcolor {

// XYZ_image (Y = 1 for white) of one pixel under the sRGB default.
Vec3 PixelToXyzImage(std::uint16_t r, std::uint16_t g, std::uint16_t b, int max_code);
// The same through a camera profile (CameraDecoder; for the sRGB default bit
// for bit the value above).
Vec3 PixelToXyzImage(std::uint16_t r, std::uint16_t g, std::uint16_t b, int max_code, const CameraProfile& camera);

// Lab of XYZ_image under gain g relative to `white` (0–100 XYZ).
inline Vec3 XyzImageToLab(const Vec3& xyz_image, double gain, const Vec3& white) {
  return XyzToLab({gain * 100.0 * xyz_image[0], gain * 100.0 * xyz_image[1], gain * 100.0 * xyz_image[2]}, white);
}

struct DistinctColours {
  static constexpr std::uint32_t kNone = 0xffffffffu;
  std::vector<std::uint32_t> pixel_colour;      // per pixel: index into the lists below, or kNone (masked)
  std::vector<std::array<std::uint16_t, 3>> rgb;  // distinct code triplets, in first-seen order
  std::vector<std::uint32_t> count;             // pixels per distinct colour
  std::vector<Vec3> xyz_image;                  // per distinct colour
  std::size_t valid_pixels = 0;
  int max_code = 0;  // the image's full scale
  // With a flat field or dark frame (invert/flat_field.h): a distinct colour
  // is a code triplet under one (quantised) correction, correction_of[c]
  // its index into `corrections`, and xyz_image the corrected colour.  Empty
  // without one.
  std::vector<std::uint32_t> correction_of;
  std::vector<LinearCorrection> corrections;
  LinearCorrection CorrectionOf(std::size_t colour) const {
    return correction_of.empty() ? LinearCorrection{} : corrections[correction_of[colour]];
  }
};

// Per pixel of an image, the index of its correction in `table` (a flat
// field and dark frame quantised for the colour cache, invert/flat_field.h);
// both empty: none.
struct PixelCorrections {
  const std::vector<std::uint32_t>* index = nullptr;
  const std::vector<LinearCorrection>* table = nullptr;
  bool any() const { return index && table && !table->empty(); }
  LinearCorrection At(std::size_t pixel) const { return any() ? (*table)[(*index)[pixel]] : LinearCorrection{}; }
};

// Groups the pixels whose mask is kMaskValid by RGB triplet (an
// open-addressing hash map) and converts each distinct colour through
// `camera`.  OpenMP where it helps.
// With `corrections`, pixels of one code triplet under different
// corrections are different colours.
DistinctColours CompactColours(const RgbImage& image, const std::vector<std::uint8_t>& mask,
                               const CameraProfile& camera = SrgbCameraProfile(),
                               const PixelCorrections& corrections = {});

// Lab of every distinct colour under gain g.
std::vector<Vec3> DistinctLab(const DistinctColours& colours, double gain, const Vec3& white);

// Initial masks: saturated (any channel at or above saturation_code; 0 or
// beyond full scale: full scale, max_code) and shadow (L* of the pixel at
// gain 1 relative to `white`, through `camera`, below shadow_l).
// Saturation wins when both apply.  `mask` is resized to the pixel count;
// pixels already non-zero are left as they are.  Saturation looks at the
// raw codes; with `corrections` the shadow test reads the corrected colour.
void ApplyColourMasks(const RgbImage& image, const Vec3& white, double shadow_l, std::vector<std::uint8_t>& mask,
                      const CameraProfile& camera = SrgbCameraProfile(), int saturation_code = 0,
                      const PixelCorrections& corrections = {});

}  // namespace filmcolor
