// Tests for common/table_io (HDF5 table file) and common/atomic_file.
//
// Checked against: the written values themselves (round trips are bit-exact),
// index arithmetic over the documented axis order [nD0][nθ][nα][3] for
// sub-range reads, the documented chunk rule (read back with H5Pget_chunk),
// and broken files made here with the HDF5 C API: among them datasets that
// only HDF5's own filter pipeline would decode (other filters, other stored
// types with a short chunk, unwritten contiguous storage), and the memory
// limit against the bytes of the selected arrays.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <omp.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/table/table.h"
#include "common/io/read_limits.h"
#include "common/io/table_io.h"
#include "tests/hdf5_write_faults_util.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

// Closes an HDF5 handle made by a test when it goes out of scope.
class TestH5 {
 public:
  TestH5(hid_t id, herr_t (*closer)(hid_t)) : id_(id), closer_(closer) {}
  ~TestH5() {
    if (id_ >= 0) closer_(id_);
  }
  TestH5(const TestH5&) = delete;
  TestH5& operator=(const TestH5&) = delete;
  hid_t get() const { return id_; }

 private:
  hid_t id_;
  herr_t (*closer_)(hid_t);
};

// A fresh, empty folder per test, removed afterwards.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    static int counter = 0;
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("filmcolor_test_table_io_" + std::to_string(::getpid()) + "_" +
                                        std::to_string(counter++) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    // Nothing HDF5 opened (by the library or by the test) is left open, even after refusals.
    EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0);
    fs::remove_all(dir_);
  }

  std::string PathIn(const std::string& name) const { return (dir_ / name).string(); }
  // Writes `t` with deflate_level 0 (lutgen's default) as `name`; its path.
  std::string WriteUncompressed(const Table& t, const std::string& name) const {
    const std::string path = PathIn(name);
    TableWriteOptions options;
    options.deflate_level = 0;
    WriteTableHdf5(t, path, options);
    return path;
  }
  std::vector<std::string> FolderEntries() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_)) names.push_back(entry.path().filename().string());
    return names;
  }

  fs::path dir_;
};

// A table with seeded random contents on the grid 400:700:50 (7 wavelengths).
Table MakeRandomTable(std::size_t nD0, std::size_t nTheta, std::size_t nAlpha, bool with_reflectance,
                      unsigned seed = 12345) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> colour(-150.0f, 150.0f);
  std::uniform_real_distribution<double> real(0.0, 1.0);
  std::uniform_int_distribution<int> byte(0, 255);

  Table t;
  t.grid = WavelengthGrid::Make(400, 50, 700);
  // Ascending axes with irregular spacing.
  double v = 10.0;
  for (std::size_t i = 0; i < nD0; ++i) t.axes.d0_nm.push_back(v += 1 + 10 * real(rng));
  v = -40.0;
  const double theta_step = 60.0 / static_cast<double>(nTheta);  // ends below +32°: a tilt the reader accepts
  for (std::size_t i = 0; i < nTheta; ++i) t.axes.theta_m_deg.push_back(v += theta_step * (0.2 + real(rng)));
  v = 0.0;
  for (std::size_t i = 0; i < nAlpha; ++i) t.axes.roughness.push_back(i == 0 ? 0.0 : v += 0.5 + 3 * real(rng));

  const std::size_t nodes = t.axes.NodeCount();
  t.lab.resize(3 * nodes);
  t.xyz.resize(3 * nodes);
  t.valid.resize(nodes);
  t.flags.resize(nodes);
  for (float& x : t.lab) x = colour(rng);
  for (float& x : t.xyz) x = colour(rng);
  for (auto& x : t.flags) x = static_cast<std::uint8_t>(byte(rng) & (byte(rng) & 1 ? 0x80 : 0xff));
  for (std::size_t i = 0; i < nodes; ++i) t.valid[i] = (t.flags[i] & kNodeInvalidFlags) == 0;  // what /valid means
  if (with_reflectance) {
    t.reflectance.resize(t.axes.SpectrumCount() * t.grid.size());
    for (float& x : t.reflectance) x = static_cast<float>(real(rng));
  }

  t.film.id = "TiO2 (Devore 1951)";
  t.film.source_hash = "sha256:0123456789abcdef";
  t.substrate.id = "Ti (Johnson & Christy 1974)";
  t.substrate.source_hash = "sha256:fedcba9876543210";
  for (MaterialTable* m : {&t.film, &t.substrate}) {
    for (std::size_t i = 0; i < t.grid.size(); ++i) {
      m->wavelength_nm.push_back(t.grid.at(i));
      m->n.push_back(1 + 2 * real(rng));
      m->k.push_back(real(rng));
    }
  }

  t.facet_length_nm = 173.25 + real(rng);
  t.ambient_index = 1.000293;
  t.cutoff_deg = 17.0 + real(rng);
  t.white_xyz[0] = 95.047;
  t.white_xyz[1] = 100.0;
  t.white_xyz[2] = 108.883;

  t.text_attrs["model"] = "facet-lobe";
  t.text_attrs["illuminant"] = "D65";
  t.text_attrs["command_line"] = "lutgen table --d0 0:600:2 --theta-m -30:30:0.5 --out \"a b.h5\" " +
                                 std::string(3000, 'x');  // long, with quotes and spaces
  t.text_attrs["note_utf8"] = "θm ∈ [−30°, 30°], Δλ = 5 nm";
  t.text_attrs["empty"] = "";
  t.number_attrs["min_lightness"] = 2.5;
  t.number_attrs["negative_zero"] = -0.0;
  t.number_attrs["tiny"] = std::numeric_limits<double>::denorm_min();
  t.number_attrs["huge"] = 1.7976931348623157e308;
  t.number_attrs["third"] = 1.0 / 3.0;
  return t;
}

template <typename T>
std::vector<std::uint64_t> Bits(const std::vector<T>& values) {
  std::vector<std::uint64_t> bits(values.size(), 0);
  for (std::size_t i = 0; i < values.size(); ++i) std::memcpy(&bits[i], &values[i], sizeof(T));
  return bits;
}
std::uint64_t Bits(double value) {
  std::uint64_t bits = 0;
  std::memcpy(&bits, &value, sizeof value);
  return bits;
}

