// Departures that mix neighbouring grains' colours or turn the specimen
// (see scene_mixing.h for the model of each).
#include "lutgen/scene_mixing.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/core/units.h"
#include "common/io/image_codecs.h"

namespace filmcolor {
namespace {

void Require(bool ok, const char* quantity, const std::string& expected, double got) {
  if (!ok) throw QuantityError(quantity, "expected " + expected + ", got " + FormatNumber(got, 6));
}

// Standard normal CDF Φ(z) = ½ erfc(−z/√2).
double NormalCdf(double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); }

std::size_t Index(int x, int y, int width) {
  return static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
}

// A tap's weight counts as mixing from 1e-4 of the largest (scene_mixing.h).
constexpr double kMixingTapFraction = 1e-4;

// Rodrigues' rotation of v about the unit axis k by the angle with cosine c
// and sine s: v c + (k × v) s + k (k · v)(1 − c).
Vec3 Rotate(const Vec3& v, const Vec3& k, double c, double s) {
  const Vec3 kxv{k[1] * v[2] - k[2] * v[1], k[2] * v[0] - k[0] * v[2], k[0] * v[1] - k[1] * v[0]};
  const double kv = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
  return {v[0] * c + kxv[0] * s + k[0] * kv * (1 - c), v[1] * c + kxv[1] * s + k[1] * kv * (1 - c),
          v[2] * c + kxv[2] * s + k[2] * kv * (1 - c)};
}

double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

}  // namespace

const char* DefocusPsfName(DefocusPsf psf) { return psf == DefocusPsf::kDisc ? "disc" : "gaussian"; }

DefocusPsf ParseDefocusPsf(const std::string& text, const std::string& option) {
  if (text == "disc") return DefocusPsf::kDisc;
  if (text == "gaussian") return DefocusPsf::kGaussian;
  throw InputError(option + ": expected 'disc' or 'gaussian', got '" + text + "'");
}

void ValidateSceneMixingOptions(const SceneMixingOptions& o, int bits, bool vgroove, bool per_pixel_colour) {
  namespace Q = scene_quantity;
  Require(std::isfinite(o.defocus_px) && o.defocus_px >= 0 && o.defocus_px <= 16, Q::kDefocus,
          "a radius in [0, 16] px (0 = in focus)", o.defocus_px);
  Require(o.jpeg_quality >= 0 && o.jpeg_quality <= 100, Q::kJpegQuality, "a quality in 1..100 (0 = no JPEG)",
          o.jpeg_quality);
  Require(o.jpeg_quality == 0 || bits == 8, Q::kJpegQuality, "0 with a 16-bit image (JPEG holds 8 bits)",
          o.jpeg_quality);
  Require(std::isfinite(o.specimen_tilt_deg) && std::abs(o.specimen_tilt_deg) <= 10, Q::kSpecimenTilt,
          "a tilt in [-10, 10] deg", o.specimen_tilt_deg);
  Require(std::isfinite(o.specimen_tilt_direction_deg) && std::abs(o.specimen_tilt_direction_deg) <= 360,
          Q::kSpecimenTiltDirection, "a direction in [-360, 360] deg", o.specimen_tilt_direction_deg);
  Require(o.specimen_tilt_deg == 0 || (vgroove && !per_pixel_colour), Q::kSpecimenTilt,
          "0 with the grain model, a D0 gradient or a tilt ramp (a turned specimen is rendered for vgroove "
          "scenes of one colour per grain)",
          o.specimen_tilt_deg);
}

double SceneMixingBytes(const SceneMixingOptions& o, int width, int height) {
  const double n = static_cast<double>(PixelCount(width, height));
  double bytes = 0;
  if (o.defocus_px > 0) bytes = std::max(bytes, n * 3 * 4 * 3.0);   // radiance, blurred, half-filtered
  if (o.bayer) bytes = std::max(bytes, n * 3 * 8 * 2.0);           // linear planes and the demosaiced copy
  if (o.jpeg_quality > 0) bytes = std::max(bytes, n * 3 * 3.0);     // the raster, the file, the decoded raster
  return bytes;
}

// ---- 1. Defocus ------------------------------------------------------------

