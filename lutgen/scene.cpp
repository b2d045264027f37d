// Synthetic microscope scenes: the generative surface model, the grains, the
// forward model per grain or pixel and the camera (see scene.h for the model
// and its defaults).
#include "lutgen/scene.h"
#include "lutgen/scene_flat.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <utility>

#include "common/core/raster.h"
#include "common/core/errors.h"
#include "common/core/stencil.h"
#include "common/core/text.h"
#include "common/core/timing.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

using Clock = std::chrono::steady_clock;

// Keys of the counter-based streams (per-pixel randomness), one per use.
constexpr std::uint64_t kJitterStream = 0x6a69747465720001ull;  // grain model: per-pixel θm jitter
constexpr std::uint64_t kNoiseStream = 0x6e6f697365000002ull;   // camera noise
constexpr std::uint64_t kDustStream = 0x6475737400000003ull;    // step 6: dust discs
constexpr std::uint64_t kBoundaryStream = 0x626f756e64000004ull;  // step 6: grains with a boundary line
std::uint64_t StreamKey(std::uint64_t seed, std::uint64_t stream) { return SplitMix64(seed ^ SplitMix64(stream)); }

// QuantityError "QUANTITY: expected WHAT, got VALUE" unless ok.
void Require(bool ok, const char* quantity, const char* expected, double got) {
  if (!ok) throw QuantityError(quantity, std::string("expected ") + expected + ", got " + FormatNumber(got, 6));
}
bool Finite(double v) { return std::isfinite(v); }

// Upper bound on |θ| that keeps every wavelength escaping (and its tie-break
// at the cutoff itself, where IsBeyondCutoff already answers true).
constexpr double kMaxTiltRad = DegToRad(89.0);

// Step 6: D0's offset from o.d0_nm at pixel (x, y) (the plane).
double D0OffsetNm(const SceneOptions& o, int x, int y) {
  if (o.d0_gradient_nm == 0) return 0;
  const double xh = (x + 0.5) / o.width - 0.5, yh = (y + 0.5) / o.height - 0.5;
  const double phi = DegToRad(o.d0_gradient_direction_deg);
  return o.d0_gradient_nm * (xh * std::cos(phi) + yh * std::sin(phi));
}

// A pixel's film thickness D with step 6's departures: its grain's D
// (vgroove: D0 + L tan θg; grain model: D_g) plus the D0 plane's offset,
// or with a θm ramp (vgroove) D0 + offset + L tan θm at the pixel's own θm;
// ≥ 0.  Without departures exactly the grain's D.
double PixelThicknessNm(const SceneOptions& o, double grain_d_nm, double theta_rad, double L, int x, int y) {
  if (o.model == SceneModel::kVGroove && o.tilt_ramp_deg != 0)
    return std::max(0.0, LocalThicknessNm(o.d0_nm + D0OffsetNm(o, x, y), theta_rad, L));
  return std::max(0.0, grain_d_nm + D0OffsetNm(o, x, y));
}

// Serial sum of per-row partial sums: the same bits for any thread count.
template <typename RowSum>
double SumRows(int height, RowSum&& row_sum) {
  std::vector<double> partial(static_cast<std::size_t>(height), 0.0);
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y) partial[static_cast<std::size_t>(y)] = row_sum(y);
  double total = 0;
  for (double v : partial) total += v;
  return total;
}

// 1-D squared distance transform of f (Felzenszwalb & Huttenlocher 2012,
// "Distance Transforms of Sampled Functions", Algorithm 1): d[q] =
// min_p ((q − p)² + f[p]).  v, z are scratch of n and n + 1 entries.
void DistanceTransform1D(const double* f, std::size_t n, double* d, std::vector<std::size_t>& v,
                         std::vector<double>& z) {
  const double inf = std::numeric_limits<double>::infinity();
  // Intersection abscissa of the parabolas rooted at q and p.
  const auto intersect = [&](std::size_t q, std::size_t p) {
    const double dq = static_cast<double>(q), dp = static_cast<double>(p);
    return ((f[q] + dq * dq) - (f[p] + dp * dp)) / (2.0 * dq - 2.0 * dp);
  };
  // Lower envelope of the parabolas (z[0] = −inf stops the pops at k = 0).
  std::size_t k = 0;
  v[0] = 0;
  z[0] = -inf;
  z[1] = inf;
  for (std::size_t q = 1; q < n; ++q) {
    double s = intersect(q, v[k]);
    while (s <= z[k]) s = intersect(q, v[--k]);
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = inf;
  }
  // Fill in the values of the envelope.
  k = 0;
  for (std::size_t q = 0; q < n; ++q) {
    const double dq = static_cast<double>(q);
    while (z[k + 1] < dq) ++k;
    const double dv = static_cast<double>(v[k]);
    d[q] = (dq - dv) * (dq - dv) + f[v[k]];
  }
}

// 8-connected components of `inside`: label per pixel (−1 outside), labels
// numbered in raster order of their first pixel.  Returns the count.
std::size_t LabelRegions(int width, int height, const std::vector<std::uint8_t>& inside,
                         std::vector<std::int32_t>& label) {
  const std::size_t n = PixelCount(width, height);
  label.assign(n, -1);
  std::vector<std::size_t> stack;
  std::int32_t next = 0;
  for (std::size_t start = 0; start < n; ++start) {
    if (!inside[start] || label[start] >= 0) continue;
    label[start] = next;
    stack.push_back(start);
    while (!stack.empty()) {
      const std::size_t i = stack.back();
      stack.pop_back();
      const int x = static_cast<int>(i % static_cast<std::size_t>(width));
      const int y = static_cast<int>(i / static_cast<std::size_t>(width));
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= width || yy >= height) continue;
          const std::size_t j = static_cast<std::size_t>(yy) * static_cast<std::size_t>(width) +
                                static_cast<std::size_t>(xx);
          if (inside[j] && label[j] < 0) {
            label[j] = next;
            stack.push_back(j);
          }
        }
    }
    ++next;
  }
  return static_cast<std::size_t>(next);
}

// Step 1 of scene.h, terraces versus sloped regions: the smooth field P
// thresholded at its (1 − slope_fraction) quantile; 1 = sloped.
std::vector<std::uint8_t> SlopedPixels(const SceneOptions& o, SerialRandom& rng) {
  const std::size_t n = PixelCount(o.width, o.height);
  std::vector<std::uint8_t> sloped(n, 0);
  const std::vector<float> P = SmoothRandomField(o.width, o.height, o.correlation_length_px, rng);
  if (o.slope_fraction > 0) {
    std::vector<float> sorted(P);
    const std::size_t k = std::min(n - 1, static_cast<std::size_t>(std::floor((1.0 - o.slope_fraction) *
                                                                                static_cast<double>(n))));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end());
    const float threshold = sorted[k];
    std::size_t terrace = 0;
    for (std::size_t i = 0; i < n; ++i) {
      sloped[i] = P[i] >= threshold ? 1 : 0;
      terrace += sloped[i] ? 0 : 1;
    }
    if (terrace == 0) std::fill(sloped.begin(), sloped.end(), 0);  // a 1-pixel image: no terrace to slope from
  }
  return sloped;
}

// A steep pit: an inverted cone centred at (x, y) px.
struct Pit {
  double x, y, radius, tan_wall;
};

// Step 1, steep pits: centre uniform, radius uniform in [½, 1½] R, so the
// mean area is π R² (1 + 1/12); as many as cover pit_fraction.
std::vector<Pit> DrawPits(const SceneOptions& o, SerialRandom& rng) {
  const double R = o.pit_radius_px;
  const double mean_area = kPi * R * R * (1.0 + 1.0 / 12.0);
  const std::size_t count = static_cast<std::size_t>(
      std::llround(o.pit_fraction * static_cast<double>(PixelCount(o.width, o.height)) / mean_area));
  std::vector<Pit> pits;
  pits.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    Pit pit{};
    pit.x = o.width * rng.Uniform();
    pit.y = o.height * rng.Uniform();
    pit.radius = R * (0.5 + rng.Uniform());
    pit.tan_wall = std::tan(std::clamp(DegToRad(o.pit_tilt_deg + o.pit_tilt_sd_deg * rng.Normal()), 0.0,
                                       DegToRad(80.0)));
    pits.push_back(pit);
  }
  return pits;
}

