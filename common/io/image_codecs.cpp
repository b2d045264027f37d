#include "common/io/image_codecs.h"
#include "common/io/whole_file.h"

// <cstdio> before jpeglib.h, which uses FILE and size_t without including them.
#include <csetjmp>
#include <cstdarg>
#include <cstdio>
#include <cstring>

#include <jpeglib.h>
#include <png.h>
#include <tiffio.h>

#include <algorithm>
#include <climits>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <new>
#include <string>
#include <vector>

// Error handling with the C codecs: libpng and libjpeg report errors through a
// callback that must not return, so it longjmps back to a setjmp in the
// function that called the library.  A longjmp skips destructors, so each
// function that calls setjmp ("a setjmp frame") holds only trivially
// destructible locals, and every C++ object the decoding uses (the raster,
// row pointers, library handles in RAII guards) lives in its caller.  The
// callbacks copy the library's message into a fixed char buffer (never a
// std::string) and never throw: no C++ exception crosses a C frame.  libtiff
// returns error codes; its per-handle handlers (libtiff >= 4.5) capture the
// message instead of printing it.

namespace filmcolor {
namespace {

constexpr std::size_t kMaxPixels = std::size_t{1} << 28;
constexpr std::size_t kMessageSize = 512;
// The largest single allocation libtiff may make for one strip or tile, and
// the least it is given under a small memory limit (for its metadata).
constexpr tmsize_t kTiffMaxSingleAlloc = tmsize_t{1} << 31;
constexpr std::uint64_t kTiffMinSingleAlloc = std::uint64_t{1} << 20;

[[noreturn]] void Refuse(const std::string& name, const std::string& detail) { throw ImageDecodeError(name, detail); }

bool HostIsLittleEndian() {
  const std::uint16_t one = 1;
  unsigned char first = 0;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

std::size_t BytesPerSample(SampleType type) {
  switch (type) {
    case SampleType::kUint8: return 1;
    case SampleType::kUint16: return 2;
    case SampleType::kFloat32: return 4;
    case SampleType::kFloat64: return 8;
  }
  return 0;
}

// The raster's samples as bytes (the codecs write them through char pointers).
unsigned char* SampleBytes(ImageRaster& r) {
  switch (r.type) {
    case SampleType::kUint8: return r.u8.data();
    case SampleType::kUint16: return reinterpret_cast<unsigned char*>(r.u16.data());
    case SampleType::kFloat32: return reinterpret_cast<unsigned char*>(r.f32.data());
    case SampleType::kFloat64: return reinterpret_cast<unsigned char*>(r.f64.data());
  }
  return nullptr;
}

const unsigned char* SampleBytes(const ImageRaster& r) { return SampleBytes(const_cast<ImageRaster&>(r)); }

std::size_t RowBytes(const ImageRaster& r) {
  return static_cast<std::size_t>(r.width) * static_cast<std::size_t>(r.channels) * BytesPerSample(r.type);
}

std::string SizeText(unsigned long long width, unsigned long long height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

// Refuses an empty image or one of more than kMaxPixels pixels.
void CheckDimensions(const std::string& name, const std::string& format, long long width, long long height) {
  if (width <= 0 || height <= 0)
    Refuse(name, format + ": the image is " + std::to_string(width) + "x" + std::to_string(height) +
                     " pixels; expected a positive width and height");
  if (static_cast<unsigned long long>(width) * static_cast<unsigned long long>(height) > kMaxPixels)
    Refuse(name, format + ": the image is " + SizeText(width, height) + " pixels; at most 2^28 pixels are supported");
}

// Bytes of a raster of `pixels` pixels (at most 2^28, CheckDimensions).
std::uint64_t RasterBytes(std::uint64_t pixels, int channels, SampleType type) {
  return pixels * static_cast<std::uint64_t>(channels) * BytesPerSample(type);
}

// Refuses decoding that would hold `bytes` at once (the input, the raster and
// the codec's working buffers) when `limits` does not allow it.
void CheckReadLimit(const std::string& name, const std::string& format, const ReadLimits& limits,
                    std::uint64_t width, std::uint64_t height, std::uint64_t bytes) {
  if (!limits.Allows(bytes))
    Refuse(name, format + ": the image claims " + std::to_string(width) + " x " + std::to_string(height) + " pixels" +
                     limits.OverLimitText(bytes));
}

// Refuses an image whose samples, stored in a stream that decodes to at most
// `ratio` bytes per byte, need more than a file of `size` bytes holds.
void CheckFileCanHold(const std::string& name, const std::string& format, std::uint64_t width, std::uint64_t height,
                      std::uint64_t bytes, std::uint64_t ratio, std::uint64_t size, const std::string& what) {
  if (bytes / ratio > size)
    Refuse(name, format + ": the " + SizeText(width, height) + " image claims " + std::to_string(bytes) + " bytes of " +
                     what + ", more than a file of " + std::to_string(size) + " bytes can hold (truncated or corrupt)");
}

// The raster's checks hold for any dimensions CheckDimensions passed.
void CheckRasterShape(const ImageRaster& r) {
  FILMCOLOR_CHECK(r.width > 0 && r.height > 0);
  FILMCOLOR_CHECK(r.channels >= 1 && r.channels <= 4);
  std::size_t held = 0;
  switch (r.type) {
    case SampleType::kUint8: held = r.u8.size(); break;
    case SampleType::kUint16: held = r.u16.size(); break;
    case SampleType::kFloat32: held = r.f32.size(); break;
    case SampleType::kFloat64: held = r.f64.size(); break;
  }
  FILMCOLOR_CHECK_EQ(held, r.sample_count());
}

// ---------------------------------------------------------------------------
// PNG (libpng)

struct PngState {
  const std::uint8_t* data = nullptr;  // reading
  std::size_t size = 0, pos = 0;
  std::vector<std::uint8_t>* out = nullptr;  // writing
  char message[kMessageSize] = "";
};

void PngError(png_structp png, png_const_charp message) {
  auto* state = static_cast<PngState*>(png_get_error_ptr(png));
  std::snprintf(state->message, sizeof state->message, "%s", message);
  png_longjmp(png, 1);
}

// Warnings are benign (a damaged ancillary chunk is dropped, an sRGB profile
// is known to be wrong): not printed, not fatal.
void PngWarning(png_structp, png_const_charp) {}

void PngRead(png_structp png, png_bytep out, std::size_t length) {
  auto* state = static_cast<PngState*>(png_get_io_ptr(png));
  if (length > state->size - state->pos) png_error(png, "the file ends early (truncated)");
  std::memcpy(out, state->data + state->pos, length);
  state->pos += length;
}

void PngWrite(png_structp png, png_bytep data, std::size_t length) {
  auto* state = static_cast<PngState*>(png_get_io_ptr(png));
  bool failed = false;
  try {
    state->out->insert(state->out->end(), data, data + length);
  } catch (...) {
    failed = true;
  }
  if (failed) png_error(png, "out of memory");
}

void PngFlush(png_structp) {}

class PngReadGuard {
 public:
  explicit PngReadGuard(PngState* state)
      : png_(png_create_read_struct(PNG_LIBPNG_VER_STRING, state, PngError, PngWarning)),
        info_(png_ ? png_create_info_struct(png_) : nullptr) {}
  ~PngReadGuard() { png_destroy_read_struct(&png_, &info_, nullptr); }
  PngReadGuard(const PngReadGuard&) = delete;
  PngReadGuard& operator=(const PngReadGuard&) = delete;
  png_structp png() const { return png_; }
  png_infop info() const { return info_; }

 private:
  png_structp png_;
  png_infop info_;
};

struct PngHeader {
  png_uint_32 width = 0, height = 0;
  int bit_depth = 0;  // after the transformations: 8 or 16
  int channels = 0;
  int stored_bits_per_pixel = 0;  // as the file stores them, before the transformations
};

// Setjmp frame: reads the header and sets up the expansions to 8/16-bit
// grey(+alpha)/RGB(A) samples in native byte order.
bool PngReadHeader(png_structp png, png_infop info, PngHeader* header) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_info(png, info);
  const int color_type = png_get_color_type(png, info);
  const int bit_depth = png_get_bit_depth(png, info);
  header->stored_bits_per_pixel = bit_depth * png_get_channels(png, info);
  if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color_type == PNG_COLOR_TYPE_GRAY && bit_depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  if (bit_depth == 16 && HostIsLittleEndian()) png_set_swap(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  header->width = png_get_image_width(png, info);
  header->height = png_get_image_height(png, info);
  header->bit_depth = png_get_bit_depth(png, info);
  header->channels = png_get_channels(png, info);
  return true;
}

// Setjmp frame: decodes every row and reads on to IEND, so that a file cut
// anywhere is refused.
bool PngReadRows(png_structp png, png_infop info, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_image(png, rows);
  png_read_end(png, info);
  return true;
}

ImageRaster DecodePng(const std::uint8_t* data, std::size_t size, const std::string& name, const ReadLimits& limits) {
  PngState state;
  state.data = data;
  state.size = size;
  PngReadGuard guard(&state);
  if (!guard.png() || !guard.info()) Refuse(name, "PNG: libpng could not start (out of memory)");
  png_set_read_fn(guard.png(), &state, PngRead);
  PngHeader header;
  if (!PngReadHeader(guard.png(), guard.info(), &header)) Refuse(name, std::string("PNG: ") + state.message);
  CheckDimensions(name, "PNG", header.width, header.height);
  if ((header.bit_depth != 8 && header.bit_depth != 16) || header.channels < 1 || header.channels > 4)
    Refuse(name, "PNG: libpng gave " + std::to_string(header.channels) + " channels of " +
                     std::to_string(header.bit_depth) + " bits; expected 1-4 channels of 8 or 16 bits");
  // The pixel data are one zlib stream inside the file: at least the stored
  // bits of every pixel (interlacing and filter bytes only add) come out of
  // at most kMaxDeflateRatio bytes per byte of the file.
  const std::uint64_t pixels = std::uint64_t{header.width} * header.height;
  CheckFileCanHold(name, "PNG", header.width, header.height,
                   (pixels * static_cast<std::uint64_t>(header.stored_bits_per_pixel) + 7) / 8, kMaxDeflateRatio, size,
                   "pixel data");
  const SampleType type = header.bit_depth == 16 ? SampleType::kUint16 : SampleType::kUint8;
  CheckReadLimit(name, "PNG", limits, header.width, header.height,
                 size + RasterBytes(pixels, header.channels, type) + sizeof(png_bytep) * std::uint64_t{header.height});
  ImageRaster raster =
      MakeRaster(static_cast<int>(header.width), static_cast<int>(header.height), header.channels, type);
  std::vector<png_bytep> rows(header.height);
  for (png_uint_32 y = 0; y < header.height; ++y) rows[y] = SampleBytes(raster) + y * RowBytes(raster);
  if (!PngReadRows(guard.png(), guard.info(), rows.data())) Refuse(name, std::string("PNG: ") + state.message);
  return raster;
}

class PngWriteGuard {
 public:
  explicit PngWriteGuard(PngState* state)
      : png_(png_create_write_struct(PNG_LIBPNG_VER_STRING, state, PngError, PngWarning)),
        info_(png_ ? png_create_info_struct(png_) : nullptr) {}
  ~PngWriteGuard() { png_destroy_write_struct(&png_, &info_); }
  PngWriteGuard(const PngWriteGuard&) = delete;
  PngWriteGuard& operator=(const PngWriteGuard&) = delete;
  png_structp png() const { return png_; }
  png_infop info() const { return info_; }

 private:
  png_structp png_;
  png_infop info_;
};

int PngColorType(int channels) {
  switch (channels) {
    case 1: return PNG_COLOR_TYPE_GRAY;
    case 2: return PNG_COLOR_TYPE_GRAY_ALPHA;
    case 3: return PNG_COLOR_TYPE_RGB;
    default: return PNG_COLOR_TYPE_RGBA;
  }
}

// Setjmp frame: writes the whole PNG.  zlib level 1 with the Sub filter:
// quick-looks are written on every run and must be fast; the files are a
// little larger than with libpng's defaults.
bool PngWriteAll(png_structp png, png_infop info, const ImageRaster* image, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  const int bit_depth = image->type == SampleType::kUint16 ? 16 : 8;
  png_set_IHDR(png, info, static_cast<png_uint_32>(image->width), static_cast<png_uint_32>(image->height), bit_depth,
               PngColorType(image->channels), PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 1);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
  png_write_info(png, info);
  if (bit_depth == 16 && HostIsLittleEndian()) png_set_swap(png);
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  return true;
}

// ---------------------------------------------------------------------------
// JPEG (libjpeg-turbo)

struct JpegErrorState {
  jpeg_error_mgr manager;  // first: libjpeg passes &manager, cast back here
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
  bool warned;
};

void JpegErrorExit(j_common_ptr cinfo) {
  auto* state = reinterpret_cast<JpegErrorState*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, state->message);
  std::longjmp(state->jump, 1);
}

// Level -1 is a warning: data that libjpeg works around (a file that ends
// early is filled with grey, corrupt markers are skipped).  The first one is
// kept and the image refused; trace messages (level >= 0) are ignored.
void JpegEmitMessage(j_common_ptr cinfo, int level) {
  auto* state = reinterpret_cast<JpegErrorState*>(cinfo->err);
  if (level >= 0) return;
  ++cinfo->err->num_warnings;
  if (!state->warned) (*cinfo->err->format_message)(cinfo, state->message);
  state->warned = true;
}

void JpegOutputMessage(j_common_ptr) {}

// Setjmp frame.
bool JpegCreate(jpeg_decompress_struct* cinfo, JpegErrorState* state) {
  if (setjmp(state->jump)) return false;
  jpeg_create_decompress(cinfo);
  return true;
}

// Setjmp frame: reads the header, up to and with the first scan's header.
bool JpegReadHeader(jpeg_decompress_struct* cinfo, JpegErrorState* state, const std::uint8_t* data,
                    std::size_t size) {
  if (setjmp(state->jump)) return false;
  jpeg_mem_src(cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(cinfo, TRUE);
  return true;
}

// Setjmp frame: starts decompression (a multi-scan file's coefficient
// buffer is allocated here).
bool JpegStartDecompress(jpeg_decompress_struct* cinfo, JpegErrorState* state) {
  if (setjmp(state->jump)) return false;
  jpeg_start_decompress(cinfo);
  return true;
}

// 8 x 8 blocks of a JPEG from its header (ITU-T T.81 A.1.1): component c has
// ceil(X · H_c / H_max) x ceil(Y · V_c / V_max) samples.
struct JpegBlocks {
  std::uint64_t first_scan = 0;  // blocks of the components of the first scan, not padded to MCUs
  std::uint64_t padded = 0;      // blocks of every component padded to whole MCUs (libjpeg's coefficient buffer)
};
JpegBlocks CountJpegBlocks(const jpeg_decompress_struct& c) {
  int h_max = 1, v_max = 1;
  for (int i = 0; i < c.num_components; ++i) {
    h_max = std::max(h_max, c.comp_info[i].h_samp_factor);
    v_max = std::max(v_max, c.comp_info[i].v_samp_factor);
  }
  const auto ceil_div = [](std::uint64_t a, std::uint64_t b) { return (a + b - 1) / b; };
  const auto blocks = [&](const jpeg_component_info& comp, bool padded) {
    const auto h = static_cast<std::uint64_t>(std::max(comp.h_samp_factor, 1));
    const auto v = static_cast<std::uint64_t>(std::max(comp.v_samp_factor, 1));
    std::uint64_t across = ceil_div(ceil_div(std::uint64_t{c.image_width} * h, static_cast<std::uint64_t>(h_max)), 8);
    std::uint64_t down = ceil_div(ceil_div(std::uint64_t{c.image_height} * v, static_cast<std::uint64_t>(v_max)), 8);
    if (padded) {
      across = ceil_div(across, h) * h;
      down = ceil_div(down, v) * v;
    }
    return across * down;
  };
  JpegBlocks b;
  for (int i = 0; i < c.num_components; ++i) b.padded += blocks(c.comp_info[i], true);
  for (int i = 0; i < c.comps_in_scan && i < MAX_COMPS_IN_SCAN; ++i)
    if (c.cur_comp_info[i]) b.first_scan += blocks(*c.cur_comp_info[i], false);
  return b;
}

// Setjmp frame.
bool JpegReadRows(jpeg_decompress_struct* cinfo, JpegErrorState* state, unsigned char* out, std::size_t row_bytes) {
  if (setjmp(state->jump)) return false;
  while (cinfo->output_scanline < cinfo->output_height) {
    JSAMPROW row = out + cinfo->output_scanline * row_bytes;
    jpeg_read_scanlines(cinfo, &row, 1);
  }
  jpeg_finish_decompress(cinfo);
  return true;
}

class JpegGuard {
 public:
  explicit JpegGuard(jpeg_decompress_struct* cinfo) : cinfo_(cinfo) {}
  ~JpegGuard() { jpeg_destroy_decompress(cinfo_); }  // safe on a struct never created (mem == NULL)
  JpegGuard(const JpegGuard&) = delete;
  JpegGuard& operator=(const JpegGuard&) = delete;

 private:
  jpeg_decompress_struct* cinfo_;
};

std::string JpegColourSpaceName(J_COLOR_SPACE space) {
  switch (space) {
    case JCS_CMYK: return "CMYK";
    case JCS_YCCK: return "YCCK";
    default: return "colour space " + std::to_string(static_cast<int>(space));
  }
}

ImageRaster DecodeJpeg(const std::uint8_t* data, std::size_t size, const std::string& name, const ReadLimits& limits) {
  jpeg_decompress_struct cinfo;
  std::memset(&cinfo, 0, sizeof cinfo);
  JpegErrorState state;
  std::memset(&state, 0, sizeof state);
  cinfo.err = jpeg_std_error(&state.manager);
  state.manager.error_exit = JpegErrorExit;
  state.manager.emit_message = JpegEmitMessage;
  state.manager.output_message = JpegOutputMessage;
  JpegGuard guard(&cinfo);
  if (!JpegCreate(&cinfo, &state)) Refuse(name, std::string("JPEG: ") + state.message);
  if (!JpegReadHeader(&cinfo, &state, data, size)) Refuse(name, std::string("JPEG: ") + state.message);
  if (state.warned) Refuse(name, std::string("JPEG: corrupt data: ") + state.message);
  if (cinfo.jpeg_color_space == JCS_GRAYSCALE)
    cinfo.out_color_space = JCS_GRAYSCALE;
  else if (cinfo.jpeg_color_space == JCS_YCbCr || cinfo.jpeg_color_space == JCS_RGB)
    cinfo.out_color_space = JCS_RGB;
  else
    Refuse(name, "JPEG: " + JpegColourSpaceName(cinfo.jpeg_color_space) +
                     " JPEG is not supported; expected grey or colour (YCbCr/RGB)");
  CheckDimensions(name, "JPEG", cinfo.image_width, cinfo.image_height);
  // Work in proportion to the file: a Huffman-coded scan codes each block of
  // its components in at least one bit (a DC difference code; T.81 F.1.2.1,
  // G.1.2.1), and the first scan of a progressive file is a DC scan (G.1.1.1.1).
  // Arithmetic coding has no such floor; the memory limit still holds.
  const JpegBlocks blocks = CountJpegBlocks(cinfo);
  if (!cinfo.arith_code && (!cinfo.progressive_mode || cinfo.Ss == 0) && blocks.first_scan / 8 > size)
    Refuse(name, "JPEG: the " + SizeText(cinfo.image_width, cinfo.image_height) + " image's first scan codes " +
                     std::to_string(blocks.first_scan) + " blocks of 8x8 samples, more than a file of " +
                     std::to_string(size) + " bytes can hold at one bit each (truncated or corrupt)");
  // A progressive or multi-scan file is decoded through a coefficient buffer
  // of the whole image (a JBLOCK, 64 coefficients, per block).
  const bool whole_image = cinfo.progressive_mode || cinfo.comps_in_scan < cinfo.num_components;
  const int out_components = cinfo.out_color_space == JCS_GRAYSCALE ? 1 : 3;
  const std::uint64_t pixels = std::uint64_t{cinfo.image_width} * cinfo.image_height;
  CheckReadLimit(name, "JPEG", limits, cinfo.image_width, cinfo.image_height,
                 size + RasterBytes(pixels, out_components, SampleType::kUint8) +
                     (whole_image ? blocks.padded * sizeof(JBLOCK) : 0));
  // libjpeg's own large buffers obey the limit too (libjpeg-turbo's memory
  // manager refuses past max_memory_to_use; 0 would mean no limit).
  cinfo.mem->max_memory_to_use = static_cast<long>(std::clamp<std::uint64_t>(limits.max_bytes, 1, LONG_MAX));
  if (!JpegStartDecompress(&cinfo, &state)) Refuse(name, std::string("JPEG: ") + state.message);
  if (state.warned) Refuse(name, std::string("JPEG: corrupt data: ") + state.message);
  if (cinfo.output_width != cinfo.image_width || cinfo.output_height != cinfo.image_height ||
      cinfo.output_components != out_components)
    Refuse(name, "JPEG: libjpeg gave " + SizeText(cinfo.output_width, cinfo.output_height) + " pixels of " +
                     std::to_string(cinfo.output_components) + " components; expected the header's " +
                     SizeText(cinfo.image_width, cinfo.image_height) + " of " + std::to_string(out_components));
  ImageRaster raster = MakeRaster(static_cast<int>(cinfo.output_width), static_cast<int>(cinfo.output_height),
                                  cinfo.output_components, SampleType::kUint8);
  if (!JpegReadRows(&cinfo, &state, raster.u8.data(), RowBytes(raster)))
    Refuse(name, std::string("JPEG: ") + state.message);
  if (state.warned) Refuse(name, std::string("JPEG: corrupt data: ") + state.message);
  return raster;
}

// The encoder (EncodeJpeg).  Setjmp frame: everything from creating the
// compressor to its last row; the memory destination's buffer is libjpeg's
// (malloc), freed by the caller's guard.
bool JpegCompressAll(jpeg_compress_struct* cinfo, JpegErrorState* state, const ImageRaster* image, int quality,
                     unsigned char** buffer, unsigned long* size) {
  if (setjmp(state->jump)) return false;
  jpeg_create_compress(cinfo);
  jpeg_mem_dest(cinfo, buffer, size);
  cinfo->image_width = static_cast<JDIMENSION>(image->width);
  cinfo->image_height = static_cast<JDIMENSION>(image->height);
  cinfo->input_components = image->channels;
  cinfo->in_color_space = image->channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_set_defaults(cinfo);  // YCbCr for RGB input, Huffman tables optimised off, baseline
  jpeg_set_quality(cinfo, quality, TRUE);
  cinfo->dct_method = JDCT_ISLOW;
  if (image->channels == 3) {
    // 4:2:0: luma at full resolution, each chroma sampled once per 2 x 2
    // block (T.81 A.1.1: H_Y = V_Y = 2, H_C = V_C = 1).
    cinfo->comp_info[0].h_samp_factor = 2;
    cinfo->comp_info[0].v_samp_factor = 2;
    for (int c = 1; c < 3; ++c) cinfo->comp_info[c].h_samp_factor = cinfo->comp_info[c].v_samp_factor = 1;
  }
  jpeg_start_compress(cinfo, TRUE);
  const std::size_t row_bytes = static_cast<std::size_t>(image->width) * static_cast<std::size_t>(image->channels);
  while (cinfo->next_scanline < cinfo->image_height) {
    JSAMPROW row = const_cast<JSAMPLE*>(image->u8.data() + cinfo->next_scanline * row_bytes);
    jpeg_write_scanlines(cinfo, &row, 1);
  }
  jpeg_finish_compress(cinfo);
  return true;
}

class JpegCompressGuard {
 public:
  explicit JpegCompressGuard(jpeg_compress_struct* cinfo) : cinfo_(cinfo) {}
  ~JpegCompressGuard() {
    jpeg_destroy_compress(cinfo_);  // safe on a struct never created (mem == NULL)
    std::free(buffer);
  }
  JpegCompressGuard(const JpegCompressGuard&) = delete;
  JpegCompressGuard& operator=(const JpegCompressGuard&) = delete;
  unsigned char* buffer = nullptr;
  unsigned long size = 0;

 private:
  jpeg_compress_struct* cinfo_;
};

// ---------------------------------------------------------------------------
// TIFF (libtiff)

// Bytes in memory as a libtiff client file: read from `data`, or written to
// `out` (which grows).  Holds the first error message libtiff reported.
struct TiffStream {
  const std::uint8_t* data = nullptr;
  std::vector<std::uint8_t>* out = nullptr;
  std::uint64_t size = 0, pos = 0;
  std::string name;  // removed from libtiff's messages, which often repeat it
  char message[kMessageSize] = "";
};

tmsize_t TiffReadProc(thandle_t handle, void* buffer, tmsize_t length) {
  auto* s = static_cast<TiffStream*>(handle);
  if (length <= 0 || s->pos >= s->size) return 0;
  const std::uint64_t n = std::min<std::uint64_t>(static_cast<std::uint64_t>(length), s->size - s->pos);
  const std::uint8_t* source = s->data ? s->data : s->out->data();
  std::memcpy(buffer, source + s->pos, static_cast<std::size_t>(n));
  s->pos += n;
  return static_cast<tmsize_t>(n);
}

tmsize_t TiffWriteProc(thandle_t handle, void* buffer, tmsize_t length) {
  auto* s = static_cast<TiffStream*>(handle);
  if (!s->out || length < 0) return -1;
  const std::uint64_t end = s->pos + static_cast<std::uint64_t>(length);
  try {
    if (end > s->out->size()) s->out->resize(static_cast<std::size_t>(end));
  } catch (...) {
    return -1;
  }
  std::memcpy(s->out->data() + s->pos, buffer, static_cast<std::size_t>(length));
  s->pos = end;
  s->size = std::max<std::uint64_t>(s->size, end);
  return length;
}

toff_t TiffSeekProc(thandle_t handle, toff_t offset, int whence) {
  auto* s = static_cast<TiffStream*>(handle);
  std::uint64_t base = 0;
  if (whence == SEEK_CUR) base = s->pos;
  if (whence == SEEK_END) base = s->size;
  s->pos = base + offset;
  return s->pos;
}

int TiffCloseProc(thandle_t) { return 0; }

toff_t TiffSizeProc(thandle_t handle) { return static_cast<TiffStream*>(handle)->size; }

// Reading maps the bytes directly (libtiff then checks every offset against
// the size); writing does not map.
int TiffMapProc(thandle_t handle, void** base, toff_t* size) {
  auto* s = static_cast<TiffStream*>(handle);
  if (!s->data) return 0;
  *base = const_cast<std::uint8_t*>(s->data);
  *size = s->size;
  return 1;
}

void TiffUnmapProc(thandle_t, void*, toff_t) {}

// Keeps the first error; returning 1 stops libtiff's global handler (which
// would print to stderr).
int TiffErrorHandler(TIFF*, void* user_data, const char* module, const char* format, va_list args) {
  auto* s = static_cast<TiffStream*>(user_data);
  if (s->message[0] != '\0') return 1;
  char text[kMessageSize - 128];
  std::vsnprintf(text, sizeof text, format, args);
  std::snprintf(s->message, sizeof s->message, "%.100s%s%s", module ? module : "", module ? ": " : "", text);
  return 1;
}

// Warnings (unknown tags, odd but readable values) are not printed, not fatal.
int TiffWarningHandler(TIFF*, void*, const char*, const char*, va_list) { return 1; }

// libtiff's first message without the repeated stream name; `fallback` when
// libtiff said nothing.
std::string TiffMessage(const TiffStream& s, const std::string& fallback) {
  std::string text = s.message[0] ? s.message : fallback;
  const std::string prefix = s.name + ": ";
  for (std::size_t at = text.find(prefix); !s.name.empty() && at != std::string::npos; at = text.find(prefix))
    text.erase(at, prefix.size());
  return text;
}

class TiffGuard {
 public:
  // `max_alloc`: the largest single allocation libtiff may make (> 0).
  TiffGuard(TiffStream* stream, const char* mode, tmsize_t max_alloc = kTiffMaxSingleAlloc) {
    TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
    if (!options) return;
    TIFFOpenOptionsSetErrorHandlerExtR(options, TiffErrorHandler, stream);
    TIFFOpenOptionsSetWarningHandlerExtR(options, TiffWarningHandler, stream);
    TIFFOpenOptionsSetMaxSingleMemAlloc(options, max_alloc);
    tif_ = TIFFClientOpenExt(stream->name.c_str(), mode, stream, TiffReadProc, TiffWriteProc, TiffSeekProc,
                             TiffCloseProc, TiffSizeProc, TiffMapProc, TiffUnmapProc, options);
    TIFFOpenOptionsFree(options);
  }
  ~TiffGuard() {
    if (tif_) TIFFClose(tif_);
  }
  TiffGuard(const TiffGuard&) = delete;
  TiffGuard& operator=(const TiffGuard&) = delete;
  TIFF* get() const { return tif_; }
  // Closes the file (writing its directory when writing); false on failure.
  bool Close() {
    TIFF* tif = tif_;
    tif_ = nullptr;
    const bool flushed = TIFFFlush(tif) == 1;
    TIFFClose(tif);
    return flushed;
  }

 private:
  TIFF* tif_ = nullptr;
};

// What the first directory says about the samples.
struct TiffLayout {
  std::uint32_t width = 0, height = 0;
  std::uint16_t samples = 1, bits = 1, format = SAMPLEFORMAT_UINT, photometric = 0, planar = PLANARCONFIG_CONTIG;
  std::uint16_t extra = 0;  // extra (alpha or unspecified) samples, after the colour samples
  bool has_photometric = false;
  int colour_samples() const { return samples - extra; }
};

TiffLayout ReadTiffLayout(TIFF* tif, const TiffStream& stream, const std::string& name) {
  TiffLayout layout;
  if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &layout.width) || !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &layout.height))
    Refuse(name, "TIFF: " + TiffMessage(stream, "the image width or length tag is missing"));
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &layout.samples);
  TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &layout.bits);
  TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &layout.format);
  TIFFGetFieldDefaulted(tif, TIFFTAG_PLANARCONFIG, &layout.planar);
  layout.has_photometric = TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &layout.photometric) == 1;
  std::uint16_t* extra_types = nullptr;
  TIFFGetFieldDefaulted(tif, TIFFTAG_EXTRASAMPLES, &layout.extra, &extra_types);
  if (layout.samples < 1 || layout.extra >= layout.samples)
    Refuse(name, "TIFF: " + std::to_string(layout.samples) + " samples per pixel with " +
                     std::to_string(layout.extra) + " extra samples; expected at least one colour sample");
  return layout;
}

