// invert's result.h5 and lutgen scene's truth.h5 when the disk fills up at
// any of their HDF5 writes (tests/hdf5_write_faults_util.h); the table's
// writer is checked the same way in test_table_io.cpp.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "common/colour/cie_data.h"
#include "common/io/cie_files.h"
#include "common/optics/facet_model.h"
#include "invert/inversion.h"
#include "invert/invert_files.h"
#include "invert/result_io.h"
#include "lutgen/scene.h"
#include "lutgen/scene_io.h"
#include "tests/hdf5_write_faults_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

class OutputFaultTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("filmcolor_output_faults_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// A 3 x 2 result of paper mode with every per-pixel map the writer stores.
InversionResult SmallResult() {
  InversionResult r;
  r.width = 3;
  r.height = 2;
  const std::size_t n = 6;
  r.region = Roi{0, 0, 3, 2};
  r.theta_m_deg.assign(n, 1.5f);
  r.thickness_nm.assign(n, 120.0f);
  r.delta_e00.assign(n, 0.25f);
  r.node_index.assign(n, 7);
  r.mask.assign(n, 0);
  r.pixel_xy.assign(2 * n, 0.3f);
  r.valid_pixels = n;
  r.d0_fit_nm = 118;
  r.roughness_fit = 30;
  r.mode_name = "paper";
  return r;
}

TEST_F(OutputFaultTest, ResultWriteFailingAtEveryWriteIsRefusedCleanly) {
  const InversionResult r = SmallResult();
  const InversionOptions o;
  InversionFiles files;
  files.image = "image.png";
  files.table = "table.h5";
  const std::string path = (dir_ / "result.h5").string();
  ExpectEveryWriteFaultRefused(path, [&] { WriteResultHdf5(r, o, files, "invert --image image.png", path); });
}

TEST_F(OutputFaultTest, TruthWriteFailingAtEveryWriteIsRefusedCleanly) {
  const FacetFilmModel model(DefaultFacetModelConfig(), LoadCieData());
  SceneOptions so;
  so.width = 6;
  so.height = 4;
  so.seed = 5;
  const Scene scene = RenderScene(model, so);
  const std::string path = (dir_ / "truth.h5").string();
  ExpectEveryWriteFaultRefused(path, [&] { WriteSceneTruthHdf5(scene, so, SceneProvenance{}, path, "--out"); });
}

}  // namespace
}  // namespace filmcolor
