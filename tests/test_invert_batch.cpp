// `invert --images` (invert/batch.h), in-process: a batch gives each frame
// exactly the single run's answer, a broken frame is reported and does not
// stop the others, --shared-globals fits one set of globals over every frame,
// the list's errors name the line; and the pieces: the loaded table against
// the file reader, the folder names.
//
// Checked against: single runs of the same frames (the batch's answers must
// be the same bits), the scenes' true globals (the joint-fit tolerances of
// tests/test_validation.cpp JointFitMatrix), hand-written lists.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "common/core/run_lock.h"
#include "common/core/errors.h"
#include "common/io/cie_files.h"
#include "common/io/image_io.h"
#include "common/io/table_io.h"
#include "common/optics/facet_model.h"
#include "common/table/table_generator.h"
#include "invert/batch.h"
#include "invert/batch_io.h"
#include "invert/invert_app.h"
#include "invert/invert_files.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "tests/invert_test_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;
using filmcolor_test::TempDir;

// The joint fit's tolerances on a scene's true globals
// (tests/test_validation.cpp JointFitMatrix::Check).
constexpr double kD0TolNm = 0.5;
constexpr double kGainRelTol = 0.01;
double RoughnessTol(double alpha) { return std::max(0.1 * alpha, 2.0); }

constexpr double kTrueD0 = 118, kTrueAlpha = 30, kTrueGain = 0.8;

// A 64 x 64 V-groove scene of the true globals (lutgen scene's defaults
// otherwise), `seed` drawing its surface: frames of one sample.
void WriteScene(const std::string& dir, std::uint64_t seed, int side = 64, double d0_nm = kTrueD0) {
  fs::create_directories(dir);
  static const CieData cie = LoadCieData();
  const FacetFilmModel model(DefaultFacetModelConfig(), cie);
  SceneOptions so;
  so.width = so.height = side;
  so.d0_nm = d0_nm;
  so.roughness = kTrueAlpha;
  so.gain = kTrueGain;
  so.seed = seed;
  WriteSceneFiles(RenderScene(model, so), so, SceneProvenance{}, dir);
}

template <typename T>
std::vector<T> ReadDataset(const std::string& file, const std::string& name, hid_t type) {
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  EXPECT_GE(f, 0) << file;
  const hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  EXPECT_GE(d, 0) << file << " " << name;
  const hid_t s = H5Dget_space(d);
  std::vector<T> v(static_cast<std::size_t>(H5Sget_simple_extent_npoints(s)));
  H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
  return v;
}

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream f(path);
  EXPECT_TRUE(f.good()) << path;
  return nlohmann::json::parse(f);
}

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(f, line);) lines.push_back(line);
  return lines;
}

// Bitwise equality of two float maps (NaN equal to NaN), with the first
// difference in the message.
::testing::AssertionResult SameBits(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size())
    return ::testing::AssertionFailure() << "sizes " << a.size() << " vs " << b.size();
  for (std::size_t i = 0; i < a.size(); ++i) {
    const bool same = (std::isnan(a[i]) && std::isnan(b[i])) || a[i] == b[i];
    if (!same) return ::testing::AssertionFailure() << "pixel " << i << ": " << a[i] << " vs " << b[i];
  }
  return ::testing::AssertionSuccess();
}

class InvertBatch : public ::testing::Test {
 protected:
  // Three frames of one sample, each image.png + height.tiff in its own
  // folder (so that every stem is "image"), rendered once for the suite.
  // And a table finer than the fixture: D0 108..128 nm at 0.5, θm ±10.5° at
  // 0.1°, α 20..40 at 2 (tests/test_validation.cpp's base table).
  static void SetUpTestSuite() {
    scenes_ = fs::temp_directory_path() / ("fc_batch_scenes_" + std::to_string(::getpid()));
    fs::remove_all(scenes_);
    for (int k = 0; k < 3; ++k) WriteScene((scenes_ / ("s" + std::to_string(k))).string(), 21 + k);
    const auto range = [](double a, double b, double step) {
      std::vector<double> v;
      for (int i = 0; a + step * i <= b + 1e-9; ++i) v.push_back(std::round((a + step * i) * 1e9) / 1e9);
      return v;
    };
    TableSpec spec;
    spec.axes.d0_nm = range(108, 128, 0.5);
    spec.axes.theta_m_deg = range(-10.5, 10.5, 0.1);
    spec.axes.roughness = range(20, 40, 2);
    static const CieData cie = LoadCieData();
    WriteTableHdf5(GenerateTable(FacetFilmModel(DefaultFacetModelConfig(), cie), spec), FineTable());
  }
  static std::string FineTable() { return (scenes_ / "fine.h5").string(); }
  static void TearDownTestSuite() { fs::remove_all(scenes_); }
  static std::string Scene(int k, const char* file) {
    return (scenes_ / ("s" + std::to_string(k)) / file).string();
  }

