// PNG quick-looks of inversion results (invert/quicklook.h).
//
// Drawing style and primitives shared with common/chart.cpp
// (common/plot_canvas.h): OpenCV Hershey simplex, thickness 1, antialiased
// dark text on white, a one-pixel frame just outside the plot area with ticks
// pointing outward, tick values from NiceTicks/FormatTick.
//
// Maps (WriteMapPng, WriteCategoryMapPng): the image is scaled so that its
// long side is about kMapLongSide px: by an integer factor when that gives
// 0.8–1.25 × kMapLongSide (every image pixel an equal square), else to exactly
// kMapLongSide (nearest neighbour when enlarging, area average when
// shrinking).  The axes are in image pixels (x to the right, y downward, the
// tick at pixel i's centre).
#include "invert/quicklook.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "common/core/errors.h"
#include "common/core/nan_order.h"
#include "common/core/statistics.h"
#include "common/core/text.h"
#include "common/plot/plot_canvas.h"

namespace filmcolor {
namespace {

// ---------------------------------------------------------------------------
// Style (common/plot_canvas.h) plus the quick-looks' own

constexpr double kNoteScale = 0.45;               // labels of reference lines
const cv::Scalar kCurveColour(180, 119, 31);      // BGR of (31, 119, 180), a mid blue
const cv::Scalar kBarFill(218, 187, 143);         // the curve blue halfway to white
const cv::Scalar kOverlayColour(14, 127, 255);    // BGR of (255, 127, 14), orange
const cv::Scalar kReferenceColour(40, 39, 214);   // BGR of (214, 39, 40), red

// Margins and gaps (px).
constexpr int kLegendLineGap = 8;
constexpr int kSwatchWidth = 28;
constexpr int kSwatchGap = 8;
constexpr int kEntryGap = 24;                     // between category legend entries

// Maps.
constexpr int kMapLongSide = 700;
constexpr int kColourBarGap = 24;                 // plot frame to colour-bar frame
constexpr int kColourBarWidth = 22;
constexpr int kMinColourBarHeight = 200;
constexpr int kMinMapImageWidth = 480;            // room for title and legend of narrow maps
constexpr int kUpwardTextMargin = 1;              // px around turned axis titles

// Curves.
constexpr int kCurveImageWidth = 800, kCurveImageHeight = 500;
constexpr double kCurvePadFraction = 0.04;        // data range padding on each side
constexpr int kDashOn = 7, kDashOff = 5;
constexpr int kSubpixelShift = 4;                 // cv drawing: coordinates × 2^4

const std::string kOption = "quicklook";

std::string Where(const std::string& path) { return kOption + " " + path; }


// ---------------------------------------------------------------------------
// Ticks

// Nice ticks of [lo, hi] placed by `to_pixel`, labelled with the ticks' step.
std::vector<Tick> MakeTicks(double lo, double hi, int max_ticks, const std::function<int(double)>& to_pixel) {
  const std::vector<double> values = NiceTicks(lo, hi, max_ticks);
  // A lone tick is labelled with the range (or |lo|) as its step.
  const double step = values.size() > 1 ? values[1] - values[0] : std::max(hi - lo, std::abs(lo));
  return LabelTicks(values, step, to_pixel);
}

// Horizontal-axis ticks: as many as fit without labels closer than
// kMinTickLabelGap (at most `max_cap`).
std::vector<Tick> HorizontalTicks(double lo, double hi, int extent, int max_cap,
                                  const std::function<int(double)>& to_pixel) {
  bool fits = false;
  std::vector<Tick> ticks = FittingHorizontalTicks(
      std::min(max_cap, extent / 70), [&](int max_ticks) { return MakeTicks(lo, hi, max_ticks, to_pixel); }, &fits);
  // Too narrow for two labels (a tall, thin map): the first tick only.
  if (!fits && ticks.size() > 1) ticks.resize(1);
  return ticks;
}

int VerticalTickCount(int extent) { return std::max(2, extent / (3 * LineHeight(kTickScale))); }

// ---------------------------------------------------------------------------
// Colour maps

using Rgb = std::array<double, 3>;  // sRGB code values 0–255

// Nine anchors of a viridis-like perceptual map (dark blue-violet → teal →
// green → yellow), inspired by matplotlib's viridis (van der Walt & Smith
// 2015); the anchors are read off by eye and interpolated linearly in sRGB
// codes, so lightness rises monotonically but is not exactly uniform.
constexpr std::array<Rgb, 9> kViridisAnchors = {{{68, 1, 84},
                                                 {71, 44, 122},
                                                 {59, 81, 139},
                                                 {44, 113, 142},
                                                 {33, 144, 141},
                                                 {39, 173, 129},
                                                 {92, 200, 99},
                                                 {170, 220, 50},
                                                 {253, 231, 37}}};
// Blue–white–red in the manner of ColorBrewer's RdBu (Brewer); the middle
// anchor (t = 0.5) is a near-white (247, 247, 247).
constexpr std::array<Rgb, 7> kDivergingAnchors = {{{33, 102, 172},
                                                   {103, 169, 207},
                                                   {209, 229, 240},
                                                   {247, 247, 247},
                                                   {253, 219, 199},
                                                   {239, 138, 98},
                                                   {178, 24, 43}}};

template <std::size_t N>
cv::Vec3b Interpolate(const std::array<Rgb, N>& anchors, double t) {
  t = std::clamp(t, 0.0, 1.0);
  const double f = t * static_cast<double>(N - 1);
  const std::size_t i = std::min(N - 2, static_cast<std::size_t>(f));
  const double w = f - static_cast<double>(i);
  auto channel = [&](std::size_t c) {
    return cv::saturate_cast<std::uint8_t>((1 - w) * anchors[i][c] + w * anchors[i + 1][c]);
  };
  return cv::Vec3b(channel(2), channel(1), channel(0));  // BGR
}

// Colour of t ∈ [0, 1] (clamped) as BGR.
cv::Vec3b MapColour(ColourMap map, double t) {
  return map == ColourMap::kDiverging ? Interpolate(kDivergingAnchors, t) : Interpolate(kViridisAnchors, t);
}

struct ColourRange {
  double lo = 0, hi = 1;
  std::string how;  // for the legend
};

ColourRange ChooseRange(const std::vector<float>& values, const MapPlot& plot, const std::string& path) {
  if (!std::isfinite(plot.vmin) || !std::isfinite(plot.vmax) || plot.vmin > plot.vmax)
    throw InputError(Where(path) + ": colour range " + FormatNumber(plot.vmin, 6) + " to " +
                     FormatNumber(plot.vmax, 6) +
                     " is invalid, expected finite vmin < vmax (or vmin == vmax for the data's range)");
  ColourRange r;
  if (plot.vmin < plot.vmax) {
    r.lo = plot.vmin;
    r.hi = plot.vmax;
    r.how = "set by the caller";
    return r;
  }
  std::vector<float> finite;
  finite.reserve(values.size());
  for (float v : values)
    if (std::isfinite(v)) finite.push_back(v);
  if (finite.empty()) {
    r.how = "no finite values";
    if (plot.colours == ColourMap::kDiverging) r.lo = -1;
    return r;
  }
  r.lo = Percentile(finite, 0.02);
  r.hi = Percentile(finite, 0.98);
  r.how = "2nd-98th percentile";
  if (plot.colours == ColourMap::kDiverging) {
    // Symmetric about 0 so that white means 0.
    const double a = std::max(std::abs(r.lo), std::abs(r.hi));
    r.lo = -a;
    r.hi = a;
    r.how += ", symmetric about 0";
  }
  if (!(r.lo < r.hi)) {  // all (nearly) equal
    r.lo -= 1;
    r.hi += 1;
    r.how += " (all equal, widened by 1)";
  }
  return r;
}

// Fixed colours of category codes (RGB): 0 "valid" a light grey-green, then
// strongly distinct hues; codes beyond the table get hues a golden angle apart.
constexpr std::array<Rgb, 10> kCategoryColours = {{{200, 214, 196},
                                                   {228, 26, 28},
                                                   {55, 126, 184},
                                                   {255, 127, 0},
                                                   {152, 78, 163},
                                                   {255, 221, 51},
                                                   {166, 86, 40},
                                                   {247, 129, 191},
                                                   {0, 160, 160},
                                                   {20, 90, 20}}};

cv::Vec3b CategoryColour(std::size_t code) {
  if (code < kCategoryColours.size()) {
    const Rgb& c = kCategoryColours[code];
    return cv::Vec3b(static_cast<std::uint8_t>(c[2]), static_cast<std::uint8_t>(c[1]),
                     static_cast<std::uint8_t>(c[0]));
  }
  // OpenCV's 8-bit HSV has hue 0–180.
  const double hue = std::fmod(static_cast<double>(code) * 137.508, 360.0) / 2;
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(hue, 190, 215)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  return bgr.at<cv::Vec3b>(0, 0);
}

// ---------------------------------------------------------------------------
// Map layout

struct DisplaySize {
  int width = 0, height = 0;
};

// Display size of a width × height map: long side about kMapLongSide.
DisplaySize FitMap(int width, int height) {
  const int longest = std::max(width, height);
  const int factor = IntegerCellSize(static_cast<std::size_t>(longest), kMapLongSide);
  if (factor > 0) return {factor * width, factor * height};
  const double s = static_cast<double>(kMapLongSide) / longest;
  return {std::max(1, static_cast<int>(std::lround(width * s))), std::max(1, static_cast<int>(std::lround(height * s)))};
}

struct MapLayout {
  int image_width = 0, image_height = 0;
  int plot_x = 0, plot_y = 0, plot_width = 0, plot_height = 0;
  std::vector<Tick> x_ticks, y_ticks;
  int title_y = 0;        // baseline
  int x_title_y = 0;      // baseline
  int side_x = 0;         // first free column right of the plot frame (colour bar)
  int legend_top = 0;     // first free row for legend lines
};

const std::string kMapXTitle = "x (pixel)";
const std::string kMapYTitle = "y (pixel)";

// Layout of a map of width × height pixels with a block of side_width ×
// side_height px to the right of the plot (a colour bar and its labels, top
// aligned with the plot); legend lines go from legend_top, the caller adds
// their height to image_height.
MapLayout LayoutMap(int width, int height, int side_width, int side_height, int min_text_width) {
  MapLayout L;
  const DisplaySize d = FitMap(width, height);
  L.plot_width = d.width;
  L.plot_height = d.height;
  const int top = kPad + LineHeight(kTitleScale) + 2 * kTitleGap;
  L.y_ticks = MakeTicks(0, height - 1, std::min(height, VerticalTickCount(L.plot_height)),
                        [&](double v) { return top + CellCentre(v, height, L.plot_height); });
  const int left = kPad + LineHeight(kAxisTitleScale) + 2 + kAxisTitleGap + WidestLabel(L.y_ticks) +
                   kTickLabelGap + kTickLength + 1;
  L.x_ticks = HorizontalTicks(0, width - 1, L.plot_width, width,
                              [&](double v) { return left + CellCentre(v, width, L.plot_width); });
  L.plot_x = left;
  L.plot_y = top;
  L.title_y = kPad + Ascent(kTitleScale);
  L.side_x = L.plot_x + L.plot_width + 1;

  int right = L.side_x + side_width + kPad;
  if (!L.x_ticks.empty()) right = std::max(right, L.x_ticks.back().pos + L.x_ticks.back().label_width / 2 + kPad);
  L.image_width = std::max(right, min_text_width + 2 * kPad);

  const int below_plot = L.plot_y + L.plot_height + 1 + kTickLength + kTickLabelGap + LineHeight(kTickScale) +
                         kAxisTitleGap;
  L.x_title_y = below_plot + Ascent(kAxisTitleScale);
  const int below_titles = below_plot + LineHeight(kAxisTitleScale);
  L.legend_top = std::max(below_titles, L.plot_y + side_height) + 2 * kAxisTitleGap;
  L.image_height = L.legend_top + kPad;
  return L;
}

void DrawMapAxes(cv::Mat& img, const MapLayout& L, const std::string& title) {
  DrawFrame(img, L.plot_x, L.plot_y, L.plot_width, L.plot_height);
  DrawBottomTicks(img, L.x_ticks, L.plot_y + L.plot_height);
  DrawLeftTicks(img, L.y_ticks, L.plot_x - 1);
  const TextBox xb = MeasureText(kMapXTitle, kAxisTitleScale), yb = MeasureText(kMapYTitle, kAxisTitleScale);
  DrawText(img, kMapXTitle, L.plot_x + (L.plot_width - xb.width) / 2, L.x_title_y, kAxisTitleScale);
  DrawTextUpward(img, kMapYTitle, kPad, L.plot_y + (L.plot_height - yb.width) / 2, kAxisTitleScale,
                 kUpwardTextMargin);
  DrawText(img, FitText(ToAscii(title), kTitleScale, L.image_width - 2 * kPad), kPad, L.title_y, kTitleScale);
}

// A legend swatch filled with `colour` whose text baseline is `baseline_y`.
void DrawSwatch(cv::Mat& img, int x, int baseline_y, const cv::Vec3b& colour) {
  const int h = Ascent(kLegendScale) + 4;
  const int y = baseline_y - Ascent(kLegendScale) - 2;
  cv::rectangle(img, cv::Rect(x, y, kSwatchWidth, h), cv::Scalar(colour[0], colour[1], colour[2]), cv::FILLED);
  DrawFrame(img, x, y, kSwatchWidth, h);
}

void CheckMapSize(const std::string& path, int width, int height, std::size_t n_values, const char* what) {
  if (width <= 0 || height <= 0)
    throw InputError(Where(path) + ": map size " + std::to_string(width) + " x " + std::to_string(height) +
                     " is empty, expected at least 1 x 1 pixels");
  const std::size_t expected = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  if (n_values != expected)
    throw InputError(Where(path) + ": " + std::to_string(n_values) + " " + what + " for a " +
                     std::to_string(width) + " x " + std::to_string(height) + " map, expected " +
                     std::to_string(expected));
}

// ---------------------------------------------------------------------------
// Curves

struct Span {
  double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
  void Add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool Empty() const { return !(lo <= hi); }
};

// Dashed straight line from a to b (image coordinates).
void DrawDashed(cv::Mat& img, cv::Point2d a, cv::Point2d b, const cv::Scalar& colour) {
  const double length = std::hypot(b.x - a.x, b.y - a.y);
  if (length <= 0) return;
  const cv::Point2d dir = (b - a) / length;
  const double scale = 1 << kSubpixelShift;
  auto fixed = [&](cv::Point2d p) {
    return cv::Point(static_cast<int>(std::lround(p.x * scale)), static_cast<int>(std::lround(p.y * scale)));
  };
  for (double s = 0; s < length; s += kDashOn + kDashOff) {
    const double e = std::min(length, s + kDashOn);
    cv::line(img, fixed(a + dir * s), fixed(a + dir * e), colour, 1, cv::LINE_AA, kSubpixelShift);
  }
}

void CheckCurve(const std::string& path, const std::vector<double>& x, const std::vector<double>& y,
                const CurvePlot& plot) {
  if (x.size() != y.size())
    throw InputError(Where(path) + ": the curve has " + std::to_string(x.size()) + " x values and " +
                     std::to_string(y.size()) + " y values, expected as many of each");
  if (x.empty()) throw InputError(Where(path) + ": the curve is empty, expected at least one point");
  if (plot.overlay_x.size() != plot.overlay_y.size())
    throw InputError(Where(path) + ": the overlay curve has " + std::to_string(plot.overlay_x.size()) +
                     " x values and " + std::to_string(plot.overlay_y.size()) + " y values, expected as many of each");
}

// The curve's axis ranges: the finite points of both curves and the
// reference lines (bars: their full width and 0), padded; and the bar width.
struct CurveRanges {
  double x_lo = 0, x_hi = 0, y_lo = 0, y_hi = 0;
  double bar_width = 1;  // the closest spacing of the bars' centres (1 for one bar)
};

CurveRanges RangesOfCurve(const std::string& path, const std::vector<double>& x, const std::vector<double>& y,
                          const CurvePlot& plot) {
  Span xs, ys;
  std::vector<double> bar_x;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (std::isfinite(x[i]) && std::isfinite(y[i])) {
      xs.Add(x[i]);
      ys.Add(y[i]);
      bar_x.push_back(x[i]);
    }
  if (xs.Empty())
    throw InputError(Where(path) + ": the curve has no point with finite x and y, expected at least one");
  for (std::size_t i = 0; i < plot.overlay_x.size(); ++i)
    if (std::isfinite(plot.overlay_x[i]) && std::isfinite(plot.overlay_y[i])) {
      xs.Add(plot.overlay_x[i]);
      ys.Add(plot.overlay_y[i]);
    }
  for (double v : plot.vlines) xs.Add(v);
  for (double v : plot.hlines) ys.Add(v);

  CurveRanges r;
  if (plot.bars) {
    std::sort(bar_x.begin(), bar_x.end(), NanLast{});
    double gap = std::numeric_limits<double>::infinity();
    for (std::size_t i = 1; i < bar_x.size(); ++i)
      if (bar_x[i] > bar_x[i - 1]) gap = std::min(gap, bar_x[i] - bar_x[i - 1]);
    if (std::isfinite(gap)) r.bar_width = gap;
    xs.Add(bar_x.front() - r.bar_width / 2);
    xs.Add(bar_x.back() + r.bar_width / 2);
    ys.Add(0);
  }
  if (!(xs.lo < xs.hi)) {
    xs.lo -= 1;
    xs.hi += 1;
  }
  if (!(ys.lo < ys.hi)) {
    ys.lo -= 1;
    ys.hi += 1;
  }
  r.x_lo = xs.lo - kCurvePadFraction * (xs.hi - xs.lo);
  r.x_hi = xs.hi + kCurvePadFraction * (xs.hi - xs.lo);
  r.y_lo = ys.lo - kCurvePadFraction * (ys.hi - ys.lo);
  r.y_hi = ys.hi + kCurvePadFraction * (ys.hi - ys.lo);
  if (plot.bars && ys.lo == 0) r.y_lo = 0;  // bars stand on the frame
  if (plot.bars && ys.hi == 0) r.y_hi = 0;
  return r;
}

// The plot area in the fixed-size image (margins from the text), its ticks
// and the data-to-pixel mapping.
struct CurveFrame {
  CurveRanges range;
  int plot_x = 0, plot_y = 0, plot_w = 0, plot_h = 0;
  std::vector<Tick> x_ticks, y_ticks;
  double ToPx(double v) const { return plot_x + (v - range.x_lo) / (range.x_hi - range.x_lo) * (plot_w - 1); }
  double ToPy(double v) const { return plot_y + (range.y_hi - v) / (range.y_hi - range.y_lo) * (plot_h - 1); }
};

CurveFrame LayOutCurve(const CurveRanges& range, const std::string& y_label) {
  CurveFrame f;
  f.range = range;
  const int top = kPad + LineHeight(kTitleScale) + 2 * kTitleGap;
  const int bottom = 1 + kTickLength + kTickLabelGap + LineHeight(kTickScale) + kAxisTitleGap +
                     LineHeight(kAxisTitleScale) + kPad;
  f.plot_y = top;
  f.plot_h = kCurveImageHeight - top - bottom;
  f.y_ticks = MakeTicks(range.y_lo, range.y_hi, VerticalTickCount(f.plot_h),
                        [&](double v) { return static_cast<int>(std::lround(f.ToPy(v))); });
  f.plot_x = kPad + (y_label.empty() ? 0 : LineHeight(kAxisTitleScale) + 2 + kAxisTitleGap) +
             WidestLabel(f.y_ticks) + kTickLabelGap + kTickLength + 1;
  f.plot_w = kCurveImageWidth - f.plot_x - 3 * kPad;
  f.x_ticks = HorizontalTicks(range.x_lo, range.x_hi, f.plot_w, 50,
                              [&](double v) { return static_cast<int>(std::lround(f.ToPx(v))); });
  return f;
}

// Bars from 0 (or the nearer frame edge) to each finite point.
void DrawBars(cv::Mat& img, const CurveFrame& f, const std::vector<double>& x, const std::vector<double>& y) {
  const double base = f.ToPy(std::clamp(0.0, f.range.y_lo, f.range.y_hi));
  const double half = f.range.bar_width / 2;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
    const int x0 = static_cast<int>(std::lround(f.ToPx(x[i] - half)));
    const int x1 = static_cast<int>(std::lround(f.ToPx(x[i] + half)));
    const int ya = static_cast<int>(std::lround(f.ToPy(y[i]))), yb = static_cast<int>(std::lround(base));
    const cv::Rect bar(cv::Point(x0, std::min(ya, yb)), cv::Point(std::max(x1, x0 + 1), std::max(ya, yb) + 1));
    cv::rectangle(img, bar, kBarFill, cv::FILLED);
    cv::rectangle(img, bar, kCurveColour, 1, cv::LINE_8);
  }
}

// A reference line's value label, drawn after the curves.
struct Note {
  std::string text;
  int x = 0, baseline_y = 0;
};

// The dashed reference lines; returns their labels.
std::vector<Note> DrawReferenceLines(cv::Mat& img, const CurveFrame& f, const CurvePlot& plot) {
  const int label_h = Ascent(kNoteScale);
  std::vector<Note> notes;
  for (double v : plot.hlines) {
    if (!std::isfinite(v)) continue;
    const double py = f.ToPy(v);
    DrawDashed(img, {static_cast<double>(f.plot_x), py}, {static_cast<double>(f.plot_x + f.plot_w - 1), py},
               kReferenceColour);
    const std::string s = FormatNumber(v, 6);
    const int tx = f.plot_x + f.plot_w - 4 - MeasureText(s, kNoteScale).width;
    const int ty = py - label_h - 4 < f.plot_y ? static_cast<int>(py) + label_h + 4 : static_cast<int>(py) - 4;
    notes.push_back({s, tx, ty});
  }
  for (double v : plot.vlines) {
    if (!std::isfinite(v)) continue;
    const double px = f.ToPx(v);
    DrawDashed(img, {px, static_cast<double>(f.plot_y)}, {px, static_cast<double>(f.plot_y + f.plot_h - 1)},
               kReferenceColour);
    const std::string s = FormatNumber(v, 6);
    const int w = MeasureText(s, kNoteScale).width;
    const int tx = px + 4 + w > f.plot_x + f.plot_w - 2 ? static_cast<int>(px) - 4 - w : static_cast<int>(px) + 4;
    notes.push_back({s, tx, f.plot_y + label_h + 4});
  }
  return notes;
}

// A polyline through the finite points, broken at non-finite ones (a lone
// point is a dot), anti-aliased at sub-pixel precision.
void DrawCurve(cv::Mat& img, const CurveFrame& f, const std::vector<double>& cx, const std::vector<double>& cy,
               const cv::Scalar& colour) {
  const double fixed_scale = 1 << kSubpixelShift;
  const auto fixed = [&](double px, double py) {
    return cv::Point(static_cast<int>(std::lround(px * fixed_scale)), static_cast<int>(std::lround(py * fixed_scale)));
  };
  std::vector<cv::Point> run;
  const auto flush = [&]() {
    if (run.size() == 1) cv::circle(img, run[0], 2 << kSubpixelShift, colour, cv::FILLED, cv::LINE_AA, kSubpixelShift);
    if (run.size() > 1) cv::polylines(img, run, false, colour, 2, cv::LINE_AA, kSubpixelShift);
    run.clear();
  };
  for (std::size_t i = 0; i < cx.size(); ++i) {
    if (std::isfinite(cx[i]) && std::isfinite(cy[i]))
      run.push_back(fixed(f.ToPx(cx[i]), f.ToPy(cy[i])));
    else
      flush();
  }
  flush();
}

// Clears anything drawn outside the plot area (thick lines at the edges),
// then draws the frame, the ticks, the axis titles and the title.
void FrameCurve(cv::Mat& img, const CurveFrame& f, const std::string& title, const std::string& x_label,
                const std::string& y_label) {
  const cv::Rect inside(f.plot_x, f.plot_y, f.plot_w, f.plot_h);
  cv::Mat framed(img.size(), img.type(), kBackground);
  img(inside).copyTo(framed(inside));
  img = framed;
  DrawFrame(img, f.plot_x, f.plot_y, f.plot_w, f.plot_h);
  DrawLeftTicks(img, f.y_ticks, f.plot_x - 1);
  DrawBottomTicks(img, f.x_ticks, f.plot_y + f.plot_h);
  const int x_label_y = f.plot_y + f.plot_h + 1 + kTickLength + kTickLabelGap + LineHeight(kTickScale) +
                        kAxisTitleGap + Ascent(kAxisTitleScale);
  const std::string xl = FitText(x_label, kAxisTitleScale, f.plot_w);
  DrawText(img, xl, f.plot_x + (f.plot_w - MeasureText(xl, kAxisTitleScale).width) / 2, x_label_y, kAxisTitleScale);
  if (!y_label.empty()) {
    const std::string yl = FitText(y_label, kAxisTitleScale, f.plot_h);
    DrawTextUpward(img, yl, kPad, f.plot_y + (f.plot_h - MeasureText(yl, kAxisTitleScale).width) / 2,
                   kAxisTitleScale, kUpwardTextMargin);
  }
  DrawText(img, FitText(title, kTitleScale, kCurveImageWidth - 2 * kPad), kPad, kPad + Ascent(kTitleScale),
           kTitleScale);
}

}  // namespace

