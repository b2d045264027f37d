// The memory budget of the readers: every reader
// of common/io that allocates from sizes a file claims takes a ReadLimits and
// checks the bytes it is about to hold against it before allocating.
//
// What counts: the arrays a reader returns (decoded samples, table arrays,
// heights), the working buffers it holds beside them at the same time
// (decoded chunks, a TIFF strip, libjpeg's coefficient buffer, a converted
// copy) and, for readers that load a file whole (image files), the file's own
// bytes.  Small metadata (attributes, strings, headers) is not counted.
//
// The budget is the second bound; the first is the file itself: a reader
// also refuses a file whose sizes claim more than its bytes can hold (stored
// raw: the file's size; deflated: kMaxDeflateRatio times it; see each
// reader), so the work is proportional to the file, not to what it claims.
//
// The default, 16 GiB (kDefaultReadMaxBytes), keeps every caller that passes
// nothing working as before; a front end with a memory option passes its
// value: `ReadLimits::FromGiB(max_memory_gib)` (invert --max-memory).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>

#include "common/core/errors.h"

namespace filmcolor {

inline constexpr std::uint64_t kDefaultReadMaxBytes = std::uint64_t{16} << 30;  // 16 GiB

// Deflate's largest compression ratio: a zlib stream of N bytes decodes to at
// most about 1032·N bytes (RFC 1951: 258 bytes for a 2-bit code at best).
// Stored data that would have to decode past it is a file that lies.
inline constexpr std::size_t kMaxDeflateRatio = 1032;

// A byte count for messages with a binary unit and 3 significant digits:
// "512 bytes", "1.50 KiB", "768 MiB", "16.0 GiB".
inline std::string ByteCountText(std::uint64_t bytes) {
  if (bytes < 1024) return std::to_string(bytes) + " bytes";
  static const char* const kUnits[] = {"KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
  double value = static_cast<double>(bytes) / 1024.0;
  int unit = 0;
  while (value >= 1024.0 && unit < 5) {
    value /= 1024.0;
    ++unit;
  }
  char text[32];
  std::snprintf(text, sizeof text, value >= 100 ? "%.0f %s" : value >= 10 ? "%.1f %s" : "%.2f %s", value,
                kUnits[unit]);
  return text;
}

struct ReadLimits {
  // The most bytes a reader may hold at once for what a file asks for (see
  // the top of this file); 0 refuses every file that asks for any.
  std::uint64_t max_bytes = kDefaultReadMaxBytes;

  // From a size in GiB (2^30 bytes), as memory options are given; sizes past
  // 2^64 bytes saturate.  `gib` must be finite and >= 0 (the front end
  // validates its option; anything else is a programming error).
  static ReadLimits FromGiB(double gib) {
    FILMCOLOR_CHECK(std::isfinite(gib) && gib >= 0);
    const double bytes = std::ldexp(gib, 30);
    ReadLimits limits;
    limits.max_bytes = bytes >= 18446744073709551615.0 ? std::numeric_limits<std::uint64_t>::max()
                                                       : static_cast<std::uint64_t>(bytes);
    return limits;
  }

  bool Allows(std::uint64_t bytes) const { return bytes <= max_bytes; }

  // The tail of a refusal, after what the file claims: " (768 MiB), above
  // the memory limit 512 MiB; raise the limit if the file is sound".  E.g.
  // "PATH: the image claims 16384 x 16384 pixels" + OverLimitText(bytes).
  std::string OverLimitText(std::uint64_t bytes) const {
    return " (" + ByteCountText(bytes) + "), above the memory limit " + ByteCountText(max_bytes) +
           "; raise the limit if the file is sound";
  }
};

// a + b and a · b saturating at 2^64 − 1: byte counts from a file's sizes
// compared with a budget never wrap.
inline std::uint64_t SaturatingAdd(std::uint64_t a, std::uint64_t b) {
  std::uint64_t sum = 0;
  return __builtin_add_overflow(a, b, &sum) ? std::numeric_limits<std::uint64_t>::max() : sum;
}
inline std::uint64_t SaturatingMul(std::uint64_t a, std::uint64_t b) {
  std::uint64_t product = 0;
  return __builtin_mul_overflow(a, b, &product) ? std::numeric_limits<std::uint64_t>::max() : product;
}

}  // namespace filmcolor
