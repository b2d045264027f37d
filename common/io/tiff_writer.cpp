#include "common/core/raster.h"
#include "common/io/tiff_writer.h"

#include <tiffio.h>

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <sstream>

#include "common/core/errors.h"
#include "common/core/text.h"

namespace filmcolor {
namespace {

constexpr double kMicronsPerCentimetre = 1e4;
constexpr std::size_t kStripBytes = std::size_t{256} << 10;
// Classic TIFF holds 32-bit offsets: past this many sample bytes (with room
// for the tags) the file is BigTIFF.
constexpr std::uint64_t kClassicTiffSampleLimit = (std::uint64_t{1} << 32) - (std::uint64_t{1} << 20);

// libtiff's first error of one file; nothing reaches stderr.
struct TiffErrors {
  char message[512] = "";
};

int KeepFirstError(TIFF*, void* user_data, const char* module, const char* format, va_list args) {
  auto* e = static_cast<TiffErrors*>(user_data);
  if (e->message[0] != '\0') return 1;
  char text[400];
  std::vsnprintf(text, sizeof text, format, args);
  std::snprintf(e->message, sizeof e->message, "%.80s%s%s", module ? module : "", module ? ": " : "", text);
  return 1;
}

int IgnoreWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

bool IsKey(const std::string& key) {
  if (key.empty()) return false;
  for (char c : key)
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) return false;
  return true;
}

bool IsValue(const std::string& value) {
  for (char c : value)
    if (c < 0x20 || c > 0x7e || c == '=' || c == '\\') return false;
  return true;
}

// A description line; both halves are checked (the rules in the header).
void Line(std::ostringstream& out, const std::string& key, const std::string& value) {
  if (!IsKey(key) || !IsValue(value))
    detail::CheckFailed(__FILE__, __LINE__, "ImageJ description line '" + key + "=" + value +
                                                "': expected a key of [a-z0-9_] and a printable ASCII value "
                                                "without '=' or '\\'");
  out << key << "=" << value << "\n";
}

// A number as the description writes it: shortest round-trip text.
std::string Number(double v) { return FormatNumber(v); }

// The file, open for writing, closed by the destructor when not Close()d.
class TiffFileOut {
 public:
  TiffFileOut(const std::string& path, bool big) : path_(path) {
    TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
    if (!options) throw InputError(path + ": cannot write: libtiff could not start");
    TIFFOpenOptionsSetErrorHandlerExtR(options, KeepFirstError, &errors_);
    TIFFOpenOptionsSetWarningHandlerExtR(options, IgnoreWarning, nullptr);
    tif_ = TIFFOpenExt(path.c_str(), big ? "w8" : "w", options);
    TIFFOpenOptionsFree(options);
    if (!tif_) Fail("cannot create the file");
  }
  ~TiffFileOut() {
    if (tif_) TIFFClose(tif_);
  }
  TiffFileOut(const TiffFileOut&) = delete;
  TiffFileOut& operator=(const TiffFileOut&) = delete;

  TIFF* get() const { return tif_; }
  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(path_ + ": cannot write the TIFF: " + what +
                     (errors_.message[0] ? std::string(" (libtiff: ") + errors_.message + ")" : std::string()));
  }
  // Writes the directory and closes the file.
  void Close() {
    TIFF* tif = tif_;
    tif_ = nullptr;
    const bool flushed = TIFFFlush(tif) == 1;
    TIFFClose(tif);
    if (!flushed) Fail("could not write the directory");
  }

 private:
  std::string path_;
  TiffErrors errors_;
  TIFF* tif_ = nullptr;
};