// Bit-exact comparison of everything a Table holds.
void ExpectTablesIdentical(const Table& expected, const Table& found) {
  EXPECT_EQ(Bits(expected.axes.d0_nm), Bits(found.axes.d0_nm));
  EXPECT_EQ(Bits(expected.axes.theta_m_deg), Bits(found.axes.theta_m_deg));
  EXPECT_EQ(Bits(expected.axes.roughness), Bits(found.axes.roughness));
  EXPECT_EQ(Bits(expected.grid.start_nm), Bits(found.grid.start_nm));
  EXPECT_EQ(Bits(expected.grid.step_nm), Bits(found.grid.step_nm));
  EXPECT_EQ(Bits(expected.grid.end_nm), Bits(found.grid.end_nm));
  EXPECT_EQ(Bits(expected.lab), Bits(found.lab));
  EXPECT_EQ(Bits(expected.xyz), Bits(found.xyz));
  EXPECT_EQ(expected.valid, found.valid);
  EXPECT_EQ(expected.flags, found.flags);
  EXPECT_EQ(Bits(expected.reflectance), Bits(found.reflectance));
  for (auto [e, f] : {std::pair{&expected.film, &found.film}, std::pair{&expected.substrate, &found.substrate}}) {
    EXPECT_EQ(e->id, f->id);
    EXPECT_EQ(e->source_hash, f->source_hash);
    EXPECT_EQ(Bits(e->wavelength_nm), Bits(f->wavelength_nm));
    EXPECT_EQ(Bits(e->n), Bits(f->n));
    EXPECT_EQ(Bits(e->k), Bits(f->k));
  }
  EXPECT_EQ(expected.text_attrs, found.text_attrs);
  ASSERT_EQ(expected.number_attrs.size(), found.number_attrs.size());
  for (const auto& [name, value] : expected.number_attrs) {
    ASSERT_EQ(found.number_attrs.count(name), 1u) << name;
    EXPECT_EQ(Bits(value), Bits(found.number_attrs.at(name))) << name;
  }
  EXPECT_EQ(Bits(expected.facet_length_nm), Bits(found.facet_length_nm));
  EXPECT_EQ(Bits(expected.ambient_index), Bits(found.ambient_index));
  EXPECT_EQ(Bits(expected.cutoff_deg), Bits(found.cutoff_deg));
  for (int c = 0; c < 3; ++c) EXPECT_EQ(Bits(expected.white_xyz[c]), Bits(found.white_xyz[c])) << c;
}

// The sub-table [d0_first, d0_last) × all θ × [alpha_first, alpha_last),
// computed by index arithmetic over the full arrays (the oracle for hyperslab reads).
Table ExpectedSubTable(const Table& full, std::size_t d0_first, std::size_t d0_last, std::size_t alpha_first,
                       std::size_t alpha_last) {
  Table sub = full;
  sub.axes.d0_nm.assign(full.axes.d0_nm.begin() + static_cast<std::ptrdiff_t>(d0_first),
                        full.axes.d0_nm.begin() + static_cast<std::ptrdiff_t>(d0_last));
  sub.axes.roughness.assign(full.axes.roughness.begin() + static_cast<std::ptrdiff_t>(alpha_first),
                            full.axes.roughness.begin() + static_cast<std::ptrdiff_t>(alpha_last));
  sub.lab.clear();
  sub.xyz.clear();
  sub.valid.clear();
  sub.flags.clear();
  sub.reflectance.clear();
  const std::size_t nLambda = full.grid.size();
  for (std::size_t i = d0_first; i < d0_last; ++i) {
    for (std::size_t j = 0; j < full.axes.nTheta(); ++j) {
      for (std::size_t a = alpha_first; a < alpha_last; ++a) {
        const std::size_t node = full.NodeIndex(i, j, a);
        for (int c = 0; c < 3; ++c) {
          sub.lab.push_back(full.lab[3 * node + c]);
          sub.xyz.push_back(full.xyz[3 * node + c]);
        }
        sub.valid.push_back(full.valid[node]);
        sub.flags.push_back(full.flags[node]);
      }
      if (!full.reflectance.empty())
        for (std::size_t l = 0; l < nLambda; ++l)
          sub.reflectance.push_back(full.reflectance[(i * full.axes.nTheta() + j) * nLambda + l]);
    }
  }
  return sub;
}

