// What a table that ReadTableHdf5 accepted must hold (common/io/table_io.h,
// ReadTableHdf5's checks), for the two table fuzz targets: array sizes that
// the axes give, finite strictly ascending axes, the solver attributes in
// their ranges, materials on the wavelength grid and a finite colour at every
// valid node.  A broken promise is a finding (fuzz_target.h).
#pragma once

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

#include "common/table/table.h"
#include "fuzz_target.h"

namespace filmcolor_fuzz {

inline void CheckAxisPromise(const std::vector<double>& axis, const std::string& name) {
  CheckPromise(!axis.empty(), name + " is empty");
  for (std::size_t i = 0; i < axis.size(); ++i) {
    CheckPromise(std::isfinite(axis[i]), name + " has a non-finite value");
    CheckPromise(i == 0 || axis[i] > axis[i - 1], name + " is not strictly ascending");
  }
}

// `with_xyz`: the selection asked for XYZ.
inline void CheckTablePromises(const filmcolor::Table& t, bool with_xyz) {
  const filmcolor::TableAxes& a = t.axes;
  CheckAxisPromise(a.d0_nm, "D0 axis");
  CheckAxisPromise(a.theta_m_deg, "theta_m axis");
  CheckAxisPromise(a.roughness, "roughness axis");
  CheckPromise(a.theta_m_deg.front() > -90 && a.theta_m_deg.back() < 90, "theta_m within +-90 deg");
  CheckPromise(a.d0_nm.front() >= 0 && a.roughness.front() >= 0, "D0 and roughness >= 0");
  CheckPromise(t.lab.size() == a.NodeCount() * 3, "lab size disagrees with the axes");
  CheckPromise(t.xyz.size() == (with_xyz ? a.NodeCount() * 3 : 0), "xyz size disagrees with the axes");
  CheckPromise(t.valid.size() == a.NodeCount() && t.flags.size() == a.NodeCount(),
               "valid/flags size disagrees with the axes");
  CheckPromise(t.reflectance.empty() || t.reflectance.size() == a.SpectrumCount() * t.grid.size(),
               "reflectance size disagrees with the axes and the grid");
  CheckPromise(std::isfinite(t.facet_length_nm) && t.facet_length_nm >= 0, "facet length finite and >= 0");
  CheckPromise(std::isfinite(t.ambient_index) && t.ambient_index >= 1, "ambient index finite and >= 1");
  for (double w : t.white_xyz) CheckPromise(std::isfinite(w) && w > 0, "white point finite and > 0");
  CheckPromise(t.film.wavelength_nm.size() == t.grid.size() && t.substrate.wavelength_nm.size() == t.grid.size(),
               "material rows disagree with the wavelength grid");
  for (std::size_t i = 0; i < t.valid.size(); ++i) {
    if (!t.valid[i]) continue;
    for (int c = 0; c < 3; ++c) CheckPromise(std::isfinite(t.lab[3 * i + c]), "a valid node has a non-finite Lab");
  }
}

}  // namespace filmcolor_fuzz
