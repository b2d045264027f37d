// Height-map analysis (docs/model.md §5; the paper's steps 1–2, docs/model.md §0):
// per-pixel normals and tilt from the height map, the tilt histogram with a
// two-Gaussian fit, and the largest flat square.
#include "invert/height_analysis.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "common/core/nan_order.h"
#include "common/core/raster.h"
#include "common/core/errors.h"
#include "common/core/stencil.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN();

// Throws InputError unless `value` is finite and > 0 (`what` names it).
void RequirePositive(double value, const char* what, const char* function) {
  if (!(value > 0) || !std::isfinite(value)) {
    std::ostringstream os;
    os << function << ": " << what << " must be finite and > 0, got " << value;
    throw InputError(os.str());
  }
}

// The exclusion mask is either empty (nothing excluded) or one byte per pixel
// in the map's [y][x] order; anything else is refused (it usually comes from
// a user's shadow-mask file of another size).
void RequireMaskSize(const std::vector<std::uint8_t>& exclude, int width, int height, const char* function) {
  if (exclude.empty() || exclude.size() == PixelCount(width, height)) return;
  std::ostringstream os;
  os << function << ": exclusion mask has " << exclude.size() << " pixels, expected " << PixelCount(width, height)
     << " (" << width << " x " << height << ") or none";
  throw InputError(os.str());
}

void CheckNormalMapShape(const NormalMap& normals) {
  FILMCOLOR_CHECK_LE(0, normals.width);
  FILMCOLOR_CHECK_LE(0, normals.height);
  FILMCOLOR_CHECK_EQ(normals.tilt_deg.size(), PixelCount(normals.width, normals.height));
}

}  // namespace

// ---------------------------------------------------------------------------
// Normals (docs/model.md §5; paper step 1, "5-pixel stencil").
//
// Heights h in nm, pixel pitch p in nm, so ∂h/∂x is dimensionless.  The
// gradient is the 5-point stencil of common/core/stencil.h: interior
// ∂h/∂x ≈ (h[x+1] − h[x−1]) / 2p, exact for polynomials up to degree 2;
// border the one-sided difference, exact for planes.
// n = (−∂h/∂x, −∂h/∂y, 1) / √(1 + |∇h|²) and
// tilt = atan |∇h|, the angle between n and the macro normal +z.
// Worked value: h = 50·x nm with p = 200 nm gives ∂h/∂x = 0.25,
// n = (−0.24254, 0, 0.97014), tilt = 14.0362°.
//
// A pixel is NaN when any of its stencil points (itself and its existing
// 4-neighbours) has a non-finite height; a map less than 2 pixels wide (or
// high) has no difference in that direction and is NaN throughout.
NormalMap ComputeNormals(const HeightMap& heights, double pixel_size_nm) {
  RequirePositive(pixel_size_nm, "pixel_size_nm", "ComputeNormals");
  const int w = heights.width, h = heights.height;
  FILMCOLOR_CHECK_LE(0, w);
  FILMCOLOR_CHECK_LE(0, h);
  FILMCOLOR_CHECK_EQ(heights.height_nm.size(), PixelCount(w, h));

  NormalMap out;
  out.width = w;
  out.height = h;
  const std::size_t n = PixelCount(w, h);
  out.nx.assign(n, kNaNf);
  out.ny.assign(n, kNaNf);
  out.nz.assign(n, kNaNf);
  out.tilt_deg.assign(n, kNaNf);
  if (w < 2 || h < 2) return out;

  const float* hm = heights.height_nm.data();
#pragma omp parallel for schedule(static)
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const FivePointStencil s = StencilAt(w, h, x, y, pixel_size_nm);
      // Mask the pixel when any stencil point is missing.
      if (!StencilPointsFinite(hm, s)) continue;
      // Central (or one-sided) differences for the gradient ∇h.
      const Gradient g = StencilGradient(hm, s);
      // Normal n ∝ (−∂h/∂x, −∂h/∂y, 1) and tilt = atan |∇h|.
      const double grad = std::hypot(g.dx, g.dy);
      const double inv_len = 1.0 / std::sqrt(1.0 + grad * grad);
      out.nx[s.centre] = static_cast<float>(-g.dx * inv_len);
      out.ny[s.centre] = static_cast<float>(-g.dy * inv_len);
      out.nz[s.centre] = static_cast<float>(inv_len);
      out.tilt_deg[s.centre] = static_cast<float>(RadToDeg(SurfaceTiltRad(g)));
    }
  return out;
}

