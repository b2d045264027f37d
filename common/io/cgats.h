// A small reader for the CGATS.17 text files that Debian's `colord-data`
// installs under /usr/share/colord (colour-matching functions *.cmf and
// illuminant spectra *.sp).  Only what those spectral files use is supported:
// keyword lines, SPECTRAL_START_NM / SPECTRAL_END_NM / SPECTRAL_BANDS, one
// BEGIN_DATA_FORMAT block of SPEC_<nm> field names and a BEGIN_DATA block of
// NUMBER_OF_SETS rows.
#pragma once

#include <string>
#include <vector>

namespace filmcolor {

struct CgatsSpectralFile {
  std::string path;
  std::vector<double> wavelength_nm;       // from the SPEC_<nm> field names
  std::vector<std::vector<double>> sets;   // sets[s][i] at wavelength_nm[i]
};

// Throws InputError naming the file for anything malformed; a missing file
// gets a message naming `missing_hint` (e.g. "install Debian's colord-data").
CgatsSpectralFile ReadCgatsSpectral(const std::string& path, const std::string& missing_hint);

}  // namespace filmcolor
