#include "common/colour/camera_profile.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/core/errors.h"

namespace filmcolor {
namespace {

constexpr char kQuantity[] = "camera profile";
constexpr const char* kChannel[3] = {"R", "G", "B"};

[[noreturn]] void Refuse(const std::string& detail) { throw QuantityError(kQuantity, detail); }

std::string Number(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

bool AllFinite(const Mat3& m) {
  for (const auto& row : m)
    for (double v : row)
      if (!std::isfinite(v)) return false;
  return true;
}

double Determinant(const Mat3& m) {
  return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
         m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}

// Linear interpolation in a LUT over V = 0..1, the last segment continued
// above 1 (and the first below 0).
double LutValue(const std::vector<double>& lut, double signal) {
  const double n1 = static_cast<double>(lut.size() - 1);
  const double x = signal * n1;
  const double k = std::clamp(std::floor(x), 0.0, n1 - 1.0);
  const auto i = static_cast<std::size_t>(k);
  const double t = x - k;
  return lut[i] + t * (lut[i + 1] - lut[i]);
}

// The V of a linear value in a monotone LUT: the first segment that reaches
// it, interpolated; above the last entry the last rising segment continued.
double LutInverse(const std::vector<double>& lut, double linear) {
  const std::size_t n = lut.size();
  const double n1 = static_cast<double>(n - 1);
  if (linear <= lut.front()) return 0.0;
  if (linear > lut.back()) {
    std::size_t i = n - 2;
    while (i > 0 && lut[i + 1] <= lut[i]) --i;  // the last rising segment
    if (lut[i + 1] <= lut[i]) return 1.0;
    return (static_cast<double>(i) + (linear - lut[i]) / (lut[i + 1] - lut[i])) / n1;
  }
  // First entry ≥ linear (the LUT is non-decreasing).
  const auto it = std::lower_bound(lut.begin(), lut.end(), linear);
  const auto hi = static_cast<std::size_t>(it - lut.begin());
  const std::size_t lo = hi - 1;
  const double span = lut[hi] - lut[lo];
  const double t = span > 0 ? (linear - lut[lo]) / span : 0.0;
  return (static_cast<double>(lo) + t) / n1;
}

Vec3 Add(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }

// Entries of M or N within ±kMaxProfileMatrixEntry.
void RequireEntriesWithin(const Mat3& m, const std::string& name) {
  for (std::size_t r = 0; r < 3; ++r)
    for (std::size_t c = 0; c < 3; ++c)
      if (!(std::abs(m[r][c]) <= kMaxProfileMatrixEntry))
        Refuse(name + " entry [" + std::to_string(r) + "][" + std::to_string(c) + "] is " + Number(m[r][c]) +
               "; expected a value within -" + Number(kMaxProfileMatrixEntry) + " .. " +
               Number(kMaxProfileMatrixEntry));
}

double InfinityNorm(const Mat3& m) {
  double norm = 0;
  for (const auto& row : m) norm = std::max(norm, std::abs(row[0]) + std::abs(row[1]) + std::abs(row[2]));
  return norm;
}

// ‖M‖∞ · ‖M⁻¹‖∞ (M⁻¹ by its adjugate); +inf for a singular M.
double ConditionNumber(const Mat3& m) {
  const double det = Determinant(m);
  if (!(std::abs(det) > 0)) return std::numeric_limits<double>::infinity();
  Mat3 inverse{};
  for (std::size_t r = 0; r < 3; ++r)
    for (std::size_t c = 0; c < 3; ++c) {
      // Cofactor of m[c][r], divided by det.
      const std::size_t r1 = (c + 1) % 3, r2 = (c + 2) % 3, c1 = (r + 1) % 3, c2 = (r + 2) % 3;
      inverse[r][c] = (m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]) / det;
    }
  return InfinityNorm(m) * InfinityNorm(inverse);
}

// The profile's white (signal 1 in every channel) must be a finite XYZ of
// sensible size, and positive: the CIE 1931 colour-matching functions are
// non-negative, so every real stimulus has X, Y, Z >= 0, and a matrix that
// sends the white to a negative X or Z (a row negated, a sign lost) maps
// every frame to colours no table holds.
void RequireSensibleWhite(const CameraProfile& p) {
  const Vec3 white = SignalToXyz(p, {1.0, 1.0, 1.0});
  const bool ok = std::isfinite(white[0]) && std::isfinite(white[1]) && std::isfinite(white[2]) &&
                  white[1] >= kMinProfileWhiteY && white[1] <= kMaxProfileWhiteXyz && white[0] > 0 &&
                  white[0] <= kMaxProfileWhiteXyz && white[2] > 0 && white[2] <= kMaxProfileWhiteXyz;
  if (!ok)
    Refuse("white (signal 1 in every channel) maps to XYZ (" + Number(white[0]) + ", " + Number(white[1]) + ", " +
           Number(white[2]) + "); expected a finite XYZ with " + Number(kMinProfileWhiteY) + " <= Y <= " +
           Number(kMaxProfileWhiteXyz) + " and 0 < X, Z <= " + Number(kMaxProfileWhiteXyz) +
           " (a real white's X, Y, Z are positive; is a row of the matrix negated?)");
}

}  // namespace

const char* ToneCurveName(ToneCurve curve) {
  switch (curve) {
    case ToneCurve::kSrgb: return "srgb";
    case ToneCurve::kGamma: return "gamma";
    case ToneCurve::kLut: return "lut";
  }
  return "?";
}

CameraProfile SrgbCameraProfile() { return CameraProfile{}; }

bool IsSrgbCameraModel(const CameraProfile& p) {
  return p.curve == ToneCurve::kSrgb && p.gains == Vec3{1.0, 1.0, 1.0} && p.matrix == LinearSrgbToXyzMatrix() &&
         !p.root_polynomial;
}

void ValidateCameraProfile(const CameraProfile& p) {
  if (p.illuminant != "D65")
    Refuse("made for illuminant '" + p.illuminant +
           "'; expected D65 (the tables' illuminant; no chromatic adaptation is implemented)");
  if (p.curve == ToneCurve::kGamma && !(std::isfinite(p.gamma) && p.gamma > 0 && p.gamma <= 10))
    Refuse("expected a gamma exponent in (0, 10], got " + Number(p.gamma));
  if (p.curve == ToneCurve::kLut) {
    for (int c = 0; c < 3; ++c) {
      const std::vector<double>& lut = p.lut[static_cast<std::size_t>(c)];
      const std::string channel = std::string("LUT channel ") + kChannel[c];
      if (lut.size() < 2 || lut.size() > kMaxProfileLutEntries)
        Refuse(channel + " has " + std::to_string(lut.size()) + " entries; expected 2 to " +
               std::to_string(kMaxProfileLutEntries));
      for (std::size_t k = 0; k < lut.size(); ++k) {
        if (!(std::isfinite(lut[k]) && lut[k] >= 0 && lut[k] <= kMaxProfileLutValue))
          Refuse(channel + " entry " + std::to_string(k) + " is " + Number(lut[k]) + "; expected a linear value within 0 .. " +
                 Number(kMaxProfileLutValue) + " (1 = full scale)");
        if (k > 0 && lut[k] < lut[k - 1])
          Refuse(channel + " decreases at entry " + std::to_string(k) + " (" + Number(lut[k]) + " after " +
                 Number(lut[k - 1]) + "); expected a monotone (non-decreasing) curve");
      }
      if (!(lut.back() > 0)) Refuse(channel + " is 0 throughout; expected a last entry > 0");
    }
  }
  for (int c = 0; c < 3; ++c) {
    const double gain = p.gains[static_cast<std::size_t>(c)];
    if (!(std::isfinite(gain) && gain >= kMinProfileGain && gain <= kMaxProfileGain))
      Refuse(std::string("gain ") + kChannel[c] + " is " + Number(gain) + "; expected a gain within " +
             Number(kMinProfileGain) + " .. " + Number(kMaxProfileGain));
  }
  if (!AllFinite(p.matrix)) Refuse("the matrix has a non-finite entry; expected finite numbers");
  RequireEntriesWithin(p.matrix, "the matrix");
  // Singular: |det| small against the product of the rows' norms (the
  // matrix's scale does not matter).
  double scale = 1.0;
  for (const auto& row : p.matrix) scale *= std::sqrt(row[0] * row[0] + row[1] * row[1] + row[2] * row[2]);
  const double det = Determinant(p.matrix);
  if (!(scale > 0) || std::abs(det) <= 1e-12 * scale)
    Refuse("the matrix is singular (determinant " + Number(det) + "); expected an invertible 3x3 matrix");
  const double condition = ConditionNumber(p.matrix);
  if (!(condition < kMaxProfileMatrixCondition))
    Refuse("the matrix's condition number is " + Number(condition) + "; expected below " +
           Number(kMaxProfileMatrixCondition) + " (a matrix this close to singular amplifies noise without bound)");
  if (p.root_polynomial && !AllFinite(*p.root_polynomial))
    Refuse("the root-polynomial matrix has a non-finite entry; expected finite numbers");
  if (p.root_polynomial) RequireEntriesWithin(*p.root_polynomial, "the root-polynomial matrix");
  RequireSensibleWhite(p);
}

double SignalToLinear(const CameraProfile& p, int channel, double signal) {
  switch (p.curve) {
    case ToneCurve::kSrgb: return SrgbDecode(signal);
    case ToneCurve::kGamma: return signal > 0 ? std::pow(signal, p.gamma) : 0.0;
    case ToneCurve::kLut: return LutValue(p.lut[static_cast<std::size_t>(channel)], signal);
  }
  return 0.0;
}

double LinearToSignal(const CameraProfile& p, int channel, double linear) {
  switch (p.curve) {
    case ToneCurve::kSrgb: return SrgbEncode(linear);
    case ToneCurve::kGamma: return linear > 0 ? std::pow(linear, 1.0 / p.gamma) : 0.0;
    case ToneCurve::kLut: return LutInverse(p.lut[static_cast<std::size_t>(channel)], linear);
  }
  return 0.0;
}

Vec3 RootPolynomialTerms(const Vec3& rgb) {
  // Finlayson, Mackiewicz & Hurlbert (2015), eq. 7, degree 2: √(RG), √(GB), √(RB).
  const auto root = [](double a, double b) { return a * b > 0 ? std::sqrt(a * b) : 0.0; };
  return {root(rgb[0], rgb[1]), root(rgb[1], rgb[2]), root(rgb[0], rgb[2])};
}

Vec3 BalancedToXyz(const CameraProfile& p, const Vec3& balanced) {
  const Vec3 xyz = Multiply(p.matrix, balanced);
  if (!p.root_polynomial) return xyz;
  return Add(xyz, Multiply(*p.root_polynomial, RootPolynomialTerms(balanced)));
}

Vec3 XyzToBalanced(const CameraProfile& p, const Vec3& xyz_image, bool* converged) {
  const Mat3 inverse = Inverse(p.matrix);
  Vec3 b = Multiply(inverse, xyz_image);
  if (!p.root_polynomial) {
    if (converged) *converged = true;
    return b;
  }
  // Newton's method on f(b) = M b + N r(b) − xyz, J = M + N ∂r/∂b with
  // ∂√(xy)/∂x = ½ √(y/x) (0 where the product is not positive).
  const Mat3& n = *p.root_polynomial;
  const double tolerance = 1e-13 * (1.0 + std::abs(xyz_image[0]) + std::abs(xyz_image[1]) + std::abs(xyz_image[2]));
  bool done = false;
  for (int iteration = 0; iteration < 50 && !done; ++iteration) {
    const Vec3 f = BalancedToXyz(p, b);
    const Vec3 residual = {f[0] - xyz_image[0], f[1] - xyz_image[1], f[2] - xyz_image[2]};
    if (std::abs(residual[0]) + std::abs(residual[1]) + std::abs(residual[2]) <= tolerance) {
      done = true;
      break;
    }
    // ∂r/∂b: rows √(RG), √(GB), √(RB); columns R, G, B.
    const auto half_ratio = [](double num, double den) { return num > 0 && den > 0 ? 0.5 * std::sqrt(num / den) : 0.0; };
    Mat3 dr{};
    dr[0][0] = half_ratio(b[1], b[0]);
    dr[0][1] = half_ratio(b[0], b[1]);
    dr[1][1] = half_ratio(b[2], b[1]);
    dr[1][2] = half_ratio(b[1], b[2]);
    dr[2][0] = half_ratio(b[2], b[0]);
    dr[2][2] = half_ratio(b[0], b[2]);
    Mat3 jacobian = p.matrix;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < 3; ++k) jacobian[r][c] += n[r][k] * dr[k][c];
    if (!(std::abs(Determinant(jacobian)) > 0) || !AllFinite(jacobian)) break;
    const Vec3 step = Multiply(Inverse(jacobian), residual);
    for (int c = 0; c < 3; ++c) b[c] -= step[c];
  }
  if (converged) *converged = done;
  return b;
}

