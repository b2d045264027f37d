#include "invert/calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "common/core/nan_order.h"
#include "common/core/statistics.h"
#include "common/core/text.h"
#include "invert/brent_minimum.h"
#include "invert/nelder_mead.h"

namespace filmcolor {
namespace {

namespace q = calibration_quantity;
using Point = std::array<double, 2>;

// Solves the n × n system a · x = b by Gaussian elimination with partial
// pivoting; false when a pivot is below `tiny` times the largest entry.
bool SolveLinear(std::vector<std::vector<double>> a, std::vector<double> b, std::vector<double>& x, double tiny) {
  const std::size_t n = b.size();
  double scale = 0;
  for (const auto& row : a)
    for (double v : row) scale = std::max(scale, std::abs(v));
  if (!(scale > 0)) return false;
  for (std::size_t col = 0; col < n; ++col) {
    std::size_t pivot = col;
    for (std::size_t r = col + 1; r < n; ++r)
      if (std::abs(a[r][col]) > std::abs(a[pivot][col])) pivot = r;
    if (!(std::abs(a[pivot][col]) > tiny * scale)) return false;
    std::swap(a[pivot], a[col]);
    std::swap(b[pivot], b[col]);
    for (std::size_t r = col + 1; r < n; ++r) {
      const double f = a[r][col] / a[col][col];
      for (std::size_t c = col; c < n; ++c) a[r][c] -= f * a[col][c];
      b[r] -= f * b[col];
    }
  }
  x.assign(n, 0.0);
  for (std::size_t r = n; r-- > 0;) {
    double s = b[r];
    for (std::size_t c = r + 1; c < n; ++c) s -= a[r][c] * x[c];
    x[r] = s / a[r][r];
  }
  return true;
}

// The homography H (h33 = 1) taking chart coordinates (u, v) to image points
// (Hartley & Zisserman 2003, §4.1: two equations per correspondence,
// x (h6 u + h7 v + 1) = h0 u + h1 v + h2, likewise y).
struct Homography {
  std::array<double, 8> h{};
  Point operator()(double u, double v) const {
    const double w = h[6] * u + h[7] * v + 1.0;
    return {(h[0] * u + h[1] * v + h[2]) / w, (h[3] * u + h[4] * v + h[5]) / w};
  }
};

std::string PointText(const Point& p) { return "(" + FormatNumber(p[0], 6) + ", " + FormatNumber(p[1], 6) + ")"; }

Homography ChartHomography(const std::array<Point, 4>& corners, int rows, int columns) {
  // The four corners must be a convex quadrilateral traversed one way round:
  // the cross products of consecutive edges share one sign.
  double sign = 0, area = 0;
  for (int k = 0; k < 4; ++k) {
    const Point& a = corners[static_cast<std::size_t>(k)];
    const Point& b = corners[static_cast<std::size_t>((k + 1) % 4)];
    const Point& c = corners[static_cast<std::size_t>((k + 2) % 4)];
    const double cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]);
    area += a[0] * b[1] - b[0] * a[1];
    if (cross == 0 || (sign != 0 && (cross > 0) != (sign > 0)))
      throw QuantityError(q::kCorners, "the four corners do not form a convex quadrilateral; expected the centres of "
                                       "the patches dark skin, bluish green, black and white, in that order");
    sign = cross;
  }
  if (!(std::abs(0.5 * area) >= 16.0))
    throw QuantityError(q::kCorners, "the four corners enclose " + FormatNumber(std::abs(0.5 * area), 4) +
                                         " px^2; expected a chart of at least a few pixels per patch");
  const double u1 = columns - 1, v1 = rows - 1;
  const Point uv[4] = {{0, 0}, {u1, 0}, {u1, v1}, {0, v1}};
  std::vector<std::vector<double>> a(8, std::vector<double>(8, 0.0));
  std::vector<double> b(8, 0.0);
  for (std::size_t k = 0; k < 4; ++k) {
    const double u = uv[k][0], v = uv[k][1], x = corners[k][0], y = corners[k][1];
    a[2 * k] = {u, v, 1, 0, 0, 0, -u * x, -v * x};
    b[2 * k] = x;
    a[2 * k + 1] = {0, 0, 0, u, v, 1, -u * y, -v * y};
    b[2 * k + 1] = y;
  }
  std::vector<double> h;
  if (!SolveLinear(a, b, h, 1e-12))
    throw QuantityError(q::kCorners, "the four corners give no projective map (three of them on a line?)");
  Homography H;
  std::copy(h.begin(), h.end(), H.h.begin());
  return H;
}