// ---------------------------------------------------------------------------

void WriteMapPng(const std::string& path, int width, int height, const std::vector<float>& values,
                 const MapPlot& plot) {
  CheckMapSize(path, width, height, values.size(), "values");
  const ColourRange range = ChooseRange(values, plot, path);
  std::size_t n_masked = 0;
  for (float v : values) n_masked += std::isfinite(v) ? 0 : 1;

  // Legend lines.
  const std::string legend1 = "grey: masked (" + std::to_string(n_masked) + " of " + std::to_string(values.size()) +
                              " pixels)";
  const std::string legend2 = ToAscii("colour range " + FormatNumber(range.lo, 4) + " to " + FormatNumber(range.hi, 4) +
                                      (plot.unit.empty() ? "" : " " + plot.unit) + " (" + range.how +
                                      "), values beyond it clipped");
  const int min_text = std::min(1200, std::max({kMinMapImageWidth, MeasureText(ToAscii(plot.title), kTitleScale).width,
                                                kSwatchWidth + kSwatchGap + MeasureText(legend1, kLegendScale).width,
                                                MeasureText(legend2, kLegendScale).width}));

  // Colour bar: ticks depend on its height, its labels set the side width.
  const DisplaySize d = FitMap(width, height);
  const int bar_height = std::max(d.height, kMinColourBarHeight);
  const int bar_x = kColourBarGap;  // relative to the side block, fixed below
  std::vector<Tick> bar_ticks = MakeTicks(range.lo, range.hi, VerticalTickCount(bar_height), [&](double v) {
    return static_cast<int>(std::lround((range.hi - v) / (range.hi - range.lo) * (bar_height - 1)));
  });
  const std::string unit = ToAscii(plot.unit);
  const int unit_width = unit.empty() ? 0 : kAxisTitleGap + LineHeight(kAxisTitleScale) + 2;
  const int side_width = bar_x + kColourBarWidth + 1 + kTickLength + kTickLabelGap + WidestLabel(bar_ticks) +
                         unit_width;
  MapLayout L = LayoutMap(width, height, side_width, bar_height + 1 + LineHeight(kTickScale) / 2, min_text);
  const int legend_y1 = L.legend_top + Ascent(kLegendScale);
  const int legend_y2 = legend_y1 + LineHeight(kLegendScale) + kLegendLineGap;
  L.image_height = legend_y2 + MeasureText("Ag", kLegendScale).baseline + kPad;

  // Resample: NaN (and ±inf) masked; the mask is resampled separately and the
  // values averaged only over valid pixels (normalised averaging), so masked
  // pixels never bleed into their neighbours' colour.
  cv::Mat filled(height, width, CV_32F), valid(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    float* f = filled.ptr<float>(y);
    float* m = valid.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const float v = values[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)];
      const bool ok = std::isfinite(v);
      f[x] = ok ? v : 0.0f;
      m[x] = ok ? 1.0f : 0.0f;
    }
  }
  const bool shrink = L.plot_width < width || L.plot_height < height;
  const int interpolation = shrink ? cv::INTER_AREA : cv::INTER_NEAREST;
  cv::Mat sum, weight;
  cv::resize(filled, sum, cv::Size(L.plot_width, L.plot_height), 0, 0, interpolation);
  cv::resize(valid, weight, cv::Size(L.plot_width, L.plot_height), 0, 0, interpolation);

  cv::Mat img(L.image_height, L.image_width, CV_8UC3, kBackground);
  const double span = range.hi - range.lo;
  for (int y = 0; y < L.plot_height; ++y) {
    const float* s = sum.ptr<float>(y);
    const float* w = weight.ptr<float>(y);
    cv::Vec3b* row = img.ptr<cv::Vec3b>(L.plot_y + y) + L.plot_x;
    for (int x = 0; x < L.plot_width; ++x) {
      // A display pixel is masked when less than half its footprint is valid.
      if (!(w[x] >= 0.5f)) {
        row[x] = kNoDataGrey;
        continue;
      }
      const double v = static_cast<double>(s[x]) / static_cast<double>(w[x]);
      row[x] = MapColour(plot.colours, (v - range.lo) / span);
    }
  }
  DrawMapAxes(img, L, plot.title);

  // Colour bar, vmax at the top.
  const int bx = L.side_x + bar_x, by = L.plot_y;
  for (int y = 0; y < bar_height; ++y) {
    const cv::Vec3b c = MapColour(plot.colours, 1.0 - static_cast<double>(y) / (bar_height - 1));
    cv::Vec3b* row = img.ptr<cv::Vec3b>(by + y) + bx;
    for (int x = 0; x < kColourBarWidth; ++x) row[x] = c;
  }
  DrawFrame(img, bx, by, kColourBarWidth, bar_height);
  for (Tick& t : bar_ticks) t.pos += by;
  DrawRightTicks(img, bar_ticks, bx + kColourBarWidth);
  if (!unit.empty()) {
    const int ux = bx + kColourBarWidth + 1 + kTickLength + kTickLabelGap + WidestLabel(bar_ticks) + kAxisTitleGap;
    DrawTextUpward(img, unit, ux, by + (bar_height - MeasureText(unit, kAxisTitleScale).width) / 2, kAxisTitleScale,
                   kUpwardTextMargin);
  }

  // Legend.
  DrawSwatch(img, kPad, legend_y1, kNoDataGrey);
  DrawText(img, legend1, kPad + kSwatchWidth + kSwatchGap, legend_y1, kLegendScale);
  DrawText(img, FitText(legend2, kLegendScale, L.image_width - 2 * kPad), kPad, legend_y2, kLegendScale);
  WritePngAtomic(img, path, kOption);
}

