// invert throughput: a 1600 × 1200 8-bit image (the
// microscope's frame) against an 81 × 241 × 40 table, megapixels per second
// per stage in paper and free mode, compared in the same run with the
// straightforward design (one FLANN query per pixel on the raw table, k = 8,
// CIEDE2000 re-rank, no colour cache), and the kd-tree path against the
// exhaustive CIEDE2000 minimum on a pixel sample.
//
//   build/bench/bench_invert [--quick] [--out bench/results/invert.txt] [--keep DIR]
//
// --keep DIR keeps the scene (image.png, table.h5) and the paper-mode outputs
// (result.h5, summary.json, quick-looks) in DIR.
//
// The image is synthetic: the paper's slice (D0 = 118 nm, α = 30, gain 0.8)
// with θm drawn from a mixture around 0° and ±5° (the paper's normals),
// rendered through the camera model to 8 bits with 1 DN Gaussian noise.
#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

#include "common/cli/huge_pages.h"
#include "common/colour/ciede2000.h"
#include "common/table/table_generator.h"
#include "common/io/table_io.h"
#include "common/core/units.h"
#include "invert/camera.h"
#include "invert/global_fit.h"
#include "invert/invert_files.h"
#include "invert/inversion.h"
#include "invert/result_io.h"

#include "bench/straightforward.h"
#include "invert/flann_include.h"
#include "common/io/cie_files.h"