// Step 1, the undulation's scale (nm per unit of B): B has unit variance in
// pixel units, so scale it until its RMS stencil tilt is the terrace tilt
// (RMS |∇B| from the 5-point stencil, in height per pixel).
double UndulationScaleNm(const SceneOptions& o, const std::vector<float>& B) {
  const int W = o.width, H = o.height;
  const double grad_sq_sum = SumRows(H, [&](int y) {
    double s = 0;
    for (int x = 0; x < W; ++x) {
      const Gradient g = StencilGradient(B.data(), StencilAt(W, H, x, y, 1.0));
      s += g.dx * g.dx + g.dy * g.dy;
    }
    return s;
  });
  const double rms_grad = std::sqrt(grad_sq_sum / static_cast<double>(PixelCount(W, H)));
  return rms_grad > 0 ? std::tan(DegToRad(o.terrace_tilt_deg)) * o.pixel_size_nm / rms_grad : 0.0;
}

// Step 1, the pits cut into h (nm): the deepest cone at each pixel centre
// (serial, a small area); where no pit reaches, h gains +0.
void CutPits(const SceneOptions& o, const std::vector<Pit>& pits, std::vector<double>& h) {
  if (pits.empty()) return;
  const int W = o.width, H = o.height;
  const double p = o.pixel_size_nm;
  std::vector<double> pit_depth(h.size(), 0.0);
  for (const Pit& pit : pits) {
    const int x0 = std::max(0, static_cast<int>(std::floor(pit.x - pit.radius)));
    const int x1 = std::min(W - 1, static_cast<int>(std::ceil(pit.x + pit.radius)));
    const int y0 = std::max(0, static_cast<int>(std::floor(pit.y - pit.radius)));
    const int y1 = std::min(H - 1, static_cast<int>(std::ceil(pit.y + pit.radius)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double r = std::hypot(x + 0.5 - pit.x, y + 0.5 - pit.y);
        if (r >= pit.radius) continue;
        double& depth = pit_depth[static_cast<std::size_t>(y) * static_cast<std::size_t>(W) +
                                  static_cast<std::size_t>(x)];
        depth = std::min(depth, -pit.tan_wall * (pit.radius - r) * p);
      }
  }
  for (std::size_t i = 0; i < h.size(); ++i) h[i] += pit_depth[i];
}

// Step 1's levelling: the least-squares plane of h taken out, so that the
// specimen is mounted level (its height map's best-fit plane is zero) unless
// --specimen-tilt turns it.  A random relief over one frame has a plane of
// its own (hills and hollows that span the frame: 0.06–0.10° SD per axis on
// the default 256² scene), which invert's specimen-tilt check would read as
// a turn the colours do not have.
void LevelHeights(int width, int height, std::vector<double>& h_nm) {
  const RasterPlane plane = FitRasterPlane(width, height, h_nm.data());
  if (!plane.valid) return;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      h_nm[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)] -=
          plane.At(x, y);
}

// Step 1 of scene.h: the macro height field in nm ([y][x]),
// h = B + s_c · tan θs · d · p + min(0, pits).  The random draws come in a
// fixed order: P, the region signs, the pits, A, B.
std::vector<double> MacroHeightNm(const SceneOptions& o, SerialRandom& rng, SceneStats& stats) {
  const int W = o.width, H = o.height;
  const std::size_t n = PixelCount(W, H);
  const double p = o.pixel_size_nm;

  const std::vector<std::uint8_t> sloped = SlopedPixels(o, rng);
  const std::vector<float> distance = DistanceToOutside(W, H, sloped);
  // Each sloped region: a hill or a hollow.
  std::vector<std::int32_t> region;
  const std::size_t regions = LabelRegions(W, H, sloped, region);
  std::vector<std::int8_t> sign(regions, 1);
  for (std::size_t r = 0; r < regions; ++r) sign[r] = static_cast<std::int8_t>(rng.Uniform() < 0.5 ? -1 : 1);
  stats.sloped_regions = regions;
  const std::vector<Pit> pits = DrawPits(o, rng);
  stats.pits = pits.size();

  const std::vector<float> A = SmoothRandomField(W, H, o.correlation_length_px, rng);
  const std::vector<float> B = SmoothRandomField(W, H, 2.0 * o.correlation_length_px, rng);
  const double b_scale_nm = UndulationScaleNm(o, B);

  std::vector<double> h(n);
  const double max_flank = DegToRad(80.0);
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * static_cast<std::size_t>(W);
    for (int x = 0; x < W; ++x) {
      const std::size_t i = row + static_cast<std::size_t>(x);
      double v = b_scale_nm * B[i];
      if (sloped[i]) {
        const std::size_t r = static_cast<std::size_t>(region[i]);
        const double flank = std::clamp(DegToRad(o.slope_tilt_deg + o.slope_tilt_sd_deg * A[i]), 0.0, max_flank);
        v += sign[r] * std::tan(flank) * static_cast<double>(distance[i]) * p;
      }
      h[i] = v;
    }
  }
  CutPits(o, pits, h);
  return h;
}

// A facet tilt (radians) from o.tilt_distribution (scene.h step 2), redrawn
// while outside [lo, hi], clamped after 64 attempts.  uniform_m_rad: the
// uniform's half-width m.
double DrawGrainTilt(const SceneOptions& o, SerialRandom& rng, double lo, double hi, double uniform_m_rad) {
  double theta = 0;
  for (int attempt = 0; attempt < 64; ++attempt) {
    if (o.tilt_distribution == TiltDistribution::kUniform) {
      // θg = −m + 2m · u, u ~ U(0, 1): uniform on (−m, m).
      theta = -uniform_m_rad + 2.0 * uniform_m_rad * rng.Uniform();
    } else {
      // Mixture w · N(0, sd_c) + (1 − w) · [f · N(+μ_s, sd_s) + (1 − f) · N(−μ_s, sd_s)]:
      // u picks the component (+ iff w ≤ u < w + (1 − w) · f), z its deviate.
      // (1 − w) · f at f = ½ has the bits of the former ½ · (1 − w), so the
      // default draws are unchanged.
      const double u = rng.Uniform(), z = rng.Normal();
      const double positive_weight = (1.0 - o.tilt_centre_weight) * o.tilt_positive_fraction;
      double deg = 0;
      if (u < o.tilt_centre_weight)
        deg = o.tilt_centre_sd_deg * z;
      else if (u < o.tilt_centre_weight + positive_weight)
        deg = o.tilt_side_mean_deg + o.tilt_side_sd_deg * z;
      else
        deg = -o.tilt_side_mean_deg + o.tilt_side_sd_deg * z;
      theta = DegToRad(deg);
    }
    if (theta >= lo && theta <= hi) return theta;
  }
  return std::clamp(theta, lo, hi);
}

// Allowed facet tilts of scene.h step 2, in radians: inside the escape
// cutoff by the margin (unless the model keeps trapped facets), and
// D = D0 + L tan θm ≥ 0 for vgroove.
struct TiltBounds {
  double hi = 0;          // the |θg| bound
  double lo_any = 0;      // −hi
  double lo_vgroove = 0;  // max(−hi, θm at D = 0)
  double uniform_m = 0;   // kUniform: the half-width m; kMixture: 0
};

TiltBounds GrainTiltBounds(const FacetFilmModel& model, const SceneOptions& o) {
  const double L = model.config().facet_length_nm;
  const bool allow_trapped = model.config().allow_trapped;
  TiltBounds b;
  b.hi = allow_trapped ? kMaxTiltRad : model.cutoff_rad() - DegToRad(o.cutoff_margin_deg);
  if (!allow_trapped) b.hi = std::min(b.hi, std::nextafter(model.cutoff_rad(), 0.0));
  if (b.hi < 0)
    throw QuantityError(scene_quantity::kCutoffMargin,
                        FormatNumber(o.cutoff_margin_deg, 6) + " deg leaves no tilt inside the escape cutoff " +
                            FormatNumber(RadToDeg(model.cutoff_rad()), 6) + " deg");
  b.lo_any = -b.hi;
  b.lo_vgroove = b.lo_any;
  if (L > 0) b.lo_vgroove = std::max(b.lo_any, FacetTiltRad(0.0, o.d0_nm, L));  // eq. 1 at D = 0
  // The uniform's half-width m: the bound itself, or the option if smaller.
  if (o.tilt_distribution == TiltDistribution::kUniform)
    b.uniform_m = o.tilt_uniform_max_deg > 0 ? std::min(b.hi, DegToRad(o.tilt_uniform_max_deg)) : b.hi;
  return b;
}

