// The raster types every layer shares: a camera image (RGB code values), a
// height map and a pixel rectangle.  Reading and writing them is
// common/io/image_io.h.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace filmcolor {

// width · height without int overflow.
inline std::size_t PixelCount(int width, int height) {
  return static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
}

struct RgbImage {
  int width = 0, height = 0;
  int bits = 8;                  // 8 or 16
  std::vector<std::uint16_t> rgb;  // [y][x][3], R, G, B code values
  int max_code() const { return bits == 8 ? 255 : 65535; }
  std::size_t pixel_count() const { return PixelCount(width, height); }
};

// Pixel rectangle: x, y of the top-left corner, width w, height h (pixels).
struct Roi {
  int x = 0, y = 0, w = 0, h = 0;
};

struct HeightMap {
  int width = 0, height = 0;
  std::vector<float> height_nm;  // [y][x]; NaN = missing
};

}  // namespace filmcolor
