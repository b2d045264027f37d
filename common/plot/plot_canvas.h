// Drawing primitives shared by the PNG plots (common/chart.cpp's colour
// charts, invert/quicklook.cpp's maps and curves): one text style, colours,
// margins, text measuring and drawing (also turned 90°), ASCII sanitising,
// labelled ticks and their drawing, frames, and PNG encoding with an atomic
// write.  Internal to the library: it exposes cv::Mat.
//
// Style: OpenCV Hershey simplex, thickness 1, antialiased dark ink on white;
// a plot has a one-pixel frame just outside its area, ticks pointing outward.
// Hershey fonts have glyphs for printable ASCII only (see ToAscii).
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "common/io/opencv_include.h"

namespace filmcolor {

// ---------------------------------------------------------------------------
// Style

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickScale = 0.5;
constexpr double kAxisTitleScale = 0.55;
constexpr double kTitleScale = 0.6;
constexpr double kLegendScale = 0.5;
inline const cv::Scalar kInk(40, 40, 40);            // BGR of text, frames, ticks
inline const cv::Scalar kBackground(255, 255, 255);  // BGR
inline const cv::Vec3b kNoDataGrey(128, 128, 128);   // cells / pixels without a value

// Margins and gaps (px).
constexpr int kPad = 12;            // image margin
constexpr int kTickLength = 6;
constexpr int kTickLabelGap = 5;    // tick end to its label
constexpr int kAxisTitleGap = 10;   // tick labels to the axis title
constexpr int kTitleGap = 8;
constexpr int kMinTickLabelGap = 14;  // least space between neighbouring horizontal tick labels

// ---------------------------------------------------------------------------
// Text

struct TextBox {
  int width = 0, height = 0, baseline = 0;  // height above the baseline; baseline below it
};
TextBox MeasureText(const std::string& text, double scale);
// Height of one text line of `scale` (ascender to descender) and its part
// above the baseline; Hershey line metrics do not depend on the content.
int LineHeight(double scale);
int Ascent(double scale);

// Printable ASCII only: one '?' per non-ASCII UTF-8 sequence, control
// characters become spaces.
std::string ToAscii(const std::string& text);
// `text` shortened with "..." until it is at most `max_width` px wide.
std::string FitText(std::string text, double scale, int max_width);

// Text with its baseline starting at (x, baseline_y).
void DrawText(cv::Mat& img, const std::string& text, int x, int baseline_y, double scale,
              const cv::Scalar& colour = kInk);
// The same over a white halo, legible over lines and bars.
void DrawTextHalo(cv::Mat& img, const std::string& text, int x, int baseline_y, double scale,
                  const cv::Scalar& colour);
// Text turned 90° counter-clockwise (reads bottom to top), drawn on a white
// strip with `margin` px around the text box; (x, y) is the top-left corner
// of the turned strip, which is MeasureText(text).height + .baseline +
// 2 × margin px wide.
void DrawTextUpward(cv::Mat& img, const std::string& text, int x, int y, double scale, int margin);

// ---------------------------------------------------------------------------
// Ticks

// "Nice" tick values and their labels; declared (and documented) in
// common/chart.h, which makes them public; defined in plot_canvas.cpp.
std::vector<double> NiceTicks(double lo, double hi, int max_ticks);
std::string FormatTick(double value, double step);

struct Tick {
  int pos = 0;  // pixel along the axis (image coordinates)
  std::string label;
  int label_width = 0;  // px at kTickScale
};

// One tick per value at `to_pixel(value)`, labelled FormatTick(value, step);
// step ≤ 0 (a lone tick) labels with max(|value|, 1) as the step.
std::vector<Tick> LabelTicks(const std::vector<double>& values, double step,
                             const std::function<int(double)>& to_pixel);
// Whether neighbouring labels of ticks along a horizontal axis are closer
// than `min_gap` px.
bool LabelsOverlap(const std::vector<Tick>& ticks, int min_gap = kMinTickLabelGap);
// The ticks make_ticks(n) gives for the largest n from max(2, max_ticks)
// down to 2 whose labels do not overlap; when none fits, those of n = 2.
// *fits (if given) says which.
std::vector<Tick> FittingHorizontalTicks(int max_ticks, const std::function<std::vector<Tick>(int)>& make_ticks,
                                         bool* fits = nullptr);
int WidestLabel(const std::vector<Tick>& ticks);

// Ticks outward from a frame line (its pixel row / column given), labelled
// at kTickScale.
void DrawBottomTicks(cv::Mat& img, const std::vector<Tick>& ticks, int frame_bottom_y);
void DrawLeftTicks(cv::Mat& img, const std::vector<Tick>& ticks, int frame_left_x);
void DrawRightTicks(cv::Mat& img, const std::vector<Tick>& ticks, int frame_right_x);

// ---------------------------------------------------------------------------
// Geometry and frames

// The integer cell size (≥ 1 px) at which n cells are 0.8–1.25 × `target` px
// long, or 0 when rounding target / n gives no such size.
int IntegerCellSize(std::size_t n, int target);
// Pixel offset of the centre of cell `index` of n cells shown on `extent` px.
int CellCentre(double index, double n, int extent);

// One-pixel frame just outside the rectangle (x, y, w, h).
void DrawFrame(cv::Mat& img, int x, int y, int w, int h);

// ---------------------------------------------------------------------------
// Output

// Encodes `img` as PNG and writes it to `path` through AtomicOutput (which
// checks the folder first); InputError naming `option` and `path`, leaving no
// file, when encoding or writing fails.  `what` names the image in the
// message ("could not encode the <what> as PNG").
void WritePngAtomic(const cv::Mat& img, const std::string& path, const std::string& option,
                    const std::string& what = "image");

}  // namespace filmcolor
