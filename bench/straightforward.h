// The straightforward design the benchmarks measure invert against: one
// FLANN query per pixel on the raw table (every valid node, no merging of
// identical colours), k = 8 Euclidean candidates re-ranked by CIEDE2000, no
// colour cache.  Shared by bench_invert (a pixel sample, in process) and
// bench_straightforward (a whole process, every pixel).
#pragma once

#include <chrono>
#include <cstdint>
#include <vector>

#include "common/colour/ciede2000.h"
#include "common/io/image_io.h"
#include "common/table/table.h"
#include "invert/camera.h"
#include "invert/flann_include.h"

namespace filmcolor {

struct Straightforward {
  double seconds = 0;
  std::size_t pixels = 0;
  std::vector<std::uint32_t> node;  // per sampled pixel
  std::vector<float> delta_e00;     // its CIEDE2000 to the pixel
};

// One FLANN query per pixel on the raw table (every valid node, no merging),
// k = 8, CIEDE2000 re-rank; no colour cache.  `pixels` of the image only.
inline Straightforward RunStraightforward(const Table& t, const RgbImage& img, double gain, std::size_t pixels) {
  std::vector<float> pts;
  std::vector<std::uint32_t> nodes;
  for (std::size_t n = 0; n < t.axes.NodeCount(); ++n)
    if (t.valid[n]) {
      nodes.push_back(static_cast<std::uint32_t>(n));
      for (int c = 0; c < 3; ++c) pts.push_back(t.lab[n * 3 + c]);
    }
  flann::Matrix<float> data(pts.data(), nodes.size(), 3);
  flann::Index<flann::L2<float>> index(data, flann::KDTreeSingleIndexParams(10));
  index.buildIndex();
  const Vec3 white = {t.white_xyz[0], t.white_xyz[1], t.white_xyz[2]};
  Straightforward s;
  s.pixels = std::min(pixels, img.pixel_count());
  s.node.resize(s.pixels);
  s.delta_e00.resize(s.pixels);
  const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel
  {
    std::vector<std::size_t> idx(8);
    std::vector<float> dist(8);
    flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED);
    params.cores = 1;
#pragma omp for schedule(dynamic, 256)
    for (std::size_t p = 0; p < s.pixels; ++p) {
      const Vec3 lab = XyzImageToLab(
          PixelToXyzImage(img.rgb[p * 3], img.rgb[p * 3 + 1], img.rgb[p * 3 + 2], img.max_code()), gain, white);
      float q[3] = {static_cast<float>(lab[0]), static_cast<float>(lab[1]), static_cast<float>(lab[2])};
      flann::Matrix<float> query(q, 1, 3);
      flann::Matrix<std::size_t> mi(idx.data(), 1, 8);
      flann::Matrix<float> md(dist.data(), 1, 8);
      index.knnSearch(query, mi, md, 8, params);
      double best = 1e300;
      std::uint32_t best_node = 0;
      for (int k = 0; k < 8; ++k) {
        const std::size_t i = idx[k];
        const double de = DeltaE2000(lab, {pts[i * 3], pts[i * 3 + 1], pts[i * 3 + 2]});
        if (de < best || (de == best && nodes[i] < best_node)) {
          best = de;
          best_node = nodes[i];
        }
      }
      s.node[p] = best_node;
      s.delta_e00[p] = static_cast<float>(best);
    }
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace filmcolor