// Step 1: the macro height field, its stencil tilt and the quantised height map.
void RenderSurface(const SceneOptions& o, SerialRandom& rng, Scene& scene) {
  const std::size_t n = PixelCount(o.width, o.height);
  std::vector<double> h_nm = MacroHeightNm(o, rng, scene.stats);
  LevelHeights(o.width, o.height, h_nm);
  TiltSpecimenHeights(o.mixing, o.width, o.height, o.pixel_size_nm, h_nm);  // step 7: a turned specimen
  scene.macro_tilt_deg = StencilTiltDeg(o.width, o.height, h_nm, o.pixel_size_nm);
  scene.macro_height_um.resize(n);
  scene.height_um.resize(n);
  const double step_nm = o.height_step_um * 1000.0;
#pragma omp parallel for schedule(static)
  for (long long il = 0; il < static_cast<long long>(n); ++il) {
    const std::size_t i = static_cast<std::size_t>(il);
    scene.macro_height_um[i] = static_cast<float>(h_nm[i] / 1000.0);
    scene.height_um[i] = step_nm > 0 ? static_cast<float>(std::round(h_nm[i] / step_nm) * o.height_step_um)
                                     : scene.macro_height_um[i];
  }
  for (float t : scene.macro_tilt_deg)
    scene.stats.macro_tilt_max_deg = std::max(scene.stats.macro_tilt_max_deg, double(t));
}

// Step 2, the grain seeds bucketed on a grid of side g = grain_size (about
// one seed per bucket) for the nearest-seed search.
class SeedGrid {
 public:
  SeedGrid(std::vector<double> x, std::vector<double> y, int width, int height, double g)
      : x_(std::move(x)), y_(std::move(y)), g_(g),
        nbx_(std::max(1, static_cast<int>(std::ceil(width / g)))),
        nby_(std::max(1, static_cast<int>(std::ceil(height / g)))) {
    // Counting sort of the seeds by bucket (stable: ascending seed index).
    const std::size_t n_buckets = static_cast<std::size_t>(nbx_) * static_cast<std::size_t>(nby_);
    start_.assign(n_buckets + 1, 0);
    seeds_.resize(x_.size());
    for (std::size_t s = 0; s < x_.size(); ++s) ++start_[BucketOf(x_[s], y_[s]) + 1];
    for (std::size_t b = 0; b < n_buckets; ++b) start_[b + 1] += start_[b];
    std::vector<std::uint32_t> fill(start_.begin(), start_.end() - 1);
    for (std::size_t s = 0; s < x_.size(); ++s) seeds_[fill[BucketOf(x_[s], y_[s])]++] = static_cast<std::uint32_t>(s);
  }

  // The seed nearest to (px, py) (ties → the lower seed index), searching
  // rings of buckets outwards until no unsearched seed can be nearer.
  std::uint32_t Nearest(double px, double py) const {
    const int bx = std::min(nbx_ - 1, static_cast<int>(px / g_)), by = std::min(nby_ - 1, static_cast<int>(py / g_));
    const int max_ring = std::max(nbx_, nby_);
    double best_d2 = std::numeric_limits<double>::infinity();
    std::uint32_t best = 0;
    for (int ring = 0; ring <= max_ring; ++ring) {
      for (int cy = by - ring; cy <= by + ring; ++cy) {
        if (cy < 0 || cy >= nby_) continue;
        const bool edge_row = cy == by - ring || cy == by + ring;
        for (int cx = bx - ring; cx <= bx + ring; cx += (edge_row || ring == 0) ? 1 : 2 * ring) {
          if (cx < 0 || cx >= nbx_) continue;
          const std::size_t b = static_cast<std::size_t>(cy) * static_cast<std::size_t>(nbx_) +
                                static_cast<std::size_t>(cx);
          for (std::uint32_t k = start_[b]; k < start_[b + 1]; ++k) {
            const std::uint32_t s = seeds_[k];
            const double ddx = x_[s] - px, ddy = y_[s] - py;
            const double d2 = ddx * ddx + ddy * ddy;
            if (d2 < best_d2 || (d2 == best_d2 && s < best)) {
              best_d2 = d2;
              best = s;
            }
          }
        }
      }
      // Every seed outside the rings searched is ≥ ring · g away.
      const double reach = ring * g_;
      if (best_d2 < reach * reach) break;
    }
    return best;
  }

 private:
  std::size_t BucketOf(double x, double y) const {
    const int bx = std::min(nbx_ - 1, static_cast<int>(x / g_)), by = std::min(nby_ - 1, static_cast<int>(y / g_));
    return static_cast<std::size_t>(by) * static_cast<std::size_t>(nbx_) + static_cast<std::size_t>(bx);
  }

  std::vector<double> x_, y_;
  double g_;
  int nbx_, nby_;
  std::vector<std::uint32_t> start_, seeds_;  // bucket b holds seeds_[start_[b] .. start_[b + 1])
};

// Step 2, the Voronoi grains: round(W·H / g²) Poisson seeds, each pixel
// centre to its nearest seed, the non-empty cells numbered in raster order of
// their first pixel (scene.grain_id, stats.grains).
void AssignGrains(const SceneOptions& o, SerialRandom& rng, Scene& scene) {
  const int W = o.width, H = o.height;
  const std::size_t n = PixelCount(W, H);
  const double g = o.grain_size_px;
  const std::size_t n_seeds = static_cast<std::size_t>(std::max(1.0, std::round(static_cast<double>(n) / (g * g))));
  std::vector<double> seed_x(n_seeds), seed_y(n_seeds);
  for (std::size_t s = 0; s < n_seeds; ++s) {
    seed_x[s] = W * rng.Uniform();
    seed_y[s] = H * rng.Uniform();
  }
  const SeedGrid seeds(std::move(seed_x), std::move(seed_y), W, H, g);
  scene.grain_id.assign(n, 0);
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      scene.grain_id[static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x)] =
          static_cast<std::int32_t>(seeds.Nearest(x + 0.5, y + 0.5));
  // Number the non-empty cells in raster order of their first pixel.
  std::vector<std::int32_t> compact(n_seeds, -1);
  std::int32_t next = 0;
  for (std::int32_t& id : scene.grain_id) {
    std::int32_t& c = compact[static_cast<std::size_t>(id)];
    if (c < 0) c = next++;
    id = c;
  }
  scene.stats.grains = static_cast<std::size_t>(next);
}

// Steps 2–3 per grain: the facet tilt θg (radians), then (grain model) the
// thickness D_g, drawn serially; vgroove: D = D0 + L tan θg.  Fills
// scene.grain_theta_m_deg and scene.grain_thickness_nm.
void DrawGrainFacets(const SceneOptions& o, const TiltBounds& bounds, double L, SerialRandom& rng, Scene& scene,
                     std::vector<double>& grain_theta, std::vector<double>& grain_D) {
  const std::size_t G = scene.stats.grains;
  const bool vgroove = o.model == SceneModel::kVGroove;
  grain_theta.resize(G);
  grain_D.resize(G);
  for (std::size_t k = 0; k < G; ++k)
    grain_theta[k] = DrawGrainTilt(o, rng, vgroove ? bounds.lo_vgroove : bounds.lo_any, bounds.hi, bounds.uniform_m);
  for (std::size_t k = 0; k < G; ++k)
    grain_D[k] = vgroove ? LocalThicknessNm(o.d0_nm, grain_theta[k], L)
                         : std::max(0.0, o.d0_nm + o.thickness_sd_nm * rng.Normal());
  if (vgroove)  // tan of a clamped tilt can still round below zero
    for (double& D : grain_D) D = std::max(0.0, D);
  scene.grain_theta_m_deg.resize(G);
  scene.grain_thickness_nm.resize(G);
  for (std::size_t k = 0; k < G; ++k) {
    scene.grain_theta_m_deg[k] = static_cast<float>(RadToDeg(grain_theta[k]));
    scene.grain_thickness_nm[k] = static_cast<float>(grain_D[k]);
  }
}

