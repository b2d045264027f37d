// The image codecs (common/io/image_codecs.h), each checked against something
// independent of the code under test:
//  - decoders against files written here through libpng's and libtiff's own
//    write paths (every PNG colour type and depth, interlaced; TIFF sample
//    types, channel counts, strips and tiles, planar, both byte orders,
//    compressions and predictors, the RGBA fallback), against BMPs built byte
//    by byte from Microsoft's layout and against checked-in files written by
//    PIL (BMP, JPEG), with known pixel values;
//  - encoders by bit-exact round trips and by reading their files back with
//    libpng's and libtiff's plain readers (byte order and tags as the
//    specifications say);
//  - refusals: every prefix of each kind of file (a file cut at any offset),
//    seeded random byte damage, unsupported variants; each a one-line
//    ImageDecodeError naming the file, nothing printed on stderr;
//  - work in proportion to the file: headers patched to claim more
//    than the file's bytes can decode to (deflate's 1032:1 for PNG, a bit per
//    8 x 8 block for Huffman JPEG) refused before decoding, and the memory
//    limit (common/io/read_limits.h) against the bytes each decoder holds,
//    worked out here from the file formats' layouts: exactly that many bytes
//    decode, one fewer is refused.
#include <gtest/gtest.h>
#include <png.h>
#include <tiffio.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "common/io/image_codecs.h"
#include "common/io/read_limits.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

// ---------------------------------------------------------------------------
// Files written by PIL (checked in)

// Written by PIL 9.4: an 8x8 RGB JPEG, quality 100, 4:4:4, optimised Huffman tables (395 bytes); 4x4
// quadrants (200, 40, 40), (40, 200, 40) / (40, 40, 200), (128, 128, 128).
const Bytes kJpegColour = {
    0xff, 0xd8, 0xff, 0xe0, 0x00, 0x10, 0x4a, 0x46, 0x49, 0x46, 0x00, 0x01, 0x01, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00,
    0x00, 0xff, 0xdb, 0x00, 0x43, 0x00, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0xff, 0xdb, 0x00, 0x43, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0xff, 0xc0, 0x00, 0x11, 0x08, 0x00, 0x08, 0x00, 0x08, 0x03, 0x01, 0x11, 0x00,
    0x02, 0x11, 0x01, 0x03, 0x11, 0x01, 0xff, 0xc4, 0x00, 0x14, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x08, 0xff, 0xc4, 0x00, 0x21, 0x10, 0x00, 0x02, 0x01, 0x00, 0x0b,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x12, 0x14, 0x16, 0x04, 0x07, 0x08, 0x13, 0x17,
    0x22, 0x25, 0x42, 0x44, 0x62, 0x64, 0xff, 0xc4, 0x00, 0x14, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xff, 0xc4, 0x00, 0x28, 0x11, 0x00, 0x01, 0x03, 0x01, 0x03,
    0x0d, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x15, 0x13, 0x16, 0x17, 0x14, 0x06, 0x08, 0x44,
    0x05, 0x09, 0x19, 0x23, 0x24, 0x25, 0x27, 0x43, 0x47, 0x63, 0x64, 0x65, 0x66, 0xff, 0xda, 0x00, 0x0c, 0x03, 0x01,
    0x00, 0x02, 0x11, 0x03, 0x11, 0x00, 0x3f, 0x00, 0x17, 0xd8, 0xb6, 0xb0, 0x64, 0xf8, 0x95, 0xa4, 0x22, 0x8c, 0x3b,
    0x9e, 0xcd, 0xeb, 0x32, 0xaf, 0x15, 0x1c, 0x01, 0x7e, 0xe4, 0x7b, 0x47, 0x32, 0xf8, 0x19, 0xb7, 0x62, 0x68, 0xf3,
    0x8c, 0xc7, 0xcf, 0xbb, 0x7a, 0x76, 0x2a, 0x90, 0x53, 0x67, 0xee, 0xb2, 0x92, 0xeb, 0x92, 0xec, 0xa4, 0x8f, 0x31,
    0x4d, 0x5a, 0xfe, 0x76, 0xbf, 0x48, 0x3c, 0x55, 0xbb, 0xa2, 0x38, 0x8d, 0xf3, 0x8b, 0x7f, 0x38, 0x1f, 0xcc, 0xff,
    0x00, 0x1a, 0xc5, 0x89, 0x12, 0xcb, 0xf6, 0x55, 0xe4, 0xb0, 0x74, 0x7b, 0x57, 0xff, 0xd9,
};
// Written by PIL 9.4: an 8x8 grey JPEG, quality 100 (168 bytes); left half 77, right half 180.
const Bytes kJpegGrey = {
    0xff, 0xd8, 0xff, 0xe0, 0x00, 0x10, 0x4a, 0x46, 0x49, 0x46, 0x00, 0x01, 0x01, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00,
    0x00, 0xff, 0xdb, 0x00, 0x43, 0x00, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0xff, 0xc0, 0x00, 0x0b, 0x08, 0x00,
    0x08, 0x00, 0x08, 0x01, 0x01, 0x11, 0x00, 0xff, 0xc4, 0x00, 0x14, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x03, 0xff, 0xc4, 0x00, 0x18, 0x10, 0x00, 0x02, 0x03, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x09, 0x48, 0x87, 0xc7, 0xff, 0xda,
    0x00, 0x08, 0x01, 0x01, 0x00, 0x00, 0x3f, 0x00, 0x45, 0x15, 0x20, 0xea, 0x7d, 0x28, 0xff, 0xd9,
};
// Written by PIL 9.4: an 8x8 CMYK JPEG (177 bytes).
const Bytes kJpegCmyk = {
    0xff, 0xd8, 0xff, 0xee, 0x00, 0x0e, 0x41, 0x64, 0x6f, 0x62, 0x65, 0x00, 0x64, 0x00, 0x00, 0x00, 0x00, 0x00, 0xff,
    0xdb, 0x00, 0x43, 0x00, 0x08, 0x06, 0x06, 0x07, 0x06, 0x05, 0x08, 0x07, 0x07, 0x07, 0x09, 0x09, 0x08, 0x0a, 0x0c,
    0x14, 0x0d, 0x0c, 0x0b, 0x0b, 0x0c, 0x19, 0x12, 0x13, 0x0f, 0x14, 0x1d, 0x1a, 0x1f, 0x1e, 0x1d, 0x1a, 0x1c, 0x1c,
    0x20, 0x24, 0x2e, 0x27, 0x20, 0x22, 0x2c, 0x23, 0x1c, 0x1c, 0x28, 0x37, 0x29, 0x2c, 0x30, 0x31, 0x34, 0x34, 0x34,
    0x1f, 0x27, 0x39, 0x3d, 0x38, 0x32, 0x3c, 0x2e, 0x33, 0x34, 0x32, 0xff, 0xc0, 0x00, 0x14, 0x08, 0x00, 0x08, 0x00,
    0x08, 0x04, 0x43, 0x11, 0x00, 0x4d, 0x11, 0x00, 0x59, 0x11, 0x00, 0x4b, 0x11, 0x00, 0xff, 0xc4, 0x00, 0x15, 0x00,
    0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x07, 0x05, 0xff,
    0xc4, 0x00, 0x14, 0x10, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0xff, 0xda, 0x00, 0x0e, 0x04, 0x43, 0x00, 0x4d, 0x00, 0x59, 0x00, 0x4b, 0x00, 0x00, 0x3f, 0x00, 0x7f,
    0x26, 0xad, 0x9d, 0x5f, 0xff, 0xd9,
};
// Written by PIL 9.4: a 2x2 24-bit BMP (70 bytes); red, green / blue, (10, 20, 30).
const Bytes kBmp24 = {
    0x42, 0x4d, 0x46, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x36, 0x00, 0x00, 0x00, 0x28, 0x00, 0x00, 0x00, 0x02,
    0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x01, 0x00, 0x18, 0x00, 0x00, 0x00, 0x00, 0x00, 0x10, 0x00, 0x00, 0x00,
    0xc4, 0x0e, 0x00, 0x00, 0xc4, 0x0e, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xff, 0x00, 0x00,
    0x1e, 0x14, 0x0a, 0x00, 0x00, 0x00, 0x00, 0xff, 0x00, 0xff, 0x00, 0x00, 0x00,
};

// ---------------------------------------------------------------------------
// Shared helpers

// Expects DecodeImage to refuse `bytes` with one line "NAME: ..." holding
// every `parts`, printing nothing on stderr.
::testing::AssertionResult RefusedCleanly(const Bytes& bytes, const std::string& name,
                                          const std::vector<std::string>& parts = {}, const ReadLimits& limits = {}) {
  ::testing::internal::CaptureStderr();
  std::string message;
  bool refused = false;
  try {
    DecodeImage(bytes.data(), bytes.size(), name, limits);
  } catch (const ImageDecodeError& e) {
    refused = true;
    message = e.what();
  }
  const std::string printed = ::testing::internal::GetCapturedStderr();
  if (!refused) return ::testing::AssertionFailure() << "decoded " << bytes.size() << " bytes without error";
  if (message.rfind(name + ": ", 0) != 0) return ::testing::AssertionFailure() << "'" << message << "' lacks the name";
  if (message.find('\n') != std::string::npos)
    return ::testing::AssertionFailure() << "'" << message << "' has 2 lines";
  if (!printed.empty()) return ::testing::AssertionFailure() << "printed on stderr: " << printed;
  for (const std::string& part : parts)
    if (message.find(part) == std::string::npos)
      return ::testing::AssertionFailure() << "'" << message << "' lacks '" << part << "'";
  return ::testing::AssertionSuccess() << message;
}

ImageRaster Decode(const Bytes& bytes, const std::string& name = "memory") {
  return DecodeImage(bytes.data(), bytes.size(), name);
}

