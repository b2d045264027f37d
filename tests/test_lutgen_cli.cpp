// `lutgen` run in-process with temporary files (CLI11's TApp style): the
// option names other tools rely on, the file it writes, and bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "lutgen/scene_io.h"
#include "common/core/free_space.h"
#include "common/io/run_manifest.h"
#include "common/io/table_io.h"
#include "lutgen/lutgen_app.h"
#include "tests/cli_test_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

class LutgenCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("fc_lutgen_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  int Run(std::vector<std::string> args) {
    args.insert(args.begin(), "lutgen");
    out_.str("");
    err_.str("");
    return RunLutgen(args, out_, err_);
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  // Files in the folder (an error must leave none behind).
  std::size_t FileCount() const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()));
  }

  fs::path dir_;
  std::ostringstream out_, err_;
};

TEST_F(LutgenCli, WritesTheTableWithTheRequestedAxes) {
  const std::string out = Path("t.h5");
  ASSERT_EQ(Run({"table", "--out", out, "--d0", "110:130:5", "--theta", "-10:10:1", "--roughness", "0,10,30",
                 "--quiet", "--step-check-pairs", "8"}),
            0)
      << err_.str();
  const Table t = ReadTableHdf5(out);
  EXPECT_EQ(t.axes.nD0(), 5u);
  EXPECT_EQ(t.axes.nTheta(), 21u);
  EXPECT_DOUBLE_EQ(t.axes.theta_m_deg.front(), -10.0);
  ASSERT_EQ(t.axes.nAlpha(), 3u);
  EXPECT_DOUBLE_EQ(t.axes.roughness[2], 30.0);
  EXPECT_DOUBLE_EQ(t.facet_length_nm, 200.0);
  EXPECT_EQ(t.text_attrs.at("film"), "builtin:TiO2-Bodurov2016");
  EXPECT_EQ(t.text_attrs.at("substrate"), "builtin:Ti-Rakic1998-LD");
  EXPECT_NE(t.text_attrs.at("command_line").find("--theta=-10:10:1"), std::string::npos);
  EXPECT_NE(t.text_attrs.at("config").find("d0"), std::string::npos);
  EXPECT_LT(t.number_attrs.at("step_check_max_delta_e00"), 0.1);
  EXPECT_NE(out_.str().find("spectra_per_s:"), std::string::npos);
  EXPECT_EQ(FileCount(), 1u);
  // The run that wrote it: a run id of its own (a second run, another id).
  const std::string id = t.text_attrs.at("run_id");
  EXPECT_EQ(id.size(), 17u + 32u) << id;
  EXPECT_EQ(id[16], '-') << id;
  ASSERT_EQ(Run({"table", "--out", Path("t2.h5"), "--d0", "110:130:5", "--theta", "-10:10:1", "--roughness", "0",
                 "--quiet", "--step-check-pairs", "8"}),
            0)
      << err_.str();
  EXPECT_NE(ReadTableHdf5(Path("t2.h5")).text_attrs.at("run_id"), id);
}

TEST_F(LutgenCli, ATableTheDiskCannotHoldIsRefusedBeforeTheTabulation) {
  const std::string out = Path("t.h5");
  // 5 x 21 x 3 nodes of Lab and XYZ (float32) and a validity byte: 315 x 25 bytes uncompressed.
  free_space_faults::SetAvailableBytes(1000);
  const int code = Run({"table", "--out", out, "--d0", "110:130:5", "--theta", "-10:10:1", "--roughness", "0,10,30",
                        "--step-check-pairs", "0"});
  free_space_faults::SetAvailableBytes(std::nullopt);
  EXPECT_EQ(code, 1);
  const std::string e = err_.str();
  for (const std::string& needle : std::vector<std::string>{"--out " + out, "'" + dir_.string() + "' has 1000 bytes free",
                                                             "needs about"})
    EXPECT_NE(e.find(needle), std::string::npos) << e;
  EXPECT_EQ(out_.str().find("generate_s"), std::string::npos) << out_.str();  // no tabulation was reported
  EXPECT_EQ(FileCount(), 0u);
}

