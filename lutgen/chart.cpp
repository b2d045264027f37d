#include "lutgen/chart.h"

#include <algorithm>
#include <cmath>

#include "common/table/axis_lookup.h"
#include "common/core/errors.h"
#include "common/core/text.h"
#include "common/plot/plot_canvas.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

// Style (common/plot_canvas.h) plus the chart's own.
constexpr double kSubtitleScale = 0.5;
constexpr int kLabelDigits = 6;  // significant digits of the numbers in titles and messages (%g)
const cv::Vec3b kInvalidHatch(64, 64, 64);     // diagonal hatch over invalid cells (kNoDataGrey)
constexpr int kHatchPeriod = 8;                // hatch: 2 of every 8 diagonals dark
constexpr int kHatchWidth = 2;
constexpr int kRowTitleMargin = 2;             // px around the turned row-axis title
constexpr int kMinPlotPx = 64, kMaxPlotPx = 8192;

// Plot extent along one axis: equal integer cells when that stays within
// 0.8–1.25 × the request, else exactly the request (nearest node per pixel).
int PlotExtent(std::size_t n, int requested) {
  const int cell = IntegerCellSize(n, requested);
  return cell > 0 ? cell * static_cast<int>(n) : requested;
}

std::size_t NodeAt(int offset, std::size_t n, int extent) {
  // Pixel centre offset + ½ in node units; clamp guards the last pixel.
  const double f = (offset + 0.5) * static_cast<double>(n) / extent;
  const double i = std::floor(f);
  if (i <= 0) return 0;
  return std::min(n - 1, static_cast<std::size_t>(i));
}

// Fractional node index of an axis value, piecewise linear between nodes (so
// that non-uniform axes still place ticks at the right cells).
double FractionalIndex(const std::vector<double>& v, double x) {
  if (v.size() == 1) return 0;
  const auto it = std::upper_bound(v.begin(), v.end(), x);
  std::size_t hi = static_cast<std::size_t>(it - v.begin());
  hi = std::clamp<std::size_t>(hi, 1, v.size() - 1);
  const std::size_t lo = hi - 1;
  return static_cast<double>(lo) + (x - v[lo]) / (v[hi] - v[lo]);
}

void CheckAxis(const std::vector<double>& v, const std::string& where, const std::string& name) {
  if (const std::string defect = AxisDefect(v); !defect.empty())
    throw InputError(where + ": the " + name + " axis " + defect + ", expected at least one finite value, ascending");
}

// Ticks of one axis, at most `max_ticks`: one per node when the axis has that
// few nodes (a coarse grid is labelled at its cells' centres, never between
// them), else nice values in [v.front(), v.back()].
std::vector<Tick> AxisTicks(const std::vector<double>& v, int start, int extent, int max_ticks) {
  std::vector<double> values;
  double step = 0;
  if (v.size() <= static_cast<std::size_t>(max_ticks)) {
    values = v;
    // Fewest decimals (up to 6) that show every node value exactly.
    int decimals = 0;
    for (; decimals < 6; ++decimals) {
      const double scale = std::pow(10.0, decimals);
      bool exact = true;
      for (double x : v) exact = exact && std::abs(x * scale - std::round(x * scale)) <= 1e-6 * std::max(1.0, std::abs(x * scale));
      if (exact) break;
    }
    step = std::pow(10.0, -decimals);
  } else {
    values = NiceTicks(v.front(), v.back(), max_ticks);
    step = values.size() > 1 ? values[1] - values[0] : 0;
  }
  const double n = static_cast<double>(v.size());
  return LabelTicks(values, step, [&](double t) {
    return start + static_cast<int>(std::lround((FractionalIndex(v, t) + 0.5) * extent / n - 0.5));
  });
}

struct ChartText {
  std::string row_title, col_title;  // axis titles with units
  std::string title, subtitle;       // two title lines
  std::string legend;                // legend text (after the swatch, if any)
  bool legend_swatch = false;        // draw a hatched invalid-node swatch first
};

struct Layout {
  ChartGeometry g;
  std::vector<Tick> row_ticks, col_ticks;
  TextBox title_box, subtitle_box, row_title_box, col_title_box, legend_box;
  int title_y = 0, subtitle_y = 0, col_title_y = 0, legend_y = 0, row_title_x = 0;
};

