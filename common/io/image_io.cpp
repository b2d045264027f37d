#include "common/io/image_io.h"
#include "common/io/whole_file.h"

#include <hdf5.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/core/text.h"
#include "common/io/hdf5_chunks.h"
#include "common/io/hdf5_util.h"
#include "common/io/image_codecs.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;

constexpr float kMissingHeight = std::numeric_limits<float>::quiet_NaN();

std::string ToLower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string ExtensionOf(const std::string& path) { return ToLower(fs::path(path).extension().string()); }

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Refuses a path that does not name an existing regular file.
void RequireExistingFile(const std::string& path, const std::string& what) {
  if (const std::string problem = InputFileProblem(path); !problem.empty())
    throw InputError(path + ": the " + std::string(what) + " path " + problem);
}

// The decoded image file at `path` (common/io/image_codecs.h); InputError
// "PATH: failure: what the codec found" when it cannot be decoded.
ImageRaster ReadRaster(const std::string& path, const char* what, const std::string& failure,
                       const ReadLimits& limits) {
  RequireExistingFile(path, what);
  try {
    return DecodeImageFile(path, limits);
  } catch (const ImageDecodeError& e) {
    throw InputError(path + ": " + failure + ": " + e.detail());
  }
}

// Refuses holding `bytes` at once for a `width` x `height` image or map when
// `limits` does not allow it (common/io/read_limits.h).
void CheckReadLimit(const std::string& path, const char* what, const ReadLimits& limits, std::uint64_t width,
                    std::uint64_t height, std::uint64_t bytes) {
  if (!limits.Allows(bytes))
    throw InputError(path + ": the " + std::string(what) + " claims " + std::to_string(width) + " x " +
                     std::to_string(height) + " pixels" + limits.OverLimitText(bytes));
}

std::string SizeText(int width, int height) { return std::to_string(width) + "x" + std::to_string(height); }

std::string RoiText(const Roi& roi) {
  return std::to_string(roi.x) + "," + std::to_string(roi.y) + "," + std::to_string(roi.w) + "," +
         std::to_string(roi.h);
}

// Unit factor from the stored height unit to nanometres.
double HeightUnitToNm(const std::string& unit) {
  if (unit == "um") return 1000.0;
  if (unit == "nm") return 1.0;
  throw QuantityError(kHeightUnitQuantity, "'" + unit + "' is not a height unit; expected um or nm");
}

// Stores one height (in the file's unit) as nm; anything non-finite is missing.
float HeightToNm(double value, double unit_to_nm) {
  const double height_nm = value * unit_to_nm;
  if (!std::isfinite(height_nm) || std::fabs(height_nm) > std::numeric_limits<float>::max()) return kMissingHeight;
  return static_cast<float>(height_nm);
}

// ---------------------------------------------------------------------------
// Height maps from images (float TIFF, 16-bit PNG/TIFF)

// One height in the file's unit from sample i of a grey raster (16-bit codes
// times `code_scale`).
double RasterHeight(const ImageRaster& raster, std::size_t i, double code_scale) {
  switch (raster.type) {
    case SampleType::kUint16: return raster.u16[i] * code_scale;
    case SampleType::kFloat32: return raster.f32[i];
    case SampleType::kFloat64: return raster.f64[i];
    case SampleType::kUint8: break;
  }
  FILMCOLOR_CHECK(raster.type != SampleType::kUint8);
  return 0.0;
}

