// The calibrated map TIFFs (common/io/tiff_writer.h), each file read back
// with libtiff's plain reader (tags and samples as the TIFF 6.0
// specification stores them) and with the project's own decoder
// (common/io/image_codecs.h) as a second reader:
//  - float32 and uint8 samples bit for bit: NaN with and without payload,
//    ±inf, −0, subnormals, the extremes; one strip and several;
//  - the tags: sample format, bits, dimensions, photometric, no compression,
//    the resolution (pixels per centimetre = 10^4 / pixel size in µm,
//    ResolutionUnit 3) and none without a pixel size, Software;
//  - the ImageJ description: its first line, one key=value a line (as
//    ImageJ's Properties and tifffile split it), unit/vunit/min/max as
//    ImageJ reads them, the pixel size or why there is none;
//  - refusals: an unwritable path is an InputError naming it; a description
//    value breaking the key=value rules is a programming error.
#include <gtest/gtest.h>
#include <tiffio.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "common/core/errors.h"
#include "common/io/image_codecs.h"
#include "common/io/tiff_writer.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

// libtiff stores XResolution as a float: relative error of one float ulp.
constexpr double kResolutionRelTol = 1.2e-7;

class TiffWriterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("fc_tiff_writer_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// One TIFF as libtiff reads it back.
struct ReadBack {
  std::uint32_t width = 0, height = 0, rows_per_strip = 0, strips = 0;
  std::uint16_t bits = 0, samples = 0, format = 0, photometric = 0, compression = 0, planar = 0;
  bool has_resolution = false, has_unit = false;
  float x_res = 0, y_res = 0;
  std::uint16_t res_unit = 0;
  std::string description, software;
  std::vector<unsigned char> bytes;  // every sample, [y][x], in the host's order
  int directories = 0;
};

ReadBack ReadWithLibtiff(const std::string& path) {
  ReadBack r;
  TIFF* tif = TIFFOpen(path.c_str(), "r");
  EXPECT_NE(tif, nullptr) << path;
  if (!tif) return r;
  TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &r.width);
  TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &r.height);
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &r.bits);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &r.samples);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &r.format);
  TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &r.photometric);
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &r.compression);
  TIFFGetFieldDefaulted(tif, TIFFTAG_PLANARCONFIG, &r.planar);
  TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &r.rows_per_strip);
  r.strips = TIFFNumberOfStrips(tif);
  r.has_resolution = TIFFGetField(tif, TIFFTAG_XRESOLUTION, &r.x_res) == 1;
  TIFFGetField(tif, TIFFTAG_YRESOLUTION, &r.y_res);
  r.has_unit = TIFFGetField(tif, TIFFTAG_RESOLUTIONUNIT, &r.res_unit) == 1;
  char* text = nullptr;
  if (TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &text) == 1 && text) r.description = text;
  if (TIFFGetField(tif, TIFFTAG_SOFTWARE, &text) == 1 && text) r.software = text;
  const tmsize_t line = TIFFScanlineSize(tif);
  r.bytes.resize(static_cast<std::size_t>(line) * r.height);
  for (std::uint32_t y = 0; y < r.height; ++y)
    EXPECT_EQ(TIFFReadScanline(tif, r.bytes.data() + static_cast<std::size_t>(line) * y, y, 0), 1) << y;
  r.directories = TIFFNumberOfDirectories(tif);
  TIFFClose(tif);
  return r;
}

std::uint32_t Bits(float v) {
  std::uint32_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

float FromBits(std::uint32_t b) {
  float v;
  std::memcpy(&v, &b, sizeof v);
  return v;
}

// The description's key=value lines, as tifffile splits them (a line with
// another '=' would be dropped there: none may have one).
std::map<std::string, std::string> DescriptionKeys(const std::string& text) {
  std::map<std::string, std::string> keys;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    EXPECT_NE(end, std::string::npos) << "every line ends in a newline: " << text;
    const std::string line = text.substr(start, end - start);
    const std::size_t eq = line.find('=');
    EXPECT_NE(eq, std::string::npos) << line;
    EXPECT_EQ(line.find('=', eq + 1), std::string::npos) << "a second '=': " << line;
    EXPECT_TRUE(keys.emplace(line.substr(0, eq), line.substr(eq + 1)).second) << "repeated key: " << line;
    start = end + 1;
  }
  return keys;
}

