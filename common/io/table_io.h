// Reading and writing the colour table as HDF5 (the layout: docs/file-formats.md, "The table").
//
// File layout, format_version 1:
//   root attributes
//     format               string  "filmcolor-table"
//     format_version       int32   1
//     facet_length_nm, ambient_index, cutoff_deg          float64 scalars
//     white_xyz                                            float64 [3]
//     wavelength_start_nm, wavelength_step_nm, wavelength_end_nm   float64 scalars
//     every Table::text_attrs entry as a variable-length UTF-8 string and every
//     Table::number_attrs entry as a float64 scalar (provenance)
//   /axes/D0_nm, /axes/theta_m_deg, /axes/roughness   float64 [nD0], [nθ], [nα]
//   /lab, /xyz          float32 [nD0, nθ, nα, 3]
//   /valid, /flags      uint8   [nD0, nθ, nα]
//   /reflectance        float32 [nD0, nθ, nλ]      (only when the table holds it)
//   /materials/film, /materials/substrate   float64 [nm, 3], rows (λ nm, n, k),
//                       attributes `id` and `source_hash` (strings)
//
// Layout: uncompressed (deflate_level 0, lutgen's default) the node arrays and
// the reflectance are contiguous; D0 is their slowest axis, so a D0 window is
// one byte range.  Compressed they are chunked by this rule (so a D0 slice,
// or a D0 window, is read without the rest):
//   lab, xyz      chunk [1, nθ, cα, 3],  cα = AlphaChunkLength(nθ, nα, 12)
//   valid, flags  chunk [1, nθ, cα, ],   cα = AlphaChunkLength(nθ, nα, 1)
//   reflectance   chunk [1, cθ, nλ],     cθ = min(nθ, max(1, 65536 / (nλ·4)))
// i.e. one chunk never spans two D0 values and holds about 64 KiB (kTableChunkTargetBytes)
// of uncompressed data, more only when a single (D0, all θ, one α) row is larger.
//
// Loading checks the file (format name, format_version ≤ 1, every required
// attribute and dataset, dataset types and shapes against the axes, ascending
// axes) and refuses it with a one-line InputError naming the file, what was
// found and how to regenerate it.  HDF5's own error printing is silenced
// inside these functions; every HDF5 failure becomes an InputError.
//
// No dataset is decoded by HDF5's own filter pipeline (common/io/hdf5_chunks.h,
// ReadCheckedBox): a filter other than shuffle and deflate is refused
// ("dataset `/lab`: uses filter fletcher32 (id 3); expected deflate and
// shuffle"), unwritten chunks or contiguous storage outside the file are
// refused, and every chunk must decode to exactly its size.  Before anything
// large is allocated, every size is checked against the file (what its bytes
// can hold) and what the read will hold at once against the ReadLimits
// (common/io/read_limits.h; default 16 GiB): "PATH: the table claims 401 x
// 801 x 40 nodes (1.43 GiB), above the memory limit 1.00 GiB; ...".
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <utility>

#include "common/io/read_limits.h"
#include "common/table/table.h"
#include "common/table/table_source.h"

namespace filmcolor {

inline constexpr const char* kTableFormatName = "filmcolor-table";
inline constexpr int kTableFormatVersion = 1;
// Uncompressed bytes a chunk aims at (see the chunk rule above).
inline constexpr std::size_t kTableChunkTargetBytes = 65536;

// Number of α values per chunk of a [nD0, nθ, nα, ...] node array whose nodes
// take `bytes_per_node` bytes (12 for lab/xyz, 1 for valid/flags):
//   longest = min(nα, max(1, kTableChunkTargetBytes / (nθ · bytes_per_node))),
//   then balanced so the last chunk is not mostly padding:
//   ceil(nα / ceil(nα / longest)).
// E.g. nθ = 1000, nα = 20, 12 bytes → 5; nθ = 215, nα = 40 → 20 (not 25).
// All arguments ≥ 1.
std::size_t AlphaChunkLength(std::size_t n_theta, std::size_t n_alpha, std::size_t bytes_per_node);

struct TableWriteOptions {
  int deflate_level = 1;  // 0 = no compression, 1 (fast) .. 9 (small)
  bool shuffle = true;    // byte-shuffle filter before deflate (ignored when deflate_level = 0)
};

// Writes `t` to `path` through AtomicOutput(path, "table file"): the file appears
// under its final name only once complete, and a failure leaves neither the
// final nor the temporary name behind (an existing file at `path` is kept).
// Array sizes that disagree with the axes are programming errors
// (std::logic_error); a missing or unwritable folder, a reserved or duplicate
// attribute name (e.g. a text attribute called "format"), a NUL byte in a
// text attribute, or an HDF5 write failure are InputErrors naming `path`.
void WriteTableHdf5(const Table& t, const std::string& path, const TableWriteOptions& opt = {});

// Reads a table, or the hyperslab `sel` of it: the returned Table's axes are
// the selected sub-axes and its arrays are exactly the corresponding
// sub-arrays, in the axis order of common/table.h.  Reflectance is restricted
// to the D0 range (it has no α axis) and is empty unless requested and stored.
// Throws InputError when the file is refused (see the top of this file),
// when a range is empty or beyond the axis, or when the selection would hold
// more than `limits` allows (its arrays, the materials and one read's working
// buffers).
Table ReadTableHdf5(const std::string& path, const TableSelection& sel = {}, const ReadLimits& limits = {});

// Reads only the axes (after the format and version checks), so a caller can
// choose index ranges before loading any colour data.
TableAxes ReadTableAxes(const std::string& path, const ReadLimits& limits = {});

// A table file as a TableSource: the axes and the selected slices are read
// when asked for (ReadTableAxes, ReadTableHdf5), each read within `limits`.
class Hdf5TableFile final : public TableSource {
 public:
  explicit Hdf5TableFile(std::string path, const ReadLimits& limits = {}) : path_(std::move(path)), limits_(limits) {}
  TableAxes Axes() const override { return ReadTableAxes(path_, limits_); }
  Table Read(const TableSelection& selection) const override { return ReadTableHdf5(path_, selection, limits_); }
  std::string Name() const override { return path_; }

 private:
  std::string path_;
  ReadLimits limits_;
};

}  // namespace filmcolor
