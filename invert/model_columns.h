// The forward model's θm columns at any (film-index parameter p, D0, α),
// computed as the joint fit needs them many times over: one prepared
// FacetColumn per θm of the axis, the reflectance XYZ at lobe weight 1
// interpolated in D0 from exact columns on a lattice 0.25 nm apart (4-point
// Lagrange; below 1e-4 ΔE00 from the exact column, tests/test_joint_fit.cpp)
// and cached, the lobe weight (paper eq. 3) applied per α.  With a film-index
// model each p has its own columns, computed exactly (p changes with every
// trial of the fit).  Used by the joint fit, the field check and the field
// fit; the per-pixel solve's tables are exact (JointFitTable).
#pragma once

#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "common/colour/cie_data.h"
#include "common/colour/colour.h"
#include "common/optics/facet_model.h"
#include "invert/column_search.h"
#include "invert/film_index_fit.h"

namespace filmcolor {

class ColumnSource {
 public:
  // `theta_m_deg` is held by reference and must outlive the source.
  ColumnSource(const FacetFilmModel& base, const CieData& cie, const std::vector<double>& theta_m_deg,
               std::optional<FilmIndexModel> film_model, double min_lightness)
      : base_(base), cie_(cie), theta_m_deg_(theta_m_deg), film_model_(film_model), min_lightness_(min_lightness) {}

  const FacetFilmModel& base() const { return base_; }
  const CieData& cie() const { return cie_; }

  // Re n of the film at 550 nm for parameter p.
  double FilmIndex550(double p);

  // The column at (p, D0, α) in two parts, so that an evaluation of the
  // objective is one parallel region (ResidualsAt): SetThickness outside it
  // (it may fill the interpolation lattice, itself in parallel), then
  // ColumnAt inside it, every thread calling it (an orphaned worksharing
  // loop over the θm nodes; called outside a region, it runs serially).
  void SetThickness(double p, double d0_nm);
  // Both parts at once, outside any parallel region (the nodes in parallel).
  ColumnColours Column(double p, double d0_nm, double alpha);

  // Per node (the lobe weight, Lab and the screen's metric cost about a
  // microsecond each), then gathered in θm order by one thread into `c`;
  // returns after the gather's barrier.
  void ColumnAt(double alpha, ColumnColours& c);

 private:
  // X_R (w = 1) per θm of the axis at D0, NaN where the node is invalid
  // (D < 0, or beyond the escape cutoff unless trapped facets are allowed).
  std::vector<Vec3> ExactXyz(double d0_nm) const;

  // X_R at D0 by 4-point Lagrange interpolation between exact columns on a
  // lattice kLatticeNm apart (cached): X_R is smooth in D0, and at
  // 0.25 nm the interpolation error is below 1e-4 ΔE00 (tested,
  // test_joint_fit).  A θm whose four lattice columns are not all valid is
  // computed exactly.
  void InterpolateXyz(double d0_nm);

  void Select(double p);

  const FacetFilmModel& base_;
  const CieData& cie_;
  const std::vector<double>& theta_m_deg_;
  std::optional<FilmIndexModel> film_model_;
  double min_lightness_;
  std::unique_ptr<FacetFilmModel> owned_;
  const FacetFilmModel* model_ = nullptr;
  double p_ = std::numeric_limits<double>::quiet_NaN(), d0_nm_ = std::numeric_limits<double>::quiet_NaN();
  std::vector<FacetColumn> prepared_;
  std::vector<Vec3> xyz_r_;
  std::map<long, std::vector<Vec3>> lattice_;  // exact X_R columns at D0 = k · kLatticeNm
  std::vector<Vec3> lab_;                       // ColumnAt's per-node scratch
  std::vector<ScreenMetric> metric_;
  std::vector<char> ok_;

 public:
  static constexpr double kLatticeNm = 0.25;
};

}  // namespace filmcolor