  int Run(std::vector<std::string> args) {
    args.insert(args.begin(), "invert");
    out_.str("");
    err_.str("");
    return RunInvert(args, out_, err_);
  }
  std::vector<std::string> Base(const std::string& out, const std::string& table = FILMCOLOR_FIXTURE_TABLE) {
    return {"--table", table, "--out", out, "--quiet"};
  }
  // A list file in the test's folder holding `lines`.
  std::string List(const std::vector<std::string>& lines, const std::string& name = "list.txt") {
    const std::string path = dir_ / name;
    std::ofstream f(path);
    for (const std::string& l : lines) f << l << "\n";
    return path;
  }
  std::vector<std::string> ThreeFrames() {
    std::vector<std::string> lines = {"# three frames of one sample"};
    for (int k = 0; k < 3; ++k) lines.push_back(Scene(k, "image.png") + "," + Scene(k, "height.tiff"));
    return lines;
  }
  // Single runs of the three frames, into dir_/single<k>.
  void RunSingles(const std::vector<std::string>& extra = {}, const std::string& table = FILMCOLOR_FIXTURE_TABLE) {
    for (int k = 0; k < 3; ++k) {
      std::vector<std::string> args = Base(dir_ / ("single" + std::to_string(k)), table);
      for (const std::string& a : {std::string("--image"), Scene(k, "image.png"), std::string("--height"),
                                   Scene(k, "height.tiff")})
        args.push_back(a);
      args.insert(args.end(), extra.begin(), extra.end());
      ASSERT_EQ(Run(args), 0) << err_.str();
    }
  }

  static fs::path scenes_;
  TempDir dir_;
  std::ostringstream out_, err_;
};
fs::path InvertBatch::scenes_;