// Every kind of float: NaN (quiet, with payload, negative), ±inf, ±0,
// subnormals, extremes, ordinary values.
std::vector<float> AwkwardFloats(std::size_t n) {
  const std::vector<float> special = {std::numeric_limits<float>::quiet_NaN(),
                                      FromBits(0x7fc12345u),  // a quiet NaN with a payload
                                      FromBits(0xffc00001u),  // a negative NaN
                                      std::numeric_limits<float>::infinity(),
                                      -std::numeric_limits<float>::infinity(),
                                      0.0f,
                                      -0.0f,
                                      std::numeric_limits<float>::denorm_min(),
                                      -std::numeric_limits<float>::denorm_min(),
                                      std::numeric_limits<float>::min(),
                                      std::numeric_limits<float>::max(),
                                      std::numeric_limits<float>::lowest(),
                                      117.994f,
                                      -4.5f};
  std::vector<float> v(n);
  for (std::size_t i = 0; i < n; ++i)
    v[i] = i < special.size() ? special[i] : static_cast<float>(std::sin(0.37 * static_cast<double>(i)) * 90.0);
  return v;
}

TiffMapInfo ThicknessInfo() {
  TiffMapInfo info;
  info.quantity = "local film thickness D";
  info.value_unit = "nm";
  info.pixel_size_um = 0.2;
  info.software = "filmcolor test";
  info.notes = {{"dataset", "thickness_nm of result.h5"}, {"masked", "NaN"}};
  return info;
}

TEST_F(TiffWriterTest, Float32RoundTripsBitForBitWithTheTagsOfTheSpecification) {
  const int w = 7, h = 5;
  const std::vector<float> values = AwkwardFloats(w * h);
  WriteMapTiff(Path("d.tif"), w, h, values, ThicknessInfo());
  const ReadBack r = ReadWithLibtiff(Path("d.tif"));
  EXPECT_EQ(r.width, 7u);
  EXPECT_EQ(r.height, 5u);
  EXPECT_EQ(r.bits, 32);
  EXPECT_EQ(r.samples, 1);
  EXPECT_EQ(r.format, SAMPLEFORMAT_IEEEFP);
  EXPECT_EQ(r.photometric, PHOTOMETRIC_MINISBLACK);
  EXPECT_EQ(r.compression, COMPRESSION_NONE);
  EXPECT_EQ(r.planar, PLANARCONFIG_CONTIG);
  EXPECT_EQ(r.directories, 1);
  EXPECT_EQ(r.software, "filmcolor test");
  ASSERT_EQ(r.bytes.size(), values.size() * sizeof(float));
  for (std::size_t i = 0; i < values.size(); ++i) {
    float got;
    std::memcpy(&got, r.bytes.data() + i * sizeof(float), sizeof got);
    EXPECT_EQ(Bits(got), Bits(values[i])) << "sample " << i << ": " << got << " vs " << values[i];
  }
  // The project's decoder reads the same bits.
  const ImageRaster decoded = DecodeImageFile(Path("d.tif"));
  ASSERT_EQ(decoded.type, SampleType::kFloat32);
  ASSERT_EQ(decoded.channels, 1);
  ASSERT_EQ(decoded.f32.size(), values.size());
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(Bits(decoded.f32[i]), Bits(values[i])) << i;
}

