// Image and height-map I/O (common/image_io.h), checked against files written
// here with the codec module's encoders (themselves checked against libpng and
// libtiff in test_image_codecs), a BMP written byte by byte and the HDF5 C API:
// channel order, bit depth, alpha, refusals with messages that name the file,
// ROI handling, height units and bit-exact write/read round trips; the memory
// limit (common/io/read_limits.h) against the bytes each reader holds, worked
// out here from the types' sizes, and HDF5 height datasets that HDF5's own
// filter pipeline would have had to decode, or whose data is not in the file.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/io/image_codecs.h"
#include "common/io/image_io.h"
#include "common/io/read_limits.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

// Heights are float32: products like 0.1 µm · 1000 are compared to 4 ulps
// (EXPECT_FLOAT_EQ); exact binary values (0.125, 1.5) compare with ==.

// Expects `statement` to throw InputError whose message contains every `parts`.
#define EXPECT_INPUT_ERROR(statement, ...)                                          \
  do {                                                                              \
    try {                                                                           \
      statement;                                                                    \
      ADD_FAILURE() << "expected InputError from " #statement;                      \
    } catch (const InputError& e) {                                                 \
      for (const std::string& part : std::vector<std::string>{__VA_ARGS__})         \
        EXPECT_NE(std::string(e.what()).find(part), std::string::npos)              \
            << "message '" << e.what() << "' lacks '" << part << "'";               \
    }                                                                               \
  } while (0)

// A fresh, empty folder per test, removed afterwards.
class ImageIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("filmcolor_test_image_io_" + std::to_string(::getpid()) + "_" + info->test_suite_name() + "_" +
            info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::vector<std::string> FolderEntries() const {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir_)) names.push_back(entry.path().filename().string());
    return names;
  }
  void WriteText(const std::string& name, const std::string& text) const {
    std::ofstream out(Path(name), std::ios::binary);
    out << text;
  }

  fs::path dir_;
};

// A 2x2 test pattern: red, green / blue, (10, 20, 30), alpha 0, 128, 255, 7.
ImageRaster Pattern8(int channels) {
  ImageRaster r = MakeRaster(2, 2, channels, SampleType::kUint8);
  const int rgba[4][4] = {{255, 0, 0, 0}, {0, 255, 0, 128}, {0, 0, 255, 255}, {10, 20, 30, 7}};
  for (int i = 0; i < 4; ++i)
    for (int c = 0; c < channels; ++c)
      r.u8[static_cast<std::size_t>(i * channels + c)] = static_cast<std::uint8_t>(rgba[i][c]);
  return r;
}

// A grey raster of one value.
ImageRaster Grey(int width, int height, SampleType type, double value) {
  ImageRaster r = MakeRaster(width, height, 1, type);
  std::fill(r.u8.begin(), r.u8.end(), static_cast<std::uint8_t>(value));
  std::fill(r.u16.begin(), r.u16.end(), static_cast<std::uint16_t>(value));
  return r;
}

void WriteBytes(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

// `image` encoded by the file name's extension: .png, .tif/.tiff, or .bmp (a
// 24-bit bottom-up Windows bitmap with a 40-byte info header, written byte by
// byte here, RGB only).
bool WriteImage(const std::string& path, const ImageRaster& image) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".png") WriteBytes(path, EncodePng(image));
  else if (ext == ".tif" || ext == ".tiff") WriteBytes(path, EncodeTiff(image));
  else if (ext != ".bmp" || image.channels != 3 || image.type != SampleType::kUint8) return false;
  if (ext != ".bmp") return true;
  const auto w = static_cast<std::uint32_t>(image.width), h = static_cast<std::uint32_t>(image.height);
  const std::uint32_t stride = (3 * w + 3) / 4 * 4, offset = 54;
  std::vector<std::uint8_t> bmp(offset + stride * h, 0);
  const auto put32 = [&](std::size_t at, std::uint32_t v) {
    for (int b = 0; b < 4; ++b) bmp[at + static_cast<std::size_t>(b)] = static_cast<std::uint8_t>(v >> (8 * b));
  };
  bmp[0] = 'B', bmp[1] = 'M';
  put32(2, static_cast<std::uint32_t>(bmp.size()));
  put32(10, offset);
  put32(14, 40);
  put32(18, w);
  put32(22, h);
  bmp[26] = 1, bmp[28] = 24;  // planes, bits per pixel; BI_RGB
  for (std::uint32_t y = 0; y < h; ++y)
    for (std::uint32_t x = 0; x < w; ++x)
      for (std::uint32_t c = 0; c < 3; ++c)  // rows bottom-up, B, G, R
        bmp[offset + (h - 1 - y) * stride + 3 * x + c] = image.u8[3 * (y * w + x) + 2 - c];
  WriteBytes(path, bmp);
  return true;
}

void ExpectPattern8(const RgbImage& image) {
  ASSERT_EQ(image.width, 2);
  ASSERT_EQ(image.height, 2);
  EXPECT_EQ(image.bits, 8);
  EXPECT_EQ(image.max_code(), 255);
  const std::vector<std::uint16_t> expected = {255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30};
  EXPECT_EQ(image.rgb, expected);
}

// A 3x1 16-bit pattern (R, G, B per pixel) and its raster, alpha 999.
const std::vector<std::uint16_t> kRgb16 = {65535, 1, 257, 0, 40000, 12345, 1000, 1001, 65534};
ImageRaster Pattern16(int channels) {
  ImageRaster r = MakeRaster(3, 1, channels, SampleType::kUint16);
  for (std::size_t x = 0; x < 3; ++x)
    for (std::size_t c = 0; c < static_cast<std::size_t>(channels); ++c)
      r.u16[x * static_cast<std::size_t>(channels) + c] = c < 3 ? kRgb16[3 * x + c] : 999;
  return r;
}

