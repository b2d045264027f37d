// Shared by the PNG plot tests (test_chart, test_quicklook): a scratch folder
// per test and reading a written PNG back with OpenCV.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstddef>
#include <filesystem>
#include <string>
#include <utility>

#include "common/io/opencv_include.h"

namespace filmcolor_test {

// A fixture with a scratch folder
// <temp>/filmcolor_test_<module>_<pid>_<test name>, made empty before each
// test and removed afterwards.
class PngFilesTest : public ::testing::Test {
 protected:
  explicit PngFilesTest(std::string module) : module_(std::move(module)) {}

  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("filmcolor_test_" + module_ + "_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  // Regular files in the folder (a failed or finished write leaves no temporary).
  std::size_t FileCount() const {
    std::size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir_)) n += e.is_regular_file() ? 1 : 0;
    return n;
  }

  std::filesystem::path dir_;

 private:
  std::string module_;
};

// The PNG at `path` as 8-bit BGR; empty if it does not decode.
inline cv::Mat ReadPng(const std::string& path) { return cv::imread(path, cv::IMREAD_COLOR); }

}  // namespace filmcolor_test
