#include "lutgen/scene_flat.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "common/core/errors.h"
#include "common/core/text.h"

namespace filmcolor {
namespace {

// Noise streams of the correcting frames, apart from scene.cpp's.
constexpr std::uint64_t kFlatNoiseStream = 0x666c617400000011ull;
constexpr std::uint64_t kDarkNoiseStream = 0x6461726b00000012ull;
std::uint64_t FrameKey(std::uint64_t seed, std::uint64_t stream) { return SplitMix64(seed ^ SplitMix64(stream)); }

void Check(bool ok, const char* quantity, const std::string& expected, double got) {
  if (!ok) throw QuantityError(quantity, "expected " + expected + ", got " + FormatNumber(got, 6));
}

// r² about the optical axis (px²).
double RadiusSquared(const SceneOptions& o, std::size_t i) {
  const int W = o.width, H = o.height;
  const double dx = static_cast<double>(i % static_cast<std::size_t>(W)) + 0.5 - o.vignetting_x * W;
  const double dy = static_cast<double>(i / static_cast<std::size_t>(W)) + 0.5 - o.vignetting_y * H;
  return dx * dx + dy * dy;
}

double CornerRadius2(const SceneOptions& o) {
  return 0.25 * (static_cast<double>(o.width) * o.width + static_cast<double>(o.height) * o.height);
}

}  // namespace

void ValidateCameraShadingOptions(const SceneOptions& o) {
  namespace Q = scene_quantity;
  for (double v : o.vignetting_rgb)
    Check(v >= 0 && v <= 0.9, Q::kVignettingRgb, "each channel's fall-off in [0, 0.9]", v);
  const double quarter = 0.25 * (o.bits == 16 ? 65535.0 : 255.0);
  Check(o.dark_level_dn >= 0 && o.dark_level_dn <= quarter, Q::kDarkLevel,
        "a level in [0, " + FormatNumber(quarter) + "] codes", o.dark_level_dn);
  Check(std::abs(o.dark_gradient_dn) <= quarter && o.dark_level_dn - 0.5 * std::abs(o.dark_gradient_dn) >= 0,
        Q::kDarkGradient, "a rise of at most " + FormatNumber(quarter) + " codes that keeps the level >= 0",
        o.dark_gradient_dn);
  Check(o.flat_level > 0 && o.flat_level <= 1, Q::kFlatLevel, "a linear level in (0, 1]", o.flat_level);
}

double RadianceVignetting(const SceneOptions& o, std::size_t i) {
  // (The operations in the order scene.cpp had them: the same bits.)
  return std::max(0.0, 1.0 - o.vignetting * RadiusSquared(o, i) / CornerRadius2(o));
}

CameraShading::CameraShading(const SceneOptions& o, const CameraProfile& camera)
    : o_(o), camera_(camera), r_corner2_(CornerRadius2(o)) {
  active_ = o.vignetting_rgb != Vec3{0.0, 0.0, 0.0} || o.dark_level_dn != 0 || o.dark_gradient_dn != 0;
}

Vec3 CameraShading::Dark(std::size_t i) const {
  if (o_.dark_level_dn == 0 && o_.dark_gradient_dn == 0) return {0.0, 0.0, 0.0};
  const double full = o_.bits == 16 ? 65535.0 : 255.0;
  const double x_hat = (static_cast<double>(i % static_cast<std::size_t>(o_.width)) + 0.5) / o_.width - 0.5;
  const double codes = o_.dark_level_dn + o_.dark_gradient_dn * x_hat;
  Vec3 out;
  for (int c = 0; c < 3; ++c) out[static_cast<std::size_t>(c)] = SignalToLinear(camera_, c, codes / full);
  return out;
}

Vec3 CameraShading::Apply(std::size_t i, const Vec3& linear) const {
  const double rr = RadiusSquared(o_, i) / r_corner2_;
  const Vec3 dark = Dark(i);
  Vec3 out;
  for (std::size_t c = 0; c < 3; ++c)
    out[c] = std::max(0.0, linear[c]) * std::max(0.0, 1.0 - o_.vignetting_rgb[c] * rr) + dark[c];
  return out;
}

void RenderFlatFrames(const SceneOptions& o, const Vec3& white, Scene& scene) {
  if (!o.flat_frames) return;
  const std::size_t n = PixelCount(o.width, o.height);
  const CameraEncoder encoder(o.camera);
  const CameraShading shading(o, o.camera);
  // The perfect diffuser at Y_image = flat_level.
  const double scale = o.flat_level / white[1];
  const Vec3 diffuser = encoder.Linear({white[0] * scale, white[1] * scale, white[2] * scale});
  const std::uint64_t flat_key = FrameKey(o.seed, kFlatNoiseStream), dark_key = FrameKey(o.seed, kDarkNoiseStream);
  for (RgbImage* im : {&scene.flat_frame, &scene.dark_frame}) {
    im->width = o.width;
    im->height = o.height;
    im->bits = o.bits;
    im->rgb.assign(3 * n, 0);
  }
  const int max_code = scene.flat_frame.max_code();
  const auto code_of = [&](int c, double linear, std::uint64_t key, std::size_t i) {
    double code = encoder.Signal(c, linear) * max_code;
    if (o.noise_dn > 0) code += o.noise_dn * CounterNormal(key, 3 * static_cast<std::uint64_t>(i) + static_cast<std::uint64_t>(c));
    return static_cast<std::uint16_t>(std::clamp(std::round(code), 0.0, static_cast<double>(max_code)));
  };
#pragma omp parallel for schedule(static)
  for (long long il = 0; il < static_cast<long long>(n); ++il) {
    const std::size_t i = static_cast<std::size_t>(il);
    const double radiance = o.vignetting > 0 ? RadianceVignetting(o, i) : 1.0;
    const Vec3 lit = shading.Apply(i, {diffuser[0] * radiance, diffuser[1] * radiance, diffuser[2] * radiance});
    const Vec3 dark = shading.Dark(i);
    for (int c = 0; c < 3; ++c) {
      scene.flat_frame.rgb[3 * i + static_cast<std::size_t>(c)] = code_of(c, lit[static_cast<std::size_t>(c)], flat_key, i);
      scene.dark_frame.rgb[3 * i + static_cast<std::size_t>(c)] = code_of(c, dark[static_cast<std::size_t>(c)], dark_key, i);
    }
  }
}

}  // namespace filmcolor