TEST_F(TiffWriterTest, Uint8RoundTripsEveryCode) {
  const int w = 16, h = 16;
  std::vector<std::uint8_t> codes(w * h);
  for (std::size_t i = 0; i < codes.size(); ++i) codes[i] = static_cast<std::uint8_t>(255 - i);
  TiffMapInfo info;
  info.quantity = "mask code";
  info.display_range = std::make_pair(0.0, 6.0);
  WriteMapTiff(Path("m.tif"), w, h, codes, info);
  const ReadBack r = ReadWithLibtiff(Path("m.tif"));
  EXPECT_EQ(r.bits, 8);
  EXPECT_EQ(r.format, SAMPLEFORMAT_UINT);
  EXPECT_EQ(r.samples, 1);
  EXPECT_EQ(r.width, 16u);
  EXPECT_EQ(r.height, 16u);
  EXPECT_EQ(r.bytes, std::vector<unsigned char>(codes.begin(), codes.end()));
  const ImageRaster decoded = DecodeImageFile(Path("m.tif"));
  ASSERT_EQ(decoded.type, SampleType::kUint8);
  EXPECT_EQ(decoded.u8, codes);
  // Codes are not a physical value: no vunit; ImageJ's display range spans them.
  const auto keys = DescriptionKeys(r.description);
  EXPECT_EQ(keys.count("vunit"), 0u) << r.description;
  EXPECT_EQ(keys.at("min"), "0");
  EXPECT_EQ(keys.at("max"), "6");
  EXPECT_EQ(keys.at("quantity_unit"), "dimensionless");
  EXPECT_TRUE(r.software.empty());  // none given, none written
}

TEST_F(TiffWriterTest, LargeMapsAreWrittenInSeveralStrips) {
  // 300 × 500 float32 = 600 000 bytes: three strips of at most 256 KiB.
  const int w = 300, h = 500;
  const std::vector<float> values = AwkwardFloats(static_cast<std::size_t>(w) * h);
  WriteMapTiff(Path("big.tif"), w, h, values, ThicknessInfo());
  const ReadBack r = ReadWithLibtiff(Path("big.tif"));
  EXPECT_EQ(r.rows_per_strip, 218u);  // floor(262144 / 1200)
  EXPECT_EQ(r.strips, 3u);
  ASSERT_EQ(r.bytes.size(), values.size() * sizeof(float));
  EXPECT_EQ(std::memcmp(r.bytes.data(), values.data(), r.bytes.size()), 0);
  // A map narrower than a strip's worth in one row block.
  const std::vector<float> one(1, 3.5f);
  WriteMapTiff(Path("one.tif"), 1, 1, one, ThicknessInfo());
  const ReadBack r1 = ReadWithLibtiff(Path("one.tif"));
  EXPECT_EQ(r1.strips, 1u);
  EXPECT_EQ(r1.rows_per_strip, 1u);
}

TEST_F(TiffWriterTest, PixelSizeIsInTheResolutionTagsInPixelsPerCentimetre) {
  const std::vector<float> values(6, 1.0f);
  for (double pixel_um : {0.2, 0.65, 1.0, 12.5, 3e-4}) {
    TiffMapInfo info = ThicknessInfo();
    info.pixel_size_um = pixel_um;
    WriteMapTiff(Path("r.tif"), 3, 2, values, info);
    const ReadBack r = ReadWithLibtiff(Path("r.tif"));
    ASSERT_TRUE(r.has_resolution) << pixel_um;
    const double expected = 1e4 / pixel_um;  // pixels per centimetre
    EXPECT_NEAR(r.x_res, expected, expected * kResolutionRelTol) << pixel_um;
    EXPECT_NEAR(r.y_res, expected, expected * kResolutionRelTol) << pixel_um;
    EXPECT_TRUE(r.has_unit);
    EXPECT_EQ(r.res_unit, RESUNIT_CENTIMETER) << pixel_um;
    const auto keys = DescriptionKeys(r.description);
    EXPECT_EQ(keys.at("unit"), "um");
    EXPECT_DOUBLE_EQ(std::stod(keys.at("pixel_size_um")), pixel_um);
    EXPECT_EQ(keys.count("pixel_size"), 0u);
  }
  // 0.2 µm is 50 000 pixels per cm exactly, as a rational too.
  TiffMapInfo info = ThicknessInfo();
  WriteMapTiff(Path("r.tif"), 3, 2, values, info);
  EXPECT_EQ(ReadWithLibtiff(Path("r.tif")).x_res, 50000.0f);
}