// Step 3 per pixel: θm (the grain's; grain model: plus the counter-based
// jitter, redrawn 16 times then clamped) and D into the truth maps.  Returns
// the grain model's per-pixel θm in radians (empty for vgroove).
std::vector<double> PixelFacets(const SceneOptions& o, const TiltBounds& bounds, const std::vector<double>& grain_theta,
                                const std::vector<double>& grain_D, double L, Scene& scene) {
  const std::size_t n = PixelCount(o.width, o.height);
  const bool vgroove = o.model == SceneModel::kVGroove;
  scene.theta_m_deg.resize(n);
  scene.thickness_nm.resize(n);
  std::vector<double> pixel_theta;
  const bool ramp = vgroove && o.tilt_ramp_deg != 0;  // step 6: a true θm ramp, one θm per pixel
  if (!vgroove || ramp) pixel_theta.resize(n);
  const std::uint64_t jitter_key = StreamKey(o.seed, kJitterStream);
  const double jitter_rad = DegToRad(o.pixel_tilt_jitter_deg);
#pragma omp parallel for schedule(static)
  for (long long il = 0; il < static_cast<long long>(n); ++il) {
    const std::size_t i = static_cast<std::size_t>(il);
    const std::size_t k = static_cast<std::size_t>(scene.grain_id[i]);
    double theta = grain_theta[k];
    if (!vgroove) {
      if (jitter_rad > 0) {
        double t = theta;
        bool ok = false;
        for (std::uint64_t attempt = 0; attempt < 16 && !ok; ++attempt) {
          t = grain_theta[k] + jitter_rad * CounterNormal(jitter_key, 16 * static_cast<std::uint64_t>(i) + attempt);
          ok = t >= bounds.lo_any && t <= bounds.hi;
        }
        theta = std::clamp(t, bounds.lo_any, bounds.hi);
      }
      pixel_theta[i] = theta;
    }
    const int x = static_cast<int>(i % static_cast<std::size_t>(o.width)), y = static_cast<int>(i / static_cast<std::size_t>(o.width));
    if (ramp) {
      theta = std::clamp(theta + DegToRad(o.tilt_ramp_deg) * ((x + 0.5) / o.width - 0.5), bounds.lo_vgroove, bounds.hi);
      pixel_theta[i] = theta;
    }
    scene.theta_m_deg[i] = static_cast<float>(RadToDeg(theta));
    scene.thickness_nm[i] = static_cast<float>(PixelThicknessNm(o, grain_D[k], theta, L, x, y));
  }
  return pixel_theta;
}

// Step 4 of scene.h, the colour at the exact (D, θm, α) before shadows:
// XYZ (0–100) per grain (vgroove) or per pixel (grain model, float
// [y][x][3], the size EstimateSceneBytes counts).
struct SceneColours {
  std::vector<Vec3> grain_xyz;
  std::vector<float> pixel_xyz;
  Vec3 OfPixel(std::size_t i, std::int32_t grain) const {
    if (!grain_xyz.empty()) return grain_xyz[static_cast<std::size_t>(grain)];
    return Vec3{pixel_xyz[3 * i], pixel_xyz[3 * i + 1], pixel_xyz[3 * i + 2]};
  }
};

SceneColours RenderColours(const FacetFilmModel& model, const SceneOptions& o, const std::vector<double>& grain_theta,
                           const std::vector<double>& grain_D, const std::vector<double>& pixel_theta,
                           const Scene& scene, ProgressSink* progress) {
  const std::size_t n_lambda = model.grid().size();
  SceneColours colours;
  if (o.model == SceneModel::kVGroove && o.d0_gradient_nm == 0 && o.tilt_ramp_deg == 0) {
    const std::size_t G = grain_theta.size();
    colours.grain_xyz.resize(G);
    const SpecimenTilt tilt = MakeSpecimenTilt(o.mixing, model);  // step 7: the Airy and lobe angles
#pragma omp parallel
    {
      std::vector<double> R(n_lambda);
#pragma omp for schedule(dynamic, 256)
      for (long long kl = 0; kl < static_cast<long long>(G); ++kl) {
        const std::size_t k = static_cast<std::size_t>(kl);
        const FacetAngles angles = TiltedFacetAngles(tilt, grain_theta[k]);
        model.Reflectance(grain_D[k], angles.airy_rad, R.data());
        colours.grain_xyz[k] = model.ReflectanceToXyzScaled(R.data(), LobeWeight(angles.lobe_rad, o.roughness));
        if (progress) progress->Add(1);
      }
    }
  } else {
    const int W = o.width, H = o.height;
    colours.pixel_xyz.resize(3 * PixelCount(W, H));
#pragma omp parallel
    {
      std::vector<double> R(n_lambda);
#pragma omp for schedule(dynamic, 4)
      for (int y = 0; y < H; ++y) {
        for (int x = 0; x < W; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x);
          // The pixel's D (the truth's, with the D0 plane) at its θm.
          const double theta = pixel_theta.empty() ? grain_theta[static_cast<std::size_t>(scene.grain_id[i])] : pixel_theta[i];
          const double D = PixelThicknessNm(o, grain_D[static_cast<std::size_t>(scene.grain_id[i])], theta,
                                            model.config().facet_length_nm, x, y);
          model.Reflectance(D, theta, R.data());
          const Vec3 xyz = model.ReflectanceToXyzScaled(R.data(), LobeWeight(theta, o.roughness));
          for (int c = 0; c < 3; ++c)
            colours.pixel_xyz[3 * i + static_cast<std::size_t>(c)] = static_cast<float>(xyz[c]);
        }
        if (progress) progress->Add(static_cast<std::size_t>(W));
      }
    }
  }
  if (progress) progress->Finish();
  return colours;
}

// The camera noise correlated between neighbours (scene.h step 5): the
// same counter-based N(0, 1) values as white noise, per channel filtered
// by a separable Gaussian of SD noise_correlation_px (truncated at 3 SD,
// edges clamped) and divided by the root sum of the 2-D weights' squares,
// so that each pixel keeps unit variance.  Empty for white noise.
std::vector<float> CorrelatedNoise(const SceneOptions& o, std::uint64_t key) {
  const double s = o.noise_correlation_px;
  if (!(s > 0) || !(o.noise_dn > 0)) return {};
  const int w = o.width, h = o.height;
  const std::size_t n = PixelCount(w, h);
  const int radius = std::max(1, static_cast<int>(std::ceil(3 * s)));
  std::vector<double> weight(static_cast<std::size_t>(2 * radius + 1));
  double sum = 0, sum_sq = 0;
  for (int k = -radius; k <= radius; ++k) sum += weight[static_cast<std::size_t>(k + radius)] = std::exp(-0.5 * k * k / (s * s));
  for (double& v : weight) {
    v /= sum;
    sum_sq += v * v;
  }
  const double scale = 1.0 / sum_sq;  // 1 / sqrt((Σ w²)²) for the separable 2-D filter
  std::vector<float> out(3 * n);
  std::vector<double> raw(n), row(n);
  for (int c = 0; c < 3; ++c) {
    for (std::size_t i = 0; i < n; ++i) raw[i] = CounterNormal(key, 3 * static_cast<std::uint64_t>(i) + static_cast<std::uint64_t>(c));
    const auto at = [&](const std::vector<double>& f, int x, int y) {
      return f[static_cast<std::size_t>(std::clamp(y, 0, h - 1)) * static_cast<std::size_t>(w) +
               static_cast<std::size_t>(std::clamp(x, 0, w - 1))];
    };
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        double v = 0;
        for (int k = -radius; k <= radius; ++k) v += weight[static_cast<std::size_t>(k + radius)] * at(raw, x + k, y);
        row[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)] = v;
      }
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        double v = 0;
        for (int k = -radius; k <= radius; ++k) v += weight[static_cast<std::size_t>(k + radius)] * at(row, x, y + k);
        out[3 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)) +
            static_cast<std::size_t>(c)] = static_cast<float>(v * scale);
      }
  }
  return out;
}

