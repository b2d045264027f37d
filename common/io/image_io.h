// Microscope images and height maps.
//
// Images: PNG, TIFF, BMP or JPEG (common/io/image_codecs.h says exactly which
// variants), 8- or 16-bit, 3 or 4 channels (alpha ignored).  A grey image (1
// channel, or 2 with alpha) is refused: the inversion needs colour.  Pixels are
// stored as R, G, B code values in row-major order, [y][x][c].
//
// Height maps: 32-bit float TIFF (values in `unit`; 64-bit float accepted),
// 16-bit PNG/TIFF (code · scale in `unit`), a CSV matrix (comma, tab or
// semicolon separated, as microscope software exports it; empty cells and
// "nan" are missing), or an HDF5 dataset named "file.h5:/path".  Heights are
// returned in nm; missing or non-finite heights are NaN (masked, never
// silently zero).
//
// Every reader here takes a ReadLimits (common/io/read_limits.h; default 16
// GiB): a file whose sizes claim more than it can hold, or whose reading
// would hold more than the limit at once (the file's bytes, the decoded
// samples and the result), is refused before the large allocations.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/core/raster.h"
#include "common/io/read_limits.h"

namespace filmcolor {

// Throws InputError naming the file: missing, unreadable or corrupt, grey,
// 2 channels, a depth other than 8/16 bit, or an image that claims more
// than the file holds or `limits` allows.
RgbImage LoadRgbImage(const std::string& path, const ReadLimits& limits = {});

// Parses "x,y,w,h" (non-negative integers, w, h > 0); InputError naming `option`.
Roi ParseRoi(const std::string& text, const std::string& option);
// Throws a QuantityError naming `option` when the ROI is empty or leaves the
// image (say both the ROI and the image size).
void CheckRoi(const Roi& roi, int width, int height, const std::string& option);
RgbImage CropImage(const RgbImage& image, const Roi& roi);

struct HeightMapOptions {
  std::string unit = "um";  // "um" or "nm": the unit of the stored values
  double scale = 1.0;       // for 16-bit images: height = code · scale (in `unit`)
};
// The options LoadHeightMap checks, as its QuantityErrors name them
// (common/core/errors.h): an unknown unit, a scale that is not finite and > 0
// for a 16-bit image.
inline constexpr char kHeightUnitQuantity[] = "height unit";
inline constexpr char kHeightScaleQuantity[] = "height scale";

// `spec` is a path (.tif/.tiff/.png/.csv) or "file.h5:/dataset".  Throws
// InputError naming the file for anything unreadable or malformed (ragged
// CSV rows, non-numeric cells, an 8-bit image, a missing dataset; an HDF5
// dataset with unwritten chunks or storage, a filter other than shuffle and
// deflate, or a chunk that does not decode to its size), or claiming more
// than the file holds or `limits` allows, and a QuantityError for a bad
// `options.unit` or `options.scale`.
HeightMap LoadHeightMap(const std::string& spec, const HeightMapOptions& options, const ReadLimits& limits = {});
// The file a height-map `spec` reads: "file.h5" of "file.h5:/dataset", else `spec`.
std::string HeightMapFile(const std::string& spec);
HeightMap CropHeightMap(const HeightMap& map, const Roi& roi);

// Writes 8-bit RGB ([y][x][3]) as PNG through AtomicOutput (`option` names
// the output in errors: the CLI passes its flag, e.g. "--out").
void WriteRgb8Png(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb,
                  const std::string& option = "output");
// Writes a float32 single-channel TIFF (for synthetic height maps).
void WriteFloatTiff(const std::string& path, int width, int height, const std::vector<float>& values,
                    const std::string& option = "output");
// Writes an RGB image (8 or 16 bit) as PNG.
void WriteRgbPng(const std::string& path, const RgbImage& image, const std::string& option = "output");

}  // namespace filmcolor
