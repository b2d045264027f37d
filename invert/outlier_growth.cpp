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
  // Flood fill from every outlier through 8-connected pixels above k_grow.
  std::vector<std::size_t> stack;
  for (std::size_t i = 0; i < n; ++i)
    if (outlier[i]) stack.push_back(i);
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    const int x = static_cast<int>(i % static_cast<std::size_t>(width)), y = static_cast<int>(i / static_cast<std::size_t>(width));
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int xx = x + dx, yy = y + dy;
        if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= width || yy >= height) continue;
        const std::size_t j = static_cast<std::size_t>(yy) * static_cast<std::size_t>(width) + static_cast<std::size_t>(xx);
        if (outlier[j] || grown[j] || !above(j)) continue;
        grown[j] = 1;
        stack.push_back(j);
      }
  }
  return grown;
}

}  // namespace filmcolor
