// NodeSearch agreement with the exhaustive CIEDE2000 minimum and query rate,
// in one run, for the knn method in φ at k = 8, 32 (the default) and 128, in CIELAB at 8 and 128, the
// certified method and the exhaustive reference (docs/performance.md, "kd-tree
// against the exact minimum").  Writes a Markdown report.
//
//   build/bench/bench_node_agreement [--table T.h5] [--image I.png --gain G]...
//                                    [--queries N] [--repeats R] [--out FILE]
//
// Without --table the table-like point set of bench_node_search.cpp
// (81 × 241 × 40 nodes) is searched.  Queries: N table colours perturbed by
// noise of uniform magnitude 0–3 ΔE*ab in a uniform random direction (out of
// the table's gamut as often as not), plus up to N distinct colours of each
// image at its gain (its Lab by the camera model, invert/camera.h).  Query
// rates are single queries on one thread, best of R passes; the exhaustive
// rate is measured on the first 20 queries.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "common/cli/huge_pages.h"
#include "bench/table_like_points.h"
#include "common/colour/colour.h"
#include "common/io/image_io.h"
#include "common/io/table_io.h"
#include "invert/camera.h"
#include "invert/global_fit.h"
#include "invert/node_search.h"

namespace filmcolor {
namespace {


struct QuerySet {
  std::string name;
  std::vector<Vec3> lab;
};

// Node colours plus noise of magnitude U(0, max_de) ΔE*ab in a random direction.
std::vector<Vec3> NoisyQueries(const SliceNodes& s, std::size_t n, double max_de, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, s.nodes.size() - 1);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> size(0.0, max_de);
  std::vector<Vec3> q(n);
  for (Vec3& v : q) {
    const std::size_t i = pick(rng);
    Vec3 d = {gauss(rng), gauss(rng), gauss(rng)};
    const double norm = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), m = size(rng);
    for (int c = 0; c < 3; ++c) v[c] = static_cast<double>(s.lab[3 * i + c]) + m * d[c] / norm;
  }
  return q;
}

// Up to n distinct colours of an image, in Lab at `gain` (seeded sample).
std::vector<Vec3> ImageQueries(const std::string& path, double gain, const Vec3& white, std::size_t n) {
  const RgbImage image = LoadRgbImage(path);
  const DistinctColours colours = CompactColours(image, std::vector<std::uint8_t>(image.pixel_count(), 0));
  std::vector<Vec3> lab = DistinctLab(colours, gain, white);
  std::shuffle(lab.begin(), lab.end(), std::mt19937_64(7));
  if (lab.size() > n) lab.resize(n);
  return lab;
}

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct MethodRow {
  std::string name;
  SearchOptions options;
};

struct Measured {
  double agreement = 0, mean_excess = 0, max_excess = 0, queries_per_s = 0, build_s = 0;
};

// Single queries on one thread, best of `repeats` passes.
double QueryRate(const NodeSearch& ns, const std::vector<Vec3>& q, int repeats, std::vector<NodeMatch>& out) {
  double best = 1e300;
  out.assign(q.size(), NodeMatch{});
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < q.size(); ++i) out[i] = ns.Nearest(q[i]);
    best = std::min(best, Seconds(t0));
  }
  return static_cast<double>(q.size()) / best;
}

