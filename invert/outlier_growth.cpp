#include "invert/outlier_growth.h"

#include <cmath>

#include "common/core/errors.h"
#include "common/core/raster.h"

namespace filmcolor {

std::vector<std::uint8_t> GrowOutliers(int width, int height, const std::vector<float>& ratio,
                                       const std::vector<std::uint8_t>& outlier, double k_grow) {
  const std::size_t n = PixelCount(width, height);
  FILMCOLOR_CHECK_EQ(ratio.size(), n);
  FILMCOLOR_CHECK_EQ(outlier.size(), n);
  std::vector<std::uint8_t> grown(n, 0);
  if (!std::isfinite(k_grow)) return grown;
  const auto above = [&](std::size_t i) { return std::isfinite(ratio[i]) && ratio[i] > k_grow; };
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
      if (outlier[i] || !above(i)) continue;
      bool joined = false;
      for (int dy = -1; dy <= 1 && !joined; ++dy)
        for (int dx = -1; dx <= 1 && !joined; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= width || yy >= height) continue;
          const std::size_t j =
              static_cast<std::size_t>(yy) * static_cast<std::size_t>(width) + static_cast<std::size_t>(xx);
          joined = outlier[j] || above(j);
        }
      grown[i] = joined ? 1 : 0;
    }
  return grown;
}

}  // namespace filmcolor