// The samples of `r` as bytes in native order.
Bytes NativeBytes(const ImageRaster& r) {
  const auto* begin = [&]() -> const std::uint8_t* {
    switch (r.type) {
      case SampleType::kUint8: return r.u8.data();
      case SampleType::kUint16: return reinterpret_cast<const std::uint8_t*>(r.u16.data());
      case SampleType::kFloat32: return reinterpret_cast<const std::uint8_t*>(r.f32.data());
      case SampleType::kFloat64: return reinterpret_cast<const std::uint8_t*>(r.f64.data());
    }
    return nullptr;
  }();
  std::size_t bytes = 1;
  if (r.type == SampleType::kUint16) bytes = 2;
  if (r.type == SampleType::kFloat32) bytes = 4;
  if (r.type == SampleType::kFloat64) bytes = 8;
  return Bytes(begin, begin + r.sample_count() * bytes);
}

// Same shape and the same bits in every sample (NaN payloads included).
::testing::AssertionResult SameRaster(const ImageRaster& a, const ImageRaster& b) {
  if (a.width != b.width || a.height != b.height || a.channels != b.channels || a.type != b.type)
    return ::testing::AssertionFailure() << a.width << "x" << a.height << "x" << a.channels << " "
                                         << SampleTypeName(a.type) << " vs " << b.width << "x" << b.height << "x"
                                         << b.channels << " " << SampleTypeName(b.type);
  const Bytes x = NativeBytes(a), y = NativeBytes(b);
  for (std::size_t i = 0; i < x.size(); ++i)
    if (x[i] != y[i]) return ::testing::AssertionFailure() << "byte " << i << " differs";
  return ::testing::AssertionSuccess();
}

// Seeded random samples over each type's whole range; floats include NaN,
// ±inf, -0, subnormals.
ImageRaster RandomRaster(int width, int height, int channels, SampleType type, unsigned seed) {
  ImageRaster r = MakeRaster(width, height, channels, type);
  std::mt19937 rng(seed);
  for (auto& v : r.u8) v = static_cast<std::uint8_t>(rng() & 0xFFu);
  for (auto& v : r.u16) v = static_cast<std::uint16_t>(rng() & 0xFFFFu);
  std::uniform_real_distribution<double> uniform(-1e6, 1e6);
  const double specials[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                             -std::numeric_limits<double>::infinity(), -0.0, 1e-310, 0.1};
  for (std::size_t i = 0; i < r.f32.size(); ++i)
    r.f32[i] = i < 6 ? static_cast<float>(i == 4 ? 1e-40 : specials[i]) : static_cast<float>(uniform(rng));
  for (std::size_t i = 0; i < r.f64.size(); ++i) r.f64[i] = i < 6 ? specials[i] : uniform(rng);
  return r;
}

const SampleType kAllTypes[] = {SampleType::kUint8, SampleType::kUint16, SampleType::kFloat32, SampleType::kFloat64};

std::size_t SampleSize(SampleType type) {
  return type == SampleType::kUint8 ? 1 : type == SampleType::kUint16 ? 2 : type == SampleType::kFloat32 ? 4 : 8;
}

// A scratch file path, unique per process and call.
std::string TempPath(const std::string& stem) {
  static int counter = 0;
  return (fs::temp_directory_path() /
          ("filmcolor_test_image_codecs_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + stem))
      .string();
}

Bytes ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// ---------------------------------------------------------------------------
// libpng's own writer and reader (the test's independent PNG path)

struct PngFixture {
  int width = 0, height = 0, bit_depth = 8, color_type = PNG_COLOR_TYPE_RGB;
  bool interlaced = false;
  std::vector<png_color> palette;
  std::vector<png_byte> palette_alpha;  // tRNS of a palette image
  bool colour_key = false;              // tRNS of a grey or RGB image
  png_color_16 key{};
  std::vector<unsigned> samples;  // [y][x][c] at bit_depth
};

int PngChannels(int color_type) {
  switch (color_type) {
    case PNG_COLOR_TYPE_GRAY: case PNG_COLOR_TYPE_PALETTE: return 1;
    case PNG_COLOR_TYPE_GRAY_ALPHA: return 2;
    case PNG_COLOR_TYPE_RGB: return 3;
    default: return 4;
  }
}

// Rows as the PNG specification stores them: samples below 8 bits packed from
// the most significant bit, 16-bit samples big-endian.
std::vector<Bytes> PackPngRows(const PngFixture& f) {
  const std::size_t per_row = static_cast<std::size_t>(f.width) * static_cast<std::size_t>(PngChannels(f.color_type));
  std::vector<Bytes> rows(static_cast<std::size_t>(f.height),
                          Bytes((per_row * static_cast<std::size_t>(f.bit_depth) + 7) / 8, 0));
  for (std::size_t y = 0; y < rows.size(); ++y)
    for (std::size_t i = 0; i < per_row; ++i) {
      const unsigned v = f.samples[y * per_row + i];
      if (f.bit_depth == 16) {
        rows[y][2 * i] = static_cast<std::uint8_t>(v >> 8);
        rows[y][2 * i + 1] = static_cast<std::uint8_t>(v & 0xFFu);
      } else {
        const std::size_t bit = i * static_cast<std::size_t>(f.bit_depth);
        const auto shift = static_cast<unsigned>(8 - f.bit_depth - static_cast<int>(bit % 8));
        rows[y][bit / 8] = static_cast<std::uint8_t>(rows[y][bit / 8] | (v << shift));
      }
    }
  return rows;
}

void AppendPngBytes(png_structp png, png_bytep data, std::size_t n) {
  auto* out = static_cast<Bytes*>(png_get_io_ptr(png));
  out->insert(out->end(), data, data + n);
}

bool WritePngFixtureJmp(png_structp png, png_infop info, const PngFixture* f, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_set_IHDR(png, info, static_cast<png_uint_32>(f->width), static_cast<png_uint_32>(f->height), f->bit_depth,
               f->color_type, f->interlaced ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  if (!f->palette.empty()) png_set_PLTE(png, info, f->palette.data(), static_cast<int>(f->palette.size()));
  if (!f->palette_alpha.empty())
    png_set_tRNS(png, info, f->palette_alpha.data(), static_cast<int>(f->palette_alpha.size()), nullptr);
  if (f->colour_key) png_set_tRNS(png, info, nullptr, 0, &f->key);
  png_write_info(png, info);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  return true;
}

Bytes LibpngWrite(const PngFixture& f) {
  Bytes out;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_set_write_fn(png, &out, AppendPngBytes, nullptr);
  std::vector<Bytes> rows = PackPngRows(f);
  std::vector<png_bytep> pointers;
  for (Bytes& row : rows) pointers.push_back(row.data());
  const bool ok = WritePngFixtureJmp(png, info, &f, pointers.data());
  png_destroy_write_struct(&png, &info);
  EXPECT_TRUE(ok) << "libpng could not write the fixture";
  return out;
}

struct RawPng {
  png_uint_32 width = 0, height = 0;
  int bit_depth = 0, color_type = 0;
  std::vector<Bytes> rows;  // as stored
};

struct PngMemory {
  const Bytes* bytes;
  std::size_t pos;
};

void ReadPngBytes(png_structp png, png_bytep out, std::size_t n) {
  auto* m = static_cast<PngMemory*>(png_get_io_ptr(png));
  if (n > m->bytes->size() - m->pos) png_error(png, "end of data");
  std::memcpy(out, m->bytes->data() + m->pos, n);
  m->pos += n;
}

bool ReadRawPngJmp(png_structp png, png_infop info) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_png(png, info, PNG_TRANSFORM_IDENTITY, nullptr);
  return true;
}

// libpng's reader without transformations: the rows exactly as stored.
RawPng LibpngReadRaw(const Bytes& bytes) {
  RawPng raw;
  PngMemory memory{&bytes, 0};
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_set_read_fn(png, &memory, ReadPngBytes);
  if (ReadRawPngJmp(png, info)) {
    raw.width = png_get_image_width(png, info);
    raw.height = png_get_image_height(png, info);
    raw.bit_depth = png_get_bit_depth(png, info);
    raw.color_type = png_get_color_type(png, info);
    png_bytepp rows = png_get_rows(png, info);
    const std::size_t row_bytes = png_get_rowbytes(png, info);
    for (png_uint_32 y = 0; y < raw.height; ++y) raw.rows.emplace_back(rows[y], rows[y] + row_bytes);
  }
  png_destroy_read_struct(&png, &info, nullptr);
  return raw;
}

// ---------------------------------------------------------------------------
// libtiff's own writer (the test's independent TIFF path)

struct TiffFixture {
  int width = 0, height = 0, samples = 1;
  std::uint16_t bits = 8, format = SAMPLEFORMAT_UINT, photometric = PHOTOMETRIC_MINISBLACK;
  std::uint16_t planar = PLANARCONFIG_CONTIG, compression = COMPRESSION_NONE, predictor = PREDICTOR_NONE;
  std::uint16_t orientation = ORIENTATION_TOPLEFT;
  bool tiled = false;        // 16 x 16 tiles
  std::uint32_t rows_per_strip = 3;
  bool big_endian = false;
  std::vector<std::uint16_t> extra;     // ExtraSamples types
  std::vector<std::uint16_t> colormap;  // R, G, B curves of 2^bits entries each
  Bytes pixels;  // [y][x][s] in native byte order; for bits < 8 rows packed from the MSB (contiguous strips only)
};

std::size_t TiffRowBytes(const TiffFixture& f) {
  return (static_cast<std::size_t>(f.width) * static_cast<std::size_t>(f.samples) * f.bits + 7) / 8;
}

void SetTiffFixtureTags(TIFF* tif, const TiffFixture& f) {
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(f.width));
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(f.height));
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, static_cast<std::uint16_t>(f.samples));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, f.bits);
  TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, f.format);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, f.photometric);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, f.planar);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, f.compression);
  TIFFSetField(tif, TIFFTAG_ORIENTATION, f.orientation);
  if (f.predictor != PREDICTOR_NONE) TIFFSetField(tif, TIFFTAG_PREDICTOR, f.predictor);
  if (!f.extra.empty())
    TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, static_cast<std::uint16_t>(f.extra.size()), f.extra.data());
  if (f.photometric == PHOTOMETRIC_SEPARATED) TIFFSetField(tif, TIFFTAG_INKSET, INKSET_CMYK);
  if (!f.colormap.empty()) {
    const std::size_t n = f.colormap.size() / 3;
    TIFFSetField(tif, TIFFTAG_COLORMAP, f.colormap.data(), f.colormap.data() + n, f.colormap.data() + 2 * n);
  }
  if (f.tiled) {
    TIFFSetField(tif, TIFFTAG_TILEWIDTH, 16u);
    TIFFSetField(tif, TIFFTAG_TILELENGTH, 16u);
  } else {
    TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, f.rows_per_strip);
  }
}