// ---------------------------------------------------------------------------
// Tilt histogram (docs/model.md §5).  Bin k is [k·w, (k+1)·w) in degrees,
// k = 0 … floor(max tilt / w), so the largest finite tilt lies in the last
// bin.  Placement is made consistent with the stored left edges k·w (the
// quotient t / w can round across an edge).  No finite sample → no bins.
// Bin widths needing more than 10^7 bins (w < 9e-6° for tilts up to 90°) are
// refused rather than allocated.
TiltHistogram MakeTiltHistogram(const NormalMap& normals, double bin_width_deg,
                                const std::vector<std::uint8_t>& exclude) {
  RequirePositive(bin_width_deg, "bin_width_deg", "MakeTiltHistogram");
  CheckNormalMapShape(normals);
  RequireMaskSize(exclude, normals.width, normals.height, "MakeTiltHistogram");

  TiltHistogram hist;
  hist.bin_width_deg = bin_width_deg;
  const auto used = [&](std::size_t i) {
    return std::isfinite(normals.tilt_deg[i]) && (exclude.empty() || exclude[i] == 0);
  };

  // Find the largest finite tilt to size the bins.
  double max_tilt = -1;
  for (std::size_t i = 0; i < normals.tilt_deg.size(); ++i)
    if (used(i)) max_tilt = std::max(max_tilt, static_cast<double>(normals.tilt_deg[i]));
  if (max_tilt < 0) return hist;  // no sample (tilts are ≥ 0)

  constexpr double kMaxBins = 1e7;
  const double last_bin = std::floor(max_tilt / bin_width_deg);
  if (last_bin + 1 > kMaxBins) {
    std::ostringstream os;
    os << "MakeTiltHistogram: bin_width_deg " << bin_width_deg << " would need " << last_bin + 1
       << " bins up to the largest tilt " << max_tilt << " deg, expected at most " << kMaxBins;
    throw InputError(os.str());
  }
  const std::size_t bins = static_cast<std::size_t>(last_bin) + 1;
  hist.bin_start_deg.resize(bins);
  for (std::size_t k = 0; k < bins; ++k) hist.bin_start_deg[k] = static_cast<double>(k) * bin_width_deg;
  hist.count.assign(bins, 0.0);

  // Count each sample into the bin whose stored edges enclose it.
  for (std::size_t i = 0; i < normals.tilt_deg.size(); ++i) {
    if (!used(i)) continue;
    const double t = normals.tilt_deg[i];
    std::size_t k = std::min(static_cast<std::size_t>(std::floor(t / bin_width_deg)), bins - 1);
    if (k + 1 < bins && t >= hist.bin_start_deg[k + 1]) ++k;
    if (k > 0 && t < hist.bin_start_deg[k]) --k;
    hist.count[k] += 1.0;
    ++hist.samples;
  }
  return hist;
}

