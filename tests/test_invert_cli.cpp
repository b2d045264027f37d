// `invert` end to end, in-process: round trips on images rendered from known
// table nodes, each mask, each bad input, and the outputs other tools rely on.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <tiffio.h>

#include <algorithm>

#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <tuple>

#include <sys/mount.h>
#include <unistd.h>

#include <set>

#include "common/colour/ciede2000.h"
#include "common/core/free_space.h"
#include "common/core/run_lock.h"
#include "common/io/run_manifest.h"
#include "common/io/image_codecs.h"
#include "common/io/table_io.h"
#include "common/io/truth_io.h"
#include "invert/camera.h"
#include "invert/invert_app.h"
#include "invert/map_export.h"
#include "invert/node_search.h"
#include "lutgen/lutgen_app.h"
#include "tests/cli_test_util.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;
using filmcolor_test::InGamut;
using filmcolor_test::ModelXyzToLinearRgb;
using filmcolor_test::NodeXyz;
using filmcolor_test::TempDir;


struct Scene {
  RgbImage image;
  std::vector<std::int64_t> node;  // rendered node per pixel
};

// W × H 16-bit image of random in-gamut nodes.  d0/alpha fixed (paper-like
// scene) or free (any node) when NaN.
Scene Render(int w, int h, double d0, double alpha, double gain, std::uint64_t seed) {
  const Table& t = filmcolor_test::FixtureTable();
  std::vector<std::size_t> candidates;
  for (std::size_t node = 0; node < t.axes.NodeCount(); ++node) {
    if (!t.valid[node]) continue;
    const std::size_t ia = node % t.axes.nAlpha(), id = node / (t.axes.nTheta() * t.axes.nAlpha());
    if (!std::isnan(d0) && std::abs(t.axes.d0_nm[id] - d0) > 1e-9) continue;
    if (!std::isnan(alpha) && std::abs(t.axes.roughness[ia] - alpha) > 1e-9) continue;
    if (InGamut(ModelXyzToLinearRgb(NodeXyz(t, node), gain))) candidates.push_back(node);
  }
  EXPECT_GT(candidates.size(), 10u);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, candidates.size() - 1);
  Scene s;
  s.image.width = w;
  s.image.height = h;
  s.image.bits = 16;
  for (int i = 0; i < w * h; ++i) {
    const std::size_t node = candidates[pick(rng)];
    s.node.push_back(static_cast<std::int64_t>(node));
    for (double v : ModelXyzToLinearRgb(NodeXyz(t, node), gain)) s.image.rgb.push_back(SrgbEncode16(v));
  }
  return s;
}

