// The colour table: simulated CIELAB/XYZ over a (D0, θm, α) grid.
//
// Array axis order, everywhere (docs/file-formats.md, "The table"):
//   lab, xyz     float32 [nD0][nθ][nα][3]   index ((iD0·nθ + iθ)·nα + iα)·3 + c
//   valid, flags uint8   [nD0][nθ][nα]
//   reflectance  float32 [nD0][nθ][nλ]     (optional)
// Axes are ascending; a collapsed axis has one value.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/colour/wavelength_grid.h"

namespace filmcolor {

// Why a node is invalid (bit flags in /flags; /valid is 1 exactly when flags == 0).
enum NodeFlag : std::uint8_t {
  kNodeNegativeThickness = 1u << 0,  // D = D0 + L tan θm < 0
  kNodeBeyondCutoff = 1u << 1,       // |θm| > θmax (escape cutoff), not allowed
  kNodeDark = 1u << 2,               // L* below the table's min_lightness
  kNodeNonFinite = 1u << 3,          // a non-finite colour (never expected; guarded)
};
// Not a reason for invalidity, reported separately: some wavelengths trapped
// (only when trapped facets were allowed).
inline constexpr std::uint8_t kNodePartlyTrappedInfo = 1u << 7;
// The bits that make a node invalid.
inline constexpr std::uint8_t kNodeInvalidFlags =
    kNodeNegativeThickness | kNodeBeyondCutoff | kNodeDark | kNodeNonFinite;

struct TableAxes {
  std::vector<double> d0_nm;        // macro film thickness D0 (nm), ascending
  std::vector<double> theta_m_deg;  // signed facet tilt θm (deg), ascending
  std::vector<double> roughness;    // lobe exponent α (dimensionless, ≥ 0), ascending

  std::size_t nD0() const { return d0_nm.size(); }
  std::size_t nTheta() const { return theta_m_deg.size(); }
  std::size_t nAlpha() const { return roughness.size(); }
  std::size_t NodeCount() const { return nD0() * nTheta() * nAlpha(); }
  std::size_t SpectrumCount() const { return nD0() * nTheta(); }
};

// Sampled optical constants actually used, stored with the table.
struct MaterialTable {
  std::string id;
  std::string source_hash;
  std::vector<double> wavelength_nm, n, k;
};

struct Table {
  TableAxes axes;
  WavelengthGrid grid;
  std::vector<float> lab;           // [nD0][nθ][nα][3]
  std::vector<float> xyz;           // [nD0][nθ][nα][3]
  std::vector<std::uint8_t> valid;  // [nD0][nθ][nα], 1 = valid
  std::vector<std::uint8_t> flags;  // [nD0][nθ][nα], NodeFlag bits
  std::vector<float> reflectance;   // [nD0][nθ][nλ] or empty
  MaterialTable film, substrate;

  // Provenance attributes, written as HDF5 root attributes.  Numbers that the
  // solver needs are also typed fields below.
  std::map<std::string, std::string> text_attrs;
  std::map<std::string, double> number_attrs;

  double facet_length_nm = 200.0;
  double ambient_index = 1.0;
  double cutoff_deg = 0.0;  // θmax = ½ asin(n0 / max n1)
  double white_xyz[3] = {0, 0, 0};

  std::size_t NodeIndex(std::size_t iD0, std::size_t iTheta, std::size_t iAlpha) const {
    return (iD0 * axes.nTheta() + iTheta) * axes.nAlpha() + iAlpha;
  }
  // The inverse of NodeIndex.
  struct NodeCoords {
    std::size_t iD0, iTheta, iAlpha;
  };
  NodeCoords Coords(std::size_t node) const {
    return {node / (axes.nAlpha() * axes.nTheta()), (node / axes.nAlpha()) % axes.nTheta(), node % axes.nAlpha()};
  }
  std::size_t ValidCount() const;
};

// Bytes held in memory by a table with these axes (lab + xyz + valid + flags
// [+ reflectance]).
std::size_t EstimateTableBytes(const TableAxes& axes, std::size_t n_lambda, bool store_reflectance);

}  // namespace filmcolor
