// A specimen mounted tilted, seen in its height map (information and a
// flag; paper mode with a height map).
//
// In the paper's model (docs/model.md §2) the film is grown on the
// specimen, so a facet's thickness keeps eq. 1 in the specimen's frame,
// D = D0 + L tan θs, while the lobe and the angle in the film follow the
// facet's tilt against the microscope's axis.  A turn by τ within the plane
// of the facets' tilts therefore gives the colours of the untilted model at
// θm = θs + τ and D0' = D0 − L (tan(θs + τ) − tan θs) ≈ D0 − L tan τ (the
// difference is L τ θs² to first order: 0.05 nm at τ = 2°, θs = 5°), and
// leaves only the angle inside the film (θs + τ/n1 against θs + τ) to tell
// it, a weak term: the fit is as good as an untilted frame's, every θm
// shifts by τ and D0 by −L tan τ, and nothing in the colours flags it
// (lutgen/scene_mixing.h derives this; scripts/departures_study measures
// it: 2° gave every θm +2.02° and D0 −7.0 nm at the same residual).  A turn
// across that plane scales every facet's lobe by about cos^α τ, which the
// exposure gain takes up.  How a turn divides between the two depends on
// the orientation of the facets, which the colours do not give.
//
// The height map does see the turn: its best-fit plane (tilt_scale.h) tilts
// by τ.  This check reports the bounds that follow, |Δθm| ≤ τ and
// |ΔD0| ≤ L tan τ, and flags `specimen_tilt_may_bias_d0` where L tan τ'
// exceeds the reported D0 interval's half-width plus its resolution: the
// interval then need not hold the specimen's D0.  τ' = max(0, τ − z σ_q) is
// the tilt beyond what the map's quantisation can put into its plane (σ_q,
// tilt_scale.h; z = kSpecimenTiltZ, 2.576, one-sided 0.5 %): a level
// specimen's 0.1 µm map shows planes of 0.002–0.011°, which at L = 200 nm
// is 0.01–0.04 nm of D0, as much as an 8-bit frame's D0 half-width.
// What the map cannot tell apart is a turn and a relief whose own hills and
// hollows lean over the frame (0.06–0.10° SD per axis for lutgen's default
// relief before it is levelled): the flag then fires on a relief that does
// not change the colours, which is why it says "may".  The θm histogram is the
// facets' tilt against the microscope's axis; against the specimen's own
// macro normal it may be shifted by up to τ.
#pragma once

#include <limits>

namespace filmcolor {

inline constexpr double kSpecimenTiltZ = 2.576;  // Φ⁻¹(0.995)

struct SpecimenTiltCheck {
  double tilt_deg = 0, direction_deg = 0;  // the height map's best-fit plane (tilt_scale.h)
  double tilt_quantisation_sd_deg = 0;      // σ_q
  double tilt_beyond_quantisation_deg = 0;  // τ' = max(0, τ − z σ_q)
  double theta_m_shift_bound_deg = 0;      // τ
  double d0_shift_bound_nm = 0;            // L tan τ
  double d0_interval_half_width_nm = std::numeric_limits<double>::quiet_NaN();  // half-width + resolution
  bool may_bias_d0 = false;  // d0_shift_bound_nm > d0_interval_half_width_nm
};

// `tilt_deg` ≥ 0, its quantisation SD and `direction_deg` from the map's
// plane, `facet_length_nm` the table's L, the D0 interval [lo, hi] and its
// resolution (NaN: no interval, then nothing is flagged).
SpecimenTiltCheck CheckSpecimenTilt(double tilt_deg, double tilt_quantisation_sd_deg, double direction_deg,
                                    double facet_length_nm, double d0_lo_nm, double d0_hi_nm,
                                    double d0_resolution_nm);

}  // namespace filmcolor