// Every tag, then the samples strip by strip.  `bits`: 32 (float) or 8 (uint8).
void WriteSamples(const std::string& path, int width, int height, const unsigned char* samples, int bits,
                  const TiffMapInfo& info) {
  FILMCOLOR_CHECK(width > 0 && height > 0);
  if (info.pixel_size_um)
    FILMCOLOR_CHECK(std::isfinite(*info.pixel_size_um) && *info.pixel_size_um > 0);
  const bool is_float = bits == 32;
  const std::string description = ImageJDescription(info, is_float);
  const std::size_t bytes_per_sample = static_cast<std::size_t>(bits / 8);
  const std::size_t row_bytes = static_cast<std::size_t>(width) * bytes_per_sample;
  const std::uint64_t total = static_cast<std::uint64_t>(row_bytes) * static_cast<std::uint64_t>(height);

  TiffFileOut file(path, total > kClassicTiffSampleLimit);
  TIFF* tif = file.get();
  const auto rows_per_strip = static_cast<std::uint32_t>(
      std::clamp<std::size_t>(kStripBytes / row_bytes, 1, static_cast<std::size_t>(height)));
  bool ok = TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(width)) == 1 &&
            TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(height)) == 1 &&
            TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, std::uint16_t{1}) == 1 &&
            TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, static_cast<std::uint16_t>(bits)) == 1 &&
            TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT,
                         static_cast<std::uint16_t>(is_float ? SAMPLEFORMAT_IEEEFP : SAMPLEFORMAT_UINT)) == 1 &&
            TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, std::uint16_t{PHOTOMETRIC_MINISBLACK}) == 1 &&
            TIFFSetField(tif, TIFFTAG_PLANARCONFIG, std::uint16_t{PLANARCONFIG_CONTIG}) == 1 &&
            TIFFSetField(tif, TIFFTAG_ORIENTATION, std::uint16_t{ORIENTATION_TOPLEFT}) == 1 &&
            TIFFSetField(tif, TIFFTAG_COMPRESSION, std::uint16_t{COMPRESSION_NONE}) == 1 &&
            TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, rows_per_strip) == 1 &&
            TIFFSetField(tif, TIFFTAG_IMAGEDESCRIPTION, description.c_str()) == 1;
  if (ok && !info.software.empty()) ok = TIFFSetField(tif, TIFFTAG_SOFTWARE, info.software.c_str()) == 1;
  if (ok && info.pixel_size_um) {
    // Pixels per centimetre (libtiff stores the value as a float and writes a rational).
    const double pixels_per_cm = kMicronsPerCentimetre / *info.pixel_size_um;
    ok = TIFFSetField(tif, TIFFTAG_XRESOLUTION, pixels_per_cm) == 1 &&
         TIFFSetField(tif, TIFFTAG_YRESOLUTION, pixels_per_cm) == 1 &&
         TIFFSetField(tif, TIFFTAG_RESOLUTIONUNIT, std::uint16_t{RESUNIT_CENTIMETER}) == 1;
  }
  if (!ok) file.Fail("a tag was refused");

  // libtiff may change the strip it is given (e.g. swapping bytes): a copy.
  std::vector<unsigned char> strip(row_bytes * rows_per_strip);
  for (std::uint32_t y0 = 0, s = 0; y0 < static_cast<std::uint32_t>(height); y0 += rows_per_strip, ++s) {
    const std::uint32_t rows = std::min(rows_per_strip, static_cast<std::uint32_t>(height) - y0);
    const std::size_t n = row_bytes * rows;
    std::memcpy(strip.data(), samples + row_bytes * y0, n);
    if (TIFFWriteEncodedStrip(tif, s, strip.data(), static_cast<tmsize_t>(n)) < 0)
      file.Fail("could not write strip " + std::to_string(s));
  }
  file.Close();
}

}  // namespace

std::string ImageJDescription(const TiffMapInfo& info, bool is_float) {
  std::ostringstream d;
  d << "ImageJ=1.11a\n";  // ImageJ reads a description only when it starts so (the version is tifffile's)
  Line(d, "images", "1");
  if (info.pixel_size_um) Line(d, "unit", "um");
  if (is_float && !info.value_unit.empty()) Line(d, "vunit", info.value_unit);
  if (info.display_range) {
    Line(d, "min", Number(info.display_range->first));
    Line(d, "max", Number(info.display_range->second));
  }
  Line(d, "quantity", info.quantity);
  Line(d, "quantity_unit", info.value_unit.empty() ? "dimensionless" : info.value_unit);
  if (info.pixel_size_um)
    Line(d, "pixel_size_um", Number(*info.pixel_size_um));
  else
    Line(d, "pixel_size", "unknown (" + info.no_pixel_size_reason + ")");
  for (const auto& [key, value] : info.notes) Line(d, key, value);
  return d.str();
}

void WriteMapTiff(const std::string& path, int width, int height, const std::vector<float>& values,
                  const TiffMapInfo& info) {
  FILMCOLOR_CHECK(width > 0 && height > 0);
  FILMCOLOR_CHECK_EQ(values.size(), PixelCount(width, height));
  WriteSamples(path, width, height, reinterpret_cast<const unsigned char*>(values.data()), 32, info);
}

void WriteMapTiff(const std::string& path, int width, int height, const std::vector<std::uint8_t>& values,
                  const TiffMapInfo& info) {
  FILMCOLOR_CHECK(width > 0 && height > 0);
  FILMCOLOR_CHECK_EQ(values.size(), PixelCount(width, height));
  WriteSamples(path, width, height, values.data(), 8, info);
}

}  // namespace filmcolor