Layout ComputeLayout(const std::vector<double>& rows, const std::vector<double>& cols, const ChartOptions& opt,
                     const ChartText& text, const std::string& where, const std::string& row_name,
                     const std::string& col_name) {
  CheckAxis(rows, where, row_name);
  CheckAxis(cols, where, col_name);
  for (const auto& [name, px] : {std::pair<const char*, int>{"plot_width_px", opt.plot_width_px},
                                 std::pair<const char*, int>{"plot_height_px", opt.plot_height_px}}) {
    if (px < kMinPlotPx || px > kMaxPlotPx)
      throw InputError(where + ": chart " + name + " " + std::to_string(px) + " is out of range, expected " +
                       std::to_string(kMinPlotPx) + " to " + std::to_string(kMaxPlotPx));
  }
  Layout L;
  ChartGeometry& g = L.g;
  g.n_rows = rows.size();
  g.n_cols = cols.size();
  g.plot_width = PlotExtent(g.n_cols, opt.plot_width_px);
  g.plot_height = PlotExtent(g.n_rows, opt.plot_height_px);

  L.title_box = MeasureText("Ag" + text.title, kTitleScale);
  L.subtitle_box = MeasureText("Ag" + text.subtitle, kSubtitleScale);
  L.row_title_box = MeasureText(text.row_title, kAxisTitleScale);
  L.col_title_box = MeasureText(text.col_title, kAxisTitleScale);
  L.legend_box = MeasureText("Ag" + text.legend, kLegendScale);

  // Ticks, positioned relative to a plot origin of 0; shifted below.
  const int line_h = LineHeight(kTickScale);
  L.row_ticks = AxisTicks(rows, 0, g.plot_height, std::max(2, g.plot_height / (3 * line_h)));
  // Column labels must not overlap: fewer ticks until they are far enough
  // apart (two ticks even if those overlap).
  L.col_ticks = FittingHorizontalTicks(g.plot_width / 70,
                                       [&](int max_ticks) { return AxisTicks(cols, 0, g.plot_width, max_ticks); });

  // Margins around the plot.
  const int row_title_w = L.row_title_box.height + L.row_title_box.baseline + 2 * kRowTitleMargin;  // turned
  const int left = kPad + row_title_w + kAxisTitleGap + WidestLabel(L.row_ticks) + kTickLabelGap + kTickLength;
  const int top = kPad + L.title_box.height + L.title_box.baseline + kTitleGap + L.subtitle_box.height +
                  L.subtitle_box.baseline + 2 * kTitleGap;
  int right = 3 * kPad;
  if (!L.col_ticks.empty())
    right = std::max(right, L.col_ticks.back().label_width / 2 - (g.plot_width - 1 - L.col_ticks.back().pos) + kPad);
  const int bottom = kTickLength + kTickLabelGap + line_h + kAxisTitleGap + L.col_title_box.height +
                     L.col_title_box.baseline + 2 * kAxisTitleGap + L.legend_box.height +
                     L.legend_box.baseline + kPad;

  g.plot_x = left;
  g.plot_y = top;
  g.image_width = left + g.plot_width + right;
  g.image_height = top + g.plot_height + bottom;
  for (Tick& t : L.row_ticks) t.pos += g.plot_y;
  for (Tick& t : L.col_ticks) t.pos += g.plot_x;

  // Baselines of the text lines.
  L.title_y = kPad + L.title_box.height;
  L.subtitle_y = L.title_y + L.title_box.baseline + kTitleGap + L.subtitle_box.height;
  L.col_title_y = g.plot_y + g.plot_height + kTickLength + kTickLabelGap + line_h + kAxisTitleGap +
                  L.col_title_box.height;
  L.legend_y = L.col_title_y + L.col_title_box.baseline + 2 * kAxisTitleGap + L.legend_box.height;
  L.row_title_x = kPad;
  return L;
}

bool IsHatch(int x, int y) { return (x + y) % kHatchPeriod < kHatchWidth; }