int Run(int argc, char** argv) {
  std::string table_path, out_path;
  std::vector<std::pair<std::string, double>> images;
  std::size_t n_queries = 1000;
  int repeats = 3;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    const auto next = [&]() -> std::string {
      if (a + 1 >= argc) throw std::runtime_error(arg + ": expected a value");
      return argv[++a];
    };
    if (arg == "--table") table_path = next();
    else if (arg == "--image") images.emplace_back(next(), 1.0);
    else if (arg == "--gain" && !images.empty()) images.back().second = std::stod(next());
    else if (arg == "--queries") n_queries = std::stoul(next());
    else if (arg == "--repeats") repeats = std::stoi(next());
    else if (arg == "--out") out_path = next();
    else throw std::runtime_error("unknown argument " + arg + " (see the file comment)");
  }

  SliceNodes set;
  Vec3 white = SrgbWhiteXyz();
  std::string set_name;
  if (table_path.empty()) {
    set = TableLikePoints(81, 241, 40);
    set_name = "table-like set (no physics), 81 × 241 × 40 nodes";
  } else {
    const Table t = ReadTableHdf5(table_path);
    set = CollectValidNodes(t, std::nullopt, std::nullopt);
    white = {t.white_xyz[0], t.white_xyz[1], t.white_xyz[2]};
    set_name = table_path + ", " + std::to_string(t.axes.nD0()) + " × " + std::to_string(t.axes.nTheta()) + " × " +
               std::to_string(t.axes.nAlpha()) + " nodes";
  }
  std::vector<QuerySet> query_sets;
  query_sets.push_back({"table colours + 0–3 ΔE*ab noise", NoisyQueries(set, n_queries, 3.0, 11)});
  for (const auto& [path, gain] : images) {
    std::ostringstream name;
    name << "distinct colours of " << path << " at gain " << gain;
    query_sets.push_back({name.str(), ImageQueries(path, gain, white, n_queries)});
  }

  // The rates are compared with the first row, φ at k = 8 (the default until
  // 2026-12-22, and the knn of the rate target).
  // The certified row runs at invert's defaults (SearchOptions{}).
  SearchOptions knn8, knn_default, knn128, lab8, lab128, certified, exhaustive;
  for (SearchOptions* o : {&knn8, &knn_default, &knn128, &lab8, &lab128}) o->certified = false;
  knn8.knn = lab8.knn = 8;
  knn128.knn = lab128.knn = 128;
  lab8.knn_space = lab128.knn_space = SearchOptions::KnnSpace::kCielab;
  exhaustive.exhaustive = true;
  const std::vector<MethodRow> methods = {
      {"knn in φ, k = 8 (kdtree --knn 8)", knn8},
      {"knn in φ, k = " + std::to_string(knn_default.knn) + " (kdtree)", knn_default},
      {"knn in φ, k = 128", knn128},
      {"knn in CIELAB, k = 8 (kdtree-lab --knn 8)", lab8},
      {"knn in CIELAB, k = 128", lab128},
      {"certified, knn = " + std::to_string(certified.knn) + " (the default: exact within --certify-max-de)",
       certified},
      {"exhaustive", exhaustive}};
  std::vector<std::unique_ptr<NodeSearch>> searches;
  for (const MethodRow& m : methods) searches.push_back(std::make_unique<NodeSearch>(set.lab, set.nodes, m.options));

  std::ostringstream md;
  char date[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%d %H:%M", std::localtime(&now));
  md << "# NodeSearch: agreement with the exhaustive CIEDE2000 minimum and query rate\n\n"
     << "Written by `bench/bench_node_agreement`";
  for (int a = 1; a < argc; ++a) md << " " << argv[a];
  md << " on " << date << ", " << omp_get_num_procs() << " cores (rates: one thread, single queries, best of "
     << repeats << "; the exhaustive rate on 20 queries).\n\n"
     << "Point set: " << set_name << " → " << searches[0]->point_count() << " search points after merging "
     << "identical colours.\n\n";
  for (const QuerySet& qs : query_sets) {
    std::vector<NodeMatch> ref = searches.back()->Nearest(qs.lab);  // all cores
    md << "## " << qs.name << " (" << qs.lab.size() << " queries)\n\n"
       << "| method | same node as exhaustive | mean / max excess ΔE00 | queries/s | vs φ, k = 8 | build s |\n"
       << "|---|---|---|---|---|---|\n";
    double rate_knn8 = 0;
    for (std::size_t mi = 0; mi < methods.size(); ++mi) {
      const NodeSearch& ns = *searches[mi];
      const bool is_exhaustive = methods[mi].options.exhaustive;
      std::vector<NodeMatch> got;
      const std::vector<Vec3> timed(qs.lab.begin(), qs.lab.begin() + std::min<std::ptrdiff_t>(
                                                                          is_exhaustive ? 20 : qs.lab.size(),
                                                                          static_cast<std::ptrdiff_t>(qs.lab.size())));
      Measured r;
      r.queries_per_s = QueryRate(ns, timed, is_exhaustive ? 1 : repeats, got);
      r.build_s = ns.build_seconds();
      if (is_exhaustive) got = ref;
      std::size_t same = 0;
      for (std::size_t i = 0; i < ref.size(); ++i) {
        if (got[i].node == ref[i].node) ++same;
        const double excess = got[i].delta_e00 - ref[i].delta_e00;
        r.mean_excess += excess;
        r.max_excess = std::max(r.max_excess, excess);
      }
      r.agreement = 100.0 * static_cast<double>(same) / static_cast<double>(ref.size());
      r.mean_excess /= static_cast<double>(ref.size());
      if (mi == 0) rate_knn8 = r.queries_per_s;
      char line[256];
      std::snprintf(line, sizeof line, "| %s | %.2f %% | %.4f / %.3f | %.0f | %.2f× | %.2f |\n",
                    methods[mi].name.c_str(), r.agreement, r.mean_excess, r.max_excess, r.queries_per_s,
                    r.queries_per_s / rate_knn8, r.build_s);
      md << line;
      std::cerr << line;
    }
    md << "\n";
  }
  std::cout << md.str();
  if (!out_path.empty()) {
    std::ofstream f(out_path);
    f << md.str();
    if (!f) throw std::runtime_error(out_path + ": cannot write the report");
  }
  return 0;
}

}  // namespace
}  // namespace filmcolor

int main(int argc, char** argv) {
  filmcolor::UseTransparentHugePages(argv);  // huge pages, as lutgen and invert run (common/cli/huge_pages.h)
  try {
    return filmcolor::Run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "bench_node_agreement: " << e.what() << "\n";
    return 1;
  }
}