// ---------------------------------------------------------------------------
// LoadRgbImage

TEST_F(ImageIoTest, Png8GivesRgbOrder) {
  ASSERT_TRUE(WriteImage(Path("a.png"), Pattern8(3)));
  ExpectPattern8(LoadRgbImage(Path("a.png")));
}

TEST_F(ImageIoTest, Bmp8GivesRgbOrder) {
  ASSERT_TRUE(WriteImage(Path("a.bmp"), Pattern8(3)));
  ExpectPattern8(LoadRgbImage(Path("a.bmp")));
}

TEST_F(ImageIoTest, RgbaAlphaIsIgnored) {
  ASSERT_TRUE(WriteImage(Path("a.png"), Pattern8(4)));
  ExpectPattern8(LoadRgbImage(Path("a.png")));
}

TEST_F(ImageIoTest, Png16AndTiff16KeepEveryCode) {
  for (const std::string name : {"b.png", "b.tiff", "b_alpha.png", "b_alpha.tif"}) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(WriteImage(Path(name), Pattern16(name.find("alpha") != std::string::npos ? 4 : 3)));
    const RgbImage image = LoadRgbImage(Path(name));
    EXPECT_EQ(image.width, 3);
    EXPECT_EQ(image.height, 1);
    EXPECT_EQ(image.bits, 16);
    EXPECT_EQ(image.max_code(), 65535);
    EXPECT_EQ(image.rgb, kRgb16);
  }
}

TEST_F(ImageIoTest, GreyImageRefused) {
  ASSERT_TRUE(WriteImage(Path("grey.png"), Grey(5, 4, SampleType::kUint8, 100)));
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("grey.png")), Path("grey.png"), "grey", "1 channel");
}

TEST_F(ImageIoTest, GreyAlphaAndFloatImagesRefused) {
  ImageRaster grey_alpha = MakeRaster(2, 2, 2, SampleType::kUint8);
  ASSERT_TRUE(WriteImage(Path("ga.png"), grey_alpha));
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("ga.png")), Path("ga.png"), "grey image with alpha", "2 channels");
  ASSERT_TRUE(WriteImage(Path("f.tiff"), MakeRaster(2, 2, 3, SampleType::kFloat32)));
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("f.tiff")), Path("f.tiff"), "32-bit float", "expected 8- or 16-bit unsigned");
}

TEST_F(ImageIoTest, TruncatedImageRefusedWithTheCodecsReason) {
  const std::vector<std::uint8_t> png = EncodePng(Pattern8(3));
  WriteBytes(Path("cut.png"), std::vector<std::uint8_t>(png.begin(), png.end() - 20));
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("cut.png")), Path("cut.png"), "cannot read image", "PNG: ", "truncated");
}

// LoadRgbImage holds the decoded raster and the 16-bit R, G, B codes at once;
// for a well-compressed image that is more than decoding needs.
TEST_F(ImageIoTest, LoadRgbImageCountsTheRasterAndTheCodesAgainstTheLimit) {
  ASSERT_TRUE(WriteImage(Path("flat.png"), MakeRaster(256, 256, 3, SampleType::kUint8)));
  const std::uint64_t file = fs::file_size(Path("flat.png"));
  const std::uint64_t needed = 256 * 256 * 3 + 256 * 256 * 3 * 2;  // raster + codes
  ASSERT_LT(file + 256 * 256 * 3 + 256 * sizeof(void*), needed);    // decoding needs less
  EXPECT_EQ(LoadRgbImage(Path("flat.png"), ReadLimits{needed}).rgb.size(), 256u * 256u * 3u);
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("flat.png"), ReadLimits{needed - 1}),
                     Path("flat.png") + ": the image claims 256 x 256 pixels (576 KiB), above the memory limit "
                                        "576 KiB");
  // The codec's own check, through LoadRgbImage: the limit names the file.
  ASSERT_LT(file, 4000u);
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("flat.png"), ReadLimits{4000}), Path("flat.png"),
                     "PNG: the image claims 256 x 256 pixels", "above the memory limit 3.91 KiB");
  // And a file larger than the limit is not read at all.
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("flat.png"), ReadLimits{file - 1}), Path("flat.png"),
                     "the file holds " + std::to_string(file) + " bytes");
}

TEST_F(ImageIoTest, MissingImageRefused) {
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("none.png")), Path("none.png"), "does not exist");
}

TEST_F(ImageIoTest, CorruptImageRefused) {
  std::mt19937 rng(12345);
  std::string bytes(4096, '\0');
  for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
  WriteText("corrupt.png", bytes);
  EXPECT_INPUT_ERROR(LoadRgbImage(Path("corrupt.png")), Path("corrupt.png"), "cannot read image");
}

// ---------------------------------------------------------------------------
// ROI

TEST(Roi, ParsesFourNonNegativeIntegers) {
  const Roi roi = ParseRoi("10,20,30,40", "--roi");
  EXPECT_EQ(roi.x, 10);
  EXPECT_EQ(roi.y, 20);
  EXPECT_EQ(roi.w, 30);
  EXPECT_EQ(roi.h, 40);
  const Roi spaced = ParseRoi(" 0, 0 ,1,2 ", "--roi");
  EXPECT_EQ(spaced.x, 0);
  EXPECT_EQ(spaced.y, 0);
  EXPECT_EQ(spaced.w, 1);
  EXPECT_EQ(spaced.h, 2);
}