TEST_F(InvertBatch, FramesGiveExactlyTheSingleRunsAnswers) {
  // Per-frame globals: each frame's θm and D maps and its globals are the
  // bits of a single run of that frame (same table, same fit, the table read
  // once and the frames on their own threads).
  std::vector<std::string> args = Base(dir_ / "batch");
  args.push_back("--images");
  args.push_back(List(ThreeFrames()));
  ASSERT_EQ(Run(args), 0) << err_.str();
  RunSingles();
  const std::vector<std::string> folders = {"image", "image_2", "image_3"};  // every stem is "image"
  for (int k = 0; k < 3; ++k) {
    const std::string batch = dir_ / ("batch/" + folders[k]), single = dir_ / ("single" + std::to_string(k));
    SCOPED_TRACE(batch);
    for (const char* map : {"/theta_m_deg", "/thickness_nm", "/delta_e00"})
      EXPECT_TRUE(SameBits(ReadDataset<float>(batch + "/result.h5", map, H5T_NATIVE_FLOAT),
                           ReadDataset<float>(single + "/result.h5", map, H5T_NATIVE_FLOAT)))
          << map;
    EXPECT_EQ(ReadDataset<std::uint8_t>(batch + "/result.h5", "/mask", H5T_NATIVE_UINT8),
              ReadDataset<std::uint8_t>(single + "/result.h5", "/mask", H5T_NATIVE_UINT8));
    const nlohmann::json b = ReadJson(batch + "/summary.json"), s = ReadJson(single + "/summary.json");
    for (const char* key : {"d0_nm", "roughness", "gain", "mean_delta_e00", "valid_pixels", "fitted"})
      EXPECT_EQ(b[key], s[key]) << key;
    EXPECT_EQ(b["global_fit"]["profiles"], s["global_fit"]["profiles"]);
    for (const char* file : {"theta_m_histogram.png", "mask.png", "d0_sweep.png"})
      EXPECT_TRUE(fs::exists(batch + "/" + file)) << file;  // the single run's quick-looks too
  }
  // The batch summary: one row per frame, in list order, with the frame's
  // globals and their intervals.
  const std::vector<std::string> csv = ReadLines(dir_ / "batch/batch_summary.csv");
  ASSERT_EQ(csv.size(), 4u);
  EXPECT_EQ(csv[0].rfind("frame,folder,image,height_map,status,error,", 0), 0u) << csv[0];
  const nlohmann::json j = ReadJson(dir_ / "batch/batch_summary.json");
  EXPECT_EQ(j["format"], kBatchSummaryFormat);
  EXPECT_EQ(j["frames_ok"], 3);
  EXPECT_EQ(j["frames_failed"], 0);
  EXPECT_EQ(j["globals"], "per_frame");
  EXPECT_TRUE(j["shared_globals"].is_null());
  for (int k = 0; k < 3; ++k) {
    const nlohmann::json& row = j["frames"][static_cast<std::size_t>(k)];
    const nlohmann::json s = ReadJson(dir_ / ("single" + std::to_string(k) + "/summary.json"));
    EXPECT_EQ(row["folder"], folders[static_cast<std::size_t>(k)]);
    EXPECT_EQ(row["status"], "ok");
    EXPECT_EQ(row["list_line"], k + 2);  // after the comment line
    EXPECT_EQ(row["d0_nm"], s["d0_nm"]);
    EXPECT_EQ(row["intervals"]["d0_nm"]["interval"], s["global_fit"]["profiles"]["d0_nm"]["interval"]);
    EXPECT_EQ(row["valid_fraction"].get<double>(),
              s["valid_pixels"].get<double>() / (s["width"].get<double>() * s["height"].get<double>()));
    EXPECT_EQ(csv[static_cast<std::size_t>(k) + 1].rfind(std::to_string(k + 1) + "," +
                                                             folders[static_cast<std::size_t>(k)] + "," +
                                                             Scene(k, "image.png") + "," + Scene(k, "height.tiff") +
                                                             ",ok,,frame,paper,",
                                                         0),
              0u)
        << csv[static_cast<std::size_t>(k) + 1];
  }
}

TEST_F(InvertBatch, FreeModeFramesShareOneIndexAndKeepTheirAnswers) {
  // Free mode searches the whole table in every frame: the kd-tree is built
  // once (search_indices_built = 1), and the answers are a single run's.
  std::vector<std::string> args = Base(dir_ / "batch");
  for (int k = 0; k < 2; ++k) {
    args.push_back("--image");  // several --image values: a batch too
    args.push_back(Scene(k, "image.png"));
  }
  for (const char* a : {"--mode", "free", "--roi", "8,8,32,32"}) args.push_back(a);
  ASSERT_EQ(Run(args), 0) << err_.str();
  const nlohmann::json j = ReadJson(dir_ / "batch/batch_summary.json");
  EXPECT_EQ(j["search_indices_built"], 1);
  EXPECT_TRUE(j["frames"][0]["d0_nm"].is_null());  // free mode has no global D0
  for (int k = 0; k < 2; ++k) {
    std::vector<std::string> single = Base(dir_ / ("single" + std::to_string(k)));
    for (const std::string& a : {std::string("--image"), Scene(k, "image.png"), std::string("--mode"),
                                 std::string("free"), std::string("--roi"), std::string("8,8,32,32")})
      single.push_back(a);
    ASSERT_EQ(Run(single), 0) << err_.str();
    const std::string batch = dir_ / (std::string("batch/") + (k ? "image_2" : "image"));
    EXPECT_TRUE(SameBits(ReadDataset<float>(batch + "/result.h5", "/theta_m_deg", H5T_NATIVE_FLOAT),
                         ReadDataset<float>(dir_ / ("single" + std::to_string(k) + "/result.h5"), "/theta_m_deg",
                                            H5T_NATIVE_FLOAT)));
  }
}