// Renders a chart: `rgb` holds R, G, B per node [n_rows][n_cols][3];
// `invalid` [n_rows][n_cols] marks nodes drawn hatched grey.
cv::Mat RenderChart(const Layout& L, const ChartText& text, const std::vector<std::uint8_t>& rgb,
                    const std::vector<std::uint8_t>& invalid) {
  const ChartGeometry& g = L.g;
  cv::Mat img(g.image_height, g.image_width, CV_8UC3, kBackground);

  // Colour cells: each pixel shows its nearest node.
  std::vector<std::size_t> col_of(static_cast<std::size_t>(g.plot_width));
  for (int x = 0; x < g.plot_width; ++x) col_of[static_cast<std::size_t>(x)] = NodeAt(x, g.n_cols, g.plot_width);
  for (int y = 0; y < g.plot_height; ++y) {
    const std::size_t i = NodeAt(y, g.n_rows, g.plot_height);
    cv::Vec3b* row = img.ptr<cv::Vec3b>(g.plot_y + y) + g.plot_x;
    for (int x = 0; x < g.plot_width; ++x) {
      const std::size_t node = i * g.n_cols + col_of[static_cast<std::size_t>(x)];
      if (invalid[node]) {
        row[x] = IsHatch(x, y) ? kInvalidHatch : kNoDataGrey;
      } else {
        const std::uint8_t* c = &rgb[3 * node];
        row[x] = cv::Vec3b(c[2], c[1], c[0]);  // OpenCV stores BGR
      }
    }
  }

  // Frame just outside the plot, ticks pointing outward.
  DrawFrame(img, g.plot_x, g.plot_y, g.plot_width, g.plot_height);
  DrawLeftTicks(img, L.row_ticks, g.plot_x - 1);
  DrawBottomTicks(img, L.col_ticks, g.plot_y + g.plot_height);

  // Axis titles: columns centred under the plot, rows turned left of it.
  DrawText(img, text.col_title, g.plot_x + (g.plot_width - L.col_title_box.width) / 2, L.col_title_y, kAxisTitleScale);
  DrawTextUpward(img, text.row_title, L.row_title_x,
                 g.plot_y + (g.plot_height - L.row_title_box.width) / 2 - kRowTitleMargin, kAxisTitleScale,
                 kRowTitleMargin);

  // Title lines, left-aligned with the image margin, shortened to fit.
  const int text_width = g.image_width - 2 * kPad;
  DrawText(img, FitText(text.title, kTitleScale, text_width), kPad, L.title_y, kTitleScale);
  DrawText(img, FitText(text.subtitle, kSubtitleScale, text_width), kPad, L.subtitle_y, kSubtitleScale);

  // Legend line below the column axis title.
  int legend_x = kPad;
  if (text.legend_swatch) {
    const int sw = 28, sh = L.legend_box.height + 4;
    const int sy = L.legend_y - L.legend_box.height - 2;
    for (int y = 0; y < sh; ++y)
      for (int x = 0; x < sw; ++x)
        img.at<cv::Vec3b>(sy + y, legend_x + x) = IsHatch(x, y) ? kInvalidHatch : kNoDataGrey;
    DrawFrame(img, legend_x, sy, sw, sh);
    legend_x += sw + 8;
  }
  DrawText(img, FitText(text.legend, kLegendScale, g.image_width - kPad - legend_x), legend_x, L.legend_y, kLegendScale);
  return img;
}

std::string Attr(const Table& table, const std::string& key, const std::string& fallback) {
  const auto it = table.text_attrs.find(key);
  return it != table.text_attrs.end() && !it->second.empty() ? it->second : fallback;
}

}  // namespace

std::size_t ChartGeometry::ColumnAt(int x) const { return NodeAt(x - plot_x, n_cols, plot_width); }
std::size_t ChartGeometry::RowAt(int y) const { return NodeAt(y - plot_y, n_rows, plot_height); }
int ChartGeometry::CellCentreX(std::size_t j) const {
  return plot_x + CellCentre(static_cast<double>(j), static_cast<double>(n_cols), plot_width);
}
int ChartGeometry::CellCentreY(std::size_t i) const {
  return plot_y + CellCentre(static_cast<double>(i), static_cast<double>(n_rows), plot_height);
}

// NiceTicks and FormatTick (declared in chart.h) are defined in plot_canvas.cpp.

