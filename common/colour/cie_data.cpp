#include "common/colour/cie_data.h"

#include "common/core/errors.h"

namespace filmcolor {

ColorimetricWeights MakeColorimetricWeights(const CieData& cie, const WavelengthGrid& grid) {
  ColorimetricWeights w;
  w.grid = grid;
  const SampledSpectrum e = cie.illuminant.Sample(grid);
  const SampledSpectrum xb = cie.xbar.Sample(grid), yb = cie.ybar.Sample(grid), zb = cie.zbar.Sample(grid);
  const std::size_t n = grid.size();
  // Normalisation k = 100 / Σ E ȳ (docs/model.md §2.7): the perfect reflector has Y = 100.
  double sum_ey = 0;
  for (std::size_t i = 0; i < n; ++i) sum_ey += e[i] * yb[i];
  FILMCOLOR_CHECK(sum_ey > 0);
  const double k = 100.0 / sum_ey;
  w.wx.resize(n);
  w.wy.resize(n);
  w.wz.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    w.wx[i] = k * e[i] * xb[i];
    w.wy[i] = k * e[i] * yb[i];
    w.wz[i] = k * e[i] * zb[i];
    w.white_xyz[0] += w.wx[i];
    w.white_xyz[1] += w.wy[i];
    w.white_xyz[2] += w.wz[i];
  }
  return w;
}

std::array<double, 3> ReflectanceToXyz(const ColorimetricWeights& w, const double* r, std::size_t n) {
  FILMCOLOR_CHECK_EQ(n, w.wx.size());
  double x = 0, y = 0, z = 0;
  for (std::size_t i = 0; i < n; ++i) {
    x += w.wx[i] * r[i];
    y += w.wy[i] * r[i];
    z += w.wz[i] * r[i];
  }
  return {x, y, z};
}

std::array<double, 3> ReflectanceToXyz(const ColorimetricWeights& w, const SampledSpectrum& r) {
  CheckSameGrid(w.grid, r.grid, "reflectance to XYZ");
  return ReflectanceToXyz(w, r.values.data(), r.values.size());
}

}  // namespace filmcolor
