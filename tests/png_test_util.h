// Shared by the PNG plot tests (test_chart, test_quicklook): a scratch folder
// per test and reading a written PNG back (libpng, common/io/image_codecs.h)
// as an OpenCV image.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstddef>
#include <filesystem>
#include <string>
#include <utility>

#include "common/io/image_codecs.h"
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

// The PNG at `path` as 8-bit BGR, as cv::imread(IMREAD_COLOR) gave it: grey
// repeated in B, G and R, 16-bit samples shifted to their high byte, alpha
// dropped; empty if it does not decode.
inline cv::Mat ReadPng(const std::string& path) {
  filmcolor::ImageRaster raster;
  try {
    raster = filmcolor::DecodeImageFile(path);
  } catch (const filmcolor::InputError&) {
    return cv::Mat();
  }
  if (raster.type != filmcolor::SampleType::kUint8 && raster.type != filmcolor::SampleType::kUint16) return cv::Mat();
  const auto channels = static_cast<std::size_t>(raster.channels);
  const auto sample = [&](std::size_t pixel, std::size_t c) -> unsigned char {
    const std::size_t i = pixel * channels + (channels >= 3 ? c : 0);
    return raster.type == filmcolor::SampleType::kUint8 ? raster.u8[i]
                                                        : static_cast<unsigned char>(raster.u16[i] >> 8);
  };
  cv::Mat bgr(raster.height, raster.width, CV_8UC3);
  for (int y = 0; y < raster.height; ++y) {
    unsigned char* out = bgr.ptr<unsigned char>(y);
    for (int x = 0; x < raster.width; ++x, out += 3) {
      const std::size_t pixel = static_cast<std::size_t>(y) * static_cast<std::size_t>(raster.width) +
                                static_cast<std::size_t>(x);
      out[0] = sample(pixel, 2);
      out[1] = sample(pixel, 1);
      out[2] = sample(pixel, 0);
    }
  }
  return bgr;
}

}  // namespace filmcolor_test