// Runs `action`, which must throw InputError, and returns its message.
std::string InputErrorMessage(const std::function<void()>& action) {
  try {
    action();
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << "message is not one line: " << message;
    return message;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got another exception: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return "";
}

void ExpectContains(const std::string& message, const std::vector<std::string>& parts) {
  for (const std::string& part : parts)
    EXPECT_NE(message.find(part), std::string::npos) << "message: " << message << "\nmissing: " << part;
}

// Chunk dimensions of a dataset in an existing file.
std::vector<hsize_t> ChunkDims(const std::string& path, const std::string& dataset_path) {
  TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  TestH5 dataset(H5Dopen2(file.get(), dataset_path.c_str(), H5P_DEFAULT), H5Dclose);
  TestH5 dcpl(H5Dget_create_plist(dataset.get()), H5Pclose);
  if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return {};
  hsize_t dims[8] = {};
  const int rank = H5Pget_chunk(dcpl.get(), 8, dims);
  return std::vector<hsize_t>(dims, dims + std::max(rank, 0));
}

// Filter ids of a dataset, in pipeline order.
std::vector<H5Z_filter_t> Filters(const std::string& path, const std::string& dataset_path) {
  TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  TestH5 dataset(H5Dopen2(file.get(), dataset_path.c_str(), H5P_DEFAULT), H5Dclose);
  TestH5 dcpl(H5Dget_create_plist(dataset.get()), H5Pclose);
  std::vector<H5Z_filter_t> ids;
  for (int i = 0; i < H5Pget_nfilters(dcpl.get()); ++i) {
    unsigned flags = 0;
    size_t n_values = 0;
    unsigned filter_config = 0;
    ids.push_back(H5Pget_filter2(dcpl.get(), static_cast<unsigned>(i), &flags, &n_values, nullptr, 0, nullptr,
                                 &filter_config));
  }
  return ids;
}

// ---------------------------------------------------------------------------
// Round trips and sub-range reads

using TableIoTest = TempDirTest;

TEST_F(TableIoTest, RoundTripIsBitExact) {
  Table t = MakeRandomTable(4, 5, 6, /*with_reflectance=*/true);
  // Special values survive too.
  t.lab[0] = std::numeric_limits<float>::quiet_NaN();
  t.lab[1] = std::numeric_limits<float>::infinity();
  t.lab[2] = -0.0f;
  t.xyz[5] = std::numeric_limits<float>::denorm_min();
  const std::string path = PathIn("table.h5");
  WriteTableHdf5(t, path, TableWriteOptions{});
  TableSelection everything;
  everything.read_reflectance = true;
  ExpectTablesIdentical(t, ReadTableHdf5(path, everything));
  // Only the final file is left in the folder.
  EXPECT_EQ(FolderEntries(), std::vector<std::string>{"table.h5"});
}

TEST_F(TableIoTest, RoundTripWithoutReflectanceOrCompression) {
  const Table t = MakeRandomTable(3, 2, 1, /*with_reflectance=*/false, 777);
  const std::string path = WriteUncompressed(t, "plain.h5");
  TableSelection sel;
  sel.read_reflectance = true;  // none stored: comes back empty
  const Table back = ReadTableHdf5(path, sel);
  ExpectTablesIdentical(t, back);
  EXPECT_TRUE(back.reflectance.empty());
  EXPECT_TRUE(Filters(path, "/lab").empty());
}

TEST_F(TableIoTest, ReflectanceIsSkippedUnlessRequested) {
  const Table t = MakeRandomTable(2, 3, 2, /*with_reflectance=*/true);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  EXPECT_TRUE(ReadTableHdf5(path).reflectance.empty());
}

TEST_F(TableIoTest, ReadsD0SubRange) {
  const Table t = MakeRandomTable(5, 4, 3, /*with_reflectance=*/true);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  TableSelection sel;
  sel.d0_range = {{1, 4}};
  sel.read_reflectance = true;
  ExpectTablesIdentical(ExpectedSubTable(t, 1, 4, 0, 3), ReadTableHdf5(path, sel));
  // A single D0 slice.
  sel.d0_range = {{4, 5}};
  ExpectTablesIdentical(ExpectedSubTable(t, 4, 5, 0, 3), ReadTableHdf5(path, sel));
}

TEST_F(TableIoTest, ReadsAlphaSubRange) {
  const Table t = MakeRandomTable(3, 4, 7, /*with_reflectance=*/true);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  TableSelection sel;
  sel.alpha_range = {{2, 5}};
  sel.read_reflectance = true;
  ExpectTablesIdentical(ExpectedSubTable(t, 0, 3, 2, 5), ReadTableHdf5(path, sel));
}

// lutgen's default (--deflate 0): the node arrays are contiguous, not
// chunked, and a D0 and α window still reads exactly its nodes.
TEST_F(TableIoTest, UncompressedNodeArraysAreContiguousAndReadByWindow) {
  const Table t = MakeRandomTable(5, 4, 7, /*with_reflectance=*/true, 4242);
  const std::string path = WriteUncompressed(t, "plain.h5");
  for (const char* name : {"/lab", "/xyz", "/valid", "/flags", "/reflectance"}) {
    EXPECT_TRUE(ChunkDims(path, name).empty()) << name;
    EXPECT_TRUE(Filters(path, name).empty()) << name;
  }
  TableSelection sel;
  sel.d0_range = {{1, 4}};
  sel.alpha_range = {{2, 6}};
  sel.read_reflectance = true;
  ExpectTablesIdentical(ExpectedSubTable(t, 1, 4, 2, 6), ReadTableHdf5(path, sel));
}

TEST_F(TableIoTest, ReadsD0AndAlphaWindowWithoutXyz) {
  // nθ = 1500 makes the α chunk shorter than the α axis (cα = 3 of 8), so the
  // window cuts through chunks.
  const Table t = MakeRandomTable(3, 1500, 8, /*with_reflectance=*/false);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  TableSelection sel;
  sel.d0_range = {{1, 3}};
  sel.alpha_range = {{2, 7}};
  sel.read_xyz = false;
  Table expected = ExpectedSubTable(t, 1, 3, 2, 7);
  expected.xyz.clear();
  ExpectTablesIdentical(expected, ReadTableHdf5(path, sel));
}

TEST_F(TableIoTest, ReadTableAxesReturnsTheAxes) {
  const Table t = MakeRandomTable(4, 3, 5, /*with_reflectance=*/false);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  const TableAxes axes = ReadTableAxes(path);
  EXPECT_EQ(Bits(t.axes.d0_nm), Bits(axes.d0_nm));
  EXPECT_EQ(Bits(t.axes.theta_m_deg), Bits(axes.theta_m_deg));
  EXPECT_EQ(Bits(t.axes.roughness), Bits(axes.roughness));
}

TEST_F(TableIoTest, RejectsEmptyOrOutOfRangeSelection) {
  const Table t = MakeRandomTable(4, 3, 5, /*with_reflectance=*/false);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  TableSelection sel;
  sel.d0_range = {{2, 5}};
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path, sel); }),
                 {path, "D0 index range [2, 5)", "4 D0 values"});
  sel.d0_range = {{2, 2}};
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path, sel); }), {"D0 index range [2, 2) is empty"});
  sel.d0_range.reset();
  sel.alpha_range = {{0, 6}};
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path, sel); }), {"alpha index range [0, 6)", "5 alpha"});
}

// ---------------------------------------------------------------------------
// Chunk layout and filters

TEST(AlphaChunkLength, FollowsTheDocumentedRule) {
  // longest = min(nα, max(1, 65536 / (nθ · bytes per node))), then balanced:
  // ceil(nα / ceil(nα / longest)).
  EXPECT_EQ(AlphaChunkLength(5, 6, 12), 6u);        // whole α axis fits
  EXPECT_EQ(AlphaChunkLength(1000, 20, 12), 5u);    // 65536 / 12000 = 5
  EXPECT_EQ(AlphaChunkLength(1500, 8, 12), 3u);     // 65536 / 18000 = 3
  EXPECT_EQ(AlphaChunkLength(10000, 8, 12), 1u);    // a row alone exceeds the target
  EXPECT_EQ(AlphaChunkLength(1000, 100, 1), 50u);   // uint8 masks: 65 → 2 chunks of 50
  EXPECT_EQ(AlphaChunkLength(1, 100000, 12), 5264u);  // 5461 → 19 chunks
  EXPECT_EQ(AlphaChunkLength(215, 40, 12), 20u);     // 25 → 2 chunks of 20
}

TEST_F(TableIoTest, NodeArraysAreChunkedByD0Slice) {
  const std::size_t nD0 = 2, nTheta = 1000, nAlpha = 8;
  const Table t = MakeRandomTable(nD0, nTheta, nAlpha, /*with_reflectance=*/true);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  const hsize_t colour_alpha = 4;  // 65536 / (1000 · 12) = 5 → 2 balanced chunks of 4
  EXPECT_EQ(ChunkDims(path, "/lab"), (std::vector<hsize_t>{1, nTheta, colour_alpha, 3}));
  EXPECT_EQ(ChunkDims(path, "/xyz"), (std::vector<hsize_t>{1, nTheta, colour_alpha, 3}));
  EXPECT_EQ(ChunkDims(path, "/valid"), (std::vector<hsize_t>{1, nTheta, nAlpha}));  // 65 ≥ 8
  EXPECT_EQ(ChunkDims(path, "/flags"), (std::vector<hsize_t>{1, nTheta, nAlpha}));
  // 7 wavelengths · 4 bytes: all θ fit in 64 KiB
  EXPECT_EQ(ChunkDims(path, "/reflectance"), (std::vector<hsize_t>{1, nTheta, 7}));
  // Default options: shuffle, then deflate.
  EXPECT_EQ(Filters(path, "/lab"), (std::vector<H5Z_filter_t>{H5Z_FILTER_SHUFFLE, H5Z_FILTER_DEFLATE}));
}

