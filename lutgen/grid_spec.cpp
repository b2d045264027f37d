#include "lutgen/grid_spec.h"

#include <cmath>

#include "common/cli/cli_util.h"
#include "common/core/errors.h"
#include "common/core/text.h"

namespace filmcolor {
namespace {

double ParseFinite(const std::string& token, const std::string& option, const std::string& text) {
  const std::optional<double> v = token.empty() ? std::nullopt : ParseWholeNumber(token);
  if (!v) throw InputError(option + ": expected START:STOP:STEP, a list A,B,C or a number, got '" + text + "'");
  if (!std::isfinite(*v)) throw InputError(option + ": values must be finite, got '" + token + "'");
  return *v;
}

double Round1e9(double v) {
  const double r = std::round(v * 1e9) / 1e9;
  return r == 0 ? 0.0 : r;  // no negative zero
}

std::vector<double> UniformAxis(double start, double stop, double step, const std::string& option,
                                std::size_t max_values) {
  if (!(step > 0)) throw InputError(option + ": step must be > 0, got " + std::to_string(step));
  if (stop < start)
    throw InputError(option + ": STOP (" + std::to_string(stop) + ") is below START (" + std::to_string(start) +
                     "); ranges must ascend");
  const double intervals = (stop - start) / step;
  const double count = std::floor(intervals + 1e-9) + 1;
  if (!(count <= static_cast<double>(max_values)))  // also NaN and counts beyond any integer type
    throw InputError(option + ": " + FormatNumber(count, 3) + " values exceed the limit of " +
                     std::to_string(max_values));
  std::vector<double> axis(static_cast<std::size_t>(count));
  for (std::size_t i = 0; i < axis.size(); ++i) axis[i] = Round1e9(start + step * static_cast<double>(i));
  return axis;
}

}  // namespace

std::vector<double> ParseAxisSpec(const std::string& text, const std::string& option, std::size_t max_values) {
  if (text.empty()) throw InputError(option + ": empty axis specification");
  if (text.find(':') != std::string::npos) {
    const auto parts = SplitOn(text, ':');
    if (parts.size() != 3)
      throw InputError(option + ": expected START:STOP:STEP, got '" + text + "'");
    return UniformAxis(ParseFinite(parts[0], option, text), ParseFinite(parts[1], option, text),
                       ParseFinite(parts[2], option, text), option, max_values);
  }
  std::vector<double> axis;
  for (const std::string& p : SplitOn(text, ',')) {
    axis.push_back(ParseFinite(p, option, text));
    if (axis.size() > 1 && !(axis.back() > axis[axis.size() - 2]))
      throw InputError(option + ": list values must be strictly ascending, got '" + text + "'");
  }
  if (axis.size() > max_values)
    throw InputError(option + ": " + std::to_string(axis.size()) + " values exceed the limit of " +
                     std::to_string(max_values));
  return axis;
}

std::vector<double> CentredAxis(double centre, double span, double step, const std::string& option) {
  if (!std::isfinite(centre) || !std::isfinite(span) || !std::isfinite(step))
    throw InputError(option + ": centre, span and step must be finite");
  if (!(span >= 0)) throw InputError(option + ": span must be >= 0 nm, got " + std::to_string(span));
  if (!(step > 0)) throw InputError(option + ": step must be > 0 nm, got " + std::to_string(step));
  const double half_steps = std::floor(span / 2 / step + 1e-9);
  return UniformAxis(centre - half_steps * step, centre + half_steps * step, step, option, 100000000);
}

}  // namespace filmcolor