HeightMap LoadHeightMapImage(const std::string& path, const HeightMapOptions& options, double unit_to_nm,
                             const ReadLimits& limits) {
  const ImageRaster raster = ReadRaster(path, "height map",
                                        "cannot read height map image (unreadable or not a PNG/TIFF image)", limits);
  if (raster.channels != 1)
    throw InputError(path + ": height map has " + std::to_string(raster.channels) +
                     " channels; expected a single-channel (grey) 16-bit or float image");
  if (raster.type == SampleType::kUint8)
    throw InputError(path + ": 8-bit height maps have too little resolution; export 16-bit or float");
  double code_scale = 1.0;
  if (raster.type == SampleType::kUint16) {
    if (!std::isfinite(options.scale) || options.scale <= 0.0) {
      std::ostringstream os;
      os << options.scale << " is not a valid scale for the 16-bit height map " << path
         << "; expected a finite value > 0 (" << options.unit << " per code)";
      throw QuantityError(kHeightScaleQuantity, os.str());
    }
    code_scale = options.scale;
  }

  // The raster and the heights (float) at once.
  const std::uint64_t sample_bytes =
      raster.type == SampleType::kUint16 ? 2 : raster.type == SampleType::kFloat32 ? 4 : 8;
  CheckReadLimit(path, "height map", limits, static_cast<std::uint64_t>(raster.width),
                 static_cast<std::uint64_t>(raster.height),
                 raster.sample_count() * sample_bytes + raster.pixel_count() * sizeof(float));
  HeightMap map;
  map.width = raster.width;
  map.height = raster.height;
  map.height_nm.resize(raster.pixel_count());
  for (std::size_t i = 0; i < map.height_nm.size(); ++i)
    map.height_nm[i] = HeightToNm(RasterHeight(raster, i, code_scale), unit_to_nm);
  return map;
}

// ---------------------------------------------------------------------------
// Height maps from CSV matrices

// Removes one pair of surrounding double quotes, as spreadsheet exports write them.
std::string Unquote(const std::string& s) {
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') return Trim(s.substr(1, s.size() - 2));
  return s;
}

enum class CellKind { kNumber, kEmpty, kText };

// Parses one trimmed, unquoted cell.  Empty cells and "nan" (any case) are
// missing; "inf" and values beyond double's range parse but are non-finite,
// so they are missing too (value NaN).
CellKind ParseCell(const std::string& cell, double& value) {
  value = std::numeric_limits<double>::quiet_NaN();
  if (cell.empty()) return CellKind::kEmpty;
  switch (ParseNumber(cell, &value)) {  // locale-independent; a leading '+' allowed
    case NumberParse::kOk:
      return CellKind::kNumber;
    case NumberParse::kNotFinite:
      value = std::numeric_limits<double>::quiet_NaN();  // no usable height
      return CellKind::kNumber;
    case NumberParse::kNotANumber:
      break;
  }
  return CellKind::kText;
}

struct CsvRow {
  int line = 0;                 // 1-based line number in the file
  std::vector<std::string> cells;  // trimmed, unquoted
  bool ended_with_separator = false;
};

// The cells of one line, each trimmed and unquoted; separator '\0' = the
// whole line is one cell.  (A tab separator is never trimmed away: Trim only
// sees the cell.)
std::vector<std::string> SplitCells(const std::string& line, char separator) {
  if (separator == '\0') return {Unquote(Trim(line))};
  std::vector<std::string> cells;
  for (const std::string& cell : SplitOn(line, separator)) cells.push_back(Unquote(Trim(cell)));
  return cells;
}

// The non-blank lines of a height-map CSV with their 1-based line numbers
// (CRLF tolerated, a UTF-8 byte-order mark dropped).  The file is read whole:
// its size is checked against `limits` first, then what reading it holds at
// once (the text three times over: text, lines, cells; a string per line and
// per cell; a float per cell), with a cell per separator or line end.
std::vector<std::pair<int, std::string>> ReadCsvLines(const std::string& path, const ReadLimits& limits) {
  RequireExistingFile(path, "height map");
  std::string text = ReadWholeFile(path, "the height map CSV", limits);
  {
    const std::uint64_t line_ends = 1 + static_cast<std::uint64_t>(std::count(text.begin(), text.end(), '\n'));
    std::uint64_t cells = line_ends;
    for (char c : text) cells += (c == ',' || c == ';' || c == '\t') ? 1 : 0;
    const std::uint64_t per_line = 2 * sizeof(std::string) + sizeof(std::pair<int, std::string>) + sizeof(CsvRow);
    const std::uint64_t per_cell = sizeof(std::string) + sizeof(float);
    const std::uint64_t bytes =
        SaturatingAdd(SaturatingMul(3, text.size()),
                      SaturatingAdd(SaturatingMul(line_ends, per_line), SaturatingMul(cells, per_cell)));
    if (!limits.Allows(bytes))
      throw InputError(path + ": the height map CSV holds up to " + std::to_string(cells) + " cells in " +
                       std::to_string(line_ends) + " lines" + limits.OverLimitText(bytes));
  }
  // A UTF-8 byte-order mark (spreadsheet exports) is not part of the data.
  if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) text.erase(0, 3);
  std::vector<std::pair<int, std::string>> lines;
  const std::vector<std::string> all = SplitLines(text);
  for (std::size_t i = 0; i < all.size(); ++i)
    if (!Trim(all[i]).empty()) lines.emplace_back(static_cast<int>(i + 1), all[i]);
  if (lines.empty()) throw InputError(path + ": the height map CSV has no data rows");
  return lines;
}

