// Tabulation of the forward model over a (D0, θm, α) grid (lutgen's core).
//
// One spectrum per (D0, θm) from a prepared θm column (FacetColumn: Fresnel
// terms and phase rates computed once per column), swept along a uniform D0
// axis by the phasor recurrence (ColumnSweep), the α axis by scaling XYZ with
// w = cos(θm)^α, OpenMP over (θm column, D0 block) tasks (docs/model.md
// "Separability"; docs/performance.md "lutgen").
#pragma once

#include <cstddef>
#include <cstdint>

#include "common/optics/facet_model.h"
#include "common/core/progress_sink.h"
#include "common/table/table.h"

namespace filmcolor {

struct TableSpec {
  TableAxes axes;
  bool store_reflectance = false;
  // Nodes darker than this L* are flagged kNodeDark (invalid): α → ∞ drives
  // every colour to black, and near-black nodes only attract shadow pixels.
  double min_lightness = 1.0;
};

// The axes ValidateAxes checks, as its QuantityErrors name them
// (common/core/errors.h).
inline constexpr char kD0AxisQuantity[] = "D0 axis";
inline constexpr char kThetaAxisQuantity[] = "theta_m axis";
inline constexpr char kRoughnessAxisQuantity[] = "roughness axis";

// Throws a QuantityError naming the axis when it is empty, not strictly
// ascending or non-finite, or D0 < 0, roughness < 0 or |θm| ≥ 89°.
void ValidateAxes(const TableAxes& axes);

// Tabulates.  `progress` (may be null) is advanced once per spectrum.
// The returned table has axes, grid, lab, xyz, valid, flags, reflectance (if
// asked), the materials actually used, facet length, ambient index, cutoff
// and white; provenance attributes are the caller's.
Table GenerateTable(const FacetFilmModel& model, const TableSpec& spec, ProgressSink* progress = nullptr);

// CIELAB of node (iD0, iθ, iα) from XYZ with the separable cube-root path
// used by GenerateTable: f(w·t) = w^(1/3) · t^(1/3) above (6/29)³.  Equal
// to XyzToLab(w·xyz0, white) to ~1e-13; exposed for tests.
Vec3 ScaledXyzToLab(const Vec3& xyz0, double w, const Vec3& white);

// The wavelength-step check of lutgen: recompute a sample of the table's
// (D0, θm) pairs on `fine_model` (normally the same model at half the step)
// for every α and compare with the stored Lab by CIEDE2000.
struct StepCheckResult {
  double max_delta_e00 = 0;
  double mean_delta_e00 = 0;
  std::size_t nodes_compared = 0;
  double d0_nm_at_max = 0, theta_m_deg_at_max = 0, roughness_at_max = 0;
};
// Samples `pairs` (D0, θm) pairs: the thickest-film corners always, the rest
// uniformly at random from `seed`.  Only valid nodes are compared.
StepCheckResult CheckWavelengthStep(const Table& table, const FacetFilmModel& fine_model, std::size_t pairs,
                                    std::uint64_t seed);

}  // namespace filmcolor