TEST_F(TiffWriterTest, WithoutAPixelSizeThereAreNoResolutionTagsAndTheDescriptionSaysWhy) {
  TiffMapInfo info = ThicknessInfo();
  info.pixel_size_um.reset();
  info.no_pixel_size_reason = "invert was not given --pixel-size";
  WriteMapTiff(Path("u.tif"), 3, 2, std::vector<float>(6, 2.0f), info);
  const ReadBack r = ReadWithLibtiff(Path("u.tif"));
  EXPECT_FALSE(r.has_resolution);
  const auto keys = DescriptionKeys(r.description);
  EXPECT_EQ(keys.count("unit"), 0u) << r.description;  // ImageJ then shows pixels
  EXPECT_EQ(keys.count("pixel_size_um"), 0u);
  EXPECT_EQ(keys.at("pixel_size"), "unknown (invert was not given --pixel-size)");
}

TEST_F(TiffWriterTest, DescriptionFollowsImageJsConvention) {
  const TiffMapInfo info = ThicknessInfo();
  WriteMapTiff(Path("d.tif"), 2, 2, std::vector<float>(4, 0.5f), info);
  const ReadBack r = ReadWithLibtiff(Path("d.tif"));
  EXPECT_EQ(r.description, ImageJDescription(info, true));
  // ImageJ reads the description only when it starts with "ImageJ"; lines in this order.
  EXPECT_EQ(r.description,
            "ImageJ=1.11a\n"
            "images=1\n"
            "unit=um\n"
            "vunit=nm\n"
            "quantity=local film thickness D\n"
            "quantity_unit=nm\n"
            "pixel_size_um=0.2\n"
            "dataset=thickness_nm of result.h5\n"
            "masked=NaN\n");
  // A dimensionless float map has no vunit.
  TiffMapInfo de = info;
  de.value_unit.clear();
  const auto keys = DescriptionKeys(ImageJDescription(de, true));
  EXPECT_EQ(keys.count("vunit"), 0u);
  EXPECT_EQ(keys.at("quantity_unit"), "dimensionless");
}

TEST_F(TiffWriterTest, SameInputGivesTheSameBytes) {
  const std::vector<float> values = AwkwardFloats(40);
  WriteMapTiff(Path("a.tif"), 8, 5, values, ThicknessInfo());
  WriteMapTiff(Path("b.tif"), 8, 5, values, ThicknessInfo());
  std::ifstream a(Path("a.tif"), std::ios::binary), b(Path("b.tif"), std::ios::binary);
  const std::string bytes_a(std::istreambuf_iterator<char>(a), {}), bytes_b(std::istreambuf_iterator<char>(b), {});
  EXPECT_EQ(bytes_a, bytes_b);  // no time stamp
}

TEST_F(TiffWriterTest, RefusesAnUnwritablePathAndBadDescriptions) {
  const std::vector<float> values(4, 1.0f);
  try {
    WriteMapTiff(Path("no_such_folder/x.tif"), 2, 2, values, ThicknessInfo());
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("no_such_folder/x.tif"), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
  EXPECT_FALSE(fs::exists(Path("no_such_folder")));
  // A value with '=' (tifffile would drop the line), a key with a space, a
  // non-ASCII value: programming errors, caught before any file is made.
  for (const auto& [key, value] : std::vector<std::pair<std::string, std::string>>{
           {"note", "D = D0 + L tan"}, {"a key", "x"}, {"note", "\xc2\xb5m"}, {"note", "a\\b"}, {"", "x"}}) {
    TiffMapInfo info = ThicknessInfo();
    info.notes = {{key, value}};
    EXPECT_THROW(WriteMapTiff(Path("bad.tif"), 2, 2, values, info), std::logic_error) << key << "=" << value;
    EXPECT_FALSE(fs::exists(Path("bad.tif")));
  }
  TiffMapInfo info = ThicknessInfo();
  info.pixel_size_um = 0.0;
  EXPECT_THROW(WriteMapTiff(Path("bad.tif"), 2, 2, values, info), std::logic_error);
  info.pixel_size_um = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(WriteMapTiff(Path("bad.tif"), 2, 2, values, info), std::logic_error);
  EXPECT_THROW(WriteMapTiff(Path("bad.tif"), 3, 2, values, ThicknessInfo()), std::logic_error);  // 4 values, 6 pixels
}

}  // namespace
}  // namespace filmcolor
