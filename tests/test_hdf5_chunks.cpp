// Chunks compressed on all threads (common/io/hdf5_chunks.h) against HDF5's
// own filter pipeline: what WriteChunksParallel writes, H5Dread (the path
// h5py and HDFView take) reads back bit-exactly, and what HDF5 writes through
// its filters, ReadBoxParallel reads back bit-exactly; any box of any shape.
// The checked read of untrusted files (ReadCheckedBox) against the
// values HDF5 wrote, in every layout and through type conversions, and its
// refusals of what would have fallen back to HDF5's own filter pipeline; the
// truth-file reader (common/io/truth_io.h) on top of it.
#include "common/io/hdf5_chunks.h"

#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/io/hdf5_util.h"
#include "common/io/truth_io.h"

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

// The message `read` throws (std::runtime_error from kThrow, or InputError).
std::string Thrown(const std::function<void()>& read) {
  try {
    read();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(nothing thrown)";
}

TEST_F(Hdf5Chunks, CheckedReadGivesWhatHdf5WroteInEveryLayoutAndType) {
  const std::vector<hsize_t> dims = {6, 5}, chunk = {4, 5};
  std::vector<double> values(30);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = 0.5 * static_cast<double>(i) - 3;  // exact in float
  const auto make = [&](const std::string& name, hid_t type, H5D_layout_t layout, bool deflate) {
    const H5Id space(H5Screate_simple(2, dims.data(), nullptr), H5Sclose);
    const H5Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    H5Pset_layout(dcpl.get(), layout);
    if (layout == H5D_CHUNKED) H5Pset_chunk(dcpl.get(), 2, chunk.data());
    if (deflate) {
      H5Pset_shuffle(dcpl.get());
      H5Pset_deflate(dcpl.get(), 6);
    }
    H5Id ds(H5Dcreate2(file_.get(), name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose);
    EXPECT_GE(H5Dwrite(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0) << name;
    return ds;
  };
  const std::vector<hsize_t> start = {1, 2}, count = {4, 3};  // a box across both chunk rows
  int k = 0;
  for (const hid_t type : {H5T_IEEE_F32LE, H5T_IEEE_F32BE, H5T_IEEE_F64LE, H5T_STD_I32BE})
    for (const auto& [layout, deflate] : {std::pair{H5D_CHUNKED, true}, std::pair{H5D_CHUNKED, false},
                                          std::pair{H5D_CONTIGUOUS, false}, std::pair{H5D_COMPACT, false}}) {
      const H5Id ds = make("t" + std::to_string(k++), type, layout, deflate);
      SCOPED_TRACE(k);
      std::vector<float> f(12);
      std::vector<double> d(12);
      ReadCheckedBox(ds.get(), H5T_NATIVE_FLOAT, start, count, f.data(), kThrow);
      ReadCheckedBox(ds.get(), H5T_NATIVE_DOUBLE, start, count, d.data(), kThrow);
      for (std::size_t i = 0; i < 12; ++i) {
        double expected = values[(start[0] + i / 3) * 5 + start[1] + i % 3];
        if (type == H5T_STD_I32BE) expected = std::trunc(expected);  // HDF5 converts double -> int by truncation
        EXPECT_EQ(f[i], static_cast<float>(expected)) << i;
        EXPECT_EQ(d[i], expected) << i;
      }
      // What the read holds: the box in memory; for chunks, buffers beside it.
      const CheckedRead plan = PlanCheckedRead(ds.get(), H5T_NATIVE_FLOAT, start, count, kThrow);
      EXPECT_EQ(plan.box_bytes, 12u * 4u);
      if (layout != H5D_CHUNKED) EXPECT_EQ(plan.working_bytes, 0u);
      else EXPECT_GE(plan.working_bytes, 2u * 4u * 5u * H5Tget_size(type));  // two decoded chunks at least
    }
}

// The cases in which ReadBoxParallel returns false (and its callers used to
// read with H5Dread, through HDF5's pipeline and its fill values) are
// refusals of the checked read.
TEST_F(Hdf5Chunks, CheckedReadRefusesWhatWouldHaveFallenBackToHdf5) {
  const std::vector<hsize_t> dims = {8, 8}, chunk = {4, 8};
  const H5Id ds = Create("partial", H5T_IEEE_F32LE, dims, chunk, {1, true});
  std::vector<float> out(64);
  EXPECT_FALSE(ReadBoxParallel(ds.get(), H5T_NATIVE_FLOAT, {0, 0}, dims, out.data(), kThrow));
  EXPECT_EQ(Thrown([&] { ReadCheckedBox(ds.get(), H5T_NATIVE_FLOAT, {0, 0}, dims, out.data(), kThrow); }),
            "has 0 of 2 chunks written; the rest would read as the fill value");
  const std::vector<float> half(32, 1.5f);
  const hsize_t first[2] = {0, 0};
  // One chunk written through HDF5 (hyperslab of the first chunk).
  {
    const H5Id space(H5Dget_space(ds.get()), H5Sclose);
    const hsize_t count[2] = {4, 8};
    H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, first, nullptr, count, nullptr);
    const H5Id mem(H5Screate_simple(2, count, nullptr), H5Sclose);
    ASSERT_GE(H5Dwrite(ds.get(), H5T_NATIVE_FLOAT, mem.get(), space.get(), H5P_DEFAULT, half.data()), 0);
  }
  EXPECT_EQ(Thrown([&] { ReadCheckedBox(ds.get(), H5T_NATIVE_FLOAT, {0, 0}, dims, out.data(), kThrow); }),
            "has 1 of 2 chunks written; the rest would read as the fill value");
  // A contiguous dataset never written has no storage.
  const H5Id space(H5Screate_simple(2, dims.data(), nullptr), H5Sclose);
  const H5Id contiguous(H5Dcreate2(file_.get(), "unwritten", H5T_IEEE_F32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT,
                                   H5P_DEFAULT),
                        H5Dclose);
  EXPECT_EQ(Thrown([&] { ReadCheckedBox(contiguous.get(), H5T_NATIVE_FLOAT, {0, 0}, dims, out.data(), kThrow); }),
            "has shape [8, 8] but no data stored in the file (unwritten, or in an external file); it would read as "
            "the fill value");
  // A box beyond the extent.
  EXPECT_EQ(Thrown([&] { ReadCheckedBox(ds.get(), H5T_NATIVE_FLOAT, {6, 0}, {4, 8}, out.data(), kThrow); }),
            "has shape [8, 8], too small for the box from [6, 0] of [4, 8]");
}

// ---------------------------------------------------------------------------
// The truth file (common/io/truth_io.h), read through ReadCheckedBox

class TruthFile : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = (std::filesystem::temp_directory_path() / ("fc_truth_" + std::to_string(::getpid()) + ".h5")).string();
  }
  void TearDown() override { std::filesystem::remove(path_); }
  // A 4 x 3 truth of 2 grains, datasets chunked by rows of 2, shuffled and
  // deflated as lutgen scene writes them; `width` as the root attribute says.
  void Write(double width) {
    const H5Id file(H5Fcreate(path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    const H5Id scalar(H5Screate(H5S_SCALAR), H5Sclose);
    const H5Id text(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(text.get(), H5T_VARIABLE);
    const char* format = kTruthFormatName;
    const H5Id a(H5Acreate2(file.get(), "format", text.get(), scalar.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    H5Awrite(a.get(), text.get(), &format);
    for (const auto& [name, value] : {std::pair<const char*, double>{"format_version", 1}, {"width", width},
                                      {"height", 3}, {"grains", 2}}) {
      const H5Id n(H5Acreate2(file.get(), name, H5T_IEEE_F64LE, scalar.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
      H5Awrite(n.get(), H5T_NATIVE_DOUBLE, &value);
    }
    for (const char* name : {"theta_m_deg", "thickness_nm", "grain_id", "mask", "macro_height_um", "macro_tilt_deg",
                             "grain_theta_m_deg", "grain_thickness_nm"}) {
      const bool per_grain = std::string(name).rfind("grain_t", 0) == 0;
      const std::vector<hsize_t> dims = per_grain ? std::vector<hsize_t>{2} : std::vector<hsize_t>{3, 4};
      const std::vector<hsize_t> chunk = per_grain ? std::vector<hsize_t>{2} : std::vector<hsize_t>{2, 4};
      const H5Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
      const H5Id dcpl = ChunkedDatasetProperties(chunk, {1, true}, kThrow);
      const hid_t type = std::string(name) == "mask" ? H5T_STD_U8LE
                         : std::string(name) == "grain_id" ? H5T_STD_I32LE : H5T_IEEE_F32LE;
      const H5Id ds(H5Dcreate2(file.get(), name, type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose);
      std::vector<double> v(Count(dims));
      for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<double>(i + 1);
      H5Dwrite(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    }
  }
  std::string path_;
};

TEST_F(TruthFile, ReadsWhatWasWrittenAndRefusesSizesThatAreNotWholeNumbers) {
  Write(4);
  const SceneTruth t = ReadSceneTruthHdf5(path_);
  ASSERT_EQ(t.width, 4);
  ASSERT_EQ(t.height, 3);
  EXPECT_EQ(t.theta_m_deg, (std::vector<float>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12}));
  EXPECT_EQ(t.mask.back(), 12);
  EXPECT_EQ(t.grain_thickness_nm, (std::vector<float>{1, 2}));
  // Before: the width was cast to int from any double (undefined past int's range).
  Write(1e300);
  EXPECT_EQ(Thrown([&] { ReadSceneTruthHdf5(path_); }),
            path_ + ": root attribute `width` is 1e+300, expected a whole number within 1 .. 2147483647; "
                    "regenerate it with `lutgen scene`");
  Write(2.5);
  EXPECT_NE(Thrown([&] { ReadSceneTruthHdf5(path_); }).find("root attribute `width` is 2.5"), std::string::npos);
}

// The short chunk in a truth file: the truth was read with H5Dread,
// through HDF5 1.10's pipeline, which reads past a chunk that decodes short.
TEST_F(TruthFile, ChunkDecodingShortRefused) {
  Write(4);
  {
    const H5Id file(H5Fopen(path_.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    const H5Id ds(H5Dopen2(file.get(), "thickness_nm", H5P_DEFAULT), H5Dclose);
    // 10 zero bytes as one stored deflate block (RFC 1951 §3.2.4) in a zlib stream, Adler-32 0x000a0001.
    std::vector<std::uint8_t> zlib = {0x78, 0x01, 0x01, 10, 0, 0xf5, 0xff};
    zlib.insert(zlib.end(), 10, 0);
    zlib.insert(zlib.end(), {0x00, 0x0a, 0x00, 0x01});
    const hsize_t origin[2] = {2, 0};
    ASSERT_GE(H5Dwrite_chunk(ds.get(), H5P_DEFAULT, 0, origin, zlib.size(), zlib.data()), 0);
  }
  EXPECT_EQ(Thrown([&] { ReadSceneTruthHdf5(path_); }),
            path_ + ": dataset `thickness_nm`: the chunk at [2, 0] decodes to 10 bytes, expected 32 bytes; "
                    "regenerate it with `lutgen scene`");
}

TEST_F(TruthFile, MemoryLimitCountsEveryDataset) {
  Write(4);
  // 12 pixels: five float maps, the int32 grain ids and the uint8 mask; 2 grains of 2 floats.
  const std::uint64_t held = 12 * (5 * 4 + 4 + 1) + 2 * 2 * 4;
  EXPECT_NE(Thrown([&] { ReadSceneTruthHdf5(path_, ReadLimits{held}); })
                .find(path_ + ": the truth claims 4 x 3 pixels and 2 grains ("),
            std::string::npos);
  EXPECT_EQ(ReadSceneTruthHdf5(path_, ReadLimits{held + (1u << 20)}).width, 4);
}

}  // namespace
}  // namespace filmcolor
