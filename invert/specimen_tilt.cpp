#include "invert/specimen_tilt.h"

#include <algorithm>
#include <cmath>

#include "common/core/units.h"

namespace filmcolor {

SpecimenTiltCheck CheckSpecimenTilt(double tilt_deg, double tilt_quantisation_sd_deg, double direction_deg,
                                    double facet_length_nm, double d0_lo_nm, double d0_hi_nm,
                                    double d0_resolution_nm) {
  SpecimenTiltCheck c;
  c.tilt_deg = tilt_deg;
  c.direction_deg = direction_deg;
  c.tilt_quantisation_sd_deg = std::isfinite(tilt_quantisation_sd_deg) ? tilt_quantisation_sd_deg : 0.0;
  c.tilt_beyond_quantisation_deg = std::max(0.0, tilt_deg - kSpecimenTiltZ * c.tilt_quantisation_sd_deg);
  c.theta_m_shift_bound_deg = tilt_deg;
  // Eq. 1 at a flat facet turned by τ in the facets' plane: D0' = D0 − L tan τ.
  c.d0_shift_bound_nm = facet_length_nm * std::tan(DegToRad(tilt_deg));
  const double resolution = std::isfinite(d0_resolution_nm) ? d0_resolution_nm : 0.0;
  if (std::isfinite(d0_lo_nm) && std::isfinite(d0_hi_nm)) {
    c.d0_interval_half_width_nm = 0.5 * (d0_hi_nm - d0_lo_nm) + resolution;
    c.may_bias_d0 =
        facet_length_nm * std::tan(DegToRad(c.tilt_beyond_quantisation_deg)) > c.d0_interval_half_width_nm;
  }
  return c;
}

}  // namespace filmcolor
