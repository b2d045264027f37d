#include "common/colour/colour.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/core/errors.h"

namespace filmcolor {
namespace {
// CIE constants as exact rationals (CIE 015:2018 §8.2.1).
constexpr double kDelta = 6.0 / 29.0;
constexpr double kEpsilon = kDelta * kDelta * kDelta;  // (6/29)^3
constexpr double kSlope = 841.0 / 108.0;                // (29/6)^2 / 3
constexpr double kOffset = 4.0 / 29.0;

double CieLabFInverse(double f) {
  return f > kDelta ? f * f * f : (f - kOffset) / kSlope;
}

Mat3 ComputeSrgbNpm() {
  // Normalised primary matrix (SMPTE RP 177-1993 §3.3): columns are the
  // primaries' XYZ (Y = 1) scaled so that RGB = (1,1,1) maps to the white.
  const double xy[3][2] = {{0.64, 0.33}, {0.30, 0.60}, {0.15, 0.06}};
  Mat3 p{};
  for (int c = 0; c < 3; ++c) {
    const double x = xy[c][0], y = xy[c][1];
    p[0][c] = x / y;
    p[1][c] = 1.0;
    p[2][c] = (1.0 - x - y) / y;
  }
  const Vec3 w = XyToXyz(0.3127, 0.3290, 1.0);
  const Vec3 s = Multiply(Inverse(p), w);
  Mat3 m{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m[r][c] = p[r][c] * s[c];
  return m;
}
}  // namespace

double CieLabF(double t) { return t > kEpsilon ? std::cbrt(t) : kSlope * t + kOffset; }

ScalableXyz PrepareScalableXyz(const Vec3& xyz, const Vec3& white) {
  ScalableXyz s;
  for (int c = 0; c < 3; ++c) {
    s.t[c] = xyz[c] / white[c];
    s.cbrt_t[c] = std::cbrt(s.t[c]);
  }
  return s;
}

Vec3 ScaledXyzToLab(const ScalableXyz& s, double w, double cbrt_w) {
  Vec3 f;
  for (int c = 0; c < 3; ++c) {
    const double wt = w * s.t[c];
    f[c] = wt > kEpsilon ? cbrt_w * s.cbrt_t[c] : kSlope * wt + kOffset;
  }
  return {116.0 * f[1] - 16.0, 500.0 * (f[0] - f[1]), 200.0 * (f[1] - f[2])};
}

Vec3 XyzToLab(const Vec3& xyz, const Vec3& white) {
  const double fx = CieLabF(xyz[0] / white[0]);
  const double fy = CieLabF(xyz[1] / white[1]);
  const double fz = CieLabF(xyz[2] / white[2]);
  return {116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)};
}

Vec3 LabToXyz(const Vec3& lab, const Vec3& white) {
  const double fy = (lab[0] + 16.0) / 116.0;
  const double fx = fy + lab[1] / 500.0;
  const double fz = fy - lab[2] / 200.0;
  return {white[0] * CieLabFInverse(fx), white[1] * CieLabFInverse(fy), white[2] * CieLabFInverse(fz)};
}

std::array<double, 2> XyzToXy(const Vec3& xyz) {
  const double s = xyz[0] + xyz[1] + xyz[2];
  if (s == 0) return {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
  return {xyz[0] / s, xyz[1] / s};
}

Vec3 XyToXyz(double x, double y, double Y) {
  FILMCOLOR_CHECK(y > 0);
  return {x * Y / y, Y, (1.0 - x - y) * Y / y};
}

double SrgbEncode(double linear) {
  return linear <= 0.0031308 ? 12.92 * linear : 1.055 * std::pow(linear, 1.0 / 2.4) - 0.055;
}

double SrgbDecode(double signal) {
  return signal <= 0.04045 ? signal / 12.92 : std::pow((signal + 0.055) / 1.055, 2.4);
}

double SrgbDecode8(std::uint8_t code) { return SrgbDecode(code / 255.0); }
double SrgbDecode16(std::uint16_t code) { return SrgbDecode(code / 65535.0); }

std::uint8_t SrgbEncode8(double linear) {
  const double v = SrgbEncode(std::clamp(linear, 0.0, 1.0));
  return static_cast<std::uint8_t>(std::lround(v * 255.0));
}

std::uint16_t SrgbEncode16(double linear) {
  const double v = SrgbEncode(std::clamp(linear, 0.0, 1.0));
  return static_cast<std::uint16_t>(std::lround(v * 65535.0));
}

Vec3 Multiply(const Mat3& m, const Vec3& v) {
  return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2], m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
          m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
}

Mat3 Inverse(const Mat3& m) {
  const double a = m[0][0], b = m[0][1], c = m[0][2];
  const double d = m[1][0], e = m[1][1], f = m[1][2];
  const double g = m[2][0], h = m[2][1], i = m[2][2];
  const double A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
  const double det = a * A + b * B + c * C;
  FILMCOLOR_CHECK(det != 0);
  const double s = 1.0 / det;
  return Mat3{{{A * s, -(b * i - c * h) * s, (b * f - c * e) * s},
               {B * s, (a * i - c * g) * s, -(a * f - c * d) * s},
               {C * s, -(a * h - b * g) * s, (a * e - b * d) * s}}};
}

const Mat3& LinearSrgbToXyzMatrix() {
  static const Mat3 m = ComputeSrgbNpm();
  return m;
}

const Mat3& XyzToLinearSrgbMatrix() {
  static const Mat3 m = Inverse(LinearSrgbToXyzMatrix());
  return m;
}

Vec3 SrgbWhiteXyz() { return XyToXyz(0.3127, 0.3290, 100.0); }

}  // namespace filmcolor