namespace filmcolor {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::vector<double> Range(double a, double b, double step) {
  std::vector<double> v;
  for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(std::round((a + step * i) * 1e9) / 1e9);
  return v;
}

Table MakeTable() {
  const FacetModelConfig c = DefaultFacetModelConfig();
  const FacetFilmModel model(c, LoadCieData());
  TableSpec s;
  s.axes.d0_nm = Range(98, 138, 0.5);          // 81
  s.axes.theta_m_deg = Range(-12, 12, 0.1);    // 241 (beyond ±10.7° invalid)
  s.axes.roughness = Range(0, 78, 2);          // 40
  Table t = GenerateTable(model, s);
  t.text_attrs["film"] = t.film.id;
  t.text_attrs["substrate"] = t.substrate.id;
  return t;
}

RgbImage RenderScene(const Table& t, int w, int h, double d0, double alpha, double gain, double noise_dn,
                     std::uint64_t seed) {
  std::size_t id = 0, ia = 0;
  for (std::size_t i = 0; i < t.axes.nD0(); ++i)
    if (std::abs(t.axes.d0_nm[i] - d0) < 1e-9) id = i;
  for (std::size_t i = 0; i < t.axes.nAlpha(); ++i)
    if (std::abs(t.axes.roughness[i] - alpha) < 1e-9) ia = i;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> centre(0.0, 1.5), side(5.0, 1.0), noise(0.0, noise_dn);
  std::uniform_real_distribution<double> u(0, 1);
  RgbImage img;
  img.width = w;
  img.height = h;
  img.bits = 8;
  img.rgb.resize(img.pixel_count() * 3);
  const Mat3& m = XyzToLinearSrgbMatrix();
  for (std::size_t p = 0; p < img.pixel_count(); ++p) {
    double theta = u(rng) < 0.6 ? centre(rng) : (u(rng) < 0.5 ? -1 : 1) * side(rng);
    theta = std::clamp(theta, -10.5, 10.5);
    const std::size_t it = static_cast<std::size_t>(std::lround((theta + 12.0) / 0.1));
    const std::size_t node = t.NodeIndex(id, it, ia);
    const Vec3 xyz = {t.xyz[node * 3] / (100 * gain), t.xyz[node * 3 + 1] / (100 * gain),
                      t.xyz[node * 3 + 2] / (100 * gain)};
    const Vec3 rgb = Multiply(m, xyz);
    for (int c = 0; c < 3; ++c) {
      const double code = SrgbEncode(std::clamp(rgb[c], 0.0, 1.0)) * 255.0 + noise(rng);
      img.rgb[p * 3 + c] = static_cast<std::uint16_t>(std::clamp(std::lround(code), 0L, 254L));
    }
  }
  return img;
}

double Stage(const InversionResult& r, const std::string& name) {
  double s = 0;
  for (const auto& [stage, v] : r.timings_s)
    if (stage == name) s += v;
  return s;
}

double Total(const InversionResult& r) {
  double s = 0;
  for (const auto& [stage, v] : r.timings_s) s += v;
  return s;
}

// The setting's per-pixel work: colours, index, solve and maps.
double SolveSeconds(const InversionResult& r) {
  return Stage(r, "colours") + Stage(r, "build_index") + Stage(r, "solve_pixels") + Stage(r, "maps");
}

void ReportStages(const InversionResult& r, std::ostream& rep) {
  for (const auto& [stage, s] : r.timings_s) rep << "  " << stage << ": " << s << " s\n";
}

// Paper mode, every global fitted (the joint fit, the default).
void ReportPaper(const InversionResult& paper, double mpx, std::size_t pixels, std::ostream& rep) {
  const double fit_s = Stage(paper, "fit_joint") + Stage(paper, "fit_d0_sweep") + Stage(paper, "fit_roughness_gain");
  rep << "\n## paper mode (D0, alpha, gain fitted)\n"
      << "fitted: D0 " << paper.d0_fit_nm << " nm (truth 118), alpha " << paper.roughness_fit
      << " (truth 30), gain " << paper.gain_fit << " (truth 0.8), mean dE00 " << paper.mean_delta_e00 << "\n"
      << "distinct colours: " << paper.distinct_colours << " of " << pixels << " pixels\n";
  ReportStages(paper, rep);
  rep << "global fit (joint fit and the sweep's curve): " << fit_s << " s\n"
      << "per-pixel theta_m solve (colours + index + solve + maps): " << mpx / SolveSeconds(paper) << " Mpx/s\n"
      << "whole run: " << Total(paper) << " s = " << mpx / Total(paper) << " Mpx/s\n"
      << "ambiguity search and maps: " << Stage(paper, "ambiguity") + Stage(paper, "ambiguity_maps") << " s, "
      << (paper.ambiguity ? paper.ambiguity->ambiguous_pixels : 0) << " ambiguous pixels\n";
}

// Paper mode with the globals fixed (what a known sample needs).
void ReportFixed(const InversionFiles& files, const InversionOptions& o, double mpx, std::ostream& rep) {
  InversionOptions fixed = o;
  fixed.d0_nm = 118;
  fixed.roughness = 30;
  fixed.gain = 0.8;
  const InversionResult pf = InvertFiles(files, fixed);
  rep << "\n## paper mode, globals fixed (reads one table slice)\n";
  ReportStages(pf, rep);
  rep << "theta_m solve: " << mpx / SolveSeconds(pf) << " Mpx/s; whole run " << mpx / Total(pf) << " Mpx/s\n";
}

// Free mode, gain fixed, kd-tree with the colour cache, and without it.
InversionResult ReportFree(const InversionFiles& files, const InversionOptions& free, double mpx, std::ostream& rep) {
  InversionResult fr = InvertFiles(files, free);
  rep << "\n## free mode (gain fixed 0.8), kd-tree k = " << free.search.knn << " (the default) + colour cache\n";
  ReportStages(fr, rep);
  rep << "search points " << fr.search_points << " (valid nodes merged by identical Lab)\n"
      << "solve: " << mpx / SolveSeconds(fr) << " Mpx/s; whole run " << mpx / Total(fr) << " Mpx/s\n"
      << "ambiguity search and maps: " << Stage(fr, "ambiguity") + Stage(fr, "ambiguity_maps") << " s, "
      << (fr.ambiguity ? fr.ambiguity->ambiguous_pixels : 0) << " ambiguous pixels\n";
  InversionOptions nocache = free;
  nocache.colour_cache = false;
  const InversionResult nc = InvertFiles(files, nocache);
  rep << "free mode without the colour cache: solve " << mpx / SolveSeconds(nc) << " Mpx/s\n";
  return fr;
}

// The straightforward design on a pixel sample, against free mode's nodes.
void ReportStraightforward(const Table& table, const RgbImage& img, const InversionResult& fr, double mpx,
                           std::size_t sample, std::ostream& rep) {
  const Straightforward sf = RunStraightforward(table, img, 0.8, sample);
  const double sf_mpx_s = static_cast<double>(sf.pixels) / 1e6 / sf.seconds;
  std::size_t same = 0;
  for (std::size_t p = 0; p < sf.pixels; ++p) same += static_cast<std::int64_t>(sf.node[p]) == fr.node_index[p];
  rep << "\n## straightforward design (one FLANN query per pixel, raw table, k = 8, re-rank, no cache)\n"
      << sf.pixels << " pixels in " << sf.seconds << " s = " << sf_mpx_s << " Mpx/s\n"
      << "free mode vs straightforward: " << (mpx / SolveSeconds(fr)) / sf_mpx_s << " x faster; same node for "
      << 100.0 * static_cast<double>(same) / static_cast<double>(sf.pixels) << " % of pixels\n";
}

// kd-tree + re-rank against the exhaustive CIEDE2000 minimum (free mode) on a corner.
void ReportExactness(const InversionFiles& files, const InversionOptions& free, bool quick, std::ostream& rep) {
  InversionOptions ex = free;
  ex.search.exhaustive = true;
  ex.roi = Roi{0, 0, quick ? 20 : 40, quick ? 10 : 30};
  InversionOptions kd = free;
  kd.roi = ex.roi;
  const auto t_ex = Clock::now();
  const InversionResult re = InvertFiles(files, ex);
  const double ex_s = Since(t_ex);
  const InversionResult rk = InvertFiles(files, kd);
  std::size_t n = 0, agree = 0;
  double excess_sum = 0, excess_max = 0;
  for (std::size_t p = 0; p < re.node_index.size(); ++p) {
    if (re.node_index[p] < 0) continue;
    ++n;
    agree += re.node_index[p] == rk.node_index[p];
    const double excess = rk.delta_e00[p] - re.delta_e00[p];
    excess_sum += excess;
    excess_max = std::max(excess_max, excess);
  }
  rep << "\n## kd-tree (k = " << free.search.knn << ", the default) + CIEDE2000 re-rank vs exhaustive CIEDE2000, free mode, "
      << n << " pixels\n"
      << "same node: " << 100.0 * static_cast<double>(agree) / static_cast<double>(n) << " %; dE00 excess mean "
      << excess_sum / static_cast<double>(n) << ", max " << excess_max << "; exhaustive took " << ex_s << " s\n";
}

}  // namespace
}  // namespace filmcolor