TEST_F(LutgenCli, NegativeRangesInBothSpellings) {
  ASSERT_EQ(Run({"table", "--out", Path("a.h5"), "--d0", "118", "--theta=-12:12:0.5", "--roughness", "30",
                 "--quiet"}),
            0)
      << err_.str();
  ASSERT_EQ(Run({"table", "--out", Path("b.h5"), "--d0", "118", "--theta", "-12:12:0.5", "--roughness", "30",
                 "--quiet"}),
            0)
      << err_.str();
  const Table a = ReadTableHdf5(Path("a.h5")), b = ReadTableHdf5(Path("b.h5"));
  EXPECT_EQ(a.axes.theta_m_deg, b.axes.theta_m_deg);
  EXPECT_EQ(a.axes.nTheta(), 49u);
  EXPECT_EQ(a.lab, b.lab);
}

TEST_F(LutgenCli, VoltageCentresTheD0Axis) {
  ASSERT_EQ(Run({"table", "--out", Path("v.h5"), "--voltage", "82.5", "--nm-per-volt", "1.4303", "--d0-span", "10",
                 "--d0-step", "1", "--theta", "0", "--roughness", "0", "--quiet"}),
            0)
      << err_.str();
  const Table t = ReadTableHdf5(Path("v.h5"));
  ASSERT_EQ(t.axes.nD0(), 11u);
  // 82.5 V × 1.4303 nm/V = 117.99975 nm, snapped to the 1 nm step → 118.
  EXPECT_DOUBLE_EQ(t.axes.d0_nm[5], 118.0);
  EXPECT_NEAR(t.number_attrs.at("d0_centre_nm"), 82.5 * 1.4303, 1e-9);
  EXPECT_DOUBLE_EQ(t.number_attrs.at("voltage_V"), 82.5);
}

TEST_F(LutgenCli, DefaultThetaAxisStopsAtTheEscapeCutoff) {
  ASSERT_EQ(Run({"table", "--out", Path("c.h5"), "--d0", "118", "--roughness", "0", "--quiet"}), 0) << err_.str();
  const Table t = ReadTableHdf5(Path("c.h5"));
  EXPECT_LE(t.axes.theta_m_deg.back(), t.cutoff_deg);
  EXPECT_GT(t.axes.theta_m_deg.back(), t.cutoff_deg - 0.1);
  EXPECT_DOUBLE_EQ(t.axes.theta_m_deg.front(), -t.axes.theta_m_deg.back());
}

TEST_F(LutgenCli, ConfigRecipeIsReadAndRecorded) {
  {
    std::ofstream cfg(Path("recipe.toml"));
    cfg << "[table]\nd0 = \"115:121:1\"\ntheta = \"-5:5:1\"\nroughness = \"30\"\nfacet-length = 150\n";
  }
  ASSERT_EQ(Run({"table", "--config", Path("recipe.toml"), "--out", Path("r.h5"), "--quiet"}), 0) << err_.str();
  const Table t = ReadTableHdf5(Path("r.h5"));
  EXPECT_EQ(t.axes.nD0(), 7u);
  EXPECT_DOUBLE_EQ(t.facet_length_nm, 150.0);
  EXPECT_NE(t.text_attrs.at("config").find("150"), std::string::npos);
}

