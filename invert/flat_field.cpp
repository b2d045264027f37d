#include "invert/flat_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <unordered_map>

#include "common/core/errors.h"
#include "common/core/text.h"
#include "invert/noise_model.h"

namespace filmcolor {
namespace {

// The truncated Gaussian g(k) = exp(−k²/2σ²), k = −r..r, r = ⌈3σ⌉.
std::vector<double> GaussianWeights(double sigma, int& radius) {
  radius = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> g(static_cast<std::size_t>(2 * radius + 1));
  for (int k = -radius; k <= radius; ++k)
    g[static_cast<std::size_t>(k + radius)] = std::exp(-0.5 * k * k / (sigma * sigma));
  return g;
}

// Moments Σ g(k)^p k^m over the k with 0 <= pos + k < n, m = 0, 1, 2.
std::array<double, 3> WindowMoments(const std::vector<double>& g, int radius, int pos, int n, int power) {
  std::array<double, 3> m{0, 0, 0};
  for (int k = std::max(-radius, -pos); k <= std::min(radius, n - 1 - pos); ++k) {
    const double w = power == 1 ? g[static_cast<std::size_t>(k + radius)]
                                : g[static_cast<std::size_t>(k + radius)] * g[static_cast<std::size_t>(k + radius)];
    m[0] += w;
    m[1] += w * k;
    m[2] += w * k * k;
  }
  return m;
}

// The normal matrix of the plane fit at a pixel from the 1-D moments along
// x (a) and y (b): Σ φφᵀ g g, φ = (1, dx, dy).
Mat3 PlaneMoments(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return Mat3{{{a[0] * b[0], a[1] * b[0], a[0] * b[1]},
               {a[1] * b[0], a[2] * b[0], a[1] * b[1]},
               {a[0] * b[1], a[1] * b[1], a[0] * b[2]}}};
}

// How many pixels of `bad` (one flag per pixel), the first and the bounding
// box, as one phrase.
std::string WherePhrase(const std::vector<std::uint8_t>& bad, int width, std::size_t& count) {
  count = 0;
  int x0 = std::numeric_limits<int>::max(), y0 = x0, x1 = -1, y1 = -1, fx = -1, fy = -1;
  for (std::size_t i = 0; i < bad.size(); ++i) {
    if (!bad[i]) continue;
    const int x = static_cast<int>(i % static_cast<std::size_t>(width)), y = static_cast<int>(i / static_cast<std::size_t>(width));
    if (count++ == 0) {
      fx = x;
      fy = y;
    }
    x0 = std::min(x0, x);
    x1 = std::max(x1, x);
    y0 = std::min(y0, y);
    y1 = std::max(y1, y);
  }
  std::ostringstream os;
  os << count << " pixel" << (count == 1 ? "" : "s") << " (the first at x " << fx << ", y " << fy << "; within x "
     << x0 << ".." << x1 << ", y " << y0 << ".." << y1 << ")";
  return os.str();
}

// linear = curve_c(code / full scale) of every code, per channel.
std::array<std::vector<double>, 3> LinearTables(const CameraProfile& camera, int max_code) {
  std::array<std::vector<double>, 3> t;
  for (int c = 0; c < 3; ++c) {
    t[static_cast<std::size_t>(c)].resize(static_cast<std::size_t>(max_code) + 1);
    for (int code = 0; code <= max_code; ++code)
      t[static_cast<std::size_t>(c)][static_cast<std::size_t>(code)] =
          SignalToLinear(camera, c, static_cast<double>(code) / max_code);
  }
  return t;
}

std::string SizePhrase(const RgbImage& im) {
  return std::to_string(im.width) + " x " + std::to_string(im.height) + " (" + std::to_string(im.bits) + "-bit)";
}

}  // namespace

const char* FlatReferenceName(FlatFieldOptions::Reference r) {
  return r == FlatFieldOptions::Reference::kPeak ? "peak" : "mean";
}

LinearCorrection FlatField::At(std::size_t i) const {
  LinearCorrection k;
  for (std::size_t c = 0; c < 3; ++c) {
    if (!dark_linear.empty()) k.dark[c] = dark_linear[3 * i + c];
    if (!flat.empty()) k.flat[c] = flat[3 * i + c];
  }
  return k;
}

std::vector<double> SmoothLocalLinear(const std::vector<double>& f, int W, int H, double sigma) {
  FILMCOLOR_CHECK_EQ(f.size(), PixelCount(W, H));
  int r = 0;
  const std::vector<double> g = GaussianWeights(sigma, r);
  const std::size_t w = static_cast<std::size_t>(W);
  std::vector<std::array<double, 3>> ax(w), ay(static_cast<std::size_t>(H));
  for (int x = 0; x < W; ++x) ax[static_cast<std::size_t>(x)] = WindowMoments(g, r, x, W, 1);
  for (int y = 0; y < H; ++y) ay[static_cast<std::size_t>(y)] = WindowMoments(g, r, y, H, 1);
  const auto near_x = [&](int x) { return x < r || x >= W - r; };
  const auto near_y = [&](int y) { return y < r || y >= H - r; };
  // Pass along x: X0 = Σ g f, and X1 = Σ g·dx f in the columns near an edge.
  std::vector<double> x0(f.size()), x1(f.size(), 0.0), s0(f.size()), sx(f.size(), 0.0), sy(f.size(), 0.0);
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    const double* row = &f[static_cast<std::size_t>(y) * w];
    for (int x = 0; x < W; ++x) {
      double v0 = 0, v1 = 0;
      const int lo = std::max(-r, -x), hi = std::min(r, W - 1 - x);
      for (int k = lo; k <= hi; ++k) v0 += g[static_cast<std::size_t>(k + r)] * row[x + k];
      if (near_x(x))
        for (int k = lo; k <= hi; ++k) v1 += g[static_cast<std::size_t>(k + r)] * k * row[x + k];
      x0[static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x)] = v0;
      x1[static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x)] = v1;
    }
  }
  // Pass along y: S0 = Σ g X0, Sx = Σ g X1 (edge columns), Sy = Σ g·dy X0 (edge rows).
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    const int lo = std::max(-r, -y), hi = std::min(r, H - 1 - y);
    for (int x = 0; x < W; ++x) {
      double v0 = 0, vx = 0, vy = 0;
      for (int k = lo; k <= hi; ++k) {
        const std::size_t j = static_cast<std::size_t>(y + k) * w + static_cast<std::size_t>(x);
        const double gk = g[static_cast<std::size_t>(k + r)];
        v0 += gk * x0[j];
        if (near_x(x)) vx += gk * x1[j];
        if (near_y(y)) vy += gk * k * x0[j];
      }
      const std::size_t i = static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x);
      s0[i] = v0;
      sx[i] = vx;
      sy[i] = vy;
    }
  }
  // The plane's constant: the normalised filter inside, a 3 × 3 solve near an edge.
  std::vector<double> out(f.size());
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + static_cast<std::size_t>(x);
      const std::array<double, 3>& a = ax[static_cast<std::size_t>(x)];
      const std::array<double, 3>& b = ay[static_cast<std::size_t>(y)];
      if (!near_x(x) && !near_y(y)) {
        out[i] = s0[i] / (a[0] * b[0]);
        continue;
      }
      const Mat3 m = PlaneMoments(a, b);
      // A one-pixel-wide frame has no slope along that axis: keep its row/column out.
      Mat3 mm = m;
      Vec3 rhs{s0[i], sx[i], sy[i]};
      for (int k = 1; k < 3; ++k)
        if (!(mm[static_cast<std::size_t>(k)][static_cast<std::size_t>(k)] > 0)) {
          for (int j = 0; j < 3; ++j) mm[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)] =
              mm[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)] = 0;
          mm[static_cast<std::size_t>(k)][static_cast<std::size_t>(k)] = 1;
          rhs[static_cast<std::size_t>(k)] = 0;
        }
      out[i] = Multiply(Inverse(mm), rhs)[0];
    }
  return out;
}