std::string TiffSampleText(const TiffLayout& layout) {
  std::string kind = "format " + std::to_string(layout.format);
  if (layout.format == SAMPLEFORMAT_UINT) kind = "unsigned integer";
  if (layout.format == SAMPLEFORMAT_INT) kind = "signed integer";
  if (layout.format == SAMPLEFORMAT_IEEEFP) kind = "float";
  if (layout.format == SAMPLEFORMAT_VOID) kind = "untyped";
  if (layout.format == SAMPLEFORMAT_COMPLEXINT || layout.format == SAMPLEFORMAT_COMPLEXIEEEFP) kind = "complex";
  return std::to_string(layout.bits) + "-bit " + kind;
}

// The sample type the exact path reads, or false.
bool TiffExactType(const TiffLayout& layout, SampleType* type) {
  const bool grey = layout.photometric == PHOTOMETRIC_MINISBLACK && layout.colour_samples() == 1;
  const bool rgb = layout.photometric == PHOTOMETRIC_RGB && layout.colour_samples() == 3;
  if (!layout.has_photometric || !(grey || rgb) || layout.extra > 1) return false;
  const bool unsigned_int = layout.format == SAMPLEFORMAT_UINT;
  const bool ieee = layout.format == SAMPLEFORMAT_IEEEFP;
  if (unsigned_int && layout.bits == 8) *type = SampleType::kUint8;
  else if (unsigned_int && layout.bits == 16) *type = SampleType::kUint16;
  else if (ieee && layout.bits == 32) *type = SampleType::kFloat32;
  else if (ieee && layout.bits == 64) *type = SampleType::kFloat64;
  else return false;
  return true;
}