DefocusKernel MakeDefocusKernel(DefocusPsf psf, double r_px) {
  FILMCOLOR_CHECK(r_px > 0);
  DefocusKernel k;
  if (psf == DefocusPsf::kGaussian) {
    // Each tap the Gaussian integrated over its pixel, to |k| ≤ ⌈4σ⌉.
    k.radius = static_cast<int>(std::ceil(4 * r_px));
    std::vector<double> w(static_cast<std::size_t>(2 * k.radius + 1));
    double sum = 0;
    for (int j = -k.radius; j <= k.radius; ++j)
      sum += w[static_cast<std::size_t>(j + k.radius)] = NormalCdf((j + 0.5) / r_px) - NormalCdf((j - 0.5) / r_px);
    for (double& v : w) v /= sum;
    k.taps.resize(w.size() * w.size());
    for (std::size_t y = 0; y < w.size(); ++y)
      for (std::size_t x = 0; x < w.size(); ++x) k.taps[y * w.size() + x] = w[y] * w[x];
    return k;
  }
  // Pillbox: the area of each pixel inside the disc of radius r about the
  // centre pixel's centre, by 16 × 16 sub-samples; a pixel at offset R is
  // reached while R − ½ < r.
  constexpr int kSub = 16;
  k.radius = std::max(0, static_cast<int>(std::ceil(r_px + 0.5)) - 1);
  const int side = 2 * k.radius + 1;
  k.taps.assign(static_cast<std::size_t>(side) * static_cast<std::size_t>(side), 0.0);
  double sum = 0;
  for (int dy = -k.radius; dy <= k.radius; ++dy)
    for (int dx = -k.radius; dx <= k.radius; ++dx) {
      int inside = 0;
      for (int sy = 0; sy < kSub; ++sy)
        for (int sx = 0; sx < kSub; ++sx) {
          const double px = dx - 0.5 + (sx + 0.5) / kSub, py = dy - 0.5 + (sy + 0.5) / kSub;
          inside += px * px + py * py <= r_px * r_px ? 1 : 0;
        }
      const double w = static_cast<double>(inside) / (kSub * kSub);
      k.taps[Index(dx + k.radius, dy + k.radius, side)] = w;
      sum += w;
    }
  if (!(sum > 0)) {  // a disc smaller than every sub-sample spacing: the identity
    k.taps[Index(k.radius, k.radius, side)] = 1;
    sum = 1;
  }
  for (double& v : k.taps) v /= sum;
  return k;
}

std::vector<float> DefocusRadiance(const DefocusKernel& kernel, int width, int height, const std::vector<float>& xyz) {
  FILMCOLOR_CHECK_EQ(xyz.size(), 3 * PixelCount(width, height));
  std::vector<float> out(xyz.size());
  const int R = kernel.radius;
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      double acc[3] = {0, 0, 0};
      for (int dy = -R; dy <= R; ++dy) {
        const int yy = std::clamp(y + dy, 0, height - 1);
        for (int dx = -R; dx <= R; ++dx) {
          const double w = kernel.At(dx, dy);
          if (w == 0) continue;
          const std::size_t j = 3 * Index(std::clamp(x + dx, 0, width - 1), yy, width);
          for (int c = 0; c < 3; ++c) acc[c] += w * static_cast<double>(xyz[j + static_cast<std::size_t>(c)]);
        }
      }
      const std::size_t i = 3 * Index(x, y, width);
      for (int c = 0; c < 3; ++c) out[i + static_cast<std::size_t>(c)] = static_cast<float>(acc[c]);
    }
  return out;
}

// ---- 2. Bayer demosaicing ----------------------------------------------------