TEST_F(LutgenCli, ARecipeOrACieFileThatIsADeviceIsRefusedNotReadWithoutEnd) {
  // CLI11 reads a --config file itself, without a limit, and the CIE reader
  // read line by line: /dev/zero as either was read into memory without end.
  for (const std::string& config : {std::string("--config=/dev/zero"), std::string("--config")}) {
    std::vector<std::string> args = {"table", "--out", Path("t.h5"), "--quiet"};
    args.push_back(config);
    if (config == "--config") args.push_back("/dev/zero");
    EXPECT_EQ(Run(args), 1);
    EXPECT_NE(err_.str().find("--config: '/dev/zero' is not a regular file"), std::string::npos) << err_.str();
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  }
  {
    std::ofstream big(Path("big.toml"));
    big << "[table]\n# " << std::string(std::size_t{1} << 20, 'x') << "\n";
  }
  EXPECT_EQ(Run({"table", "--out", Path("t.h5"), "--quiet", "--config", Path("big.toml")}), 1);
  EXPECT_NE(err_.str().find("expected a TOML recipe of at most 1048576 bytes"), std::string::npos) << err_.str();
  // A CIE folder whose colour-matching functions are a device.
  fs::create_directories(dir_ / "cie" / "cmf");
  fs::create_symlink("/dev/zero", dir_ / "cie" / "cmf" / "CIE1931-2deg-XYZ.cmf");
  EXPECT_EQ(Run({"table", "--out", Path("t.h5"), "--quiet", "--colord-dir", Path("cie"), "--d0", "118", "--theta",
                 "0", "--roughness", "30"}),
            1);
  EXPECT_NE(err_.str().find("the size limit of a CIE data file"), std::string::npos) << err_.str();
  EXPECT_FALSE(fs::exists(Path("t.h5")));
}

TEST_F(LutgenCli, MistypedRecipesAreRefusedNotDefaulted) {
  for (const auto& [text, key] : {std::pair<std::string, std::string>{"[table]\nd0s = \"110:120:1\"\n", "table.d0s"},
                                  {"[tabel]\nd0 = \"110:120:1\"\n", "tabel"},
                                  {"d0 = \"110:120:1\"\n", "d0"}}) {
    const std::string recipe = Path("r.toml");
    std::ofstream(recipe) << text;
    EXPECT_EQ(Run({"table", "--config", recipe, "--out", Path("t.h5"), "--quiet"}), 1) << text;
    EXPECT_NE(err_.str().find("--config: unknown key or section '" + key), std::string::npos) << err_.str();
    EXPECT_FALSE(std::filesystem::exists(Path("t.h5")));
  }
}

TEST_F(LutgenCli, StrictFailsOnThickFilmsAtCoarseSteps) {
  const std::vector<std::string> thick = {"table", "--out", Path("thick.h5"), "--d0", "2900:3000:50", "--theta",
                                          "0:5:5", "--roughness", "0", "--quiet"};
  ASSERT_EQ(Run(thick), 0) << err_.str();  // warns
  EXPECT_NE(err_.str().find("too coarse"), std::string::npos) << err_.str();
  fs::remove(Path("thick.h5"));
  auto strict = thick;
  strict.push_back("--strict");
  EXPECT_EQ(Run(strict), 1);
  EXPECT_NE(err_.str().find("--strict"), std::string::npos) << err_.str();
  EXPECT_EQ(FileCount(), 0u);
  // At 0.5 nm the same films pass.
  auto fine = strict;
  fine.push_back("--wavelengths");
  fine.push_back("380:780:0.5");
  EXPECT_EQ(Run(fine), 0) << err_.str();
}