// Step 5 of scene.h, the camera: shadows, saturation, the camera's encoding, noise
// and the truth mask.
// Step 6's dust: per pixel the reflectance of the disc covering it (the last
// drawn wins), NaN where there is none; empty without dust.
std::vector<float> DustReflectance(const SceneOptions& o, std::size_t& discs) {
  discs = 0;
  if (!(o.dust_fraction > 0)) return {};
  const int W = o.width, H = o.height;
  std::vector<float> rho(PixelCount(W, H), std::numeric_limits<float>::quiet_NaN());
  const double r_mean = o.dust_radius_px;
  discs = static_cast<std::size_t>(std::llround(o.dust_fraction * W * H / (kPi * r_mean * r_mean)));
  const std::uint64_t key = StreamKey(o.seed, kDustStream);
  for (std::size_t j = 0; j < discs; ++j) {
    const double cx = CounterUniform(key, 4 * j) * W, cy = CounterUniform(key, 4 * j + 1) * H;
    const double r = r_mean * (0.5 + CounterUniform(key, 4 * j + 2));
    const float reflectance = static_cast<float>(0.05 + 0.45 * CounterUniform(key, 4 * j + 3));
    const int x0 = std::max(0, static_cast<int>(std::floor(cx - r))), x1 = std::min(W - 1, static_cast<int>(std::ceil(cx + r)));
    const int y0 = std::max(0, static_cast<int>(std::floor(cy - r))), y1 = std::min(H - 1, static_cast<int>(std::ceil(cy + r)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
        if (dx * dx + dy * dy <= r * r)
          rho[static_cast<std::size_t>(y) * static_cast<std::size_t>(W) + static_cast<std::size_t>(x)] = reflectance;
      }
  }
  return rho;
}

void RenderCamera(const SceneOptions& o, const SceneColours& colours, const Vec3& white, Scene& scene) {
  const std::size_t n = PixelCount(o.width, o.height);
  const int W = o.width, H = o.height;
  const auto shadowed = [&](std::size_t i) { return o.shadows && scene.macro_tilt_deg[i] > o.shadow_tilt_deg; };
  const std::vector<float> dust = DustReflectance(o, scene.stats.dust_discs);
  // Step 6: a grain-boundary pixel (right or lower neighbour in another grain).
  const std::uint64_t boundary_key = StreamKey(o.seed, kBoundaryStream);
  const auto boundary = [&](std::size_t i) {
    if (!(o.boundary_fraction > 0) ||
        !(CounterUniform(boundary_key, static_cast<std::uint64_t>(scene.grain_id[i])) < o.boundary_fraction))
      return false;
    const std::size_t x = i % static_cast<std::size_t>(W), y = i / static_cast<std::size_t>(W);
    return (x + 1 < static_cast<std::size_t>(W) && scene.grain_id[i + 1] != scene.grain_id[i]) ||
           (y + 1 < static_cast<std::size_t>(H) && scene.grain_id[i + static_cast<std::size_t>(W)] != scene.grain_id[i]);
  };
  const auto outlier = [&](std::size_t i) { return (!dust.empty() && !std::isnan(dust[i])) || boundary(i); };
  const auto radiance_in_focus = [&](std::size_t i) -> Vec3 {
    Vec3 xyz = colours.OfPixel(i, scene.grain_id[i]);
    if (!dust.empty() && !std::isnan(dust[i]))
      for (int c = 0; c < 3; ++c) xyz[static_cast<std::size_t>(c)] = dust[i] * white[static_cast<std::size_t>(c)];
    else if (boundary(i))
      for (double& v : xyz) v *= o.boundary_factor;
    if (shadowed(i))
      for (double& v : xyz) v *= o.shadow_factor;
    if (o.vignetting > 0) {
      const double f = RadianceVignetting(o, i);
      for (double& v : xyz) v *= f;
    }
    return xyz;
  };
  // Step 7: the radiance through a defocused objective ([y][x][3]; empty in focus).
  std::vector<float> defocused;
  if (o.mixing.defocus_px > 0) {
    defocused.resize(3 * n);
#pragma omp parallel for schedule(static)
    for (long long il = 0; il < static_cast<long long>(n); ++il) {
      const Vec3 xyz = radiance_in_focus(static_cast<std::size_t>(il));
      for (std::size_t c = 0; c < 3; ++c) defocused[3 * static_cast<std::size_t>(il) + c] = static_cast<float>(xyz[c]);
    }
    defocused = DefocusRadiance(MakeDefocusKernel(o.mixing.defocus_psf, o.mixing.defocus_px), W, H, defocused);
  }
  const auto radiance = [&](std::size_t i) -> Vec3 {
    if (defocused.empty()) return radiance_in_focus(i);
    return {defocused[3 * i], defocused[3 * i + 1], defocused[3 * i + 2]};
  };
  // The brightest fraction by Y: threshold at the k-th largest Y.
  double saturate_threshold = std::numeric_limits<double>::infinity();
  if (o.saturate_fraction > 0) {
    std::vector<float> Y(n);
#pragma omp parallel for schedule(static)
    for (long long il = 0; il < static_cast<long long>(n); ++il)
      Y[static_cast<std::size_t>(il)] = static_cast<float>(radiance(static_cast<std::size_t>(il))[1]);
    const std::size_t k = std::clamp<std::size_t>(
        static_cast<std::size_t>(std::llround(o.saturate_fraction * static_cast<double>(n))), 1, n);
    std::nth_element(Y.begin(), Y.begin() + static_cast<std::ptrdiff_t>(k - 1), Y.end(), std::greater<float>());
    saturate_threshold = std::max(static_cast<double>(Y[k - 1]), std::numeric_limits<double>::min());
  }
  scene.image.width = o.width;
  scene.image.height = o.height;
  scene.image.bits = o.bits;
  scene.image.rgb.assign(3 * n, 0);
  scene.mask.assign(n, kSceneMaskValid);
  scene.xyz_model.assign(3 * n, 0.0f);
  const int max_code = scene.image.max_code();
  const std::uint64_t noise_key = StreamKey(o.seed, kNoiseStream);
  const std::vector<float> correlated = CorrelatedNoise(o, noise_key);  // empty: white noise
  const CameraEncoder camera(o.camera);
  const CameraShading shading(o, o.camera);
  const double to_image = 1.0 / (100.0 * o.gain);  // XYZ_image = XYZ / (100 g)
  long long not_inverted = 0;  // root-polynomial profiles: Newton's method did not converge
  // The camera's linear signal of pixel i (the truth colour recorded).
  const auto camera_linear = [&](std::size_t i, long long& failures) {
    Vec3 xyz = radiance(i);
    for (int c = 0; c < 3; ++c) scene.xyz_model[3 * i + static_cast<std::size_t>(c)] = static_cast<float>(xyz[c]);
    bool converged = true;
    Vec3 linear = camera.Linear({xyz[0] * to_image, xyz[1] * to_image, xyz[2] * to_image}, &converged);
    failures += converged ? 0 : 1;
    if (static_cast<double>(static_cast<float>(xyz[1])) >= saturate_threshold) {
      const double top = std::max({linear[0], linear[1], linear[2]});
      if (top > 0)
        for (double& v : linear) v *= o.saturate_level / top;
    }
    if (shading.active()) linear = shading.Apply(i, linear);  // lutgen/scene_flat.h
    return linear;
  };
  // Step 7: the linear signal through the RGGB mosaic and its demosaicing.
  std::vector<Vec3> demosaiced;
  if (o.mixing.bayer) {
    demosaiced.resize(n);
#pragma omp parallel for schedule(static) reduction(+ : not_inverted)
    for (long long il = 0; il < static_cast<long long>(n); ++il)
      demosaiced[static_cast<std::size_t>(il)] = camera_linear(static_cast<std::size_t>(il), not_inverted);
    BayerMosaicDemosaic(W, H, demosaiced);
  }
#pragma omp parallel for schedule(static) reduction(+ : not_inverted)
  for (long long il = 0; il < static_cast<long long>(n); ++il) {
    const std::size_t i = static_cast<std::size_t>(il);
    const Vec3 linear = demosaiced.empty() ? camera_linear(i, not_inverted) : demosaiced[i];
    bool saturated = false;
    for (int c = 0; c < 3; ++c) {
      // Negative (out-of-gamut) linear values clip before encoding; values
      // above 1 run on the continued curve and clip after the noise.
      double code = camera.Signal(c, linear[static_cast<std::size_t>(c)]) * max_code;
      if (o.noise_dn > 0)
        code += o.noise_dn * (correlated.empty() ? CounterNormal(noise_key, 3 * static_cast<std::uint64_t>(i) + c)
                                                 : correlated[3 * i + static_cast<std::size_t>(c)]);
      const double q = std::clamp(std::round(code), 0.0, static_cast<double>(max_code));
      scene.image.rgb[3 * i + static_cast<std::size_t>(c)] = static_cast<std::uint16_t>(q);
      saturated = saturated || q == max_code;
    }
    scene.mask[i] = saturated     ? kSceneMaskSaturated
                    : shadowed(i) ? kSceneMaskShadow
                    : outlier(i)  ? kSceneMaskOutlier
                                  : kSceneMaskValid;
  }
  // Step 7: the frame through JPEG 4:2:0; a pixel it drives to full scale is
  // masked saturated.
  if (o.mixing.jpeg_quality > 0) {
    JpegRoundTrip(o.mixing.jpeg_quality, scene.image);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t c = 0; c < 3; ++c)
        if (scene.image.rgb[3 * i + c] == max_code) scene.mask[i] = kSceneMaskSaturated;
  }
  if (o.mixing.defocus_px > 0 || o.mixing.bayer || o.mixing.jpeg_quality > 0)
    scene.mixed = MixedPixels(o.mixing,
                              o.mixing.defocus_px > 0 ? MakeDefocusKernel(o.mixing.defocus_psf, o.mixing.defocus_px)
                                                      : DefocusKernel{},
                              W, H, scene.grain_id, scene.mask);
  if (not_inverted > 0)
    throw QuantityError("camera profile", "its root-polynomial model could not be inverted for " +
                                              std::to_string(not_inverted) +
                                              " pixels (Newton's method did not converge); expected a correction "
                                              "small beside the matrix");
}

