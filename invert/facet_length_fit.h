// `invert --fit facet-length`: the facet length L of the paper's eq. 1,
// D = D0 + L tan θm, as a profiled global of paper mode's joint fit.
//
// A table is made for one L, and colour barely tells L: θm → sθm, L → L/s,
// α → α/s² leaves the colours almost unchanged (docs/model.md §2), so α and
// the scale of θm hold for the table's L only.  This fit tests that
// assumption on the frame.  For each L of a log-spaced grid over
// [lo, hi] (default L_table/2 .. 2 L_table, `points` values, the table's own
// L among them) the forward model is rebuilt from the table's optical
// constants with that L (refine.h ModelFromTable), the table regenerated on
// the same axes (table_generator.h), and the joint fit (joint_fit.h) run on
// it — D0, α and g re-optimised at each L: a profile in L.  Each L's
// per-pixel residuals are evaluated at its own optimum on the whole fit
// sample (also the colours a fit leaves out near a clip: the comparison
// needs one set of pixels for every L, and the trimmed objective's cap
// bounds what a clipped colour can add), and L is judged as every other
// global of the joint fit is
// (joint_fit.h step 3): its interval is the set of L whose paired mean rise
// over the best L satisfies mean(d) ≤ (z/2) · SE(mean d), SE clustered by
// image tile, interpolated linearly between grid points; the best L is
// refined by a parabola through the lowest grid point and its neighbours
// in log L, evaluated as one more point.  L is identifiable when the
// interval and the identifiability range (rise ≤ identifiable_de) are both
// closed on both sides within [lo, hi] — a rise at an L where D0 or α sits
// at its table axis' end does not close the range (α grows as L², so a
// long L soon needs an α beyond the table's axis); otherwise
// `facet_length_not_identifiable` — expected on most frames.
//
// What the per-pixel solve then uses: the best L when identifiable, else
// the table's L, the stated assumption (a flat valley's optimum is set by
// small systematic effects, joint_fit.h "Identifiability").  The grid's
// fits are run without the θm-column resolution and the noise-bias
// correction (they change neither the optimum's place nor the paired
// residuals by more than their own resolution); the chosen L's joint fit
// is then the ordinary one, with both.
//
// Cost: points + 1 joint fits and table generations, about (points + 1)×
// paper mode's fit (measured in bench/results/facet_length_fit.txt).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "common/colour/cie_data.h"
#include "common/optics/facet_model.h"
#include "common/table/table.h"
#include "invert/global_fit.h"
#include "invert/joint_fit.h"

namespace filmcolor {

// The quantity the fit's messages name (QuantityError).
inline constexpr char kFacetLengthFitQuantity[] = "facet-length fit";

struct FacetLengthFitOptions {
  double lo_nm = 0, hi_nm = 0;  // 0: half and twice the table's L
  int points = 9;               // log-spaced grid values, 5..33
};

// Throws a QuantityError unless 0 < lo < hi (finite), the grid has 5..33
// points and the table's L is > 0 (a table made at L = 0 has no eq. 1).
void CheckFacetLengthFitOptions(const FacetLengthFitOptions& options, double table_facet_length_nm);

struct FacetLengthFit {
  double assumed_nm = 0;  // the table's L
  double range_lo_nm = 0, range_hi_nm = 0;
  double best_nm = 0, lo_nm = 0, hi_nm = 0;  // the profile's optimum and its interval
  bool lo_open = false, hi_open = false;     // the interval reaches the range's end there
  double identifiable_lo_nm = 0, identifiable_hi_nm = 0;
  bool identifiable_lo_open = false, identifiable_hi_open = false;
  bool identifiable = false;
  // The L the per-pixel solve used: best_nm when identifiable, else assumed_nm.
  double used_nm = 0;
  double interval_level = 0.95;
  // The profile, ascending in L: the objective at each L's optimum on the
  // common sample, the paired rise over the best L and its SE, and the
  // globals there.
  std::vector<double> length_nm, objective, delta_mean, delta_se, d0_nm, roughness, gain;
  std::vector<std::uint8_t> others_at_edge;  // 1 where D0 or α sat at its table axis' end
  double seconds = 0;
};

// The fit (file comment).  `table` and `model` are the table as read and its
// forward model; `sample`, `coarse` and `joint` as for FitJointGlobals
// (neither the film index nor the white balance).  With `used_table`, the
// table regenerated at used_nm is returned there when used_nm differs from
// the table's L.
FacetLengthFit FitFacetLength(const Table& table, const FacetFilmModel& model, const CieData& cie,
                              const FitSample& sample, const FitSample& coarse, const JointFitOptions& joint,
                              const FacetLengthFitOptions& options, std::optional<Table>* used_table = nullptr);

// The model with another facet length (everything else as `model`).
FacetFilmModel WithFacetLength(const FacetFilmModel& model, const CieData& cie, double facet_length_nm);

// `table` regenerated on its own axes by `model` (the table's forward
// model) at another facet length; the table's lightness rule, or
// `min_lightness` where it has none stored.
Table TableAtFacetLength(const Table& table, const FacetFilmModel& model, const CieData& cie, double facet_length_nm,
                         double min_lightness);

}  // namespace filmcolor
