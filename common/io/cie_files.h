// The CIE tables from Debian's colord-data files (CGATS.17, common/io/cgats.h):
// the 1931 2° colour-matching functions and the D65 spectrum.
#pragma once

#include <string>

#include "common/colour/cie_data.h"

namespace filmcolor {

// The default colord-data folder.
inline constexpr const char* kColordDataDir = "/usr/share/colord";

// Reads the two colord-data files below `colord_dir`.  A missing file is an
// InputError that names it and says to install Debian's `colord-data`.
CieData LoadCieData(const std::string& colord_dir = kColordDataDir);

}  // namespace filmcolor
