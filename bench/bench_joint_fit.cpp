// The joint global fit: accuracy and cost on the scene families
// that defeated the paper's θm = 0 sweep, against the sweep in the same run.
// Writes a Markdown table (bench/results/joint_fit.md by default).
//
//   build/bench/bench_joint_fit [--quick] [--out bench/results/joint_fit.md]
//
// Table: D0 100..140 nm at 0.5, θm ±10.5° at 0.1°, α 10..60 at 2 (the
// issue's); scenes 256² (quick: 128²) from `lutgen scene`'s renderer.  Per
// family: the truth, the joint fit's globals and θm RMS, the sweep's, the
// floor (the true globals given), and the joint fit's wall time per step
// (coarse grid, local refinement, profiles) — whole `fit_joint` stage
// included, measured on this machine's cores.
#include <omp.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "common/cli/huge_pages.h"
#include "common/optics/material.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "common/table/table_generator.h"
#include "common/io/table_io.h"
#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "common/io/cie_files.h"

namespace filmcolor {
namespace {

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(std::round((a + step * i) * 1e9) / 1e9);
  return v;
}

struct Family {
  std::string name;
  std::function<void(SceneOptions&)> set;
  double film_scale = 1.0;  // ≠ 1: the scene's film index scaled, fitted with --fit film-index
};

double StageSeconds(const InversionResult& r, const std::string& stage) {
  for (const auto& [s, t] : r.timings_s)
    if (s == stage) return t;
  return 0;
}

int Main(int argc, char** argv) {
  bool quick = false;
  std::string out = "bench/results/joint_fit.md";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--quick") {
      quick = true;
    } else if (a == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else {
      std::cerr << "usage: bench_joint_fit [--quick] [--out FILE]\n";
      return 2;
    }
  }
  const int side = quick ? 128 : 256;
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("fc_bench_joint_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const CieData cie = LoadCieData();
  const FacetFilmModel model(DefaultFacetModelConfig(), cie);
  TableSpec spec;
  spec.axes.d0_nm = Range(100, 140, 0.5);
  spec.axes.theta_m_deg = Range(-10.5, 10.5, 0.1);
  spec.axes.roughness = Range(10, 60, 2);
  const std::string table = (dir / "table.h5").string();
  {
    Table t = GenerateTable(model, spec);
    WriteTableHdf5(t, table);
  }
  const std::vector<Family> families = {
      {"½·N(0°, 2°) + ¼·N(±5°, 1.5°); 118 / 30 / 0.95",
       [](SceneOptions& s) {
         s.d0_nm = 118, s.roughness = 30, s.gain = 0.95;
         s.tilt_centre_sd_deg = 2, s.tilt_side_sd_deg = 1.5;
       }},
      {"uniform ±10.2°, 2 DN, 21 % driven saturated; 112 / 20 / 0.70",
       [](SceneOptions& s) {
         s.d0_nm = 112, s.roughness = 20, s.gain = 0.7, s.noise_dn = 2, s.saturate_fraction = 0.21;
         s.tilt_distribution = TiltDistribution::kUniform, s.tilt_uniform_max_deg = 10.2;
       }},
      {"80 % N(0°, 1°) + 10 % N(±4°, 1°), 16-bit; 125 / 40 / 1.05",
       [](SceneOptions& s) {
         s.d0_nm = 125, s.roughness = 40, s.gain = 1.05, s.bits = 16;
         s.tilt_centre_weight = 0.8, s.tilt_centre_sd_deg = 1, s.tilt_side_mean_deg = 4, s.tilt_side_sd_deg = 1;
       }},
      {"70 % on one flank N(+6°, 2°); 118 / 30 / 0.90",
       [](SceneOptions& s) {
         s.d0_nm = 118, s.roughness = 30, s.gain = 0.9;
         s.tilt_centre_weight = 0.3, s.tilt_side_mean_deg = 6, s.tilt_side_sd_deg = 2, s.tilt_positive_fraction = 1;
       }},
      {"film index × 0.97, --fit film-index; 118 / 30 / 0.95",
       [](SceneOptions& s) { s.d0_nm = 118, s.roughness = 30, s.gain = 0.95; }, 0.97},
  };
  std::ostringstream md;
  md << "# Joint global fit against the paper's sweep (bench/bench_joint_fit" << (quick ? " --quick" : "") << ")\n\n"
     << "Scenes " << side << "² (8-bit, 1 DN unless stated), table D0 100..140/0.5 nm, θm ±10.5/0.1°, α 10..60/2; "
     << omp_get_max_threads() << " threads. θm RMS against the scene's truth; floor = the true globals given.\n\n"
     << "| scene; truth D0 / α / g | joint D0 / α / g | joint θm RMS | sweep D0 / α / g | sweep θm RMS | floor θm RMS "
        "| fit s (coarse + local + profiles) |\n|---|---|---|---|---|---|---|\n";
  for (const Family& f : families) {
    SceneOptions so;
    so.width = so.height = side;
    f.set(so);
    FacetModelConfig c = model.config();
    if (f.film_scale != 1.0) c.film = ScaleIndex(c.film, f.film_scale);
    const FacetFilmModel scene_model(c, cie);
    const Scene scene = RenderScene(scene_model, so);
    WriteSceneFiles(scene, so, SceneProvenance{}, dir.string());
    const auto run = [&](const std::function<void(InversionOptions&)>& adjust, const std::string& table_file = "") {
      InversionOptions o;
      InversionFiles files;
      files.image = (dir / "image.png").string();
      files.table = table_file.empty() ? table : table_file;
      files.truth = (dir / "truth.h5").string();
      adjust(o);
      return InvertFiles(files, o);
    };
    const InversionResult joint = run([&](InversionOptions& o) { o.fit_film_index = f.film_scale != 1.0; });
    const InversionResult sweep = run([](InversionOptions& o) { o.d0_method = InversionOptions::D0Method::kSweep; });
    // The floor: the true globals given; with a scaled film index, on a
    // table made at the true index (the reference for that scene).
    std::string true_table;
    if (f.film_scale != 1.0) {
      true_table = (dir / "table_true_index.h5").string();
      WriteTableHdf5(GenerateTable(scene_model, spec), true_table);
    }
    const InversionResult floor = run(
        [&](InversionOptions& o) {
          o.d0_nm = so.d0_nm;
          o.roughness = so.roughness;
          o.gain = so.gain;
        },
        true_table);
    const std::string floor_text = std::to_string(floor.truth->theta_rms_deg).substr(0, 6) + "°" +
                                   (f.film_scale != 1.0 ? " (table at the true index)" : "");
    const JointFit& jf = *joint.joint_fit;
    md.precision(5);
    md << "| " << f.name << (f.film_scale != 1.0 ? " (fitted scale " + std::to_string(jf.film_parameter).substr(0, 6) + ")" : "")
       << " | " << jf.d0_nm << " / " << jf.roughness << " / " << jf.gain << " | " << joint.truth->theta_rms_deg
       << "° | " << sweep.d0_fit_nm << " / " << sweep.roughness_fit << " / " << sweep.gain_fit << " | "
       << sweep.truth->theta_rms_deg << "° | " << floor_text << " | " << StageSeconds(joint, "fit_joint") << " ("
       << jf.coarse_s << " + " << jf.local_s << " + " << jf.profile_s << ") |\n";
    std::cerr << "bench_joint_fit: " << f.name << " done\n";
  }
  std::filesystem::remove_all(dir);
  std::cout << md.str();
  std::filesystem::create_directories(std::filesystem::path(out).parent_path().empty()
                                          ? std::filesystem::path(".")
                                          : std::filesystem::path(out).parent_path());
  std::ofstream(out) << md.str();
  return 0;
}

}  // namespace
}  // namespace filmcolor

int main(int argc, char** argv) {
  filmcolor::UseTransparentHugePages(argv);  // huge pages, as lutgen and invert run (common/cli/huge_pages.h)
  return filmcolor::Main(argc, argv);
}