TEST(Roi, ParseRefusesMalformedText) {
  for (const std::string text : {"", "1,2,3", "1,2,3,4,5", "-1,0,2,2", "0,-3,2,2", "0,0,0,5", "0,0,5,0", "a,b,c,d",
                                 "1,,2,3", "1.5,0,2,2", "+1,0,2,2", "99999999999,0,1,1", "1,2,3,4,"}) {
    SCOPED_TRACE(text);
    EXPECT_INPUT_ERROR(ParseRoi(text, "--flat-roi"), "--flat-roi", "'" + text + "'", "x,y,w,h");
  }
}

TEST(Roi, CheckAcceptsTheWholeImage) { EXPECT_NO_THROW(CheckRoi({0, 0, 10, 8}, 10, 8, "--roi")); }

TEST(Roi, CheckRefusesOutsideEmptyAndNegative) {
  EXPECT_INPUT_ERROR(CheckRoi({5, 0, 6, 8}, 10, 8, "--roi"), "--roi", "leaves the image", "5,0,6,8", "10x8");
  EXPECT_INPUT_ERROR(CheckRoi({0, 1, 10, 8}, 10, 8, "--roi"), "--roi", "leaves the image", "0,1,10,8", "10x8");
  EXPECT_INPUT_ERROR(CheckRoi({0, 0, 0, 3}, 10, 8, "--roi"), "--roi", "empty", "10x8");
  EXPECT_INPUT_ERROR(CheckRoi({-1, 0, 2, 2}, 10, 8, "--roi"), "--roi", "negative", "-1,0,2,2");
  // x + w beyond INT_MAX must not wrap around.
  EXPECT_INPUT_ERROR(CheckRoi({std::numeric_limits<int>::max(), 0, 2, 2}, 10, 8, "--roi"), "leaves the image");
}

TEST(Roi, CropImageTakesTheRectangle) {
  RgbImage image;
  image.width = 4;
  image.height = 3;
  image.bits = 16;
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 4; ++x)
      for (int c = 0; c < 3; ++c) image.rgb.push_back(static_cast<std::uint16_t>(1000 * y + 10 * x + c));
  const RgbImage crop = CropImage(image, {1, 1, 2, 2});
  EXPECT_EQ(crop.width, 2);
  EXPECT_EQ(crop.height, 2);
  EXPECT_EQ(crop.bits, 16);
  const std::vector<std::uint16_t> expected = {1010, 1011, 1012, 1020, 1021, 1022,
                                               2010, 2011, 2012, 2020, 2021, 2022};
  EXPECT_EQ(crop.rgb, expected);
}

TEST(Roi, CropHeightMapTakesTheRectangle) {
  HeightMap map;
  map.width = 3;
  map.height = 3;
  map.height_nm = {0, 1, 2, 10, 11, 12, 20, 21, 22};
  const HeightMap crop = CropHeightMap(map, {1, 0, 2, 3});
  EXPECT_EQ(crop.width, 2);
  EXPECT_EQ(crop.height, 3);
  const std::vector<float> expected = {1, 2, 11, 12, 21, 22};
  EXPECT_EQ(crop.height_nm, expected);
}

// ---------------------------------------------------------------------------
// Height maps from images

TEST_F(ImageIoTest, FloatTiffInMicrometresBecomesNanometres) {
  ImageRaster m = MakeRaster(3, 2, 1, SampleType::kFloat32);
  m.f32 = {0.125f, 1.5f, -0.25f, 0.1f, std::numeric_limits<float>::quiet_NaN(),
           std::numeric_limits<float>::infinity()};
  ASSERT_TRUE(WriteImage(Path("h.tif"), m));

  const HeightMap um = LoadHeightMap(Path("h.tif"), {"um", 1.0});
  ASSERT_EQ(um.width, 3);
  ASSERT_EQ(um.height, 2);
  ASSERT_EQ(um.height_nm.size(), 6u);
  EXPECT_EQ(um.height_nm[0], 125.0f);
  EXPECT_EQ(um.height_nm[1], 1500.0f);
  EXPECT_EQ(um.height_nm[2], -250.0f);
  EXPECT_FLOAT_EQ(um.height_nm[3], 100.0f);
  EXPECT_TRUE(std::isnan(um.height_nm[4]));
  EXPECT_TRUE(std::isnan(um.height_nm[5])) << "inf is a missing height, not a value";

  const HeightMap nm = LoadHeightMap(Path("h.tif"), {"nm", 1.0});
  EXPECT_EQ(nm.height_nm[0], 0.125f);
  EXPECT_EQ(nm.height_nm[1], 1.5f);
}

TEST_F(ImageIoTest, Png16IsCodeTimesScale) {
  ImageRaster m = MakeRaster(4, 1, 1, SampleType::kUint16);
  m.u16 = {0, 1, 1234, 65535};
  ASSERT_TRUE(WriteImage(Path("h16.png"), m));
  // 0.1 µm per code: code · 100 nm.
  const HeightMap map = LoadHeightMap(Path("h16.png"), {"um", 0.1});
  ASSERT_EQ(map.width, 4);
  ASSERT_EQ(map.height, 1);
  EXPECT_EQ(map.height_nm[0], 0.0f);
  EXPECT_FLOAT_EQ(map.height_nm[1], 100.0f);
  EXPECT_FLOAT_EQ(map.height_nm[2], 123400.0f);
  EXPECT_FLOAT_EQ(map.height_nm[3], 6553500.0f);
  // 16-bit TIFF in nm, 2 nm per code.
  ASSERT_TRUE(WriteImage(Path("h16.tiff"), m));
  const HeightMap tiff = LoadHeightMap(Path("h16.tiff"), {"nm", 2.0});
  EXPECT_EQ(tiff.height_nm[2], 2468.0f);
  // The library names the quantity; invert's command line adds --height-scale.
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("h16.png"), {"um", 0.0}), "height scale: 0 is not a valid scale",
                     Path("h16.png"));
}