std::array<std::uint8_t, 3> XyzToSrgb8(const Vec3& xyz, double white_Y) {
  // Scale so that the white has Y = 1, then the sRGB matrix; no chromatic
  // adaptation (both whites D65, their tiny difference ignored).
  const Vec3 xyz1 = {xyz[0] / white_Y, xyz[1] / white_Y, xyz[2] / white_Y};
  const Vec3 rgb = Multiply(XyzToLinearSrgbMatrix(), xyz1);
  // SrgbEncode8 clips to [0, 1]; a NaN would survive the clamp, so map it to 0.
  auto code = [](double c) { return SrgbEncode8(std::isfinite(c) ? c : 0.0); };
  return {code(rgb[0]), code(rgb[1]), code(rgb[2])};
}

std::array<std::uint8_t, 3> LabToSrgb8(const Vec3& lab, const Vec3& white_xyz) {
  return XyzToSrgb8(LabToXyz(lab, white_xyz), white_xyz[1]);
}

ChartGeometry ComputeChartGeometry(const std::vector<double>& row_values, const std::vector<double>& col_values,
                                   const ChartOptions& opt) {
  // The text does not change the geometry except through its line heights,
  // which do not depend on the strings' content (measured with "Ag" + text).
  ChartText text;
  text.row_title = "row";
  text.col_title = "column";
  return ComputeLayout(row_values, col_values, opt, text, opt.option, "row", "column").g;
}

void WriteMicrofacetChartPng(const Table& table, std::size_t alpha_index, const std::string& path,
                             const ChartOptions& opt) {
  const std::string where = opt.option + " " + path;
  const TableAxes& ax = table.axes;
  if (ax.nD0() == 0 || ax.nTheta() == 0 || ax.nAlpha() == 0)
    throw InputError(where + ": the table is empty (" + std::to_string(ax.nD0()) + " D0 x " +
                     std::to_string(ax.nTheta()) + " theta_m x " + std::to_string(ax.nAlpha()) +
                     " roughness values), expected at least one node");
  if (alpha_index >= ax.nAlpha())
    throw InputError(where + ": roughness index " + std::to_string(alpha_index) +
                     " is out of range, the table has " + std::to_string(ax.nAlpha()) +
                     " roughness value(s) (index 0 to " + std::to_string(ax.nAlpha() - 1) + ")");
  if (table.lab.size() != 3 * ax.NodeCount() || table.valid.size() != ax.NodeCount())
    throw InputError(where + ": the table is inconsistent: " + std::to_string(table.lab.size()) +
                     " Lab values and " + std::to_string(table.valid.size()) + " validity flags, expected " +
                     std::to_string(3 * ax.NodeCount()) + " and " + std::to_string(ax.NodeCount()));
  const Vec3 white = {table.white_xyz[0], table.white_xyz[1], table.white_xyz[2]};
  if (!(white[1] > 0) || !std::isfinite(white[0] + white[1] + white[2]))
    throw InputError(where + ": the table's white XYZ (" + FormatNumber(white[0], kLabelDigits) + ", " +
                     FormatNumber(white[1], kLabelDigits) + ", " + FormatNumber(white[2], kLabelDigits) +
                     ") is not a valid white, expected Y > 0");

  const double alpha = ax.roughness[alpha_index];
  ChartText text;
  text.row_title = "macro thickness D0 (nm)";
  text.col_title = "facet tilt theta_m (deg)";
  text.title = ToAscii(opt.title.empty() ? "Microfacet thin-film model (paper Fig. 4.1)" : opt.title);
  std::string sub = "alpha = " + FormatNumber(alpha, kLabelDigits);
  const std::string film = Attr(table, "film", table.film.id), substrate = Attr(table, "substrate", table.substrate.id);
  if (!film.empty()) sub += "   film: " + film;
  if (!substrate.empty()) sub += "   substrate: " + substrate;
  sub += "   L = " + FormatNumber(table.facet_length_nm, kLabelDigits) + " nm";
  text.subtitle = ToAscii(sub);

  // Node colours for this α, [nD0][nθ].
  const std::size_t nr = ax.nD0(), nc = ax.nTheta();
  std::vector<std::uint8_t> rgb(3 * nr * nc, 0), invalid(nr * nc, 0);
  std::size_t n_invalid = 0;
  for (std::size_t i = 0; i < nr; ++i) {
    for (std::size_t j = 0; j < nc; ++j) {
      const std::size_t node = table.NodeIndex(i, j, alpha_index), cell = i * nc + j;
      const Vec3 lab = {table.lab[3 * node], table.lab[3 * node + 1], table.lab[3 * node + 2]};
      if (!table.valid[node] || !std::isfinite(lab[0] + lab[1] + lab[2])) {
        invalid[cell] = 1;
        ++n_invalid;
        continue;
      }
      const auto c = LabToSrgb8(lab, white);
      std::copy(c.begin(), c.end(), &rgb[3 * cell]);
    }
  }
  text.legend_swatch = true;
  text.legend = "invalid node (D < 0, beyond escape cutoff, or too dark): " + std::to_string(n_invalid) + " of " +
                std::to_string(nr * nc);

  const Layout L = ComputeLayout(ax.d0_nm, ax.theta_m_deg, opt, text, where, "D0", "theta_m");
  WritePngAtomic(RenderChart(L, text, rgb, invalid), path, opt.option, "chart");
}