// Sample s of pixel (x, y) copied to `out` (sample-sized).
void CopyFixtureSample(const TiffFixture& f, int x, int y, int s, std::uint8_t* out) {
  const std::size_t size = f.bits / 8u;
  const auto pixel = static_cast<std::size_t>(y) * static_cast<std::size_t>(f.width) + static_cast<std::size_t>(x);
  const std::size_t at = (pixel * static_cast<std::size_t>(f.samples) + static_cast<std::size_t>(s)) * size;
  std::memcpy(out, f.pixels.data() + at, size);
}

void WriteTiffFixtureTiles(TIFF* tif, const TiffFixture& f) {
  const int planes = f.planar == PLANARCONFIG_SEPARATE ? f.samples : 1;
  const int per_pixel = f.planar == PLANARCONFIG_SEPARATE ? 1 : f.samples;
  const std::size_t size = f.bits / 8u;
  for (int plane = 0; plane < planes; ++plane)
    for (int y0 = 0; y0 < f.height; y0 += 16)
      for (int x0 = 0; x0 < f.width; x0 += 16) {
        Bytes tile(16 * 16 * static_cast<std::size_t>(per_pixel) * size, 0);
        for (int y = y0; y < std::min(y0 + 16, f.height); ++y)
          for (int x = x0; x < std::min(x0 + 16, f.width); ++x)
            for (int s = 0; s < per_pixel; ++s) {
              const auto in_tile = static_cast<std::size_t>(((y - y0) * 16 + (x - x0)) * per_pixel + s);
              const std::size_t at = in_tile * size;
              CopyFixtureSample(f, x, y, planes > 1 ? plane : s, tile.data() + at);
            }
        const ttile_t index = TIFFComputeTile(tif, static_cast<std::uint32_t>(x0), static_cast<std::uint32_t>(y0), 0,
                                              static_cast<std::uint16_t>(plane));
        EXPECT_GE(TIFFWriteEncodedTile(tif, index, tile.data(), static_cast<tmsize_t>(tile.size())), 0);
      }
}

void WriteTiffFixtureStrips(TIFF* tif, const TiffFixture& f) {
  if (f.planar == PLANARCONFIG_CONTIG) {
    const std::size_t row_bytes = TiffRowBytes(f);
    for (int y = 0; y < f.height; ++y) {
      Bytes row(f.pixels.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * row_bytes),
                f.pixels.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y + 1) * row_bytes));
      EXPECT_EQ(TIFFWriteScanline(tif, row.data(), static_cast<std::uint32_t>(y), 0), 1);
    }
    return;
  }
  const std::size_t size = f.bits / 8u;
  for (int s = 0; s < f.samples; ++s)
    for (int y = 0; y < f.height; ++y) {
      Bytes row(static_cast<std::size_t>(f.width) * size);
      for (int x = 0; x < f.width; ++x) CopyFixtureSample(f, x, y, s, row.data() + static_cast<std::size_t>(x) * size);
      EXPECT_EQ(TIFFWriteScanline(tif, row.data(), static_cast<std::uint32_t>(y), static_cast<std::uint16_t>(s)), 1);
    }
}

Bytes LibtiffWrite(const TiffFixture& f) {
  const std::string path = TempPath(".tif");
  TIFF* tif = TIFFOpen(path.c_str(), f.big_endian ? "wb" : "wl");
  EXPECT_NE(tif, nullptr);
  if (!tif) return {};
  SetTiffFixtureTags(tif, f);
  if (f.tiled) WriteTiffFixtureTiles(tif, f);
  else WriteTiffFixtureStrips(tif, f);
  TIFFClose(tif);
  Bytes bytes = ReadFileBytes(path);
  fs::remove(path);
  return bytes;
}

// A fixture holding `r`'s samples (8/16-bit unsigned or 32/64-bit float).
TiffFixture FixtureOf(const ImageRaster& r) {
  TiffFixture f;
  f.width = r.width;
  f.height = r.height;
  f.samples = r.channels;
  f.bits = static_cast<std::uint16_t>(8 * SampleSize(r.type));
  f.format = r.type == SampleType::kUint8 || r.type == SampleType::kUint16 ? SAMPLEFORMAT_UINT : SAMPLEFORMAT_IEEEFP;
  f.photometric = r.channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK;
  if (r.channels == 2 || r.channels == 4) f.extra = {EXTRASAMPLE_UNASSALPHA};
  f.pixels = NativeBytes(r);
  return f;
}

// ---------------------------------------------------------------------------
// PNG decoding: files written by libpng

// A fixture of random samples at its bit depth.
PngFixture RandomPng(int color_type, int bit_depth, bool interlaced, unsigned seed) {
  PngFixture f;
  f.width = 11;
  f.height = 6;
  f.color_type = color_type;
  f.bit_depth = bit_depth;
  f.interlaced = interlaced;
  std::mt19937 rng(seed);
  const std::size_t n = static_cast<std::size_t>(f.width * f.height * PngChannels(color_type));
  const unsigned top = (1u << bit_depth) - 1u;
  for (std::size_t i = 0; i < n; ++i) f.samples.push_back(static_cast<unsigned>(rng()) & top);
  return f;
}

TEST(DecodePng, EveryDirectColourTypeAndDepthExactly) {
  struct Case {
    int color_type, channels;
  };
  for (const Case c : {Case{PNG_COLOR_TYPE_GRAY, 1}, Case{PNG_COLOR_TYPE_GRAY_ALPHA, 2}, Case{PNG_COLOR_TYPE_RGB, 3},
                       Case{PNG_COLOR_TYPE_RGBA, 4}})
    for (const int depth : {8, 16})
      for (const bool interlaced : {false, true}) {
        SCOPED_TRACE(::testing::Message() << "colour type " << c.color_type << ", " << depth << " bit"
                                          << (interlaced ? ", Adam7" : ""));
        const PngFixture f = RandomPng(c.color_type, depth, interlaced, static_cast<unsigned>(c.channels * depth));
        const ImageRaster r = Decode(LibpngWrite(f));
        EXPECT_EQ(r.width, f.width);
        EXPECT_EQ(r.height, f.height);
        EXPECT_EQ(r.channels, c.channels);
        ASSERT_EQ(r.type, depth == 8 ? SampleType::kUint8 : SampleType::kUint16);
        const std::vector<unsigned> got = depth == 8 ? std::vector<unsigned>(r.u8.begin(), r.u8.end())
                                                     : std::vector<unsigned>(r.u16.begin(), r.u16.end());
        EXPECT_EQ(got, f.samples);
      }
}

TEST(DecodePng, LowBitGreyScalesTo8Bit) {
  // PNG §13.12: a sample v of depth d means v / (2^d − 1) of full scale.
  for (const int depth : {1, 2, 4}) {
    SCOPED_TRACE(depth);
    const PngFixture f = RandomPng(PNG_COLOR_TYPE_GRAY, depth, false, static_cast<unsigned>(depth));
    const ImageRaster r = Decode(LibpngWrite(f));
    ASSERT_EQ(r.type, SampleType::kUint8);
    ASSERT_EQ(r.channels, 1);
    const unsigned top = (1u << depth) - 1u;
    for (std::size_t i = 0; i < f.samples.size(); ++i) EXPECT_EQ(r.u8[i], f.samples[i] * 255u / top) << i;
  }
}

TEST(DecodePng, PaletteBecomesRgbAndItsTransparencyAlpha) {
  for (const int depth : {1, 2, 4, 8})
    for (const bool transparent : {false, true}) {
      SCOPED_TRACE(::testing::Message() << depth << " bit" << (transparent ? " with tRNS" : ""));
      PngFixture f = RandomPng(PNG_COLOR_TYPE_PALETTE, depth, false, static_cast<unsigned>(depth + 100));
      std::mt19937 rng(static_cast<unsigned>(depth));
      for (unsigned i = 0; i < (1u << depth); ++i)
        f.palette.push_back({static_cast<png_byte>(rng()), static_cast<png_byte>(rng()), static_cast<png_byte>(rng())});
      if (transparent) f.palette_alpha = {0, 128};  // entries beyond are opaque
      const ImageRaster r = Decode(LibpngWrite(f));
      const int channels = transparent ? 4 : 3;
      ASSERT_EQ(r.channels, channels);
      ASSERT_EQ(r.type, SampleType::kUint8);
      for (std::size_t i = 0; i < f.samples.size(); ++i) {
        const png_color& p = f.palette[f.samples[i]];
        const std::uint8_t* got = r.u8.data() + i * static_cast<std::size_t>(channels);
        EXPECT_EQ(got[0], p.red);
        EXPECT_EQ(got[1], p.green);
        EXPECT_EQ(got[2], p.blue);
        if (transparent) {
          EXPECT_EQ(got[3], f.samples[i] < 2 ? f.palette_alpha[f.samples[i]] : 255) << i;
        }
      }
    }
}

