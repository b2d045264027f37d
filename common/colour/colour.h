// Colorimetry: XYZ ↔ CIELAB, XYZ → xy, sRGB (IEC 61966-2-1) encoding and the
// sRGB ↔ XYZ matrices derived from the primaries.
//
// Domains and ranges: XYZ on the 0–100 scale (Y = 100 for the reference
// white); L* on 0–100; a*, b* unbounded (roughly ±128 for real surfaces);
// sRGB signals and linear sRGB on 0–1.
#pragma once

#include <array>
#include <cstdint>

namespace filmcolor {

using Vec3 = std::array<double, 3>;
using Mat3 = std::array<std::array<double, 3>, 3>;

// CIE 1976 L*a*b* (CIE 015:2018 eq. 8.1–8.5) relative to `white` (0–100 XYZ).
// f(t) = t^(1/3) for t > (6/29)^3, else t·841/108 + 4/29.
// Worked value: XYZ (20.654008, 12.197225, 5.136952) with white
// D65 (x, y) = (0.3127, 0.3290) gives Lab (41.5278752, 52.6385830, 26.9231792).
Vec3 XyzToLab(const Vec3& xyz, const Vec3& white);
// Inverse of XyzToLab.
Vec3 LabToXyz(const Vec3& lab, const Vec3& white);
// The CIE f(t) of XyzToLab.
double CieLabF(double t);

// XYZ whose scale w changes often (a lobe weight, an exposure gain): above
// (6/29)³, f(w·t) = w^(1/3)·t^(1/3) (CIE 015:2018 eq. 8.4 is separable), so the
// cube roots of t = XYZ/white are taken once and Lab(w·XYZ) costs one
// cbrt(w).  ScaledXyzToLab(PrepareScalableXyz(xyz, white), w, cbrt(w)) equals
// XyzToLab(w·xyz, white) to ~1e-13.
struct ScalableXyz {
  Vec3 t{}, cbrt_t{};  // XYZ/white and its cube roots
};
ScalableXyz PrepareScalableXyz(const Vec3& xyz, const Vec3& white);
Vec3 ScaledXyzToLab(const ScalableXyz& s, double w, double cbrt_w);

// Chromaticity (x, y) = (X, Y) / (X + Y + Z); (NaN, NaN) for X + Y + Z = 0.
std::array<double, 2> XyzToXy(const Vec3& xyz);
// XYZ with the given Y from chromaticity (x, y); y must be > 0.
Vec3 XyToXyz(double x, double y, double Y);

// sRGB transfer function (IEC 61966-2-1:1999): encode linear L (0–1) to the
// signal V: V = 12.92 L for L ≤ 0.0031308, else 1.055 L^(1/2.4) − 0.055.
double SrgbEncode(double linear);
// Decode V to linear: V/12.92 for V ≤ 0.04045, else ((V + 0.055)/1.055)^2.4.
double SrgbDecode(double signal);
// 8- and 16-bit code values: decode from code/255 or code/65535; encode
// rounds to the nearest code after clamping to 0–1.
double SrgbDecode8(std::uint8_t code);
double SrgbDecode16(std::uint16_t code);
std::uint8_t SrgbEncode8(double linear);
std::uint16_t SrgbEncode16(double linear);

// The normalised primary matrix (SMPTE RP 177) of sRGB: linear RGB (0–1) to
// XYZ (0–1, white Y = 1) from the primaries R (0.64, 0.33), G (0.30, 0.60),
// B (0.15, 0.06) and white D65 (0.3127, 0.3290), computed in double precision.
const Mat3& LinearSrgbToXyzMatrix();
const Mat3& XyzToLinearSrgbMatrix();
Vec3 Multiply(const Mat3& m, const Vec3& v);
Mat3 Inverse(const Mat3& m);

// The D65 white of the sRGB definition, (0.3127, 0.3290) with Y = 100.
Vec3 SrgbWhiteXyz();

// Squared CIE 1976 colour difference ΔE*ab² (what a kd-tree over Lab returns).
inline double DeltaE76Sq(const Vec3& a, const Vec3& b) {
  const double dL = a[0] - b[0], da = a[1] - b[1], db = a[2] - b[2];
  return dL * dL + da * da + db * db;
}

}  // namespace filmcolor
