// Fuzz target: the table reader (common/io/table_io.h) on arbitrary bytes.
// The bytes are written to a file and read as a table: the axes alone
// (ReadTableAxes), then the whole table with reflectance, then a one-D0,
// one-α slice without XYZ, as invert reads it.  Each read either refuses the
// file with an InputError or returns a table that keeps the promises of
// table_promises.h.  Seeds: tables made by lutgen in the build
// (tests/fuzz/CMakeLists.txt).
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/io/table_io.h"
#include "fuzz_target.h"
#include "table_promises.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = filmcolor_fuzz::WriteScratchFile("table.h5", data, size);
  return filmcolor_fuzz::RefusingInputErrors([&] {
    const filmcolor::TableAxes axes = filmcolor::ReadTableAxes(path);
    filmcolor_fuzz::CheckPromise(axes.nD0() > 0 && axes.nAlpha() > 0, "ReadTableAxes gave an empty axis");
    filmcolor::TableSelection whole;
    whole.read_reflectance = true;
    filmcolor_fuzz::CheckTablePromises(filmcolor::ReadTableHdf5(path, whole), true);
    filmcolor::TableSelection slice;
    slice.d0_range = {{axes.nD0() - 1, axes.nD0()}};
    slice.alpha_range = {{0, 1}};
    slice.read_xyz = false;
    filmcolor_fuzz::CheckTablePromises(filmcolor::ReadTableHdf5(path, slice), false);
  });
}