TEST(DecodePng, ColourKeyBecomesAlpha) {
  PngFixture grey = RandomPng(PNG_COLOR_TYPE_GRAY, 8, false, 5);
  grey.colour_key = true;
  grey.key.gray = static_cast<png_uint_16>(grey.samples[3]);
  const ImageRaster g = Decode(LibpngWrite(grey));
  ASSERT_EQ(g.channels, 2);
  for (std::size_t i = 0; i < grey.samples.size(); ++i) {
    EXPECT_EQ(g.u8[2 * i], grey.samples[i]);
    EXPECT_EQ(g.u8[2 * i + 1], grey.samples[i] == grey.key.gray ? 0 : 255);
  }
  PngFixture rgb = RandomPng(PNG_COLOR_TYPE_RGB, 16, false, 6);
  rgb.colour_key = true;
  rgb.key.red = static_cast<png_uint_16>(rgb.samples[0]);
  rgb.key.green = static_cast<png_uint_16>(rgb.samples[1]);
  rgb.key.blue = static_cast<png_uint_16>(rgb.samples[2]);
  const ImageRaster c = Decode(LibpngWrite(rgb));
  ASSERT_EQ(c.channels, 4);
  ASSERT_EQ(c.type, SampleType::kUint16);
  EXPECT_EQ(c.u16[3], 0) << "the keyed first pixel is transparent";
  EXPECT_EQ(c.u16[0], rgb.samples[0]);
  EXPECT_EQ(c.u16[7], 65535);
}

// ---------------------------------------------------------------------------
// TIFF decoding: files written by libtiff

TEST(DecodeTiff, EveryTypeChannelCountLayoutByteOrderAndCompressionExactly) {
  // 37 x 21 with 3-row strips or 16 x 16 tiles: partial strips and tiles at
  // the right and bottom edges.
  int cases = 0;
  for (const SampleType type : kAllTypes)
    for (int channels = 1; channels <= 4; ++channels)
      for (const bool tiled : {false, true})
        for (const bool planar : {false, true})
          for (const bool big_endian : {false, true})
            for (const int compression : {COMPRESSION_NONE, COMPRESSION_LZW, COMPRESSION_ADOBE_DEFLATE}) {
              const bool is_float = type == SampleType::kFloat32 || type == SampleType::kFloat64;
              // libtiff 4.5.0's own writer and reader do not round-trip big-endian files with the
              // floating-point predictor (TIFFWriteScanline then TIFFReadScanline give other values),
              // so that combination has no independent fixture here.
              if (is_float && big_endian && compression != COMPRESSION_NONE) continue;
              const ImageRaster expected = RandomRaster(37, 21, channels, type, static_cast<unsigned>(cases++));
              TiffFixture f = FixtureOf(expected);
              f.tiled = tiled;
              f.planar = planar ? PLANARCONFIG_SEPARATE : PLANARCONFIG_CONTIG;
              f.big_endian = big_endian;
              f.compression = static_cast<std::uint16_t>(compression);
              if (compression != COMPRESSION_NONE)  // the horizontal and floating-point predictors
                f.predictor = f.format == SAMPLEFORMAT_IEEEFP ? PREDICTOR_FLOATINGPOINT : PREDICTOR_HORIZONTAL;
              SCOPED_TRACE(::testing::Message() << SampleTypeName(type) << ", " << channels << " channels, "
                                                << (tiled ? "tiles" : "strips") << (planar ? ", planar" : "")
                                                << (big_endian ? ", big-endian" : "") << ", compression "
                                                << compression);
              EXPECT_TRUE(SameRaster(Decode(LibtiffWrite(f)), expected));
            }
  EXPECT_EQ(cases, 4 * 4 * 2 * 2 * 2 * 3 - 2 * 4 * 2 * 2 * 2);
}

// An 8-bit fixture of `samples` per pixel with the given values.
TiffFixture Tiff8(int width, int height, int samples, std::uint16_t photometric, const Bytes& pixels) {
  TiffFixture f;
  f.width = width;
  f.height = height;
  f.samples = samples;
  f.photometric = photometric;
  f.pixels = pixels;
  return f;
}

TEST(DecodeTiff, PaletteThroughRgbaFallback) {
  // TIFF 6.0 §5: ColorMap values are 16-bit; libtiff scales them to 8 bits.
  TiffFixture f = Tiff8(3, 2, 1, PHOTOMETRIC_PALETTE, {0, 1, 2, 2, 1, 0});
  f.colormap.assign(3 * 256, 0);
  const std::uint8_t rgb[3][3] = {{255, 0, 0}, {10, 20, 30}, {0, 0, 255}};
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t c = 0; c < 3; ++c) f.colormap[c * 256 + i] = static_cast<std::uint16_t>(rgb[i][c] * 257);
  const ImageRaster r = Decode(LibtiffWrite(f));
  ASSERT_EQ(r.channels, 3);
  ASSERT_EQ(r.type, SampleType::kUint8);
  const Bytes expected = {255, 0, 0, 10, 20, 30, 0, 0, 255, 0, 0, 255, 10, 20, 30, 255, 0, 0};
  EXPECT_EQ(r.u8, expected);

  // 4-bit indices, two per byte from the high nibble.
  TiffFixture four = Tiff8(3, 1, 1, PHOTOMETRIC_PALETTE, {0x12, 0x00});
  four.bits = 4;
  four.colormap.assign(3 * 16, 0);
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t c = 0; c < 3; ++c) four.colormap[c * 16 + i] = static_cast<std::uint16_t>(rgb[i][c] * 257);
  EXPECT_EQ(Decode(LibtiffWrite(four)).u8, (Bytes{10, 20, 30, 0, 0, 255, 255, 0, 0}));
}

TEST(DecodeTiff, MinIsWhiteBilevelAndCmykThroughRgbaFallback) {
  const ImageRaster white = Decode(LibtiffWrite(Tiff8(3, 1, 1, PHOTOMETRIC_MINISWHITE, {0, 100, 255})));
  EXPECT_EQ(white.channels, 1);
  EXPECT_EQ(white.u8, (Bytes{255, 155, 0}));

  TiffFixture bilevel = Tiff8(10, 1, 1, PHOTOMETRIC_MINISBLACK, {0xA0, 0x40});  // 1010000001
  bilevel.bits = 1;
  const ImageRaster b = Decode(LibtiffWrite(bilevel));
  EXPECT_EQ(b.channels, 1);
  EXPECT_EQ(b.u8, (Bytes{255, 0, 255, 0, 0, 0, 0, 0, 0, 255}));

  // CMYK: libtiff's R = (255 − K)(255 − C) / 255, exact at 0 and 255.
  const Bytes c_m_k = {0, 0, 0, 0, 255, 0, 0, 0, 0, 255, 0, 0, 0, 0, 0, 255};
  const ImageRaster cmyk = Decode(LibtiffWrite(Tiff8(4, 1, 4, PHOTOMETRIC_SEPARATED, c_m_k)));
  EXPECT_EQ(cmyk.channels, 3);
  EXPECT_EQ(cmyk.u8, (Bytes{255, 255, 255, 0, 255, 255, 255, 0, 255, 0, 0, 0}));
}

TEST(DecodeTiff, JpegCompressedYcbcrThroughRgbaFallback) {
  Bytes pixels;
  for (int i = 0; i < 16 * 16; ++i) pixels.insert(pixels.end(), {200, 40, 40});
  TiffFixture f = Tiff8(16, 16, 3, PHOTOMETRIC_YCBCR, pixels);
  f.compression = COMPRESSION_JPEG;
  f.rows_per_strip = 16;
  const std::string path = TempPath(".tif");
  TIFF* tif = TIFFOpen(path.c_str(), "w");
  ASSERT_NE(tif, nullptr);
  SetTiffFixtureTags(tif, f);
  TIFFSetField(tif, TIFFTAG_JPEGQUALITY, 100);
  TIFFSetField(tif, TIFFTAG_JPEGCOLORMODE, JPEGCOLORMODE_RGB);  // libjpeg converts RGB to YCbCr
  for (std::uint32_t y = 0; y < 16; ++y) ASSERT_EQ(TIFFWriteScanline(tif, pixels.data() + 48 * y, y, 0), 1);
  TIFFClose(tif);
  const Bytes bytes = ReadFileBytes(path);
  fs::remove(path);
  const ImageRaster r = Decode(bytes);
  ASSERT_EQ(r.channels, 3);
  // JPEG is lossy: a flat colour comes back within a few codes.
  constexpr int kJpegFlatTolerance = 4;
  for (std::size_t i = 0; i < r.u8.size(); ++i) EXPECT_NEAR(r.u8[i], pixels[i], kJpegFlatTolerance) << i;
}

TEST(DecodeTiff, OrientationIsIgnoredOnBothPaths) {
  TiffFixture grey = Tiff8(1, 3, 1, PHOTOMETRIC_MINISBLACK, {1, 2, 3});
  grey.orientation = ORIENTATION_BOTLEFT;
  EXPECT_EQ(Decode(LibtiffWrite(grey)).u8, (Bytes{1, 2, 3}));
  TiffFixture white = Tiff8(1, 3, 1, PHOTOMETRIC_MINISWHITE, {1, 2, 3});
  white.orientation = ORIENTATION_BOTLEFT;
  EXPECT_EQ(Decode(LibtiffWrite(white)).u8, (Bytes{254, 253, 252}));
}

TEST(DecodeTiff, UnsupportedVariantsRefusedSayingWhat) {
  TiffFixture signed16 = FixtureOf(RandomRaster(4, 2, 1, SampleType::kUint16, 1));
  signed16.format = SAMPLEFORMAT_INT;
  EXPECT_TRUE(RefusedCleanly(LibtiffWrite(signed16), "s.tif", {"16-bit signed integer", "not supported", "expected"}));

  TiffFixture u32 = FixtureOf(RandomRaster(4, 2, 1, SampleType::kFloat32, 2));
  u32.format = SAMPLEFORMAT_UINT;
  EXPECT_TRUE(RefusedCleanly(LibtiffWrite(u32), "u.tif", {"32-bit unsigned integer", "not supported"}));

  TiffFixture palette16 = FixtureOf(RandomRaster(4, 2, 1, SampleType::kUint16, 3));
  palette16.photometric = PHOTOMETRIC_PALETTE;
  palette16.colormap.assign(3 * 65536, 0);
  EXPECT_TRUE(RefusedCleanly(LibtiffWrite(palette16), "p.tif", {"16-bit unsigned integer", "photometric", "3"}));

  TiffFixture cmyk16 = FixtureOf(RandomRaster(4, 2, 4, SampleType::kUint16, 4));
  cmyk16.photometric = PHOTOMETRIC_SEPARATED;
  cmyk16.extra.clear();
  EXPECT_TRUE(RefusedCleanly(LibtiffWrite(cmyk16), "c.tif", {"not supported"}));

  TiffFixture two_extra = Tiff8(2, 2, 5, PHOTOMETRIC_RGB, Bytes(20, 7));
  two_extra.extra = {EXTRASAMPLE_UNASSALPHA, EXTRASAMPLE_UNSPECIFIED};
  EXPECT_TRUE(RefusedCleanly(LibtiffWrite(two_extra), "x.tif", {"5 samples per pixel", "not supported"}));
}

