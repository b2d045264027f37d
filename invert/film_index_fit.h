// `invert --fit film-index`: the film's refractive index as a fourth global
// of the paper mode's joint fit (invert/joint_fit.h, which fits it with D0,
// α and g in the optical thickness T = Re n_p(550 nm)·D0).  Anodic films are
// often less dense than the reference TiO2 data (docs/model.md §2, "Materials"),
// either
//   - scale:  N1(λ) → s · N1(λ)                       (material.h ScaleIndex), or
//   - void:   Bruggeman mixture of the film with a void fraction f of the
//             ambient medium (Bruggeman 1935; material.h BruggemanMix).
// This header holds the parameterisation and the result record.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/optics/material.h"

namespace filmcolor {

enum class FilmIndexModel { kScale, kVoidFraction };
const char* FilmIndexModelName(FilmIndexModel m);  // "scale", "void_fraction"

struct FilmIndexFitOptions {
  FilmIndexModel model = FilmIndexModel::kScale;
  double lo = 0.8, hi = 1.1;  // parameter range (scale, or void fraction in [0, 1))
};

struct FilmIndexFit {
  FilmIndexModel model = FilmIndexModel::kScale;
  double parameter = 1, d0_nm = 0, gain = 1, objective = 0;
  double start_objective = 0;  // the objective at the reference index (p = identity), start D0 and gain
  double index_550 = 0;        // Re N1 at 550 nm of the fitted film
  bool at_bound = false;       // p at the end of its range
  int evaluations = 0;
  std::vector<double> profile_parameter, profile_objective;
};

// InputError (naming --film-index-range) unless lo < hi within the model's domain.
void CheckFilmIndexRange(const FilmIndexFitOptions& options);

// The film material for parameter p (identity: p = 1 for scale, 0 for void).
std::shared_ptr<const Material> FilmVariant(std::shared_ptr<const Material> base, FilmIndexModel model, double p,
                                            double ambient_index);

}  // namespace filmcolor