double SmoothingNoiseFactor(int x, int y, int W, int H, double sigma) {
  int r = 0;
  const std::vector<double> g = GaussianWeights(sigma, r);
  const std::array<double, 3> a = WindowMoments(g, r, x, W, 1), b = WindowMoments(g, r, y, H, 1);
  const std::array<double, 3> a2 = WindowMoments(g, r, x, W, 2), b2 = WindowMoments(g, r, y, H, 2);
  // w = e0ᵀ M⁻¹ φ g g, so Σ w² = e0ᵀ M⁻¹ Q M⁻¹ e0 with Q = Σ φφᵀ g² g².
  Mat3 m = PlaneMoments(a, b), q = PlaneMoments(a2, b2);
  for (int k = 1; k < 3; ++k)
    if (!(m[static_cast<std::size_t>(k)][static_cast<std::size_t>(k)] > 0)) {
      for (int j = 0; j < 3; ++j) {
        m[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)] = m[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)] = 0;
        q[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)] = q[static_cast<std::size_t>(j)][static_cast<std::size_t>(k)] = 0;
      }
      m[static_cast<std::size_t>(k)][static_cast<std::size_t>(k)] = 1;
    }
  const Mat3 inv = Inverse(m);
  const Vec3 e{inv[0][0], inv[1][0], inv[2][0]};  // M⁻¹ e0 (M symmetric)
  const Vec3 qe = Multiply(q, e);
  return std::sqrt(std::max(0.0, e[0] * qe[0] + e[1] * qe[1] + e[2] * qe[2]));
}