// Found by fuzz_image (tests/fuzz): a TIFF of a few hundred bytes claiming a
// 16384 x 16384 RGB image, or a 16 x 16777216 tile, made the decoder allocate
// 768 MiB (and with other compressions up to 34 GB) for the raster or a tile
// before finding the data short.  The image is now checked against the file's
// size first (uncompressed, deflate, LZW, PackBits, JPEG), and tiles against
// the image (any compression).
TEST(DecodeTiff, ImageClaimingMoreThanTheFileHoldsRefusedBeforeDecoding) {
  for (const int compression : {COMPRESSION_NONE, COMPRESSION_ADOBE_DEFLATE, COMPRESSION_LZW, COMPRESSION_JPEG}) {
    const std::string path = TempPath(".tif");
    TIFF* tif = TIFFOpen(path.c_str(), "wl");
    ASSERT_NE(tif, nullptr);
    const std::uint32_t side = 16384;
    TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, side);
    TIFFSetField(tif, TIFFTAG_IMAGELENGTH, side);
    TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 3);
    TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
    TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
    TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    TIFFSetField(tif, TIFFTAG_COMPRESSION, compression);
    TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, side);
    Bytes strip(64, 0);  // one short strip written as stored bytes
    ASSERT_EQ(TIFFWriteRawStrip(tif, 0, strip.data(), static_cast<tmsize_t>(strip.size())), 64);
    TIFFClose(tif);
    const Bytes bytes = ReadFileBytes(path);
    fs::remove(path);
    ASSERT_LT(bytes.size(), 1000u);
    EXPECT_TRUE(RefusedCleanly(bytes, "claims.tif", {"the 16384x16384 image claims 805306368 bytes",
                                                     "more than a file of", "can hold"}))
        << "compression " << compression;
  }
  // A 16 x 18 image in one deflated tile claiming 16 x 16777216 pixels.
  const std::string path = TempPath(".tif");
  TIFF* tif = TIFFOpen(path.c_str(), "wl");
  ASSERT_NE(tif, nullptr);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, 16);
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, 18);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 3);
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE);
  TIFFSetField(tif, TIFFTAG_TILEWIDTH, 16);
  TIFFSetField(tif, TIFFTAG_TILELENGTH, 16777216);
  Bytes tile(64, 0);
  ASSERT_EQ(TIFFWriteRawTile(tif, 0, tile.data(), static_cast<tmsize_t>(tile.size())), 64);
  TIFFClose(tif);
  const Bytes bytes = ReadFileBytes(path);
  fs::remove(path);
  EXPECT_TRUE(RefusedCleanly(bytes, "tile.tif", {"tiles of 16x16777216 pixels for a 16x18 image"}));
}

// ---------------------------------------------------------------------------
// BMP decoding: bitmaps laid out byte by byte (Microsoft's BITMAPFILEHEADER,
// BITMAPINFOHEADER and its V3/V5 extensions) and one written by PIL

struct BmpFixture {
  int width = 0, height = 0;  // height < 0: rows top-down
  std::uint16_t bits = 24;
  std::uint32_t compression = 0, info_size = 40, colours_used = 0;
  std::vector<std::uint32_t> masks;  // bit fields: R, G, B(, A) (after a 40-byte header or inside a longer one)
  Bytes palette;                     // B, G, R, 0 per entry
  Bytes rows;                        // stored rows, each padded to 4 bytes
};

Bytes BuildBmp(const BmpFixture& f) {
  const std::size_t masks_after = f.info_size == 40 ? 4 * f.masks.size() : 0;
  // At least the 54 bytes the fields below fill, even for a short (OS/2) header.
  const std::size_t offset = std::max<std::size_t>(14 + f.info_size + masks_after + f.palette.size(), 54);
  Bytes bmp(offset, 0);
  const auto put = [&](std::size_t at, std::uint32_t v, int n) {
    for (int b = 0; b < n; ++b) bmp[at + static_cast<std::size_t>(b)] = static_cast<std::uint8_t>(v >> (8 * b));
  };
  bmp[0] = 'B';
  bmp[1] = 'M';
  put(2, static_cast<std::uint32_t>(offset + f.rows.size()), 4);
  put(10, static_cast<std::uint32_t>(offset), 4);
  put(14, f.info_size, 4);
  put(18, static_cast<std::uint32_t>(f.width), 4);
  put(22, static_cast<std::uint32_t>(f.height), 4);
  put(26, 1, 2);
  put(28, f.bits, 2);
  put(30, f.compression, 4);
  put(34, static_cast<std::uint32_t>(f.rows.size()), 4);
  put(46, f.colours_used, 4);
  for (std::size_t i = 0; i < f.masks.size(); ++i) put(54 + 4 * i, f.masks[i], 4);
  const auto palette_at = static_cast<std::ptrdiff_t>(14 + f.info_size + masks_after);
  std::copy(f.palette.begin(), f.palette.end(), bmp.begin() + palette_at);
  bmp.insert(bmp.end(), f.rows.begin(), f.rows.end());
  return bmp;
}


TEST(DecodeBmp, PilBitmapGivesRgbOrder) {
  const ImageRaster r = Decode(kBmp24);
  ASSERT_EQ(r.width, 2);
  ASSERT_EQ(r.height, 2);
  ASSERT_EQ(r.channels, 3);
  EXPECT_EQ(r.u8, (Bytes{255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30}));
}

TEST(DecodeBmp, TwentyFourBitPaddedRowsBottomUpAndTopDown) {
  // 3 pixels of 3 bytes: 9 bytes, padded to 12.  Stored bottom-up: the last
  // image row first.
  BmpFixture f;
  f.width = 3;
  f.height = 2;
  f.rows = {1, 2, 3, 4, 5, 6, 7, 8, 9, 0, 0, 0, 11, 12, 13, 14, 15, 16, 17, 18, 19, 0, 0, 0};
  const Bytes bottom_row = {3, 2, 1, 6, 5, 4, 9, 8, 7}, top_row = {13, 12, 11, 16, 15, 14, 19, 18, 17};
  Bytes expected = top_row;
  expected.insert(expected.end(), bottom_row.begin(), bottom_row.end());
  EXPECT_EQ(Decode(BuildBmp(f)).u8, expected);
  f.height = -2;
  expected = bottom_row;
  expected.insert(expected.end(), top_row.begin(), top_row.end());
  EXPECT_EQ(Decode(BuildBmp(f)).u8, expected);
}

TEST(DecodeBmp, ThirtyTwoBitRgbAndBitFields) {
  BmpFixture f;
  f.width = 2;
  f.height = 1;
  f.bits = 32;
  f.rows = {30, 20, 10, 99, 3, 2, 1, 77};  // B, G, R, X
  const ImageRaster plain = Decode(BuildBmp(f));
  EXPECT_EQ(plain.channels, 3) << "the fourth byte of BI_RGB is reserved";
  EXPECT_EQ(plain.u8, (Bytes{10, 20, 30, 1, 2, 3}));
  f.compression = 3;
  f.masks = {0x00FF0000u, 0x0000FF00u, 0x000000FFu};
  EXPECT_EQ(Decode(BuildBmp(f)).u8, (Bytes{10, 20, 30, 1, 2, 3}));
  f.info_size = 124;  // V5 with an alpha mask
  f.masks.push_back(0xFF000000u);
  const ImageRaster alpha = Decode(BuildBmp(f));
  EXPECT_EQ(alpha.channels, 4);
  EXPECT_EQ(alpha.u8, (Bytes{10, 20, 30, 99, 1, 2, 3, 77}));
}

TEST(DecodeBmp, PalettisedGreyAndColour) {
  BmpFixture grey;
  grey.width = 3;
  grey.height = 1;
  grey.bits = 8;
  grey.colours_used = 3;
  grey.palette = {0, 0, 0, 0, 100, 100, 100, 0, 255, 255, 255, 0};
  grey.rows = {2, 0, 1, 0};
  const ImageRaster g = Decode(BuildBmp(grey));
  EXPECT_EQ(g.channels, 1) << "a palette of greys gives one channel";
  EXPECT_EQ(g.u8, (Bytes{255, 0, 100}));

  BmpFixture colour = grey;
  colour.palette[4] = 50;  // entry 1 becomes (100, 100, 50) in R, G, B
  const ImageRaster c = Decode(BuildBmp(colour));
  EXPECT_EQ(c.channels, 3);
  EXPECT_EQ(c.u8, (Bytes{255, 255, 255, 0, 0, 0, 100, 100, 50}));

  // 4-bit and 1-bit indices, packed from the most significant bits; 5 pixels.
  BmpFixture four = colour;
  four.bits = 4;
  four.width = 5;
  four.rows = {0x21, 0x02, 0x10, 0x00};
  EXPECT_EQ(Decode(BuildBmp(four)).u8, (Bytes{255, 255, 255, 100, 100, 50, 0, 0, 0, 255, 255, 255, 100, 100, 50}));
  BmpFixture one = colour;
  one.bits = 1;
  one.width = 5;
  one.colours_used = 2;
  one.palette.resize(8);
  one.rows = {0xA8, 0, 0, 0};  // 10101
  EXPECT_EQ(Decode(BuildBmp(one)).u8, (Bytes{100, 100, 50, 0, 0, 0, 100, 100, 50, 0, 0, 0, 100, 100, 50}));
}

