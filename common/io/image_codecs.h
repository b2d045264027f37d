// Image files decoded to and encoded from a plain sample raster with the
// reference codec libraries (libpng, libtiff, libjpeg-turbo) and a small BMP
// reader of our own.  The format is recognised by its signature, never by the
// file name's extension.
//
// Decoded exactly (every sample as stored):
//   PNG   grey, grey + alpha, RGB, RGBA at 8 or 16 bit; palette images become
//         RGB (RGBA when the palette has transparency), 1/2/4-bit grey becomes
//         8-bit grey, a tRNS colour key becomes an alpha channel.  Gamma and
//         colour-profile chunks are ignored.
//   TIFF  the first image of the file: 8/16-bit unsigned or 32/64-bit float
//         samples, grey (min-is-black) or RGB, with at most one extra (alpha)
//         sample, interleaved or planar, strips or tiles, either byte order,
//         any compression and predictor libtiff was built with.  The
//         Orientation tag is ignored: rows come as stored.
//   BMP   Windows bitmaps (40-, 52-, 56-, 108- or 124-byte info header),
//         bottom-up or top-down, uncompressed: 1/4/8-bit palettised (a palette
//         of greys gives one grey channel, as OpenCV did; otherwise RGB),
//         24-bit, 32-bit (the fourth byte ignored), and 32-bit bit fields with
//         the standard masks (alpha kept when the header gives an alpha mask).
//   JPEG  8-bit baseline or progressive, grey or colour (YCbCr/RGB).  EXIF
//         orientation is ignored.
// Decoded to 8 bits through libtiff's RGBA interface: TIFF files of at most 8
// bits per sample that the exact path does not take (palette, min-is-white,
// 1/2/4-bit, YCbCr, CMYK, JPEG-in-TIFF), as grey (1 channel) when the file is
// grey and RGB(A) otherwise.
// Refused with a message saying what was found: everything else, e.g. 16-bit
// palette or CMYK TIFF, signed or 32-bit integer TIFF, RLE or 16-bit BMP, OS/2
// bitmaps, CMYK JPEG, 12-bit JPEG, and any other format.
//
// Corrupt or truncated data is refused, never guessed at: libpng and libjpeg
// errors and warnings (a JPEG that ends early is only a warning to libjpeg)
// and libtiff errors become ImageDecodeError; nothing is printed.
//
// Work in proportion to the file (common/io/read_limits.h): before the raster
// is allocated, the size the header claims is checked against what the
// file's bytes can decode to, where the format bounds it: a PNG's pixel data
// are one zlib stream (at most kMaxDeflateRatio = 1032 bytes out per byte
// in); a Huffman-coded JPEG codes every 8 x 8 block of the components of its
// first scan in at least one bit; an uncompressed TIFF holds every sample, a
// deflate, LZW or PackBits one at most 1032, 4096 or 64 times its bytes; a
// BMP holds its rows.  Then what decoding holds at once (the file's bytes,
// the raster and the codec's working buffers: a TIFF strip or tile, the RGBA
// copy of TIFF's fallback path, a multi-scan JPEG's coefficients) is checked
// against ReadLimits::max_bytes.  Both refusals say what was claimed.
//
// Encoded: PNG (8/16-bit, 1–4 channels; zlib level 1 and the Sub filter, for
// fast quick-looks), JPEG (8-bit grey or RGB, 4:2:0 chroma; for synthetic
// frames that carry a camera's compression) and TIFF (8/16-bit or 32/64-bit
// float, 1–4 channels, uncompressed interleaved strips, as OpenCV wrote
// float TIFFs).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/core/errors.h"
#include "common/core/raster.h"
#include "common/io/read_limits.h"

namespace filmcolor {

enum class SampleType { kUint8, kUint16, kFloat32, kFloat64 };

// "8-bit unsigned", "16-bit unsigned", "32-bit float", "64-bit float".
std::string SampleTypeName(SampleType type);

// Samples of an image, [y][x][c] in row-major order.  Channels: 1 grey,
// 2 grey + alpha, 3 R, G, B, 4 R, G, B, A (never OpenCV's B, G, R).  Exactly
// the vector of `type` holds the width · height · channels samples; the
// others are empty.
struct ImageRaster {
  int width = 0, height = 0;
  int channels = 0;  // 1–4
  SampleType type = SampleType::kUint8;
  std::vector<std::uint8_t> u8;
  std::vector<std::uint16_t> u16;
  std::vector<float> f32;
  std::vector<double> f64;

  std::size_t pixel_count() const { return PixelCount(width, height); }
  std::size_t sample_count() const { return pixel_count() * static_cast<std::size_t>(channels); }
};

// A zero-filled raster; width, height > 0 and 1 <= channels <= 4 are checked.
ImageRaster MakeRaster(int width, int height, int channels, SampleType type);

// A file the codecs refuse.  what() is "NAME: DETAIL"; detail() alone says
// what was wrong ("PNG: IDAT: CRC error", "BMP with 16 bits per pixel is not
// supported; expected ...").
class ImageDecodeError : public InputError {
 public:
  ImageDecodeError(const std::string& name, const std::string& detail)
      : InputError(name + ": " + detail), detail_(detail) {}
  const std::string& detail() const { return detail_; }

 private:
  std::string detail_;
};

// Decodes the image file at `path` (see the top of this file for what is
// read).  Throws ImageDecodeError naming `path` when the file cannot be read,
// is not one of the formats, is corrupt or truncated, or is a variant that is
// not supported.  Images of more than 2^28 pixels are refused, and so are
// images that claim more than the file can hold or than `limits` allows
// (the file is read whole: its bytes count, and a file larger than the limit
// is refused before it is read).
ImageRaster DecodeImageFile(const std::string& path, const ReadLimits& limits = {});
// The same from bytes in memory; `name` is used in the messages (the `size`
// bytes count towards `limits` as for a file).
ImageRaster DecodeImage(const std::uint8_t* data, std::size_t size, const std::string& name,
                        const ReadLimits& limits = {});

// PNG of an 8- or 16-bit raster with 1–4 channels.  Throws InputError (as
// "PNG encoder: DETAIL") for another sample type; libpng failures likewise.
std::vector<std::uint8_t> EncodePng(const ImageRaster& image);
// Uncompressed TIFF of any raster (grey, grey + alpha, RGB, RGBA; alpha as an
// unassociated extra sample).
std::vector<std::uint8_t> EncodeTiff(const ImageRaster& image);
// Baseline JPEG of an 8-bit grey or RGB raster at `quality` (1..100, the
// standard tables scaled by libjpeg-turbo's jpeg_set_quality), the integer
// DCT; RGB as YCbCr with 4:2:0 chroma (each chroma sample for a 2 x 2 block
// of pixels).  InputError ("JPEG encoder: DETAIL") otherwise.
std::vector<std::uint8_t> EncodeJpeg(const ImageRaster& image, int quality);

}  // namespace filmcolor