Vec3 SignalToXyz(const CameraProfile& p, const Vec3& signal) {
  Vec3 balanced;
  for (int c = 0; c < 3; ++c) balanced[c] = p.gains[c] * SignalToLinear(p, c, signal[c]);
  return BalancedToXyz(p, balanced);
}

CameraDecoder::CameraDecoder(const CameraProfile& p, int max_code)
    : max_code_(max_code), gains_(p.gains), matrix_(p.matrix), root_(p.root_polynomial) {
  FILMCOLOR_CHECK(max_code > 0 && max_code <= 65535);
  const std::size_t n = static_cast<std::size_t>(max_code) + 1;
  // The division for 8 and 16 bits, the reciprocal otherwise: the
  // arithmetic of the decode before profiles existed (bit-identical sRGB).
  const bool divide = max_code == 255 || max_code == 65535;
  const double full = static_cast<double>(max_code), reciprocal = 1.0 / full;
  for (int c = 0; c < 3; ++c) {
    std::vector<double>& t = table_[static_cast<std::size_t>(c)];
    t.resize(n);
    const double gain = p.gains[static_cast<std::size_t>(c)];
    for (std::size_t code = 0; code < n; ++code) {
      const double v = divide ? static_cast<double>(code) / full : static_cast<double>(code) * reciprocal;
      const double linear = SignalToLinear(p, c, v);
      t[code] = gain * linear;
    }
  }
}