double Distance(const Point& a, const Point& b) { return std::hypot(a[0] - b[0], a[1] - b[1]); }

// Mean of the values within max(3 · 1.4826 · MAD, 1) of the median, and their SD.
std::pair<double, double> RobustMean(std::vector<double> v) {
  const double median = Percentile(v, 0.5);
  std::vector<double> dev(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) dev[i] = std::abs(v[i] - median);
  const double mad = Percentile(dev, 0.5);
  const double limit = std::max(3.0 * 1.4826 * mad, 1.0);
  double sum = 0, sq = 0;
  std::size_t n = 0;
  for (double x : v)
    if (std::abs(x - median) <= limit) {
      sum += x;
      sq += x * x;
      ++n;
    }
  const double mean = sum / static_cast<double>(n);
  const double var = n > 1 ? std::max(0.0, (sq - static_cast<double>(n) * mean * mean) / static_cast<double>(n - 1)) : 0;
  return {mean, std::sqrt(var)};
}

// The fit's free parameters as one vector: M row-major (9), then N (9) with
// root-polynomial terms, then γ when fitted.
struct Layout {
  bool root = false, gamma = false;
  std::size_t size() const { return 9 + (root ? 9 : 0) + (gamma ? 1 : 0); }
};

std::vector<double> Pack(const CameraProfile& p, const Layout& l) {
  std::vector<double> x;
  for (const auto& row : p.matrix) x.insert(x.end(), row.begin(), row.end());
  if (l.root)
    for (const auto& row : *p.root_polynomial) x.insert(x.end(), row.begin(), row.end());
  if (l.gamma) x.push_back(p.gamma);
  return x;
}

void Unpack(const std::vector<double>& x, const Layout& l, CameraProfile& p) {
  for (std::size_t k = 0; k < 9; ++k) p.matrix[k / 3][k % 3] = x[k];
  if (l.root)
    for (std::size_t k = 0; k < 9; ++k) (*p.root_polynomial)[k / 3][k % 3] = x[9 + k];
  if (l.gamma) p.gamma = x.back();
}

constexpr double kGammaLo = 0.3, kGammaHi = 5.0;

// Balanced RGB (gains ⊙ curve(V)) of each patch's signal.
std::vector<Vec3> BalancedOf(const CameraProfile& p, const std::vector<Vec3>& signal) {
  std::vector<Vec3> out(signal.size());
  for (std::size_t i = 0; i < signal.size(); ++i)
    for (int c = 0; c < 3; ++c) out[i][c] = p.gains[c] * SignalToLinear(p, c, signal[i][c]);
  return out;
}

// Least squares in XYZ: each row of [M | N] from the design rows
// [b_R, b_G, b_B (, √(RG), √(GB), √(RB))] and the target; false when the
// normal matrix is singular.  `residual` = Σ |XYZ_fit − target|².
bool FitMatrixLeastSquares(CameraProfile& p, const std::vector<Vec3>& signal, const std::vector<Vec3>& target,
                           double* residual) {
  const std::vector<Vec3> balanced = BalancedOf(p, signal);
  const std::size_t k = p.root_polynomial ? 6 : 3;
  std::vector<std::vector<double>> ata(k, std::vector<double>(k, 0.0));
  std::vector<std::vector<double>> atb(3, std::vector<double>(k, 0.0));
  std::vector<double> row(k);
  for (std::size_t i = 0; i < balanced.size(); ++i) {
    const Vec3 roots = RootPolynomialTerms(balanced[i]);
    for (std::size_t c = 0; c < 3; ++c) row[c] = balanced[i][c];
    if (k == 6)
      for (std::size_t c = 0; c < 3; ++c) row[3 + c] = roots[c];
    for (std::size_t a = 0; a < k; ++a) {
      for (std::size_t b = 0; b < k; ++b) ata[a][b] += row[a] * row[b];
      for (std::size_t t = 0; t < 3; ++t) atb[t][a] += row[a] * target[i][t];
    }
  }
  for (std::size_t t = 0; t < 3; ++t) {
    std::vector<double> x;
    if (!SolveLinear(ata, atb[t], x, 1e-13)) return false;
    for (std::size_t c = 0; c < 3; ++c) p.matrix[t][c] = x[c];
    if (k == 6)
      for (std::size_t c = 0; c < 3; ++c) (*p.root_polynomial)[t][c] = x[3 + c];
  }
  if (residual) {
    double sum = 0;
    for (std::size_t i = 0; i < balanced.size(); ++i) {
      const Vec3 f = BalancedToXyz(p, balanced[i]);
      for (int t = 0; t < 3; ++t) sum += (f[t] - target[i][t]) * (f[t] - target[i][t]);
    }
    *residual = sum;
  }
  return true;
}