// The separator, from the first line that contains any candidate.
// Preference when a line has several: tab, then semicolon (whose exports may
// also contain decimal commas), then comma.  No candidate at all ('\0')
// means a single-column matrix.
char DetectSeparator(const std::vector<std::pair<int, std::string>>& lines) {
  for (const auto& numbered : lines) {
    const std::string& line = numbered.second;
    if (line.find('\t') != std::string::npos) return '\t';
    if (line.find(';') != std::string::npos) return ';';
    if (line.find(',') != std::string::npos) return ',';
  }
  return '\0';
}

// The rows' cells.  A separator at the end of a line is usually a terminator
// ("1,2,3,"): the empty cell it makes is dropped here and restored by
// CsvHeights if the row is then one value short (a missing last value).  A
// first row that is entirely non-numeric (no cell parses as a number, at least
// one holds text) is a header and skipped.
std::vector<CsvRow> SplitCsvRows(const std::string& path, const std::vector<std::pair<int, std::string>>& lines,
                                 char separator) {
  std::vector<CsvRow> rows;
  rows.reserve(lines.size());
  for (const auto& numbered : lines) {
    CsvRow row;
    row.line = numbered.first;
    row.cells = SplitCells(numbered.second, separator);
    if (separator != '\0' && row.cells.size() > 1 && row.cells.back().empty()) {
      row.cells.pop_back();
      row.ended_with_separator = true;
    }
    rows.push_back(std::move(row));
  }
  bool any_number = false, any_text = false;
  for (const std::string& cell : rows.front().cells) {
    double value = 0.0;
    const CellKind kind = ParseCell(cell, value);
    any_number = any_number || kind == CellKind::kNumber;
    any_text = any_text || kind == CellKind::kText;
  }
  if (!any_number && any_text) rows.erase(rows.begin());
  if (rows.empty()) throw InputError(path + ": the height map CSV has a header row but no data rows");
  return rows;
}