void BayerMosaicDemosaic(int width, int height, std::vector<Vec3>& linear) {
  FILMCOLOR_CHECK(width >= 2 && height >= 2);
  FILMCOLOR_CHECK_EQ(linear.size(), PixelCount(width, height));
  // The mosaic: one count per photosite, ≥ 0.
  std::vector<double> mosaic(linear.size());
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::size_t i = Index(x, y, width);
      for (int c = 0; c < 3; ++c)
        if (BayerSamples(x, y, c)) mosaic[i] = std::max(0.0, linear[i][static_cast<std::size_t>(c)]);
    }
  // Mirror about the outer pixel (−1 → 1, W → W − 2): the phase is kept.
  const auto mirror = [](int v, int n) { return v < 0 ? -v : (v >= n ? 2 * n - 2 - v : v); };
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      Vec3& out = linear[Index(x, y, width)];
      for (int c = 0; c < 3; ++c) {
        if (BayerSamples(x, y, c)) {
          out[static_cast<std::size_t>(c)] = mosaic[Index(x, y, width)];
          continue;
        }
        // Bilinear: the mean of the 3 × 3 neighbours that sample c (2 in
        // line, 4 at the edges or 4 diagonal), summed in pairs so that a
        // uniform field comes back exactly.
        double v[4];
        int count = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if (dx == 0 && dy == 0) continue;
            const int xx = mirror(x + dx, width), yy = mirror(y + dy, height);
            if (BayerSamples(xx, yy, c)) v[count++] = mosaic[Index(xx, yy, width)];
          }
        FILMCOLOR_CHECK(count == 2 || count == 4);
        out[static_cast<std::size_t>(c)] = count == 2 ? (v[0] + v[1]) * 0.5 : ((v[0] + v[1]) + (v[2] + v[3])) * 0.25;
      }
    }
}

// ---- 3. JPEG 4:2:0 -------------------------------------------------------------

void JpegRoundTrip(int quality, RgbImage& image) {
  FILMCOLOR_CHECK_EQ(image.bits, 8);
  ImageRaster raster = MakeRaster(image.width, image.height, 3, SampleType::kUint8);
  for (std::size_t i = 0; i < raster.u8.size(); ++i) raster.u8[i] = static_cast<std::uint8_t>(image.rgb[i]);
  const std::vector<std::uint8_t> file = EncodeJpeg(raster, quality);
  const ImageRaster decoded = DecodeImage(file.data(), file.size(), "the scene's JPEG round trip");
  FILMCOLOR_CHECK(decoded.channels == 3 && decoded.width == image.width && decoded.height == image.height);
  for (std::size_t i = 0; i < decoded.u8.size(); ++i) image.rgb[i] = decoded.u8[i];
}

// ---- 4. Specimen tilt --------------------------------------------------------

SpecimenTilt MakeSpecimenTilt(const SceneMixingOptions& o, const FacetFilmModel& model) {
  SpecimenTilt t;
  t.tilt_rad = DegToRad(o.specimen_tilt_deg);
  t.direction_rad = DegToRad(o.specimen_tilt_direction_deg);
  // The film's real index at the grid wavelength nearest 555 nm.
  const WavelengthGrid& grid = model.grid();
  std::size_t best = 0;
  for (std::size_t i = 0; i < grid.size(); ++i)
    if (std::abs(grid.at(i) - 555.0) < std::abs(grid.at(best) - 555.0)) best = i;
  t.index_ratio = model.config().ambient_index / model.film_index()[best].real();
  return t;
}

namespace {

// The turned macro normal n and facet normal m of a facet of tilt θs.
struct TurnedNormals {
  Vec3 n, m;
};
TurnedNormals Turn(const SpecimenTilt& tilt, double theta_s_rad) {
  const double c = std::cos(tilt.tilt_rad), s = std::sin(tilt.tilt_rad);
  // The turn takes z to the macro normal n = (sin τ cos ψ, sin τ sin ψ, cos τ):
  // about the in-plane axis k = (−sin ψ, cos ψ, 0) by τ.
  const Vec3 k{-std::sin(tilt.direction_rad), std::cos(tilt.direction_rad), 0.0};
  return {Rotate({0, 0, 1}, k, c, s), Rotate({std::sin(theta_s_rad), 0, std::cos(theta_s_rad)}, k, c, s)};
}

}  // namespace

double ViewTiltRad(const SpecimenTilt& tilt, double theta_s_rad) {
  if (!tilt.active()) return theta_s_rad;
  const Vec3 m = Turn(tilt, theta_s_rad).m;
  return std::atan2(m[0], m[2]);
}

SpecimenTiltEquivalent EquivalentGlobals(const SpecimenTilt& tilt, double d0_nm, double alpha,
                                         double facet_length_nm) {
  if (!tilt.active()) return {d0_nm, 1.0, 0.0};
  // A flat facet (θs = 0) is seen at the in-plane tilt τ∥ = atan(tan τ cos ψ)
  // with D = D0: eq. 1 at τ∥ gives D0' = D0 − L tan τ∥.  Its lobe weight is
  // cos^α τ where the model's at τ∥ is cos^α τ∥: the gain that explains
  // the rest is g' = g · cos^α τ∥ / cos^α τ.
  const double in_plane = ViewTiltRad(tilt, 0.0);
  return {MacroThicknessNm(d0_nm, in_plane, facet_length_nm),
          LobeWeight(in_plane, alpha) / LobeWeight(tilt.tilt_rad, alpha), in_plane};
}