TEST_F(TableIoTest, SmallTableChunkHoldsTheWholeD0Slice) {
  const Table t = MakeRandomTable(4, 5, 6, /*with_reflectance=*/false);
  const std::string path = PathIn("t.h5");
  TableWriteOptions options;
  options.shuffle = false;
  options.deflate_level = 6;
  WriteTableHdf5(t, path, options);
  EXPECT_EQ(ChunkDims(path, "/lab"), (std::vector<hsize_t>{1, 5, 6, 3}));
  EXPECT_EQ(Filters(path, "/lab"), (std::vector<H5Z_filter_t>{H5Z_FILTER_DEFLATE}));
}

TEST_F(TableIoTest, RejectsDeflateLevelOutOfRange) {
  const Table t = MakeRandomTable(1, 1, 1, false);
  TableWriteOptions options;
  options.deflate_level = 10;
  ExpectContains(InputErrorMessage([&] { WriteTableHdf5(t, PathIn("t.h5"), options); }), {"deflate level", "10"});
  EXPECT_TRUE(FolderEntries().empty());
}

// ---------------------------------------------------------------------------
// Refusal of bad files

class TableRefusalTest : public TempDirTest {
 protected:
  // Writes a good table and returns its path.
  std::string WriteGoodTable() {
    table_ = MakeRandomTable(3, 4, 5, /*with_reflectance=*/false);
    const std::string path = PathIn("table.h5");
    WriteTableHdf5(table_, path);
    return path;
  }
  Table table_;
};

TEST_F(TableRefusalTest, MissingFile) {
  const std::string path = PathIn("no_such_table.h5");
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path); }),
                 {path + ": not a filmcolor table (cannot open as HDF5", "does not exist"});
  ExpectContains(InputErrorMessage([&] { ReadTableAxes(path); }), {path, "does not exist"});
}

TEST_F(TableRefusalTest, NotAnHdf5File) {
  const std::string path = PathIn("table.h5");
  std::ofstream(path) << "D0_nm,theta_m_deg,L,a,b\n100,0,50,1,2\n";
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path); }),
                 {path + ": not a filmcolor table (cannot open as HDF5"});
  ExpectContains(InputErrorMessage([&] { ReadTableAxes(path); }), {"not a filmcolor table"});
}

TEST_F(TableRefusalTest, Hdf5FileWithoutFormat) {
  const std::string path = PathIn("other.h5");
  {
    TestH5 file(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    const hsize_t dims[1] = {3};
    TestH5 space(H5Screate_simple(1, dims, nullptr), H5Sclose);
    TestH5 dataset(H5Dcreate2(file.get(), "lab", H5T_IEEE_F32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT,
                              H5P_DEFAULT),
                   H5Dclose);
    ASSERT_GE(dataset.get(), 0);
  }
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path); }),
                 {path, "not a filmcolor table (no `format` attribute)", "regenerate the table with `lutgen table`"});
}

TEST_F(TableRefusalTest, WrongFormatName) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Adelete(file.get(), "format"), 0);
    TestH5 type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), 12);
    TestH5 space(H5Screate(H5S_SCALAR), H5Sclose);
    TestH5 attr(H5Acreate2(file.get(), "format", type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    const char text[12] = "result-maps";  // fixed-length string this time
    ASSERT_GE(H5Awrite(attr.get(), type.get(), text), 0);
  }
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path); }),
                 {path, "format is 'result-maps', expected 'filmcolor-table'", "regenerate"});
}

TEST_F(TableRefusalTest, NewerFormatVersion) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    TestH5 attr(H5Aopen(file.get(), "format_version", H5P_DEFAULT), H5Aclose);
    const int version = 2;
    ASSERT_GE(H5Awrite(attr.get(), H5T_NATIVE_INT, &version), 0);
  }
  const std::string expected = path +
                               ": written by a newer filmcolor (format_version 2 > 1); regenerate it with this "
                               "version's `lutgen table` or upgrade";
  EXPECT_EQ(InputErrorMessage([&] { ReadTableHdf5(path); }), expected);
  EXPECT_EQ(InputErrorMessage([&] { ReadTableAxes(path); }), expected);
}

TEST_F(TableRefusalTest, MissingLab) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "/lab", H5P_DEFAULT), 0);
  }
  EXPECT_EQ(InputErrorMessage([&] { ReadTableHdf5(path); }),
            path + ": missing dataset `/lab`; regenerate the table with `lutgen table`");
  // The axes alone are still readable.
  EXPECT_EQ(ReadTableAxes(path).nAlpha(), 5u);
}

TEST_F(TableRefusalTest, LabOfWrongShape) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "/lab", H5P_DEFAULT), 0);
    const hsize_t dims[4] = {3, 4, 6, 3};  // one α too many
    TestH5 space(H5Screate_simple(4, dims, nullptr), H5Sclose);
    TestH5 dataset(H5Dcreate2(file.get(), "lab", H5T_IEEE_F32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT,
                              H5P_DEFAULT),
                   H5Dclose);
    ASSERT_GE(dataset.get(), 0);
  }
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path); }),
                 {path, "dataset `/lab` has shape [3, 4, 6, 3], expected [3, 4, 5, 3]", "regenerate"});
}

TEST_F(TableRefusalTest, MissingAxesGroup) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "/axes", H5P_DEFAULT), 0);
  }
  ExpectContains(InputErrorMessage([&] { ReadTableAxes(path); }),
                 {path, "missing dataset `/axes/D0_nm`", "regenerate the table with `lutgen table`"});
}

TEST_F(TableRefusalTest, MissingRequiredAttribute) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Adelete(file.get(), "facet_length_nm"), 0);
  }
  EXPECT_EQ(InputErrorMessage([&] { ReadTableHdf5(path); }),
            path + ": missing root attribute `facet_length_nm`; regenerate the table with `lutgen table`");
}

TEST_F(TableRefusalTest, DescendingAxis) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    TestH5 dataset(H5Dopen2(file.get(), "/axes/roughness", H5P_DEFAULT), H5Dclose);
    const double roughness[5] = {0, 2, 1, 3, 4};
    ASSERT_GE(H5Dwrite(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, roughness), 0);
  }
  ExpectContains(InputErrorMessage([&] { ReadTableAxes(path); }),
                 {path, "axis `/axes/roughness` is not strictly ascending at index 2 (2 then 1)"});
}

