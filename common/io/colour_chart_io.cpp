#include "common/io/colour_chart_io.h"
#include "common/io/whole_file.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/core/text.h"

#ifndef FILMCOLOR_COLORCHECKER_REFERENCE
#error "FILMCOLOR_COLORCHECKER_REFERENCE (the shipped reference file) is set by common/CMakeLists.txt"
#endif

namespace filmcolor {

std::string DefaultColorCheckerReferencePath() { return FILMCOLOR_COLORCHECKER_REFERENCE; }

ColourChartReference ReadColorCheckerReference(const std::string& path) {
  if (const std::string problem = InputFileProblem(path); !problem.empty())
    throw InputError(path + ": colour-chart reference " + problem);
  // A reference of 24 patches at 1 nm steps is about 100 kB.
  constexpr std::uint64_t kMaxReferenceBytes = std::uint64_t{16} << 20;
  const std::string text =
      ReadWholeFile(path, "the colour-chart reference", kMaxReferenceBytes, "the size limit of a colour-chart reference");
  const auto fail = [&](std::size_t line, const std::string& detail) {
    throw InputError(path + ":" + std::to_string(line) + ": colour-chart reference: " + detail);
  };

  ColourChartReference chart;
  std::vector<double> wavelengths;
  std::vector<std::vector<double>> columns;  // [patch][row]
  bool header = false;
  const std::vector<std::string> lines = SplitLines(text);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string line = Trim(lines[i]);
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> fields = SplitOn(line, ',');
    if (!header) {
      if (Trim(fields[0]) != "wavelength_nm")
        fail(i + 1, "expected the header 'wavelength_nm,<patch>,...', got '" + line + "'");
      for (std::size_t k = 1; k < fields.size(); ++k) chart.patch_names.push_back(Trim(fields[k]));
      if (chart.patch_names.size() != static_cast<std::size_t>(chart.rows * chart.columns))
        fail(i + 1, "has " + std::to_string(chart.patch_names.size()) + " patch columns; expected 24 (ColorChecker Classic)");
      columns.assign(chart.patch_names.size(), {});
      header = true;
      continue;
    }
    if (fields.size() != chart.patch_names.size() + 1)
      fail(i + 1, "has " + std::to_string(fields.size()) + " fields; expected " +
                      std::to_string(chart.patch_names.size() + 1));
    double v = 0;
    if (ParseNumber(Trim(fields[0]), &v) != NumberParse::kOk) fail(i + 1, "wavelength '" + fields[0] + "' is not a finite number");
    wavelengths.push_back(v);
    for (std::size_t k = 1; k < fields.size(); ++k) {
      if (ParseNumber(Trim(fields[k]), &v) != NumberParse::kOk || v < 0 || v > 1.5)
        fail(i + 1, "reflectance of '" + chart.patch_names[k - 1] + "' is '" + Trim(fields[k]) +
                        "'; expected a finite number in [0, 1.5]");
      columns[k - 1].push_back(v);
    }
  }
  if (!header || wavelengths.size() < 2) throw InputError(path + ": colour-chart reference: no data rows");
  const double step = wavelengths[1] - wavelengths[0];
  for (std::size_t k = 1; k < wavelengths.size(); ++k)
    if (std::abs(wavelengths[k] - wavelengths[0] - step * static_cast<double>(k)) > 1e-9)
      throw InputError(path + ": colour-chart reference: the wavelengths are not uniformly spaced and ascending (at " +
                       FormatNumber(wavelengths[k]) + " nm)");
  chart.grid = WavelengthGrid::Make(wavelengths.front(), step, wavelengths.back(), path + " wavelengths");
  chart.reflectance = std::move(columns);
  chart.source_id = "file:" + path;
  chart.source_hash = Fnv1a64Hex(text);
  return chart;
}

}  // namespace filmcolor