// A height image holds its raster and the float heights at once; a CSV is
// read whole (its size against the limit first), then what splitting it holds
// (the text three times over, strings per line and per cell, a float per
// cell) is estimated from its separators and line ends.
TEST_F(ImageIoTest, HeightMapImagesAndCsvCountWhatTheyHoldAgainstTheLimit) {
  ASSERT_TRUE(WriteImage(Path("h16.png"), MakeRaster(256, 256, 1, SampleType::kUint16)));
  const std::uint64_t needed = 256 * 256 * 2 + 256 * 256 * 4;  // 16-bit raster + float heights
  EXPECT_EQ(LoadHeightMap(Path("h16.png"), {"nm", 1.0}, ReadLimits{needed}).height_nm.size(), 256u * 256u);
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("h16.png"), {"nm", 1.0}, ReadLimits{needed - 1}),
                     Path("h16.png") + ": the height map claims 256 x 256 pixels (384 KiB), above the memory limit");
  WriteText("h.csv", "1,2,3\n4,5,6\n");  // 12 bytes, 4 commas and 3 line ends (the last opens an empty line)
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("h.csv"), {}, ReadLimits{11}),
                     Path("h.csv") + ": the height map CSV holds 12 bytes (12 bytes), above the memory limit 11 bytes");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("h.csv"), {}, ReadLimits{12}),
                     Path("h.csv") + ": the height map CSV holds up to 7 cells in 3 lines");
  EXPECT_EQ(LoadHeightMap(Path("h.csv"), {}, ReadLimits{4096}).height_nm.size(), 6u);
}

TEST_F(ImageIoTest, Png8HeightMapRefused) {
  ASSERT_TRUE(WriteImage(Path("h8.png"), Grey(3, 3, SampleType::kUint8, 9)));
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("h8.png"), {}), Path("h8.png"), "8-bit height maps have too little resolution",
                     "16-bit or float");
}

TEST_F(ImageIoTest, MultiChannelHeightMapRefused) {
  ASSERT_TRUE(WriteImage(Path("rgb16.png"), Pattern16(3)));
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("rgb16.png"), {}), Path("rgb16.png"), "3 channels");
}

TEST_F(ImageIoTest, HeightUnitAndFormatChecked) {
  WriteText("h.csv", "1,2\n3,4\n");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("h.csv"), {"mm", 1.0}), "height unit: 'mm' is not a height unit");
  try {
    LoadHeightMap(Path("h.csv"), {"mm", 1.0});
  } catch (const QuantityError& e) {
    EXPECT_EQ(e.quantity(), kHeightUnitQuantity);
  }
  WriteText("h.txt", "1,2\n");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("h.txt"), {}), Path("h.txt"), "unsupported");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("none.tif"), {}), Path("none.tif"), "does not exist");
}

// ---------------------------------------------------------------------------
// Height maps from CSV

void ExpectCsvMatrix(const HeightMap& map, double unit_to_nm) {
  ASSERT_EQ(map.width, 3);
  ASSERT_EQ(map.height, 2);
  ASSERT_EQ(map.height_nm.size(), 6u);
  EXPECT_FLOAT_EQ(map.height_nm[0], static_cast<float>(0.5 * unit_to_nm));
  EXPECT_FLOAT_EQ(map.height_nm[1], static_cast<float>(1.25 * unit_to_nm));
  EXPECT_TRUE(std::isnan(map.height_nm[2])) << "empty cell";
  EXPECT_FLOAT_EQ(map.height_nm[3], static_cast<float>(-2.0 * unit_to_nm));
  EXPECT_TRUE(std::isnan(map.height_nm[4])) << "nan cell";
  EXPECT_FLOAT_EQ(map.height_nm[5], static_cast<float>(3e-3 * unit_to_nm));
}

TEST_F(ImageIoTest, CsvWithEachSeparatorHeaderEmptyCellAndCrlf) {
  struct Case {
    const char* name;
    const char* text;
  };
  const Case cases[] = {
      {"comma.csv", "x0,x1,x2\r\n0.5,1.25,\r\n-2,NaN,3e-3\r\n"},
      {"tab.csv", "0.5\t1.25\t\n-2\tnan\t0.003\n"},
      {"semicolon.csv", "\"a\";\"b\";\"c\"\n0.5;1.25;;\n-2; nan ;+3e-3;\n\n"},
      {"comma_terminated.csv", "0.5,1.25,,\n-2,nan,0.003,\n"},
      {"bom.csv", "\xEF\xBB\xBF" "0.5,1.25,\n-2,nan,0.003"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    WriteText(c.name, c.text);
    ExpectCsvMatrix(LoadHeightMap(Path(c.name), {"um", 1.0}), 1000.0);
  }
  ExpectCsvMatrix(LoadHeightMap(Path("tab.csv"), {"nm", 1.0}), 1.0);
}

TEST_F(ImageIoTest, CsvSingleColumn) {
  WriteText("col.csv", "height\n1\n2\n\n3\n");
  const HeightMap map = LoadHeightMap(Path("col.csv"), {"nm", 1.0});
  EXPECT_EQ(map.width, 1);
  EXPECT_EQ(map.height, 3);
  EXPECT_EQ(map.height_nm, (std::vector<float>{1, 2, 3}));
}

TEST_F(ImageIoTest, CsvRaggedRowsRefusedNamingTheLine) {
  WriteText("ragged.csv", "1,2,3\n4,5,6\n7,8\n");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("ragged.csv"), {}), Path("ragged.csv"), "line 3", "2 values, expected 3");
  WriteText("wide.csv", "1,2\n3,4,5\n");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("wide.csv"), {}), Path("wide.csv"), "line 1", "2 values, expected 3");
}

