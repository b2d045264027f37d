// lutgen throughput: spectra per second at 5 nm and
// 1 nm, nodes per second along the α axis, the paper-sized 81 × 241 × 40
// table, and the straightforward design (one full forward-model evaluation
// per node) in the same run for the ratio.
//
//   build/bench/bench_lutgen                       # all
//   build/bench/bench_lutgen --benchmark_filter=Table
#include <benchmark/benchmark.h>
#include <omp.h>

#include "common/cli/huge_pages.h"
#include "common/table/table_generator.h"
#include "common/io/table_io.h"
#include "common/core/units.h"
#include "common/io/cie_files.h"

namespace filmcolor {
namespace {

const CieData& Cie() {
  static const CieData cie = LoadCieData();
  return cie;
}

FacetFilmModel Model(const char* grid) {
  FacetModelConfig c = DefaultFacetModelConfig(WavelengthGrid::Parse(grid, "--wavelengths"));
  return FacetFilmModel(c, Cie());
}

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(a + step * i);
  return v;
}

TableSpec PaperSpec(std::size_t n_alpha) {
  TableSpec s;
  s.axes.d0_nm = Range(98, 138, 0.5);            // 81
  s.axes.theta_m_deg = Range(-12, 12, 0.1);      // 241 (beyond-cutoff nodes still computed)
  s.axes.roughness = n_alpha == 1 ? std::vector<double>{30} : Range(0, 2.0 * static_cast<double>(n_alpha - 1), 2);
  return s;
}

// Spectra per second: the table generator with a collapsed α axis (all cores).
void BM_Spectra(benchmark::State& state, const char* grid) {
  const FacetFilmModel model = Model(grid);
  const TableSpec spec = PaperSpec(1);
  for (auto _ : state) benchmark::DoNotOptimize(GenerateTable(model, spec).lab.data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * spec.axes.SpectrumCount()));
  state.counters["threads"] = omp_get_max_threads();
}
BENCHMARK_CAPTURE(BM_Spectra, 5nm, "380:780:5")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Spectra, 1nm, "380:780:1")->Unit(benchmark::kMillisecond)->UseRealTime();

// The paper-sized table, 81 × 241 × 40 nodes, in memory.
void BM_Table_81x241x40(benchmark::State& state) {
  const FacetFilmModel model = Model("380:780:5");
  const TableSpec spec = PaperSpec(40);
  for (auto _ : state) benchmark::DoNotOptimize(GenerateTable(model, spec).lab.data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * spec.axes.NodeCount()));
}
BENCHMARK(BM_Table_81x241x40)->Unit(benchmark::kMillisecond)->UseRealTime();

// The issue-12 grid, 161 × 481 × 40 = 3.1 M nodes (D0 100–180 nm at 0.5, θm
// ±12° at 0.05°, α 0–78 at 2), in memory: the generation part of
// `lutgen table` on the grid that bench/numpy_table.py computes.
void BM_Table_161x481x40(benchmark::State& state) {
  const FacetFilmModel model = Model("380:780:5");
  TableSpec spec;
  spec.axes.d0_nm = Range(100, 180, 0.5);        // 161
  spec.axes.theta_m_deg = Range(-12, 12, 0.05);  // 481
  spec.axes.roughness = Range(0, 78, 2);         // 40
  for (auto _ : state) benchmark::DoNotOptimize(GenerateTable(model, spec).lab.data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * spec.axes.NodeCount()));
}
BENCHMARK(BM_Table_161x481x40)->Unit(benchmark::kMillisecond)->UseRealTime();

// Nodes per second along the α axis: 81 × 21 spectra, 2001 α values each.
void BM_AlphaAxis(benchmark::State& state) {
  const FacetFilmModel model = Model("380:780:5");
  TableSpec spec;
  spec.axes.d0_nm = Range(98, 138, 0.5);       // 81
  spec.axes.theta_m_deg = Range(-10, 10, 1);  // 21
  spec.axes.roughness = Range(0, 100, 0.05);  // 2001
  for (auto _ : state) benchmark::DoNotOptimize(GenerateTable(model, spec).lab.data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * spec.axes.NodeCount()));
}
BENCHMARK(BM_AlphaAxis)->Unit(benchmark::kMillisecond)->UseRealTime();

// The straightforward design: EvaluateNode (thickness, full Airy per
// wavelength, weight, XYZ, Lab) for every node of the 81 × 241 × 40 table,
// with the same OpenMP parallelism.
void BM_Straightforward_81x241x40(benchmark::State& state) {
  const FacetFilmModel model = Model("380:780:5");
  const TableSpec spec = PaperSpec(40);
  const TableAxes& ax = spec.axes;
  std::vector<float> lab(ax.NodeCount() * 3);
  for (auto _ : state) {
#pragma omp parallel for schedule(static)
    for (std::size_t n = 0; n < ax.NodeCount(); ++n) {
      const std::size_t ia = n % ax.nAlpha(), it = (n / ax.nAlpha()) % ax.nTheta(), id = n / (ax.nAlpha() * ax.nTheta());
      const auto c = model.EvaluateNode(ax.d0_nm[id], DegToRad(ax.theta_m_deg[it]), ax.roughness[ia]);
      for (int k = 0; k < 3; ++k) lab[n * 3 + k] = static_cast<float>(c.lab[k]);
    }
    benchmark::DoNotOptimize(lab.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * ax.NodeCount()));
}
BENCHMARK(BM_Straightforward_81x241x40)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

// Writing the paper-sized table (deflate 1 + shuffle, the default; and none).
void BM_WriteTable(benchmark::State& state) {
  const FacetFilmModel model = Model("380:780:5");
  const Table t = GenerateTable(model, PaperSpec(40));
  TableWriteOptions opt;
  opt.deflate_level = static_cast<int>(state.range(0));
  const std::string path = "/tmp/filmcolor_bench_table.h5";
  for (auto _ : state) WriteTableHdf5(t, path, opt);
  std::remove(path.c_str());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * t.axes.NodeCount()));
}
BENCHMARK(BM_WriteTable)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace filmcolor

// Google Benchmark's main, after starting as lutgen does (huge pages,
// common/cli/huge_pages.h), so that the in-memory figures are the program's.
int main(int argc, char** argv) {
  filmcolor::UseTransparentHugePages(argv);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
