#include "common/core/raster.h"
#include "common/core/stencil.h"

#include "common/core/dense_linear.h"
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

namespace {

template <typename T>
RasterPlane FitPlane(int width, int height, const T* f) {
  // Centred coordinates u = x − x̄, v = y − ȳ: the normal equations of
  // f ≈ a' + b u + c v (a' = a + b x̄ + c ȳ).
  const double xc = 0.5 * (width - 1), yc = 0.5 * (height - 1);
  std::vector<double> normal(9, 0.0), rhs(3, 0.0);
  RasterPlane plane;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double v = static_cast<double>(f[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                                             static_cast<std::size_t>(x)]);
      if (!std::isfinite(v)) continue;
      const double row[3] = {1.0, x - xc, y - yc};
      for (std::size_t i = 0; i < 3; ++i) {
        rhs[i] += row[i] * v;
        for (std::size_t k = 0; k < 3; ++k) normal[i * 3 + k] += row[i] * row[k];
      }
      ++plane.points;
    }
  const std::vector<double> inverse = InverseSpd(normal, 3);
  if (plane.points < 3 || inverse.empty()) return plane;
  double beta[3] = {0, 0, 0};
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t k = 0; k < 3; ++k) beta[i] += inverse[i * 3 + k] * rhs[k];
  plane.b = beta[1];
  plane.c = beta[2];
  plane.a = beta[0] - beta[1] * xc - beta[2] * yc;
  plane.valid = true;
  return plane;
}

}  // namespace

RasterPlane FitRasterPlane(int width, int height, const float* f) { return FitPlane(width, height, f); }
RasterPlane FitRasterPlane(int width, int height, const double* f) { return FitPlane(width, height, f); }

}  // namespace filmcolor