// A file that lies about itself: every field the solver computes
// with is checked, and the refusal names the file and the field.
class LyingTableTest : public TableRefusalTest {
 protected:
  void SetRootDouble(const std::string& path, const std::string& name, const std::vector<double>& values) {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    TestH5 attr(H5Aopen(file.get(), name.c_str(), H5P_DEFAULT), H5Aclose);
    ASSERT_GE(H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, values.data()), 0);
  }
  template <typename T>
  void Overwrite(const std::string& path, const std::string& dataset_path, hid_t type, const std::vector<T>& values) {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    TestH5 dataset(H5Dopen2(file.get(), dataset_path.c_str(), H5P_DEFAULT), H5Dclose);
    ASSERT_GE(H5Dwrite(dataset.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0);
  }
  // Replaces `dataset_path` by a chunked dataset of `dims` that has no chunk written.
  void ReplaceByUnwritten(const std::string& path, const std::string& dataset_path, hid_t type,
                          const std::vector<hsize_t>& dims) {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), dataset_path.c_str(), H5P_DEFAULT), 0);
    TestH5 space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
    TestH5 dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    std::vector<hsize_t> chunk(dims.size(), 1);
    chunk.back() = dims.back();
    ASSERT_GE(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), 0);
    TestH5 dataset(H5Dcreate2(file.get(), dataset_path.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(),
                              H5P_DEFAULT),
                   H5Dclose);
    ASSERT_GE(dataset.get(), 0);
  }
  std::string Refusal(const std::string& path) { return InputErrorMessage([&] { ReadTableHdf5(path); }); }
};

TEST_F(LyingTableTest, SolverAttributesOutsideTheirPhysics) {
  const struct {
    const char* name;
    std::vector<double> values;
    const char* says;
  } cases[] = {{"facet_length_nm", {NAN}, "root attribute `facet_length_nm` is nan"},
               {"facet_length_nm", {1e308}, "expected a facet length L within 0 .. 1e6 nm"},
               {"ambient_index", {0.5}, "root attribute `ambient_index` is 0.5"},
               {"cutoff_deg", {120}, "root attribute `cutoff_deg` is 120"},
               {"white_xyz", {95.047, -100, 108.883}, "root attribute `white_xyz[1]` is -100"},
               {"white_xyz", {0, 100, 108.883}, "expected a positive, finite white point"}};
  for (const auto& c : cases) {
    const std::string path = WriteGoodTable();
    SetRootDouble(path, c.name, c.values);
    ExpectContains(Refusal(path), {path, c.says, "regenerate the table"});
  }
}

TEST_F(LyingTableTest, AxesOutsideTheirPhysics) {
  std::string path = WriteGoodTable();
  Overwrite<double>(path, "/axes/theta_m_deg", H5T_NATIVE_DOUBLE, {-150, -10, 10, 150});
  ExpectContains(InputErrorMessage([&] { ReadTableAxes(path); }),
                 {path, "axis `/axes/theta_m_deg` spans -150 .. 150, expected tilts within -89 .. 89 deg"});
  path = WriteGoodTable();
  Overwrite<double>(path, "/axes/D0_nm", H5T_NATIVE_DOUBLE, {-884, 1, 2});
  ExpectContains(Refusal(path), {path, "axis `/axes/D0_nm` spans -884 .. 2"});
}

TEST_F(LyingTableTest, ValidDisagreeingWithFlagsAndNonFiniteColours) {
  std::string path = WriteGoodTable();
  std::vector<std::uint8_t> valid = table_.valid;
  std::size_t flipped = 0;
  while (table_.flags[flipped] & kNodeInvalidFlags) ++flipped;  // the first valid node
  valid[flipped] = 0;
  Overwrite(path, "/valid", H5T_NATIVE_UINT8, valid);
  ExpectContains(Refusal(path), {path, "`/valid` and `/flags` disagree at node " + std::to_string(flipped)});

  path = WriteGoodTable();
  std::vector<float> lab = table_.lab;
  lab[3 * flipped + 1] = NAN;
  Overwrite(path, "/lab", H5T_NATIVE_FLOAT, lab);
  ExpectContains(Refusal(path), {path, "valid node " + std::to_string(flipped) + " has a non-finite colour"});
}

TEST_F(LyingTableTest, UnwrittenChunksAndImpossibleNodeCounts) {
  std::string path = WriteGoodTable();
  ReplaceByUnwritten(path, "/lab", H5T_IEEE_F32LE, {3, 4, 5, 3});
  ExpectContains(Refusal(path), {path, "dataset `/lab` has 0 of 60 chunks written; the rest would read as zeros"});
  // Axes of 2^22 x 2^21 x 2^21 nodes: 2^64 nodes, which wraps a 64-bit count to 0.
  path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    for (const auto& [axis, n] : {std::pair<const char*, hsize_t>{"/axes/D0_nm", hsize_t{1} << 22},
                                  {"/axes/theta_m_deg", hsize_t{1} << 21}, {"/axes/roughness", hsize_t{1} << 21}}) {
      ASSERT_GE(H5Ldelete(file.get(), axis, H5P_DEFAULT), 0);
      std::vector<double> values(n);
      for (hsize_t i = 0; i < n; ++i) values[i] = 1e-5 * static_cast<double>(i);
      TestH5 space(H5Screate_simple(1, &n, nullptr), H5Sclose);
      TestH5 dataset(H5Dcreate2(file.get(), axis, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT,
                                H5P_DEFAULT),
                     H5Dclose);
      ASSERT_GE(H5Dwrite(dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0);
    }
  }
  ExpectContains(Refusal(path), {path, "the axes give 4194304 x 2097152 x 2097152 nodes, more than the 4294967295"});
}

// Found by fuzz_table_file (tests/fuzz): an axis whose shape was patched to
// 2^39 + 3 values made the reader allocate what the file claimed
// (std::bad_alloc).  Every dataset is now checked against what its file can
// hold (deflate's 1032:1 at most) before anything is allocated; here an
// unwritten contiguous axis of 2^27 values (1 GiB) in a file of a few KB.
TEST_F(LyingTableTest, DatasetsClaimingMoreThanTheFileHolds) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "/axes/roughness", H5P_DEFAULT), 0);
    const hsize_t n = hsize_t{1} << 27;
    TestH5 space(H5Screate_simple(1, &n, nullptr), H5Sclose);
    TestH5 dataset(H5Dcreate2(file.get(), "/axes/roughness", H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT,
                              H5P_DEFAULT),
                   H5Dclose);
    ASSERT_GE(dataset.get(), 0);
  }
  ASSERT_LT(std::filesystem::file_size(path), std::uintmax_t{1} << 20);
  ExpectContains(InputErrorMessage([&] { ReadTableAxes(path); }),
                 {path, "dataset `/axes/roughness` claims [134217728] elements, more than its", "-byte file can hold"});
}