void WritePrincipleChartPng(const FacetFilmModel& model, const std::vector<double>& thickness_nm,
                            const std::vector<double>& incidence_deg, const std::string& path,
                            const ChartOptions& opt) {
  const std::string where = opt.option + " " + path;
  ChartText text;
  text.row_title = "film thickness D (nm)";
  text.col_title = "incidence angle theta_0 (deg)";
  text.title = ToAscii(opt.title.empty() ? "Principle model: parallel film, mirror interfaces (paper Fig. 2.5)"
                                           : opt.title);
  const FacetModelConfig& cfg = model.config();
  text.subtitle = ToAscii("film: " + (cfg.film ? cfg.film->Id() : std::string("?")) +
                            "   substrate: " + (cfg.substrate ? cfg.substrate->Id() : std::string("?")) +
                            "   N0 = " + FormatNumber(cfg.ambient_index, kLabelDigits));
  text.legend = "D65, CIE 1931 2 deg, " + cfg.grid.ToString() + " nm; unpolarised; sRGB, out-of-gamut clipped";

  // Validates the axes (empty, non-finite, not ascending) before any work.
  const Layout L = ComputeLayout(thickness_nm, incidence_deg, opt, text, where, "thickness", "incidence angle");
  if (thickness_nm.front() < 0)
    throw InputError(where + ": thickness " + FormatNumber(thickness_nm.front(), kLabelDigits) +
                     " nm is negative, expected >= 0");
  if (!(incidence_deg.front() > -90) || !(incidence_deg.back() < 90))
    throw InputError(where + ": incidence angles " + FormatNumber(incidence_deg.front(), kLabelDigits) + " to " +
                     FormatNumber(incidence_deg.back(), kLabelDigits) + " deg leave the range (-90, 90) deg");

  const std::size_t nr = thickness_nm.size(), nc = incidence_deg.size(), nl = model.grid().size();
  std::vector<double> theta0_rad(nc);
  for (std::size_t j = 0; j < nc; ++j) theta0_rad[j] = DegToRad(incidence_deg[j]);
  const Vec3& white = model.white_xyz();
  std::vector<std::uint8_t> rgb(3 * nr * nc, 0), invalid(nr * nc, 0);

  const long n_rows = static_cast<long>(nr);
#pragma omp parallel
  {
    std::vector<double> R(nl);
#pragma omp for schedule(dynamic)
    for (long ii = 0; ii < n_rows; ++ii) {
      const std::size_t i = static_cast<std::size_t>(ii);
      for (std::size_t j = 0; j < nc; ++j) {
        // R(λ) → XYZ (w = 1) → Lab relative to the model's white → sRGB.
        model.PrincipleReflectance(thickness_nm[i], theta0_rad[j], R.data());
        const Vec3 xyz = model.ReflectanceToXyzScaled(R.data(), 1.0);
        const Vec3 lab = XyzToLab(xyz, white);
        const std::size_t cell = i * nc + j;
        if (!std::isfinite(lab[0] + lab[1] + lab[2])) {
          invalid[cell] = 1;
          continue;
        }
        const auto c = LabToSrgb8(lab, white);
        std::copy(c.begin(), c.end(), &rgb[3 * cell]);
      }
    }
  }
  if (std::find(invalid.begin(), invalid.end(), std::uint8_t{1}) != invalid.end()) {
    text.legend_swatch = true;
    text.legend = "non-finite colour (never expected); " + text.legend;
  }
  WritePngAtomic(RenderChart(L, text, rgb, invalid), path, opt.option, "chart");
}

}  // namespace filmcolor