// The height matrix: the widest row fixes the column count; every row must
// have it (ragged rows are refused), every cell must be a number, empty or nan.
HeightMap CsvHeights(const std::string& path, std::vector<CsvRow>& rows, double unit_to_nm) {
  std::size_t columns = 0;
  int widest_line = 0;
  for (const CsvRow& row : rows)
    if (row.cells.size() > columns) {
      columns = row.cells.size();
      widest_line = row.line;
    }
  const std::size_t row_count = rows.size();
  if (columns > static_cast<std::size_t>(std::numeric_limits<int>::max()) ||
      row_count > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw InputError(path + ": the height map CSV is too large");

  HeightMap map;
  map.width = static_cast<int>(columns);
  map.height = static_cast<int>(row_count);
  map.height_nm.reserve(columns * row_count);
  for (CsvRow& row : rows) {
    if (row.cells.size() + 1 == columns && row.ended_with_separator) row.cells.emplace_back();
    if (row.cells.size() != columns) {
      std::ostringstream os;
      os << path << " line " << row.line << ": " << row.cells.size() << " values, expected " << columns
         << " as on line " << widest_line << " (ragged rows; every row of the height matrix needs the same length)";
      throw InputError(os.str());
    }
    for (std::size_t c = 0; c < columns; ++c) {
      const std::string& cell = row.cells[c];
      double value = 0.0;
      if (ParseCell(cell, value) == CellKind::kText) {
        std::ostringstream os;
        os << path << " line " << row.line << ", column " << (c + 1) << ": '" << cell
           << "' is not a number; expected a height, an empty cell or nan";
        if (cell.find(',') != std::string::npos) os << " (decimal commas are not supported)";
        throw InputError(os.str());
      }
      map.height_nm.push_back(HeightToNm(value, unit_to_nm));
    }
  }
  return map;
}

HeightMap LoadHeightMapCsv(const std::string& path, double unit_to_nm, const ReadLimits& limits) {
  const std::vector<std::pair<int, std::string>> lines = ReadCsvLines(path, limits);
  std::vector<CsvRow> rows = SplitCsvRows(path, lines, DetectSeparator(lines));
  return CsvHeights(path, rows, unit_to_nm);
}

// ---------------------------------------------------------------------------
// Height maps from HDF5 datasets

HeightMap LoadHeightMapHdf5(const std::string& file, const std::string& dataset, double unit_to_nm,
                            const ReadLimits& limits) {
  const std::string where = file + ":" + dataset;
  RequireExistingFile(file, "height map");
  Hdf5ErrorSilencer silencer;
  if (H5Fis_hdf5(file.c_str()) <= 0) throw InputError(file + ": is not an HDF5 file");
  H5Id f(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.valid()) throw InputError(file + ": cannot open the HDF5 file: " + TakeHdf5ErrorDetail());

  // H5Oexists_by_name fails when an intermediate group is missing, so check
  // every path component with H5Lexists first.
  {
    std::size_t start = dataset.front() == '/' ? 1 : 0;
    std::string prefix = dataset.front() == '/' ? "/" : "";
    while (start <= dataset.size()) {
      std::size_t end = dataset.find('/', start);
      if (end == std::string::npos) end = dataset.size();
      const std::string component = dataset.substr(start, end - start);
      if (!component.empty()) {
        prefix += (prefix.empty() || prefix.back() == '/' ? "" : "/") + component;
        if (H5Lexists(f.get(), prefix.c_str(), H5P_DEFAULT) <= 0)
          throw InputError(where + ": dataset not found ('" + prefix + "' does not exist in " + file + ")");
      }
      start = end + 1;
    }
  }
  H5Id d(H5Dopen2(f.get(), dataset.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) throw InputError(where + ": is not a dataset: " + TakeHdf5ErrorDetail());

  H5Id type(H5Dget_type(d.get()), H5Tclose);
  const H5T_class_t type_class = type.valid() ? H5Tget_class(type.get()) : H5T_NO_CLASS;
  if (type_class != H5T_FLOAT && type_class != H5T_INTEGER)
    throw InputError(where + ": height dataset is not numeric; expected a 2-D float or integer dataset");

  H5Id space(H5Dget_space(d.get()), H5Sclose);
  const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
  if (rank != 2)
    throw InputError(where + ": height dataset has rank " + std::to_string(rank) +
                     "; expected a 2-D dataset [rows][columns] = [y][x]");
  hsize_t dims[2] = {0, 0};
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  const auto int_max = static_cast<hsize_t>(std::numeric_limits<int>::max());
  if (dims[0] == 0 || dims[1] == 0 || dims[0] > int_max || dims[1] > int_max)
    throw InputError(where + ": height dataset has shape [" + std::to_string(dims[0]) + ", " +
                     std::to_string(dims[1]) + "]; expected a non-empty 2-D matrix");

  // Work in proportion to the file, not to what it claims: every chunk stored.
  const ChunkCount chunks = CountChunks(d.get(), [&](const std::string& what) {
    throw InputError(where + ": height dataset: " + what);
  });
  if (!chunks.complete())
    throw InputError(where + ": height dataset [" + std::to_string(dims[0]) + ", " + std::to_string(dims[1]) +
                     "] has " + std::to_string(chunks.stored) + " of " + std::to_string(chunks.needed) +
                     " chunks written; expected a complete dataset");
  // Read without HDF5's filter pipeline (common/io/hdf5_chunks.h,
  // ReadCheckedBox): deflated chunks are decoded here and refused unless each
  // decodes to exactly its size (HDF5 1.10's own pipeline reads past such a
  // chunk), other filters are refused, contiguous data must lie in the file;
  // the samples, in the file's type, are converted to double.  Checked first:
  // the dataset against its file and what reading holds against `limits`
  // (the doubles and the working buffers, then the float heights).
  const auto fail = [&](const std::string& what) { throw InputError(where + ": height dataset: " + what); };
  const std::vector<hsize_t> start = {0, 0}, count = {dims[0], dims[1]};
  const CheckedRead plan = PlanCheckedRead(d.get(), H5T_NATIVE_DOUBLE, start, count, fail);
  CheckReadLimit(where, "height dataset", limits, dims[1], dims[0],
                 SaturatingAdd(plan.total(), SaturatingMul(dims[0] * dims[1], sizeof(float))));
  std::vector<double> values(static_cast<std::size_t>(dims[0]) * static_cast<std::size_t>(dims[1]));
  ReadCheckedBox(d.get(), H5T_NATIVE_DOUBLE, start, count, values.data(), fail);

  HeightMap map;
  map.height = static_cast<int>(dims[0]);
  map.width = static_cast<int>(dims[1]);
  map.height_nm.resize(values.size());
  for (std::size_t i = 0; i < values.size(); ++i) map.height_nm[i] = HeightToNm(values[i], unit_to_nm);
  return map;
}

// Splits "file.h5:/dataset" at the colon after an HDF5 extension; false if
// `spec` does not name an HDF5 file.
bool SplitHdf5Spec(const std::string& spec, std::string& file, std::string& dataset) {
  const std::string lower = ToLower(spec);
  for (const std::string ext : {".h5", ".hdf5", ".he5", ".hdf"}) {
    std::size_t pos = lower.find(ext + ":");
    if (pos != std::string::npos) {
      file = spec.substr(0, pos + ext.size());
      dataset = spec.substr(pos + ext.size() + 1);
      return true;
    }
    if (EndsWith(lower, ext)) {
      file = spec;
      dataset.clear();
      return true;
    }
  }
  return false;
}

// ---------------------------------------------------------------------------
// Writing

// Encodes `image` with `encode` (EncodePng, EncodeTiff) and writes it
// atomically; `extension` names the format in errors.
void WriteEncoded(const std::string& path, const ImageRaster& image,
                  std::vector<std::uint8_t> (*encode)(const ImageRaster&), const std::string& extension,
                  const std::string& option) {
  AtomicOutput out(path, option);
  const std::string where = option + " " + OutputPathShown(path);
  std::vector<std::uint8_t> bytes;
  try {
    bytes = encode(image);
  } catch (const InputError& e) {
    throw InputError(where + ": cannot encode the image as " + extension + ": " + e.what());
  }
  WriteFileBytes(out.temp_path(), bytes.data(), bytes.size(), where);
  out.Commit();
}

}  // namespace

RgbImage LoadRgbImage(const std::string& path, const ReadLimits& limits) {
  const ImageRaster raster =
      ReadRaster(path, "image", "cannot read image (missing, unreadable or not PNG/TIFF/BMP/JPEG)", limits);
  const int channels = raster.channels;
  if (channels == 1)
    throw InputError(path + ": grey image (1 channel); the inversion needs a colour (RGB) image");
  if (channels == 2)
    throw InputError(path + ": grey image with alpha (2 channels); the inversion needs a colour (RGB) image");
  if (raster.type != SampleType::kUint8 && raster.type != SampleType::kUint16)
    throw InputError(path + ": image is " + SampleTypeName(raster.type) + "; expected 8- or 16-bit unsigned");

  // The raster and the R, G, B codes (16-bit) at once.
  CheckReadLimit(path, "image", limits, static_cast<std::uint64_t>(raster.width),
                 static_cast<std::uint64_t>(raster.height),
                 raster.sample_count() * (raster.type == SampleType::kUint8 ? 1 : 2) +
                     raster.pixel_count() * 3 * sizeof(std::uint16_t));
  RgbImage image;
  image.width = raster.width;
  image.height = raster.height;
  image.bits = raster.type == SampleType::kUint8 ? 8 : 16;
  image.rgb.resize(image.pixel_count() * 3);
  // The raster holds R, G, B(, A): drop alpha.
  const auto c = static_cast<std::size_t>(channels);
  for (std::size_t i = 0; i < image.pixel_count(); ++i)
    for (std::size_t k = 0; k < 3; ++k)
      image.rgb[3 * i + k] = raster.type == SampleType::kUint8 ? raster.u8[c * i + k] : raster.u16[c * i + k];
  return image;
}

Roi ParseRoi(const std::string& text, const std::string& option) {
  const auto fail = [&]() -> InputError {
    return InputError(option + ": '" + text + "' is not a region; expected x,y,w,h (non-negative integers, w and h > 0)");
  };
  std::vector<int> values;
  for (const std::string& part : SplitOn(text, ',')) {
    const std::string field = Trim(part);
    if (field.empty()) throw fail();
    for (char c : field)
      if (c < '0' || c > '9') throw fail();
    int value = 0;
    const auto result = std::from_chars(field.data(), field.data() + field.size(), value);
    if (result.ec != std::errc() || result.ptr != field.data() + field.size()) throw fail();
    values.push_back(value);
  }
  if (values.size() != 4) throw fail();
  Roi roi{values[0], values[1], values[2], values[3]};
  if (roi.w <= 0 || roi.h <= 0) throw fail();
  return roi;
}

void CheckRoi(const Roi& roi, int width, int height, const std::string& option) {
  const std::string both = " (region " + RoiText(roi) + " as x,y,w,h; image " + SizeText(width, height) + ")";
  if (roi.w <= 0 || roi.h <= 0) throw QuantityError(option, "the region is empty" + both);
  if (roi.x < 0 || roi.y < 0) throw QuantityError(option, "the region starts at a negative position" + both);
  // 64-bit sums: x + w cannot overflow.
  if (static_cast<long long>(roi.x) + roi.w > width || static_cast<long long>(roi.y) + roi.h > height)
    throw QuantityError(option, "the region leaves the image" + both);
}

RgbImage CropImage(const RgbImage& image, const Roi& roi) {
  // The caller validates the ROI with CheckRoi; here it is a programming error.
  FILMCOLOR_CHECK(roi.x >= 0 && roi.y >= 0 && roi.w > 0 && roi.h > 0);
  FILMCOLOR_CHECK_LE(static_cast<long long>(roi.x) + roi.w, static_cast<long long>(image.width));
  FILMCOLOR_CHECK_LE(static_cast<long long>(roi.y) + roi.h, static_cast<long long>(image.height));
  FILMCOLOR_CHECK_EQ(image.rgb.size(), image.pixel_count() * 3);
  RgbImage out;
  out.width = roi.w;
  out.height = roi.h;
  out.bits = image.bits;
  out.rgb.resize(out.pixel_count() * 3);
  const std::size_t row_values = static_cast<std::size_t>(roi.w) * 3;
  for (int y = 0; y < roi.h; ++y) {
    const std::size_t src = (static_cast<std::size_t>(roi.y + y) * static_cast<std::size_t>(image.width) +
                             static_cast<std::size_t>(roi.x)) * 3;
    std::copy_n(image.rgb.begin() + static_cast<std::ptrdiff_t>(src), row_values,
                out.rgb.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * row_values));
  }
  return out;
}

