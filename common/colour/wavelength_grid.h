// Wavelength grids and sampled spectra.
//
// A `WavelengthGrid` is a uniform grid (start, step, end) in nanometres,
// inclusive of `end` (pbrt-v4 `DenselySampledSpectrum`, colour-science
// `SpectralShape`).  Combining spectra on different grids is an error, never a
// silent resampling.  `TabulatedFunction` holds (x, y) samples and
// interpolates linearly; asking for x outside the samples' range is an
// `InputError` naming the data's source and both ranges.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace filmcolor {

struct WavelengthGrid {
  double start_nm = 380.0;
  double step_nm = 5.0;
  double end_nm = 780.0;

  // Validates start < end, step > 0, and that end lies on the grid (to 1e-9 nm).
  // Throws InputError naming `what` (e.g. "--wavelengths") otherwise.
  static WavelengthGrid Make(double start_nm, double step_nm, double end_nm,
                             const std::string& what = "wavelength grid");
  // Parses "START:END:STEP" in nm, e.g. "380:780:5".
  static WavelengthGrid Parse(const std::string& text, const std::string& what);

  std::size_t size() const;
  double at(std::size_t i) const { return start_nm + step_nm * static_cast<double>(i); }
  std::vector<double> Wavelengths() const;
  // The grid with half the step over the same range.
  WavelengthGrid Halved() const { return WavelengthGrid{start_nm, step_nm / 2, end_nm}; }
  std::string ToString() const;  // "380:780:5"
  bool operator==(const WavelengthGrid& o) const;
  bool operator!=(const WavelengthGrid& o) const { return !(*this == o); }
};

// Values on a grid.  Arithmetic between spectra checks that the grids agree.
struct SampledSpectrum {
  WavelengthGrid grid;
  std::vector<double> values;  // values[i] at grid.at(i)

  SampledSpectrum() = default;
  SampledSpectrum(const WavelengthGrid& g, std::vector<double> v);
  std::size_t size() const { return values.size(); }
  double operator[](std::size_t i) const { return values[i]; }
};

// Throws InputError "combining spectra on different wavelength grids ..." when
// a and b differ.
void CheckSameGrid(const WavelengthGrid& a, const WavelengthGrid& b, const std::string& what);

// Piecewise-linear function of wavelength from tabulated samples.
class TabulatedFunction {
 public:
  TabulatedFunction() = default;
  // x must be strictly ascending (an InputError naming `source` otherwise) and
  // every y finite.
  TabulatedFunction(std::vector<double> x, std::vector<double> y, std::string source);

  double min_x() const { return x_.front(); }
  double max_x() const { return x_.back(); }
  bool empty() const { return x_.empty(); }
  const std::string& source() const { return source_; }
  const std::vector<double>& x() const { return x_; }
  const std::vector<double>& y() const { return y_; }

  // Linear interpolation.  x outside [min_x, max_x] (beyond 1e-9 nm) throws an
  // InputError that names the source and both ranges.
  double operator()(double x) const;
  // Samples the function on every wavelength of the grid (same range rule).
  SampledSpectrum Sample(const WavelengthGrid& grid) const;

 private:
  std::vector<double> x_, y_;
  std::string source_;
};

}  // namespace filmcolor