// ---------------------------------------------------------------------------
// Two-Gaussian mixture by expectation–maximisation (Dempster, Laird & Rubin,
// "Maximum likelihood from incomplete data via the EM algorithm", J. R. Stat.
// Soc. B 39, 1–38 (1977); the Gaussian-mixture updates as in their §4.3).
//
// Model: p(t) = Σ_k w_k N(t | μ_k, σ_k²), k = 0, 1, samples in degrees.
// E-step: responsibilities r_ik = w_k N(t_i | μ_k, σ_k²) / p(t_i), evaluated in
// the log domain (log-sum-exp) so far tails do not underflow.
// M-step: N_k = Σ_i r_ik, w_k = N_k / n, μ_k = Σ_i r_ik t_i / N_k,
// σ_k² = Σ_i r_ik (t_i − μ_k)² / N_k.
// Start: μ at the 25th and 75th percentiles (linear interpolation between
// order statistics) — or mean ∓ ½ SD when those coincide — both σ = the
// sample standard deviation, w = ½, ½.
// Stop: the log-likelihood gains at most 1e-9 · |log L| (converged), or 500
// iterations (not converged).
//
// Guards (approximations beyond the plain algorithm):
// - σ_k is floored at 1e-6 of the data range (max − min); for constant data
//   (range 0) at 1e-6 in the samples' unit.  Without it a component that sits
//   on one repeated value collapses to σ → 0 and log L → ∞.  Clamping σ² in
//   the M-step is the constrained maximum (the M-step objective is unimodal in
//   σ²), so EM still never decreases log L.
// - A component whose total responsibility N_k falls below 1e-12 · n keeps
//   its previous μ and σ (they are undefined at N_k = 0) with w_k = N_k / n.
// - Non-finite samples are ignored; fewer than 4 finite samples → all
//   parameters 0, converged = false.
// Component 0 is the one with the lower mean.
namespace {

constexpr double kSigmaFloorFraction = 1e-6;
constexpr double kDeadComponent = 1e-12;

// The two components' parameters (unordered while EM runs).
struct GaussianPair {
  double mu[2] = {0, 0}, sigma[2] = {0, 0}, weight[2] = {0, 0};
};

// The start of EM: μ at the 25th and 75th percentiles (or mean ∓ ½ SD when
// they coincide), both σ the sample SD, w = ½, ½.  `sigma_floor` is set to
// the σ floor of the guards.
GaussianPair StartAtQuartiles(const std::vector<double>& t, double& sigma_floor) {
  const std::size_t n = t.size();
  const double n_d = static_cast<double>(n);
  std::vector<double> sorted = t;
  std::sort(sorted.begin(), sorted.end(), NanLast{});
  const auto quantile = [&](double q) {
    const double pos = q * (n_d - 1.0);
    const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
    const std::size_t hi = std::min(lo + 1, n - 1);
    const double frac = pos - static_cast<double>(lo);
    return sorted[lo] + frac * (sorted[hi] - sorted[lo]);
  };
  const double range = sorted.back() - sorted.front();
  sigma_floor = kSigmaFloorFraction * (range > 0 ? range : 1.0);
  double sum = 0;
  for (double v : t) sum += v;
  const double mean_all = sum / n_d;
  double ss = 0;
  for (double v : t) ss += (v - mean_all) * (v - mean_all);
  const double sigma_all = std::max(std::sqrt(ss / n_d), sigma_floor);

  GaussianPair start;
  start.mu[0] = quantile(0.25);
  start.mu[1] = quantile(0.75);
  // Equal quartiles (e.g. most tilts exactly 0° on a quantised height map)
  // start EM at its symmetric fixed point, where both components stay equal:
  // separate the starts by the sample spread instead.
  if (start.mu[1] - start.mu[0] < 1e-3 * sigma_all) {
    start.mu[0] = mean_all - 0.5 * sigma_all;
    start.mu[1] = mean_all + 0.5 * sigma_all;
  }
  start.sigma[0] = start.sigma[1] = sigma_all;
  start.weight[0] = start.weight[1] = 0.5;
  return start;
}

// E-step: the responsibilities r1 of component 1 (r0 = 1 − r1), in the log
// domain (log-sum-exp); returns log L.
double ExpectationStep(const std::vector<double>& t, const GaussianPair& g, std::vector<double>& r1) {
  constexpr double kHalfLog2Pi = 0.91893853320467274178;  // ½ ln 2π
  const double log_w0 = std::log(g.weight[0]) - std::log(g.sigma[0]) - kHalfLog2Pi;
  const double log_w1 = std::log(g.weight[1]) - std::log(g.sigma[1]) - kHalfLog2Pi;
  double log_l = 0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double z0 = (t[i] - g.mu[0]) / g.sigma[0], z1 = (t[i] - g.mu[1]) / g.sigma[1];
    const double a0 = log_w0 - 0.5 * z0 * z0, a1 = log_w1 - 0.5 * z1 * z1;
    const double m = std::max(a0, a1);  // finite: at least one weight is > 0
    const double e0 = std::exp(a0 - m), e1 = std::exp(a1 - m);
    r1[i] = e1 / (e0 + e1);
    log_l += m + std::log(e0 + e1);
  }
  return log_l;
}