TEST_F(LutgenCli, BadInputIsOneLineNonZeroAndWritesNothing) {
  const std::string out = Path("bad.h5");
  const std::vector<std::vector<std::string>> cases = {
      {"--d0", "140:100:1"},                         // reversed range
      {"--d0", "100:140:0"},                         // zero step
      {"--theta", "5:-5:1"},                         // reversed, negative
      {"--roughness", "-1:5:1"},                     // negative α
      {"--film", "unobtainium"},                     // unknown material
      {"--substrate", Path("missing.yml")},          // missing file
      {"--wavelengths", "380:780:7"},                // end not on grid
      {"--d0", "100:140:0.001", "--theta", "-12:12:0.001", "--roughness", "0:100:0.1"},  // too large
      {"--voltage", "80"},                           // incomplete voltage spec
      {"--d0", "118", "--voltage", "80", "--nm-per-volt", "1.4", "--d0-span", "10", "--d0-step", "1"},
      {"--film-index-scale", "0"},
      {"--film-void-fraction", "1"},
      {"--film-void-fraction", "-0.1"},
      {"--threads", "-2"},
      {"--ambient-index", "1e308"},                  // no node could ever be valid
      {"--min-lightness", "nan"},
      {"--max-memory", "nan"},
      {"--step-check-pairs", "-1"},                  // would wrap to 2^64 - 1
      {"--chart-roughness", "nan", "--chart", Path("c.png")},
  };
  for (const auto& extra : cases) {
    std::vector<std::string> args = {"table", "--out", out, "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    EXPECT_EQ(Run(args), 1) << extra[0];
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
    EXPECT_EQ(FileCount(), 0u) << extra[0];
  }
  // Far more threads than cores: clamped with a note, not a crash.
  ASSERT_EQ(Run({"table", "--out", out, "--quiet", "--d0", "118", "--theta", "0", "--roughness", "0", "--threads",
                 "100000"}),
            0)
      << err_.str();
  EXPECT_NE(err_.str().find("--threads 100000 is more than 4 per core; using"), std::string::npos) << err_.str();
  std::filesystem::remove(out);
  EXPECT_EQ(Run({"table", "--out", Path("no/such/folder/t.h5"), "--d0", "118"}), 1);
  EXPECT_NE(err_.str().find("does not exist"), std::string::npos) << err_.str();
}

TEST_F(LutgenCli, MalformedMaterialFilesAreRefused) {
  {
    std::ofstream(Path("bad.csv")) << "wavelength_nm,n,k\n380,2.5,0\n400,nan,0\n";
    std::ofstream(Path("bad.yml")) << "DATA: [ {type: tabulated nk, data: \"0.4 2.5\"} ]\n";
  }
  EXPECT_EQ(Run({"table", "--out", Path("x.h5"), "--film", Path("bad.csv"), "--d0", "118", "--quiet"}), 1);
  EXPECT_NE(err_.str().find("bad.csv"), std::string::npos) << err_.str();
  EXPECT_EQ(Run({"table", "--out", Path("x.h5"), "--film", Path("bad.yml"), "--d0", "118", "--quiet"}), 1);
  EXPECT_NE(err_.str().find("bad.yml"), std::string::npos) << err_.str();
  EXPECT_FALSE(fs::exists(Path("x.h5")));
}

TEST_F(LutgenCli, ChartsAreWritten) {
  ASSERT_EQ(Run({"table", "--out", Path("t.h5"), "--d0", "100:140:2", "--theta", "-10:10:0.5", "--roughness",
                 "0,30", "--quiet", "--chart", Path("t.png")}),
            0)
      << err_.str();
  EXPECT_GT(fs::file_size(Path("t.png")), 1000u);
  ASSERT_EQ(Run({"chart", "--table", Path("t.h5"), "--out", Path("c.png"), "--roughness", "30"}), 0) << err_.str();
  EXPECT_GT(fs::file_size(Path("c.png")), 1000u);
  ASSERT_EQ(Run({"chart", "--principle", "--out", Path("p.png"), "--thickness", "0:300:10", "--angle", "0:60:5"}),
            0)
      << err_.str();
  EXPECT_GT(fs::file_size(Path("p.png")), 1000u);
  EXPECT_NE(Run({"chart", "--out", Path("q.png")}), 0);  // neither a table nor --principle
}

TEST_F(LutgenCli, SceneWithUniformTiltsRunsAndWritesItsFiles) {
  ASSERT_EQ(Run({"scene", "--out", dir_.string(), "--width", "48", "--height", "32", "--tilt-distribution", "uniform",
                 "--tilt-uniform-max", "4", "--quiet"}),
            0)
      << err_.str();
  EXPECT_EQ(FileCount(), 4u);  // the three files and run.json
  const SceneFilePaths files = SceneFiles(dir_.string());
  for (const std::string& f : {files.image, files.height, files.truth}) EXPECT_GT(fs::file_size(f), 0u) << f;
  EXPECT_EQ(RunFolderDisagreement(dir_.string()), "");
  const SceneTruth t = ReadSceneTruthHdf5(files.truth);
  EXPECT_EQ(t.text_attrs.at("tilt_distribution"), "uniform");
  EXPECT_EQ(t.number_attrs.at("tilt_uniform_max_deg"), 4.0);
  ASSERT_FALSE(t.grain_theta_m_deg.empty());
  for (float v : t.grain_theta_m_deg) EXPECT_LE(std::abs(v), 4.0f + 1e-5f);
  EXPECT_NE(t.text_attrs.at("command_line").find("--tilt-distribution uniform"), std::string::npos)
      << t.text_attrs.at("command_line");
  EXPECT_NE(out_.str().find("tilt_distribution: uniform (half-width 4 deg)"), std::string::npos) << out_.str();
  // The option is listed in the help, and an unknown distribution names it.
  EXPECT_EQ(Run({"scene", "--help"}), 0);
  EXPECT_NE(out_.str().find("--tilt-positive-fraction"), std::string::npos);
  EXPECT_NE(Run({"scene", "--out", dir_.string(), "--tilt-distribution", "gauss", "--quiet"}), 0);
  EXPECT_NE(err_.str().find("--tilt-distribution"), std::string::npos) << err_.str();
}

TEST_F(LutgenCli, HelpAndUnknownOptions) {
  EXPECT_EQ(Run({"table", "--help"}), 0);
  EXPECT_NE(out_.str().find("--nm-per-volt"), std::string::npos);
  EXPECT_NE(Run({"table", "--out", Path("x.h5"), "--bogus"}), 0);
  EXPECT_NE(Run({}), 0);
}

// The real program on a disk that fills up (a file size limit, its signal
// ignored, as a full disk fails writes): one line, exit status 1, no file
// left, and no crash when the HDF5 library shuts down at exit.
TEST_F(LutgenCli, TableOnAFullDiskFailsWithOneLineAndExitsCleanly) {
  const std::string out = Path("t.h5"), err = Path("stderr.txt");
  const std::string command = "trap '' XFSZ; ulimit -f 60; exec '" + std::string(FILMCOLOR_LUTGEN_PROGRAM) +
                              "' table --out '" + out +
                              "' --d0 110:126:1 --theta=-10.5:10.5:0.5 --roughness 10:50:10 --quiet 2>'" + err + "'";
  const int status = std::system(("bash -c \"" + command + "\"").c_str());
  ASSERT_TRUE(WIFEXITED(status)) << "killed by a signal; status " << status;
  EXPECT_EQ(WEXITSTATUS(status), 1);
  std::ifstream in(err);
  const std::string message((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(std::count(message.begin(), message.end(), '\n'), 1) << message;
  EXPECT_NE(message.find(out), std::string::npos) << message;
  EXPECT_NE(message.find("File too large"), std::string::npos) << message;
  EXPECT_EQ(message.find("infinite loop"), std::string::npos) << message;
  EXPECT_EQ(FileCount(), 1u) << "only the captured stderr: no table, no temporary file";
}

// One line on stderr holding every needle; nothing on stdout.
void ExpectOneLine(const std::string& err, const std::vector<std::string>& needles) {
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  for (const std::string& needle : needles) EXPECT_NE(err.find(needle), std::string::npos) << needle << " in: " << err;
}

TEST_F(LutgenCli, TableAndItsChartOnOnePathAreRefusedBeforeAnyWork) {
  fs::create_directories(dir_ / "sub");
  fs::create_directory_symlink(dir_, dir_ / "alias");
  const std::string table = Path("t.h5");
  // The same name, the same name through "..", and through a folder's link.
  for (const std::string& chart : {table, Path("sub/../t.h5"), Path("alias/t.h5")}) {
    EXPECT_EQ(Run({"table", "--out", table, "--chart", chart, "--d0", "118", "--theta", "0", "--roughness", "0",
                   "--quiet"}),
              1)
        << chart;
    ExpectOneLine(err_.str(), {"lutgen: error: --chart '" + chart + "' and --out '" + table + "' are the same file"});
    EXPECT_FALSE(fs::exists(table)) << chart;
    EXPECT_TRUE(out_.str().empty()) << out_.str();
  }
}

TEST_F(LutgenCli, AnOutputThatIsAnInputIsRefusedAndTheInputKept) {
  const std::string recipe = Path("recipe.toml");
  std::ofstream(recipe) << "[table]\nd0 = \"118\"\ntheta = \"0\"\nroughness = \"0\"\n";
  const std::string recipe_bytes = filmcolor_test::FileBytes(recipe);
  EXPECT_EQ(Run({"table", "--config", recipe, "--out", recipe, "--quiet"}), 1);
  ExpectOneLine(err_.str(), {"--out '" + recipe + "' is the input --config '" + recipe + "'"});
  EXPECT_EQ(filmcolor_test::FileBytes(recipe), recipe_bytes);

  // A scene whose camera profile is (through a link) the image the scene writes.
  fs::create_directories(dir_ / "scene");
  const std::string image = Path("scene/image.png");
  std::ofstream(image) << "an earlier scene's image";
  fs::create_symlink(image, dir_ / "camera.json");
  EXPECT_EQ(Run({"scene", "--out", Path("scene"), "--camera", Path("camera.json"), "--width", "8", "--height", "8",
                 "--quiet"}),
            1);
  ExpectOneLine(err_.str(), {"--out '" + image + "' is the input --camera '" + Path("camera.json") + "'"});
  EXPECT_EQ(filmcolor_test::FileBytes(image), "an earlier scene's image");
  EXPECT_FALSE(fs::exists(Path("scene/truth.h5")));
  // --chart writes other files: its chart.json may not be the camera either.
  EXPECT_EQ(Run({"scene", "--chart", "--out", Path("scene"), "--camera", Path("scene/sub/../chart.json"), "--quiet"}),
            1);
  ExpectOneLine(err_.str(), {"--out '" + Path("scene/chart.json") + "' is the input --camera '" +
                                 Path("scene/sub/../chart.json") + "'"});
}

TEST_F(LutgenCli, ARunIntoAFolderRemovesTheTemporariesOfAKilledRunOnly) {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ::waitpid(child, nullptr, 0);  // its process id now belongs to no process
  const std::string dead = Path("t.h5.tmp." + std::to_string(child) + ".0");
  const std::string live = Path("t.h5.tmp." + std::to_string(::getpid()) + ".9");
  std::ofstream(dead) << "half a table";
  std::ofstream(live) << "another run's table";
  ASSERT_EQ(Run({"table", "--out", Path("t.h5"), "--d0", "118", "--theta", "0", "--roughness", "0", "--quiet",
                 "--step-check-pairs", "0"}),
            0)
      << err_.str();
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(live));
  EXPECT_TRUE(fs::exists(Path("t.h5")));
}

// Every exit code of the table in docs/file-formats.md ("Exit codes").
TEST_F(LutgenCli, ExitCodesFollowTheDocumentedTable) {
  EXPECT_EQ(Run({"--help"}), 0);
  EXPECT_NE(out_.str().find("Exit codes: 0 done, 1 bad input"), std::string::npos) << out_.str();
  EXPECT_EQ(Run({"--version"}), 0);
  EXPECT_EQ(Run({"table", "--help"}), 0);
  const std::vector<std::string> chart = {"chart", "--principle", "--out", Path("p.png"), "--thickness", "0:20:10",
                                          "--angle", "0:20:10"};
  EXPECT_EQ(Run(chart), 0) << err_.str();
  // Bad input, the parser's refusals among it (CLI11's own codes were 105, 106, 109).
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{}, {"table"}, {"paint"}, {"table", "--out", Path("t.h5"), "--bogus"},
        {"table", "--out", Path("t.h5"), "--min-lightness", "200"}, {"scene", "--out", Path("s"), "--chart-patch", "2"},
        {"table", "--out", Path("t.h5"), "--d0", "140:100:1"}}) {
    EXPECT_EQ(Run(bad), 1) << (bad.empty() ? "no subcommand" : bad.back());
    const std::string e = err_.str();
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  }
  // An internal error: anything that is no bad input (here stdout failing).
  filmcolor_test::FailingOutput failing;
  std::vector<std::string> args = chart;
  args.insert(args.begin(), "lutgen");
  err_.str("");
  EXPECT_EQ(RunLutgen(args, failing, err_), 3);
  EXPECT_EQ(err_.str().rfind("lutgen: internal error: ", 0), 0u) << err_.str();
}

}  // namespace
}  // namespace filmcolor