// The summary of the per-pixel truth and masks (SceneStats ranges and counts).
void SummariseScene(Scene& scene) {
  SceneStats& stats = scene.stats;
  stats.theta_m_min_deg = stats.thickness_min_nm = std::numeric_limits<double>::infinity();
  stats.theta_m_max_deg = stats.thickness_max_nm = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < scene.mask.size(); ++i) {
    stats.theta_m_min_deg = std::min(stats.theta_m_min_deg, static_cast<double>(scene.theta_m_deg[i]));
    stats.theta_m_max_deg = std::max(stats.theta_m_max_deg, static_cast<double>(scene.theta_m_deg[i]));
    stats.thickness_min_nm = std::min(stats.thickness_min_nm, static_cast<double>(scene.thickness_nm[i]));
    stats.thickness_max_nm = std::max(stats.thickness_max_nm, static_cast<double>(scene.thickness_nm[i]));
    stats.shadow_pixels += scene.mask[i] == kSceneMaskShadow;
    stats.outlier_pixels += scene.mask[i] == kSceneMaskOutlier;
    stats.saturated_pixels += scene.mask[i] == kSceneMaskSaturated;
  }
}

}  // namespace

const char* SceneModelName(SceneModel model) { return model == SceneModel::kVGroove ? "vgroove" : "grain"; }

SceneModel ParseSceneModel(const std::string& text, const std::string& option) {
  if (text == "vgroove") return SceneModel::kVGroove;
  if (text == "grain") return SceneModel::kGrain;
  throw InputError(option + ": expected 'vgroove' or 'grain', got '" + text + "'");
}

const char* TiltDistributionName(TiltDistribution distribution) {
  return distribution == TiltDistribution::kMixture ? "mixture" : "uniform";
}

TiltDistribution ParseTiltDistribution(const std::string& text, const std::string& option) {
  if (text == "mixture") return TiltDistribution::kMixture;
  if (text == "uniform") return TiltDistribution::kUniform;
  throw InputError(option + ": expected 'mixture' or 'uniform', got '" + text + "'");
}

void ValidateSceneOptions(const SceneOptions& o) {
  namespace Q = scene_quantity;
  Require(o.width >= 1 && o.width <= 65536, Q::kWidth, "a width of 1..65536 pixels", o.width);
  Require(o.height >= 1 && o.height <= 65536, Q::kHeight, "a height of 1..65536 pixels", o.height);
  Require(Finite(o.d0_nm) && o.d0_nm >= 0, Q::kD0, "a finite thickness >= 0 nm", o.d0_nm);
  Require(Finite(o.roughness) && o.roughness >= 0, Q::kRoughness, "a finite lobe exponent >= 0", o.roughness);
  Require(Finite(o.pixel_size_nm) && o.pixel_size_nm > 0, Q::kPixelSize, "a finite pitch > 0 nm", o.pixel_size_nm);
  Require(Finite(o.correlation_length_px) && o.correlation_length_px > 0 && o.correlation_length_px <= 1024,
          Q::kCorrelationLength, "a length in (0, 1024] px", o.correlation_length_px);
  Require(o.slope_fraction >= 0 && o.slope_fraction < 1, Q::kSlopeFraction, "a fraction in [0, 1)",
          o.slope_fraction);
  Require(o.slope_tilt_deg >= 0 && o.slope_tilt_deg <= 80, Q::kSlopeTilt, "a tilt in [0, 80] deg", o.slope_tilt_deg);
  Require(o.slope_tilt_sd_deg >= 0 && o.slope_tilt_sd_deg <= 45, Q::kSlopeTiltSd, "a spread in [0, 45] deg",
          o.slope_tilt_sd_deg);
  Require(o.terrace_tilt_deg >= 0 && o.terrace_tilt_deg <= 45, Q::kTerraceTilt, "a tilt in [0, 45] deg",
          o.terrace_tilt_deg);
  Require(o.pit_fraction >= 0 && o.pit_fraction <= 1, Q::kPitFraction, "a fraction in [0, 1]", o.pit_fraction);
  Require(o.pit_radius_px >= 1 && o.pit_radius_px <= 1024, Q::kPitRadius, "a radius in [1, 1024] px",
          o.pit_radius_px);
  Require(o.pit_tilt_deg >= 0 && o.pit_tilt_deg <= 80, Q::kPitTilt, "a tilt in [0, 80] deg", o.pit_tilt_deg);
  Require(o.pit_tilt_sd_deg >= 0 && o.pit_tilt_sd_deg <= 45, Q::kPitTiltSd, "a spread in [0, 45] deg",
          o.pit_tilt_sd_deg);
  Require(Finite(o.height_step_um) && o.height_step_um >= 0, Q::kHeightStep, "a finite step >= 0 um (0 = none)",
          o.height_step_um);
  Require(Finite(o.grain_size_px) && o.grain_size_px >= 1, Q::kGrainSize, "a finite grain size >= 1 px",
          o.grain_size_px);
  Require(o.tilt_centre_weight >= 0 && o.tilt_centre_weight <= 1, Q::kTiltCentreWeight, "a weight in [0, 1]",
          o.tilt_centre_weight);
  Require(o.tilt_centre_sd_deg >= 0 && o.tilt_centre_sd_deg <= 45, Q::kTiltCentreSd, "a spread in [0, 45] deg",
          o.tilt_centre_sd_deg);
  Require(o.tilt_side_mean_deg >= 0 && o.tilt_side_mean_deg <= 45, Q::kTiltSideMean, "a tilt in [0, 45] deg",
          o.tilt_side_mean_deg);
  Require(o.tilt_side_sd_deg >= 0 && o.tilt_side_sd_deg <= 45, Q::kTiltSideSd, "a spread in [0, 45] deg",
          o.tilt_side_sd_deg);
  Require(o.tilt_positive_fraction >= 0 && o.tilt_positive_fraction <= 1, Q::kTiltPositiveFraction,
          "a fraction in [0, 1]", o.tilt_positive_fraction);
  Require(o.tilt_uniform_max_deg >= 0 && o.tilt_uniform_max_deg <= 89, Q::kTiltUniformMax,
          "a tilt in [0, 89] deg (0 = up to the escape cutoff less the margin)", o.tilt_uniform_max_deg);
  Require(o.cutoff_margin_deg >= 0 && o.cutoff_margin_deg <= 45, Q::kCutoffMargin, "a margin in [0, 45] deg",
          o.cutoff_margin_deg);
  Require(Finite(o.thickness_sd_nm) && o.thickness_sd_nm >= 0, Q::kThicknessSd, "a finite spread >= 0 nm",
          o.thickness_sd_nm);
  Require(o.pixel_tilt_jitter_deg >= 0 && o.pixel_tilt_jitter_deg <= 45, Q::kPixelTiltJitter,
          "a spread in [0, 45] deg", o.pixel_tilt_jitter_deg);
  ValidateCameraProfile(o.camera);  // QuantityError "camera profile: ..."
  Require(Finite(o.gain) && o.gain > 0, Q::kGain, "a finite exposure gain > 0", o.gain);
  Require(Finite(o.noise_dn) && o.noise_dn >= 0, Q::kNoise, "a finite noise SD >= 0 code values", o.noise_dn);
  Require(Finite(o.noise_correlation_px) && o.noise_correlation_px >= 0 && o.noise_correlation_px <= 16,
          Q::kNoiseCorrelation, "a filter SD in [0, 16] px", o.noise_correlation_px);
  Require(o.bits == 8 || o.bits == 16, Q::kBits, "8 or 16", o.bits);
  Require(o.shadow_tilt_deg > 0 && o.shadow_tilt_deg < 90, Q::kShadowTilt, "a tilt in (0, 90) deg",
          o.shadow_tilt_deg);
  Require(o.shadow_factor >= 0 && o.shadow_factor <= 1, Q::kShadowFactor, "a factor in [0, 1]", o.shadow_factor);
  Require(o.saturate_fraction >= 0 && o.saturate_fraction < 1, Q::kSaturateFraction, "a fraction in [0, 1)",
          o.saturate_fraction);
  Require(o.saturate_level > 1 && o.saturate_level <= 100, Q::kSaturateLevel, "a level in (1, 100] x full scale",
          o.saturate_level);
  Require(Finite(o.d0_gradient_nm) && std::abs(o.d0_gradient_nm) <= 100, Q::kD0Gradient, "a rise in [-100, 100] nm",
          o.d0_gradient_nm);
  Require(Finite(o.d0_gradient_direction_deg) && std::abs(o.d0_gradient_direction_deg) <= 360,
          Q::kD0GradientDirection, "a direction in [-360, 360] deg", o.d0_gradient_direction_deg);
  Require(Finite(o.tilt_ramp_deg) && std::abs(o.tilt_ramp_deg) <= 20, Q::kTiltRamp, "a ramp in [-20, 20] deg",
          o.tilt_ramp_deg);
  Require(o.vignetting >= 0 && o.vignetting <= 0.9, Q::kVignetting, "a fall-off in [0, 0.9]", o.vignetting);
  Require(o.vignetting_x >= -1 && o.vignetting_x <= 2, Q::kVignettingX, "a fraction of the width in [-1, 2]",
          o.vignetting_x);
  Require(o.vignetting_y >= -1 && o.vignetting_y <= 2, Q::kVignettingY, "a fraction of the height in [-1, 2]",
          o.vignetting_y);
  Require(o.dust_fraction >= 0 && o.dust_fraction <= 0.5, Q::kDustFraction, "a fraction in [0, 0.5]",
          o.dust_fraction);
  Require(o.dust_radius_px >= 0.5 && o.dust_radius_px <= 256, Q::kDustRadius, "a radius in [0.5, 256] px",
          o.dust_radius_px);
  Require(o.boundary_fraction >= 0 && o.boundary_fraction <= 1, Q::kBoundaryFraction, "a fraction in [0, 1]",
          o.boundary_fraction);
  Require(o.boundary_factor >= 0 && o.boundary_factor <= 1, Q::kBoundaryFactor, "a factor in [0, 1]",
          o.boundary_factor);
  ValidateCameraShadingOptions(o);
  Require(Finite(o.max_memory_gib) && o.max_memory_gib > 0, Q::kMaxMemory, "a finite size > 0 GiB",
          o.max_memory_gib);
  ValidateSceneMixingOptions(o.mixing, o.bits, o.model == SceneModel::kVGroove,
                             o.d0_gradient_nm != 0 || o.tilt_ramp_deg != 0);
}