// Work in proportion to the file, not to what it claims: with no compression
// the strips or tiles hold every sample; deflate, LZW and PackBits decode to at
// most about 1032, 4096 and 64 times their bytes (a zlib stream; a 9-bit code
// for a string of up to 4096 bytes; 2 bytes for a run of 128).  JPEG (new and
// old style) codes every 8 x 8 block of every component with at least one bit
// (a baseline block's DC code and end-of-block; a progressive DC scan's code
// per block), and the largest MCU of ITU T.81 (4 x 4 luma blocks, one block of
// each chroma) is 18 blocks for 32 x 32 pixels of 3 samples, so at most 1366
// samples, 2731 bytes at 12 bits decoded to 16, per byte: the bound 4096 holds.
// libjpeg decodes a stream cut short as grey rather than failing, so without
// it a file of 200 bytes claiming 4 x 50 M pixels was accepted (found by
// fuzzing; regressions/image_tiff_ojpeg_claims_200M_pixels).  Other
// compressions (CCITT fax: a blank row costs one bit whatever its width; the
// rest) have no such bound (0) and keep the 2^28-pixel limit.
std::uint64_t TiffLargestExpansion(TIFF* tif) {
  std::uint16_t compression = COMPRESSION_NONE;
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
  switch (compression) {
    case COMPRESSION_NONE: return 1;
    case COMPRESSION_ADOBE_DEFLATE:
    case COMPRESSION_DEFLATE: return 1032;
    case COMPRESSION_LZW: return 4096;
    case COMPRESSION_PACKBITS: return 64;
    case COMPRESSION_JPEG:
    case COMPRESSION_OJPEG: return 4096;
    default: return 0;
  }
}

