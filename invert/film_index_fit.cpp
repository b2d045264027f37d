#include "invert/film_index_fit.h"

#include <cmath>
#include <limits>

#include "common/errors.h"
#include "common/golden_section.h"
#include "common/table_generator.h"

namespace filmcolor {
namespace {

FacetFilmModel VariantModel(const FacetFilmModel& base, FilmIndexModel model, double p, const CieData& cie) {
  FacetModelConfig c = base.config();
  c.film = FilmVariant(c.film, model, p, c.ambient_index);
  return FacetFilmModel(c, cie);
}

Table Column(const FacetFilmModel& model, const std::vector<double>& theta_m_deg, double d0_nm, double alpha) {
  TableSpec spec;
  spec.axes.d0_nm = {d0_nm};
  spec.axes.theta_m_deg = theta_m_deg;
  spec.axes.roughness = {alpha};
  return GenerateTable(model, spec);
}

double Re550(const Material& film) { return film.Index(550.0).real(); }

}  // namespace

void CheckFilmIndexRange(const FilmIndexFitOptions& options) {
  const bool scale = options.model == FilmIndexModel::kScale;
  if (!(options.lo < options.hi) || !std::isfinite(options.lo) || !std::isfinite(options.hi) ||
      (scale && !(options.lo > 0)) || (!scale && !(options.lo >= 0 && options.hi < 1)))
    throw InputError(std::string("--film-index-range: expected LO:HI with LO < HI and ") +
                     (scale ? "LO > 0 (index scale)" : "0 <= LO, HI < 1 (void fraction)"));
}

const char* FilmIndexModelName(FilmIndexModel m) { return m == FilmIndexModel::kScale ? "scale" : "void_fraction"; }

std::shared_ptr<const Material> FilmVariant(std::shared_ptr<const Material> base, FilmIndexModel model, double p,
                                            double ambient_index) {
  if (model == FilmIndexModel::kScale) return p == 1.0 ? base : ScaleIndex(base, p);
  return p == 0.0 ? base : BruggemanMix(base, p, ambient_index);
}

FilmIndexFit FitFilmIndex(const FacetFilmModel& base, const CieData& cie, const std::vector<double>& theta_m_deg,
                          double alpha,
                          double d0_start_nm, double gain_start, const FitSample& sample,
                          const FilmIndexFitOptions& options, const SearchOptions& search) {
  CheckFilmIndexRange(options);
  const bool scale = options.model == FilmIndexModel::kScale;
  const double identity = scale ? 1.0 : 0.0;
  FilmIndexFit fit;
  fit.model = options.model;
  // J(p, T, g): T = Re n_p(550) · D0.
  struct Trial {
    double p = 0, n550 = 0;
    std::unique_ptr<FacetFilmModel> model;
  };
  Trial cached;
  const auto model_at = [&](double p) -> const Trial& {
    if (!cached.model || cached.p != p) {
      cached.model = std::make_unique<FacetFilmModel>(VariantModel(base, options.model, p, cie));
      cached.p = p;
      cached.n550 = Re550(*cached.model->config().film);
    }
    return cached;
  };
  const Vec3 white = base.white_xyz();
  // The last (p, T) column's kd-tree, reused by the gain steps.
  double last_p = std::numeric_limits<double>::quiet_NaN(), last_T = last_p;
  std::unique_ptr<NodeSearch> last_index;
  const auto objective = [&](double p, double T, double g) {
    ++fit.evaluations;
    if (!(p == last_p && T == last_T)) {
      const Trial& t = model_at(p);
      const double d0 = T / t.n550;
      last_index.reset();
      last_p = p;
      last_T = T;
      if (!(d0 >= 0)) return std::numeric_limits<double>::infinity();
      const Table column = Column(*t.model, theta_m_deg, d0, alpha);
      const SliceNodes slice = CollectValidNodes(column, 0, 0);
      if (!slice.nodes.empty()) last_index = std::make_unique<NodeSearch>(slice.lab, slice.nodes, search);
    }
    if (!last_index) return std::numeric_limits<double>::infinity();
    return MeanBestDeltaE00(sample, g, *last_index, white);
  };
  const double n_ref = Re550(*base.config().film);
  double p = identity, T = n_ref * d0_start_nm, g = gain_start;
  double J = objective(p, T, g);
  fit.start_objective = J;
  constexpr int kMaxCycles = 8, kProfilePoints = 9;
  for (fit.cycles = 0; fit.cycles < kMaxCycles;) {
    ++fit.cycles;
    const double before = J;
    const auto keep = [&](double p2, double T2, double g2) {
      const double J2 = objective(p2, T2, g2);
      if (J2 < J) {
        p = p2;
        T = T2;
        g = g2;
        J = J2;
      }
    };
    keep(GoldenSectionMinimum([&](double x) { return objective(x, T, g); }, options.lo, options.hi, 1e-4), T, g);
    keep(p, GoldenSectionMinimum([&](double x) { return objective(p, x, g); }, 0.98 * T, 1.02 * T, 1e-3), g);
    if (!options.fixed_gain)
      keep(p, T,
         std::exp(GoldenSectionMinimum([&](double x) { return objective(p, T, std::exp(x)); }, std::log(g / 1.1),
                                       std::log(g * 1.1), 1e-3)));
    if (before - J < 1e-4) break;
  }
  fit.parameter = p;
  fit.gain = g;
  fit.objective = J;
  fit.index_550 = model_at(p).n550;
  fit.d0_nm = T / fit.index_550;
  const double span = options.hi - options.lo;
  fit.at_bound = p < options.lo + 1e-3 * span || p > options.hi - 1e-3 * span;
  // The profile: T re-optimised at each p (g held at the fit's).
  for (int k = 0; k < kProfilePoints; ++k) {
    const double pk = options.lo + span * k / (kProfilePoints - 1);
    const double Tk =
        GoldenSectionMinimum([&](double x) { return objective(pk, x, g); }, 0.97 * T, 1.03 * T, 1e-2);
    fit.profile_parameter.push_back(pk);
    fit.profile_objective.push_back(objective(pk, Tk, g));
  }
  return fit;
}

Table FilmIndexColumn(const FacetFilmModel& base, const CieData& cie, const FilmIndexFit& fit,
                      const std::vector<double>& theta_m_deg, double alpha) {
  const FacetFilmModel model = VariantModel(base, fit.model, fit.parameter, cie);
  return Column(model, theta_m_deg, fit.d0_nm, alpha);
}

}  // namespace filmcolor
