// CIE data from Debian's colord-data against the CIE's published white point
// and against the 1 nm CSV tables in tests/data/colour.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/io/cgats.h"
#include "common/colour/cie_data.h"
#include "common/io/cie_files.h"
#include "common/core/errors.h"
#include "tests/test_paths.h"

namespace filmcolor {
namespace {

TEST(CieData, D65WhiteAt5nmMatchesCie015) {
  // docs/model.md §2.7 and the colour README: 380–780 nm at 5 nm gives
  // X = 95.0430, Y = 100, Z = 108.8801 (CIE 015: 95.04, 100.00, 108.88).
  const CieData cie = LoadCieData();
  const ColorimetricWeights w = MakeColorimetricWeights(cie, WavelengthGrid::Make(380, 5, 780));
  EXPECT_NEAR(w.white_xyz[0], 95.0430, 1e-4);
  EXPECT_NEAR(w.white_xyz[1], 100.0, 1e-12);
  EXPECT_NEAR(w.white_xyz[2], 108.8801, 1e-4);
}

TEST(CieData, OneNanometreGridInterpolatesLinearly) {
  // README: 380–780 nm at 1 nm with D65 linearly interpolated →
  // X = 95.0423, Z = 108.8610 (computed with the 1 nm CMF table; colord's
  // CMF is 5 nm and interpolated too, hence the looser tolerance).
  const CieData cie = LoadCieData();
  const ColorimetricWeights w = MakeColorimetricWeights(cie, WavelengthGrid::Make(380, 1, 780));
  EXPECT_NEAR(w.white_xyz[1], 100.0, 1e-12);
  EXPECT_NEAR(w.white_xyz[0], 95.0423, 0.02);
  EXPECT_NEAR(w.white_xyz[2], 108.8610, 0.05);
}

TEST(CieData, ColordTablesEqualTheCieCsvAt5nm) {
  const CieData cie = LoadCieData();
  std::ifstream in(filmcolor_test::DataDir() + "/colour/cie1931_2deg_xyz_cmf_1nm.csv");
  std::string line;
  std::getline(in, line);
  int compared = 0;
  while (std::getline(in, line)) {
    double l, x, y, z;
    char c;
    std::istringstream is(line);
    is >> l >> c >> x >> c >> y >> c >> z;
    if (static_cast<int>(l) % 5 != 0) continue;
    EXPECT_NEAR(cie.xbar(l), x, 1e-6) << l;
    EXPECT_NEAR(cie.ybar(l), y, 1e-6) << l;
    EXPECT_NEAR(cie.zbar(l), z, 1e-6) << l;
    ++compared;
  }
  EXPECT_EQ(compared, 95);
  std::ifstream d65(filmcolor_test::DataDir() + "/colour/cie_d65_spd_5nm.csv");
  std::getline(d65, line);
  compared = 0;
  while (std::getline(d65, line)) {
    double l, e;
    char c;
    std::istringstream is(line);
    is >> l >> c >> e;
    // colord stores D65 normalised to 1 at 560 nm; the CSV to 100.
    EXPECT_NEAR(cie.illuminant(l) * 100.0, e, 1e-3) << l;
    ++compared;
  }
  EXPECT_EQ(compared, 97);
}

TEST(CieData, MissingFolderNamesThePackage) {
  try {
    LoadCieData("/nonexistent/colord");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("colord-data"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/nonexistent/colord/cmf/CIE1931-2deg-XYZ.cmf"), std::string::npos);
  }
}

TEST(CieData, GridBeyondTheDataIsAnError) {
  const CieData cie = LoadCieData();
  EXPECT_THROW(MakeColorimetricWeights(cie, WavelengthGrid::Make(300, 5, 780)), InputError);
  EXPECT_THROW(MakeColorimetricWeights(cie, WavelengthGrid::Make(380, 5, 900)), InputError);
}

TEST(Cgats, MalformedFilesAreRefused) {
  const auto dir = std::filesystem::temp_directory_path() / ("fc_cgats_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  EXPECT_THROW(ReadCgatsSpectral(write("empty.sp", ""), "hint"), InputError);
  EXPECT_THROW(ReadCgatsSpectral(write("short.sp",
                                       "NUMBER_OF_SETS 1\nBEGIN_DATA_FORMAT\nSPEC_380 SPEC_385\nEND_DATA_FORMAT\n"
                                       "BEGIN_DATA\n1.0\nEND_DATA\n"),
                                 "hint"),
               InputError);
  EXPECT_THROW(ReadCgatsSpectral(write("nan.sp",
                                       "BEGIN_DATA_FORMAT\nSPEC_380 SPEC_385\nEND_DATA_FORMAT\n"
                                       "BEGIN_DATA\n1.0 nan\nEND_DATA\n"),
                                 "hint"),
               InputError);
  const auto ok = ReadCgatsSpectral(write("ok.sp",
                                          "NUMBER_OF_SETS 1\nBEGIN_DATA_FORMAT\nSPEC_380 SPEC_385\nEND_DATA_FORMAT\n"
                                          "BEGIN_DATA\n1.0 2.5\nEND_DATA\n"),
                                    "hint");
  ASSERT_EQ(ok.sets.size(), 1u);
  EXPECT_DOUBLE_EQ(ok.wavelength_nm[1], 385.0);
  EXPECT_DOUBLE_EQ(ok.sets[0][1], 2.5);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace filmcolor
