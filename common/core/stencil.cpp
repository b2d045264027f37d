#include "common/core/raster.h"
#include "common/core/stencil.h"

#include "common/core/errors.h"
#include "common/core/units.h"

namespace filmcolor {

FivePointStencil StencilAt(int width, int height, int x, int y, double pitch) {
  const std::size_t W = static_cast<std::size_t>(width);
  FivePointStencil s;
  s.centre = static_cast<std::size_t>(y) * W + static_cast<std::size_t>(x);
  // Neighbours, or the pixel itself beyond the border (one-sided difference).
  s.left = x > 0 ? s.centre - 1 : s.centre;
  s.right = x < width - 1 ? s.centre + 1 : s.centre;
  s.up = y > 0 ? s.centre - W : s.centre;
  s.down = y < height - 1 ? s.centre + W : s.centre;
  // Distance between the two points differenced: 2p inside, p at the border.
  s.x_span = (x > 0 && x < width - 1) ? 2.0 * pitch : pitch;
  s.y_span = (y > 0 && y < height - 1) ? 2.0 * pitch : pitch;
  return s;
}

std::vector<float> StencilTiltDeg(int width, int height, const std::vector<double>& height_nm,
                                  double pixel_size_nm) {
  FILMCOLOR_CHECK_EQ(height_nm.size(), PixelCount(width, height));
  std::vector<float> tilt(height_nm.size());
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const FivePointStencil s = StencilAt(width, height, x, y, pixel_size_nm);
      tilt[s.centre] = static_cast<float>(RadToDeg(SurfaceTiltRad(StencilGradient(height_nm.data(), s))));
    }
  return tilt;
}

}  // namespace filmcolor