TEST_F(ImageIoTest, CsvNonNumericCellRefused) {
  WriteText("text.csv", "1,2\n3,abc\n");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("text.csv"), {}), Path("text.csv"), "line 2", "column 2", "'abc'");
  // A header is only the first row; text further down is an error.
  WriteText("header2.csv", "1,2\nx,y\n");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("header2.csv"), {}), "line 2", "'x'");
  WriteText("empty.csv", "\n\n");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("empty.csv"), {}), Path("empty.csv"), "no data rows");
}

// ---------------------------------------------------------------------------
// Height maps from HDF5

// Writes a 2-D dataset of `type` (memory type double) into `file`.
void WriteHdf5Dataset(const std::string& file, const std::string& name, hsize_t rows, hsize_t cols,
                      const std::vector<double>& values, hid_t file_type, bool create_file) {
  const hid_t f = create_file ? H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT)
                              : H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  const hsize_t dims[2] = {rows, cols};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t d = H5Dcreate2(f, name.c_str(), file_type, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(d, 0);
  ASSERT_GE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0);
  H5Dclose(d);
  H5Sclose(space);
  H5Pclose(lcpl);
  H5Fclose(f);
}

TEST_F(ImageIoTest, Hdf5DatasetIsRowsByColumns) {
  const std::string file = Path("f.h5");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  WriteHdf5Dataset(file, "/heights", 2, 3, {0.125, 0.25, nan, 1.0, 2.0, 3.0}, H5T_IEEE_F64LE, true);
  WriteHdf5Dataset(file, "/scan/z", 1, 2, {7.0, -8.0}, H5T_STD_I32LE, false);
  WriteHdf5Dataset(file, "/float32", 2, 2, {1.0, 2.0, 3.0, 4.0}, H5T_IEEE_F32LE, false);

  const HeightMap map = LoadHeightMap(file + ":/heights", {"um", 1.0});
  ASSERT_EQ(map.width, 3);
  ASSERT_EQ(map.height, 2);
  EXPECT_EQ(map.height_nm[0], 125.0f);
  EXPECT_EQ(map.height_nm[1], 250.0f);
  EXPECT_TRUE(std::isnan(map.height_nm[2]));
  EXPECT_EQ(map.height_nm[3], 1000.0f);
  EXPECT_EQ(map.height_nm[5], 3000.0f);

  const HeightMap ints = LoadHeightMap(file + ":/scan/z", {"nm", 1.0});
  EXPECT_EQ(ints.width, 2);
  EXPECT_EQ(ints.height, 1);
  EXPECT_EQ(ints.height_nm, (std::vector<float>{7.0f, -8.0f}));

  const HeightMap floats = LoadHeightMap(file + ":/float32", {"nm", 1.0});
  EXPECT_EQ(floats.height_nm, (std::vector<float>{1, 2, 3, 4}));
}

TEST_F(ImageIoTest, Hdf5MissingDatasetRefused) {
  const std::string file = Path("f.h5");
  WriteHdf5Dataset(file, "/heights", 1, 1, {1.0}, H5T_IEEE_F64LE, true);
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/nope", {}), file, "/nope", "not found");
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/no/such/group", {}), file, "/no", "not found");
  EXPECT_INPUT_ERROR(LoadHeightMap(file, {}), file, "FILE.h5:/dataset");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("none.h5") + ":/heights", {}), Path("none.h5"), "does not exist");
  WriteText("fake.h5", "not hdf5");
  EXPECT_INPUT_ERROR(LoadHeightMap(Path("fake.h5") + ":/heights", {}), Path("fake.h5"), "not an HDF5 file");
}

// A small file claiming a 20000² height map (chunks never written)
// cost 25-45 s and 4.75 GB before the size check; now refused before reading.
TEST_F(ImageIoTest, Hdf5HeightDatasetClaimingMoreThanItHoldsRefused) {
  const std::string file = Path("claims.h5");
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t dims[2] = {20000, 20000}, chunk[2] = {256, 256};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 2, chunk);
  const hid_t d = H5Dcreate2(f, "/z", H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  ASSERT_GE(d, 0);
  H5Dclose(d);
  H5Pclose(dcpl);
  H5Sclose(space);
  H5Fclose(f);
  EXPECT_LT(std::filesystem::file_size(file), 100000u);
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/z", {}), file, "[20000, 20000] has 0 of 6241 chunks written");
}

