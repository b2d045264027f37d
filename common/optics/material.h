// Optical materials: complex refractive index N(λ) = n + i·k, k ≥ 0 for
// absorption, with plane-wave phase exp(i(k·r − ωt)) (docs/model.md §1).  This is
// the one place the sign convention is written down; every module uses it.
//
// Sources: built-in dispersion formulas (each cited beside its code),
// samples (a table's stored constants), and files (common/io/material_file.h).
// Tabulated data are interpolated linearly in wavelength.  A wavelength outside
// a material's range is an InputError naming the file and both ranges.
#pragma once

#include <complex>
#include <memory>
#include <string>
#include <vector>

#include "common/colour/wavelength_grid.h"

namespace filmcolor {

using ComplexIndex = std::complex<double>;  // N = n + i k, k >= 0 absorbs

class Material {
 public:
  virtual ~Material() = default;
  // N at wavelength λ (nm).  Throws InputError outside [min_nm, max_nm].
  virtual ComplexIndex Index(double lambda_nm) const = 0;
  // Identifier stored in table provenance, e.g. "builtin:Ti-Rakic1998-LD" or
  // "file:/path/Ti_Johnson1974.yml".
  virtual std::string Id() const = 0;
  // Hash of the source file's bytes (FNV-1a 64-bit, 16 hex digits), or "" for
  // built-in formulas.
  virtual std::string SourceHash() const { return ""; }
  virtual double MinWavelengthNm() const = 0;
  virtual double MaxWavelengthNm() const = 0;
};

// Multiplies N by a real scale factor (anodic films are often less dense than
// the reference data; docs/model.md §2, "Materials").  scale must be finite and > 0.
std::shared_ptr<const Material> ScaleIndex(std::shared_ptr<const Material> base, double scale);

// Porous film: `base` mixed with voids of a real index `void_index` (the
// ambient medium) by the two-phase Bruggeman effective-medium approximation
// (Bruggeman 1935, Ann. Phys. 416, 636; formula and root choice in
// material.cpp).  void_fraction f is the volume fraction of voids: f = 0 gives
// the base index, f → 1 tends to void_index.  f must be finite and in [0, 1),
// void_index finite and ≥ 1; otherwise InputError.
std::shared_ptr<const Material> BruggemanMix(std::shared_ptr<const Material> base, double void_fraction,
                                             double void_index = 1.0);

// Built-in names (case-sensitive), listed by BuiltinMaterialNames():
//   "Ti-Rakic1998-LD"  Rakić et al. 1998 Lorentz–Drude Ti (default substrate)
//   "Ti-Rakic1998-BB"  Rakić et al. 1998 Brendel–Bormann Ti
//   "TiO2-Bodurov2016" Bodurov 2016 anatase Sellmeier (default film)
//   "TiO2-Devore1951-o" Devore 1951 rutile ordinary ray
//   "air"              N = 1
std::vector<std::string> BuiltinMaterialNames();
// The built-in material of that name, or nullptr.
std::shared_ptr<const Material> BuiltinMaterial(const std::string& name);

// A tabulated material from samples (e.g. a table's /materials, the optical
// constants a table was made with): linear interpolation, exact at the
// samples; the range is the samples' range.
std::shared_ptr<const Material> MaterialFromSamples(const std::string& id, const std::string& source_hash,
                                                    const std::vector<double>& wavelength_nm,
                                                    const std::vector<double>& n, const std::vector<double>& k);

// N at every grid wavelength.  Throws InputError (naming the material and both
// ranges) if the grid leaves the material's range, or if n or k is not finite.
std::vector<ComplexIndex> SampleIndex(const Material& m, const WavelengthGrid& grid);


}  // namespace filmcolor