FlatField PrepareFlatField(const RgbImage* flat, const RgbImage* dark, const CameraProfile& camera,
                           const FlatFieldOptions& o) {
  FILMCOLOR_CHECK(flat || dark);
  if (!(o.sigma_px >= 0.5 && o.sigma_px <= 256))
    throw QuantityError(kFlatFieldQuantity, "the smoothing SD must lie in [0.5, 256] px, got " +
                                                FormatNumber(o.sigma_px));
  const RgbImage& first = flat ? *flat : *dark;
  if (flat && dark && (dark->width != flat->width || dark->height != flat->height || dark->bits != flat->bits))
    throw QuantityError(kDarkFrameQuantity, "the dark frame is " + SizePhrase(*dark) + " but the flat field is " +
                                                SizePhrase(*flat) + "; expected the same size and bit depth");
  FlatField out;
  out.width = first.width;
  out.height = first.height;
  out.bits = first.bits;
  out.has_flat = flat != nullptr;
  out.has_dark = dark != nullptr;
  out.options = o;
  const int W = first.width, H = first.height, max_code = first.max_code();
  const std::size_t n = first.pixel_count();
  const std::array<std::vector<double>, 3> lin = LinearTables(camera, max_code);
  // The dark: D̂_c = smooth(curve_c(dark code)).
  std::array<std::vector<double>, 3> dark_s;
  if (dark) {
    out.dark_noise_dn = EstimateFrameNoise(*dark, {}).sigma_dn;
    out.dark_linear.resize(3 * n);
    for (std::size_t c = 0; c < 3; ++c) {
      std::vector<double> plane(n);
      for (std::size_t i = 0; i < n; ++i) plane[i] = lin[c][dark->rgb[3 * i + c]];
      dark_s[c] = SmoothLocalLinear(plane, W, H, o.sigma_px);
      double sum = 0;
      for (std::size_t i = 0; i < n; ++i) {
        out.dark_linear[3 * i + c] = static_cast<float>(dark_s[c][i]);
        sum += dark_s[c][i];
      }
      out.dark_mean_linear[c] = sum / static_cast<double>(n);
    }
  } else {
    out.dark_noise_dn.fill(std::numeric_limits<double>::quiet_NaN());
  }
  out.noise_factor_interior = SmoothingNoiseFactor(W / 2, H / 2, W, H, o.sigma_px);
  out.noise_factor_corner = SmoothingNoiseFactor(0, 0, W, H, o.sigma_px);
  if (!flat) return out;
  // The flat: every channel below full scale, and above the dark.
  {
    std::vector<std::uint8_t> saturated(n, 0);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t c = 0; c < 3; ++c) saturated[i] |= flat->rgb[3 * i + c] >= max_code;
    std::size_t count = 0;
    const std::string where = WherePhrase(saturated, W, count);
    if (count)
      throw QuantityError(kFlatFieldQuantity, where + " are at full scale (" + std::to_string(max_code) +
                                                  ") in a channel; expected an unsaturated flat (lower its exposure)");
  }
  std::array<std::vector<double>, 3> diff;
  std::vector<std::uint8_t> non_positive(n, 0);
  for (std::size_t c = 0; c < 3; ++c) {
    diff[c].resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      diff[c][i] = lin[c][flat->rgb[3 * i + c]] - (dark ? dark_s[c][i] : 0.0);
      non_positive[i] |= !(diff[c][i] > 0);
    }
  }
  const auto refuse_non_positive = [&] {
    std::size_t count = 0;
    const std::string where = WherePhrase(non_positive, W, count);
    if (count)
      throw QuantityError(kFlatFieldQuantity, where + " are at or below the dark level after the dark is "
                                                      "subtracted; expected a lit, uniform reference in every channel");
  };
  refuse_non_positive();
  out.flat_noise_dn = EstimateFrameNoise(*flat, {}).sigma_dn;
  std::array<std::vector<double>, 3> s;
  for (std::size_t c = 0; c < 3; ++c) {
    s[c] = SmoothLocalLinear(diff[c], W, H, o.sigma_px);
    for (std::size_t i = 0; i < n; ++i) non_positive[i] |= !(s[c][i] > 0);
  }
  refuse_non_positive();
  for (std::size_t c = 0; c < 3; ++c) {
    double sum = 0;
    for (double v : s[c]) sum += v;
    out.mean_level[c] = sum / static_cast<double>(n);
  }
  // The reference: the peak of the smoothed flat's luminance, or each channel's mean.
  if (o.reference == FlatFieldOptions::Reference::kPeak) {
    double best = -std::numeric_limits<double>::infinity();
    std::size_t at = 0;
    const Mat3& m = camera.matrix;
    for (std::size_t i = 0; i < n; ++i) {
      double y = 0;
      for (std::size_t c = 0; c < 3; ++c) y += m[1][c] * camera.gains[c] * s[c][i];
      if (y > best) {
        best = y;
        at = i;
      }
    }
    out.reference_x = static_cast<int>(at % static_cast<std::size_t>(W));
    out.reference_y = static_cast<int>(at / static_cast<std::size_t>(W));
    for (std::size_t c = 0; c < 3; ++c) out.reference_level[c] = s[c][at];
  } else {
    out.reference_level = out.mean_level;
  }
  out.flat.resize(3 * n);
  for (std::size_t c = 0; c < 3; ++c) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t i = 0; i < n; ++i) {
      const double v = s[c][i] / out.reference_level[c];
      out.flat[3 * i + c] = static_cast<float>(v);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    out.flat_min[c] = lo;
    out.flat_max[c] = hi;
    // F's relative SD at the median level of S: the flat's and the dark's
    // noise in linear units there (one code's linear step at that level
    // times the codes' SD), times √(Σ w²).
    std::vector<double> sorted = s[c];
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n / 2), sorted.end());
    const double level = sorted[n / 2];
    const double dark_level = dark ? out.dark_mean_linear[c] : 0.0;
    const auto step_at = [&](double linear) {  // d linear / d code at that linear value
      const auto& t = lin[c];
      const std::size_t k = static_cast<std::size_t>(std::lower_bound(t.begin(), t.end(), linear) - t.begin());
      const std::size_t lo_k = std::min<std::size_t>(k == 0 ? 0 : k - 1, t.size() - 2);
      return t[lo_k + 1] - t[lo_k];
    };
    const double sf = std::isfinite(out.flat_noise_dn[c]) ? out.flat_noise_dn[c] * step_at(level + dark_level) : 0.0;
    const double sd = dark && std::isfinite(out.dark_noise_dn[c]) ? out.dark_noise_dn[c] * step_at(dark_level) : 0.0;
    const double relative = std::sqrt(sf * sf + sd * sd) / level;
    out.flat_relative_sd_interior[c] = relative * out.noise_factor_interior;
    out.flat_relative_sd_corner[c] = relative * out.noise_factor_corner;
  }
  return out;
}