TEST(DecodeBmp, UnsupportedVariantsRefusedSayingWhat) {
  BmpFixture rle;
  rle.width = rle.height = 1;
  rle.bits = 8;
  rle.compression = 1;
  rle.palette = Bytes(1024, 0);
  rle.rows = {1, 0, 0, 1};
  EXPECT_TRUE(RefusedCleanly(BuildBmp(rle), "rle.bmp", {"run-length", "not supported", "expected"}));
  BmpFixture sixteen;
  sixteen.width = sixteen.height = 1;
  sixteen.bits = 16;
  sixteen.rows = {0, 0, 0, 0};
  EXPECT_TRUE(RefusedCleanly(BuildBmp(sixteen), "16.bmp", {"16 bits per pixel are not supported"}));
  BmpFixture rgb565 = sixteen;
  rgb565.compression = 3;
  rgb565.masks = {0xF800u, 0x07E0u, 0x001Fu};
  EXPECT_TRUE(RefusedCleanly(BuildBmp(rgb565), "565.bmp", {"bit fields", "not supported"}));
  BmpFixture os2;
  os2.info_size = 12;
  EXPECT_TRUE(RefusedCleanly(BuildBmp(os2), "os2.bmp", {"OS/2"}));
  BmpFixture index = BmpFixture();
  index.width = index.height = 1;
  index.bits = 8;
  index.colours_used = 2;
  index.palette = Bytes(8, 0);
  index.rows = {5, 0, 0, 0};
  EXPECT_TRUE(RefusedCleanly(BuildBmp(index), "i.bmp", {"palette index 5", "2 colours"}));
  BmpFixture huge;
  huge.width = 100000;
  huge.height = 100000;
  EXPECT_TRUE(RefusedCleanly(BuildBmp(huge), "huge.bmp", {"100000x100000", "at most 2^28 pixels"}));
  BmpFixture empty;
  EXPECT_TRUE(RefusedCleanly(BuildBmp(empty), "empty.bmp", {"0x0", "positive"}));
}

// ---------------------------------------------------------------------------
// JPEG decoding: files written by PIL

TEST(DecodeJpeg, ColourAndGreyWithinTheCodingError) {
  // Quality 100 without chroma subsampling: flat blocks come back within a
  // code or two (libjpeg-turbo's integer IDCT).
  constexpr int kJpegTolerance = 2;
  const ImageRaster c = Decode(kJpegColour);
  ASSERT_EQ(c.width, 8);
  ASSERT_EQ(c.height, 8);
  ASSERT_EQ(c.channels, 3);
  const int quadrant[4][3] = {{200, 40, 40}, {40, 200, 40}, {40, 40, 200}, {128, 128, 128}};
  for (std::size_t y = 0; y < 8; ++y)
    for (std::size_t x = 0; x < 8; ++x)
      for (std::size_t k = 0; k < 3; ++k)
        EXPECT_NEAR(c.u8[(y * 8 + x) * 3 + k], quadrant[2 * (y / 4) + x / 4][k], kJpegTolerance) << x << "," << y;
  const ImageRaster g = Decode(kJpegGrey);
  ASSERT_EQ(g.channels, 1);
  for (std::size_t i = 0; i < 64; ++i) EXPECT_NEAR(g.u8[i], i % 8 < 4 ? 77 : 180, kJpegTolerance) << i;
}

TEST(DecodeJpeg, CmykRefused) {
  EXPECT_TRUE(RefusedCleanly(kJpegCmyk, "cmyk.jpg", {"CMYK JPEG is not supported", "grey or colour"}));
}

// ---------------------------------------------------------------------------
// Damaged files

struct Sample {
  std::string name;
  Bytes bytes;
};

// One file of each kind the decoders take different paths for.
std::vector<Sample> DamageSamples() {
  std::vector<Sample> s;
  s.push_back({"rgb8.png", EncodePng(RandomRaster(7, 5, 3, SampleType::kUint8, 1))});
  s.push_back({"ga16_adam7.png", LibpngWrite(RandomPng(PNG_COLOR_TYPE_GRAY_ALPHA, 16, true, 2))});
  s.push_back({"float_strips.tif", EncodeTiff(RandomRaster(7, 5, 1, SampleType::kFloat32, 3))});
  TiffFixture tiles = FixtureOf(RandomRaster(19, 17, 3, SampleType::kUint16, 4));
  tiles.tiled = true;
  tiles.planar = PLANARCONFIG_SEPARATE;
  tiles.compression = COMPRESSION_LZW;
  tiles.big_endian = true;
  s.push_back({"lzw_planar_tiles.tif", LibtiffWrite(tiles)});
  s.push_back({"palette.tif", LibtiffWrite(Tiff8(3, 2, 1, PHOTOMETRIC_MINISWHITE, {0, 1, 2, 3, 4, 5}))});
  s.push_back({"pil.bmp", kBmp24});
  s.push_back({"colour.jpg", kJpegColour});
  s.push_back({"grey.jpg", kJpegGrey});
  return s;
}

TEST(DamagedFiles, EveryTruncationRefusedCleanly) {
  for (const Sample& sample : DamageSamples()) {
    SCOPED_TRACE(sample.name);
    ASSERT_NO_THROW(Decode(sample.bytes, sample.name));
    for (std::size_t n = 0; n < sample.bytes.size(); ++n) {
      const Bytes cut(sample.bytes.begin(), sample.bytes.begin() + static_cast<std::ptrdiff_t>(n));
      EXPECT_TRUE(RefusedCleanly(cut, sample.name)) << "cut to " << n << " of " << sample.bytes.size() << " bytes";
    }
  }
}

TEST(DamagedFiles, RandomByteDamageDecodesOrRefusesCleanly) {
  std::mt19937 rng(2024);
  for (const Sample& sample : DamageSamples()) {
    SCOPED_TRACE(sample.name);
    for (int trial = 0; trial < 300; ++trial) {
      Bytes damaged = sample.bytes;
      const int changes = 1 + static_cast<int>(rng() % 4);
      for (int k = 0; k < changes; ++k) damaged[rng() % damaged.size()] = static_cast<std::uint8_t>(rng());
      ::testing::internal::CaptureStderr();
      try {
        Decode(damaged, sample.name);
      } catch (const ImageDecodeError& e) {
        EXPECT_EQ(std::string(e.what()).rfind(sample.name + ": ", 0), 0u) << e.what();
      }
      EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << "trial " << trial;
    }
  }
}

TEST(DamagedFiles, UnknownEmptyAndUnreadableRefused) {
  EXPECT_TRUE(RefusedCleanly({}, "empty.png", {"empty"}));
  EXPECT_TRUE(RefusedCleanly({'G', 'I', 'F', '8', '9', 'a'}, "a.gif", {"not a PNG, TIFF, BMP or JPEG image"}));
  EXPECT_TRUE(RefusedCleanly({'B'}, "b.bmp", {"not a PNG"}));
  try {
    DecodeImageFile("/nonexistent/filmcolor/image.png");
    ADD_FAILURE() << "expected ImageDecodeError";
  } catch (const ImageDecodeError& e) {
    EXPECT_EQ(std::string(e.what()),
              "/nonexistent/filmcolor/image.png: cannot open the file for reading (No such file or directory)");
  }
}

// ---------------------------------------------------------------------------
// Encoders

TEST(EncodePng, RoundTripsEveryDepthAndChannelCountBitExact) {
  for (const SampleType type : {SampleType::kUint8, SampleType::kUint16})
    for (int channels = 1; channels <= 4; ++channels)
      for (const int width : {1, 13}) {
        SCOPED_TRACE(::testing::Message() << SampleTypeName(type) << ", " << channels << " channels, width " << width);
        const ImageRaster image = RandomRaster(width, 7, channels, type, static_cast<unsigned>(channels + width));
        EXPECT_TRUE(SameRaster(Decode(EncodePng(image)), image));
      }
}

TEST(EncodePng, FileHoldsTheColourTypeAndBigEndianSamplesLibpngReads) {
  const int color_types[] = {PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_COLOR_TYPE_RGB, PNG_COLOR_TYPE_RGBA};
  for (const SampleType type : {SampleType::kUint8, SampleType::kUint16})
    for (int channels = 1; channels <= 4; ++channels) {
      SCOPED_TRACE(::testing::Message() << SampleTypeName(type) << ", " << channels << " channels");
      const ImageRaster image = RandomRaster(5, 3, channels, type, static_cast<unsigned>(10 + channels));
      const RawPng raw = LibpngReadRaw(EncodePng(image));
      ASSERT_EQ(raw.width, 5u);
      ASSERT_EQ(raw.height, 3u);
      EXPECT_EQ(raw.bit_depth, type == SampleType::kUint8 ? 8 : 16);
      EXPECT_EQ(raw.color_type, color_types[channels - 1]);
      const std::size_t per_row = 5 * static_cast<std::size_t>(channels);
      for (std::size_t y = 0; y < 3; ++y)
        for (std::size_t i = 0; i < per_row; ++i) {
          const unsigned stored = type == SampleType::kUint8 ? raw.rows[y][i]
                                                              : (raw.rows[y][2 * i] << 8u) | raw.rows[y][2 * i + 1];
          const unsigned value = type == SampleType::kUint8 ? image.u8[y * per_row + i] : image.u16[y * per_row + i];
          EXPECT_EQ(stored, value) << "row " << y << ", sample " << i;
        }
    }
}

TEST(EncodePng, FloatRefused) {
  try {
    EncodePng(MakeRaster(1, 1, 1, SampleType::kFloat32));
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("PNG encoder: 32-bit float"), std::string::npos) << e.what();
  }
}