// The contiguous form of the claim above: a dataset never written
// has no storage, which HDF5 reads as fill values; the reader allocated what
// it claimed (here 512 MiB of doubles) and returned zeros as heights.
TEST_F(ImageIoTest, Hdf5HeightDatasetWithoutStoredDataRefused) {
  const std::string file = Path("unwritten.h5");
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t dims[2] = {8192, 8192};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t d = H5Dcreate2(f, "/z", H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);  // contiguous
  ASSERT_GE(d, 0);
  H5Dclose(d);
  H5Sclose(space);
  H5Fclose(f);
  EXPECT_LT(std::filesystem::file_size(file), 100000u);
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/z", {}), file + ":/z: height dataset: has shape [8192, 8192] but no data "
                                                             "stored in the file");
}

// A dataset that only HDF5's own filter pipeline can decode (HDF5
// 1.10 copies a whole chunk out of one that decoded short) is refused up
// front, whatever the filter; before, it went through H5Dread.
TEST_F(ImageIoTest, Hdf5HeightDatasetThroughAnotherFilterRefused) {
  const std::string file = Path("filters.h5");
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t dims[2] = {3, 5}, chunk[2] = {2, 5};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const std::vector<double> values(15, 1.25);
  const struct {
    const char* name;
    std::function<herr_t(hid_t)> set;
  } filters[] = {{"/fletcher32", [](hid_t p) { return H5Pset_fletcher32(p); }},
                 {"/scaleoffset", [](hid_t p) { return H5Pset_scaleoffset(p, H5Z_SO_FLOAT_DSCALE, 2); }},
                 {"/deflate_then_shuffle", [](hid_t p) {
                    return H5Pset_deflate(p, 1) < 0 ? herr_t{-1} : H5Pset_shuffle(p);
                  }}};
  for (const auto& filter : filters) {
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, 2, chunk);
    ASSERT_GE(filter.set(dcpl), 0) << filter.name;
    const hid_t d = H5Dcreate2(f, filter.name, H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    ASSERT_GE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0) << filter.name;
    H5Dclose(d);
    H5Pclose(dcpl);
  }
  H5Sclose(space);
  H5Fclose(f);
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/fletcher32", {}),
                     file + ":/fletcher32: height dataset: uses filter fletcher32 (id 3); expected deflate and "
                            "shuffle");
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/scaleoffset", {}), "uses filter scaleoffset (id 6)");
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/deflate_then_shuffle", {}), "uses filter shuffle (id 2) after deflate");
}

// A contiguous dataset holds its doubles and then the float heights.
TEST_F(ImageIoTest, Hdf5HeightDatasetCountsItsSamplesAgainstTheLimit) {
  const std::string file = Path("f.h5");
  WriteHdf5Dataset(file, "/heights", 2, 3, {1, 2, 3, 4, 5, 6}, H5T_STD_I16LE, true);
  const std::uint64_t needed = 6 * sizeof(double) + 6 * sizeof(float);
  EXPECT_EQ(LoadHeightMap(file + ":/heights", {"nm", 1.0}, ReadLimits{needed}).height_nm,
            (std::vector<float>{1, 2, 3, 4, 5, 6}));
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/heights", {"nm", 1.0}, ReadLimits{needed - 1}),
                     file + ":/heights: the height dataset claims 3 x 2 pixels (72 bytes), above the memory limit 71 "
                            "bytes; raise the limit if the file is sound");
}

// Found by fuzz_height_map (tests/fuzz): a deflated chunk that decodes to fewer
// bytes than the chunk holds made HDF5 1.10's H5Dread copy past its buffer
// (SIGSEGV).  Deflated chunks are now decoded and size-checked by
// ReadBoxParallel; sound ones of any sample type read as before.
TEST_F(ImageIoTest, Hdf5DeflatedChunksReadExactlyAndAShortChunkIsRefused) {
  const std::string file = Path("chunks.h5");
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hsize_t dims[2] = {3, 5}, chunk[2] = {2, 4};
  const hid_t space = H5Screate_simple(2, dims, nullptr);
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 2, chunk);
  H5Pset_shuffle(dcpl);
  H5Pset_deflate(dcpl, 6);
  std::vector<double> values(15);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = 0.25 * static_cast<double>(i) - 1.0;
  std::vector<double> codes(values.size());  // integers, for the int16 dataset
  for (std::size_t i = 0; i < values.size(); ++i) codes[i] = 4 * values[i];
  for (const auto& [name, type, data] : {std::tuple<const char*, hid_t, const double*>{"/f32", H5T_IEEE_F32BE, values.data()},
                                         {"/i16", H5T_STD_I16LE, codes.data()}}) {
    const hid_t d = H5Dcreate2(f, name, type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    ASSERT_GE(H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), 0);
    H5Dclose(d);
  }
  // A single chunk [2, 2] of float32 (16 bytes) whose zlib stream holds 10
  // zero bytes: one stored deflate block (RFC 1951 §3.2.4), Adler-32 0x000a0001.
  const hsize_t small_dims[2] = {2, 2};
  const hid_t small_space = H5Screate_simple(2, small_dims, nullptr);
  const hid_t small_dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(small_dcpl, 2, small_dims);
  H5Pset_deflate(small_dcpl, 1);
  const hid_t short_chunk = H5Dcreate2(f, "/short", H5T_IEEE_F32LE, small_space, H5P_DEFAULT, small_dcpl, H5P_DEFAULT);
  std::vector<std::uint8_t> zlib = {0x78, 0x01, 0x01, 10, 0, 0xf5, 0xff};
  zlib.insert(zlib.end(), 10, 0);
  zlib.insert(zlib.end(), {0x00, 0x0a, 0x00, 0x01});
  const hsize_t origin[2] = {0, 0};
  ASSERT_GE(H5Dwrite_chunk(short_chunk, H5P_DEFAULT, 0, origin, zlib.size(), zlib.data()), 0);
  H5Dclose(short_chunk);
  H5Pclose(small_dcpl);
  H5Sclose(small_space);
  H5Pclose(dcpl);
  H5Sclose(space);
  H5Fclose(f);

  const HeightMap floats = LoadHeightMap(file + ":/f32", {"nm", 1.0});
  ASSERT_EQ(floats.width, 5);
  ASSERT_EQ(floats.height, 3);
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(floats.height_nm[i], static_cast<float>(values[i])) << i;
  const HeightMap ints = LoadHeightMap(file + ":/i16", {"nm", 1.0});
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(ints.height_nm[i], static_cast<float>(codes[i])) << i;
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/short", {}), file + ":/short", "decodes to 10 bytes, expected 16");
}