// Per-patch CIEDE2000 of the profile against the reference Labs.
std::vector<double> PatchDeltaE(const CameraProfile& p, const std::vector<Vec3>& signal,
                                const std::vector<Vec3>& reference_lab, const Vec3& white, double chart_gain,
                                std::vector<Vec3>* fitted_xyz = nullptr) {
  std::vector<double> de(signal.size());
  if (fitted_xyz) fitted_xyz->resize(signal.size());
  for (std::size_t i = 0; i < signal.size(); ++i) {
    const Vec3 x = SignalToXyz(p, signal[i]);
    const Vec3 xyz = {100 * chart_gain * x[0], 100 * chart_gain * x[1], 100 * chart_gain * x[2]};
    if (fitted_xyz) (*fitted_xyz)[i] = xyz;
    de[i] = DeltaE2000(XyzToLab(xyz, white), reference_lab[i]);
  }
  return de;
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

std::string PatchList(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

}  // namespace

std::vector<Point> ChartPatchCentres(const std::array<Point, 4>& corners, int rows, int columns) {
  for (std::size_t k = 0; k < 4; ++k)
    if (!std::isfinite(corners[k][0]) || !std::isfinite(corners[k][1]))
      throw QuantityError(q::kCorners, "corner " + std::to_string(k) + " is not finite; expected pixel coordinates");
  const Homography H = ChartHomography(corners, rows, columns);
  std::vector<Point> centres;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < columns; ++c) centres.push_back(H(c, r));
  return centres;
}

std::vector<PatchMeasurement> MeasureChartPatches(const RgbImage& image, const CalibrationOptions& o, int rows,
                                                  int columns) {
  if (!(o.sample_fraction > 0 && o.sample_fraction <= 1))
    throw QuantityError(q::kSampleFraction, "expected a fraction in (0, 1], got " + FormatNumber(o.sample_fraction, 6));
  const double w = image.width, h = image.height;
  static const char* kCornerName[4] = {"dark skin", "bluish green", "black", "white"};
  for (std::size_t k = 0; k < 4; ++k) {
    const Point& p = o.corners[k];
    if (!(p[0] >= 0 && p[0] <= w && p[1] >= 0 && p[1] <= h))
      throw QuantityError(q::kCorners, "corner " + std::to_string(k) + " (" + kCornerName[k] + ") " + PointText(p) +
                                           " lies outside the " + std::to_string(image.width) + " x " +
                                           std::to_string(image.height) + " image; expected coordinates in [0, " +
                                           std::to_string(image.width) + "] x [0, " + std::to_string(image.height) + "]");
  }
  const std::vector<Point> centres = ChartPatchCentres(o.corners, rows, columns);
  const Homography H = ChartHomography(o.corners, rows, columns);
  const int max_code = image.max_code();
  std::vector<PatchMeasurement> out;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < columns; ++c) {
      PatchMeasurement m;
      m.centre = centres[static_cast<std::size_t>(r * columns + c)];
      // The local pitch: the distances between the map's half-step points.
      const double pitch_u = Distance(H(c - 0.5, r), H(c + 0.5, r));
      const double pitch_v = Distance(H(c, r - 0.5), H(c, r + 0.5));
      m.half_side_px = 0.5 * o.sample_fraction * std::min(pitch_u, pitch_v);
      const double x0 = m.centre[0] - m.half_side_px, x1 = m.centre[0] + m.half_side_px;
      const double y0 = m.centre[1] - m.half_side_px, y1 = m.centre[1] + m.half_side_px;
      const int patch = r * columns + c + 1;
      if (!(x0 >= 0 && y0 >= 0 && x1 <= w && y1 <= h))
        throw QuantityError(q::kCorners, "the sampled square of patch " + std::to_string(patch) + " about " +
                                             PointText(m.centre) + " leaves the " + std::to_string(image.width) +
                                             " x " + std::to_string(image.height) + " image; check the corners");
      // Pixels whose centre (i + ½, j + ½) lies in the square.
      const int i0 = static_cast<int>(std::ceil(x0 - 0.5)), i1 = static_cast<int>(std::floor(x1 - 0.5));
      const int j0 = static_cast<int>(std::ceil(y0 - 0.5)), j1 = static_cast<int>(std::floor(y1 - 0.5));
      std::array<std::vector<double>, 3> codes;
      for (int j = std::max(j0, 0); j <= std::min(j1, image.height - 1); ++j)
        for (int i = std::max(i0, 0); i <= std::min(i1, image.width - 1); ++i) {
          const std::size_t px = static_cast<std::size_t>(j) * static_cast<std::size_t>(image.width) +
                                 static_cast<std::size_t>(i);
          bool saturated = false;
          for (std::size_t ch = 0; ch < 3; ++ch) {
            const std::uint16_t v = image.rgb[3 * px + ch];
            codes[ch].push_back(v);
            saturated = saturated || v == max_code;
          }
          m.saturated_pixels += saturated;
        }
      m.pixels = codes[0].size();
      if (m.pixels < 4)
        throw QuantityError(q::kCorners, "the sampled square of patch " + std::to_string(patch) + " holds " +
                                             std::to_string(m.pixels) +
                                             " pixels; expected at least 4 (a larger chart in the image, or a larger sample fraction)");
      for (std::size_t ch = 0; ch < 3; ++ch) {
        const auto [mean, sd] = RobustMean(codes[ch]);
        m.code_mean[ch] = mean;
        m.code_sd[ch] = sd;
      }
      out.push_back(m);
    }
  return out;
}

