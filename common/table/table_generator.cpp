#include "common/table/table_generator.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>

#include "common/colour/ciede2000.h"
#include "common/table/axis_lookup.h"
#include "common/core/errors.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

void CheckAxis(const std::vector<double>& axis, const char* quantity) {
  if (const std::string defect = AxisDefect(axis); !defect.empty()) throw QuantityError(quantity, "the axis " + defect);
}

MaterialTable SampledMaterial(const Material& m, const std::vector<ComplexIndex>& N, const WavelengthGrid& grid) {
  MaterialTable t;
  t.id = m.Id();
  t.source_hash = m.SourceHash();
  t.wavelength_nm = grid.Wavelengths();
  for (const ComplexIndex& n : N) {
    t.n.push_back(n.real());
    t.k.push_back(n.imag());
  }
  return t;
}

// Spectra per task: a task is one θm column's block of kD0Block D0 values,
// its first spectrum seeded exactly (ColumnSweep); blocks balance the threads
// when nθ is small.
constexpr std::size_t kD0Block = ColumnSweep::kReseedSteps;

// A D0 axis whose every value lies within this of D0[0] + k·ΔD0 is swept by
// the phasor recurrence (ColumnSweep), which places spectrum k at its block's
// seed + k·ΔD0, at most 2e-10 nm off its axis value: a phase error below
// |4π q1/λ| · 2e-10 nm ≈ 2e-11 rad, far below float32 storage.  Axes parsed from START:STOP:STEP
// are within ~1e-14 nm; any other axis takes one exponential per spectrum.
constexpr double kUniformAxisTolNm = 1e-10;

// ΔD0 of a uniform axis of ≥ 2 values (see kUniformAxisTolNm), else 0.
double UniformStepNm(const std::vector<double>& d0_nm) {
  if (d0_nm.size() < 2) return 0.0;
  const double step = (d0_nm.back() - d0_nm.front()) / static_cast<double>(d0_nm.size() - 1);
  for (std::size_t k = 0; k < d0_nm.size(); ++k)
    if (std::abs(d0_nm[k] - (d0_nm.front() + static_cast<double>(k) * step)) > kUniformAxisTolNm) return 0.0;
  return step;
}

// Lobe weights w = cos(θm)^α and their cube roots, [nθ][nα] (docs/model.md
// §2.5, §2.8).  w = exp(α ln cos θm) and w^(1/3) = exp(α ln cos θm / 3): one
// log per θm and two exps per (θm, α) instead of pow and cbrt per node (equal
// to LobeWeight to ~α |ln cos θm| ulp, i.e. < 1e-13 relative for α ≤ 10⁴).
struct LobeWeights {
  std::vector<double> w, cbrt_w;
};
LobeWeights MakeLobeWeights(const TableAxes& ax) {
  const std::size_t nT = ax.nTheta(), nA = ax.nAlpha();
  LobeWeights lw{std::vector<double>(nT * nA), std::vector<double>(nT * nA)};
#pragma omp parallel for schedule(static)
  for (std::size_t k = 0; k < nT * nA; ++k) {
    const double log_cos = std::log(std::cos(DegToRad(ax.theta_m_deg[k / nA])));
    const double alpha = ax.roughness[k % nA];
    lw.w[k] = alpha == 0 ? 1.0 : std::exp(alpha * log_cos);
    lw.cbrt_w[k] = alpha == 0 ? 1.0 : std::exp(alpha * log_cos / 3.0);
  }
  return lw;
}

// A table with its axes, metadata and zeroed arrays.
Table EmptyTable(const FacetFilmModel& model, const TableSpec& spec) {
  const TableAxes& ax = spec.axes;
  Table table;
  table.axes = ax;
  table.grid = model.grid();
  table.lab.assign(ax.NodeCount() * 3, 0.0f);
  table.xyz.assign(ax.NodeCount() * 3, 0.0f);
  table.valid.assign(ax.NodeCount(), 0);
  table.flags.assign(ax.NodeCount(), 0);
  if (spec.store_reflectance) table.reflectance.assign(ax.SpectrumCount() * model.grid().size(), 0.0f);
  table.film = SampledMaterial(*model.config().film, model.film_index(), model.grid());
  table.substrate = SampledMaterial(*model.config().substrate, model.substrate_index(), model.grid());
  table.facet_length_nm = model.config().facet_length_nm;
  table.ambient_index = model.config().ambient_index;
  table.cutoff_deg = RadToDeg(model.cutoff_rad());
  for (int c = 0; c < 3; ++c) table.white_xyz[c] = model.white_xyz()[c];
  return table;
}

