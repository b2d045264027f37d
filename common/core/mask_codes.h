// Per-pixel mask codes, shared by invert's result (result.h5 `mask`) and
// lutgen scene's truth (truth.h5 `mask`, which uses valid, shadow and
// saturated).
#pragma once

#include <cstdint>

namespace filmcolor {

// Per-pixel mask codes (result.h5 `mask`); 0 = inverted.
enum MaskCode : std::uint8_t {
  kMaskValid = 0,
  kMaskShadow = 1,          // image L* (gain 1) below --shadow-l
  kMaskSaturated = 2,       // any channel at full scale
  kMaskNonFiniteHeight = 3, // the height map has no finite height here
  kMaskOutsideRegion = 4,   // outside the ROI / flat region
  kMaskBeyondMaxDe = 5,     // no valid table node within --max-de
  kMaskAmbiguous = 6,       // inverted, but another answer outside its neighbourhood is within --ambiguity-de
  kMaskOutlier = 7,         // ΔE00 to the model beyond --outlier-k × the pixel's predicted in-model residual
  kMaskCount = 8,
};
// Codes whose pixels carry an answer in the maps (valid and ambiguous).
inline bool HasAnswer(std::uint8_t code) { return code == kMaskValid || code == kMaskAmbiguous; }
const char* MaskCodeName(std::uint8_t code);  // "valid", "shadow", ...

}  // namespace filmcolor