TEST(EncodeTiff, RoundTripsEveryTypeAndChannelCountBitExact) {
  for (const SampleType type : kAllTypes)
    for (int channels = 1; channels <= 4; ++channels) {
      SCOPED_TRACE(::testing::Message() << SampleTypeName(type) << ", " << channels << " channels");
      const ImageRaster image = RandomRaster(9, 700, channels, type, static_cast<unsigned>(20 + channels));
      EXPECT_TRUE(SameRaster(Decode(EncodeTiff(image)), image));
    }
}

TEST(EncodeTiff, FileHoldsTheTagsAndSamplesLibtiffReads) {
  for (const SampleType type : kAllTypes)
    for (int channels = 1; channels <= 4; ++channels) {
      SCOPED_TRACE(::testing::Message() << SampleTypeName(type) << ", " << channels << " channels");
      const ImageRaster image = RandomRaster(6, 4, channels, type, static_cast<unsigned>(30 + channels));
      const std::string path = TempPath(".tif");
      const Bytes bytes = EncodeTiff(image);
      std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                                  static_cast<std::streamsize>(bytes.size()));
      TIFF* tif = TIFFOpen(path.c_str(), "r");
      ASSERT_NE(tif, nullptr);
      std::uint16_t bits = 0, samples = 0, format = 0, photometric = 0, extra = 0, compression = 0;
      std::uint16_t* extra_types = nullptr;
      TIFFGetField(tif, TIFFTAG_BITSPERSAMPLE, &bits);
      TIFFGetField(tif, TIFFTAG_SAMPLESPERPIXEL, &samples);
      TIFFGetField(tif, TIFFTAG_SAMPLEFORMAT, &format);
      TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric);
      TIFFGetField(tif, TIFFTAG_COMPRESSION, &compression);
      TIFFGetFieldDefaulted(tif, TIFFTAG_EXTRASAMPLES, &extra, &extra_types);
      EXPECT_EQ(bits, 8 * SampleSize(type));
      EXPECT_EQ(samples, channels);
      const bool is_float = type == SampleType::kFloat32 || type == SampleType::kFloat64;
      EXPECT_EQ(format, is_float ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT);
      EXPECT_EQ(photometric, channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
      EXPECT_EQ(compression, COMPRESSION_NONE);
      ASSERT_EQ(extra, channels % 2 == 0 ? 1 : 0);
      if (extra) {
        EXPECT_EQ(extra_types[0], EXTRASAMPLE_UNASSALPHA);
      }
      const Bytes expected = NativeBytes(image);
      Bytes row(static_cast<std::size_t>(TIFFScanlineSize(tif)));
      ASSERT_EQ(row.size(), expected.size() / 4);
      for (std::uint32_t y = 0; y < 4; ++y) {
        ASSERT_EQ(TIFFReadScanline(tif, row.data(), y, 0), 1);
        EXPECT_TRUE(std::equal(row.begin(), row.end(), expected.begin() + static_cast<std::ptrdiff_t>(y * row.size())))
            << "row " << y;
      }
      TIFFClose(tif);
      fs::remove(path);
    }
}

// ---------------------------------------------------------------------------
// Work in proportion to the file, and the memory limit

TEST(ReadLimits, DefaultFromGiBAndByteCountText) {
  EXPECT_EQ(ReadLimits{}.max_bytes, std::uint64_t{17179869184});  // 16 GiB
  EXPECT_EQ(ReadLimits::FromGiB(1.5).max_bytes, std::uint64_t{1610612736});
  EXPECT_EQ(ReadLimits::FromGiB(0).max_bytes, 0u);
  EXPECT_EQ(ReadLimits::FromGiB(1e30).max_bytes, std::numeric_limits<std::uint64_t>::max());
  EXPECT_THROW(ReadLimits::FromGiB(std::nan("")), std::logic_error);
  EXPECT_THROW(ReadLimits::FromGiB(-1), std::logic_error);
  EXPECT_TRUE(ReadLimits{100}.Allows(100));
  EXPECT_FALSE(ReadLimits{100}.Allows(101));
  EXPECT_EQ(ByteCountText(512), "512 bytes");
  EXPECT_EQ(ByteCountText(1536), "1.50 KiB");
  EXPECT_EQ(ByteCountText(std::uint64_t{768} << 20), "768 MiB");
  EXPECT_EQ(ByteCountText(std::uint64_t{16} << 30), "16.0 GiB");
  EXPECT_EQ(ReadLimits{4096}.OverLimitText(6144),
            " (6.00 KiB), above the memory limit 4.00 KiB; raise the limit if the file is sound");
  EXPECT_EQ(SaturatingMul(std::uint64_t{1} << 40, std::uint64_t{1} << 30), std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(SaturatingAdd(std::numeric_limits<std::uint64_t>::max(), 1), std::numeric_limits<std::uint64_t>::max());
}

// CRC-32 of the PNG specification (ISO 3309, reflected polynomial 0xEDB88320), bit by bit.
std::uint32_t PngCrc(const Bytes& bytes) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (const std::uint8_t b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return c ^ 0xFFFFFFFFu;
}

void PutBe32(Bytes& out, std::uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<std::uint8_t>(v >> shift));
}

// One PNG chunk: length, type, data, CRC of type and data (PNG 1.2 §3.2).
void AppendPngChunk(Bytes& png, const char* type, const Bytes& data) {
  PutBe32(png, static_cast<std::uint32_t>(data.size()));
  Bytes typed(type, type + 4);
  typed.insert(typed.end(), data.begin(), data.end());
  png.insert(png.end(), typed.begin(), typed.end());
  PutBe32(png, PngCrc(typed));
}

// A PNG whose header claims `width` x `height` pixels of `color_type` at
// `bit_depth`, with one IDAT of 10 zero bytes (a stored deflate block, RFC
// 1951 §3.2.4, in a zlib stream with Adler-32 0x000a0001).
Bytes PngClaiming(std::uint32_t width, std::uint32_t height, int bit_depth, int color_type) {
  Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  Bytes ihdr;
  PutBe32(ihdr, width);
  PutBe32(ihdr, height);
  ihdr.insert(ihdr.end(), {static_cast<std::uint8_t>(bit_depth), static_cast<std::uint8_t>(color_type), 0, 0, 0});
  AppendPngChunk(png, "IHDR", ihdr);
  Bytes zlib = {0x78, 0x01, 0x01, 10, 0, 0xF5, 0xFF};
  zlib.insert(zlib.end(), 10, 0);
  zlib.insert(zlib.end(), {0x00, 0x0A, 0x00, 0x01});
  AppendPngChunk(png, "IDAT", zlib);
  AppendPngChunk(png, "IEND", {});
  return png;
}

// Before: the raster the header claimed (here 512 MiB of 16-bit RGBA, 2^28
// pixels at most, 2 GiB) was allocated before libpng found the data short.
TEST(DecodePng, ImageClaimingMoreThanItsZlibStreamCanHoldRefusedBeforeDecoding) {
  const Bytes rgba16 = PngClaiming(8192, 8192, 16, PNG_COLOR_TYPE_RGB_ALPHA);
  ASSERT_LT(rgba16.size(), 100u);
  EXPECT_TRUE(RefusedCleanly(rgba16, "claims.png",
                             {"PNG: the 8192x8192 image claims 536870912 bytes of pixel data, more than a file of " +
                                  std::to_string(rgba16.size()) + " bytes can hold (truncated or corrupt)"}));
  // The stored bits count, not the expanded raster: 1-bit grey of 2^28
  // pixels is 32 MiB stored (8 bits each once expanded).
  const Bytes bilevel = PngClaiming(16384, 16384, 1, PNG_COLOR_TYPE_GRAY);
  EXPECT_TRUE(RefusedCleanly(bilevel, "bilevel.png", {"the 16384x16384 image claims 33554432 bytes of pixel data"}));
  // A claim the file can hold goes on to libpng, which finds the data short.
  const Bytes small = PngClaiming(64, 64, 8, PNG_COLOR_TYPE_RGB);
  EXPECT_TRUE(RefusedCleanly(small, "small.png", {"PNG: "}));
  EXPECT_FALSE(RefusedCleanly(small, "small.png", {"can hold"}));
}

// Exactly `needed` bytes decode `bytes`; one fewer is refused naming the limit.
void ExpectDecodesWithinExactly(const Bytes& bytes, const std::string& name, std::uint64_t needed,
                                const std::string& claim) {
  SCOPED_TRACE(name);
  EXPECT_NO_THROW(DecodeImage(bytes.data(), bytes.size(), name, ReadLimits{needed}));
  EXPECT_TRUE(RefusedCleanly(bytes, name, {claim, "(" + ByteCountText(needed) + "), above the memory limit " +
                                                   ByteCountText(needed - 1)},
                             ReadLimits{needed - 1}));
}

TEST(MemoryLimit, EachDecoderCountsTheFileTheRasterAndItsBuffers) {
  // PNG: the file, the raster, a row pointer per row.
  const Bytes png = EncodePng(RandomRaster(7, 5, 3, SampleType::kUint16, 5));
  ExpectDecodesWithinExactly(png, "rgb16.png", png.size() + 7 * 5 * 3 * 2 + 5 * sizeof(void*),
                             "PNG: the image claims 7 x 5 pixels");
  // TIFF, exact path: the file, the raster and one strip (EncodeTiff writes
  // 8 KiB strips: this image is one strip of 7 x 5 floats).
  const Bytes tiff = EncodeTiff(RandomRaster(7, 5, 1, SampleType::kFloat32, 6));
  ExpectDecodesWithinExactly(tiff, "float.tif", tiff.size() + 7 * 5 * 4 + 7 * 5 * 4,
                             "TIFF: the image claims 7 x 5 pixels");
  // TIFF through libtiff's RGBA interface: the raster (palette -> RGB) and
  // libtiff's 4-byte ABGR copy of it.
  TiffFixture palette = Tiff8(3, 2, 1, PHOTOMETRIC_PALETTE, {0, 1, 2, 3, 0, 1});
  palette.colormap.assign(3 * 256, 0);
  const Bytes palette_tiff = LibtiffWrite(palette);
  ExpectDecodesWithinExactly(palette_tiff, "palette.tif", palette_tiff.size() + 3 * 2 * 3 + 3 * 2 * 4,
                             "TIFF: the image claims 3 x 2 pixels");
  // BMP: the file and the raster.
  ExpectDecodesWithinExactly(kBmp24, "pil.bmp", kBmp24.size() + 2 * 2 * 3, "BMP: the image claims 2 x 2 pixels");
  // Baseline JPEG, one scan: the file and the raster.
  ExpectDecodesWithinExactly(kJpegGrey, "grey.jpg", kJpegGrey.size() + 8 * 8, "JPEG: the image claims 8 x 8 pixels");
  ExpectDecodesWithinExactly(kJpegColour, "colour.jpg", kJpegColour.size() + 8 * 8 * 3,
                             "JPEG: the image claims 8 x 8 pixels");
}

