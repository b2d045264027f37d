#include "common/table/table_generator.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "common/core/units.h"

namespace filmcolor {
namespace {

void CheckAxis(const std::vector<double>& axis, const char* quantity) {
  if (axis.empty()) throw QuantityError(quantity, "the axis has no values");
  for (std::size_t i = 0; i < axis.size(); ++i) {
    if (!std::isfinite(axis[i])) throw QuantityError(quantity, "non-finite axis value");
    if (i > 0 && !(axis[i] > axis[i - 1])) throw QuantityError(quantity, "axis values must be strictly ascending");
  }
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

// Colour of one spectrum for every α: writes lab/xyz/flags of nα nodes.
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
  Table table;
  table.axes = ax;
  table.grid = model.grid();
  table.lab.assign(ax.NodeCount() * 3, 0.0f);
  table.xyz.assign(ax.NodeCount() * 3, 0.0f);
  table.valid.assign(ax.NodeCount(), 0);
  table.flags.assign(ax.NodeCount(), 0);
  if (spec.store_reflectance) table.reflectance.assign(ax.SpectrumCount() * nL, 0.0f);
  table.film = SampledMaterial(*model.config().film, model.film_index(), model.grid());
  table.substrate = SampledMaterial(*model.config().substrate, model.substrate_index(), model.grid());
  table.facet_length_nm = model.config().facet_length_nm;
  table.ambient_index = model.config().ambient_index;
  table.cutoff_deg = RadToDeg(model.cutoff_rad());
  for (int c = 0; c < 3; ++c) table.white_xyz[c] = model.white_xyz()[c];

  // Lobe weights w = cos(θm)^α and their cube roots, per (θm, α).
  // w = cos^α = exp(α ln cos θm) and w^(1/3) = exp(α ln cos θm / 3): one log
  // per θm and two exps per node instead of pow and cbrt (equal to
  // LobeWeight to ~α |ln cos θm| ulp, i.e. < 1e-13 relative for α ≤ 10⁴).
  std::vector<double> w(nT * nA), cbrt_w(nT * nA);
#pragma omp parallel for schedule(static)
  for (std::size_t k = 0; k < nT * nA; ++k) {
    const double log_cos = std::log(std::cos(DegToRad(ax.theta_m_deg[k / nA])));
    const double alpha = ax.roughness[k % nA];
    w[k] = alpha == 0 ? 1.0 : std::exp(alpha * log_cos);
    cbrt_w[k] = alpha == 0 ? 1.0 : std::exp(alpha * log_cos / 3.0);
  }

  const Vec3 white = model.white_xyz();
  const bool allow_trapped = model.config().allow_trapped;
  const double L = model.config().facet_length_nm;
  const std::size_t spectra = ax.SpectrumCount();
  // Spectra are visited θm-major (k = iθ·nD0 + iD0) so that a thread's
  // static block stays within few columns; the column is rebuilt only when
  // iθ changes.
#pragma omp parallel
  {
    std::vector<double> R(nL);
    FacetColumn column;
    std::size_t column_theta = static_cast<std::size_t>(-1);
    std::size_t since_report = 0;
#pragma omp for schedule(static)
    for (std::size_t k = 0; k < spectra; ++k) {
      const std::size_t it = k / nD0, id = k % nD0;
      if (it != column_theta) {
        column = model.PrepareColumn(DegToRad(ax.theta_m_deg[it]));
        column_theta = it;
      }
      const double D_nm = LocalThicknessFromTanNm(ax.d0_nm[id], column.tan_theta_m, L);  // paper eq. 1
      const std::size_t node0 = table.NodeIndex(id, it, 0);
      std::uint8_t base_flags = 0;
      if (column.beyond_cutoff && !allow_trapped) base_flags |= kNodeBeyondCutoff;
      if (D_nm < 0) {
        for (std::size_t ia = 0; ia < nA; ++ia) table.flags[node0 + ia] = base_flags | kNodeNegativeThickness;
      } else {
        model.ColumnReflectance(column, D_nm, R.data());
        if (spec.store_reflectance)
          for (std::size_t l = 0; l < nL; ++l) table.reflectance[(id * nT + it) * nL + l] = static_cast<float>(R[l]);
        const Vec3 xyz0 = model.ReflectanceToXyzScaled(R.data(), 1.0);
        const ScalableXyz sc = PrepareScalableXyz(xyz0, white);
        for (std::size_t ia = 0; ia < nA; ++ia) {
          const std::size_t node = node0 + ia;
          const double wi = w[it * nA + ia];
          const Vec3 lab = ScaledXyzToLab(sc, wi, cbrt_w[it * nA + ia]);
          std::uint8_t flags = base_flags;
          bool finite = true;
          for (int c = 0; c < 3; ++c) {
            const double x = wi * xyz0[c];
            finite = finite && std::isfinite(x) && std::isfinite(lab[c]);
            table.xyz[node * 3 + c] = static_cast<float>(x);
            table.lab[node * 3 + c] = static_cast<float>(lab[c]);
          }
          if (!finite) {
            flags |= kNodeNonFinite;
            for (int c = 0; c < 3; ++c) table.xyz[node * 3 + c] = table.lab[node * 3 + c] = 0.0f;
          } else if (lab[0] < spec.min_lightness) {
            flags |= kNodeDark;
          }
          table.flags[node] = flags;
        }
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