CameraEncoder::CameraEncoder(const CameraProfile& p) : profile_(p), inverse_(Inverse(p.matrix)) {}

Vec3 CameraEncoder::Linear(const Vec3& xyz_image, bool* converged) const {
  Vec3 balanced;
  if (profile_.root_polynomial) {
    balanced = XyzToBalanced(profile_, xyz_image, converged);
  } else {
    balanced = Multiply(inverse_, xyz_image);
    if (converged) *converged = true;
  }
  // linear_c = balanced_c / gain_c (the gains are what the camera's own
  // processing would multiply in; rendering divides them out).
  for (int c = 0; c < 3; ++c) balanced[c] /= profile_.gains[c];
  return balanced;
}

double CameraEncoder::Signal(int channel, double linear) const {
  return LinearToSignal(profile_, channel, std::max(0.0, linear));
}

double CameraEncoder::Signal(int channel, double linear, const LinearCorrection& k) const {
  const auto c = static_cast<std::size_t>(channel);
  return Signal(channel, k.flat[c] * linear + k.dark[c]);
}

Vec3 CameraDecoder::BalancedAt(double r, double g, double b) const {
  const double top = static_cast<double>(max_code_);
  const auto at = [&](int c, double code) {
    const double v = std::clamp(std::isfinite(code) ? code : 0.0, 0.0, top);
    const auto lo = static_cast<std::size_t>(std::min(std::floor(v), top - 1));
    const double t = v - static_cast<double>(lo);
    const std::vector<double>& table = table_[static_cast<std::size_t>(c)];
    return table[lo] + t * (table[lo + 1] - table[lo]);
  };
  return {at(0, r), at(1, g), at(2, b)};
}