// Writes the file of a fuzz_height_map regression input (tests/fuzz/regressions/
// NAME; its first byte picks the format and is dropped) to `path`; false if
// the input is missing or empty.
bool WriteHeightMapRegression(const std::string& name, const std::string& path) {
  std::ifstream in(std::string(FILMCOLOR_SOURCE_DIR) + "/tests/fuzz/regressions/" + name, std::ios::binary);
  const std::string input((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (input.size() <= 1) return false;
  std::ofstream(path, std::ios::binary) << input.substr(1);
  return true;
}

// Found by fuzz_height_map (tests/fuzz/regressions/height_map_chunk_claims_4GiB,
// whose first byte picks the format): a chunk index claiming 4294967091
// stored bytes for a chunk of a 4 KB file, which the chunk reader allocated
// before reading.  Stored sizes are now checked against the file.
TEST_F(ImageIoTest, Hdf5ChunkClaimingMoreStoredBytesThanTheFileRefused) {
  const std::string file = Path("claims.h5");
  ASSERT_TRUE(WriteHeightMapRegression("height_map_chunk_claims_4GiB", file));
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/height", {}), file + ":/height",
                     "the chunk at [0, 0] claims 4294967091 stored bytes, more than the file's 4118");
}

// Found by fuzz_height_map in CI (2026-12-22; the input is
// tests/fuzz/regressions/height_map_unfiltered_chunk_claims_49_bytes): an
// unfiltered dataset of 2 x 5 float chunks (40 bytes) whose chunk index
// records 49 and 51 stored bytes.  H5Dget_chunk_storage_size reports 40 for
// an unfiltered chunk, H5Dread_chunk reads 49, and the 40-byte buffer
// overflowed (AddressSanitizer).  The index's own size is now used, so the
// chunk reads whole and is refused for its size.
TEST_F(ImageIoTest, Hdf5UnfilteredChunkWhoseIndexClaimsMoreBytesRefused) {
  const std::string file = Path("unfiltered.h5");
  ASSERT_TRUE(WriteHeightMapRegression("height_map_unfiltered_chunk_claims_49_bytes", file));
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/height", {}), file + ":/height",
                     "the chunk at [0, 0] decodes to 49 bytes, expected 40 bytes");
}

TEST_F(ImageIoTest, Hdf5WrongRankRefused) {
  const std::string file = Path("f.h5");
  const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  const hsize_t dims[3] = {2, 2, 2};
  const hid_t space = H5Screate_simple(3, dims, nullptr);
  const hid_t d = H5Dcreate2(f, "/cube", H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  const std::vector<double> values(8, 1.0);
  H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
  H5Dclose(d);
  H5Sclose(space);
  H5Fclose(f);
  EXPECT_INPUT_ERROR(LoadHeightMap(file + ":/cube", {}), "/cube", "rank 3", "2-D");
}

// ---------------------------------------------------------------------------
// Writing

TEST_F(ImageIoTest, WriteRgb8PngRoundTripsBitExact) {
  const int width = 5, height = 3;
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(width * height * 3));
  std::mt19937 rng(7);
  for (auto& v : rgb) v = static_cast<std::uint8_t>(rng() & 0xff);
  rgb[0] = 255, rgb[1] = 0, rgb[2] = 0;  // a pure red first pixel pins the channel order
  WriteRgb8Png(Path("out.png"), width, height, rgb);
  EXPECT_EQ(FolderEntries(), std::vector<std::string>{"out.png"}) << "no temporary file left behind";

  const RgbImage back = LoadRgbImage(Path("out.png"));
  ASSERT_EQ(back.width, width);
  ASSERT_EQ(back.height, height);
  EXPECT_EQ(back.bits, 8);
  EXPECT_EQ(back.rgb, std::vector<std::uint16_t>(rgb.begin(), rgb.end()));
  // The file itself holds R, G, B (libpng's reader is checked in test_image_codecs).
  const ImageRaster file = DecodeImageFile(Path("out.png"));
  EXPECT_EQ(file.channels, 3);
  EXPECT_EQ(std::vector<std::uint8_t>(file.u8.begin(), file.u8.begin() + 3), (std::vector<std::uint8_t>{255, 0, 0}));
}

TEST_F(ImageIoTest, WriteRgbPngRoundTrips8And16Bit) {
  for (const int bits : {8, 16}) {
    SCOPED_TRACE(bits);
    RgbImage image;
    image.width = 4;
    image.height = 2;
    image.bits = bits;
    std::mt19937 rng(static_cast<unsigned>(bits));
    image.rgb.resize(image.pixel_count() * 3);
    for (auto& v : image.rgb) v = static_cast<std::uint16_t>(rng() % (static_cast<unsigned>(image.max_code()) + 1));
    const std::string path = Path("rgb" + std::to_string(bits) + ".png");
    WriteRgbPng(path, image);
    const RgbImage back = LoadRgbImage(path);
    EXPECT_EQ(back.width, image.width);
    EXPECT_EQ(back.height, image.height);
    EXPECT_EQ(back.bits, bits);
    EXPECT_EQ(back.rgb, image.rgb);
  }
}

