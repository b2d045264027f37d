#include "common/colour/wavelength_grid.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "common/core/errors.h"
#include "common/core/text.h"

namespace filmcolor {
namespace {
constexpr double kGridTolNm = 1e-9;
}  // namespace

WavelengthGrid WavelengthGrid::Make(double start_nm, double step_nm, double end_nm,
                                    const std::string& what) {
  if (!std::isfinite(start_nm) || !std::isfinite(step_nm) || !std::isfinite(end_nm))
    throw InputError(what + ": start, end and step must be finite numbers");
  if (!(step_nm > 0)) throw InputError(what + ": step must be > 0 nm, got " + FormatNumber(step_nm));
  if (!(start_nm > 0)) throw InputError(what + ": start must be > 0 nm, got " + FormatNumber(start_nm));
  if (!(end_nm > start_nm))
    throw InputError(what + ": end (" + FormatNumber(end_nm) + " nm) must exceed start (" +
                     FormatNumber(start_nm) + " nm)");
  const double intervals = (end_nm - start_nm) / step_nm;
  if (std::abs(intervals - std::round(intervals)) * step_nm > kGridTolNm)
    throw InputError(what + ": end " + FormatNumber(end_nm) + " nm is not on the grid " +
                     FormatNumber(start_nm) + " + k*" + FormatNumber(step_nm) + " nm");
  if (intervals > 1e6) throw InputError(what + ": more than 10^6 wavelengths");
  return WavelengthGrid{start_nm, step_nm, end_nm};
}

WavelengthGrid WavelengthGrid::Parse(const std::string& text, const std::string& what) {
  const std::vector<std::string> parts = SplitOn(text, ':');
  std::optional<double> v[3];
  for (std::size_t i = 0; i < parts.size() && i < 3; ++i) v[i] = ParseWholeNumber(parts[i]);
  if (parts.size() != 3 || !v[0] || !v[1] || !v[2])
    throw InputError(what + ": expected START:END:STEP in nm (e.g. 380:780:5), got '" + text + "'");
  return Make(*v[0], *v[2], *v[1], what);
}

std::size_t WavelengthGrid::size() const {
  return static_cast<std::size_t>(std::llround((end_nm - start_nm) / step_nm)) + 1;
}

std::vector<double> WavelengthGrid::Wavelengths() const {
  std::vector<double> w(size());
  for (std::size_t i = 0; i < w.size(); ++i) w[i] = at(i);
  return w;
}

std::string WavelengthGrid::ToString() const {
  return FormatNumber(start_nm) + ":" + FormatNumber(end_nm) + ":" + FormatNumber(step_nm);
}

bool WavelengthGrid::operator==(const WavelengthGrid& o) const {
  return std::abs(start_nm - o.start_nm) <= kGridTolNm && std::abs(step_nm - o.step_nm) <= kGridTolNm &&
         std::abs(end_nm - o.end_nm) <= kGridTolNm;
}

SampledSpectrum::SampledSpectrum(const WavelengthGrid& g, std::vector<double> v)
    : grid(g), values(std::move(v)) {
  FILMCOLOR_CHECK_EQ(values.size(), grid.size());
}

void CheckSameGrid(const WavelengthGrid& a, const WavelengthGrid& b, const std::string& what) {
  if (a != b)
    throw InputError(what + ": combining spectra on different wavelength grids (" + a.ToString() +
                     " vs " + b.ToString() + " nm)");
}

TabulatedFunction::TabulatedFunction(std::vector<double> x, std::vector<double> y, std::string source)
    : x_(std::move(x)), y_(std::move(y)), source_(std::move(source)) {
  if (x_.size() != y_.size())
    throw InputError(source_ + ": " + std::to_string(x_.size()) + " abscissae but " +
                     std::to_string(y_.size()) + " values");
  if (x_.empty()) throw InputError(source_ + ": no data points");
  for (std::size_t i = 0; i < x_.size(); ++i) {
    if (!std::isfinite(x_[i]) || !std::isfinite(y_[i]))
      throw InputError(source_ + ": non-finite value at entry " + std::to_string(i + 1) +
                       " (x = " + FormatNumber(x_[i]) + ")");
    if (i > 0 && !(x_[i] > x_[i - 1]))
      throw InputError(source_ + ": wavelengths must be strictly ascending, entry " +
                       std::to_string(i + 1) + " (" + FormatNumber(x_[i]) + ") follows " +
                       FormatNumber(x_[i - 1]));
  }
}

double TabulatedFunction::operator()(double x) const {
  FILMCOLOR_CHECK(!x_.empty());
  if (!(x >= x_.front() - kGridTolNm && x <= x_.back() + kGridTolNm))
    throw InputError(source_ + ": wavelength " + FormatNumber(x) + " nm is outside the data range " +
                     FormatNumber(x_.front()) + "-" + FormatNumber(x_.back()) + " nm");
  if (x_.size() == 1) return y_[0];
  auto it = std::upper_bound(x_.begin(), x_.end(), x);
  std::size_t hi = static_cast<std::size_t>(it - x_.begin());
  hi = std::clamp<std::size_t>(hi, 1, x_.size() - 1);
  const std::size_t lo = hi - 1;
  const double t = (x - x_[lo]) / (x_[hi] - x_[lo]);
  return y_[lo] + t * (y_[hi] - y_[lo]);
}

SampledSpectrum TabulatedFunction::Sample(const WavelengthGrid& grid) const {
  if (grid.start_nm < min_x() - kGridTolNm || grid.end_nm > max_x() + kGridTolNm)
    throw InputError(source_ + ": the wavelength grid " + FormatNumber(grid.start_nm) + "-" +
                     FormatNumber(grid.end_nm) + " nm leaves the data range " + FormatNumber(min_x()) +
                     "-" + FormatNumber(max_x()) + " nm");
  std::vector<double> v(grid.size());
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = (*this)(grid.at(i));
  return SampledSpectrum(grid, std::move(v));
}

}  // namespace filmcolor
