// The inversion of files (what `invert`, the tests and the benchmarks run):
// reads the image, the optional height map and truth, opens the table and
// the CIE tables, and calls Invert() (invert/inversion.h), which works on
// data only.  Reading is the run's first stage, "read_image" (and
// "read_truth" when a truth is given).
#pragma once

#include <string>

#include "common/io/image_io.h"
#include "invert/inversion.h"

namespace filmcolor {

struct InversionFiles {
  std::string image, table;
  std::string height;  // empty: no height map; a path or "file.h5:/dataset"
  HeightMapOptions height_options;
  std::string truth;   // empty: none; lutgen scene's truth.h5 (validation)
};

// Throws InputError naming the file (or the option, for the truth and the
// height map) for anything unreadable.
InversionResult InvertFiles(const InversionFiles& files, const InversionOptions& options,
                            const StageObserver& on_stage = {});

}  // namespace filmcolor
