// The camera model (docs/model.md §3): from a pixel's code values to XYZ and
// back, for the sRGB default and for a characterised camera.
//
//   V_c        = code_c / (2^bits − 1)                          c = R, G, B
//   linear_c   = curve_c(V_c)        sRGB (IEC 61966-2-1), V^γ, or a 1-D LUT
//   balanced_c = gain_c · linear_c   per-channel white-balance gains
//   XYZ_image  = M · balanced + N · (√(R·G), √(G·B), √(R·B))   (Y = 1 for white)
//
// M is the 3×3 matrix from balanced linear camera RGB to XYZ; N is the
// optional degree-2 root-polynomial correction of Finlayson, Mackiewicz &
// Hurlbert, IEEE Trans. Image Process. 24, 1460–1470 (2015), eq. 7: every term
// is of degree one in the RGB (k·ρ gives k·XYZ), so the correction keeps the
// exposure invariance that a plain polynomial loses.  The sRGB default is the
// profile with curve sRGB, gains 1, M = the sRGB normalised primary matrix
// (colour.h LinearSrgbToXyzMatrix) and no N.
//
// The inverse, for rendering (lutgen scene --camera): XYZ_image → balanced
// (M⁻¹, or Newton's method with N) → linear_c = balanced_c / gain_c →
// V_c = curve_c⁻¹(linear_c).
//
// Domains: V on [0, 1] (values above 1 continue the curve: sRGB and gamma by
// their formula, a LUT by its last segment), linear and balanced RGB ≥ 0,
// XYZ_image on the 0–1 scale (Y = 1 for the white the profile was made for).
// Standard library only, like the rest of common/colour; the file format is
// common/io/camera_profile_io.h.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/colour/colour.h"

