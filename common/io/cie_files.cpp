#include "common/io/cie_files.h"

#include "common/core/errors.h"
#include "common/io/cgats.h"

namespace filmcolor {

CieData LoadCieData(const std::string& colord_dir) {
  const std::string hint = "install Debian's colord-data package: apt-get install colord-data";
  CieData cie;
  cie.cmf_path = colord_dir + "/cmf/CIE1931-2deg-XYZ.cmf";
  cie.illuminant_path = colord_dir + "/illuminant/CIE-D65.sp";
  const CgatsSpectralFile cmf = ReadCgatsSpectral(cie.cmf_path, hint);
  if (cmf.sets.size() != 3)
    throw InputError(cie.cmf_path + ": expected 3 data sets (x̄, ȳ, z̄), found " +
                     std::to_string(cmf.sets.size()));
  cie.xbar = TabulatedFunction(cmf.wavelength_nm, cmf.sets[0], cie.cmf_path + " (x-bar)");
  cie.ybar = TabulatedFunction(cmf.wavelength_nm, cmf.sets[1], cie.cmf_path + " (y-bar)");
  cie.zbar = TabulatedFunction(cmf.wavelength_nm, cmf.sets[2], cie.cmf_path + " (z-bar)");
  const CgatsSpectralFile d65 = ReadCgatsSpectral(cie.illuminant_path, hint);
  if (d65.sets.size() != 1)
    throw InputError(cie.illuminant_path + ": expected 1 data set, found " + std::to_string(d65.sets.size()));
  cie.illuminant = TabulatedFunction(d65.wavelength_nm, d65.sets[0], cie.illuminant_path);
  return cie;
}

}  // namespace filmcolor