// Found by fuzz_table_file (tests/fuzz): a /lab whose chunk shape claimed far
// more than the dataset (here 1 x 4 x 5 x 3 floats in chunks of 1 GiB, each
// stored as a 20-byte zlib stream) made the chunk reader allocate two
// chunk-sized buffers per thread before decoding (a timeout under ASan).
// Each chunk's stored size now bounds its decoded size first.
TEST_F(LyingTableTest, ChunksClaimingMoreThanTheyStore) {
  const std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "/lab", H5P_DEFAULT), 0);
    const hsize_t dims[4] = {3, 4, 5, 3}, unlimited[4] = {H5S_UNLIMITED, H5S_UNLIMITED, H5S_UNLIMITED, H5S_UNLIMITED};
    const hsize_t chunk[4] = {1, 1024, 1024, 255};  // 1 GiB of float32
    TestH5 space(H5Screate_simple(4, dims, unlimited), H5Sclose);
    TestH5 dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    ASSERT_GE(H5Pset_chunk(dcpl.get(), 4, chunk), 0);
    ASSERT_GE(H5Pset_deflate(dcpl.get(), 1), 0);
    TestH5 lab(H5Dcreate2(file.get(), "/lab", H5T_IEEE_F32LE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
               H5Dclose);
    ASSERT_GE(lab.get(), 0);
    // 10 zero bytes as one stored deflate block (RFC 1951 §3.2.4) in a zlib stream, Adler-32 0x000a0001.
    std::vector<std::uint8_t> zlib = {0x78, 0x01, 0x01, 10, 0, 0xf5, 0xff};
    zlib.insert(zlib.end(), 10, 0);
    zlib.insert(zlib.end(), {0x00, 0x0a, 0x00, 0x01});
    for (hsize_t d0 = 0; d0 < dims[0]; ++d0) {
      const hsize_t origin[4] = {d0, 0, 0, 0};
      ASSERT_GE(H5Dwrite_chunk(lab.get(), H5P_DEFAULT, 0, origin, zlib.size(), zlib.data()), 0);
    }
  }
  ExpectContains(Refusal(path), {path, "dataset `/lab`: the chunk at [0, 0, 0, 0] stores 21 bytes, which cannot "
                                 "decode to its 1069547520 bytes"});
}

// Replaces /lab of the good table by a chunked dataset of `file_type`,
// chunks [1, 4, 5, 3] (one per D0), through `set_filters`, holding `lab`.
void ReplaceLab(const std::string& path, hid_t file_type, const std::function<herr_t(hid_t)>& set_filters,
                const std::vector<float>& lab) {
  TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
  ASSERT_GE(H5Ldelete(file.get(), "/lab", H5P_DEFAULT), 0);
  const hsize_t dims[4] = {3, 4, 5, 3}, chunk[4] = {1, 4, 5, 3};
  TestH5 space(H5Screate_simple(4, dims, nullptr), H5Sclose);
  TestH5 dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  ASSERT_GE(H5Pset_chunk(dcpl.get(), 4, chunk), 0);
  ASSERT_GE(set_filters(dcpl.get()), 0);
  TestH5 dataset(H5Dcreate2(file.get(), "/lab", file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                 H5Dclose);
  ASSERT_GE(H5Dwrite(dataset.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, lab.data()), 0);
}

// A /lab chunk whose deflate stream decodes to 10 bytes made HDF5
// 1.10.8 read past its buffer (ASan: heap over-read; Release: exit 0 with
// garbage).  Float32 chunks were already decoded and checked by our own
// reader; a /lab stored as float64 or big-endian float32 still went through
// HDF5's pipeline (H5Dread converting the type).  Every stored type is now
// decoded by ReadCheckedBox and converted afterwards; sound ones read back
// the same colours.
TEST_F(LyingTableTest, LabChunkDecodingShortRefusedWhateverItsStoredType) {
  const auto shuffle_deflate = [](hid_t dcpl) { return H5Pset_shuffle(dcpl) < 0 ? -1 : H5Pset_deflate(dcpl, 1); };
  for (const auto& [type, bytes] :
       {std::pair<hid_t, int>{H5T_IEEE_F32LE, 4}, {H5T_IEEE_F64LE, 8}, {H5T_IEEE_F32BE, 4}}) {
    SCOPED_TRACE(bytes);
    std::string path = WriteGoodTable();
    ReplaceLab(path, type, shuffle_deflate, table_.lab);
    EXPECT_EQ(Bits(ReadTableHdf5(path).lab), Bits(table_.lab));  // float -> file type -> float is exact
    // 10 zero bytes as one stored deflate block (RFC 1951 §3.2.4) in a zlib stream, Adler-32 0x000a0001.
    std::vector<std::uint8_t> zlib = {0x78, 0x01, 0x01, 10, 0, 0xf5, 0xff};
    zlib.insert(zlib.end(), 10, 0);
    zlib.insert(zlib.end(), {0x00, 0x0a, 0x00, 0x01});
    {
      TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
      TestH5 lab(H5Dopen2(file.get(), "/lab", H5P_DEFAULT), H5Dclose);
      const hsize_t origin[4] = {1, 0, 0, 0};
      ASSERT_GE(H5Dwrite_chunk(lab.get(), H5P_DEFAULT, 0, origin, zlib.size(), zlib.data()), 0);
    }
    ExpectContains(Refusal(path), {path + ": dataset `/lab`: the chunk at [1, 0, 0, 0] decodes to 10 bytes, expected " +
                                       std::to_string(60 * bytes) + " bytes; regenerate the table"});
  }
}

// Any other filter is refused before reading (before, HDF5's own
// pipeline decoded it: fletcher32, scaleoffset, nbit and szip all run inside
// the library that reads past a short chunk), and so is a pipeline in another
// order than shuffle, then deflate.
TEST_F(LyingTableTest, FiltersOtherThanShuffleAndDeflateRefused) {
  std::string path = WriteGoodTable();
  ReplaceLab(path, H5T_IEEE_F32LE, [](hid_t dcpl) { return H5Pset_fletcher32(dcpl); }, table_.lab);
  EXPECT_EQ(Refusal(path), path + ": dataset `/lab`: uses filter fletcher32 (id 3); expected deflate and shuffle; "
                                  "regenerate the table with `lutgen table`");
  path = WriteGoodTable();
  ReplaceLab(path, H5T_IEEE_F32LE, [](hid_t dcpl) { return H5Pset_scaleoffset(dcpl, H5Z_SO_FLOAT_DSCALE, 3); },
             table_.lab);
  ExpectContains(Refusal(path), {path, "dataset `/lab`: uses filter scaleoffset (id 6); expected deflate and shuffle"});
  path = WriteGoodTable();
  ReplaceLab(path, H5T_IEEE_F32LE, [](hid_t dcpl) { return H5Pset_deflate(dcpl, 1) < 0 ? -1 : H5Pset_shuffle(dcpl); },
             table_.lab);
  ExpectContains(Refusal(path), {path, "dataset `/lab`: uses filter shuffle (id 2) after deflate"});
  // Deflate alone, and no filter at all, are what lutgen writes: read back exactly.
  const std::vector<std::function<herr_t(hid_t)>> lutgen_filters = {[](hid_t dcpl) { return H5Pset_deflate(dcpl, 9); },
                                                                     [](hid_t) { return herr_t{0}; }};
  for (const auto& filters : lutgen_filters) {
    path = WriteGoodTable();
    ReplaceLab(path, H5T_IEEE_F32LE, filters, table_.lab);
    EXPECT_EQ(Bits(ReadTableHdf5(path).lab), Bits(table_.lab));
  }
}

// A contiguous /lab that was never written has no storage, and
// HDF5 reads it as fill values: the table was accepted with every colour 0.
// Compact storage (the data inside the object header) reads as written.
TEST_F(LyingTableTest, ContiguousDataNotStoredInTheFileRefused) {
  std::string path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "/lab", H5P_DEFAULT), 0);
    const hsize_t dims[4] = {3, 4, 5, 3};
    TestH5 space(H5Screate_simple(4, dims, nullptr), H5Sclose);
    TestH5 lab(H5Dcreate2(file.get(), "/lab", H5T_IEEE_F32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
               H5Dclose);
    ASSERT_GE(lab.get(), 0);
  }
  EXPECT_EQ(Refusal(path), path + ": dataset `/lab`: has shape [3, 4, 5, 3] but no data stored in the file "
                                  "(unwritten, or in an external file); it would read as the fill value; regenerate "
                                  "the table with `lutgen table`");
  path = WriteGoodTable();
  {
    TestH5 file(H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Ldelete(file.get(), "/valid", H5P_DEFAULT), 0);
    const hsize_t dims[3] = {3, 4, 5};
    TestH5 space(H5Screate_simple(3, dims, nullptr), H5Sclose);
    TestH5 dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    ASSERT_GE(H5Pset_layout(dcpl.get(), H5D_COMPACT), 0);
    TestH5 valid(H5Dcreate2(file.get(), "/valid", H5T_STD_U8LE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                 H5Dclose);
    ASSERT_GE(H5Dwrite(valid.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, table_.valid.data()), 0);
  }
  EXPECT_EQ(ReadTableHdf5(path).valid, table_.valid);
}