FacetAngles TiltedFacetAngles(const SpecimenTilt& tilt, double theta_s_rad) {
  if (!tilt.active()) return {theta_s_rad, theta_s_rad};
  const auto [n, m] = Turn(tilt, theta_s_rad);
  // The lobe's angle: facet normal against the view (and light) axis z.
  const double lobe = std::acos(std::clamp(m[2], -1.0, 1.0));
  // Snell at the flat top (vector form): the ray d = −z, cos i = −d·n,
  // η = n0/n1, t = η d + (η cos i − cos t) n with cos t = √(1 − η² sin² i).
  const double eta = tilt.index_ratio, cos_i = n[2];
  const double cos_t = std::sqrt(std::max(0.0, 1 - eta * eta * (1 - cos_i * cos_i)));
  const double a = eta * cos_i - cos_t;
  const Vec3 t{a * n[0], a * n[1], -eta + a * n[2]};
  // The Airy angle: the refracted ray against the facet's inward normal −m.
  const double airy = std::acos(std::clamp(-Dot(t, m) / std::sqrt(Dot(t, t)), -1.0, 1.0));
  return {airy, lobe};
}

double ColourEquivalentTiltRad(const FacetFilmModel& model, double d0_nm, double alpha, const Vec3& xyz,
                               double centre_rad, double reach_rad, double lo_rad, double hi_rad) {
  const Vec3 target = XyzToLab(xyz, model.white_xyz());
  const auto distance = [&](double theta) {
    const FacetFilmModel::NodeColour node = model.EvaluateNode(d0_nm, theta, alpha);
    return node.negative_thickness ? std::numeric_limits<double>::infinity() : DeltaE2000(target, node.lab);
  };
  const double a = std::max(lo_rad, centre_rad - reach_rad), b = std::min(hi_rad, centre_rad + reach_rad);
  if (!(b > a)) return std::clamp(centre_rad, lo_rad, hi_rad);
  // Scan at 0.1°, then golden-section search about the best sample.
  const double step = DegToRad(0.1);
  double best = a, best_d = distance(a);
  for (double th = a + step;; th += step) {
    const double x = std::min(th, b), d = distance(x);
    if (d < best_d) best = x, best_d = d;
    if (x >= b) break;
  }
  double lo = std::max(a, best - step), hi = std::min(b, best + step);
  const double inv_phi = (std::sqrt(5.0) - 1) / 2;
  double x1 = hi - inv_phi * (hi - lo), x2 = lo + inv_phi * (hi - lo);
  double f1 = distance(x1), f2 = distance(x2);
  while (hi - lo > DegToRad(1e-4)) {
    if (f1 <= f2) {
      hi = x2, x2 = x1, f2 = f1;
      x1 = hi - inv_phi * (hi - lo), f1 = distance(x1);
    } else {
      lo = x1, x1 = x2, f1 = f2;
      x2 = lo + inv_phi * (hi - lo), f2 = distance(x2);
    }
  }
  const double golden = 0.5 * (lo + hi);
  return distance(golden) <= best_d ? golden : best;
}