Vec3 CameraDecoder::XyzAt(double r, double g, double b) const { return BalancedToXyzImage(BalancedAt(r, g, b)); }

Vec3 CameraDecoder::Xyz(std::uint16_t r, std::uint16_t g, std::uint16_t b) const {
  return BalancedToXyzImage(Balanced(r, g, b));
}

Vec3 CameraDecoder::BalancedToXyzImage(const Vec3& balanced) const {
  const Vec3 xyz = Multiply(matrix_, balanced);
  if (!root_) return xyz;
  return Add(xyz, Multiply(*root_, RootPolynomialTerms(balanced)));
}

// gain · (linear − dark) / flat = (balanced − gain · dark) / flat.
Vec3 CameraDecoder::Corrected(const Vec3& balanced, const LinearCorrection& k) const {
  if (k.identity()) return balanced;
  Vec3 out;
  for (std::size_t c = 0; c < 3; ++c) out[c] = (balanced[c] - gains_[c] * k.dark[c]) / k.flat[c];
  return out;
}

Vec3 CameraDecoder::Xyz(std::uint16_t r, std::uint16_t g, std::uint16_t b, const LinearCorrection& k) const {
  return BalancedToXyzImage(Corrected(Balanced(r, g, b), k));
}

Vec3 CameraDecoder::XyzAt(double r, double g, double b, const LinearCorrection& k) const {
  return BalancedToXyzImage(Corrected(BalancedAt(r, g, b), k));
}

}  // namespace filmcolor