TEST_F(InvertBatch, ABrokenFrameIsReportedAndTheOthersSucceed) {
  // Frame 2 does not exist, frame 3 is black (every pixel shadow), frame 4's
  // height map is 32 x 32 for a 64 x 64 image: each fails with its one-line
  // error, frames 1 and 5 succeed, exit code 4, no folder for a failed frame.
  RgbImage black;
  black.width = black.height = 16;
  black.bits = 8;
  black.rgb.assign(16 * 16 * 3, 0);
  WriteRgbPng(dir_ / "black.png", black);
  WriteFloatTiff(dir_ / "small_height.tiff", 32, 32, std::vector<float>(32 * 32, 0.0f));
  const std::string list = List({Scene(0, "image.png"), "missing.png", "black.png",
                                 Scene(1, "image.png") + ", small_height.tiff", Scene(2, "image.png")});
  std::vector<std::string> args = Base(dir_ / "batch");
  args.push_back("--images");
  args.push_back(list);
  EXPECT_EQ(Run(args), 4) << err_.str();
  const nlohmann::json j = ReadJson(dir_ / "batch/batch_summary.json");
  EXPECT_EQ(j["frames_ok"], 2);
  EXPECT_EQ(j["frames_failed"], 3);
  const std::vector<std::pair<std::string, std::string>> expect = {
      {"ok", ""}, {"failed", "missing.png"}, {"failed", "every pixel is masked"},
      {"failed", "the height map is 32 x 32 but the image is 64 x 64"}, {"ok", ""}};
  for (std::size_t k = 0; k < expect.size(); ++k) {
    const nlohmann::json& row = j["frames"][k];
    SCOPED_TRACE(row.dump());
    EXPECT_EQ(row["status"], expect[k].first);
    if (row["status"] == "ok") {
      EXPECT_TRUE(fs::exists(dir_ / ("batch/" + row["folder"].get<std::string>() + "/result.h5")));
      EXPECT_TRUE(row["error"].is_null());
    } else {
      const std::string error = row["error"];
      EXPECT_NE(error.find(expect[k].second), std::string::npos);
      EXPECT_EQ(error.find('\n'), std::string::npos);
      EXPECT_FALSE(fs::exists(dir_ / ("batch/" + row["folder"].get<std::string>())));
    }
  }
  // The relative entries were taken from the list's folder.
  EXPECT_EQ(j["frames"][2]["image"], dir_ / "black.png");
  EXPECT_EQ(ReadLines(dir_ / "batch/batch_summary.csv").size(), 6u);
  // One line on stderr even with --quiet: how many failed and where to look.
  const std::string e = err_.str();
  EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << e;
  EXPECT_NE(e.find("3 of 5 frames failed"), std::string::npos) << e;
}

TEST_F(InvertBatch, AFrameFolderThatALiveRunHoldsFailsThatFrameAndTheOthersSucceed) {
  // `invert --out batch/image_2` running while the batch reaches that frame:
  // the frame fails with the holder named, its folder keeps the other run's
  // lock, and the other frames are written.
  fs::create_directories(dir_ / "batch/image_2");
  std::vector<std::string> args = Base(dir_ / "batch");
  args.push_back("--images");
  args.push_back(List(ThreeFrames()));
  {
    const RunLock other(dir_ / "batch/image_2", "--out", "the-other-run");
    EXPECT_EQ(Run(args), 4) << err_.str();
    EXPECT_TRUE(fs::exists(dir_ / "batch/image_2/run.lock"));
  }
  const nlohmann::json j = ReadJson(dir_ / "batch/batch_summary.json");
  ASSERT_EQ(j["frames"].size(), 3u);
  EXPECT_EQ(j["frames"][0]["status"], "ok");
  EXPECT_EQ(j["frames"][2]["status"], "ok");
  ASSERT_EQ(j["frames"][1]["status"], "failed");
  const std::string error = j["frames"][1]["error"];
  EXPECT_NE(error.find("a run is writing there"), std::string::npos) << error;
  EXPECT_NE(error.find("the-other-run"), std::string::npos) << error;
  EXPECT_FALSE(fs::exists(dir_ / "batch/image_2/result.h5"));
  EXPECT_FALSE(fs::exists(dir_ / "batch/image/run.lock"));  // a written frame's lock is gone
  EXPECT_TRUE(fs::exists(dir_ / "batch/image/result.h5"));
}