std::size_t EstimateSceneBytes(const SceneOptions& o, std::size_t n_lambda) {
  const double n = static_cast<double>(PixelCount(o.width, o.height));
  // The Scene's own arrays: rgb (3 × uint16), five float maps, grain_id, mask.
  const double persistent = n * (6 + 5 * 4 + 4 + 1);
  // Surface, the largest of: making field B (sloped flags, distance, region
  // labels and A alive, plus B's padded noise, its half-filtered copy and the
  // result; σ = 2 × correlation length); the distance transform (flags, P,
  // its double work array and result); h with the pit depths (both double)
  // beside the flags, distance, labels, A and B.
  const double r = std::ceil(3.0 * 2.0 * o.correlation_length_px);
  const double padded = (o.width + 2 * r) * (o.height + 2 * r);
  const double half = o.width * (o.height + 2 * r);
  const double surface = std::max({n * (1 + 4 + 4 + 4 + 4) + 4 * (padded + half), n * (1 + 4 + 8 + 4),
                                   n * (1 + 4 + 4 + 4 + 4 + 8 + 8)});
  // Grains: seeds (x, y, bucket order, relabel map) and per grain θ, D, XYZ.
  const double seeds = std::max(1.0, std::round(n / (o.grain_size_px * o.grain_size_px)));
  const double grains = seeds * (8 + 8 + 4 + 4 + 4 + 4 + 8 + 8 + 3 * 8);
  // Colour: the grain model's per-pixel θm (double) and XYZ (float); the Y
  // copy for --saturate.
  // Step 6: a D0 plane gives vgroove a per-pixel XYZ too; dust one float per pixel.
  const double colour = (o.model == SceneModel::kGrain || o.tilt_ramp_deg != 0 ? n * (8 + 12)
                         : o.d0_gradient_nm != 0                               ? n * 12
                                                                               : 0) +
                        (o.saturate_fraction > 0 ? n * 4 : 0) + (o.dust_fraction > 0 ? n * 4 : 0);
  // Writing: OpenCV's TIFF encoder holds the float image three times over
  // plus its output (measured: +200 MiB at 4096²); the PNG's BGR copy and
  // encoding are smaller.
  const double write = std::max(n * (o.bits == 8 ? 3 : 6) * 2.0, n * 4 * 4.0);
  // Per-thread spectra and the fixed part (libraries, model, CIE data,
  // HDF5's chunk cache: ~48 MiB resident before any work).
  const double fixed = 64.0 * 1024 * 1024 + 16.0 * static_cast<double>(n_lambda) * omp_get_max_threads();
  const double mixing = SceneMixingBytes(o.mixing, o.width, o.height);  // step 7
  const double peak = std::max({surface, persistent + grains + colour + mixing, persistent + write}) + fixed;
  return static_cast<std::size_t>(peak);
}

Vec3 ModelXyzToLinearSrgb(const Vec3& xyz, double gain) {
  const double s = 1.0 / (100.0 * gain);
  return Multiply(XyzToLinearSrgbMatrix(), {xyz[0] * s, xyz[1] * s, xyz[2] * s});
}

double CounterUniform(std::uint64_t key, std::uint64_t n) {
  const std::uint64_t bits = SplitMix64(key + n * 0x9E3779B97F4A7C15ull);
  return (static_cast<double>(bits >> 11) + 0.5) * 0x1.0p-53;
}