// Fills the nα nodes of spectrum (iD0, iθ) from its XYZ at w = 1 (Separability):
// XYZ = w · XYZ0 and Lab by the scaled cube roots; flags dark and non-finite.
// Since 0 ≤ w ≤ 1, every node is finite exactly when XYZ0 is.
void FillAlphaAxis(Table& table, std::size_t node0, const Vec3& xyz0, const double* w, const double* cbrt_w,
                   std::uint8_t base_flags, double min_lightness) {
  const std::size_t nA = table.axes.nAlpha();
  if (!(std::isfinite(xyz0[0]) && std::isfinite(xyz0[1]) && std::isfinite(xyz0[2]))) {
    for (std::size_t ia = 0; ia < nA; ++ia) table.flags[node0 + ia] = base_flags | kNodeNonFinite;  // colours stay 0
    return;
  }
  const Vec3 white = {table.white_xyz[0], table.white_xyz[1], table.white_xyz[2]};
  const ScalableXyz sc = PrepareScalableXyz(xyz0, white);
  float* const xyz = &table.xyz[node0 * 3];
  float* const lab = &table.lab[node0 * 3];
  for (std::size_t ia = 0; ia < nA; ++ia) {
    const Vec3 lab_node = ScaledXyzToLab(sc, w[ia], cbrt_w[ia]);
    for (int c = 0; c < 3; ++c) {
      xyz[ia * 3 + c] = static_cast<float>(w[ia] * xyz0[c]);
      lab[ia * 3 + c] = static_cast<float>(lab_node[c]);
    }
    table.flags[node0 + ia] = lab_node[0] < min_lightness ? base_flags | kNodeDark : base_flags;
  }
}

// One thread's spectra: the current θm column, prepared once per column, and
// its sweep along a uniform D0 axis.
class ColumnSpectra {
 public:
  ColumnSpectra(const FacetFilmModel& model, double d0_step_nm) : model_(model), d0_step_nm_(d0_step_nm) {}
  ColumnSpectra(const ColumnSpectra&) = delete;  // sweep_ points into column_
  ColumnSpectra& operator=(const ColumnSpectra&) = delete;

  const FacetColumn& Column(double theta_m_deg, std::size_t it) {
    if (it != column_theta_) {
      column_ = model_.PrepareColumn(DegToRad(theta_m_deg));
      column_theta_ = it;
      if (d0_step_nm_ > 0) sweep_.emplace(column_, d0_step_nm_);
    }
    return column_;
  }
  // R(λ) at local thickness D ≥ 0 (nm); `seek` starts a new run of
  // consecutive D0 values, otherwise D is one ΔD0 beyond the last call's.
  void Reflectance(double D_nm, bool seek, double* R) {
    if (!sweep_) return model_.ColumnReflectance(column_, D_nm, R);
    if (seek) sweep_->Seek(D_nm);
    sweep_->Next(R);
  }

 private:
  const FacetFilmModel& model_;
  double d0_step_nm_;
  FacetColumn column_;
  std::size_t column_theta_ = static_cast<std::size_t>(-1);
  std::optional<ColumnSweep> sweep_;
};
}  // namespace

void ValidateAxes(const TableAxes& axes) {
  CheckAxis(axes.d0_nm, kD0AxisQuantity);
  CheckAxis(axes.theta_m_deg, kThetaAxisQuantity);
  CheckAxis(axes.roughness, kRoughnessAxisQuantity);
  if (axes.d0_nm.front() < 0) throw QuantityError(kD0AxisQuantity, "macro thickness must be >= 0 nm");
  if (axes.roughness.front() < 0) throw QuantityError(kRoughnessAxisQuantity, "the lobe exponent must be >= 0");
  for (double t : axes.theta_m_deg)
    if (std::abs(t) >= 89.0) throw QuantityError(kThetaAxisQuantity, "|theta_m| must be below 89 deg");
}

Vec3 ScaledXyzToLab(const Vec3& xyz0, double w, const Vec3& white) {
  return ScaledXyzToLab(PrepareScalableXyz(xyz0, white), w, std::cbrt(w));
}

