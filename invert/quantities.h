// The quantities the inversion's messages name (QuantityError,
// common/core/errors.h), so that the library speaks of what was wrong and a
// command line maps each to its flag (invert/invert_app.cpp).
#pragma once

namespace filmcolor {

namespace inversion_quantity {
inline constexpr char kMode[] = "inversion mode";
inline constexpr char kFilmIndexFit[] = "film-index fit";
inline constexpr char kFilmIndexRange[] = "film-index range";
inline constexpr char kD0Refinement[] = "D0 refinement";
inline constexpr char kFixedD0[] = "fixed D0";
inline constexpr char kFixedRoughness[] = "fixed lobe exponent alpha";
inline constexpr char kGain[] = "exposure gain g";
inline constexpr char kOrderCheck[] = "order check";
inline constexpr char kGrainTolerance[] = "grain tolerance";
inline constexpr char kGrainMinPixels[] = "grain minimum size";
inline constexpr char kGrainWindow[] = "grain D0 window";
inline constexpr char kRegion[] = "region";
inline constexpr char kFlatRegion[] = "flat region";
inline constexpr char kHeightMap[] = "height map";
inline constexpr char kPixelSize[] = "pixel pitch";
inline constexpr char kTruth[] = "truth";
inline constexpr char kTiltScaleFromHeight[] = "tilt scale from the height map";
inline constexpr char kFacetLength[] = "facet length";
}  // namespace inversion_quantity

}  // namespace filmcolor