TEST_F(InvertBatch, FramesOfAnotherSampleAreFlaggedByTheHomogeneityTest) {
  // Per-frame globals: the three frames of one sample pass the χ² test of
  // their D0, α and g (each p above the Bonferroni level 0.01/3); a fourth
  // frame whose film is 1.5 nm thicker is flagged frames_not_one_sample,
  // by its D0.  The same with --shared-globals.
  WriteScene(dir_ / "thicker", 99, 64, kTrueD0 + 1.5);
  std::vector<std::string> args = Base(dir_ / "one", FineTable());
  args.push_back("--images");
  args.push_back(List(ThreeFrames()));
  ASSERT_EQ(Run(args), 0) << err_.str();
  const nlohmann::json one = ReadJson(dir_ / "one/batch_summary.json")["homogeneity"];
  ASSERT_FALSE(one.is_null());
  EXPECT_FALSE(one["frames_not_one_sample"].get<bool>()) << one.dump();
  EXPECT_EQ(one["tests"].size(), 3u);
  EXPECT_DOUBLE_EQ(one["per_test_level"].get<double>(), 0.01 / 3);
  for (const auto& [name, t] : one["tests"].items()) {
    EXPECT_EQ(t["frames"], 3) << name;
    EXPECT_GT(t["p_value"].get<double>(), 0.01 / 3) << name;
  }
  std::vector<std::string> lines = ThreeFrames();
  lines.push_back(dir_ / "thicker/image.png");
  std::vector<std::string> args2 = Base(dir_ / "two", FineTable());
  args2.push_back("--images");
  args2.push_back(List(lines, "two.txt"));
  ASSERT_EQ(Run(args2), 0) << err_.str();
  const nlohmann::json two = ReadJson(dir_ / "two/batch_summary.json")["homogeneity"];
  EXPECT_TRUE(two["frames_not_one_sample"].get<bool>()) << two.dump();
  EXPECT_TRUE(two["tests"]["d0_nm"]["rejected"].get<bool>());
  EXPECT_LT(two["tests"]["d0_nm"]["p_value"].get<double>(), 1e-6);
  // With --shared-globals the frames have no fit of their own: each one's
  // globals near the shared ones (FitJointGlobalsNear) are tested the same
  // way, and the shared fit over two samples is flagged.
  std::vector<std::string> shared_one = Base(dir_ / "shared_one", FineTable());
  shared_one.insert(shared_one.end(), {"--images", List(ThreeFrames(), "one.txt"), "--shared-globals"});
  ASSERT_EQ(Run(shared_one), 0) << err_.str();
  const nlohmann::json s1 = ReadJson(dir_ / "shared_one/batch_summary.json")["homogeneity"];
  ASSERT_FALSE(s1.is_null());
  EXPECT_FALSE(s1["frames_not_one_sample"].get<bool>()) << s1.dump();
  std::vector<std::string> shared_two = Base(dir_ / "shared_two", FineTable());
  shared_two.insert(shared_two.end(), {"--images", List(lines, "two_shared.txt"), "--shared-globals"});
  ASSERT_EQ(Run(shared_two), 0) << err_.str();
  const nlohmann::json s2 = ReadJson(dir_ / "shared_two/batch_summary.json")["homogeneity"];
  EXPECT_TRUE(s2["frames_not_one_sample"].get<bool>()) << s2.dump();
  EXPECT_LT(s2["tests"]["d0_nm"]["p_value"].get<double>(), 1e-6);
}