// M-step: weights, means and variances from the responsibilities; a
// vanished component (N_k < 1e-12 n) keeps its μ and σ; σ ≥ sigma_floor.
void MaximisationStep(const std::vector<double>& t, const std::vector<double>& r1, double sigma_floor,
                      GaussianPair& g) {
  const std::size_t n = t.size();
  const double n_d = static_cast<double>(n);
  double n_k[2] = {0, 0}, s_k[2] = {0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    n_k[0] += 1.0 - r1[i];
    n_k[1] += r1[i];
    s_k[0] += (1.0 - r1[i]) * t[i];
    s_k[1] += r1[i] * t[i];
  }
  for (int k = 0; k < 2; ++k) {
    g.weight[k] = n_k[k] / n_d;
    if (n_k[k] < kDeadComponent * n_d) continue;  // keep μ, σ of a vanished component
    g.mu[k] = s_k[k] / n_k[k];
  }
  double v_k[2] = {0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    const double d0 = t[i] - g.mu[0], d1 = t[i] - g.mu[1];
    v_k[0] += (1.0 - r1[i]) * d0 * d0;
    v_k[1] += r1[i] * d1 * d1;
  }
  for (int k = 0; k < 2; ++k) {
    if (n_k[k] < kDeadComponent * n_d) continue;
    g.sigma[k] = std::max(std::sqrt(v_k[k] / n_k[k]), sigma_floor);
  }
}

}  // namespace

TwoGaussianFit FitTwoGaussians(const std::vector<double>& samples) {
  constexpr int kMaxIterations = 500;
  constexpr double kRelativeGain = 1e-9;

  TwoGaussianFit fit;
  std::vector<double> t;
  t.reserve(samples.size());
  for (double s : samples)
    if (std::isfinite(s)) t.push_back(s);
  if (t.size() < 4) return fit;

  double sigma_floor = 0;
  GaussianPair g = StartAtQuartiles(t, sigma_floor);
  std::vector<double> r1(t.size());
  double log_l = ExpectationStep(t, g, r1);
  int iterations = 0;
  bool converged = false;
  while (iterations < kMaxIterations) {
    MaximisationStep(t, r1, sigma_floor, g);
    ++iterations;
    // E-step at the new parameters; stop on a small relative gain.
    const double log_l_new = ExpectationStep(t, g, r1);
    const double gain = log_l_new - log_l;
    log_l = log_l_new;
    if (gain <= kRelativeGain * std::abs(log_l)) {
      converged = true;
      break;
    }
  }

  // Order the components by mean.
  const int lo = g.mu[0] <= g.mu[1] ? 0 : 1, hi = 1 - lo;
  fit.mean_deg[0] = g.mu[lo];
  fit.mean_deg[1] = g.mu[hi];
  fit.sigma_deg[0] = g.sigma[lo];
  fit.sigma_deg[1] = g.sigma[hi];
  fit.weight[0] = g.weight[lo];
  fit.weight[1] = g.weight[hi];
  fit.log_likelihood = log_l;
  fit.iterations = iterations;
  fit.converged = converged;
  return fit;
}