// The memory limit counts the selected arrays (and the materials), not the
// whole table, with one read's working buffers beside them (one thread here,
// so that they do not depend on the machine).  4 x 300 x 20 nodes: L*a*b* and
// XYZ 12 bytes per node, valid and flags 1 each, 7 wavelengths of materials
// held twice (rows and columns).
TEST_F(TableIoTest, MemoryLimitCountsTheSelectedArrays) {
  const Table t = MakeRandomTable(4, 300, 20, /*with_reflectance=*/false);
  const std::string path = PathIn("t.h5");
  WriteTableHdf5(t, path);
  const std::uint64_t materials = 2 * 2 * 7 * 3 * sizeof(double);
  const std::uint64_t whole = 24000 * (12 + 12 + 1 + 1) + materials;
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  ExpectContains(InputErrorMessage([&] { ReadTableHdf5(path, {}, ReadLimits{whole - 1}); }),
                 {path + ": the table claims 4 x 300 x 20 nodes (",
                  "above the memory limit " + ByteCountText(whole - 1)});
  TableSelection slice;
  slice.d0_range = {{2, 3}};
  slice.read_xyz = false;
  Table expected = ExpectedSubTable(t, 2, 3, 0, 20);
  expected.xyz.clear();
  ExpectTablesIdentical(expected, ReadTableHdf5(path, slice, ReadLimits{whole - 1}));
  ExpectTablesIdentical(t, ReadTableHdf5(path, {}, ReadLimits{2 * whole}));
  omp_set_num_threads(threads);
  // The axes too, and through Hdf5TableFile: D0 (32 bytes) fits, θm does not.
  const std::string axes = "dataset `/axes/theta_m_deg` claims [300] elements (";
  ExpectContains(InputErrorMessage([&] { ReadTableAxes(path, ReadLimits{100}); }),
                 {path + ": " + axes, "above the memory limit 100 bytes"});
  ExpectContains(InputErrorMessage([&] { Hdf5TableFile(path, ReadLimits{100}).Axes(); }), {path + ": " + axes});
  EXPECT_EQ(Hdf5TableFile(path, ReadLimits{4096}).Axes().nTheta(), 300u);
}

TEST_F(LyingTableTest, ImpossibleMaterials) {
  for (const auto& [n, k, says] : {std::tuple<double, double, const char*>{1.5, -0.1, "k -0.1"},
                                   {0.0, 0.1, "n 0, k 0.1"}, {-2.0, 0.0, "n -2"}}) {
    const std::string path = WriteGoodTable();
    std::vector<double> rows;
    for (std::size_t i = 0; i < table_.film.wavelength_nm.size(); ++i)
      rows.insert(rows.end(), {table_.film.wavelength_nm[i], i == 1 ? n : table_.film.n[i], i == 1 ? k : table_.film.k[i]});
    Overwrite(path, "/materials/film", H5T_NATIVE_DOUBLE, rows);
    ExpectContains(Refusal(path), {path, "dataset `/materials/film` row 1 is", says, "expected a finite wavelength, n > 0 "
                                   "and k >= 0"});
  }
}

// ---------------------------------------------------------------------------
// Atomic output

using AtomicOutputTest = TempDirTest;

TEST_F(AtomicOutputTest, MissingFolderThrowsNamingOptionAndFolder) {
  const std::string folder = PathIn("no_such_folder");
  const std::string message = InputErrorMessage([&] { AtomicOutput out(folder + "/table.h5", "--out"); });
  ExpectContains(message, {"--out", "output folder '" + folder + "' does not exist"});
  // The table writer reports the same.
  const Table t = MakeRandomTable(1, 1, 1, false);
  // The library names the file, not a flag (lutgen adds "--out").
  ExpectContains(InputErrorMessage([&] { WriteTableHdf5(t, folder + "/table.h5"); }), {"table file", folder});
}