// A compression this build of libtiff cannot decode (an unknown code, e.g.
// 0, or a codec not configured) is refused before anything is allocated:
// libtiff would fail only at the first strip, after the raster (found by
// fuzzing: a 296-byte file claiming 67 108 868 × 3 pixels with compression 0).
void CheckTiffCompression(TIFF* tif, const std::string& name) {
  std::uint16_t compression = COMPRESSION_NONE;
  TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
  if (!TIFFIsCODECConfigured(compression))
    Refuse(name, "TIFF: compression " + std::to_string(compression) +
                     " is not one libtiff can decode here; expected none, deflate, LZW, PackBits or another "
                     "configured codec (re-save the image uncompressed or with deflate)");
}

// Refuses `what` (the image, or one strip or tile) when its `bytes` exceed
// what a file of `size` bytes can decode to.
void CheckTiffClaim(TIFF* tif, std::uint64_t bytes, std::uint64_t size, const std::string& what,
                    const std::string& name) {
  const std::uint64_t ratio = TiffLargestExpansion(tif);
  if (ratio != 0 && bytes / ratio > size)
    Refuse(name, "TIFF: " + what + " claims " + std::to_string(bytes) + " bytes, more than a file of " +
                     std::to_string(size) + " bytes can hold (truncated or corrupt)");
}

