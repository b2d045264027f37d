// One scalar map as a single-page TIFF that the field's viewers calibrate:
// Fiji/ImageJ, napari through tifffile, and any libtiff reader.
//
// The file (libtiff):
//   - one page, one sample per pixel (MinIsBlack), rows top to bottom, in
//     strips of about 256 KiB; float32 (SampleFormat IEEE float, NaN kept
//     bit for bit) or uint8; the host's byte order (little-endian here);
//     classic TIFF, BigTIFF only when the samples pass 4 GiB (older ImageJ
//     reads classic TIFF only);
//   - uncompressed.  Measured on 1600 × 1200 float32 maps of a scene: 5 ms a
//     map uncompressed, 150 ms with deflate level 1 and the floating-point
//     predictor (3× smaller), and that predictor is read neither by ImageJ
//     1.53t ("unsupported predictor value of 3") nor by Debian's tifffile
//     without imagecodecs; result.h5 is the compressed copy;
//   - the pixel size, when known, as XResolution = YResolution = pixels per
//     centimetre with ResolutionUnit 3 (centimetre), so that the tags alone
//     give the physical size; ImageJ reads the description's `unit=um` and
//     converts centimetres to µm (ImageJ's FileOpener; checked with Debian's
//     ImageJ 1.53t, whose calibration then reads µm and the pixel size, and
//     with the value unit from vunit).  Without a pixel size there are no
//     resolution tags and the description says so;
//   - ImageDescription in ImageJ's key=value convention, so ImageJ and
//     tifffile (`TiffFile.imagej_metadata`) read it:
//         ImageJ=1.11a
//         images=1
//         unit=um                 only with a pixel size (the length unit)
//         vunit=nm                float maps with a unit (ImageJ's value unit)
//         min=0 / max=6           with a display range (ImageJ's display range)
//         quantity=...            what the values are (ASCII)
//         quantity_unit=nm        their unit, or "dimensionless"
//         pixel_size_um=0.2       or pixel_size=unknown (...)
//         KEY=VALUE               the caller's notes, in order
//     No `spacing`: that is ImageJ's z step, and a map is one plane.
//     Keys are [a-z0-9_], values printable ASCII without '=' or '\\'
//     (tifffile splits a line at every '='; Java's Properties reads '\\' as
//     an escape);
//   - Software: the caller's (e.g. "filmcolor 1.0 invert").
// No DateTime tag: one run gives the same bytes.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace filmcolor {

struct TiffMapInfo {
  std::string quantity;    // what the values are, e.g. "facet tilt theta_m"
  std::string value_unit;  // of the values: "deg", "nm"; empty = dimensionless
  // Pixel pitch in µm, > 0 and finite; unset = not known (no resolution tags).
  std::optional<double> pixel_size_um;
  // Why the pixel size is not known (the description's pixel_size line).
  std::string no_pixel_size_reason = "not given";
  std::optional<std::pair<double, double>> display_range;  // ImageJ min, max
  std::vector<std::pair<std::string, std::string>> notes;  // extra description lines
  std::string software;                                    // the Software tag
};

// The ImageDescription written for `info` (the lines above, each ending in
// '\n').  `is_float`: whether the samples are float32 (vunit is written only
// for those).
std::string ImageJDescription(const TiffMapInfo& info, bool is_float);

// Writes `values` ([y][x], width · height of them) to `path`.  Throws
// InputError naming `path` when the file cannot be created or written (with
// libtiff's message; nothing is printed); a bad `info` (a key or value
// outside the rules above, a pixel size <= 0) is a programming error.
void WriteMapTiff(const std::string& path, int width, int height, const std::vector<float>& values,
                  const TiffMapInfo& info);
void WriteMapTiff(const std::string& path, int width, int height, const std::vector<std::uint8_t>& values,
                  const TiffMapInfo& info);

}  // namespace filmcolor
