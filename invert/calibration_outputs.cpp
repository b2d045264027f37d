#include "invert/calibration_outputs.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "common/core/text.h"
#include "common/plot/plot_canvas.h"

namespace filmcolor {
namespace {

// BGR of an XYZ colour (0–100) in sRGB, clipped to the gamut.
cv::Scalar DisplayBgr(const Vec3& xyz) {
  const Vec3 linear = Multiply(XyzToLinearSrgbMatrix(), {xyz[0] / 100, xyz[1] / 100, xyz[2] / 100});
  const auto code = [](double v) { return static_cast<double>(SrgbEncode8(std::isfinite(v) ? v : 0.0)); };
  return cv::Scalar(code(linear[2]), code(linear[1]), code(linear[0]));
}

std::size_t WorstPatch(const CalibrationResult& r) {
  std::size_t worst = 0;
  for (std::size_t i = 1; i < r.patches.size(); ++i)
    if (r.patches[i].delta_e00 > r.patches[worst].delta_e00) worst = i;
  return worst;
}

}  // namespace

std::string CalibrationCsv(const CalibrationResult& r) {
  std::ostringstream os;
  os << "patch,name,row,column,x_px,y_px,pixels,r_code,g_code,b_code,r_sd,g_sd,b_sd,ref_X,ref_Y,ref_Z,ref_L,ref_a,"
        "ref_b,fit_L,fit_a,fit_b,delta_e00,least_squares_delta_e00\n";
  os << std::setprecision(8);
  for (std::size_t i = 0; i < r.patches.size(); ++i) {
    const PatchResult& p = r.patches[i];
    const PatchMeasurement& m = p.measured;
    os << i + 1 << ",\"" << p.name << "\"," << i / 6 << "," << i % 6 << "," << m.centre[0] << "," << m.centre[1] << ","
       << m.pixels;
    for (double v : m.code_mean) os << "," << v;
    for (double v : m.code_sd) os << "," << v;
    for (double v : p.reference_xyz) os << "," << v;
    for (double v : p.reference_lab) os << "," << v;
    for (double v : p.fitted_lab) os << "," << v;
    os << "," << p.delta_e00 << "," << p.least_squares_delta_e00 << "\n";
  }
  return os.str();
}

nlohmann::json CalibrationJson(const CalibrationResult& r) {
  nlohmann::json patches = nlohmann::json::array();
  for (const PatchResult& p : r.patches)
    patches.push_back({{"name", p.name},
                       {"delta_e00", p.delta_e00},
                       {"code_mean", {p.measured.code_mean[0], p.measured.code_mean[1], p.measured.code_mean[2]}},
                       {"pixels", p.measured.pixels},
                       {"reference_lab", {p.reference_lab[0], p.reference_lab[1], p.reference_lab[2]}},
                       {"fitted_lab", {p.fitted_lab[0], p.fitted_lab[1], p.fitted_lab[2]}}});
  return {{"mean_delta_e00", r.mean_delta_e00},
          {"max_delta_e00", r.max_delta_e00},
          {"median_delta_e00", r.median_delta_e00},
          {"worst_patch", r.patches.empty() ? "" : r.patches[WorstPatch(r)].name},
          {"least_squares_mean_delta_e00", r.least_squares_mean_delta_e00},
          {"least_squares_max_delta_e00", r.least_squares_max_delta_e00},
          {"refine_evaluations", r.refine_evaluations},
          {"warning", r.warning},
          {"left_out", r.left_out},
          {"gamma_fitted", r.gamma_fitted},
          {"patches", patches}};
}

void WriteCalibrationFigure(const CalibrationResult& r, const std::string& title, const std::string& path,
                            const std::string& option) {
  constexpr int kCell = 104, kGap = 10, kLabel = 22, kColumns = 6, kRows = 4;
  const int title_h = 2 * LineHeight(kTitleScale) + kTitleGap;
  const int legend_h = LineHeight(kLegendScale) + kTitleGap;
  const int width = 2 * kPad + kColumns * kCell + (kColumns - 1) * kGap;
  const int height = 2 * kPad + title_h + kRows * (kCell + kLabel) + (kRows - 1) * kGap + legend_h;
  cv::Mat img(height, width, CV_8UC3, kBackground);
  std::ostringstream head;
  head << std::fixed << std::setprecision(2) << "mean dE00 " << r.mean_delta_e00 << ", max " << r.max_delta_e00;
  if (!r.patches.empty()) head << " (" << r.patches[WorstPatch(r)].name << ")";
  DrawText(img, FitText(ToAscii(title), kTitleScale, width - 2 * kPad), kPad, kPad + Ascent(kTitleScale), kTitleScale);
  DrawText(img, FitText(head.str(), kTitleScale, width - 2 * kPad), kPad,
           kPad + LineHeight(kTitleScale) + kTitleGap / 2 + Ascent(kTitleScale), kTitleScale);
  const int top = kPad + title_h;
  for (std::size_t i = 0; i < r.patches.size() && i < static_cast<std::size_t>(kRows * kColumns); ++i) {
    const int row = static_cast<int>(i) / kColumns, col = static_cast<int>(i) % kColumns;
    const int x = kPad + col * (kCell + kGap), y = top + row * (kCell + kLabel + kGap);
    const PatchResult& p = r.patches[i];
    cv::rectangle(img, cv::Rect(x, y, kCell / 2, kCell), DisplayBgr(p.reference_xyz), cv::FILLED);
    cv::rectangle(img, cv::Rect(x + kCell / 2, y, kCell - kCell / 2, kCell), DisplayBgr(p.fitted_xyz), cv::FILLED);
    DrawFrame(img, x, y, kCell, kCell);
    std::ostringstream label;
    label << i + 1 << ": dE " << std::fixed << std::setprecision(2) << p.delta_e00;
    DrawText(img, label.str(), x, y + kCell + kLabel - 6, kLegendScale);
  }
  DrawText(img, FitText("left: reference (D65, CIE 1931 2 deg) | right: reproduced through the profile", kLegendScale,
                        width - 2 * kPad),
           kPad, height - kPad - 2, kLegendScale);
  WritePngAtomic(img, path, option, "calibration figure");
}

}  // namespace filmcolor
