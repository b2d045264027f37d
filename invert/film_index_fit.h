// `invert --fit film-index` (issue 6): the film's refractive index as a
// fourth global of the paper mode.  Anodic films are often less dense than
// the reference TiO2 data (MODEL.md §2, "Materials"), either
//   - scale:  N1(λ) → s · N1(λ)                       (material.h ScaleIndex), or
//   - void:   Bruggeman mixture of the film with a void fraction f of the
//             ambient medium (Bruggeman 1935; material.h BruggemanMix).
// The parameter p (s or f) is fitted with D0 and the gain g at the paper
// fit's α, by minimising the paper's step-2 objective — the mean over the fit
// sample of each pixel's best ΔE00 over θm — evaluated on θm columns
// regenerated with the forward model for each trial (p, D0): only the
// slices the fit needs are computed, never a whole table.
//
// p and D0 are nearly degenerate (the interference phase depends on the
// optical thickness n·D0; p is seen only through the Fresnel amplitudes, the
// refraction angle in the film and, for voids, the dispersion), so the
// descent runs in (p, T, g) with T = Re n_p(550 nm) · D0 the optical
// thickness, which separates them: cyclic coordinate descent, one
// golden-section search per coordinate per cycle (p on the whole range to
// 1e-4; T within ±2 % to 1e-3 nm; log g within ±10 % to 1e-3), each step kept
// only when it lowers the objective; stop after a cycle gaining less than
// 1e-4 ΔE00, or after 8 cycles.  The profile J(p) (T re-optimised at each p,
// g held, on a 9-point grid) is returned for the report.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/facet_model.h"
#include "common/material.h"
#include "common/table.h"
#include "invert/global_fit.h"
#include "invert/node_search.h"

namespace filmcolor {

enum class FilmIndexModel { kScale, kVoidFraction };
const char* FilmIndexModelName(FilmIndexModel m);  // "scale", "void_fraction"

struct FilmIndexFitOptions {
  FilmIndexModel model = FilmIndexModel::kScale;
  double lo = 0.8, hi = 1.1;  // parameter range (scale, or void fraction in [0, 1))
  bool fixed_gain = false;    // keep gain_start (invert --gain)
};

struct FilmIndexFit {
  FilmIndexModel model = FilmIndexModel::kScale;
  double parameter = 1, d0_nm = 0, gain = 1, objective = 0;
  double start_objective = 0;  // the objective at the reference index (p = identity), start D0 and gain
  double index_550 = 0;        // Re N1 at 550 nm of the fitted film
  bool at_bound = false;       // p at the end of its range
  int cycles = 0, evaluations = 0;
  std::vector<double> profile_parameter, profile_objective;
};

// InputError (naming --film-index-range) unless lo < hi within the model's domain.
void CheckFilmIndexRange(const FilmIndexFitOptions& options);

// The film material for parameter p (identity: p = 1 for scale, 0 for void).
std::shared_ptr<const Material> FilmVariant(std::shared_ptr<const Material> base, FilmIndexModel model, double p,
                                            double ambient_index);

// `base` is the table's model (ModelFromTable); d0_start_nm / gain_start the
// paper fit's values; theta_m_deg the θm axis of the columns.
FilmIndexFit FitFilmIndex(const FacetFilmModel& base, const CieData& cie, const std::vector<double>& theta_m_deg,
                          double alpha,
                          double d0_start_nm, double gain_start, const FitSample& sample,
                          const FilmIndexFitOptions& options, const SearchOptions& search);

// The θm column (one D0, one α) of the model with the fitted film: the table
// the per-pixel solve then uses.
Table FilmIndexColumn(const FacetFilmModel& base, const CieData& cie, const FilmIndexFit& fit,
                      const std::vector<double>& theta_m_deg, double alpha);

}  // namespace filmcolor