// Tiles are at most the image's size rounded up to a multiple of 16 (TIFF 6.0
// §15: tile sides are multiples of 16), or 1024 pixels, in each direction:
// libtiff decodes a whole tile into one buffer, so a tile side the file
// claims is an allocation whatever the compression.
void CheckTiffTiles(TIFF* tif, const TiffLayout& layout, const std::string& name) {
  if (!TIFFIsTiled(tif)) return;
  std::uint32_t tile_width = 0, tile_length = 0;
  TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tile_width);
  TIFFGetField(tif, TIFFTAG_TILELENGTH, &tile_length);
  const auto largest = [](std::uint32_t side) { return std::max<std::uint64_t>(1024, (std::uint64_t{side} + 15) / 16 * 16); };
  if (tile_width > largest(layout.width) || tile_length > largest(layout.height))
    Refuse(name, "TIFF: tiles of " + SizeText(tile_width, tile_length) + " pixels for a " +
                     SizeText(layout.width, layout.height) +
                     " image; expected tiles no larger than the image (or 1024 pixels) in each direction");
}

// One strip or tile: its top-left pixel, its stored width (a tile's full
// width, a strip's image width) and the rows and columns inside the image.
struct TiffBlock {
  std::uint32_t x0, y0, stored_width, rows, cols;
  std::uint16_t plane;
};

// Copies one decoded block into the raster (`plane` is the channel of a
// planar file, 0 when interleaved).
void CopyTiffBlock(const std::vector<unsigned char>& block, const TiffBlock& b, bool planar, ImageRaster& raster) {
  const std::size_t sample = BytesPerSample(raster.type);
  const std::size_t channels = static_cast<std::size_t>(raster.channels);
  const std::size_t block_pixel = planar ? sample : sample * channels;
  unsigned char* out = SampleBytes(raster);
  for (std::uint32_t r = 0; r < b.rows; ++r) {
    const unsigned char* src = block.data() + static_cast<std::size_t>(r) * b.stored_width * block_pixel;
    unsigned char* dst = out + ((static_cast<std::size_t>(b.y0) + r) * static_cast<std::size_t>(raster.width) + b.x0) *
                                   sample * channels;
    if (!planar) {
      std::memcpy(dst, src, static_cast<std::size_t>(b.cols) * block_pixel);
      continue;
    }
    dst += static_cast<std::size_t>(b.plane) * sample;
    for (std::uint32_t c = 0; c < b.cols; ++c) std::memcpy(dst + c * sample * channels, src + c * sample, sample);
  }
}

// Reads every strip or tile of every plane exactly into `raster`.
void ReadTiffExact(TIFF* tif, const TiffLayout& layout, const TiffStream& stream, const std::string& name,
                   ImageRaster& raster) {
  const bool tiled = TIFFIsTiled(tif) != 0;
  const bool planar = layout.planar == PLANARCONFIG_SEPARATE && layout.samples > 1;
  std::uint32_t block_width = layout.width, block_height = layout.height;
  if (tiled) {
    TIFFGetField(tif, TIFFTAG_TILEWIDTH, &block_width);
    TIFFGetField(tif, TIFFTAG_TILELENGTH, &block_height);
  } else {
    TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &block_height);
    block_height = std::min(std::max<std::uint32_t>(block_height, 1), layout.height);
  }
  const tmsize_t block_size = tiled ? TIFFTileSize(tif) : TIFFStripSize(tif);
  if (block_width == 0 || block_height == 0 || block_size <= 0)
    Refuse(name, "TIFF: " + TiffMessage(stream, std::string("the ") + (tiled ? "tile" : "strip") + " size is invalid"));
  CheckTiffClaim(tif, static_cast<std::uint64_t>(block_size), stream.size, tiled ? "a tile" : "a strip", name);
  std::vector<unsigned char> block(static_cast<std::size_t>(block_size));
  const std::size_t block_pixel = BytesPerSample(raster.type) * (planar ? 1 : layout.samples);
  const std::uint16_t planes = planar ? layout.samples : 1;
  for (std::uint16_t plane = 0; plane < planes; ++plane) {
    for (std::uint32_t y0 = 0; y0 < layout.height; y0 += block_height) {
      for (std::uint32_t x0 = 0; x0 < layout.width; x0 += block_width) {
        TiffBlock b{x0, y0, block_width, std::min(block_height, layout.height - y0),
                    std::min(block_width, layout.width - x0), plane};
        const tmsize_t got =
            tiled ? TIFFReadEncodedTile(tif, TIFFComputeTile(tif, x0, y0, 0, plane), block.data(), block_size)
                  : TIFFReadEncodedStrip(tif, TIFFComputeStrip(tif, y0, plane), block.data(), block_size);
        const std::size_t needed = ((b.rows - 1) * static_cast<std::size_t>(block_width) + b.cols) * block_pixel;
        if (got < 0 || static_cast<std::size_t>(got) < needed)
          Refuse(name, "TIFF: " + TiffMessage(stream, "a strip or tile holds fewer bytes than its pixels need"));
        CopyTiffBlock(block, b, planar, raster);
      }
    }
  }
}