Table GenerateTable(const FacetFilmModel& model, const TableSpec& spec, ProgressSink* progress) {
  ValidateAxes(spec.axes);
  const TableAxes& ax = spec.axes;
  const std::size_t nD0 = ax.nD0(), nT = ax.nTheta(), nA = ax.nAlpha(), nL = model.grid().size();
  Table table = EmptyTable(model, spec);
  const LobeWeights lobe = MakeLobeWeights(ax);
  const bool allow_trapped = model.config().allow_trapped;
  const double L = model.config().facet_length_nm;
  const double d0_step_nm = UniformStepNm(ax.d0_nm);
  const std::size_t blocks = (nD0 + kD0Block - 1) / kD0Block;
  // Tasks run θm-major (task = iθ·blocks + block) so that a thread's static
  // share spans few columns; each column is prepared once per thread.
#pragma omp parallel
  {
    std::vector<double> R(nL);
    ColumnSpectra spectra(model, d0_step_nm);
    std::size_t since_report = 0;
#pragma omp for schedule(static)
    for (std::size_t task = 0; task < nT * blocks; ++task) {
      const std::size_t it = task / blocks, id_end = std::min(nD0, (task % blocks + 1) * kD0Block);
      const FacetColumn& column = spectra.Column(ax.theta_m_deg[it], it);
      std::uint8_t base_flags = 0;
      if (column.beyond_cutoff && !allow_trapped) base_flags |= kNodeBeyondCutoff;
      bool seek = true;
      for (std::size_t id = (task % blocks) * kD0Block; id < id_end; ++id) {
        const double D_nm = LocalThicknessFromTanNm(ax.d0_nm[id], column.tan_theta_m, L);  // paper eq. 1
        const std::size_t node0 = table.NodeIndex(id, it, 0);
        if (D_nm < 0) {
          for (std::size_t ia = 0; ia < nA; ++ia) table.flags[node0 + ia] = base_flags | kNodeNegativeThickness;
        } else {
          spectra.Reflectance(D_nm, seek, R.data());
          seek = false;
          if (spec.store_reflectance)
            for (std::size_t l = 0; l < nL; ++l) table.reflectance[(id * nT + it) * nL + l] = static_cast<float>(R[l]);
          FillAlphaAxis(table, node0, model.ReflectanceToXyzScaled(R.data(), 1.0), &lobe.w[it * nA],
                        &lobe.cbrt_w[it * nA], base_flags, spec.min_lightness);
        }
        for (std::size_t ia = 0; ia < nA; ++ia) {
          const std::size_t node = node0 + ia;
          table.valid[node] = table.flags[node] == 0 ? 1 : 0;
          if (allow_trapped && column.any_trapped && D_nm >= 0) table.flags[node] |= kNodePartlyTrappedInfo;
        }
        if (progress && ++since_report == 256) {
          progress->Add(since_report);
          since_report = 0;
        }
      }
    }
    if (progress) progress->Add(since_report);
  }
  return table;
}

StepCheckResult CheckWavelengthStep(const Table& table, const FacetFilmModel& fine_model, std::size_t pairs,
                                    std::uint64_t seed) {
  const TableAxes& ax = table.axes;
  std::vector<std::pair<std::size_t, std::size_t>> chosen;  // (iD0, iθ)
  const std::size_t last_d0 = ax.nD0() - 1;
  chosen.emplace_back(last_d0, 0);
  chosen.emplace_back(last_d0, ax.nTheta() - 1);
  chosen.emplace_back(last_d0, ax.nTheta() / 2);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick_d0(0, last_d0), pick_theta(0, ax.nTheta() - 1);
  while (chosen.size() < std::max<std::size_t>(pairs, 3)) chosen.emplace_back(pick_d0(rng), pick_theta(rng));

  StepCheckResult result;
  double sum = 0;
  std::size_t count = 0;
#pragma omp parallel
  {
    StepCheckResult local;
    std::vector<double> R(fine_model.grid().size());
    double local_sum = 0;
    std::size_t local_count = 0;
#pragma omp for schedule(dynamic, 4) nowait
    for (std::size_t p = 0; p < chosen.size(); ++p) {
      const auto [id, it] = chosen[p];
      // The straightforward path on the fine grid: one spectrum per pair,
      // every α by its weight (independent of GenerateTable's fast path).
      const double theta_rad = DegToRad(ax.theta_m_deg[it]);
      const double D_nm = LocalThicknessNm(ax.d0_nm[id], theta_rad, fine_model.config().facet_length_nm);
      if (D_nm < 0) continue;
      fine_model.Reflectance(D_nm, theta_rad, R.data());
      for (std::size_t ia = 0; ia < ax.nAlpha(); ++ia) {
        const std::size_t node = table.NodeIndex(id, it, ia);
        if (!table.valid[node]) continue;
        const Vec3 fine_xyz = fine_model.ReflectanceToXyzScaled(R.data(), LobeWeight(theta_rad, ax.roughness[ia]));
        const Vec3 fine_lab = XyzToLab(fine_xyz, fine_model.white_xyz());
        const Vec3 stored = {table.lab[node * 3], table.lab[node * 3 + 1], table.lab[node * 3 + 2]};
        const double de = DeltaE2000(stored, fine_lab);
        local_sum += de;
        ++local_count;
        if (de > local.max_delta_e00) {
          local.max_delta_e00 = de;
          local.d0_nm_at_max = ax.d0_nm[id];
          local.theta_m_deg_at_max = ax.theta_m_deg[it];
          local.roughness_at_max = ax.roughness[ia];
        }
      }
    }
#pragma omp critical
    {
      sum += local_sum;
      count += local_count;
      if (local.max_delta_e00 > result.max_delta_e00) {
        const double keep_sum = result.mean_delta_e00;
        result = local;
        result.mean_delta_e00 = keep_sum;
      }
    }
  }
  result.nodes_compared = count;
  result.mean_delta_e00 = count ? sum / static_cast<double>(count) : 0.0;
  return result;
}

}  // namespace filmcolor
