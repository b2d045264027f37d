// Fuzz target: the height-map reader (common/io/image_io.h, LoadHeightMap)
// for each of its formats: CSV matrices, 16-bit and float TIFF, 16-bit PNG and
// HDF5 datasets.  The first input byte picks the format (bits 0-1: csv, tif,
// png, h5), the unit (bit 2: um or nm) and the 16-bit code scale (bit 3:
// 0.001 or 1); the rest is the file, read as "height.EXT" (the HDF5 file as
// "height.h5:/height").  A map that is read must have a positive size and
// width x height heights; every height is finite or NaN (missing), never inf.
// It reads within kFuzzReadLimits (fuzz_target.h says why).
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/io/image_io.h"
#include "fuzz_target.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  static const char* const kExtensions[4] = {".csv", ".tif", ".png", ".h5"};
  const std::uint8_t choice = data[0];
  const std::string ext = kExtensions[choice & 3];
  filmcolor::HeightMapOptions options;
  options.unit = (choice & 4) ? "nm" : "um";
  options.scale = (choice & 8) ? 1.0 : 0.001;
  const std::string path = filmcolor_fuzz::WriteScratchFile("height" + ext, data + 1, size - 1);
  return filmcolor_fuzz::RefusingInputErrors([&] {
    const filmcolor::HeightMap map = filmcolor::LoadHeightMap(ext == ".h5" ? path + ":/height" : path, options,
                                                              filmcolor_fuzz::kFuzzReadLimits);
    using filmcolor_fuzz::CheckPromise;
    CheckPromise(map.width > 0 && map.height > 0, "height map size");
    CheckPromise(map.height_nm.size() == static_cast<std::size_t>(map.width) * static_cast<std::size_t>(map.height),
                 "height map holds width x height heights");
    for (float h : map.height_nm) CheckPromise(!std::isinf(h), "a height is infinite instead of missing (NaN)");
  });
}