bool TiffIsGrey(const TiffLayout& layout) {
  return (layout.photometric == PHOTOMETRIC_MINISBLACK || layout.photometric == PHOTOMETRIC_MINISWHITE) &&
         layout.colour_samples() == 1;
}

// Files of at most 8 bits per sample through libtiff's RGBA interface, rows
// as stored (the Orientation tag is ignored, as on the exact path).
ImageRaster ReadTiffRgba(TIFF* tif, const TiffLayout& layout, const TiffStream& stream, const std::string& name,
                         const ReadLimits& limits) {
  char message[1024] = "";
  if (!TIFFRGBAImageOK(tif, message)) Refuse(name, "TIFF: " + std::string(message));
  const int channels = (TiffIsGrey(layout) ? 1 : 3) + (layout.extra > 0 ? 1 : 0);
  // The raster and libtiff's ABGR copy of it (4 bytes per pixel).
  const std::uint64_t pixels = std::uint64_t{layout.width} * layout.height;
  CheckReadLimit(name, "TIFF", limits, layout.width, layout.height,
                 stream.size + RasterBytes(pixels, channels, SampleType::kUint8) + 4 * pixels);
  ImageRaster raster = MakeRaster(static_cast<int>(layout.width), static_cast<int>(layout.height), channels,
                                  SampleType::kUint8);
  std::vector<std::uint32_t> abgr(raster.pixel_count());
  TIFFRGBAImage image;
  if (!TIFFRGBAImageBegin(&image, tif, 1, message)) Refuse(name, "TIFF: " + std::string(message));
  image.req_orientation = image.orientation;
  const int ok = TIFFRGBAImageGet(&image, abgr.data(), layout.width, layout.height);
  TIFFRGBAImageEnd(&image);
  if (!ok) Refuse(name, "TIFF: " + TiffMessage(stream, "libtiff could not decode the image"));
  for (std::size_t i = 0; i < abgr.size(); ++i) {
    const std::uint32_t p = abgr[i];
    const std::uint8_t rgba[4] = {static_cast<std::uint8_t>(TIFFGetR(p)), static_cast<std::uint8_t>(TIFFGetG(p)),
                                  static_cast<std::uint8_t>(TIFFGetB(p)), static_cast<std::uint8_t>(TIFFGetA(p))};
    std::uint8_t* out = raster.u8.data() + i * static_cast<std::size_t>(channels);
    if (channels <= 2) out[0] = rgba[0];
    else std::copy_n(rgba, 3, out);
    if (layout.extra > 0) out[channels - 1] = rgba[3];
  }
  return raster;
}

// libtiff reads an image whose file ends inside the last bytes of its
// directory (the next-directory offset); such a file is cut short and refused
// too.  Classic TIFF: a 2-byte entry count, 12-byte entries, a 4-byte offset;
// BigTIFF: 8, 20 and 8 bytes (TIFF 6.0 §2; BigTIFF design).
void CheckTiffDirectoryComplete(TIFF* tif, const std::uint8_t* data, std::size_t size, const std::string& name) {
  const bool big = TIFFIsBigTIFF(tif) != 0, little_endian = data[0] == 'I';
  const std::uint64_t count_bytes = big ? 8 : 2, entry_bytes = big ? 20 : 12, next_bytes = big ? 8 : 4;
  const std::uint64_t offset = TIFFCurrentDirOffset(tif);
  bool complete = offset <= size && size - offset >= count_bytes;
  std::uint64_t count = 0;
  for (std::uint64_t i = 0; complete && i < count_bytes; ++i) {
    const std::uint64_t byte = data[offset + (little_endian ? count_bytes - 1 - i : i)];
    count = (count << 8) | byte;
  }
  const std::uint64_t left = complete ? size - offset - count_bytes : 0;
  complete = complete && left / entry_bytes >= count && left - count * entry_bytes >= next_bytes;
  if (!complete) Refuse(name, "TIFF: the file ends early (truncated) inside its image directory");
}

ImageRaster DecodeTiff(const std::uint8_t* data, std::size_t size, const std::string& name, const ReadLimits& limits) {
  TiffStream stream;
  stream.data = data;
  stream.size = size;
  stream.name = name;
  // libtiff's single allocations within the memory limit, but at least 1 MiB
  // for its own small ones (its handle, tag arrays, colour maps): the large
  // ones, strips and tiles, are counted below.
  TiffGuard tif(&stream, "r",
                static_cast<tmsize_t>(std::clamp<std::uint64_t>(limits.max_bytes, kTiffMinSingleAlloc,
                                                                static_cast<std::uint64_t>(kTiffMaxSingleAlloc))));
  if (!tif.get()) Refuse(name, "TIFF: " + TiffMessage(stream, "libtiff could not open the file"));
  CheckTiffDirectoryComplete(tif.get(), data, size, name);
  const TiffLayout layout = ReadTiffLayout(tif.get(), stream, name);
  CheckDimensions(name, "TIFF", layout.width, layout.height);
  CheckTiffCompression(tif.get(), name);
  CheckTiffClaim(tif.get(), std::uint64_t{layout.width} * layout.height * layout.samples * layout.bits / 8, size,
                 "the " + SizeText(layout.width, layout.height) + " image", name);
  CheckTiffTiles(tif.get(), layout, name);
  SampleType type = SampleType::kUint8;
  if (TiffExactType(layout, &type)) {
    // The raster and one strip or tile (ReadTiffExact refuses an invalid size).
    const tmsize_t block = TIFFIsTiled(tif.get()) ? TIFFTileSize(tif.get()) : TIFFStripSize(tif.get());
    CheckReadLimit(name, "TIFF", limits, layout.width, layout.height,
                   size + RasterBytes(std::uint64_t{layout.width} * layout.height, layout.samples, type) +
                       static_cast<std::uint64_t>(std::max<tmsize_t>(block, 0)));
    ImageRaster raster =
        MakeRaster(static_cast<int>(layout.width), static_cast<int>(layout.height), layout.samples, type);
    ReadTiffExact(tif.get(), layout, stream, name, raster);
    return raster;
  }
  if (layout.bits <= 8 && (layout.format == SAMPLEFORMAT_UINT || layout.format == SAMPLEFORMAT_VOID) &&
      layout.extra <= 1)
    return ReadTiffRgba(tif.get(), layout, stream, name, limits);
  Refuse(name, "TIFF with " + std::to_string(layout.samples) + " samples per pixel of " + TiffSampleText(layout) +
                   " (photometric interpretation " +
                   (layout.has_photometric ? std::to_string(layout.photometric) : std::string("missing")) +
                   ") is not supported; expected grey or RGB(A) of 8/16-bit unsigned or 32/64-bit float samples");
}

// Setup of a TIFF being written; false if libtiff refused a tag.
bool SetTiffTags(TIFF* tif, const ImageRaster& image) {
  const bool is_float = image.type == SampleType::kFloat32 || image.type == SampleType::kFloat64;
  const auto bits = static_cast<std::uint16_t>(8 * BytesPerSample(image.type));
  const auto samples = static_cast<std::uint16_t>(image.channels);
  bool ok = TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(image.width)) == 1;
  ok = ok && TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(image.height)) == 1;
  ok = ok && TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, bits) == 1;
  ok = ok && TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, samples) == 1;
  ok = ok && TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, is_float ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT) == 1;
  ok = ok && TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, image.channels >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
  ok = ok && TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) == 1;
  ok = ok && TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_NONE) == 1;
  ok = ok && TIFFSetField(tif, TIFFTAG_ORIENTATION, ORIENTATION_TOPLEFT) == 1;
  if (image.channels == 2 || image.channels == 4) {
    const std::uint16_t alpha = EXTRASAMPLE_UNASSALPHA;
    ok = ok && TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, 1, &alpha) == 1;
  }
  return ok && TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, TIFFDefaultStripSize(tif, 0)) == 1;
}

