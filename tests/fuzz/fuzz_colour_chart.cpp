// Fuzz target: the colour-chart reference file of `invert calibrate` and
// `lutgen scene --chart` (common/io/colour_chart_io.h,
// ReadColorCheckerReference; CSV of wavelength_nm and 24 patch columns).  A
// reference that reads must keep its promises: 24 named patches, one
// reflectance per wavelength of its grid in each, every reflectance finite
// in [0, 1.5], and a grid of at least two ascending wavelengths.
// Seeds: corpus/colour_chart (the shipped Ohta 1997 reference cut to a few
// rows, with comments and CRLF line ends).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/io/colour_chart_io.h"
#include "fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = filmcolor_fuzz::WriteScratchFile("reference.csv", data, size);
  return filmcolor_fuzz::RefusingInputErrors([&] {
    const filmcolor::ColourChartReference chart = filmcolor::ReadColorCheckerReference(path);
    filmcolor_fuzz::CheckPromise(chart.patch_names.size() == 24 && chart.reflectance.size() == 24,
                                 "an accepted reference has 24 patches");
    const std::size_t n = chart.grid.size();
    filmcolor_fuzz::CheckPromise(n >= 2 && chart.grid.step_nm > 0, "the grid has two or more ascending wavelengths");
    for (const std::vector<double>& patch : chart.reflectance) {
      filmcolor_fuzz::CheckPromise(patch.size() == n, "each patch has one reflectance per wavelength of the grid");
      for (const double r : patch)
        filmcolor_fuzz::CheckPromise(std::isfinite(r) && r >= 0 && r <= 1.5, "reflectances are finite, in [0, 1.5]");
    }
  });
}
