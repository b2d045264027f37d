// Where a table's colours come from, so that a computation reads only the
// part of a table it needs (a fixed D0 or α reads one slice) without opening
// files itself: common/io/table_io.h Hdf5TableFile reads them from a file.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <utility>

#include "common/table/table.h"

namespace filmcolor {

// What part of a table to load.  Index ranges are half-open [first, last) into
// the source's axes; unset means the whole axis.
struct TableSelection {
  std::optional<std::pair<std::size_t, std::size_t>> d0_range;
  std::optional<std::pair<std::size_t, std::size_t>> alpha_range;
  bool read_xyz = true;           // false leaves Table::xyz empty
  bool read_reflectance = false;  // true loads the reflectance when the source has it
};

class TableSource {
 public:
  virtual ~TableSource() = default;
  // The whole table's axes (cheap: no colour data).
  virtual TableAxes Axes() const = 0;
  // The selected sub-table: its axes are the selected sub-axes and its
  // arrays exactly the corresponding sub-arrays.  Throws InputError for an
  // empty range or one beyond an axis.
  virtual Table Read(const TableSelection& selection) const = 0;
  // Names the source in messages (a file's path).
  virtual std::string Name() const = 0;
};

}  // namespace filmcolor
