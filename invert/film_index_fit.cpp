#include "invert/film_index_fit.h"

#include <cmath>

#include "common/core/errors.h"
#include "invert/quantities.h"

namespace filmcolor {

void CheckFilmIndexRange(const FilmIndexFitOptions& options) {
  const bool scale = options.model == FilmIndexModel::kScale;
  if (!(options.lo < options.hi) || !std::isfinite(options.lo) || !std::isfinite(options.hi) ||
      (scale && !(options.lo > 0)) || (!scale && !(options.lo >= 0 && options.hi < 1)))
    throw QuantityError(inversion_quantity::kFilmIndexRange, std::string("expected LO:HI with LO < HI and ") +
                                                (scale ? "LO > 0 (index scale)" : "0 <= LO, HI < 1 (void fraction)"));
}

const char* FilmIndexModelName(FilmIndexModel m) { return m == FilmIndexModel::kScale ? "scale" : "void_fraction"; }

std::shared_ptr<const Material> FilmVariant(std::shared_ptr<const Material> base, FilmIndexModel model, double p,
                                            double ambient_index) {
  if (model == FilmIndexModel::kScale) return p == 1.0 ? base : ScaleIndex(base, p);
  return p == 0.0 ? base : BruggemanMix(base, p, ambient_index);
}

}  // namespace filmcolor
