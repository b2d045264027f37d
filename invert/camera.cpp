#include "invert/camera.h"

#include <cstddef>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "common/core/errors.h"
#include "common/core/key_index.h"

namespace filmcolor {
namespace {

// Linear sRGB (0–1) of every code value of a `bits`-bit channel:
// SrgbDecode(code / max_code) (IEC 61966-2-1), built once.
const std::vector<double>& DecodeTable8() {
  static const std::vector<double> table = [] {
    std::vector<double> t(256);
    for (std::size_t code = 0; code < t.size(); ++code) t[code] = SrgbDecode(static_cast<double>(code) / 255.0);
    return t;
  }();
  return table;
}

const std::vector<double>& DecodeTable16() {
  static const std::vector<double> table = [] {
    std::vector<double> t(65536);
    for (std::size_t code = 0; code < t.size(); ++code) t[code] = SrgbDecode(static_cast<double>(code) / 65535.0);
    return t;
  }();
  return table;
}

// XYZ_image of one pixel; the caller has checked max_code > 0 and, for
// max_code 255, that the codes are ≤ 255 (no checks here: this runs inside
// OpenMP loops, which an exception must not leave).
Vec3 PixelToXyzImageUnchecked(std::uint16_t r, std::uint16_t g, std::uint16_t b, int max_code) {
  Vec3 linear;
  if (max_code == 255) {
    const std::vector<double>& lut = DecodeTable8();
    linear = {lut[r], lut[g], lut[b]};
  } else if (max_code == 65535) {
    const std::vector<double>& lut = DecodeTable16();
    linear = {lut[r], lut[g], lut[b]};
  } else {
    // Any other full scale (e.g. 12-bit data): decode directly.
    const double scale = 1.0 / static_cast<double>(max_code);
    linear = {SrgbDecode(r * scale), SrgbDecode(g * scale), SrgbDecode(b * scale)};
  }
  // XYZ_image = M_sRGB · linear (Y = 1 for RGB = 1).
  return Multiply(LinearSrgbToXyzMatrix(), linear);
}

// Programming-error checks of an image's shape and, for 8-bit images, that
// every code fits 8 bits.
void CheckImage(const RgbImage& image) {
  FILMCOLOR_CHECK(image.bits == 8 || image.bits == 16);
  FILMCOLOR_CHECK(image.width >= 0 && image.height >= 0);
  FILMCOLOR_CHECK_EQ(image.rgb.size(), image.pixel_count() * 3);
  if (image.bits == 8) {
    std::uint16_t all = 0;
    for (const std::uint16_t code : image.rgb) all = static_cast<std::uint16_t>(all | code);
    FILMCOLOR_CHECK_LE(all, 255);
  }
}

}  // namespace

Vec3 PixelToXyzImage(std::uint16_t r, std::uint16_t g, std::uint16_t b, int max_code) {
  FILMCOLOR_CHECK(max_code > 0);
  FILMCOLOR_CHECK(r <= max_code && g <= max_code && b <= max_code);
  return PixelToXyzImageUnchecked(r, g, b, max_code);
}

Vec3 PixelToXyzImage(std::uint16_t r, std::uint16_t g, std::uint16_t b, int max_code, const CameraProfile& camera) {
  FILMCOLOR_CHECK(max_code > 0);
  FILMCOLOR_CHECK(r <= max_code && g <= max_code && b <= max_code);
  return CameraDecoder(camera, max_code).Xyz(r, g, b);
}

DistinctColours CompactColours(const RgbImage& image, const std::vector<std::uint8_t>& mask,
                               const CameraProfile& camera, const PixelCorrections& corrections) {
  CheckImage(image);
  const std::size_t n = image.pixel_count();
  // An empty mask means every pixel is valid.
  FILMCOLOR_CHECK(mask.empty() || mask.size() == n);
  FILMCOLOR_CHECK_LE(n, static_cast<std::size_t>(DistinctColours::kNone));

  DistinctColours out;
  out.max_code = image.max_code();
  out.pixel_colour.assign(n, DistinctColours::kNone);
  const std::uint16_t* rgb = image.rgb.data();

  // Scan in row-major order so the colour indices are in first-seen order.
  const auto add_colour = [&out, rgb](std::size_t i) {
    const auto index = static_cast<std::uint32_t>(out.rgb.size());
    out.rgb.push_back({rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]});
    out.count.push_back(0);
    return index;
  };
  // Packed key R << 32 | G << 16 | B (common/core/key_index.h).
  KeyIndexTable index_of;
  const bool corrected = corrections.any();
  if (corrected) FILMCOLOR_CHECK_EQ(corrections.index->size(), n);
  // With corrections the key also holds the correction's index: above the
  // codes' 3 × bits bits when it fits in the 64 (kEmpty, all ones, needs
  // every channel at full scale, which the saturation mask has taken).
  const int code_bits = 3 * image.bits;
  const bool packed = !corrected || (corrections.table->size() < (std::uint64_t{1} << (64 - code_bits)) - 1);
  std::unordered_map<std::uint64_t, std::uint32_t> wide;  // (key, correction) where they do not fit: hashed again
  for (std::size_t i = 0; i < n; ++i) {
    if (!mask.empty() && mask[i] != kMaskValid) continue;
    const std::uint64_t codes = (static_cast<std::uint64_t>(rgb[3 * i]) << (2 * image.bits)) |
                                (static_cast<std::uint64_t>(rgb[3 * i + 1]) << image.bits) | rgb[3 * i + 2];
    std::uint32_t* slot;
    std::uint32_t wide_index = DistinctColours::kNone;
    if (!corrected) {
      slot = &index_of.FindOrInsert(codes);
    } else if (packed) {
      slot = &index_of.FindOrInsert(codes | (static_cast<std::uint64_t>((*corrections.index)[i]) << code_bits));
    } else {
      slot = &wide_index;  // resolved below
    }
    std::uint32_t index;
    if (slot == &wide_index) {
      // 16-bit codes under more corrections than the key holds: a map per
      // correction's codes (exact keys, no collisions).
      const std::uint64_t key = (static_cast<std::uint64_t>((*corrections.index)[i]) << 48) | codes;
      const auto [it, inserted] = wide.emplace(key, static_cast<std::uint32_t>(out.rgb.size()));
      if (inserted) {
        add_colour(i);
        out.correction_of.push_back((*corrections.index)[i]);
      }
      index = it->second;
    } else {
      if (*slot == KeyIndexTable::kUnset) {
        *slot = add_colour(i);
        if (corrected) out.correction_of.push_back((*corrections.index)[i]);
      }
      index = *slot;
    }
    out.pixel_colour[i] = index;
    ++out.count[index];
    ++out.valid_pixels;
  }
  if (corrected) out.corrections = *corrections.table;