// A progressive JPEG is decoded through libjpeg's coefficient buffer of the
// whole image: 64 two-byte coefficients per block of every component, the
// blocks padded to whole MCUs (ITU-T T.81 A.2.4), worked out here from the
// file's SOF2 segment (T.81 B.2.2).
TEST(MemoryLimit, ProgressiveJpegCountsTheCoefficientBuffer) {
  std::ifstream in(std::string(FILMCOLOR_SOURCE_DIR) + "/tests/fuzz/corpus/image/progressive.jpg", std::ios::binary);
  const Bytes jpeg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::size_t sof = 0;
  while (sof + 1 < jpeg.size() && !(jpeg[sof] == 0xFF && jpeg[sof + 1] == 0xC2)) ++sof;
  ASSERT_LT(sof + 10, jpeg.size()) << "no SOF2 segment";
  const std::uint64_t height = jpeg[sof + 5] * 256u + jpeg[sof + 6], width = jpeg[sof + 7] * 256u + jpeg[sof + 8];
  const int components = jpeg[sof + 9];
  std::vector<std::uint64_t> h, v;
  for (int c = 0; c < components; ++c) {
    h.push_back(jpeg[sof + 11 + 3 * static_cast<std::size_t>(c)] >> 4);
    v.push_back(jpeg[sof + 11 + 3 * static_cast<std::size_t>(c)] & 15);
  }
  const std::uint64_t h_max = *std::max_element(h.begin(), h.end()), v_max = *std::max_element(v.begin(), v.end());
  const auto ceil_div = [](std::uint64_t a, std::uint64_t b) { return (a + b - 1) / b; };
  std::uint64_t blocks = 0;
  for (int c = 0; c < components; ++c) {
    const std::uint64_t across = ceil_div(ceil_div(width * h[c], h_max * 8), h[c]) * h[c];
    const std::uint64_t down = ceil_div(ceil_div(height * v[c], v_max * 8), v[c]) * v[c];
    blocks += across * down;
  }
  EXPECT_EQ(width * height, 12u);  // 4 x 3, 4:2:0: Y 2 x 2 blocks (padded), Cb and Cr 1 each
  EXPECT_EQ(blocks, 6u);
  ExpectDecodesWithinExactly(jpeg, "progressive.jpg", jpeg.size() + width * height * 3 + 128 * blocks,
                             "JPEG: the image claims 4 x 3 pixels");
}

// Before: the raster was allocated before libjpeg found the scan short (a
// warning, refused only afterwards).
TEST(DecodeJpeg, FirstScanClaimingMoreBlocksThanTheFileHoldsRefusedBeforeDecoding) {
  Bytes patched = kJpegGrey;
  std::size_t sof = 0;
  while (!(patched[sof] == 0xFF && patched[sof + 1] == 0xC0)) ++sof;
  patched[sof + 5] = 0x10;  // height 4096
  patched[sof + 6] = 0x00;
  patched[sof + 7] = 0x10;  // width 4096
  patched[sof + 8] = 0x00;
  EXPECT_TRUE(RefusedCleanly(patched, "claims.jpg",
                             {"JPEG: the 4096x4096 image's first scan codes 262144 blocks of 8x8 samples, more than a "
                              "file of 168 bytes can hold at one bit each (truncated or corrupt)"}));
  // 64 x 64 (64 blocks, 8 bytes at a bit each) is within the bound: libjpeg
  // decodes it and finds the data short.
  patched[sof + 5] = 0;
  patched[sof + 6] = 64;
  patched[sof + 7] = 0;
  patched[sof + 8] = 64;
  EXPECT_TRUE(RefusedCleanly(patched, "short.jpg", {"JPEG: corrupt data"}));
}

TEST(DecodeImageFile, FileLargerThanTheLimitRefusedBeforeReading) {
  const std::string path = TempPath(".png");
  { std::ofstream(path, std::ios::binary) << std::string(1000, 'x'); }
  try {
    DecodeImageFile(path, ReadLimits{999});
    ADD_FAILURE() << "expected ImageDecodeError";
  } catch (const ImageDecodeError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": the file holds 1000 bytes (1000 bytes), above the memory limit 999 "
                                            "bytes; raise the limit if the file is sound");
  }
  // Within the limit it is read and then refused for what it is.
  try {
    DecodeImageFile(path, ReadLimits{1000});
    ADD_FAILURE() << "expected ImageDecodeError";
  } catch (const ImageDecodeError& e) {
    EXPECT_NE(std::string(e.what()).find("unrecognised signature"), std::string::npos) << e.what();
  }
  fs::remove(path);
}

// Found by fuzzing (scripts/fuzz.sh, target image; the input is also
// tests/fuzz/regressions/image_tiff_compression_0_huge_claim): 296 bytes claiming a
// 67 108 868 × 3 RGB image with compression 0, which libtiff cannot decode;
// the raster (400 MB) was allocated before the first strip failed.
TEST(DecodeTiff, UndecodableCompressionRefusedBeforeTheRaster) {
  const std::vector<std::uint8_t> file = {
      0x49, 0x49, 0x2a, 0x00, 0x08, 0x00, 0x00, 0x00, 0x10, 0x00, 0x00, 0x01, 0x04, 0x00, 0x01, 0x00,
      0x00, 0x00, 0x04, 0x00, 0x00, 0x04, 0x01, 0x01, 0x04, 0x00, 0x01, 0x00, 0x00, 0x00, 0x03, 0x00,
      0x00, 0x00, 0x02, 0x01, 0x03, 0x00, 0x03, 0x00, 0x00, 0x00, 0xce, 0x00, 0x00, 0x00, 0x03, 0x01,
      0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x06, 0x01, 0x03, 0x00, 0x01, 0x00,
      0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x0e, 0x01, 0x02, 0x00, 0x15, 0x00, 0x00, 0x00, 0xd4, 0x00,
      0x00, 0x00, 0x11, 0x01, 0x04, 0x00, 0x03, 0x00, 0x00, 0x00, 0xfa, 0x00, 0x00, 0x00, 0x15, 0x01,
      0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x03, 0x00, 0x00, 0x00, 0x16, 0x01, 0x04, 0x00, 0x01, 0x00,
      0x00, 0x00, 0x03, 0x00, 0x00, 0x00, 0x17, 0x01, 0x03, 0x00, 0x03, 0x00, 0x00, 0x00, 0x06, 0x01,
      0x00, 0x00, 0x1a, 0x01, 0x05, 0x00, 0x01, 0x00, 0x00, 0x00, 0x0c, 0x01, 0x00, 0x00, 0x1b, 0x01,
      0x05, 0x00, 0x01, 0x00, 0x00, 0x00, 0x14, 0x01, 0x00, 0x00, 0x1c, 0x01, 0x03, 0x00, 0x01, 0x00,
      0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x28, 0x01, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x81, 0x00,
      0x00, 0x00, 0x31, 0x01, 0x02, 0x00, 0x0c, 0x00, 0x00, 0x00, 0x1c, 0x01, 0x00, 0x00, 0x3d, 0x01,
      0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x10, 0x00,
      0x10, 0x00, 0x10, 0x00, 0x7b, 0x22, 0x73, 0x68, 0x61, 0x70, 0x65, 0x22, 0x00, 0x00, 0x00, 0x00,
      0x30, 0x01, 0x00, 0x00, 0x50, 0x01, 0x00, 0x00, 0x70, 0x01, 0x00, 0x00, 0x20, 0x00, 0x20, 0x00,
      0x21, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x00,
      0x00, 0x00, 0x74, 0x69, 0x66, 0x66, 0x66, 0x69, 0x6c, 0x65, 0x2e, 0x70, 0x79, 0x00, 0x00, 0x00,
      0x00, 0x00, 0x00, 0x00, 0x57, 0x9e, 0x5e, 0x6e, 0xeb, 0x31, 0xf6, 0xf4, 0xb6, 0xb9, 0x36, 0x00,
      0x72, 0xfd, 0x09, 0x56, 0x78, 0x9c, 0x3b, 0x42,
  };
  try {
    DecodeImage(file.data(), file.size(), "fuzz.tif");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("TIFF: compression 0 is not one libtiff can decode"), std::string::npos)
        << e.what();
  }
}

}  // namespace
// Found by fuzzing (the CI run of 2026-12-22; the input is
// tests/fuzz/regressions/image_tiff_ojpeg_claims_200M_pixels): 198 bytes of
// old-style JPEG claiming 4 x 50 331 651 RGB pixels.  libjpeg decodes a stream
// cut short as grey, so the file was accepted after 3.8 s and 1.5 GB; JPEG's
// bound on its expansion (image_codecs.cpp, TiffLargestExpansion) now refuses
// it before anything is allocated.
TEST(DecodeTiff, OldStyleJpegClaimingMoreThanTheFileHoldsRefused) {
  std::ifstream in(std::string(FILMCOLOR_SOURCE_DIR) + "/tests/fuzz/regressions/image_tiff_ojpeg_claims_200M_pixels",
                   std::ios::binary);
  const Bytes file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_EQ(file.size(), 198u);
  EXPECT_TRUE(RefusedCleanly(file, "ojpeg.tif", {"the 4x50331651 image claims 603979812 bytes", "more than a file of 198 bytes"}));
}

}  // namespace filmcolor
