// PNG quick-looks of inversion results: false-colour
// maps with a colour bar and units, histograms, curves.  All written through
// AtomicOutput; text in OpenCV Hershey fonts (ASCII only: "theta_m", "dE00").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace filmcolor {

enum class ColourMap { kViridis, kDiverging };

struct MapPlot {
  std::string title;       // e.g. "facet tilt theta_m"
  std::string unit;        // colour-bar label, e.g. "deg"
  ColourMap colours = ColourMap::kViridis;
  double vmin = 0, vmax = 0;  // vmin == vmax → from the data (2nd–98th percentile)
};
// values [y][x]; NaN pixels (masked) drawn mid-grey, explained in a legend line.
void WriteMapPng(const std::string& path, int width, int height, const std::vector<float>& values,
                 const MapPlot& plot);

// Integer-coded map (the mask) with one named colour per code and a legend.
void WriteCategoryMapPng(const std::string& path, int width, int height, const std::vector<std::uint8_t>& codes,
                         const std::vector<std::string>& names, const std::string& title);

struct CurvePlot {
  std::string title, x_label, y_label;
  std::vector<double> hlines;  // dashed horizontal reference lines (e.g. ΔE00 = 15)
  std::vector<double> vlines;  // dashed vertical markers (e.g. the minimum)
  bool bars = false;           // draw as a histogram (x = bin centres)
  // Optional second curve drawn over the first (e.g. a fitted density).
  std::vector<double> overlay_x, overlay_y;
};
void WriteCurvePng(const std::string& path, const std::vector<double>& x, const std::vector<double>& y,
                   const CurvePlot& plot);

}  // namespace filmcolor
