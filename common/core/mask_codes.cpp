#include "common/core/mask_codes.h"

namespace filmcolor {

const char* MaskCodeName(std::uint8_t code) {
  switch (code) {
    case kMaskValid: return "valid";
    case kMaskShadow: return "shadow";
    case kMaskSaturated: return "saturated";
    case kMaskNonFiniteHeight: return "non_finite_height";
    case kMaskOutsideRegion: return "outside_region";
    case kMaskBeyondMaxDe: return "beyond_max_de";
    case kMaskAmbiguous: return "ambiguous";
    case kMaskOutlier: return "outlier";
    default: return "unknown";
  }
}

}  // namespace filmcolor
