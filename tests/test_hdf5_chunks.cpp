// Chunks compressed on all threads (common/io/hdf5_chunks.h) against HDF5's
// own filter pipeline: what WriteChunksParallel writes, H5Dread (the path
// h5py and HDFView take) reads back bit-exactly, and what HDF5 writes through
// its filters, ReadBoxParallel reads back bit-exactly; any box of any shape.
#include "common/io/hdf5_chunks.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/io/hdf5_util.h"

namespace filmcolor {
namespace {

const auto kThrow = [](const std::string& what) { throw std::runtime_error(what); };

class Hdf5Chunks : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = (std::filesystem::temp_directory_path() / ("fc_chunks_" + std::to_string(::getpid()) + ".h5")).string();
    file_ = H5Id(H5Fcreate(path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    ASSERT_TRUE(file_.valid());
  }
  void TearDown() override {
    file_.Close();
    std::filesystem::remove(path_);
  }
  H5Id Create(const std::string& name, hid_t type, const std::vector<hsize_t>& dims, const std::vector<hsize_t>& chunk,
              const ChunkFilters& filters) {
    const H5Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
    const H5Id dcpl = ChunkedDatasetProperties(chunk, filters, kThrow);
    return H5Id(H5Dcreate2(file_.get(), name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                H5Dclose);
  }
  std::string path_;
  H5Id file_;
};

std::size_t Count(const std::vector<hsize_t>& dims) {
  std::size_t n = 1;
  for (hsize_t d : dims) n *= d;
  return n;
}

// Smooth data (compressible) with some noise, so both the deflated and the
// stored-raw chunk paths are taken.
std::vector<float> Field(const std::vector<hsize_t>& dims, std::uint32_t seed, double noise) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  std::vector<float> v(Count(dims));
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>(std::sin(0.001 * static_cast<double>(i)) * 50.0 + n(rng));
  return v;
}

std::vector<float> ReadAllWithHdf5(hid_t dataset, std::size_t n) {
  std::vector<float> v(n);
  EXPECT_GE(H5Dread(dataset, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
  return v;
}

TEST_F(Hdf5Chunks, WhatIsWrittenInParallelReadsBackThroughHdf5sOwnFilters) {
  struct Case {
    std::vector<hsize_t> dims, chunk;
    ChunkFilters filters;
    double noise;
  };
  const std::vector<Case> cases = {
      {{1000}, {64}, {1, true}, 0.0},                   // 1-D, edge chunk of 40
      {{37, 53}, {8, 16}, {1, true}, 0.01},             // 2-D, edges in both dimensions
      {{17, 23, 3}, {5, 23, 3}, {6, false}, 0.0},       // 3-D, deflate without shuffle
      {{7, 11, 5, 3}, {1, 11, 2, 3}, {1, true}, 1e3},   // 4-D like the table's /lab; noise: raw chunks
      {{9, 9}, {9, 9}, {12, true}, 0.0},                // one chunk, libdeflate's level 12 (declared as 9)
  };
  int k = 0;
  for (const Case& c : cases) {
    const std::string name = "d" + std::to_string(k++);
    const std::vector<float> data = Field(c.dims, static_cast<std::uint32_t>(k), c.noise);
    const H5Id ds = Create(name, H5T_IEEE_F32LE, c.dims, c.chunk, c.filters);
    ASSERT_TRUE(ds.valid());
    WriteChunksParallel(ds.get(), H5T_NATIVE_FLOAT, c.dims, c.chunk, data.data(), c.filters, kThrow);
    EXPECT_EQ(ReadAllWithHdf5(ds.get(), data.size()), data) << name;
    std::vector<float> back(data.size());
    ASSERT_TRUE(ReadBoxParallel(ds.get(), H5T_NATIVE_FLOAT, std::vector<hsize_t>(c.dims.size(), 0), c.dims,
                                back.data(), kThrow));
    EXPECT_EQ(back, data) << name;
  }
}

TEST_F(Hdf5Chunks, IncompressibleChunksAreStoredRawAndSmallerThanDeflated) {
  const std::vector<hsize_t> dims = {64, 64}, chunk = {16, 64};
  std::mt19937 rng(3);
  std::vector<std::uint8_t> noise(Count(dims));
  for (auto& b : noise) b = static_cast<std::uint8_t>(rng());
  const H5Id ds = Create("noise", H5T_STD_U8LE, dims, chunk, {1, true});
  WriteChunksParallel(ds.get(), H5T_NATIVE_UINT8, dims, chunk, noise.data(), {1, true}, kThrow);
  const hsize_t origin[2] = {16, 0};
  hsize_t stored = 0;
  ASSERT_GE(H5Dget_chunk_storage_size(ds.get(), origin, &stored), 0);
  EXPECT_EQ(stored, 16u * 64u);  // raw, not a deflate stream larger than the data
  std::vector<std::uint8_t> back(noise.size());
  ASSERT_GE(H5Dread(ds.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, back.data()), 0);
  EXPECT_EQ(back, noise);
}

TEST_F(Hdf5Chunks, BoxesOfChunksHdf5WroteReadBackInParallel) {
  const std::vector<hsize_t> dims = {13, 29, 7}, chunk = {4, 8, 7};
  const std::vector<float> data = Field(dims, 9, 0.001);
  const H5Id ds = Create("plain", H5T_IEEE_F32LE, dims, chunk, {4, true});
  ASSERT_GE(H5Dwrite(ds.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), 0);
  const std::vector<std::pair<std::vector<hsize_t>, std::vector<hsize_t>>> boxes = {
      {{0, 0, 0}, {13, 29, 7}}, {{3, 5, 2}, {1, 1, 1}}, {{2, 7, 0}, {9, 17, 7}}, {{12, 0, 6}, {1, 29, 1}}};
  for (const auto& [start, count] : boxes) {
    std::vector<float> box(Count(count));
    ASSERT_TRUE(ReadBoxParallel(ds.get(), H5T_NATIVE_FLOAT, start, count, box.data(), kThrow));
    std::size_t i = 0;
    for (hsize_t a = 0; a < count[0]; ++a)
      for (hsize_t b = 0; b < count[1]; ++b)
        for (hsize_t c = 0; c < count[2]; ++c, ++i)
          ASSERT_EQ(box[i], data[((start[0] + a) * dims[1] + start[1] + b) * dims[2] + start[2] + c]) << i;
  }
  // A box beyond the extent and a type other than the file's are left to H5Dread.
  std::vector<float> box(8);
  EXPECT_FALSE(ReadBoxParallel(ds.get(), H5T_NATIVE_FLOAT, {12, 0, 0}, {2, 1, 4}, box.data(), kThrow));
  std::vector<double> wide(8);
  EXPECT_FALSE(ReadBoxParallel(ds.get(), H5T_NATIVE_DOUBLE, {0, 0, 0}, {1, 1, 7}, wide.data(), kThrow));
}

TEST_F(Hdf5Chunks, UnwrittenChunksFallBackAndLyingChunksAreRefused) {
  const std::vector<hsize_t> dims = {8, 8}, chunk = {4, 8};
  const H5Id ds = Create("lies", H5T_IEEE_F32LE, dims, chunk, {1, false});
  std::vector<float> out(64);
  // No chunk written: the fill value is HDF5's business.
  EXPECT_FALSE(ReadBoxParallel(ds.get(), H5T_NATIVE_FLOAT, {0, 0}, dims, out.data(), kThrow));
  // A chunk whose deflate stream decodes to 4 bytes instead of 128, and
  // one stored "raw" with 10 bytes: both named, neither read past.
  const hsize_t first[2] = {0, 0}, second[2] = {4, 0};
  const std::vector<std::uint8_t> four_zero_bytes_deflated = {0x78, 0x9c, 0x63, 0x60, 0x60, 0x60,
                                                              0x00, 0x00, 0x00, 0x04, 0x00, 0x01};
  ASSERT_GE(H5Dwrite_chunk(ds.get(), H5P_DEFAULT, 0, first, four_zero_bytes_deflated.size(),
                           four_zero_bytes_deflated.data()),
            0);
  const std::vector<std::uint8_t> ten(10, 0);
  ASSERT_GE(H5Dwrite_chunk(ds.get(), H5P_DEFAULT, 0x1, second, ten.size(), ten.data()), 0);
  try {
    ReadBoxParallel(ds.get(), H5T_NATIVE_FLOAT, {0, 0}, {4, 8}, out.data(), kThrow);
    FAIL() << "a chunk that decodes short was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("chunk at [0, 0] decodes to 4 bytes, expected 128 bytes"), std::string::npos)
        << e.what();
  }
  try {
    ReadBoxParallel(ds.get(), H5T_NATIVE_FLOAT, {4, 0}, {4, 8}, out.data(), kThrow);
    FAIL() << "a raw chunk of 10 bytes was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("chunk at [4, 0] decodes to 10 bytes, expected 128 bytes"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace filmcolor