TEST_F(InvertBatch, SharedGlobalsRecoverTheSampleAndNarrowTheIntervals) {
  // Three frames of one sample (D0 118 nm, α 30, g 0.8): --shared-globals
  // fits one D0, α, g over a sample of every frame, within the joint fit's
  // tolerances, and inverts every frame with them.
  //
  // The intervals at the defaults (no ΔE00 floor: joint_fit.h, step 3):
  // three frames' sample gives intervals no wider than any single frame's
  // (≈ 1/√3 of them).  On the finer table: the fixture's 0.5° θm step
  // leaves each frame's fitted D0 off by more than its own interval, and
  // the shared interval, rightly, widens to cover the frames' disagreement.
  const std::vector<std::string> defaults = {};
  std::vector<std::string> args = Base(dir_ / "shared", FineTable());
  args.push_back("--images");
  args.push_back(List(ThreeFrames()));
  args.push_back("--shared-globals");
  args.insert(args.end(), defaults.begin(), defaults.end());
  ASSERT_EQ(Run(args), 0) << err_.str();
  const nlohmann::json j = ReadJson(dir_ / "shared/batch_summary.json");
  ASSERT_FALSE(j["shared_globals"].is_null());
  const nlohmann::json& s = j["shared_globals"];
  EXPECT_EQ(j["globals"], "shared");
  EXPECT_EQ(s["frames"], 3);
  const double d0 = s["d0_nm"], alpha = s["roughness"], gain = s["gain"];
  EXPECT_NEAR(d0, kTrueD0, kD0TolNm);
  EXPECT_NEAR(alpha, kTrueAlpha, RoughnessTol(kTrueAlpha));
  EXPECT_NEAR(gain / kTrueGain, 1.0, kGainRelTol);
  // Every frame inverted with them, recorded as given (not fitted).
  for (const char* folder : {"image", "image_2", "image_3"}) {
    const nlohmann::json f = ReadJson(dir_ / ("shared/" + std::string(folder) + "/summary.json"));
    EXPECT_EQ(f["d0_nm"].get<double>(), d0) << folder;
    EXPECT_EQ(f["roughness"].get<double>(), alpha) << folder;
    EXPECT_EQ(f["gain"].get<double>(), gain) << folder;
    EXPECT_EQ(f["fitted"], (nlohmann::json{{"d0", false}, {"roughness", false}, {"gain", false}})) << folder;
    EXPECT_FALSE(f.contains("d0_sweep")) << folder;
  }
  RunSingles(defaults, FineTable());
  for (const char* global : {"d0_nm", "roughness", "gain"}) {
    const nlohmann::json& shared_interval = s["intervals"][global]["interval"];
    const double shared_width = shared_interval[1].get<double>() - shared_interval[0].get<double>();
    EXPECT_EQ(s["intervals"][global]["interval_open"], (nlohmann::json{false, false})) << global;
    for (int k = 0; k < 3; ++k) {
      const nlohmann::json single = ReadJson(dir_ / ("single" + std::to_string(k) + "/summary.json"));
      const nlohmann::json& interval = single["global_fit"]["profiles"][global]["interval"];
      const double width = interval[1].get<double>() - interval[0].get<double>();
      EXPECT_LE(shared_width, width) << global << " frame " << k;
    }
  }
}

TEST_F(InvertBatch, BadBatchesExitOneAndLeaveNoFolder) {
  const std::string frame = Scene(0, "image.png");
  const auto expect_bad = [&](std::vector<std::string> extra, const std::string& needle) {
    std::vector<std::string> args = Base(dir_ / "out");
    args.insert(args.end(), extra.begin(), extra.end());
    EXPECT_EQ(Run(args), 1) << needle << ": " << err_.str();
    EXPECT_NE(err_.str().find(needle), std::string::npos) << err_.str();
    EXPECT_FALSE(fs::exists(dir_ / "out")) << needle;
  };
  expect_bad({"--images", dir_ / "none.txt"}, "none.txt");
  expect_bad({"--images", List({"# nothing", ""}, "empty.txt")}, "no frames");
  expect_bad({"--images", List({"a.png", "b.png,b.tiff,extra"}, "three.txt")}, "three.txt:2:");
  expect_bad({"--images", List({frame}), "--image", frame}, "--images: not with --image");
  expect_bad({"--images", List({frame}), "--height", Scene(0, "height.tiff")}, "--height: not in a batch");
  expect_bad({"--images", List({frame}), "--shared-globals", "--mode", "free"}, "--shared-globals");
  expect_bad({"--images", List({frame}), "--no-such-option"}, "--no-such-option");  // the parser's refusal: bad input too
}

