// Shared by the invert tests: render images from known table nodes (the
// inverse of the camera model, docs/model.md §3) and a temporary folder.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "common/colour/colour.h"
#include "common/io/image_io.h"
#include "common/table/table.h"
#include "common/io/table_io.h"

namespace filmcolor_test {

// Linear sRGB of a table colour under gain g: XYZ_image = XYZ_model / (100 g).
inline filmcolor::Vec3 ModelXyzToLinearRgb(const filmcolor::Vec3& xyz_model, double gain) {
  using namespace filmcolor;
  return Multiply(XyzToLinearSrgbMatrix(),
                  {xyz_model[0] / (100 * gain), xyz_model[1] / (100 * gain), xyz_model[2] / (100 * gain)});
}

// Whether the node's colour is inside the sRGB gamut (with a margin) and not
// saturated under gain g, so that rendering it does not clip.
inline bool InGamut(const filmcolor::Vec3& rgb) {
  for (double c : rgb)
    if (!(c > 1e-4 && c < 0.98)) return false;
  return true;
}

// The fixture table lutgen makes in the build (tests/CMakeLists.txt).
const filmcolor::Table& FixtureTable();

// Index of `v` on `axis` (exact to 1e-9), or axis.size() when absent.
inline std::size_t AxisIndex(const std::vector<double>& axis, double v) {
  for (std::size_t i = 0; i < axis.size(); ++i)
    if (std::abs(axis[i] - v) < 1e-9) return i;
  return axis.size();
}

inline filmcolor::Vec3 NodeXyz(const filmcolor::Table& t, std::size_t node) {
  return {t.xyz[node * 3], t.xyz[node * 3 + 1], t.xyz[node * 3 + 2]};
}

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("fc_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->test_suite_name() + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }
  std::string str() const { return path_.string(); }

 private:
  std::filesystem::path path_;
};

inline const filmcolor::Table& FixtureTable() {
  static const filmcolor::Table t = filmcolor::ReadTableHdf5(FILMCOLOR_FIXTURE_TABLE);
  return t;
}

}  // namespace filmcolor_test