  // XYZ_image once per distinct colour, through the camera (and the correction).
  const std::size_t colours = out.rgb.size();
  const CameraDecoder decoder(camera, image.max_code());
  out.xyz_image.resize(colours);
#pragma omp parallel for schedule(static)
  for (std::size_t c = 0; c < colours; ++c)
    out.xyz_image[c] = corrected ? decoder.Xyz(out.rgb[c][0], out.rgb[c][1], out.rgb[c][2], out.CorrectionOf(c))
                                 : decoder.Xyz(out.rgb[c][0], out.rgb[c][1], out.rgb[c][2]);
  return out;
}

std::vector<Vec3> DistinctLab(const DistinctColours& colours, double gain, const Vec3& white) {
  const std::size_t n = colours.xyz_image.size();
  std::vector<Vec3> lab(n);
#pragma omp parallel for schedule(static)
  for (std::size_t c = 0; c < n; ++c) lab[c] = XyzImageToLab(colours.xyz_image[c], gain, white);
  return lab;
}

void ApplyColourMasks(const RgbImage& image, const Vec3& white, double shadow_l, std::vector<std::uint8_t>& mask,
                      const CameraProfile& camera, int saturation_code, const PixelCorrections& corrections) {
  CheckImage(image);
  if (saturation_code <= 0 || saturation_code > image.max_code()) saturation_code = image.max_code();
  const std::size_t n = image.pixel_count();
  // A longer mask belongs to another image: a programming error.
  FILMCOLOR_CHECK_LE(mask.size(), n);
  mask.resize(n, kMaskValid);
  const std::uint16_t* rgb = image.rgb.data();
  const auto saturated = static_cast<std::uint16_t>(saturation_code);
  const CameraDecoder decoder(camera, image.max_code());
  // Y_image at which L* (gain 1, relative to `white`) equals shadow_l.
  const double y_shadow = LabToXyz({shadow_l, 0, 0}, white)[1] / 100.0;
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    if (mask[i] != kMaskValid) continue;  // an earlier mask stands
    const std::uint16_t r = rgb[3 * i], g = rgb[3 * i + 1], b = rgb[3 * i + 2];
    // Saturation wins over shadow: check it first.
    if (r >= saturated || g >= saturated || b >= saturated) {
      mask[i] = kMaskSaturated;
      continue;
    }
    // L* < shadow_l ⟺ Y < y_shadow (L* is monotonic in Y): one XYZ, no cube root.
    const double y = corrections.any() ? decoder.Xyz(r, g, b, corrections.At(i))[1] : decoder.Xyz(r, g, b)[1];
    if (y < y_shadow) mask[i] = kMaskShadow;
  }
}

}  // namespace filmcolor
