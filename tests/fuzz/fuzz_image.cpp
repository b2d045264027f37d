// Fuzz target: the image decoders (common/io/image_codecs.h: PNG, TIFF, BMP,
// JPEG, recognised by signature) and the colour-image reader on top of them
// (common/io/image_io.h, LoadRgbImage).  The bytes are decoded from memory;
// a decoded raster must be what image_codecs.h promises (1-4 channels, a
// positive size of at most 2^28 pixels, exactly the vector of its sample type
// holding width x height x channels samples).  A colour raster is then read
// again from a file by LoadRgbImage, which must give 3 samples per pixel of at
// most its bit depth's largest code; grey is refused with an InputError.
// Both read within kFuzzReadLimits (fuzz_target.h says why).
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/io/image_codecs.h"
#include "common/io/image_io.h"
#include "fuzz_target.h"

namespace {

using filmcolor::ImageRaster;
using filmcolor::SampleType;
using filmcolor_fuzz::CheckPromise;

void CheckRaster(const ImageRaster& r) {
  CheckPromise(r.width > 0 && r.height > 0 && r.pixel_count() <= (std::size_t{1} << 28), "raster size");
  CheckPromise(r.channels >= 1 && r.channels <= 4, "raster channels 1-4");
  const std::size_t n = r.sample_count();
  CheckPromise(r.u8.size() == (r.type == SampleType::kUint8 ? n : 0) &&
                   r.u16.size() == (r.type == SampleType::kUint16 ? n : 0) &&
                   r.f32.size() == (r.type == SampleType::kFloat32 ? n : 0) &&
                   r.f64.size() == (r.type == SampleType::kFloat64 ? n : 0),
               "exactly the vector of the sample type holds the samples");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return filmcolor_fuzz::RefusingInputErrors([&] {
    const ImageRaster raster = filmcolor::DecodeImage(data, size, "fuzz input", filmcolor_fuzz::kFuzzReadLimits);
    CheckRaster(raster);
    if (raster.channels < 3) return;
    const std::string path = filmcolor_fuzz::WriteScratchFile("image", data, size);
    const filmcolor::RgbImage image = filmcolor::LoadRgbImage(path, filmcolor_fuzz::kFuzzReadLimits);
    CheckPromise(image.width == raster.width && image.height == raster.height, "LoadRgbImage size");
    CheckPromise(image.bits == 8 || image.bits == 16, "LoadRgbImage depth");
    CheckPromise(image.rgb.size() == image.pixel_count() * 3, "LoadRgbImage holds 3 samples per pixel");
    for (std::uint16_t code : image.rgb) CheckPromise(code <= image.max_code(), "LoadRgbImage code within its depth");
  });
}