// ---- The pieces --------------------------------------------------------------

// The error ParseImageList gives for a list text (as "L.txt"), or "no error".
std::string ListError(const std::string& text) {
  std::istringstream is(text);
  try {
    ParseImageList(is, "L.txt", "");
  } catch (const InputError& e) {
    return std::string(e.what());
  }
  return std::string("no error");
}

TEST(ImageList, ParsesFramesAndNamesTheLineOfAnError) {
  std::istringstream in(
      "# tiles of sample 7\r\n"
      "\n"
      "  a.png , a_height.tiff \n"
      "/abs/b.png\n"
      "   # an indented comment\n"
      "c.png,heights.h5:/c\n");
  const std::vector<BatchFrame> f = ParseImageList(in, "list.txt", "data");
  ASSERT_EQ(f.size(), 3u);
  EXPECT_EQ(f[0].image, "data/a.png");
  EXPECT_EQ(f[0].height, "data/a_height.tiff");
  EXPECT_EQ(f[0].line, 3);
  EXPECT_EQ(f[1].image, "/abs/b.png");  // absolute paths as written
  EXPECT_EQ(f[1].height, "");
  EXPECT_EQ(f[2].height, "data/heights.h5:/c");  // an HDF5 dataset, its file relative to the list
  EXPECT_EQ(f[2].line, 6);
  const auto error_of = ListError;
  EXPECT_EQ(error_of("a.png\n\nb.png,c,d\n").rfind("L.txt:3: expected image[,height-map], found 3", 0), 0u)
      << error_of("a.png\n\nb.png,c,d\n");
  EXPECT_EQ(error_of("a.png\n , h.tiff\n").rfind("L.txt:2: the image field is empty", 0), 0u);
  EXPECT_EQ(error_of("a.png,\n").rfind("L.txt:1: the height-map field after the comma is empty", 0), 0u);
  EXPECT_EQ(error_of("# only\n\n").rfind("L.txt: no frames", 0), 0u);
}

// Control characters are refused and shown escaped (never echoed to the
// terminal); a UTF-8 byte-order mark is dropped; UTF-16 is refused.
TEST(ImageList, RefusesControlCharactersAndUtf16InOnePrintableLine) {
  const auto error_of = ListError;
  const auto printable = [](const std::string& m) {
    return std::all_of(m.begin(), m.end(), [](char c) {
      const auto b = static_cast<unsigned char>(c);
      return b >= 0x20 && b < 0x7f;  // these messages are ASCII: every other byte escaped
    });
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {std::string("a.png\nb\0.png\n", 12), "L.txt:2: the line holds the control character \\x00 in 'b\\x00.png'"},
      {"a.png\n\x1b[31mred.png\n", "L.txt:2: the line holds the control character \\x1b in '\\x1b[31mred.png'"},
      {"a.png\x7f\n", "L.txt:1: the line holds the control character \\x7f"},
      // A C1 control (U+009B, a terminal's control-sequence introducer) and a
      // Latin-1 byte that is not UTF-8.
      {"a.png\n\xc2\x9b" "31mred.png\n",
       "L.txt:2: the line holds the control character \\xc2\\x9b in '\\xc2\\x9b31mred.png'"},
      {"caf\xe9.png\n", "L.txt:1: the line is not UTF-8 text (the byte \\xe9 at byte 4) in 'caf\\xe9.png'"},
      {"\xff\xfe" + std::string("a\0.\0p\0n\0g\0\n\0", 12),
       "L.txt: the list is UTF-16 text (byte-order mark FF FE); expected the list as UTF-8 text"},
      {"\xfe\xff" + std::string("\0a\0.\0p\0n\0g\0\n", 12), "L.txt: the list is UTF-16 text (byte-order mark FE FF)"},
      {std::string("a\0.\0p\0n\0g\0\n\0b\0.\0p\0n\0g\0\n\0", 24), "L.txt: the list is UTF-16 text (NUL bytes in 3 of its 3 lines)"},
  };
  for (const auto& c : cases) {
    const std::string message = error_of(c.first);
    EXPECT_EQ(message.rfind(c.second, 0), 0u) << message;
    EXPECT_TRUE(printable(message)) << message;
  }
  std::istringstream bom("\xef\xbb\xbf" "a.png\tb.png\ncaf\xc3\xa9.png\n");  // a tab is a blank; UTF-8 names
  const std::vector<BatchFrame> f = ParseImageList(bom, "L.txt", "");
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].image, "a.png\tb.png");
  EXPECT_EQ(f[1].image, "caf\xc3\xa9.png");
}

