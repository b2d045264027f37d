#include "common/plot/plot_canvas.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "common/io/opencv_include.h"

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/io/image_codecs.h"

namespace filmcolor {

// ---------------------------------------------------------------------------
// Text

TextBox MeasureText(const std::string& text, double scale) {
  int baseline = 0;
  const cv::Size s = cv::getTextSize(text, kFont, scale, 1, &baseline);
  return {s.width, s.height, baseline};
}

int LineHeight(double scale) {
  const TextBox b = MeasureText("Ag(", scale);
  return b.height + b.baseline;
}

int Ascent(double scale) { return MeasureText("Ag(", scale).height; }

std::string ToAscii(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (unsigned char c : text) {
    if (c >= 0x80) {
      // One '?' per UTF-8 sequence: skip continuation bytes.
      if ((c & 0xC0) != 0x80) out.push_back('?');
    } else {
      out.push_back(c >= 0x20 && c < 0x7F ? static_cast<char>(c) : ' ');
    }
  }
  return out;
}

std::string FitText(std::string text, double scale, int max_width) {
  if (MeasureText(text, scale).width <= max_width) return text;
  while (!text.empty() && MeasureText(text + "...", scale).width > max_width) text.pop_back();
  return text + "...";
}

void DrawText(cv::Mat& img, const std::string& text, int x, int baseline_y, double scale, const cv::Scalar& colour) {
  cv::putText(img, text, cv::Point(x, baseline_y), kFont, scale, colour, 1, cv::LINE_AA);
}

void DrawTextHalo(cv::Mat& img, const std::string& text, int x, int baseline_y, double scale,
                  const cv::Scalar& colour) {
  cv::putText(img, text, cv::Point(x, baseline_y), kFont, scale, kBackground, 4, cv::LINE_AA);
  cv::putText(img, text, cv::Point(x, baseline_y), kFont, scale, colour, 1, cv::LINE_AA);
}

void DrawTextUpward(cv::Mat& img, const std::string& text, int x, int y, double scale, int margin) {
  const TextBox b = MeasureText(text, scale);
  cv::Mat strip(b.height + b.baseline + 2 * margin, b.width + 2 * margin, CV_8UC3, kBackground);
  DrawText(strip, text, margin, margin + b.height, scale);
  cv::Mat turned;
  cv::rotate(strip, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect dst = cv::Rect(x, y, turned.cols, turned.rows) & cv::Rect(0, 0, img.cols, img.rows);
  if (dst.empty()) return;
  turned(cv::Rect(dst.x - x, dst.y - y, dst.width, dst.height)).copyTo(img(dst));
}

// ---------------------------------------------------------------------------
// Ticks

std::vector<double> NiceTicks(double lo, double hi, int max_ticks) {
  FILMCOLOR_CHECK(std::isfinite(lo) && std::isfinite(hi));
  FILMCOLOR_CHECK_LE(lo, hi);
  if (lo == hi) return {lo};
  max_ticks = std::max(max_ticks, 2);
  // Start one decade below the range / max_ticks and walk up 1, 2, 5, 10, ...
  const double raw = (hi - lo) / max_ticks;
  double decade = std::pow(10.0, std::floor(std::log10(raw)) - 1);
  for (int guard = 0; guard < 40; ++guard, decade *= 10) {
    for (double m : {1.0, 2.0, 5.0}) {
      const double step = m * decade;
      const double first = std::ceil(lo / step - 1e-9), last = std::floor(hi / step + 1e-9);
      if (last - first + 1 > max_ticks) continue;
      std::vector<double> ticks;
      for (double k = first; k <= last; ++k) ticks.push_back(k * step);
      if (ticks.empty()) ticks.push_back(lo);  // cannot happen for step ≤ range; guarded
      return ticks;
    }
  }
  return {lo, hi};
}

std::string FormatTick(double value, double step) {
  int decimals = 0;
  const double s = std::abs(step);
  if (s > 0 && s < 1) decimals = std::min(9, static_cast<int>(std::ceil(-std::log10(s) - 1e-9)));
  // One more decimal for steps such as 0.25 that the first digit cannot show.
  const double scaled = s * std::pow(10.0, decimals);
  if (s > 0 && std::abs(scaled - std::round(scaled)) > 1e-6 && decimals < 9) ++decimals;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
  std::string out = buf;
  // "-0", "-0.0": print without the sign.
  if (out[0] == '-' && out.find_first_not_of("-0.") == std::string::npos) out.erase(0, 1);
  return out;
}

std::vector<Tick> LabelTicks(const std::vector<double>& values, double step,
                             const std::function<int(double)>& to_pixel) {
  std::vector<Tick> ticks;
  ticks.reserve(values.size());
  for (double v : values) {
    Tick t;
    t.pos = to_pixel(v);
    t.label = FormatTick(v, step > 0 ? step : std::max(std::abs(v), 1.0));
    t.label_width = MeasureText(t.label, kTickScale).width;
    ticks.push_back(t);
  }
  return ticks;
}

bool LabelsOverlap(const std::vector<Tick>& ticks, int min_gap) {
  for (std::size_t i = 1; i < ticks.size(); ++i)
    if (std::abs(ticks[i].pos - ticks[i - 1].pos) < (ticks[i - 1].label_width + ticks[i].label_width) / 2 + min_gap)
      return true;
  return false;
}

std::vector<Tick> FittingHorizontalTicks(int max_ticks, const std::function<std::vector<Tick>(int)>& make_ticks,
                                         bool* fits) {
  std::vector<Tick> ticks;
  bool ok = false;
  for (int n = std::max(2, max_ticks); n >= 2 && !ok; --n) {
    ticks = make_ticks(n);
    ok = !LabelsOverlap(ticks);
  }
  if (fits) *fits = ok;
  return ticks;
}

int WidestLabel(const std::vector<Tick>& ticks) {
  int w = 0;
  for (const Tick& t : ticks) w = std::max(w, t.label_width);
  return w;
}

void DrawBottomTicks(cv::Mat& img, const std::vector<Tick>& ticks, int frame_bottom_y) {
  const int label_y = frame_bottom_y + kTickLength + kTickLabelGap + Ascent(kTickScale);
  for (const Tick& t : ticks) {
    cv::line(img, cv::Point(t.pos, frame_bottom_y + 1), cv::Point(t.pos, frame_bottom_y + kTickLength), kInk, 1,
             cv::LINE_8);
    DrawText(img, t.label, t.pos - t.label_width / 2, label_y, kTickScale);
  }
}

void DrawLeftTicks(cv::Mat& img, const std::vector<Tick>& ticks, int frame_left_x) {
  const int half = Ascent(kTickScale) / 2;
  for (const Tick& t : ticks) {
    cv::line(img, cv::Point(frame_left_x - kTickLength, t.pos), cv::Point(frame_left_x - 1, t.pos), kInk, 1,
             cv::LINE_8);
    DrawText(img, t.label, frame_left_x - kTickLength - kTickLabelGap - t.label_width, t.pos + half, kTickScale);
  }
}

void DrawRightTicks(cv::Mat& img, const std::vector<Tick>& ticks, int frame_right_x) {
  const int half = Ascent(kTickScale) / 2;
  for (const Tick& t : ticks) {
    cv::line(img, cv::Point(frame_right_x + 1, t.pos), cv::Point(frame_right_x + kTickLength, t.pos), kInk, 1,
             cv::LINE_8);
    DrawText(img, t.label, frame_right_x + kTickLength + kTickLabelGap, t.pos + half, kTickScale);
  }
}

// ---------------------------------------------------------------------------
// Geometry and frames

int IntegerCellSize(std::size_t n, int target) {
  const double cell = std::round(static_cast<double>(target) / static_cast<double>(n));
  if (cell < 1) return 0;
  const double extent = cell * static_cast<double>(n);
  return extent >= 0.8 * target && extent <= 1.25 * target ? static_cast<int>(cell) : 0;
}

int CellCentre(double index, double n, int extent) {
  return static_cast<int>(std::floor((index + 0.5) * extent / n));
}

void DrawFrame(cv::Mat& img, int x, int y, int w, int h) {
  cv::rectangle(img, cv::Point(x - 1, y - 1), cv::Point(x + w, y + h), kInk, 1, cv::LINE_8);
}

// ---------------------------------------------------------------------------
// Output

namespace {

// `img` (OpenCV's B, G, R(, A) or grey, 8 or 16 bit) as an R, G, B(, A) raster;
// false for another type.
bool MatToRaster(const cv::Mat& img, ImageRaster* raster) {
  const int channels = img.channels(), depth = img.depth();
  if (img.empty() || (depth != CV_8U && depth != CV_16U) || channels == 2 || channels > 4) return false;
  *raster = MakeRaster(img.cols, img.rows, channels, depth == CV_8U ? SampleType::kUint8 : SampleType::kUint16);
  const auto c = static_cast<std::size_t>(channels);
  const std::size_t row_samples = static_cast<std::size_t>(img.cols) * c;
  for (int y = 0; y < img.rows; ++y) {
    const std::size_t start = static_cast<std::size_t>(y) * row_samples;
    if (depth == CV_8U) std::copy_n(img.ptr<std::uint8_t>(y), row_samples, raster->u8.begin() + start);
    else std::copy_n(img.ptr<std::uint16_t>(y), row_samples, raster->u16.begin() + start);
  }
  if (channels < 3) return true;
  for (std::size_t i = 0; i < raster->pixel_count(); ++i) {  // B, G, R -> R, G, B
    if (depth == CV_8U) std::swap(raster->u8[c * i], raster->u8[c * i + 2]);
    else std::swap(raster->u16[c * i], raster->u16[c * i + 2]);
  }
  return true;
}

}  // namespace

void WritePngAtomic(const cv::Mat& img, const std::string& path, const std::string& option, const std::string& what) {
  const std::string where = option + " " + OutputPathShown(path);
  AtomicOutput out(path, option);  // checks the folder first
  ImageRaster raster;
  if (!MatToRaster(img, &raster))
    throw InputError(where + ": could not encode the " + what + " as PNG: the image is " + std::to_string(img.cols) +
                     "x" + std::to_string(img.rows) + " with " + std::to_string(img.channels()) +
                     " channels of OpenCV depth " + std::to_string(img.depth()) +
                     "; expected 8- or 16-bit grey, BGR or BGRA");
  std::vector<std::uint8_t> bytes;
  try {
    bytes = EncodePng(raster);
  } catch (const InputError& e) {
    throw InputError(where + ": libpng could not encode the " + what + " as PNG: " + e.what());
  }
  WriteFileBytes(out.temp_path(), bytes.data(), bytes.size(), where);
  out.Commit();
}

}  // namespace filmcolor