HeightMap LoadHeightMap(const std::string& spec, const HeightMapOptions& options, const ReadLimits& limits) {
  const double unit_to_nm = HeightUnitToNm(options.unit);
  if (spec.empty()) throw InputError("height map: the path is empty");
  std::string file, dataset;
  if (SplitHdf5Spec(spec, file, dataset)) {
    if (dataset.empty())
      throw InputError(spec + ": name the height dataset inside the HDF5 file as FILE.h5:/dataset");
    return LoadHeightMapHdf5(file, dataset, unit_to_nm, limits);
  }
  const std::string ext = ExtensionOf(spec);
  if (ext == ".csv") return LoadHeightMapCsv(spec, unit_to_nm, limits);
  if (ext == ".tif" || ext == ".tiff" || ext == ".png") return LoadHeightMapImage(spec, options, unit_to_nm, limits);
  throw InputError(spec + ": unsupported height map format '" + ext +
                   "'; expected .tif, .tiff, .png, .csv or FILE.h5:/dataset");
}

HeightMap CropHeightMap(const HeightMap& map, const Roi& roi) {
  FILMCOLOR_CHECK(roi.x >= 0 && roi.y >= 0 && roi.w > 0 && roi.h > 0);
  FILMCOLOR_CHECK_LE(static_cast<long long>(roi.x) + roi.w, static_cast<long long>(map.width));
  FILMCOLOR_CHECK_LE(static_cast<long long>(roi.y) + roi.h, static_cast<long long>(map.height));
  FILMCOLOR_CHECK_EQ(map.height_nm.size(), static_cast<std::size_t>(map.width) * static_cast<std::size_t>(map.height));
  HeightMap out;
  out.width = roi.w;
  out.height = roi.h;
  out.height_nm.resize(static_cast<std::size_t>(roi.w) * static_cast<std::size_t>(roi.h));
  for (int y = 0; y < roi.h; ++y) {
    const std::size_t src = static_cast<std::size_t>(roi.y + y) * static_cast<std::size_t>(map.width) +
                            static_cast<std::size_t>(roi.x);
    std::copy_n(map.height_nm.begin() + static_cast<std::ptrdiff_t>(src), static_cast<std::size_t>(roi.w),
                out.height_nm.begin() +
                    static_cast<std::ptrdiff_t>(static_cast<std::size_t>(y) * static_cast<std::size_t>(roi.w)));
  }
  return out;
}

