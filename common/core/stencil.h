// The 5-point stencil (docs/model.md §5; the paper's step 1, "5-pixel
// stencil"): the gradient of a field f sampled on a width × height raster,
// [y][x] order, at pitch p, from the pixel's four neighbours.
//
//   ∂f/∂x ≈ (f[x+1] − f[x−1]) / 2p,   ∂f/∂y ≈ (f[y+1] − f[y−1]) / 2p
//
// Inside, the central difference is exact for polynomials up to degree 2 (the
// truncation error is −p²/6 · ∂³f/∂x³).  At the border the one-sided
// difference (f[1] − f[0]) / p or (f[w−1] − f[w−2]) / p is used, first-order
// accurate (exact for planes).  On a raster one pixel wide (or high) both
// points are the pixel itself and the difference is 0.
// Worked value: f = 50·x nm at p = 200 nm gives ∂f/∂x = 0.25 everywhere and
// a tilt atan 0.25 = 14.0362°.
//
// One implementation for every caller: the height-map normals of invert
// (invert/height_analysis.h ComputeNormals) and the macro tilt and the
// terrace-undulation scale of lutgen's scenes (lutgen/scene.h).
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

namespace filmcolor {

// The stencil's points at one pixel: indices into the [y][x] array (a
// neighbour beyond the border is the pixel itself) and the distance between
// the two points of each difference (2p inside, p at the border).
struct FivePointStencil {
  std::size_t centre = 0;
  std::size_t left = 0, right = 0;  // x − 1, x + 1
  std::size_t up = 0, down = 0;     // y − 1, y + 1
  double x_span = 0, y_span = 0;    // same unit as the pitch
};

// The stencil at pixel (x, y) of a width × height raster with pitch `pitch`
// (> 0; 1 gives derivatives per pixel).  0 ≤ x < width, 0 ≤ y < height.
FivePointStencil StencilAt(int width, int height, int x, int y, double pitch);

// ∇f = (∂f/∂x, ∂f/∂y) in f's unit per pitch unit (heights in nm at a pitch
// in nm: dimensionless slopes).
struct Gradient {
  double dx = 0, dy = 0;
};

// The central (or one-sided) differences of `f` (float or double, [y][x]) at
// the stencil `s`, in double.  A non-finite point gives a non-finite result.
template <typename T>
Gradient StencilGradient(const T* f, const FivePointStencil& s) {
  return {(static_cast<double>(f[s.right]) - static_cast<double>(f[s.left])) / s.x_span,
          (static_cast<double>(f[s.down]) - static_cast<double>(f[s.up])) / s.y_span};
}

// Whether every point of the stencil (the pixel and its existing neighbours)
// holds a finite value.
template <typename T>
bool StencilPointsFinite(const T* f, const FivePointStencil& s) {
  return std::isfinite(f[s.centre]) && std::isfinite(f[s.left]) && std::isfinite(f[s.right]) &&
         std::isfinite(f[s.up]) && std::isfinite(f[s.down]);
}

// Tilt of the surface z = h(x, y) from the macro normal +z, atan |∇h| in
// radians ([0, π/2)); the surface normal is n ∝ (−∂h/∂x, −∂h/∂y, 1).
inline double SurfaceTiltRad(const Gradient& g) { return std::atan(std::hypot(g.dx, g.dy)); }

// Tilt atan |∇h| in degrees of a height field (nm, [y][x], width × height
// values) at pitch p nm, at every pixel; no special handling of non-finite
// heights (invert's ComputeNormals masks them).  OpenMP over rows.
std::vector<float> StencilTiltDeg(int width, int height, const std::vector<double>& height_nm,
                                  double pixel_size_nm);

// The least-squares plane f ≈ a + b·x + c·y through the finite values of a
// width × height raster ([y][x]; x, y the pixel's column and row), from the
// normal equations in coordinates centred on the raster (so that they stay
// well conditioned on large frames).  b and c are in f's unit per pixel;
// the plane's tilt at pitch p is atan(hypot(b, c) / p).  `valid` is false
// where fewer than three non-collinear points are finite.
struct RasterPlane {
  double a = 0, b = 0, c = 0;  // f(x, y) = a + b x + c y
  std::size_t points = 0;
  bool valid = false;
  double At(double x, double y) const { return a + b * x + c * y; }
};
RasterPlane FitRasterPlane(int width, int height, const float* f);
RasterPlane FitRasterPlane(int width, int height, const double* f);

}  // namespace filmcolor