// ---------------------------------------------------------------------------
// BMP (our own reader: the Windows bitmap layout of Microsoft's BITMAPINFOHEADER
// and its V4/V5 extensions)

std::uint16_t Le16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] | (p[1] << 8)); }
std::uint32_t Le32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

constexpr std::size_t kBmpFileHeader = 14;
constexpr std::uint32_t kBmpRgb = 0, kBmpRle8 = 1, kBmpRle4 = 2, kBmpBitFields = 3;

struct BmpHeader {
  std::uint32_t data_offset = 0, info_size = 0, compression = 0, colours_used = 0;
  long long width = 0, height = 0;  // height < 0: rows stored top-down
  std::uint16_t bits = 0;
  std::uint32_t masks[4] = {0, 0, 0, 0};  // R, G, B, A bit fields
};

BmpHeader ReadBmpHeader(const std::uint8_t* data, std::size_t size, const std::string& name) {
  if (size < kBmpFileHeader + 4) Refuse(name, "BMP: the file ends early (truncated) in its header");
  BmpHeader h;
  h.data_offset = Le32(data + 10);
  h.info_size = Le32(data + 14);
  if (h.info_size == 12 || h.info_size == 64)
    Refuse(name, "BMP: OS/2 bitmaps are not supported; expected a Windows bitmap (BITMAPINFOHEADER or later)");
  if (h.info_size != 40 && h.info_size != 52 && h.info_size != 56 && h.info_size != 108 && h.info_size != 124)
    Refuse(name, "BMP: info header of " + std::to_string(h.info_size) +
                     " bytes is not supported; expected 40, 52, 56, 108 or 124");
  if (size < kBmpFileHeader + h.info_size) Refuse(name, "BMP: the file ends early (truncated) in its header");
  const std::uint8_t* info = data + kBmpFileHeader;
  h.width = static_cast<std::int32_t>(Le32(info + 4));
  h.height = static_cast<std::int32_t>(Le32(info + 8));
  h.bits = Le16(info + 14);
  h.compression = Le32(info + 16);
  h.colours_used = Le32(info + 32);
  if (h.compression == kBmpBitFields) {
    // After a 40-byte header the three masks follow it; later headers hold them.
    const std::size_t mask_count = h.info_size >= 56 ? 4 : 3;
    if (size < kBmpFileHeader + 40 + 4 * mask_count) Refuse(name, "BMP: the file ends early (truncated) in its header");
    for (std::size_t i = 0; i < mask_count; ++i) h.masks[i] = Le32(info + 40 + 4 * i);
  }
  return h;
}

void CheckBmpSupported(const BmpHeader& h, const std::string& name) {
  const std::string expected = "; expected uncompressed 1/4/8-bit palettised, 24- or 32-bit";
  if (h.compression == kBmpRle8 || h.compression == kBmpRle4)
    Refuse(name, "BMP: run-length-encoded bitmaps are not supported" + expected);
  if (h.compression == kBmpBitFields) {
    const bool standard = h.masks[0] == 0x00FF0000u && h.masks[1] == 0x0000FF00u && h.masks[2] == 0x000000FFu &&
                          (h.masks[3] == 0 || h.masks[3] == 0xFF000000u);
    if (h.bits != 32 || !standard)
      Refuse(name, "BMP: " + std::to_string(h.bits) +
                       "-bit bit fields other than 8-bit R, G, B(, A) are not supported" + expected);
    return;
  }
  if (h.compression != kBmpRgb)
    Refuse(name, "BMP: compression " + std::to_string(h.compression) + " is not supported" + expected);
  if (h.bits != 1 && h.bits != 4 && h.bits != 8 && h.bits != 24 && h.bits != 32)
    Refuse(name, "BMP: " + std::to_string(h.bits) + " bits per pixel are not supported" + expected);
}

// The palette as R, G, B triplets.
std::vector<std::uint8_t> ReadBmpPalette(const std::uint8_t* data, std::size_t size, const BmpHeader& h,
                                         const std::string& name) {
  const std::uint32_t capacity = 1u << h.bits;
  const std::uint32_t entries = h.colours_used == 0 ? capacity : h.colours_used;
  if (entries > capacity)
    Refuse(name, "BMP: the palette has " + std::to_string(entries) + " colours; a " + std::to_string(h.bits) +
                     "-bit image has at most " + std::to_string(capacity));
  const std::size_t start = kBmpFileHeader + h.info_size;
  if (size < start + 4 * static_cast<std::size_t>(entries))
    Refuse(name, "BMP: the file ends early (truncated) in its palette");
  std::vector<std::uint8_t> rgb(3 * static_cast<std::size_t>(entries));
  for (std::uint32_t i = 0; i < entries; ++i) {
    const std::uint8_t* bgrx = data + start + 4 * static_cast<std::size_t>(i);
    rgb[3 * i + 0] = bgrx[2];
    rgb[3 * i + 1] = bgrx[1];
    rgb[3 * i + 2] = bgrx[0];
  }
  return rgb;
}

bool PaletteIsGrey(const std::vector<std::uint8_t>& rgb) {
  for (std::size_t i = 0; i < rgb.size(); i += 3)
    if (rgb[i] != rgb[i + 1] || rgb[i] != rgb[i + 2]) return false;
  return true;
}

// One stored row of a palettised bitmap into grey or RGB samples.
void DecodeBmpIndexedRow(const std::uint8_t* row, const BmpHeader& h, const std::vector<std::uint8_t>& palette,
                         std::uint8_t* out, int channels, const std::string& name) {
  const std::size_t entries = palette.size() / 3;
  const unsigned per_byte = 8u / h.bits, mask = (1u << h.bits) - 1u;
  for (long long x = 0; x < h.width; ++x) {
    const unsigned byte = row[static_cast<std::size_t>(x) / per_byte];
    const unsigned shift = 8u - h.bits * (1u + static_cast<unsigned>(x % per_byte));
    const std::size_t index = (byte >> shift) & mask;
    if (index >= entries)
      Refuse(name, "BMP: palette index " + std::to_string(index) + " is beyond the palette's " +
                       std::to_string(entries) + " colours");
    std::copy_n(palette.data() + 3 * index, channels, out + x * channels);
  }
}

// One stored row of a 24- or 32-bit bitmap (B, G, R(, X or A)) into RGB(A).
void DecodeBmpDirectRow(const std::uint8_t* row, const BmpHeader& h, std::uint8_t* out, int channels) {
  const std::size_t step = h.bits / 8u;
  for (long long x = 0; x < h.width; ++x, row += step, out += channels) {
    out[0] = row[2];
    out[1] = row[1];
    out[2] = row[0];
    if (channels == 4) out[3] = row[3];
  }
}