void WriteCategoryMapPng(const std::string& path, int width, int height, const std::vector<std::uint8_t>& codes,
                         const std::vector<std::string>& names, const std::string& title) {
  CheckMapSize(path, width, height, codes.size(), "codes");

  // Codes in the legend: every named one and every one present.
  std::array<std::size_t, 256> count{};
  for (std::uint8_t c : codes) ++count[c];
  std::vector<std::size_t> shown;
  for (std::size_t c = 0; c < count.size(); ++c)
    if (c < names.size() || count[c] > 0) shown.push_back(c);
  std::vector<std::string> entries;
  for (std::size_t c : shown) {
    const std::string name = c < names.size() && !names[c].empty() ? names[c] : "code " + std::to_string(c);
    entries.push_back(ToAscii(name) + " (" + std::to_string(count[c]) + ")");
  }

  MapLayout L = LayoutMap(width, height, 0, 0, std::min(1200, std::max(kMinMapImageWidth,
                                                                        MeasureText(ToAscii(title), kTitleScale).width)));
  // Legend entries flow left to right, wrapping at the image's right margin.
  struct Placed {
    int x = 0, line = 0;
  };
  std::vector<Placed> placed;
  const int usable = L.image_width - 2 * kPad;
  int x = 0, line = 0;
  for (const std::string& e : entries) {
    const int w = std::min(usable, kSwatchWidth + kSwatchGap + MeasureText(e, kLegendScale).width);
    if (x > 0 && x + w > usable) {
      x = 0;
      ++line;
    }
    placed.push_back({kPad + x, line});
    x += w + kEntryGap;
  }
  const int line_step = LineHeight(kLegendScale) + kLegendLineGap;
  const int first_baseline = L.legend_top + Ascent(kLegendScale);
  L.image_height = first_baseline + line * line_step + MeasureText("Ag", kLegendScale).baseline + kPad;

  // Each display pixel shows the most frequent code of its footprint (ties to
  // the higher code, so rare failure codes survive against "valid").
  cv::Mat img(L.image_height, L.image_width, CV_8UC3, kBackground);
  const double sx = static_cast<double>(width) / L.plot_width, sy = static_cast<double>(height) / L.plot_height;
  std::array<std::size_t, 256> votes{};
  std::vector<std::uint8_t> seen;
  for (int py = 0; py < L.plot_height; ++py) {
    int y0 = static_cast<int>(std::floor(py * sy)), y1 = static_cast<int>(std::ceil((py + 1) * sy - 1e-9));
    y0 = std::clamp(y0, 0, height - 1);
    y1 = std::clamp(std::max(y1, y0 + 1), 1, height);
    cv::Vec3b* row = img.ptr<cv::Vec3b>(L.plot_y + py) + L.plot_x;
    for (int px = 0; px < L.plot_width; ++px) {
      int x0 = static_cast<int>(std::floor(px * sx)), x1 = static_cast<int>(std::ceil((px + 1) * sx - 1e-9));
      x0 = std::clamp(x0, 0, width - 1);
      x1 = std::clamp(std::max(x1, x0 + 1), 1, width);
      seen.clear();
      for (int yy = y0; yy < y1; ++yy)
        for (int xx = x0; xx < x1; ++xx) {
          const std::uint8_t c =
              codes[static_cast<std::size_t>(yy) * static_cast<std::size_t>(width) + static_cast<std::size_t>(xx)];
          if (votes[c]++ == 0) seen.push_back(c);
        }
      std::uint8_t best = seen.front();
      for (std::uint8_t c : seen) {
        if (votes[c] > votes[best] || (votes[c] == votes[best] && c > best)) best = c;
      }
      for (std::uint8_t c : seen) votes[c] = 0;
      row[px] = CategoryColour(best);
    }
  }
  DrawMapAxes(img, L, title);
  for (std::size_t k = 0; k < entries.size(); ++k) {
    const int baseline = first_baseline + placed[k].line * line_step;
    DrawSwatch(img, placed[k].x, baseline, CategoryColour(shown[k]));
    const int tx = placed[k].x + kSwatchWidth + kSwatchGap;
    DrawText(img, FitText(entries[k], kLegendScale, L.image_width - kPad - tx), tx, baseline, kLegendScale);
  }
  WritePngAtomic(img, path, kOption);
}

void WriteCurvePng(const std::string& path, const std::vector<double>& x, const std::vector<double>& y,
                   const CurvePlot& plot) {
  CheckCurve(path, x, y, plot);
  const std::string title = ToAscii(plot.title), x_label = ToAscii(plot.x_label), y_label = ToAscii(plot.y_label);
  const CurveFrame frame = LayOutCurve(RangesOfCurve(path, x, y, plot), y_label);
  cv::Mat img(kCurveImageHeight, kCurveImageWidth, CV_8UC3, kBackground);
  // Bars under the reference lines, curves over them; labels last.
  if (plot.bars) DrawBars(img, frame, x, y);
  const std::vector<Note> notes = DrawReferenceLines(img, frame, plot);
  if (!plot.bars) DrawCurve(img, frame, x, y, kCurveColour);
  if (!plot.overlay_x.empty()) DrawCurve(img, frame, plot.overlay_x, plot.overlay_y, kOverlayColour);
  for (const Note& n : notes) DrawTextHalo(img, n.text, n.x, n.baseline_y, kNoteScale, kReferenceColour);
  FrameCurve(img, frame, title, x_label, y_label);
  WritePngAtomic(img, path, kOption);
}

}  // namespace filmcolor