namespace filmcolor {

// The linearisation of each channel's signal V.
enum class ToneCurve {
  kSrgb,   // IEC 61966-2-1 decoding (colour.h SrgbDecode)
  kGamma,  // linear = V^γ
  kLut,    // linear interpolation in a per-channel table over V = 0..1
};
const char* ToneCurveName(ToneCurve curve);  // "srgb", "gamma", "lut"

struct CameraProfile {
  ToneCurve curve = ToneCurve::kSrgb;
  double gamma = 2.2;  // kGamma: the exponent γ, (0, 10]
  // kLut: per channel R, G, B, entry k is the linear value at V = k / (n − 1);
  // n ≥ 2 entries, finite, ≥ 0, non-decreasing (monotone), last entry > 0.
  std::array<std::vector<double>, 3> lut;
  // White-balance gains (R, G, B), finite > 0; balanced = gain · linear.
  Vec3 gains{1.0, 1.0, 1.0};
  // Balanced linear RGB → XYZ_image (Y = 1 for white), invertible.
  Mat3 matrix = LinearSrgbToXyzMatrix();
  // The root-polynomial terms' matrix N (columns √(RG), √(GB), √(RB)); unset:
  // a plain 3×3 profile.
  std::optional<Mat3> root_polynomial;
  std::string illuminant = "D65";  // the only one accepted (no chromatic adaptation is implemented)
  // The file's "provenance" object as JSON text (common/io reads and writes
  // it; empty: none).
  std::string provenance_json;
  // Where the profile came from, for the outputs' records: "builtin:srgb" or
  // "file:PATH"; the text it was read from (empty for the built-in) and the
  // FNV-1a 64-bit hash of that text (common/core/text.h Fnv1a64Hex).
  std::string source_id = "builtin:srgb", source_text, source_hash;
};

// The sRGB default (docs/model.md §3).
CameraProfile SrgbCameraProfile();

// Whether `p` is the sRGB default model (curve, gains, matrix, no N; the
// provenance fields are not compared).
bool IsSrgbCameraModel(const CameraProfile& p);

// What a profile may hold (docs/file-formats.md, "Camera profiles"): bounds
// that keep every colour it gives finite and of sensible size, so that a
// profile of finite but absurd numbers is refused instead of giving NaN
// colour differences.
inline constexpr double kMinProfileGain = 0.01, kMaxProfileGain = 100;
// A LUT's linear values (1 = full scale) and its length (one entry per 16-bit code at most).
inline constexpr double kMaxProfileLutValue = 10;
inline constexpr std::size_t kMaxProfileLutEntries = 65536;
// |entry| of M and N, and M's condition number (∞-norm: ‖M‖·‖M⁻¹‖).
inline constexpr double kMaxProfileMatrixEntry = 1000;
inline constexpr double kMaxProfileMatrixCondition = 1e6;
// White (signal 1 in every channel) must map to 0.01 <= Y <= 100 and 0 < X, Z <= 100.
inline constexpr double kMinProfileWhiteY = 0.01, kMaxProfileWhiteXyz = 100;

// Throws QuantityError (quantity "camera profile") naming the first field that
// is wrong: a curve parameter, a LUT that is short, non-finite, negative or
// decreasing (naming the channel and entry), a gain, a non-finite or singular
// matrix, a non-finite N, an illuminant other than D65, and anything outside
// the bounds above.
void ValidateCameraProfile(const CameraProfile& p);

// linear_c = curve_c(V) for channel c (0 = R, 1 = G, 2 = B); V ≥ 0.
double SignalToLinear(const CameraProfile& p, int channel, double signal);
// The inverse: the V with curve_c(V) = linear (linear ≥ 0; a flat stretch of a
// LUT gives its lowest V).
double LinearToSignal(const CameraProfile& p, int channel, double linear);

// XYZ_image = M · balanced + N · roots(balanced); negative products give a
// zero root term.
Vec3 BalancedToXyz(const CameraProfile& p, const Vec3& balanced);
// The inverse: M⁻¹ · xyz without N; with N, Newton's method from M⁻¹ · xyz
// (at most 50 steps, to |residual| ≤ 1e-13 · (1 + |xyz|)).  `converged` (if
// given) says whether it got there.
Vec3 XyzToBalanced(const CameraProfile& p, const Vec3& xyz_image, bool* converged = nullptr);

// The whole forward model for signals V (not codes): XYZ_image.
Vec3 SignalToXyz(const CameraProfile& p, const Vec3& signal);

// A dark frame and a flat field applied in linear camera space, before the
// white-balance gains and the matrix (invert --flat-field, --dark-frame):
//
//   corrected_c = (linear_c − dark_c) / flat_c      balanced_c = gain_c · corrected_c
//
// dark_c the dark frame's linear value at the pixel, flat_c the flat field's
// (flat − dark) there over its reference level (invert/flat_field.h).  The
// identity (dark 0, flat 1) leaves every number as it was.
struct LinearCorrection {
  Vec3 dark{0.0, 0.0, 0.0};
  Vec3 flat{1.0, 1.0, 1.0};  // > 0
  bool identity() const { return dark == Vec3{0.0, 0.0, 0.0} && flat == Vec3{1.0, 1.0, 1.0}; }
};

// A profile prepared for one full scale: per channel the balanced value
// gain_c · curve_c(code / max_code) of every code, then M (and N).  The sRGB
// default gives bit for bit the numbers of the sRGB decode tables of
// invert/camera.cpp before profiles existed: code / 255.0 and code / 65535.0,
// for other full scales code · (1 / max_code).
class CameraDecoder {
 public:
  CameraDecoder(const CameraProfile& p, int max_code);
  int max_code() const { return max_code_; }
  Vec3 Balanced(std::uint16_t r, std::uint16_t g, std::uint16_t b) const {
    return {table_[0][r], table_[1][g], table_[2][b]};
  }
  // XYZ_image of one pixel; codes must be ≤ max_code (unchecked: this runs in
  // OpenMP loops).
  Vec3 Xyz(std::uint16_t r, std::uint16_t g, std::uint16_t b) const;
  // The same at fractional codes (each channel's decode interpolated
  // linearly between the neighbouring codes, clamped to [0, max_code]):
  // the joint fit's noise-bias estimate adds noise to the codes.
  Vec3 XyzAt(double r, double g, double b) const;
  // The same two through a dark frame and flat field (LinearCorrection):
  // balanced_c = gain_c · (curve_c(V_c) − dark_c) / flat_c.  With the
  // identity correction, bit for bit the values above.
  Vec3 Xyz(std::uint16_t r, std::uint16_t g, std::uint16_t b, const LinearCorrection& k) const;
  Vec3 XyzAt(double r, double g, double b, const LinearCorrection& k) const;

 private:
  Vec3 BalancedAt(double r, double g, double b) const;  // each channel interpolated between codes
  Vec3 BalancedToXyzImage(const Vec3& balanced) const;
  Vec3 Corrected(const Vec3& balanced, const LinearCorrection& k) const;
  int max_code_;
  Vec3 gains_;
  Mat3 matrix_;
  std::optional<Mat3> root_;
  std::array<std::vector<double>, 3> table_;
};

// The inverse model prepared for rendering (lutgen scene --camera): M⁻¹ once.
// For the sRGB default, Linear() is bit for bit XyzToLinearSrgbMatrix() ·
// xyz_image and Signal() is SrgbEncode.
class CameraEncoder {
 public:
  explicit CameraEncoder(const CameraProfile& p);
  // Linear camera RGB before the gains (balanced / gain_c) of XYZ_image;
  // negative where the colour is outside the camera's gamut.  `converged`
  // as XyzToBalanced's.
  Vec3 Linear(const Vec3& xyz_image, bool* converged = nullptr) const;
  // The signal V of a linear value (clipped to ≥ 0 first).
  double Signal(int channel, double linear) const;
  // The signal V the sensor records for a corrected linear value under a
  // dark frame and flat field: curve⁻¹(flat_c · linear + dark_c).
  double Signal(int channel, double linear, const LinearCorrection& k) const;

 private:
  CameraProfile profile_;
  Mat3 inverse_;
};

// The three root-polynomial terms (√(R·G), √(G·B), √(R·B)) of balanced RGB
// (Finlayson et al. 2015, eq. 7); a negative product gives 0.
Vec3 RootPolynomialTerms(const Vec3& rgb);

}  // namespace filmcolor