TEST_F(AtomicOutputTest, TempPathIsBesideTheFinalPath) {
  const std::string final_path = PathIn("table.h5");
  AtomicOutput first(final_path, "--out");
  AtomicOutput second(final_path, "--out");
  const std::string prefix = final_path + ".tmp." + std::to_string(::getpid()) + ".";
  EXPECT_EQ(first.temp_path().rfind(prefix, 0), 0u) << first.temp_path();
  EXPECT_EQ(second.temp_path().rfind(prefix, 0), 0u) << second.temp_path();
  EXPECT_NE(first.temp_path(), second.temp_path());
  EXPECT_EQ(first.final_path(), final_path);
}

TEST_F(AtomicOutputTest, InterruptingSignalsRemoveTheTemporariesAndStillEndTheProcess) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    const std::string final_path = PathIn("table.h5");
    std::ofstream(final_path) << "the earlier table";
    const auto interrupted_write = [&] {
      AtomicOutput first(final_path, "--out");
      AtomicOutput second(PathIn("result.h5"), "--out");
      std::ofstream(first.temp_path()) << "half a table";
      std::ofstream(second.temp_path()) << "half a result";
      ::raise(sig);  // as a user's Ctrl-C or a scheduler's kill would
    };
    EXPECT_EXIT(interrupted_write(), ::testing::KilledBySignal(sig), "");
    // Only the earlier table remains: no temporary, nothing new under a final name.
    EXPECT_EQ(FolderEntries(), (std::vector<std::string>{"table.h5"})) << sig;
    std::ifstream in(final_path);
    std::string text;
    std::getline(in, text);
    EXPECT_EQ(text, "the earlier table");
  }
}

// A process id that no longer exists: a child's, after it exited and was reaped.
long DeadPid() {
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  int status = 0;
  ::waitpid(child, &status, 0);
  return static_cast<long>(child);
}

TEST_F(AtomicOutputTest, TemporariesOfExitedProcessesAreRemovedByTheNextOutput) {
  const std::string dead = std::to_string(DeadPid()), live = std::to_string(::getpid());
  const std::vector<std::string> kept = {
      "result.h5.tmp." + live + ".3",     // this (live) process's
      "result.h5.tmp." + dead,            // not the project's pattern: no counter
      "result.h5.tmp." + dead + ".x",     // nor this
      "notes.txt",                        // nor a user's file
      "result.h5.tmp.1.0"};               // init's: alive
  for (const std::string& name : kept) std::ofstream(PathIn(name)) << "keep";
  std::ofstream(PathIn("result.h5.tmp." + dead + ".0")) << "a killed run's result";
  std::ofstream(PathIn("mask.png.tmp." + dead + ".15")) << "a killed run's quick-look";
  { AtomicOutput out(PathIn("table.h5"), "--out"); }
  std::vector<std::string> expected = kept;
  std::sort(expected.begin(), expected.end());
  std::vector<std::string> got = FolderEntries();
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, expected);
}

TEST_F(AtomicOutputTest, UncommittedOutputLeavesNoFile) {
  const std::string final_path = PathIn("table.h5");
  std::string temp_path;
  {
    AtomicOutput out(final_path, "--out");
    temp_path = out.temp_path();
    std::ofstream(temp_path) << "half a table";
    ASSERT_TRUE(fs::exists(temp_path));
    // Leaves scope without Commit(), as when an exception unwinds a writer.
  }
  EXPECT_FALSE(fs::exists(temp_path));
  EXPECT_FALSE(fs::exists(final_path));
  EXPECT_TRUE(FolderEntries().empty());
}

TEST_F(AtomicOutputTest, CommitMovesTheTempFileIntoPlace) {
  const std::string final_path = PathIn("table.h5");
  std::ofstream(final_path) << "old";
  {
    AtomicOutput out(final_path, "--out");
    std::ofstream(out.temp_path()) << "new";
    out.Commit();
    EXPECT_FALSE(fs::exists(out.temp_path()));
  }
  std::ifstream in(final_path);
  std::string content;
  in >> content;
  EXPECT_EQ(content, "new");
  EXPECT_EQ(FolderEntries(), std::vector<std::string>{"table.h5"});
}

TEST_F(AtomicOutputTest, CommitWithoutTempFileThrows) {
  const std::string final_path = PathIn("table.h5");
  AtomicOutput out(final_path, "--out");
  ExpectContains(InputErrorMessage([&] { out.Commit(); }), {"--out", final_path, "cannot move"});
}

TEST_F(AtomicOutputTest, TableWriteFailingMidwayLeavesOldTableAndNoTemp) {
  const std::string path = PathIn("table.h5");
  const Table good = MakeRandomTable(2, 3, 4, /*with_reflectance=*/true, 1);
  WriteTableHdf5(good, path);
  // This write fails after the temporary file was created and partly written:
  // a provenance attribute uses a name the format reserves.
  Table bad = MakeRandomTable(2, 3, 4, /*with_reflectance=*/true, 2);
  bad.number_attrs["format_version"] = 7;
  ExpectContains(InputErrorMessage([&] { WriteTableHdf5(bad, path); }),
                 {"table file " + path, "`format_version` is reserved"});
  EXPECT_EQ(FolderEntries(), std::vector<std::string>{"table.h5"});
  TableSelection sel;
  sel.read_reflectance = true;
  ExpectTablesIdentical(good, ReadTableHdf5(path, sel));
}

// A full disk at any HDF5 write of a table: one line, the earlier table
// kept, no temporary file, nothing left open (compressed and not).
TEST_F(TempDirTest, TableWriteFailingAtEveryWriteIsRefusedCleanly) {
  const Table t = MakeRandomTable(2, 3, 4, /*with_reflectance=*/true, 3);
  for (const int deflate : {0, 1}) {
    SCOPED_TRACE("deflate level " + std::to_string(deflate));
    fs::create_directories(PathIn("d" + std::to_string(deflate)));
    const std::string in_folder = PathIn("d" + std::to_string(deflate)) + "/table.h5";
    TableWriteOptions options;
    options.deflate_level = deflate;
    const std::uint64_t writes = ExpectEveryWriteFaultRefused(in_folder, [&] { WriteTableHdf5(t, in_folder, options); });
    EXPECT_GE(writes, 5u);
    TableSelection sel;
    sel.read_reflectance = true;
    ExpectTablesIdentical(t, ReadTableHdf5(in_folder, sel));
  }
}

}  // namespace
}  // namespace filmcolor