CalibrationResult CalibrateCamera(const RgbImage& image, const ColourChartReference& chart,
                                  const std::vector<Vec3>& reference_xyz, const Vec3& white,
                                  const CalibrationOptions& o) {
  FILMCOLOR_CHECK_EQ(reference_xyz.size(), chart.patches());
  if (!(std::isfinite(o.chart_gain) && o.chart_gain > 0))
    throw QuantityError(q::kChartGain, "expected a finite gain > 0, got " + FormatNumber(o.chart_gain, 6));
  for (double g : o.gains)
    if (!(std::isfinite(g) && g > 0))
      throw QuantityError(q::kGains, "expected three finite gains > 0, got " + FormatNumber(g, 6));
  if (o.gamma && !(std::isfinite(*o.gamma) && *o.gamma > 0 && *o.gamma <= 10))
    throw QuantityError(q::kGamma, "expected an exponent in (0, 10], got " + FormatNumber(*o.gamma, 6));

  const std::vector<PatchMeasurement> measured = MeasureChartPatches(image, o, chart.rows, chart.columns);
  const double max_code = image.max_code();

  // Patches the fit cannot use: saturated (a channel at full scale) or at zero.
  std::vector<std::string> saturated, at_zero;
  bool all_grey = true;
  for (std::size_t i = 0; i < measured.size(); ++i) {
    const PatchMeasurement& m = measured[i];
    if (m.saturated_pixels > 0)
      saturated.push_back(chart.patch_names[i] + " (" + std::to_string(m.saturated_pixels) + " of " +
                          std::to_string(m.pixels) + " px)");
    if (std::min({m.code_mean[0], m.code_mean[1], m.code_mean[2]}) < 0.5) at_zero.push_back(chart.patch_names[i]);
    all_grey = all_grey && std::abs(m.code_mean[0] - m.code_mean[1]) < 0.5 && std::abs(m.code_mean[1] - m.code_mean[2]) < 0.5;
  }
  if (!saturated.empty())
    throw QuantityError(q::kImage, "patches at full scale in a channel (saturated): " + PatchList(saturated) +
                                       "; expected every patch below full scale (a shorter exposure)");
  // A patch with a channel at zero lies outside the camera's gamut (the
  // ColorChecker's cyan on an sRGB camera) or is under-exposed: its colour
  // is clipped, so it is left out of the fit (and named).  More than
  // kChartMaxClippedPatches of them, or a clipped neutral, leave too little.
  std::vector<char> clipped_patch(measured.size(), 0);
  bool clipped_neutral = false;
  for (std::size_t i = 0; i < measured.size(); ++i) {
    const PatchMeasurement& m = measured[i];
    clipped_patch[i] = std::min({m.code_mean[0], m.code_mean[1], m.code_mean[2]}) < 0.5;
    clipped_neutral = clipped_neutral || (clipped_patch[i] && i / static_cast<std::size_t>(chart.columns) ==
                                                                  static_cast<std::size_t>(chart.rows - 1));
  }
  // Refused below, once the corners' order is checked: corners in the wrong
  // order put a clipped colour patch in the neutral row.
  const bool too_clipped = at_zero.size() > kChartMaxClippedPatches || clipped_neutral;
  if (all_grey)
    throw QuantityError(q::kImage, "every patch has R = G = B: a grey (monochrome) image cannot be calibrated; "
                                   "expected a colour image of the chart");

  // Signals, targets, reference Labs.
  std::vector<Vec3> signal(measured.size()), target(measured.size()), reference_lab(measured.size());
  for (std::size_t i = 0; i < measured.size(); ++i) {
    for (int c = 0; c < 3; ++c) signal[i][c] = measured[i].code_mean[c] / max_code;
    for (int c = 0; c < 3; ++c) target[i][c] = reference_xyz[i][c] / (100.0 * o.chart_gain);
    reference_lab[i] = XyzToLab(reference_xyz[i], white);
  }

  // The patches the fit uses (the clipped ones left out).
  const auto kept = [](const std::vector<Vec3>& v, const std::vector<char>& drop) {
    std::vector<Vec3> out;
    for (std::size_t i = 0; i < v.size(); ++i)
      if (!drop[i]) out.push_back(v[i]);
    return out;
  };
  const std::vector<Vec3> fit_signal = kept(signal, clipped_patch), fit_target = kept(target, clipped_patch),
                          fit_lab = kept(reference_lab, clipped_patch);

  CalibrationResult result;
  result.left_out = at_zero;
  CameraProfile p;
  if (o.curve_from) {
    p.curve = o.curve_from->curve;
    p.gamma = o.curve_from->gamma;
    p.lut = o.curve_from->lut;
    p.gains = o.curve_from->gains;
  } else {
    p.curve = o.curve;
    p.gains = o.gains;
  }
  if (o.root_polynomial) p.root_polynomial = Mat3{};
  const bool fit_gamma = !o.curve_from && p.curve == ToneCurve::kGamma && !o.gamma;
  if (!o.curve_from && p.curve == ToneCurve::kGamma && o.gamma) p.gamma = *o.gamma;
  result.gamma_fitted = fit_gamma;

  // The least-squares fit (γ by Brent's method on its residual, M re-solved
  // at each γ) of one assignment of the measured signals to the patches;
  // false when the matrix is not determined.
  const auto least_squares = [&](CameraProfile& profile, const std::vector<Vec3>& sig, const std::vector<Vec3>& tgt) {
    if (fit_gamma) {
      const auto residual_at = [&](double gamma) {
        CameraProfile trial = profile;
        trial.gamma = gamma;
        double residual = 0;
        return FitMatrixLeastSquares(trial, sig, tgt, &residual) ? residual : std::numeric_limits<double>::infinity();
      };
      profile.gamma = BrentMinimum(residual_at, kGammaLo, kGammaHi, 1e-7).first;
    }
    double residual = 0;
    return FitMatrixLeastSquares(profile, sig, tgt, &residual);
  };
  // The corners in another order read the same patches under another name:
  // the chart mirrored left–right, top–bottom, or turned by 180° (the same
  // samples, renamed), or — the corners taken counter-clockwise or from
  // another corner — read across its other axis (sampled again at the
  // corners so reordered).  Each such reading is fitted the same way; one
  // that fits far better means the corners were given in the wrong order
  // (measured: a mirrored or turned chart fitted as given leaves a mean
  // ΔE00 of 21–24 and a profile that moves D0 by 12 nm; counter-clockwise
  // corners 21.5).
  // `given_mean`: the given reading's mean ΔE00 (infinity where it cannot
  // be fitted).
  const auto check_order = [&](double given_mean) {
    const int rows = chart.rows, cols = chart.columns;
    const auto refuse_if_better = [&](const std::vector<Vec3>& alt, const std::string& name) {
      std::vector<char> drop(alt.size(), 0);
      for (std::size_t i = 0; i < alt.size(); ++i) drop[i] = std::min({alt[i][0], alt[i][1], alt[i][2]}) * max_code < 0.5;
      CameraProfile trial = p;
      if (!least_squares(trial, kept(alt, drop), kept(target, drop))) return;
      const double alt_mean = Mean(PatchDeltaE(trial, kept(alt, drop), kept(reference_lab, drop), white, o.chart_gain));
      if (alt_mean < kChartOrderRatio * given_mean && alt_mean < kChartWarnDeltaE)
        throw QuantityError(
            q::kCorners, "the corners seem to be in the wrong order: the chart fits with a mean dE00 of " +
                             FormatNumber(alt_mean, 3) + " read " + name + ", " +
                             (std::isfinite(given_mean) ? FormatNumber(given_mean, 3) : std::string("no fit")) +
                             " as given; expected the centres of dark skin, bluish green, black and white, in that "
                             "order (clockwise from the top left of the upright chart)");
    };
    struct Renaming {
      const char* name;
      bool mirror_columns, mirror_rows;
    };
    for (const Renaming& reading : {Renaming{"mirrored left to right", true, false},
                                    Renaming{"mirrored top to bottom", false, true},
                                    Renaming{"turned by 180 degrees", true, true}}) {
      std::vector<Vec3> alt(signal.size());
      for (int r = 0; r < rows; ++r)
        for (int c = 0; c < cols; ++c) {
          const int from_r = reading.mirror_rows ? rows - 1 - r : r, from_c = reading.mirror_columns ? cols - 1 - c : c;
          alt[static_cast<std::size_t>(r * cols + c)] = signal[static_cast<std::size_t>(from_r * cols + from_c)];
        }
      refuse_if_better(alt, reading.name);
    }
    struct Reordering {
      const char* name;
      std::array<int, 4> corner;  // the given corner taken as dark skin, bluish green, black, white
    };
    for (const Reordering& reading : {Reordering{"with the corners taken counter-clockwise", {0, 3, 2, 1}},
                                      Reordering{"with the corners taken counter-clockwise from the third", {2, 1, 0, 3}},
                                      Reordering{"starting at the second corner given", {1, 2, 3, 0}},
                                      Reordering{"starting at the fourth corner given", {3, 0, 1, 2}}}) {
      CalibrationOptions reordered = o;
      for (int k = 0; k < 4; ++k) reordered.corners[static_cast<std::size_t>(k)] = o.corners[static_cast<std::size_t>(reading.corner[static_cast<std::size_t>(k)])];
      std::vector<PatchMeasurement> again;
      try {
        again = MeasureChartPatches(image, reordered, rows, cols);
      } catch (const QuantityError&) {
        continue;  // the reordered grid does not sample (e.g. not convex): not this reading
      }
      std::vector<Vec3> alt(again.size());
      bool saturated_patch = false;
      for (std::size_t i = 0; i < again.size(); ++i) {
        for (int c = 0; c < 3; ++c) alt[i][c] = again[i].code_mean[c] / max_code;
        saturated_patch = saturated_patch || again[i].saturated_pixels > 0;
      }
      if (!saturated_patch) refuse_if_better(alt, reading.name);
    }
  };

  if (too_clipped) {
    check_order(std::numeric_limits<double>::infinity());
    throw QuantityError(q::kImage, "patches with a channel at zero (clipped or under-exposed): " + PatchList(at_zero) +
                                       "; expected at most " + std::to_string(kChartMaxClippedPatches) +
                                       " such patches outside the neutral row (a longer exposure)");
  }
  if (!least_squares(p, fit_signal, fit_target))
    throw QuantityError(q::kImage, "the patches' colours do not determine the matrix (they do not span three "
                                   "independent channels); expected a colour image of the whole chart");
  const std::vector<double> ls_de = PatchDeltaE(p, signal, reference_lab, white, o.chart_gain);
  {
    const std::vector<double> fitted = PatchDeltaE(p, fit_signal, fit_lab, white, o.chart_gain);
    result.least_squares_mean_delta_e00 = Mean(fitted);
    result.least_squares_max_delta_e00 = *std::max_element(fitted.begin(), fitted.end(), NanLast{});
  }
  check_order(result.least_squares_mean_delta_e00);

  // Refinement: Nelder–Mead on the mean CIEDE2000, restarted while it improves.
  double best = result.least_squares_mean_delta_e00;
  if (o.refine) {
    const Layout layout{o.root_polynomial, fit_gamma};
    CameraProfile trial = p;
    const auto objective = [&](const std::vector<double>& x) {
      Unpack(x, layout, trial);
      if (layout.gamma && !(trial.gamma >= kGammaLo && trial.gamma <= kGammaHi))
        return std::numeric_limits<double>::infinity();
      return Mean(PatchDeltaE(trial, fit_signal, fit_lab, white, o.chart_gain));
    };
    std::vector<double> x = Pack(p, layout);
    double scale = 0;
    for (std::size_t k = 0; k < 9; ++k) scale = std::max(scale, std::abs(x[k]));
    NelderMeadOptions nm;
    nm.x_tolerance.assign(x.size(), 1e-9 * std::max(scale, 1e-12));
    if (layout.gamma) nm.x_tolerance.back() = 1e-9;
    nm.f_tolerance = 1e-10;
    nm.max_evaluations = 6000 * static_cast<int>(x.size()) / 9;
    for (int restart = 0; restart < 6; ++restart) {
      std::vector<double> step(x.size());
      for (std::size_t k = 0; k < x.size(); ++k) step[k] = 0.02 * std::max(std::abs(x[k]), 0.05 * scale);
      if (layout.gamma) step.back() = 0.02;
      const NelderMeadResult r = NelderMeadMinimum(objective, x, step, nm);
      result.refine_evaluations += r.evaluations;
      const bool improved = r.f < best - 1e-7;
      if (r.f < best) {
        best = r.f;
        x = r.x;
      }
      if (!improved) break;
    }
    CameraProfile refined = p;
    Unpack(x, layout, refined);
    if (best < result.least_squares_mean_delta_e00) p = refined;
  }

  std::vector<Vec3> fitted_xyz;
  const std::vector<double> de = PatchDeltaE(p, signal, reference_lab, white, o.chart_gain, &fitted_xyz);
  for (std::size_t i = 0; i < measured.size(); ++i) {
    PatchResult pr;
    pr.name = chart.patch_names[i];
    pr.measured = measured[i];
    pr.reference_xyz = reference_xyz[i];
    pr.reference_lab = reference_lab[i];
    pr.fitted_xyz = fitted_xyz[i];
    pr.fitted_lab = XyzToLab(fitted_xyz[i], white);
    pr.delta_e00 = de[i];
    pr.least_squares_delta_e00 = ls_de[i];
    pr.used_in_fit = !clipped_patch[i];
    result.patches.push_back(pr);
  }
  // The statistics over the patches the fit used.
  std::vector<double> used_de;
  for (std::size_t i = 0; i < de.size(); ++i)
    if (!clipped_patch[i]) used_de.push_back(de[i]);
  result.mean_delta_e00 = Mean(used_de);
  result.max_delta_e00 = *std::max_element(used_de.begin(), used_de.end(), NanLast{});
  // A 3 × 3 fit to a ColorChecker typically leaves 1–3 ΔE00.
  if (result.mean_delta_e00 > kChartRefuseDeltaE)
    throw QuantityError(q::kImage, "the fitted profile leaves a mean dE00 of " + FormatNumber(result.mean_delta_e00, 3) +
                                       " over the patches; expected at most " + FormatNumber(kChartRefuseDeltaE, 3) +
                                       " (a 3 x 3 fit to a ColorChecker typically leaves 1-3): check the corners' "
                                       "order and positions, the exposure and the illuminant");
  if (result.mean_delta_e00 > kChartWarnDeltaE)
    result.warning = "the fitted profile leaves a mean dE00 of " + FormatNumber(result.mean_delta_e00, 3) +
                     " over the patches (a 3 x 3 fit typically leaves 1-3); check the corners, the exposure and the "
                     "illuminant before trusting it";
  if (!at_zero.empty())
    result.warning += std::string(result.warning.empty() ? "" : "; ") + "left out of the fit, a channel at zero " +
                      "(outside the camera's gamut or under-exposed): " + PatchList(at_zero);
  std::vector<double> sorted = used_de;
  result.median_delta_e00 = Percentile(sorted, 0.5);
  ValidateCameraProfile(p);  // a singular fitted matrix would be a programming error's symptom
  result.profile = p;
  result.profile.source_id = "calibration";
  return result;
}

}  // namespace filmcolor
