#include "common/table/table.h"

#include <algorithm>

namespace filmcolor {

std::size_t Table::ValidCount() const {
  return static_cast<std::size_t>(std::count(valid.begin(), valid.end(), std::uint8_t{1}));
}

std::size_t EstimateTableBytes(const TableAxes& axes, std::size_t n_lambda, bool store_reflectance) {
  const std::size_t nodes = axes.NodeCount();
  std::size_t bytes = nodes * (3 * sizeof(float) * 2 + 2 * sizeof(std::uint8_t));
  if (store_reflectance) bytes += axes.SpectrumCount() * n_lambda * sizeof(float);
  return bytes;
}

}  // namespace filmcolor