double CounterNormal(std::uint64_t key, std::uint64_t n) {
  // Box–Muller (Box & Muller 1958): z = sqrt(−2 ln u1) cos(2π u2).
  const double u1 = CounterUniform(key, 2 * n), u2 = CounterUniform(key, 2 * n + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

double SerialRandom::Uniform() { return (static_cast<double>(engine_() >> 11) + 0.5) * 0x1.0p-53; }

double SerialRandom::Normal() {
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  const double u1 = Uniform(), u2 = Uniform();
  const double radius = std::sqrt(-2.0 * std::log(u1)), phi = 2.0 * kPi * u2;
  spare_ = radius * std::sin(phi);
  have_spare_ = true;
  return radius * std::cos(phi);
}

std::vector<float> SmoothRandomField(int width, int height, double sigma_px, SerialRandom& rng) {
  FILMCOLOR_CHECK(width > 0 && height > 0 && sigma_px >= 0);
  const std::size_t W = static_cast<std::size_t>(width), H = static_cast<std::size_t>(height);
  const std::size_t r = sigma_px > 0 ? static_cast<std::size_t>(std::ceil(3.0 * sigma_px)) : 0;
  const std::size_t pw = W + 2 * r, ph = H + 2 * r;
  // White noise, serially in raster order of the padded grid.  Uniform values
  // on (−½, ½) rather than normal ones: the filter averages ~4πσ² of them, so
  // the field is Gaussian by the central limit theorem, at a tenth of the cost.
  std::vector<float> noise(pw * ph);
  for (float& v : noise) v = static_cast<float>(rng.Uniform() - 0.5);
  std::vector<float> out(W * H);
  if (r == 0) {
    out = std::move(noise);
  } else {
    std::vector<float> kernel(2 * r + 1);
    for (std::size_t j = 0; j < kernel.size(); ++j) {
      const double t = (static_cast<double>(j) - static_cast<double>(r)) / sigma_px;
      kernel[j] = static_cast<float>(std::exp(-0.5 * t * t));
    }
    // Horizontal pass over every padded row, then vertical, each output a
    // fixed-order sum (vectorisable over x).
    std::vector<float> half(W * ph);
    const long long rows_padded = static_cast<long long>(ph);
#pragma omp parallel for schedule(static)
    for (long long y = 0; y < rows_padded; ++y) {
      float* acc = half.data() + static_cast<std::size_t>(y) * W;
      std::fill(acc, acc + W, 0.0f);
      const float* in = noise.data() + static_cast<std::size_t>(y) * pw;
      for (std::size_t j = 0; j < kernel.size(); ++j) {
        const float k = kernel[j];
        const float* src = in + j;
        for (std::size_t x = 0; x < W; ++x) acc[x] += k * src[x];
      }
    }
    noise.clear();
    noise.shrink_to_fit();
#pragma omp parallel for schedule(static)
    for (int y = 0; y < height; ++y) {
      float* acc = out.data() + static_cast<std::size_t>(y) * W;
      std::fill(acc, acc + W, 0.0f);
      for (std::size_t j = 0; j < kernel.size(); ++j) {
        const float k = kernel[j];
        const float* src = half.data() + (static_cast<std::size_t>(y) + j) * W;
        for (std::size_t x = 0; x < W; ++x) acc[x] += k * src[x];
      }
    }
  }
  // Zero mean, unit variance (row partial sums, reduced in order).
  const double count = static_cast<double>(W * H);
  const double mean = SumRows(height, [&](int y) {
                        double s = 0;
                        const float* row = out.data() + static_cast<std::size_t>(y) * W;
                        for (std::size_t x = 0; x < W; ++x) s += static_cast<double>(row[x]);
                        return s;
                      }) /
                      count;
  const double var = SumRows(height, [&](int y) {
                       double s = 0;
                       const float* row = out.data() + static_cast<std::size_t>(y) * W;
                       for (std::size_t x = 0; x < W; ++x) {
                         const double dev = static_cast<double>(row[x]) - mean;
                         s += dev * dev;
                       }
                       return s;
                     }) /
                     count;
  const double inv_sd = var > 0 ? 1.0 / std::sqrt(var) : 0.0;
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y) {
    float* row = out.data() + static_cast<std::size_t>(y) * W;
    for (std::size_t x = 0; x < W; ++x) row[x] = static_cast<float>((static_cast<double>(row[x]) - mean) * inv_sd);
  }
  return out;
}

std::vector<float> DistanceToOutside(int width, int height, const std::vector<std::uint8_t>& inside) {
  const std::size_t W = static_cast<std::size_t>(width), H = static_cast<std::size_t>(height);
  FILMCOLOR_CHECK_EQ(inside.size(), W * H);
  // "Infinite" but finite, so that parabola intersections never see inf − inf.
  const double kFar = 1e30;
  std::vector<double> sq(W * H);
  for (std::size_t i = 0; i < W * H; ++i) sq[i] = inside[i] ? kFar : 0.0;
  // Columns, then rows (the transform is separable).
#pragma omp parallel
  {
    std::vector<double> f(std::max(W, H)), d(std::max(W, H)), z(std::max(W, H) + 1);
    std::vector<std::size_t> v(std::max(W, H));
#pragma omp for schedule(static)
    for (long long xl = 0; xl < static_cast<long long>(W); ++xl) {
      const std::size_t x = static_cast<std::size_t>(xl);
      for (std::size_t y = 0; y < H; ++y) f[y] = sq[y * W + x];
      DistanceTransform1D(f.data(), H, d.data(), v, z);
      for (std::size_t y = 0; y < H; ++y) sq[y * W + x] = d[y];
    }
#pragma omp for schedule(static)
    for (long long yl = 0; yl < static_cast<long long>(H); ++yl) {
      const std::size_t y = static_cast<std::size_t>(yl);
      std::copy_n(sq.data() + y * W, W, f.data());
      DistanceTransform1D(f.data(), W, sq.data() + y * W, v, z);
    }
  }
  std::vector<float> out(W * H);
  for (std::size_t i = 0; i < W * H; ++i)
    out[i] = sq[i] >= 0.5 * kFar ? std::numeric_limits<float>::infinity() : static_cast<float>(std::sqrt(sq[i]));
  return out;
}

Scene RenderScene(const FacetFilmModel& model, const SceneOptions& o, ProgressSink* progress) {
  ValidateSceneOptions(o);
  Scene scene;
  scene.width = o.width;
  scene.height = o.height;
  SceneStats& stats = scene.stats;
  stats.escape_cutoff_deg = RadToDeg(model.cutoff_rad());
  const TiltBounds bounds = GrainTiltBounds(model, o);
  stats.grain_tilt_max_deg = RadToDeg(bounds.hi);
  if (o.tilt_distribution == TiltDistribution::kUniform) stats.tilt_uniform_half_width_deg = RadToDeg(bounds.uniform_m);

  // The serial draws, in a fixed order (scene.h, "Determinism").
  SerialRandom rng(o.seed);

  // 1. Macro height field, its tilt and the quantised height map.
  auto t0 = Clock::now();
  RenderSurface(o, rng, scene);
  stats.seconds["surface"] = SecondsSince(t0);

  // 2–3. Grains, their facets and the per-pixel truth.
  t0 = Clock::now();
  AssignGrains(o, rng, scene);
  std::vector<double> grain_theta, grain_D;
  DrawGrainFacets(o, bounds, model.config().facet_length_nm, rng, scene, grain_theta, grain_D);
  std::vector<double> pixel_theta = PixelFacets(o, bounds, grain_theta, grain_D, model.config().facet_length_nm, scene);
  stats.seconds["grains"] = SecondsSince(t0);

  // 4. Colour at the exact (D, θm, α): one spectrum per grain (vgroove) or
  // per pixel (grain model).
  t0 = Clock::now();
  const SceneColours colours = RenderColours(model, o, grain_theta, grain_D, pixel_theta, scene, progress);
  stats.spectra = o.model == SceneModel::kVGroove && o.d0_gradient_nm == 0 && o.tilt_ramp_deg == 0
                      ? stats.grains
                      : PixelCount(o.width, o.height);
  pixel_theta.clear();
  pixel_theta.shrink_to_fit();
  if (o.mixing.specimen_tilt_deg != 0)  // step 7: the colour-equivalent θm and the specimen's θs
    stats.specimen_tilt_equivalent =
        RecordSpecimenTiltTruth(model, MakeSpecimenTilt(o.mixing, model), o.d0_nm, o.roughness, colours.grain_xyz,
                                grain_theta, scene.grain_id, scene.theta_m_deg, scene.specimen_theta_m_deg);
  stats.seconds["colour"] = SecondsSince(t0);

  // 5. Camera: shadows, saturation, sRGB encoding, noise, masks.
  t0 = Clock::now();
  RenderCamera(o, colours, model.white_xyz(), scene);
  RenderFlatFrames(o, model.white_xyz(), scene);
  stats.seconds["camera"] = SecondsSince(t0);

  SummariseScene(scene);
  return scene;
}

}  // namespace filmcolor