TEST_F(ImageIoTest, WriteFloatTiffRoundTripsBitExact) {
  const int width = 4, height = 3;
  std::vector<float> values(static_cast<std::size_t>(width * height));
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> uniform(-1000.0f, 1000.0f);
  for (auto& v : values) v = uniform(rng);
  values[5] = std::numeric_limits<float>::quiet_NaN();
  values[6] = 1e-30f;
  WriteFloatTiff(Path("h.tiff"), width, height, values);
  EXPECT_EQ(FolderEntries(), std::vector<std::string>{"h.tiff"}) << "no temporary file left behind";

  const ImageRaster m = DecodeImageFile(Path("h.tiff"));
  ASSERT_EQ(m.type, SampleType::kFloat32);
  ASSERT_EQ(m.channels, 1);
  ASSERT_EQ(m.width, width);
  ASSERT_EQ(m.height, height);
  for (int i = 0; i < width * height; ++i) {
    const float got = m.f32[static_cast<std::size_t>(i)];
    EXPECT_EQ(std::memcmp(&got, &values[static_cast<std::size_t>(i)], sizeof(float)), 0)
        << "pixel " << i << ": " << got << " vs " << values[static_cast<std::size_t>(i)];
  }
  // And through the height-map loader, in nm.
  const HeightMap map = LoadHeightMap(Path("h.tiff"), {"nm", 1.0});
  EXPECT_EQ(map.height_nm[0], values[0]);
  EXPECT_TRUE(std::isnan(map.height_nm[5]));
}

TEST_F(ImageIoTest, WritesIntoMissingFolderLeaveNoFile) {
  const std::string missing = Path("no_such_folder/out.png");
  EXPECT_INPUT_ERROR(WriteRgb8Png(missing, 1, 1, {1, 2, 3}, "--quicklook"), "--quicklook", "does not exist");
  RgbImage image;
  image.width = image.height = 1;
  image.rgb = {1, 2, 3};
  EXPECT_INPUT_ERROR(WriteRgbPng(missing, image), "output", "does not exist");
  EXPECT_INPUT_ERROR(WriteFloatTiff(Path("no_such_folder/h.tiff"), 1, 1, {1.0f}), "output", "does not exist");
  EXPECT_TRUE(FolderEntries().empty());
}

TEST_F(ImageIoTest, WriteReplacesAnExistingFile) {
  WriteText("out.png", "old contents");
  WriteRgb8Png(Path("out.png"), 1, 1, {9, 8, 7});
  EXPECT_EQ(LoadRgbImage(Path("out.png")).rgb, (std::vector<std::uint16_t>{9, 8, 7}));
  EXPECT_EQ(FolderEntries(), std::vector<std::string>{"out.png"});
}

// A device is read only up to the memory limit (and one byte more): before,
// --image /dev/zero --max-memory 0.25 read 532 MB before it failed.
TEST_F(ImageIoTest, DeviceInputsAreReadOnlyUpToTheMemoryLimit) {
  const ReadLimits limits = ReadLimits::FromGiB(1.0 / 1024);  // 1 MiB
  EXPECT_INPUT_ERROR(LoadRgbImage("/dev/zero", limits), "/dev/zero", "holds more than 1048576 bytes",
                     "not a regular file", "above the memory limit 1.00 MiB");
}

// A PNG output that cannot be written (here a file size limit, as a full disk
// fails it) says why, and names its temporary with one suffix: a writer given
// a staged name writes there instead of staging it again.
TEST_F(ImageIoTest, FailedPngWriteSaysWhyAndNamesOneTemporary) {
  RgbImage image;
  image.width = image.height = 128;
  image.bits = 16;
  std::mt19937 rng(4);
  for (int i = 0; i < 128 * 128 * 3; ++i) image.rgb.push_back(static_cast<std::uint16_t>(rng()));
  std::string message;
  {
    StagedOutputs staged;
    const std::string staged_path = staged.Stage(Path("image.png"), "--out");
    struct rlimit old_limit {};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
    const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
    struct rlimit small = old_limit;
    small.rlim_cur = 4096;
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
    try {
      WriteRgbPng(staged_path, image, "--out");
    } catch (const InputError& e) {
      message = e.what();
    }
    ::setrlimit(RLIMIT_FSIZE, &old_limit);
    std::signal(SIGXFSZ, old_handler);
  }
  EXPECT_NE(message.find("File too large"), std::string::npos) << message;
  // "--out DIR/image.png: writing 'DIR/image.png.tmp.PID.N' failed (File too large)"
  EXPECT_EQ(message.rfind("--out " + Path("image.png") + ": writing '" + Path("image.png") + ".tmp.", 0), 0u) << message;
  EXPECT_EQ(message.find(".tmp."), message.rfind(".tmp.")) << "one temporary suffix: " << message;
  EXPECT_TRUE(FolderEntries().empty());
  // And a device that is full, written directly.
  std::string full;
  try {
    WriteFileBytes("/dev/full", "x", 1, "--out x.png");
  } catch (const InputError& e) {
    full = e.what();
  }
  EXPECT_EQ(full, "--out x.png: writing '/dev/full' failed (No space left on device)");
}

}  // namespace
}  // namespace filmcolor
