// What a material that a material file gave must do, for the two material
// fuzz targets: a finite wavelength range min <= max, and at its ends and
// middle either a finite N = n + ik or an InputError naming the file
// (common/io/material_file.h; a formula without a real n there is refused).
#pragma once

#include <cmath>
#include <memory>

#include "common/optics/material.h"
#include "fuzz_target.h"

namespace filmcolor_fuzz {

inline void CheckMaterialPromises(const std::shared_ptr<const filmcolor::Material>& m) {
  CheckPromise(m != nullptr, "a null material");
  const double lo = m->MinWavelengthNm(), hi = m->MaxWavelengthNm();
  CheckPromise(std::isfinite(lo) && std::isfinite(hi) && lo <= hi, "a finite wavelength range min <= max");
  for (const double lambda_nm : {lo, 0.5 * (lo + hi), hi}) {
    const filmcolor::ComplexIndex N = m->Index(lambda_nm);
    CheckPromise(std::isfinite(N.real()) && std::isfinite(N.imag()), "a finite index inside the range");
  }
}

}  // namespace filmcolor_fuzz