// ---------------------------------------------------------------------------
// Largest flat square (docs/model.md §5; paper step 2: every normal ≤ 3°, no
// shadowed pixels).
//
// Maximal-square dynamic programme (a standard technique, O(w·h) time, O(w)
// memory): with flat(x, y) = finite tilt ≤ max_tilt_deg and exclude == 0,
// S(x, y) is the side of the largest all-flat square whose bottom-right corner
// is (x, y):
//   S(x, y) = 0                                                if not flat,
//   S(x, y) = 1 + min(S(x−1, y), S(x, y−1), S(x−1, y−1))       otherwise,
// with S = 0 outside the image.  (A square of side s ends at (x, y) iff the
// three squares of side s − 1 ending at its left, upper and upper-left
// neighbours do, and together with (x, y) they cover it.)  Every maximum
// square has S = its side exactly at its bottom-right corner, so comparing
// the top-left corners (x − S + 1, y − S + 1) of all cells with the maximum S
// picks the topmost, then leftmost one.
// Worked value: a 9×9 plateau in a steep ramp gives a 7×7 flat square (its rim
// sees the ramp in the stencil); with p = 200 nm, side_um = 7·200/1000 = 1.4.
// height_range_nm is max − min over the finite heights inside the square.
FlatRegion FindLargestFlatSquare(const NormalMap& normals, const HeightMap& heights,
                                 const std::vector<std::uint8_t>& exclude, double max_tilt_deg,
                                 double pixel_size_nm) {
  RequirePositive(pixel_size_nm, "pixel_size_nm", "FindLargestFlatSquare");
  if (!(max_tilt_deg >= 0)) {
    std::ostringstream os;
    os << "FindLargestFlatSquare: max_tilt_deg must be >= 0, got " << max_tilt_deg;
    throw InputError(os.str());
  }
  CheckNormalMapShape(normals);
  FILMCOLOR_CHECK_EQ(heights.width, normals.width);
  FILMCOLOR_CHECK_EQ(heights.height, normals.height);
  FILMCOLOR_CHECK_EQ(heights.height_nm.size(), normals.tilt_deg.size());
  const int w = normals.width, h = normals.height;
  RequireMaskSize(exclude, w, h, "FindLargestFlatSquare");

  FlatRegion region;
  // Maximal-square DP over two rows: prev = S(·, y − 1), cur = S(·, y).
  std::vector<int> prev(static_cast<std::size_t>(w), 0), cur(static_cast<std::size_t>(w), 0);
  int best = 0, best_x = 0, best_y = 0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::size_t xs = static_cast<std::size_t>(x);
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + xs;
      const float tilt = normals.tilt_deg[i];
      const bool flat = std::isfinite(tilt) && static_cast<double>(tilt) <= max_tilt_deg &&
                        (exclude.empty() || exclude[i] == 0);
      if (!flat) {
        cur[xs] = 0;
        continue;
      }
      const int left = x > 0 ? cur[xs - 1] : 0;
      const int up = prev[xs];
      const int up_left = x > 0 ? prev[xs - 1] : 0;
      const int s = 1 + std::min({left, up, up_left});
      cur[xs] = s;
      const int tx = x - s + 1, ty = y - s + 1;
      if (s > best || (s == best && (ty < best_y || (ty == best_y && tx < best_x)))) {
        best = s;
        best_x = tx;
        best_y = ty;
      }
    }
    std::swap(prev, cur);
  }
  if (best == 0) return region;

  region.found = true;
  region.x = best_x;
  region.y = best_y;
  region.side_px = best;
  const double nm_per_um = 1000.0;
  region.side_um = static_cast<double>(best) * pixel_size_nm / nm_per_um;
  // Height range over the finite heights in the square.
  double h_min = std::numeric_limits<double>::infinity(), h_max = -h_min;
  for (int y = best_y; y < best_y + best; ++y)
    for (int x = best_x; x < best_x + best; ++x) {
      const float v = heights.height_nm[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                                        static_cast<std::size_t>(x)];
      if (!std::isfinite(v)) continue;
      h_min = std::min(h_min, static_cast<double>(v));
      h_max = std::max(h_max, static_cast<double>(v));
    }
  region.height_range_nm = h_max >= h_min ? h_max - h_min : 0.0;
  return region;
}

}  // namespace filmcolor