void CheckFlatFieldMatches(const FlatField& f, const RgbImage& frame) {
  if (frame.width == f.width && frame.height == f.height && frame.bits == f.bits) return;
  std::ostringstream os;
  os << "the " << (f.has_flat ? "flat field" : "dark frame") << " is " << f.width << " x " << f.height << " ("
     << f.bits << "-bit) but the image is " << SizePhrase(frame)
     << " before --roi; expected the same size and bit depth";
  throw QuantityError(f.has_flat ? kFlatFieldQuantity : kDarkFrameQuantity, os.str());
}

RegionCorrections QuantiseRegion(const FlatField& f, const CameraProfile& camera, const Roi& region) {
  RegionCorrections out;
  const int max_code = f.bits == 8 ? 255 : 65535;
  // The steps (flat_field.h): a quarter of one code's relative change at
  // full scale, and a quarter of code 1's linear value; the smallest over
  // channels.
  double log_step = std::numeric_limits<double>::infinity(), dark_step = log_step;
  for (int c = 0; c < 3; ++c) {
    const double top = SignalToLinear(camera, c, 1.0), below = SignalToLinear(camera, c, 1.0 - 1.0 / max_code);
    if (top > 0 && top > below) log_step = std::min(log_step, 0.25 * (top - below) / top);
    const double one = SignalToLinear(camera, c, 1.0 / max_code) - SignalToLinear(camera, c, 0.0);
    if (one > 0) dark_step = std::min(dark_step, one / 4.0);
  }
  if (!std::isfinite(log_step)) log_step = 1e-4;
  if (!std::isfinite(dark_step)) dark_step = 1e-9;
  out.log_flat_step = log_step;
  out.dark_step = dark_step;
  struct Key {
    std::array<std::int64_t, 6> q;
    bool operator==(const Key& o) const { return q == o.q; }
  };
  struct KeyHash {
    std::size_t operator()(const Key& k) const {
      std::uint64_t h = 1469598103934665603ull;
      for (std::int64_t v : k.q) h = (h ^ static_cast<std::uint64_t>(v)) * 1099511628211ull;
      return static_cast<std::size_t>(h);
    }
  };
  std::unordered_map<Key, std::uint32_t, KeyHash> index_of;
  out.index.resize(PixelCount(region.w, region.h));
  for (int y = 0; y < region.h; ++y)
    for (int x = 0; x < region.w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y + region.y) * static_cast<std::size_t>(f.width) +
                            static_cast<std::size_t>(x + region.x);
      Key key{};
      for (std::size_t c = 0; c < 3; ++c) {
        key.q[c] = f.flat.empty() ? 0 : std::llround(std::log(static_cast<double>(f.flat[3 * i + c])) / log_step);
        key.q[3 + c] = f.dark_linear.empty() ? 0 : std::llround(f.dark_linear[3 * i + c] / dark_step);
      }
      const auto [it, inserted] = index_of.emplace(key, static_cast<std::uint32_t>(out.table.size()));
      if (inserted) {
        LinearCorrection k;
        for (std::size_t c = 0; c < 3; ++c) {
          k.flat[c] = f.flat.empty() ? 1.0 : std::exp(static_cast<double>(key.q[c]) * log_step);
          k.dark[c] = f.dark_linear.empty() ? 0.0 : static_cast<double>(key.q[3 + c]) * dark_step;
        }
        out.table.push_back(k);
      }
      out.index[static_cast<std::size_t>(y) * static_cast<std::size_t>(region.w) + static_cast<std::size_t>(x)] =
          it->second;
    }
  return out;
}

RegionCorrections CropCorrections(const RegionCorrections& c, int width, const Roi& square) {
  RegionCorrections out = c;
  if (c.empty()) return out;
  out.index.resize(PixelCount(square.w, square.h));
  for (int y = 0; y < square.h; ++y)
    for (int x = 0; x < square.w; ++x)
      out.index[static_cast<std::size_t>(y) * static_cast<std::size_t>(square.w) + static_cast<std::size_t>(x)] =
          c.index[static_cast<std::size_t>(y + square.y) * static_cast<std::size_t>(width) +
                  static_cast<std::size_t>(x + square.x)];
  return out;
}

}  // namespace filmcolor