TEST(FrameFolders, StemsDeDuplicatedInListOrder) {
  const std::vector<BatchFrame> frames = {{"a/x.png", "", 1}, {"b/x.png", "", 2}, {"x_2.tif", "", 3},
                                          {"c/x.png", "", 4}, {"batch_summary.csv.png", "", 5}, {"y.png", "", 6}};
  EXPECT_EQ(FrameFolderNames(frames), (std::vector<std::string>{"x", "x_2", "x_2_2", "x_3", "batch_summary.csv_2",
                                                                "y"}));
}

TEST(LoadedTableSource, SlicesAreTheFileReadersSlices) {
  // Every selection the inversion makes (whole, one D0, one α, both, a
  // range) cut from the loaded table equals ReadTableHdf5's hyperslab; a
  // range beyond an axis is the same InputError.
  const LoadedTable loaded(FILMCOLOR_FIXTURE_TABLE);
  const TableAxes axes = ReadTableAxes(FILMCOLOR_FIXTURE_TABLE);
  using Range = std::optional<std::pair<std::size_t, std::size_t>>;
  const std::vector<std::pair<Range, Range>> selections = {
      {std::nullopt, std::nullopt}, {std::make_pair(3, 4), std::nullopt}, {std::nullopt, std::make_pair(2, 3)},
      {std::make_pair(5, 6), std::make_pair(1, 2)}, {std::make_pair(0, 7), std::make_pair(2, 5)}};
  for (const auto& [d0, alpha] : selections) {
    TableSelection sel;
    sel.read_xyz = false;
    sel.d0_range = d0;
    sel.alpha_range = alpha;
    const Table a = loaded.Read(sel), b = ReadTableHdf5(FILMCOLOR_FIXTURE_TABLE, sel);
    EXPECT_EQ(a.axes.d0_nm, b.axes.d0_nm);
    EXPECT_EQ(a.axes.theta_m_deg, b.axes.theta_m_deg);
    EXPECT_EQ(a.axes.roughness, b.axes.roughness);
    EXPECT_EQ(a.lab, b.lab);
    EXPECT_EQ(a.valid, b.valid);
    EXPECT_EQ(a.flags, b.flags);
    EXPECT_TRUE(a.xyz.empty() && b.xyz.empty());
    EXPECT_EQ(a.text_attrs, b.text_attrs);
    EXPECT_EQ(a.number_attrs, b.number_attrs);
    EXPECT_EQ(a.film.n, b.film.n);
    EXPECT_EQ(a.white_xyz[1], b.white_xyz[1]);
    EXPECT_EQ(a.facet_length_nm, b.facet_length_nm);
  }
  TableSelection beyond;
  beyond.read_xyz = false;
  beyond.d0_range = std::make_pair(axes.nD0() - 1, axes.nD0() + 1);
  std::string from_file, from_memory;
  try {
    ReadTableHdf5(FILMCOLOR_FIXTURE_TABLE, beyond);
  } catch (const InputError& e) {
    from_file = e.what();
  }
  try {
    loaded.Read(beyond);
  } catch (const InputError& e) {
    from_memory = e.what();
  }
  EXPECT_FALSE(from_file.empty());
  EXPECT_EQ(from_memory, from_file);
  TableSelection with_xyz;  // not loaded: a programming error
  EXPECT_THROW(loaded.Read(with_xyz), std::logic_error);
}

}  // namespace
}  // namespace filmcolor