SpecimenTiltEquivalent RecordSpecimenTiltTruth(const FacetFilmModel& model, const SpecimenTilt& tilt, double d0_nm,
                                               double alpha, const std::vector<Vec3>& grain_xyz,
                                               const std::vector<double>& grain_theta_rad,
                                               const std::vector<std::int32_t>& grain_id,
                                               std::vector<float>& theta_m_deg,
                                               std::vector<float>& specimen_theta_m_deg) {
  FILMCOLOR_CHECK_EQ(grain_xyz.size(), grain_theta_rad.size());
  FILMCOLOR_CHECK_EQ(theta_m_deg.size(), grain_id.size());
  const double L = model.config().facet_length_nm;
  const SpecimenTiltEquivalent eq = EquivalentGlobals(tilt, d0_nm, alpha, L);
  // The model's column at D0': inside the escape cutoff, D = D0' + L tan θm ≥ 0.
  const double hi = std::nextafter(model.cutoff_rad(), 0.0);
  const double lo = L > 0 ? std::max(-hi, FacetTiltRad(0.0, eq.d0_nm, L)) : -hi;
  std::vector<double> equivalent(grain_xyz.size());
#pragma omp parallel for schedule(dynamic, 16)
  for (long long kl = 0; kl < static_cast<long long>(grain_xyz.size()); ++kl) {
    const std::size_t k = static_cast<std::size_t>(kl);
    // The colour as invert would see it at g' (XYZ × g'/g), near the view tilt.
    const Vec3 seen{grain_xyz[k][0] * eq.gain_factor, grain_xyz[k][1] * eq.gain_factor,
                    grain_xyz[k][2] * eq.gain_factor};
    equivalent[k] = ColourEquivalentTiltRad(model, eq.d0_nm, alpha, seen, ViewTiltRad(tilt, grain_theta_rad[k]),
                                            DegToRad(1.0), lo, hi);
  }
  specimen_theta_m_deg.resize(grain_id.size());
  for (std::size_t i = 0; i < grain_id.size(); ++i) {
    const std::size_t k = static_cast<std::size_t>(grain_id[i]);
    theta_m_deg[i] = static_cast<float>(RadToDeg(equivalent[k]));
    specimen_theta_m_deg[i] = static_cast<float>(RadToDeg(grain_theta_rad[k]));
  }
  return eq;
}

void TiltSpecimenHeights(const SceneMixingOptions& o, int width, int height, double pixel_size_nm,
                         std::vector<double>& h_nm) {
  if (o.specimen_tilt_deg == 0) return;
  FILMCOLOR_CHECK_EQ(h_nm.size(), PixelCount(width, height));
  // The macro normal leans towards ψ, so the surface falls along ψ:
  // h − p tan τ · u, u the signed distance (px) along ψ from the centre.
  const double slope = pixel_size_nm * std::tan(DegToRad(o.specimen_tilt_deg));
  const double psi = DegToRad(o.specimen_tilt_direction_deg);
  const double cx = std::cos(psi), cy = std::sin(psi);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const double u = (x + 0.5 - 0.5 * width) * cx + (y + 0.5 - 0.5 * height) * cy;
      h_nm[Index(x, y, width)] -= slope * u;
    }
}

// ---- Mixed pixels ------------------------------------------------------------------

std::vector<std::uint8_t> MixedPixels(const SceneMixingOptions& o, const DefocusKernel& kernel, int width, int height,
                                      const std::vector<std::int32_t>& grain_id,
                                      const std::vector<std::uint8_t>& mask) {
  const std::size_t n = PixelCount(width, height);
  std::vector<std::uint8_t> mixed(n, 0);
  // A pixel's source: its grain, or the truth's dust / boundary / shadow
  // (mask codes 7 and 1; saturation happens in the camera and is no source).
  const auto source = [&](int x, int y) -> std::int64_t {
    const std::size_t i = Index(std::clamp(x, 0, width - 1), std::clamp(y, 0, height - 1), width);
    return mask[i] == 7 || mask[i] == 1 ? -1 - static_cast<std::int64_t>(mask[i]) : grain_id[i];
  };
  double largest = 0;
  for (double w : kernel.taps) largest = std::max(largest, w);
  const auto other_within = [&](int x, int y, int reach, const DefocusKernel* taps) {
    const std::int64_t own = source(x, y);
    for (int dy = -reach; dy <= reach; ++dy)
      for (int dx = -reach; dx <= reach; ++dx) {
        if (taps && taps->At(dx, dy) < kMixingTapFraction * largest) continue;
        if (source(x + dx, y + dy) != own) return true;
      }
    return false;
  };
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      std::uint8_t bits = 0;
      if (o.defocus_px > 0 && other_within(x, y, kernel.radius, &kernel)) bits |= kMixedDefocus;
      if (o.bayer && other_within(x, y, 1, nullptr)) bits |= kMixedDemosaic;
      if (o.jpeg_quality > 0 && other_within(x, y, 2, nullptr)) bits |= kMixedJpeg;
      mixed[Index(x, y, width)] = bits;
    }
  return mixed;
}

}  // namespace filmcolor