class InvertCli : public ::testing::Test {
 protected:
  int Run(std::vector<std::string> args) {
    args.insert(args.begin(), "invert");
    out_.str("");
    err_.str("");
    return RunInvert(args, out_, err_);
  }
  std::vector<std::string> Base(const std::string& image) {
    return {"--image", image, "--table", FILMCOLOR_FIXTURE_TABLE, "--out", dir_.str(), "--quiet"};
  }
  nlohmann::json Summary() {
    std::ifstream f(dir_ / "summary.json");
    return nlohmann::json::parse(f);
  }
  template <typename T>
  std::vector<T> ReadMap(const std::string& name, hid_t type) {
    const hid_t f = H5Fopen((dir_ / "result.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
    const hid_t s = H5Dget_space(d);
    std::vector<T> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(s)));
    H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    H5Sclose(s);
    H5Dclose(d);
    H5Fclose(f);
    return v;
  }
  bool HasDataset(const std::string& name) {
    const hid_t f = H5Fopen((dir_ / "result.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const bool found = H5Lexists(f, name.c_str(), H5P_DEFAULT) > 0;
    H5Fclose(f);
    return found;
  }
  double RootDouble(const std::string& name) {
    const hid_t f = H5Fopen((dir_ / "result.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t a = H5Aopen(f, name.c_str(), H5P_DEFAULT);
    double v = NAN;
    H5Aread(a, H5T_NATIVE_DOUBLE, &v);
    H5Aclose(a);
    H5Fclose(f);
    return v;
  }
  void ExpectFailsCleanly(const std::vector<std::string>& args, const std::string& needle) {
    EXPECT_NE(Run(args), 0) << needle;
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
    EXPECT_NE(e.find(needle), std::string::npos) << e;
    EXPECT_FALSE(fs::exists(dir_ / "result.h5")) << needle;
  }
  TempDir dir_;
  std::ostringstream out_, err_;
};

// --version needs no other option (it was refused with "--table is required").
TEST_F(InvertCli, VersionPrintsTheVersionAlone) {
  EXPECT_EQ(Run({"--version"}), 0) << err_.str();
  EXPECT_EQ(out_.str(), std::string("invert ") + FILMCOLOR_VERSION + "\n");
  EXPECT_EQ(err_.str(), "");
}

TEST_F(InvertCli, FreeModeRoundTripRecoversTheRenderedNodes) {
  const Scene s = Render(24, 16, NAN, NAN, 1.0, 3);
  WriteRgbPng(dir_ / "img.png", s.image);
  ASSERT_EQ(Run([&] {
              auto a = Base(dir_ / "img.png");
              a.insert(a.end(), {"--mode", "free", "--gain", "1", "--search", "exhaustive"});
              return a;
            }()),
            0)
      << err_.str();
  const auto nodes = ReadMap<std::int64_t>("node_index", H5T_NATIVE_INT64);
  const Table& t = filmcolor_test::FixtureTable();
  ASSERT_EQ(nodes.size(), s.node.size());
  std::size_t same = 0;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    ASSERT_GE(nodes[i], 0);
    if (nodes[i] == s.node[i]) {
      ++same;
      continue;
    }
    // Two nodes closer than the 16-bit quantisation: the answer must be within it.
    const auto lab = [&](std::int64_t n) {
      return Vec3{t.lab[n * 3], t.lab[n * 3 + 1], t.lab[n * 3 + 2]};
    };
    EXPECT_LT(DeltaE2000(lab(nodes[i]), lab(s.node[i])), 0.02) << i;
  }
  EXPECT_GT(same, nodes.size() * 9 / 10);
  // pixel_xy is each pixel's chromaticity: the rendered node's, to the
  // 16-bit quantisation.
  {
    const auto xy = ReadMap<float>("pixel_xy", H5T_NATIVE_FLOAT);
    ASSERT_EQ(xy.size(), 2 * s.node.size());
    for (std::size_t i = 0; i < s.node.size(); ++i) {
      const auto ref = XyzToXy(NodeXyz(t, static_cast<std::size_t>(s.node[i])));
      EXPECT_NEAR(xy[2 * i], ref[0], 1e-4) << i;
      EXPECT_NEAR(xy[2 * i + 1], ref[1], 1e-4) << i;
    }
  }
  const auto j = Summary();
  EXPECT_LT(j["mean_delta_e00"].get<double>(), 0.01);
  EXPECT_EQ(j["mode"], "free");
  // The kd-tree path agrees with the exhaustive one on this image.
  auto kd = Base(dir_ / "img.png");
  kd.insert(kd.end(), {"--mode", "free", "--gain", "1"});
  ASSERT_EQ(Run(kd), 0) << err_.str();
  const auto kd_nodes = ReadMap<std::int64_t>("node_index", H5T_NATIVE_INT64);
  std::size_t agree = 0;
  for (std::size_t i = 0; i < nodes.size(); ++i) agree += kd_nodes[i] == nodes[i];
  EXPECT_GT(agree, nodes.size() * 95 / 100);
}

TEST_F(InvertCli, PaperModeRecoversTheGlobalsAndTheTilts) {
  const Scene s = Render(40, 30, 118, 30, 0.8, 5);
  WriteRgbPng(dir_ / "img.png", s.image);
  ASSERT_EQ(Run(Base(dir_ / "img.png")), 0) << err_.str();
  const auto j = Summary();
  EXPECT_NEAR(j["d0_nm"].get<double>(), 118.0, 2.0);
  EXPECT_NEAR(j["gain"].get<double>(), 0.8, 0.08);
  EXPECT_TRUE(j.contains("d0_sweep"));
  EXPECT_FALSE(j.contains("tilt_fit"));  // no height map: nothing height-related
  EXPECT_FALSE(j.contains("flat_region"));
  // The default quick-looks are the small figures; the full-size maps only with --quicklooks all.
  for (const char* png : {"mask.png", "theta_m_histogram.png", "d0_sweep.png"})
    EXPECT_TRUE(fs::exists(dir_ / png)) << png;
  for (const char* png : {"theta_m.png", "thickness.png", "delta_e00.png"}) EXPECT_FALSE(fs::exists(dir_ / png)) << png;
  // Paper mode's D0 and α are one value each: root attributes, not maps.
  EXPECT_FALSE(HasDataset("d0_nm"));
  EXPECT_FALSE(HasDataset("roughness"));
  EXPECT_DOUBLE_EQ(RootDouble("d0_nm"), j["d0_nm"].get<double>());
  EXPECT_DOUBLE_EQ(RootDouble("roughness"), j["roughness"].get<double>());
  EXPECT_NE(out_.str().find("mean dE00"), std::string::npos);
  // summary.json's mean and median equal those of the delta_e00 map.
  {
    auto de = ReadMap<float>("delta_e00", H5T_NATIVE_FLOAT);
    std::vector<double> valid;
    for (float v : de)
      if (std::isfinite(v)) valid.push_back(v);
    ASSERT_EQ(valid.size(), j["valid_pixels"].get<std::size_t>());
    double sum = 0;
    for (double v : valid) sum += v;
    EXPECT_NEAR(j["mean_delta_e00"].get<double>(), sum / static_cast<double>(valid.size()), 1e-5);
    std::sort(valid.begin(), valid.end());
    EXPECT_NEAR(j["median_delta_e00"].get<double>(), valid[valid.size() / 2], 1e-5);
  }
  // With the globals fixed at the truth, every pixel gets its rendered node
  // (node_index refers to the table file with --d0-method sweep; the joint
  // fit's refers to its regenerated column).
  auto fixed = Base(dir_ / "img.png");
  fixed.insert(fixed.end(), {"--d0", "118", "--roughness", "30", "--gain", "0.8", "--d0-method", "sweep"});
  ASSERT_EQ(Run(fixed), 0) << err_.str();
  const auto nodes = ReadMap<std::int64_t>("node_index", H5T_NATIVE_INT64);
  const auto theta = ReadMap<float>("theta_m_deg", H5T_NATIVE_FLOAT);
  const Table& t = filmcolor_test::FixtureTable();
  std::size_t same = 0;
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    same += nodes[i] == s.node[i];
    const std::size_t it = (static_cast<std::size_t>(s.node[i]) / t.axes.nAlpha()) % t.axes.nTheta();
    EXPECT_NEAR(theta[i], t.axes.theta_m_deg[it], 0.5 + 1e-6) << i;
  }
  EXPECT_GT(same, nodes.size() * 95 / 100);
  const auto jf = Summary();
  // Only the one (D0, α) slice was read from the table.
  EXPECT_EQ(jf["table_nodes_read"].get<std::size_t>(), t.axes.nTheta());
  EXPECT_FALSE(jf.contains("d0_sweep"));
}

TEST_F(InvertCli, MasksEachReason) {
  Scene s = Render(8, 4, NAN, NAN, 1.0, 7);
  s.image.rgb[0] = 65535;                                      // pixel 0 saturated
  for (int c = 0; c < 3; ++c) s.image.rgb[3 + c] = 200;        // pixel 1 nearly black → shadow
  WriteRgbPng(dir_ / "img.png", s.image);
  std::vector<float> h(32, 100.0f);
  h[2] = NAN;  // pixel 2 has no height
  WriteFloatTiff(dir_ / "h.tiff", 8, 4, h);
  auto args = Base(dir_ / "img.png");
  // No ambiguity search: this test is about the other codes (free mode marks
  // most pixels of this table ambiguous, see tests/test_ambiguity.cpp).
  args.insert(args.end(), {"--mode", "free", "--gain", "1", "--height", dir_ / "h.tiff", "--no-ambiguity"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  const auto mask = ReadMap<std::uint8_t>("mask", H5T_NATIVE_UINT8);
  EXPECT_EQ(mask[0], 2);  // saturated
  EXPECT_EQ(mask[1], 1);  // shadow
  EXPECT_EQ(mask[2], 3);  // non-finite height
  EXPECT_EQ(mask[3], 0);
  const auto j = Summary();
  EXPECT_EQ(j["masked_pixels"]["saturated"], 1);
  EXPECT_EQ(j["masked_pixels"]["shadow"], 1);
  EXPECT_EQ(j["masked_pixels"]["non_finite_height"], 1);
  EXPECT_TRUE(j.contains("tilt_fit"));
}

TEST_F(InvertCli, QuickLooksAndModeMapsAreWrittenOnlyWhenAsked) {
  const Scene s = Render(24, 16, NAN, NAN, 1.0, 7);
  WriteRgbPng(dir_ / "img.png", s.image);
  const auto pngs = [&] {
    std::vector<std::string> found;
    for (const auto& e : fs::directory_iterator(fs::path(dir_.str())))
      if (e.path().extension() == ".png" && e.path().filename() != "img.png") found.push_back(e.path().filename());
    std::sort(found.begin(), found.end());
    return found;
  };
  // Free mode, defaults: no ambiguity search (nearly every pixel would be
  // ambiguous), D0 and α maps written (they vary per pixel).
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--mode", "free", "--gain", "1", "--quicklooks", "none"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  EXPECT_TRUE(pngs().empty());
  EXPECT_TRUE(HasDataset("d0_nm"));
  EXPECT_TRUE(HasDataset("roughness"));
  EXPECT_FALSE(HasDataset("ambiguity_gap_de00"));
  EXPECT_FALSE(Summary()["ambiguity"]["enabled"].get<bool>());
  EXPECT_NE(out_.str().find("/{result.h5,summary.json}\n"), std::string::npos) << out_.str();
  // Every write is a stage of its own: summary.json holds those before it,
  // result.h5 (written last) every stage but its own.
  const auto timings = Summary()["timings_s"];
  EXPECT_TRUE(timings.contains("write_quicklooks")) << timings.dump();
  EXPECT_FALSE(timings.contains("write_result")) << timings.dump();
  EXPECT_GE(RootDouble("time_write_summary_s"), 0.0);
  args.back() = "all";
  ASSERT_EQ(Run(args), 0) << err_.str();
  EXPECT_EQ(pngs(), (std::vector<std::string>{"delta_e00.png", "mask.png", "theta_m.png", "theta_m_histogram.png",
                                              "thickness.png"}));
  EXPECT_NE(Run({"--image", "x.png", "--table", "t.h5", "--out", dir_.str(), "--quicklooks", "some"}), 0);
  EXPECT_NE(err_.str().find("--quicklooks"), std::string::npos) << err_.str();
}

TEST_F(InvertCli, NonsenseOptionValuesAreRefusedBeforeAnyWork) {
  const Scene s = Render(8, 6, 118, 30, 0.8, 3);
  WriteRgbPng(dir_ / "img.png", s.image);
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--fit-sample", "-1"}, {"--fit-sample", "1.5"}, {"--fit-sample", "many"}, {"--ambiguity-candidates", "-1"}, {"--max-de", "nan"},   {"--order-de", "nan"},
      {"--d0-refine-window", "nan"}, {"--gain", "1e-300"},       {"--gain", "inf"},     {"--pixel-size", "0"},
      {"--tilt-bin", "0"},       {"--grain-min-px", "-5"},       {"--ambiguity-theta", "nan"},
      {"--certify-max-de", "0"}, {"--certify-max-de", "nan"}, {"--alternative-proof-de", "-1"},
      {"--alternative-proof-de", "nan"}, {"--facet-length", "-5"}, {"--facet-length", "nan"}};
  for (const auto& [flag, value] : cases) {
    auto args = Base(dir_ / "img.png");
    args.insert(args.end(), {flag, value});
    ExpectFailsCleanly(args, flag);
  }
  // A flag that needs a height map, without one.
  auto args = Base(dir_ / "img.png");
  args.push_back("--tilt-scale-from-height");
  ExpectFailsCleanly(args, "--tilt-scale-from-height");
}

// The default search (certified within --certify-max-de) against the
// exhaustive one, on pixels on and off the table: every pixel within the
// limit has the exhaustive node and is counted as proved, and no other is;
// --search kdtree proves none.
TEST_F(InvertCli, DefaultSearchProvesExactlyThePixelsWithinTheCertifyLimit) {
  Scene s = Render(24, 16, NAN, NAN, 1.0, 7);
  // Every third pixel's red raised by a varying amount: off the table by
  // anything from a fraction of a ΔE00 to several.
  for (std::size_t i = 0; i < s.node.size(); i += 3) {
    std::uint16_t& red = s.image.rgb[3 * i];
    red = static_cast<std::uint16_t>(std::min<std::size_t>(65535, red + 40 * i));
  }
  WriteRgbPng(dir_ / "img.png", s.image);
  const auto run = [&](std::vector<std::string> extra) {
    auto args = Base(dir_ / "img.png");
    args.insert(args.end(), {"--mode", "free", "--gain", "1"});
    args.insert(args.end(), extra.begin(), extra.end());
    EXPECT_EQ(Run(args), 0) << err_.str();
  };
  run({"--search", "exhaustive"});
  const auto exhaustive_node = ReadMap<std::int64_t>("node_index", H5T_NATIVE_INT64);
  const auto exhaustive_de = ReadMap<float>("delta_e00", H5T_NATIVE_FLOAT);
  const std::size_t valid = Summary()["valid_pixels"];
  EXPECT_EQ(Summary()["search"]["proved_exact_pixels"], valid);
  run({});
  const nlohmann::json search = Summary()["search"];
  EXPECT_EQ(search["method"], "certified");
  const double limit = search["certify_max_de00"];
  EXPECT_EQ(limit, SearchOptions{}.certify_max_de00);
  // The fixture table is above the size that is proved whatever the limit.
  ASSERT_GT(Summary()["search_points"], SearchOptions{}.certify_every_query_up_to_points);
  const auto node = ReadMap<std::int64_t>("node_index", H5T_NATIVE_INT64);
  const auto de = ReadMap<float>("delta_e00", H5T_NATIVE_FLOAT);
  std::size_t within = 0;
  for (std::size_t i = 0; i < node.size(); ++i) {
    if (!(exhaustive_de[i] <= limit)) continue;  // beyond the limit, or masked (NaN)
    ++within;
    EXPECT_EQ(node[i], exhaustive_node[i]) << i;
    EXPECT_EQ(de[i], exhaustive_de[i]) << i;
  }
  EXPECT_EQ(search["proved_exact_pixels"], within);
  EXPECT_GT(within, valid / 2);
  EXPECT_LT(within, valid);  // the limit is crossed
  run({"--certify-max-de", "inf"});
  EXPECT_EQ(Summary()["search"]["certify_max_de00"], "inf");
  EXPECT_EQ(Summary()["search"]["proved_exact_pixels"], valid);
  EXPECT_EQ(ReadMap<std::int64_t>("node_index", H5T_NATIVE_INT64), exhaustive_node);
  run({"--search", "kdtree"});
  EXPECT_EQ(Summary()["search"]["proved_exact_pixels"], 0);
  // Paper mode searches one θm column, which is proved for every pixel.

  {
    auto args = Base(dir_ / "img.png");
    EXPECT_EQ(Run(args), 0) << err_.str();
    EXPECT_EQ(Summary()["search"]["proved_exact_pixels"], Summary()["valid_pixels"]);
    EXPECT_LE(Summary()["search_points"], SearchOptions{}.certify_every_query_up_to_points);
  }
}

TEST_F(InvertCli, AmbiguityMapMaskAndSummaryAgree) {
  // Free mode on the fixture table: many pixels have another (D0, θm) split
  // of nearly their colour.  The mask code, the gap map and summary.json
  // must tell the same story, and the threshold must order the counts.
  Scene s = Render(16, 8, NAN, NAN, 1.0, 21);
  WriteRgbPng(dir_ / "img.png", s.image);
  std::size_t previous = 0;
  for (const char* de : {"0", "0.5", "3"}) {
    auto args = Base(dir_ / "img.png");
    args.insert(args.end(), {"--mode", "free", "--gain", "1", "--ambiguity", "on", "--ambiguity-de", de});
    ASSERT_EQ(Run(args), 0) << err_.str();
    const auto mask = ReadMap<std::uint8_t>("mask", H5T_NATIVE_UINT8);
    const auto gap = ReadMap<float>("ambiguity_gap_de00", H5T_NATIVE_FLOAT);
    const auto alt = ReadMap<float>("alternative_theta_m_deg", H5T_NATIVE_FLOAT);
    const auto alt_d0 = ReadMap<float>("alternative_d0_nm", H5T_NATIVE_FLOAT);
    std::size_t ambiguous = 0, answered = 0;
    for (std::size_t i = 0; i < mask.size(); ++i) {
      if (!HasAnswer(mask[i])) continue;
      ++answered;
      ambiguous += mask[i] == kMaskAmbiguous;
      EXPECT_EQ(mask[i] == kMaskAmbiguous, gap[i] <= std::stod(de)) << i;
      EXPECT_EQ(std::isfinite(gap[i]), std::isfinite(alt[i])) << i;
      EXPECT_EQ(std::isfinite(gap[i]), std::isfinite(alt_d0[i])) << i;
      // An alternative is a node of the fixture table's D0 axis (100:136:2).
      if (std::isfinite(alt_d0[i])) {
        EXPECT_GE(alt_d0[i], 100.0f) << i;
        EXPECT_LE(alt_d0[i], 136.0f) << i;
        EXPECT_FLOAT_EQ(std::fmod(alt_d0[i] - 100.0f, 2.0f), 0.0f) << i;
      }
    }
    const auto j = Summary();
    ASSERT_TRUE(j["ambiguity"]["enabled"].get<bool>());
    EXPECT_EQ(j["ambiguity"]["ambiguous_pixels"].get<std::size_t>(), ambiguous);
    EXPECT_DOUBLE_EQ(j["ambiguity"]["ambiguous_fraction"].get<double>(),
                     static_cast<double>(ambiguous) / static_cast<double>(answered));
    EXPECT_FALSE(j["masked_pixels"].contains("ambiguous"));  // answered, not masked
    EXPECT_GE(ambiguous, previous) << de;
    previous = ambiguous;
  }
  EXPECT_GT(previous, 0u);
  // Switched off: no ambiguity maps and no code 6.
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--mode", "free", "--gain", "1", "--no-ambiguity"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  for (std::uint8_t m : ReadMap<std::uint8_t>("mask", H5T_NATIVE_UINT8)) EXPECT_NE(m, kMaskAmbiguous);
  EXPECT_FALSE(Summary()["ambiguity"]["enabled"].get<bool>());
}

TEST_F(InvertCli, MaxDeMasksColoursTheTableCannotReach) {
  // Half the pixels are table colours, half a saturated green no oxide film
  // produces (its best ΔE00 is far above 2).
  Scene s = Render(8, 4, NAN, NAN, 1.0, 13);
  for (int i = 16; i < 32; ++i) {
    s.image.rgb[i * 3] = SrgbEncode16(0.02);
    s.image.rgb[i * 3 + 1] = SrgbEncode16(0.8);
    s.image.rgb[i * 3 + 2] = SrgbEncode16(0.02);
  }
  WriteRgbPng(dir_ / "img.png", s.image);
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--mode", "free", "--gain", "1", "--max-de", "2"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  const auto mask = ReadMap<std::uint8_t>("mask", H5T_NATIVE_UINT8);
  for (int i = 0; i < 16; ++i) EXPECT_TRUE(HasAnswer(mask[i])) << i;  // valid or ambiguous
  for (int i = 16; i < 32; ++i) EXPECT_EQ(mask[i], 5) << i;
  EXPECT_EQ(Summary()["masked_pixels"]["beyond_max_de"], 16);
  // Below every residual: everything is masked, which is an error naming the mask.
  fs::remove(dir_ / "result.h5");
  args.back() = "1e-9";
  ExpectFailsCleanly(args, "beyond_max_de");
}

TEST_F(InvertCli, FlatRegionIsFoundAndInverted) {
  const Scene s = Render(20, 20, 118, 30, 0.8, 9);
  WriteRgbPng(dir_ / "img.png", s.image);
  // A height map flat in a 6 × 6 square at (10, 4), steep elsewhere.
  std::vector<float> h(400);
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 20; ++x) {
      const bool flat = x >= 10 && x < 16 && y >= 4 && y < 10;
      h[y * 20 + x] = flat ? 1.0f : static_cast<float>(0.5 * ((x * 7 + y * 13) % 5));  // µm
    }
  WriteFloatTiff(dir_ / "h.tiff", 20, 20, h);
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--height", dir_ / "h.tiff", "--roi", "flat", "--d0", "118", "--roughness", "30"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  const auto j = Summary();
  ASSERT_TRUE(j.contains("flat_region"));
  // Central differences reach one pixel into the square's border, so the
  // flat square is the interior 4 × 4 (border pixels see the steep ring).
  EXPECT_EQ(j["flat_region"]["side_px"].get<int>(), 4);
  EXPECT_EQ(j["flat_region"]["x"].get<int>(), 11);
  EXPECT_EQ(j["flat_region"]["y"].get<int>(), 5);
  EXPECT_DOUBLE_EQ(j["flat_region"]["height_range_nm"].get<double>(), 0.0);
  EXPECT_EQ(j["width"].get<int>(), 4);
}

// Writes a truth.h5 in lutgen scene's format (common/io/truth_io.h) for a
// scene rendered from nodes: one grain-less V-groove truth.
void WriteTruth(const std::string& path, const Scene& s, double gain) {
  const Table& t = filmcolor_test::FixtureTable();
  const std::size_t n = s.node.size();
  std::vector<float> theta(n), thickness(n), xyz(n * 3), zeros(n, 0.0f);
  std::vector<std::uint8_t> mask(n, 0);
  std::vector<std::int32_t> grain(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t node = static_cast<std::size_t>(s.node[i]);
    const std::size_t it = (node / t.axes.nAlpha()) % t.axes.nTheta(), id = node / (t.axes.nTheta() * t.axes.nAlpha());
    theta[i] = static_cast<float>(t.axes.theta_m_deg[it]);
    thickness[i] = static_cast<float>(t.axes.d0_nm[id] + t.facet_length_nm * std::tan(t.axes.theta_m_deg[it] * M_PI / 180));
    for (int c = 0; c < 3; ++c) xyz[i * 3 + c] = t.xyz[node * 3 + c];
  }
  const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const auto put = [&](const char* name, hid_t file_type, hid_t mem_type, const void* data, std::vector<hsize_t> dims) {
    const hid_t sp = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    const hid_t d = H5Dcreate2(f, name, file_type, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    H5Dwrite(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
    H5Dclose(d);
    H5Sclose(sp);
  };
  const auto number = [&](const char* name, double v) {
    const hid_t sp = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, name, H5T_IEEE_F64LE, sp, H5P_DEFAULT, H5P_DEFAULT);
    H5Awrite(a, H5T_NATIVE_DOUBLE, &v);
    H5Aclose(a);
    H5Sclose(sp);
  };
  const hsize_t h = static_cast<hsize_t>(s.image.height), w = static_cast<hsize_t>(s.image.width);
  put("theta_m_deg", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, theta.data(), {h, w});
  put("thickness_nm", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, thickness.data(), {h, w});
  put("macro_height_um", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, zeros.data(), {h, w});
  put("macro_tilt_deg", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, zeros.data(), {h, w});
  put("mask", H5T_STD_U8LE, H5T_NATIVE_UINT8, mask.data(), {h, w});
  put("grain_id", H5T_STD_I32LE, H5T_NATIVE_INT32, grain.data(), {h, w});
  put("grain_theta_m_deg", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, zeros.data(), {1});
  put("grain_thickness_nm", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, zeros.data(), {1});
  put("xyz_model", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, xyz.data(), {h, w, 3});
  number("gain", gain);
  number("format_version", kTruthFormatVersion);
  number("width", static_cast<double>(w));
  number("height", static_cast<double>(h));
  number("grains", 1);
  const hid_t str = H5Tcopy(H5T_C_S1);
  H5Tset_size(str, std::string(kTruthFormatName).size());
  const hid_t sp = H5Screate(H5S_SCALAR);
  const hid_t a = H5Acreate2(f, "format", str, sp, H5P_DEFAULT, H5P_DEFAULT);
  H5Awrite(a, str, kTruthFormatName);
  H5Aclose(a);
  H5Sclose(sp);
  H5Tclose(str);
  H5Fclose(f);
}

TEST_F(InvertCli, TruthComparisonOnASceneRenderedFromNodes) {
  const Scene s = Render(20, 10, 118, 30, 0.8, 19);
  WriteRgbPng(dir_ / "img.png", s.image);
  WriteTruth(dir_ / "truth.h5", s, 0.8);
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--d0", "118", "--roughness", "30", "--gain", "0.8", "--truth", dir_ / "truth.h5"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  const auto j = Summary();
  ASSERT_TRUE(j.contains("truth"));
  EXPECT_EQ(j["truth"]["compared_pixels"].get<std::size_t>(), 200u);
  // Nodes rendered in 16 bits come back (or one within the quantisation):
  // θm errors are 0 or one 0.5° step on a few pixels.
  EXPECT_LT(j["truth"]["theta_rms_deg"].get<double>(), 0.2);
  EXPECT_LT(j["truth"]["noise_floor_de00"].get<double>(), 0.02);  // 16-bit quantisation only
  // A ROI compares the matching part of the truth.
  args.insert(args.end(), {"--roi", "5,2,10,6"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  EXPECT_EQ(Summary()["truth"]["compared_pixels"].get<std::size_t>(), 60u);
  EXPECT_LT(Summary()["truth"]["theta_rms_deg"].get<double>(), 0.2);
  // A truth of another size is refused.
  const Scene other = Render(8, 8, 118, 30, 0.8, 21);
  WriteTruth(dir_ / "other.h5", other, 0.8);
  args.back() = "0,0,20,10";
  args[args.size() - 3] = dir_ / "other.h5";
  fs::remove(dir_ / "result.h5");
  ExpectFailsCleanly(args, "--truth");
}

TEST_F(InvertCli, InterferenceOrdersAreReportedOnThickFilms) {
  // 100–900 nm spans about seven interference orders (period λ/2n ≈ 109 nm):
  // pale high-order colours repeat, so some pixels have another order within
  // 1 ΔE00.  The check must be sound: a flagged pixel's other order is real.
  std::ostringstream lo, le;
  const std::string thick = dir_ / "thick.h5";
  ASSERT_EQ(RunLutgen({"lutgen", "table", "--out", thick, "--d0", "100:900:2", "--theta", "0", "--roughness", "0",
                       "--wavelengths", "380:780:1", "--quiet", "--step-check-pairs", "0"},
                      lo, le),
            0)
      << le.str();
  const Table t = ReadTableHdf5(thick);
  // Pixels: every 10th node, in gamut at gain 1.
  RgbImage img;
  img.bits = 16;
  std::vector<std::size_t> rendered;
  for (std::size_t node = 0; node < t.axes.NodeCount(); node += 10) {
    const Vec3 rgb = ModelXyzToLinearRgb(NodeXyz(t, node), 1.0);
    if (!t.valid[node] || !InGamut(rgb)) continue;
    for (double v : rgb) img.rgb.push_back(SrgbEncode16(v));
    rendered.push_back(node);
  }
  img.width = static_cast<int>(rendered.size());
  img.height = 1;
  WriteRgbPng(dir_ / "img.png", img);
  auto args = Base(dir_ / "img.png");
  args[3] = thick;
  args.insert(args.end(), {"--mode", "free", "--gain", "1"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  const auto j = Summary();
  ASSERT_TRUE(j["order_check"]["enabled"].get<bool>());  // auto: the table spans several orders
  const auto flagged = ReadMap<std::uint8_t>("order_ambiguous", H5T_NATIVE_UINT8);
  const auto gap = ReadMap<float>("order_gap_de00", H5T_NATIVE_FLOAT);
  const auto nodes = ReadMap<std::int64_t>("node_index", H5T_NATIVE_INT64);
  std::size_t n_flagged = 0;
  for (std::size_t i = 0; i < flagged.size(); ++i) {
    if (!flagged[i]) continue;
    ++n_flagged;
    EXPECT_LE(gap[i], 1.0f);
    // Exhaustive check: some node at least half a period thicker or thinner
    // lies within 1 ΔE00 of the answer's residual.
    const auto lab = [&](std::size_t n) { return Vec3{t.lab[n * 3], t.lab[n * 3 + 1], t.lab[n * 3 + 2]}; };
    const Vec3 pixel = lab(rendered[i]);  // 16-bit: the pixel is its node's colour to ~0.01
    const double d_best = t.axes.d0_nm[static_cast<std::size_t>(nodes[i])];
    double best_other = 1e9;
    for (std::size_t n = 0; n < t.axes.NodeCount(); ++n)
      if (t.valid[n] && std::abs(t.axes.d0_nm[n] - d_best) >= j["order_check"]["thickness_gap_nm"].get<double>())
        best_other = std::min(best_other, DeltaE2000(pixel, lab(n)));
    EXPECT_LE(best_other, 1.0 + 0.05) << i;
  }
  EXPECT_GT(n_flagged, 0u);
  EXPECT_EQ(j["order_check"]["ambiguous_pixels"].get<std::size_t>(), n_flagged);
  // On the fixture table (D 65–171 nm, about one period) auto leaves it off.
  const Scene s = Render(6, 4, NAN, NAN, 1.0, 23);
  WriteRgbPng(dir_ / "small.png", s.image);
  auto small = Base(dir_ / "small.png");
  small.insert(small.end(), {"--mode", "paper"});
  ASSERT_EQ(Run(small), 0) << err_.str();
  EXPECT_FALSE(Summary()["order_check"]["enabled"].get<bool>());
}

TEST_F(InvertCli, AllInvalidTableIsRefused) {
  // Every node darker than L* 99.9 is flagged dark: no valid node at all.
  std::ostringstream lo, le;
  ASSERT_EQ(RunLutgen({"lutgen", "table", "--out", dir_ / "dark.h5", "--d0", "110:120:5", "--theta=-2:2:1",
                       "--roughness", "0", "--min-lightness", "99.9", "--quiet"},
                      lo, le),
            0)
      << le.str();
  const Scene s = Render(6, 4, NAN, NAN, 1.0, 17);
  WriteRgbPng(dir_ / "img.png", s.image);
  auto args = Base(dir_ / "img.png");
  args[3] = dir_ / "dark.h5";
  ExpectFailsCleanly(args, "no valid");
  args.insert(args.end(), {"--mode", "free", "--gain", "1"});
  ExpectFailsCleanly(args, "no valid");
}

TEST_F(InvertCli, BadInputIsOneLineNonZeroAndNoResult) {
  const Scene s = Render(8, 6, NAN, NAN, 1.0, 11);
  WriteRgbPng(dir_ / "img.png", s.image);
  {
    std::ofstream(dir_ / "corrupt.png") << "not an image at all";
  }
  {
    // A one-channel (grey) 8-bit PNG, written with OpenCV directly.
    ImageRaster grey = MakeRaster(8, 6, 1, SampleType::kUint8);
    std::fill(grey.u8.begin(), grey.u8.end(), std::uint8_t{100});
    const std::vector<std::uint8_t> png = EncodePng(grey);
    std::ofstream(dir_ / "grey.png", std::ios::binary)
        .write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  }
  std::vector<float> h(4 * 4, 1.0f);
  WriteFloatTiff(dir_ / "small_h.tiff", 4, 4, h);
  const std::string img = dir_ / "img.png";
  auto with = [&](std::vector<std::string> extra, const std::string& image = "") {
    auto a = Base(image.empty() ? img : image);
    a.insert(a.end(), extra.begin(), extra.end());
    return a;
  };
  ExpectFailsCleanly(with({}, dir_ / "missing.png"), "missing.png");
  ExpectFailsCleanly(with({}, dir_ / "corrupt.png"), "corrupt.png");
  ExpectFailsCleanly(with({}, dir_ / "grey.png"), "grey");
  ExpectFailsCleanly(with({"--height", dir_ / "small_h.tiff"}), "--height");
  ExpectFailsCleanly(with({"--roi", "6,4,5,5"}), "--roi");
  ExpectFailsCleanly(with({"--roi", "0,0,0,3"}), "--roi");
  ExpectFailsCleanly(with({"--shadow-l", "99.9"}), "every pixel is masked");
  ExpectFailsCleanly(with({"--d0", "500"}), "--d0");
  ExpectFailsCleanly(with({"--roughness", "33"}), "--roughness");
  ExpectFailsCleanly(with({"--gain", "-1"}), "--gain");
  ExpectFailsCleanly(with({"--roi", "flat"}), "--roi flat");
  ExpectFailsCleanly(with({"--ambiguity-de", "-1"}), "--ambiguity-de");
  ExpectFailsCleanly(with({"--mode", "free", "--gain", "1", "--fit", "film-index"}), "--fit film-index");
  ExpectFailsCleanly(with({"--fit", "film-index", "--film-index-range", "1.1:0.9"}), "--film-index-range");
  ExpectFailsCleanly(with({"--fit", "film-index", "--film-index-range", "0.9"}), "--film-index-range");
  ExpectFailsCleanly(with({"--fit", "film-index", "--film-index-model", "void", "--film-index-range", "0:1"}),
                     "--film-index-range");
  ExpectFailsCleanly(with({"--mode", "grain"}), "--mode: grain mode needs a table made at facet length L = 0");
  ExpectFailsCleanly(with({"--mode", "grain", "--grain-tolerance", "-1"}), "--grain-tolerance");
  ExpectFailsCleanly(with({"--mode", "grain", "--grain-min-px", "0"}), "--grain-min-px");
  ExpectFailsCleanly(with({"--mode", "grain", "--grain-window", "nan"}), "--grain-window");
  ExpectFailsCleanly(with({"--ambiguity-theta", "nan"}), "--ambiguity-theta");
  ExpectFailsCleanly(with({"--ambiguity-candidates", "0"}), "--ambiguity-candidates");
  {
    auto a = Base(img);
    a[3] = dir_ / "img.png";  // the image given as the table
    ExpectFailsCleanly(a, "not a filmcolor table");
  }
  {
    auto a = Base(img);
    a[5] = dir_ / "no/such_folder";
    ExpectFailsCleanly(a, "the parent folder");
    a[5] = dir_ / "img.png";
    ExpectFailsCleanly(a, "is a file; expected a folder");
  }
}

// --max-memory bounds what each file read may hold: a table or image whose
// arrays need more is refused before anything is allocated, naming the file
// and the limit, for one image and for a batch; nothing is written.
TEST_F(InvertCli, MaxMemoryRefusesFilesThatClaimMoreThanTheLimit) {
  const Scene s = Render(8, 6, NAN, NAN, 1.0, 19);
  WriteRgbPng(dir_ / "img.png", s.image);
  auto args = Base(dir_ / "img.png");
  // The fixture table's arrays are far above 4 KiB; an 8 x 6 image is not.
  args.insert(args.end(), {"--max-memory", "0.000004"});
  ExpectFailsCleanly(args, "memory limit");
  auto batch = Base(dir_ / "img.png");
  batch.insert(batch.end(), {"--image", dir_ / "img.png", "--max-memory", "0.000004"});
  ExpectFailsCleanly(batch, "memory limit");
  auto bad = Base(dir_ / "img.png");
  bad.insert(bad.end(), {"--max-memory", "nan"});
  ExpectFailsCleanly(bad, "--max-memory");
  // The same run at the default limit succeeds.
  EXPECT_EQ(Run(Base(dir_ / "img.png")), 0) << err_.str();
}

// --out is one run's folder: created when missing (and removed again when
// the run fails), replaced as a whole only by a run that succeeded.
TEST_F(InvertCli, OutputFolderHoldsOneRunOrTheEarlierOneUntouched) {
  const Scene s = Render(16, 12, NAN, NAN, 1.0, 13);
  WriteRgbPng(dir_ / "img.png", s.image);
  const std::string out = dir_ / "run";
  auto args = Base(dir_ / "img.png");
  args[5] = out;
  args.insert(args.end(), {"--mode", "free", "--gain", "1", "--quicklooks", "all"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  ASSERT_TRUE(fs::exists(fs::path(out) / "theta_m.png"));
  const auto contents = [&] {
    std::map<std::string, std::string> files;
    for (const auto& e : fs::directory_iterator(out)) {
      if (e.is_directory()) {
        files[e.path().filename().string()] = "(folder)";
        continue;
      }
      std::ifstream f(e.path(), std::ios::binary);
      files[e.path().filename().string()] = std::string(std::istreambuf_iterator<char>(f), {});
    }
    return files;
  };
  // A run that fails while writing (result.h5 cannot be written: a folder
  // holds its name), after the quick-looks and summary.json were written:
  // nothing under a final name changes, no temporary stays.
  fs::remove(fs::path(out) / "result.h5");
  fs::create_directory(fs::path(out) / "result.h5");
  const auto before = contents();
  EXPECT_NE(Run(args), 0);
  EXPECT_NE(err_.str().find("result.h5: is an existing folder"), std::string::npos) << err_.str();
  EXPECT_EQ(contents(), before);
  fs::remove(fs::path(out) / "result.h5");
  auto failing = args;
  failing.insert(failing.end(), {"--truth", dir_ / "img.png"});
  // A run with fewer outputs replaces the set: the full-size maps of the earlier run go.
  args.back() = "basic";
  ASSERT_EQ(Run(args), 0) << err_.str();
  EXPECT_FALSE(fs::exists(fs::path(out) / "theta_m.png"));
  EXPECT_TRUE(fs::exists(fs::path(out) / "mask.png"));
  // A new folder whose run fails is not left behind.
  failing[5] = dir_ / "new_run";
  EXPECT_NE(Run(failing), 0);
  EXPECT_FALSE(fs::exists(dir_ / "new_run"));
}

std::string RootString(const std::string& file, const std::string& name) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t a = H5Aopen(f, name.c_str(), H5P_DEFAULT);
  const hid_t type = H5Aget_type(a);
  std::string value;
  if (H5Tis_variable_str(type) > 0) {
    char* text = nullptr;
    const hid_t memtype = H5Tcopy(H5T_C_S1);
    H5Tset_size(memtype, H5T_VARIABLE);
    H5Aread(a, memtype, &text);
    value = text ? text : "";
    H5free_memory(text);
    H5Tclose(memtype);
  } else {
    value.resize(H5Tget_size(type));
    H5Aread(a, type, value.data());
    value = value.c_str();
  }
  H5Tclose(type);
  H5Aclose(a);
  H5Fclose(f);
  return value;
}

TEST_F(InvertCli, EveryFileOfARunRecordsItsRunIdAndRunJsonListsThem) {
  const Scene s = Render(16, 12, NAN, NAN, 1.0, 13);
  WriteRgbPng(dir_ / "img.png", s.image);
  const std::string out = dir_ / "run";
  auto args = Base(dir_ / "img.png");
  args[5] = out;
  args.insert(args.end(), {"--mode", "free", "--gain", "1"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  std::ifstream sf(out + "/summary.json"), mf(out + "/run.json");
  const nlohmann::json summary = nlohmann::json::parse(sf), manifest = nlohmann::json::parse(mf);
  const std::string id = summary.at("run_id");
  EXPECT_EQ(RootString(out + "/result.h5", "run_id"), id);
  EXPECT_EQ(manifest.at("run_id"), id);
  EXPECT_EQ(manifest.at("format"), "filmcolor-run-manifest");
  // Every file of the folder but the manifest (and the input) is listed, with its size.
  std::set<std::string> listed, present;
  for (const auto& f : manifest.at("files")) {
    listed.insert(f.at("name").get<std::string>());
    EXPECT_EQ(f.at("bytes").get<std::uint64_t>(), fs::file_size(out + "/" + f.at("name").get<std::string>()));
  }
  for (const auto& e : fs::directory_iterator(out)) present.insert(e.path().filename().string());
  present.erase("run.json");
  EXPECT_EQ(listed, present);
  EXPECT_FALSE(fs::exists(out + "/run.lock"));  // released at the end
  // The profile's text once in result.h5: in camera_profile, not again in summary_json.
  const nlohmann::json stored = nlohmann::json::parse(RootString(out + "/result.h5", "summary_json"));
  EXPECT_FALSE(stored.at("camera_profile").contains("text")) << stored.at("camera_profile").dump();
  EXPECT_EQ(RootString(out + "/result.h5", "camera_profile"), summary.at("camera_profile").at("text"));
  EXPECT_EQ(stored.at("run_id"), id);
  // A second run has another id, and the folder is that run's throughout.
  ASSERT_EQ(Run(args), 0) << err_.str();
  std::ifstream sf2(out + "/summary.json");
  const std::string id2 = nlohmann::json::parse(sf2).at("run_id");
  EXPECT_NE(id2, id);
  EXPECT_EQ(RootString(out + "/result.h5", "run_id"), id2);
  EXPECT_EQ(RunFolderDisagreement(out, id2), "");
}

TEST_F(InvertCli, ASecondRunIntoAFolderALiveRunHoldsIsRefused) {
  const Scene s = Render(16, 12, NAN, NAN, 1.0, 13);
  WriteRgbPng(dir_ / "img.png", s.image);
  const std::string out = dir_ / "run";
  auto args = Base(dir_ / "img.png");
  args[5] = out;
  args.insert(args.end(), {"--mode", "free", "--gain", "1"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  const std::string before = filmcolor_test::FileBytes(out + "/result.h5");
  {
    const RunLock live(out, "--out", "the-other-run");  // as a run in another process would hold it
    EXPECT_EQ(Run(args), 1);
    EXPECT_NE(err_.str().find("a run is writing there"), std::string::npos) << err_.str();
    EXPECT_NE(err_.str().find("run id the-other-run"), std::string::npos) << err_.str();
  }
  EXPECT_EQ(filmcolor_test::FileBytes(out + "/result.h5"), before);
  // A batch into it likewise.
  const RunLock live(out, "--out", "the-other-run");
  args.insert(args.end(), {"--image", dir_ / "img.png"});
  EXPECT_EQ(Run(args), 1);
  EXPECT_NE(err_.str().find("a run is writing there"), std::string::npos) << err_.str();
}

TEST_F(InvertCli, NoFreeSpaceIsFoundBeforeTheFirstWriteAndLeavesTheFolderAsItWas) {
  const Scene s = Render(16, 12, NAN, NAN, 1.0, 13);
  WriteRgbPng(dir_ / "img.png", s.image);
  const std::string out = dir_ / "run";
  auto args = Base(dir_ / "img.png");
  args[5] = out;
  args.insert(args.end(), {"--mode", "free", "--gain", "1"});
  free_space_faults::SetAvailableBytes(4096);
  EXPECT_EQ(Run(args), 1);
  free_space_faults::SetAvailableBytes(std::nullopt);
  const std::string e = err_.str();
  EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  for (const std::string& needle : std::vector<std::string>{"--out", "'" + out + "'", "has 4096 bytes free", "needs about"})
    EXPECT_NE(e.find(needle), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(out));  // the folder it created goes again
}

// The same on a real file system too small for the outputs: a 64 KiB tmpfs
// (mounting needs root; elsewhere the test hook above is the check).
TEST_F(InvertCli, ASmallFileSystemIsRefusedByItsRealFreeSpace) {
  if (::geteuid() != 0) GTEST_SKIP() << "mounting a small tmpfs needs root; the free-space hook test covers the rule";
  const Scene s = Render(64, 64, NAN, NAN, 1.0, 13);
  WriteRgbPng(dir_ / "img.png", s.image);
  const std::string out = dir_ / "small";
  fs::create_directory(out);
  if (::mount("tmpfs", out.c_str(), "tmpfs", 0, "size=64k") != 0) GTEST_SKIP() << "cannot mount a tmpfs here";
  auto args = Base(dir_ / "img.png");
  args[5] = out;
  args.insert(args.end(), {"--mode", "free", "--gain", "1"});
  const int code = Run(args);
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(out)) left.push_back(e.path().filename().string());
  ::umount(out.c_str());
  EXPECT_EQ(code, 1);
  const std::string e = err_.str();
  EXPECT_NE(e.find("--out: the folder '" + out + "' has "), std::string::npos) << e;
  EXPECT_NE(e.find("bytes free, the output needs about"), std::string::npos) << e;
  EXPECT_TRUE(left.empty()) << left.size() << " files left, e.g. " << left.front();
}

TEST_F(InvertCli, AReadOnlyOutIsFoundBeforeTheComputation) {
  const Scene s = Render(16, 12, NAN, NAN, 1.0, 13);
  WriteRgbPng(dir_ / "img.png", s.image);
  const std::string out = dir_ / "ro";
  fs::create_directory(out);
  bool mounted = false;
  if (::geteuid() == 0) {
    mounted = ::mount("tmpfs", out.c_str(), "tmpfs", MS_RDONLY, "size=64k") == 0;
    if (!mounted) GTEST_SKIP() << "root without the right to mount a read-only tmpfs: no read-only folder here";
  } else {
    fs::permissions(out, fs::perms::owner_read | fs::perms::owner_exec);
  }
  auto args = Base(dir_ / "img.png");
  args[5] = out;
  args.pop_back();  // not --quiet: each stage prints a line as it ends
  args.insert(args.end(), {"--mode", "free", "--gain", "1"});
  const int code = Run(args);
  if (mounted) ::umount(out.c_str());
  fs::permissions(out, fs::perms::owner_all);
  EXPECT_EQ(code, 1);
  const std::string e = err_.str();
  EXPECT_NE(e.find("--out: the folder '" + out + "' is not writable"), std::string::npos) << e;
  EXPECT_EQ(e.find(" s\n"), std::string::npos) << "a stage ran before the refusal: " << e;
}

// --export tiff (invert/map_export.h): one TIFF per map of result.h5, read
// back with the project's decoder and libtiff and compared with result.h5.
class InvertExport : public InvertCli {
 protected:
  // The exported file names present in the output folder.
  std::vector<std::string> Tiffs(const std::string& folder) {
    std::vector<std::string> found;
    for (const auto& e : fs::directory_iterator(folder))
      if (e.path().extension() == ".tif" || e.path().string().find(".tif.tmp.") != std::string::npos)
        found.push_back(e.path().filename().string());
    std::sort(found.begin(), found.end());
    return found;
  }
  // The TIFF's description and its XResolution (pixels per cm; 0 = none) and ResolutionUnit.
  struct Tags {
    std::string description, software;
    float x_res = 0;
    std::uint16_t res_unit = 0;
  };
  Tags ReadTags(const std::string& path) {
    Tags t;
    TIFF* tif = TIFFOpen(path.c_str(), "r");
    EXPECT_NE(tif, nullptr) << path;
    if (!tif) return t;
    char* text = nullptr;
    if (TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &text) == 1) t.description = text;
    if (TIFFGetField(tif, TIFFTAG_SOFTWARE, &text) == 1) t.software = text;
    if (TIFFGetField(tif, TIFFTAG_XRESOLUTION, &t.x_res) != 1) t.x_res = 0;
    TIFFGetField(tif, TIFFTAG_RESOLUTIONUNIT, &t.res_unit);
    TIFFClose(tif);
    return t;
  }
  static bool Has(const std::string& text, const std::string& line) { return text.find(line) != std::string::npos; }
};

TEST_F(InvertExport, EveryMapOfResultH5IsATiffWithItsValuesAndThePixelSize) {
  const int w = 24, h = 16;
  const Scene s = Render(w, h, NAN, NAN, 1.0, 21);
  WriteRgbPng(dir_ / "img.png", s.image);
  std::vector<float> heights(static_cast<std::size_t>(w * h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) heights[static_cast<std::size_t>(y * w + x)] = 0.02f * static_cast<float>(x + y % 3);
  heights[5] = NAN;  // one pixel without a height: mask code 3, NaN in every float map
  WriteFloatTiff(dir_ / "h.tiff", w, h, heights);
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--mode", "free", "--gain", "1", "--height", dir_ / "h.tiff", "--pixel-size", "250",
                           "--ambiguity", "on", "--quicklooks", "none", "--export", "tiff"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  // A file for every image-shaped scalar map of result.h5 (node_index aside), and none for maps it does not hold.
  std::size_t exported = 0;
  for (const std::string& file : ExportFileNames()) {
    const std::string stem = file.substr(0, file.size() - 4);
    EXPECT_EQ(fs::exists(dir_ / file), HasDataset(stem)) << file;
    if (!fs::exists(dir_ / file)) continue;
    ++exported;
    const ImageRaster tiff = DecodeImageFile(dir_ / file);
    ASSERT_EQ(tiff.width, w) << file;
    ASSERT_EQ(tiff.height, h) << file;
    ASSERT_EQ(tiff.channels, 1) << file;
    if (stem == "mask" || stem == "order_ambiguous") {
      ASSERT_EQ(tiff.type, SampleType::kUint8) << file;
      EXPECT_EQ(tiff.u8, ReadMap<std::uint8_t>(stem, H5T_NATIVE_UINT8)) << file;
    } else {
      ASSERT_EQ(tiff.type, SampleType::kFloat32) << file;
      const auto ref = ReadMap<float>(stem, H5T_NATIVE_FLOAT);
      ASSERT_EQ(tiff.f32.size(), ref.size()) << file;
      EXPECT_EQ(std::memcmp(tiff.f32.data(), ref.data(), ref.size() * sizeof(float)), 0) << file << ": not bit-exact";
    }
    // Calibrated: 250 nm = 0.25 µm a pixel = 40 000 pixels per cm; ImageJ's unit and the quantity.
    const Tags t = ReadTags(dir_ / file);
    EXPECT_EQ(t.x_res, 40000.0f) << file;
    EXPECT_EQ(t.res_unit, RESUNIT_CENTIMETER) << file;
    EXPECT_EQ(t.description.rfind("ImageJ=", 0), 0u) << t.description;
    EXPECT_TRUE(Has(t.description, "\nunit=um\n")) << t.description;
    EXPECT_TRUE(Has(t.description, "\npixel_size_um=0.25\n")) << t.description;
    EXPECT_TRUE(Has(t.description, "\ndataset=" + stem + " of result.h5\n")) << t.description;
    EXPECT_TRUE(Has(t.description, "\nmode=free\n")) << t.description;
    EXPECT_EQ(t.software.rfind("filmcolor ", 0), 0u) << t.software;
  }
  EXPECT_GE(exported, 12u);  // θm, D, ΔE00, mask, D0, α, tilt, height and the four ambiguity maps
  for (const char* file : {"theta_m_deg.tif", "d0_nm.tif", "roughness.tif", "tilt_deg.tif", "height_nm.tif",
                           "ambiguity_gap_de00.tif", "alternative_theta_m_deg.tif"})
    EXPECT_TRUE(fs::exists(dir_ / file)) << file;
  EXPECT_EQ(ReadMap<std::uint8_t>("mask", H5T_NATIVE_UINT8)[5], kMaskNonFiniteHeight);
  EXPECT_TRUE(std::isnan(DecodeImageFile(dir_ / "thickness_nm.tif").f32[5]));
  EXPECT_TRUE(Has(ReadTags(dir_ / "thickness_nm.tif").description, "\nvunit=nm\n"));
  EXPECT_TRUE(Has(ReadTags(dir_ / "theta_m_deg.tif").description, "\nvunit=deg\n"));
  // The export is a write stage of its own, before summary.json.
  EXPECT_TRUE(Summary()["timings_s"].contains("write_export")) << Summary()["timings_s"].dump();
  EXPECT_GE(RootDouble("time_write_export_s"), 0.0);
}

TEST_F(InvertExport, WithoutPixelSizeTheTiffsAreUncalibratedAndPaperModeNotesItsGlobals) {
  const Scene s = Render(16, 12, 118, 30, 0.8, 23);
  WriteRgbPng(dir_ / "img.png", s.image);
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--d0", "118", "--roughness", "30", "--gain", "0.8", "--d0-method", "sweep",
                           "--export", "tiff"});
  ASSERT_EQ(Run(args), 0) << err_.str();
  EXPECT_EQ(Tiffs(dir_.str()), (std::vector<std::string>{"alternative_d0_nm.tif", "alternative_theta_m_deg.tif",
                                                          "alternative_thickness_nm.tif", "ambiguity_gap_de00.tif",
                                                          "delta_e00.tif", "mask.tif", "theta_m_deg.tif",
                                                          "thickness_nm.tif"}));
  const Tags t = ReadTags(dir_ / "thickness_nm.tif");
  EXPECT_EQ(t.x_res, 0.0f);  // no resolution tags: the default pitch is not a calibration
  EXPECT_FALSE(Has(t.description, "\nunit="));
  EXPECT_TRUE(Has(t.description, "\npixel_size=unknown (invert was not given --pixel-size)\n")) << t.description;
  // Paper mode's D0 and α are one value each: in every file's description, not maps.
  EXPECT_TRUE(Has(t.description, "\nmode=paper\n")) << t.description;
  EXPECT_TRUE(Has(t.description, "\nd0_nm=118\n")) << t.description;
  EXPECT_TRUE(Has(t.description, "\nroughness=30\n")) << t.description;
  const ImageRaster d = DecodeImageFile(dir_ / "thickness_nm.tif");
  EXPECT_EQ(std::memcmp(d.f32.data(), ReadMap<float>("thickness_nm", H5T_NATIVE_FLOAT).data(), d.f32.size() * 4), 0);
}

// The TIFFs are staged with the other outputs: a run that fails publishes
// none, an earlier run's stay untouched, and a run without --export removes them.
TEST_F(InvertExport, FailedRunPublishesNoTiffAndTheFolderHoldsOneRun) {
  const Scene s = Render(16, 12, NAN, NAN, 1.0, 29);
  WriteRgbPng(dir_ / "img.png", s.image);
  auto args = Base(dir_ / "img.png");
  args.insert(args.end(), {"--mode", "free", "--gain", "1", "--quicklooks", "none", "--export", "tiff"});
  // A run that fails at its last write (result.h5 cannot be written: a folder
  // holds its name), after the TIFFs were written: no TIFF, no temporary.
  const std::string fresh = dir_ / "fresh";
  fs::create_directories(fs::path(fresh) / "result.h5");
  args[5] = fresh;
  EXPECT_NE(Run(args), 0);
  EXPECT_NE(err_.str().find("result.h5: is an existing folder"), std::string::npos) << err_.str();
  EXPECT_TRUE(Tiffs(fresh).empty()) << Tiffs(fresh).size();
  EXPECT_EQ(std::distance(fs::directory_iterator(fresh), fs::directory_iterator()), 1);  // result.h5/ only
  // An earlier run's TIFFs survive a failing run byte for byte.
  const std::string out = dir_ / "run";
  args[5] = out;
  ASSERT_EQ(Run(args), 0) << err_.str();
  const std::vector<std::string> before = Tiffs(out);
  ASSERT_FALSE(before.empty());
  const auto bytes = [&](const std::string& file) {
    std::ifstream f(fs::path(out) / file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  const std::string theta_before = bytes("theta_m_deg.tif");
  fs::remove(fs::path(out) / "result.h5");
  fs::create_directory(fs::path(out) / "result.h5");
  EXPECT_NE(Run(args), 0);
  EXPECT_EQ(Tiffs(out), before);
  EXPECT_EQ(bytes("theta_m_deg.tif"), theta_before);
  fs::remove(fs::path(out) / "result.h5");
  // A run without --export replaces the set: the earlier TIFFs go.
  args.erase(args.end() - 2, args.end());
  ASSERT_EQ(Run(args), 0) << err_.str();
  EXPECT_TRUE(Tiffs(out).empty());
  std::ifstream summary(fs::path(out) / "summary.json");
  EXPECT_FALSE(nlohmann::json::parse(summary)["timings_s"].contains("write_export"));
}

TEST_F(InvertExport, UnknownFormatsAreRefusedInOneLine) {
  const Scene s = Render(8, 6, NAN, NAN, 1.0, 31);
  WriteRgbPng(dir_ / "img.png", s.image);
  for (const char* value : {"foo", "tiff,tiff", "tiff,", "none,tiff", "TIFF", ""}) {
    auto args = Base(dir_ / "img.png");
    args.insert(args.end(), {"--mode", "free", "--gain", "1", "--export", value});
    ExpectFailsCleanly(args, "--export");
    EXPECT_NE(err_.str().find("expected none or a comma-separated list of tiff"), std::string::npos) << err_.str();
    EXPECT_TRUE(Tiffs(dir_.str()).empty());
  }
  EXPECT_EQ(ParseExportFormats(" tiff "), std::vector<ExportFormat>{ExportFormat::kTiff});
  EXPECT_TRUE(ParseExportFormats("none").empty());
}

// An input among the files a run writes into --out is refused in one line,
// exit 1, before any work: the input keeps its bytes and no result appears.
class InvertPaths : public InvertCli {
 protected:
  void SetUp() override {
    image_ = dir_ / "mask.png";  // the name of a quick-look invert writes
    WriteRgbPng(image_, Render(8, 6, NAN, NAN, 1.0, 21).image);
    bytes_ = filmcolor_test::FileBytes(image_);
  }
  void ExpectRefused(const std::vector<std::string>& args, const std::string& needle) {
    EXPECT_EQ(Run(args), 1) << needle;
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
    EXPECT_NE(e.find(needle), std::string::npos) << "expected '" << needle << "' in: " << e;
    EXPECT_EQ(filmcolor_test::FileBytes(image_), bytes_);
    EXPECT_FALSE(fs::exists(dir_ / "result.h5"));
    EXPECT_FALSE(fs::exists(dir_ / "summary.json"));
  }
  std::string image_, bytes_;
};

TEST_F(InvertPaths, AnImageAmongTheOutputsIsRefused) {
  ExpectRefused(Base(image_), "invert: error: --out '" + (dir_ / "mask.png") + "' is the input --image '" + image_ + "'");
  // The same file through "..", and through a link to the output folder.
  fs::create_directories(dir_ / "sub");
  const std::string dotted = dir_ / "sub/../mask.png";
  ExpectRefused(Base(dotted), "is the input --image '" + dotted + "'");
  fs::create_directory_symlink(dir_.str(), dir_ / "alias");
  std::vector<std::string> args = Base(image_);
  args[5] = dir_ / "alias";  // --out
  ExpectRefused(args, "--out '" + (dir_ / "alias") + "/mask.png' is the input --image '" + image_ + "'");
}

TEST_F(InvertPaths, EveryOtherInputAmongTheOutputsIsRefused) {
  WriteRgbPng(dir_ / "img.png", Render(8, 6, NAN, NAN, 1.0, 22).image);
  for (const auto& [option, value, shown] :
       {std::tuple<std::string, std::string, std::string>{"--camera", image_, image_},
        {"--truth", image_, image_},
        {"--height", image_, image_},
        {"--height", dir_ / "result.h5:/height_nm", dir_ / "result.h5"}}) {
    std::vector<std::string> args = Base(dir_ / "img.png");
    args.insert(args.end(), {option, value});
    ExpectRefused(args, "is the input " + option + " '" + shown + "'");
  }
  std::vector<std::string> args = Base(dir_ / "img.png");
  args[3] = image_;  // --table
  ExpectRefused(args, "is the input --table '" + image_ + "'");
}

TEST_F(InvertPaths, BatchInputsAmongAnyFramesOutputsAreRefused) {
  WriteRgbPng(dir_ / "x.png", Render(8, 6, NAN, NAN, 1.0, 23).image);
  fs::create_directories(dir_ / "batch/x");
  const std::string earlier = dir_ / "batch/x/mask.png";  // frame x's quick-look, listed as a frame of its own
  fs::copy_file(image_, earlier);
  const std::string list = dir_ / "list.txt";
  std::ofstream(list) << dir_ / "x.png" << "\n" << earlier << "\n";
  const std::vector<std::string> batch = {"--images", list, "--table", FILMCOLOR_FIXTURE_TABLE,
                                          "--out", dir_ / "batch", "--quiet"};
  ExpectRefused(batch, "--out '" + earlier + "' is the input --images line 2 '" + earlier + "'");
  EXPECT_EQ(filmcolor_test::FileBytes(earlier), bytes_);
  EXPECT_FALSE(fs::exists(dir_ / "batch/batch_summary.json"));
  // The list itself where the batch summary goes.
  const std::string summary_list = dir_ / "batch/batch_summary.csv";
  std::ofstream(summary_list) << dir_ / "x.png" << "\n";
  std::vector<std::string> args = batch;
  args[1] = summary_list;
  ExpectRefused(args, "--out '" + summary_list + "' is the input --images '" + summary_list + "'");
}

// Every exit code of the table in docs/file-formats.md ("Exit codes").
TEST_F(InvertCli, ExitCodesFollowTheDocumentedTable) {
  EXPECT_EQ(Run({"--help"}), 0);
  EXPECT_NE(out_.str().find("Exit code 4 when some frames failed"), std::string::npos);
  EXPECT_EQ(out_.str().find("Exit code 3 when"), std::string::npos);
  EXPECT_NE(out_.str().find("4 some frames of a batch failed"), std::string::npos);
  EXPECT_EQ(Run({"--version"}), 0);
  WriteRgbPng(dir_ / "img.png", Render(8, 6, NAN, NAN, 1.0, 24).image);
  EXPECT_EQ(Run(Base(dir_ / "img.png")), 0) << err_.str();
  // Bad input, the parser's refusals among it (which exited 2).
  std::vector<std::string> unknown = Base(dir_ / "img.png"), range = unknown, missing = {"--image", dir_ / "img.png"};
  unknown.push_back("--bogus");
  range.insert(range.end(), {"--knn", "0"});
  for (const auto& args : {unknown, range, missing, Base(dir_ / "missing.png")}) {
    EXPECT_EQ(Run(args), 1) << args.back();
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  }
  // A batch with a failed frame.
  std::ofstream(dir_ / "corrupt.png") << "not an image";
  std::vector<std::string> batch = {"--image", dir_ / "img.png", "--image", dir_ / "corrupt.png", "--table",
                                    FILMCOLOR_FIXTURE_TABLE, "--out", dir_ / "batch", "--quiet"};
  EXPECT_EQ(Run(batch), 4) << err_.str();
  // An internal error: anything that is no bad input (here stdout failing).
  filmcolor_test::FailingOutput failing;
  std::vector<std::string> args = Base(dir_ / "img.png");
  args.insert(args.begin(), "invert");
  err_.str("");
  EXPECT_EQ(RunInvert(args, failing, err_), 3);
  EXPECT_NE(err_.str().find("invert: internal error: "), std::string::npos) << err_.str();
}

}  // namespace
}  // namespace filmcolor