ImageRaster DecodeBmp(const std::uint8_t* data, std::size_t size, const std::string& name, const ReadLimits& limits) {
  BmpHeader h = ReadBmpHeader(data, size, name);
  const bool top_down = h.height < 0;
  h.height = top_down ? -h.height : h.height;
  CheckDimensions(name, "BMP", h.width, h.height);
  CheckBmpSupported(h, name);
  const std::vector<std::uint8_t> palette =
      h.bits <= 8 ? ReadBmpPalette(data, size, h, name) : std::vector<std::uint8_t>();
  int channels = 3;
  if (h.bits <= 8 && PaletteIsGrey(palette)) channels = 1;
  if (h.compression == kBmpBitFields && h.masks[3] != 0) channels = 4;
  const std::size_t stride = (static_cast<std::size_t>(h.width) * h.bits + 31) / 32 * 4;
  const std::size_t needed = stride * static_cast<std::size_t>(h.height);
  if (h.data_offset > size || size - h.data_offset < needed)
    Refuse(name, "BMP: the file ends early (truncated): the pixels need " + std::to_string(needed) +
                     " bytes from offset " + std::to_string(h.data_offset) + ", the file has " + std::to_string(size));
  const auto bmp_width = static_cast<std::uint64_t>(h.width), bmp_height = static_cast<std::uint64_t>(h.height);
  CheckReadLimit(name, "BMP", limits, bmp_width, bmp_height,
                 size + RasterBytes(bmp_width * bmp_height, channels, SampleType::kUint8));
  ImageRaster raster = MakeRaster(static_cast<int>(h.width), static_cast<int>(h.height), channels, SampleType::kUint8);
  for (long long y = 0; y < h.height; ++y) {
    const long long stored = top_down ? y : h.height - 1 - y;
    const std::uint8_t* row = data + h.data_offset + static_cast<std::size_t>(stored) * stride;
    std::uint8_t* out = raster.u8.data() + static_cast<std::size_t>(y) * RowBytes(raster);
    if (h.bits <= 8) DecodeBmpIndexedRow(row, h, palette, out, channels, name);
    else DecodeBmpDirectRow(row, h, out, channels);
  }
  return raster;
}

// ---------------------------------------------------------------------------
// Format by signature

enum class Format { kPng, kTiff, kBmp, kJpeg, kUnknown };

Format SniffFormat(const std::uint8_t* data, std::size_t size) {
  const auto starts = [&](const char* magic, std::size_t n) { return size >= n && std::memcmp(data, magic, n) == 0; };
  if (starts("\x89PNG\r\n\x1a\n", 8)) return Format::kPng;
  if (starts("II*\0", 4) || starts("MM\0*", 4) || starts("II+\0", 4) || starts("MM\0+", 4)) return Format::kTiff;
  if (starts("BM", 2)) return Format::kBmp;
  if (starts("\xFF\xD8\xFF", 3)) return Format::kJpeg;
  return Format::kUnknown;
}

}  // namespace

std::string SampleTypeName(SampleType type) {
  switch (type) {
    case SampleType::kUint8: return "8-bit unsigned";
    case SampleType::kUint16: return "16-bit unsigned";
    case SampleType::kFloat32: return "32-bit float";
    case SampleType::kFloat64: return "64-bit float";
  }
  return "unknown sample type";
}

ImageRaster MakeRaster(int width, int height, int channels, SampleType type) {
  FILMCOLOR_CHECK(width > 0 && height > 0);
  FILMCOLOR_CHECK(channels >= 1 && channels <= 4);
  ImageRaster r;
  r.width = width;
  r.height = height;
  r.channels = channels;
  r.type = type;
  switch (type) {
    case SampleType::kUint8: r.u8.resize(r.sample_count()); break;
    case SampleType::kUint16: r.u16.resize(r.sample_count()); break;
    case SampleType::kFloat32: r.f32.resize(r.sample_count()); break;
    case SampleType::kFloat64: r.f64.resize(r.sample_count()); break;
  }
  return r;
}

ImageRaster DecodeImage(const std::uint8_t* data, std::size_t size, const std::string& name,
                        const ReadLimits& limits) {
  try {
    switch (SniffFormat(data, size)) {
      case Format::kPng: return DecodePng(data, size, name, limits);
      case Format::kTiff: return DecodeTiff(data, size, name, limits);
      case Format::kBmp: return DecodeBmp(data, size, name, limits);
      case Format::kJpeg: return DecodeJpeg(data, size, name, limits);
      case Format::kUnknown: break;
    }
  } catch (const std::bad_alloc&) {
    Refuse(name, "not enough memory to decode the image");
  }
  if (size == 0) Refuse(name, "the file is empty; expected a PNG, TIFF, BMP or JPEG image");
  Refuse(name, "not a PNG, TIFF, BMP or JPEG image (unrecognised signature)");
}

ImageRaster DecodeImageFile(const std::string& path, const ReadLimits& limits) {
  // The file is read whole, within the limit (a pipe or a device up to it).
  std::string bytes;
  try {
    bytes = ReadWholeFile(path, "the file", limits);
  } catch (const std::bad_alloc&) {
    Refuse(path, "not enough memory to read the file");
  } catch (const InputError& e) {  // as an image's refusal, whose detail follows "PATH: "
    std::string detail = e.what();
    if (detail.rfind(path + ": ", 0) == 0) detail.erase(0, path.size() + 2);
    Refuse(path, detail);
  }
  return DecodeImage(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), path, limits);
}

std::vector<std::uint8_t> EncodePng(const ImageRaster& image) {
  CheckRasterShape(image);
  if (image.type != SampleType::kUint8 && image.type != SampleType::kUint16)
    throw InputError("PNG encoder: " + SampleTypeName(image.type) + " samples; PNG holds 8- or 16-bit unsigned");
  std::vector<std::uint8_t> bytes;
  PngState state;
  state.out = &bytes;
  PngWriteGuard guard(&state);
  if (!guard.png() || !guard.info()) throw InputError("PNG encoder: libpng could not start (out of memory)");
  png_set_write_fn(guard.png(), &state, PngWrite, PngFlush);
  // libpng copies each row before transforming it, so the rows are not written to.
  std::vector<png_bytep> rows(static_cast<std::size_t>(image.height));
  unsigned char* base = const_cast<unsigned char*>(SampleBytes(image));
  for (std::size_t y = 0; y < rows.size(); ++y) rows[y] = base + y * RowBytes(image);
  if (!PngWriteAll(guard.png(), guard.info(), &image, rows.data()))
    throw InputError(std::string("PNG encoder: libpng: ") + state.message);
  return bytes;
}

std::vector<std::uint8_t> EncodeTiff(const ImageRaster& image) {
  CheckRasterShape(image);
  std::vector<std::uint8_t> bytes;
  TiffStream stream;
  stream.out = &bytes;
  stream.name = "TIFF encoder";
  TiffGuard tif(&stream, "w");
  if (!tif.get()) throw InputError("TIFF encoder: libtiff: " + TiffMessage(stream, "could not start"));
  if (!SetTiffTags(tif.get(), image)) throw InputError("TIFF encoder: libtiff: " + TiffMessage(stream, "tag refused"));
  std::vector<unsigned char> row(RowBytes(image));  // libtiff may modify the row it is given
  for (int y = 0; y < image.height; ++y) {
    std::memcpy(row.data(), SampleBytes(image) + static_cast<std::size_t>(y) * row.size(), row.size());
    if (TIFFWriteScanline(tif.get(), row.data(), static_cast<std::uint32_t>(y), 0) != 1)
      throw InputError("TIFF encoder: libtiff: " + TiffMessage(stream, "could not write a row"));
  }
  if (!tif.Close()) throw InputError("TIFF encoder: libtiff: " + TiffMessage(stream, "could not write the directory"));
  return bytes;
}

}  // namespace filmcolor

namespace filmcolor {

std::vector<std::uint8_t> EncodeJpeg(const ImageRaster& image, int quality) {
  CheckRasterShape(image);
  if (image.type != SampleType::kUint8 || (image.channels != 1 && image.channels != 3))
    throw InputError("JPEG encoder: " + std::to_string(image.channels) + " channels of " +
                     SampleTypeName(image.type) + " samples; expected 8-bit grey or RGB");
  if (quality < 1 || quality > 100)
    throw InputError("JPEG encoder: quality " + std::to_string(quality) + "; expected 1..100");
  jpeg_compress_struct cinfo;
  std::memset(&cinfo, 0, sizeof cinfo);
  JpegErrorState state;
  std::memset(&state, 0, sizeof state);
  cinfo.err = jpeg_std_error(&state.manager);
  state.manager.error_exit = JpegErrorExit;
  state.manager.emit_message = JpegEmitMessage;
  state.manager.output_message = JpegOutputMessage;
  JpegCompressGuard guard(&cinfo);
  if (!JpegCompressAll(&cinfo, &state, &image, quality, &guard.buffer, &guard.size))
    throw InputError(std::string("JPEG encoder: libjpeg: ") + state.message);
  return std::vector<std::uint8_t>(guard.buffer, guard.buffer + guard.size);
}

}  // namespace filmcolor