int main(int argc, char** argv) {
  filmcolor::UseTransparentHugePages(argv);  // huge pages, as lutgen and invert run (common/cli/huge_pages.h)
  using namespace filmcolor;
  bool quick = false;
  std::string out_path = "bench/results/invert.txt", keep_dir;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--quick") quick = true;
    else if (a == "--out" && i + 1 < argc) out_path = argv[++i];
    else if (a == "--keep" && i + 1 < argc) keep_dir = argv[++i];
  }
  const int w = quick ? 400 : 1600, h = quick ? 300 : 1200;
  const std::string dir = (std::filesystem::temp_directory_path() / "filmcolor_bench_invert").string();
  std::filesystem::create_directories(dir);
  std::ostringstream rep;
  rep << "# bench_invert: " << w << " x " << h << " 8-bit image, table 81 x 241 x 40, " << omp_get_max_threads()
      << " threads\n";

  auto t0 = Clock::now();
  const Table table = MakeTable();
  WriteTableHdf5(table, dir + "/table.h5");
  rep << "table generate + write: " << Since(t0) << " s\n";
  const RgbImage img = RenderScene(table, w, h, 118, 30, 0.8, 1.0, 1);
  WriteRgb8Png(dir + "/image.png", w, h, std::vector<std::uint8_t>(img.rgb.begin(), img.rgb.end()));
  const double mpx = static_cast<double>(img.pixel_count()) / 1e6;

  InversionOptions o;
  InversionFiles files;
  files.image = dir + "/image.png";
  files.table = dir + "/table.h5";
  InversionResult paper = InvertFiles(files, o);
  if (!keep_dir.empty()) {
    std::filesystem::create_directories(keep_dir);
    WriteInversionOutputs(paper, o, files, "bench_invert", keep_dir, QuickLooks::kAll);
  }
  ReportPaper(paper, mpx, img.pixel_count(), rep);
  ReportFixed(files, o, mpx, rep);
  InversionOptions free = o;
  free.mode = InversionMode::kFree;
  free.gain = 0.8;
  const InversionResult fr = ReportFree(files, free, mpx, rep);
  ReportStraightforward(table, img, fr, mpx, quick ? 20000 : 200000, rep);
  ReportExactness(files, free, quick, rep);

  std::cout << rep.str();
  if (!out_path.empty()) {
    std::filesystem::create_directories(std::filesystem::path(out_path).parent_path());
    std::ofstream(out_path) << rep.str();
  }
  if (!keep_dir.empty()) {
    std::filesystem::copy_file(dir + "/image.png", keep_dir + "/image.png",
                               std::filesystem::copy_options::overwrite_existing);
    std::filesystem::copy_file(dir + "/table.h5", keep_dir + "/table.h5",
                               std::filesystem::copy_options::overwrite_existing);
  }
  std::filesystem::remove_all(dir);
  return 0;
}