void WriteRgb8Png(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb,
                  const std::string& option) {
  FILMCOLOR_CHECK(width > 0 && height > 0);
  FILMCOLOR_CHECK_EQ(rgb.size(), static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3);
  ImageRaster raster = MakeRaster(width, height, 3, SampleType::kUint8);
  raster.u8 = rgb;
  WriteEncoded(path, raster, EncodePng, ".png", option);
}

void WriteFloatTiff(const std::string& path, int width, int height, const std::vector<float>& values,
                    const std::string& option) {
  FILMCOLOR_CHECK(width > 0 && height > 0);
  FILMCOLOR_CHECK_EQ(values.size(), static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  ImageRaster raster = MakeRaster(width, height, 1, SampleType::kFloat32);
  raster.f32 = values;
  WriteEncoded(path, raster, EncodeTiff, ".tiff", option);
}

void WriteRgbPng(const std::string& path, const RgbImage& image, const std::string& option) {
  FILMCOLOR_CHECK(image.bits == 8 || image.bits == 16);
  FILMCOLOR_CHECK(image.width > 0 && image.height > 0);
  FILMCOLOR_CHECK_EQ(image.rgb.size(), image.pixel_count() * 3);
  if (image.bits == 16) {
    ImageRaster raster = MakeRaster(image.width, image.height, 3, SampleType::kUint16);
    raster.u16 = image.rgb;
    WriteEncoded(path, raster, EncodePng, ".png", option);
    return;
  }
  ImageRaster raster = MakeRaster(image.width, image.height, 3, SampleType::kUint8);
  for (std::size_t i = 0; i < image.rgb.size(); ++i) {
    FILMCOLOR_CHECK_LE(image.rgb[i], 255);
    raster.u8[i] = static_cast<std::uint8_t>(image.rgb[i]);
  }
  WriteEncoded(path, raster, EncodePng, ".png", option);
}

std::string HeightMapFile(const std::string& spec) {
  std::string file, dataset;
  return SplitHdf5Spec(spec, file, dataset) ? file : spec;
}

}  // namespace filmcolor
