// Fuzz target: the table reader's checks of the small metadata — root
// attributes, axes, node masks, materials — with the HDF5 structure kept
// sound.  A tiny valid table (2 x 3 x 2 nodes, 4 wavelengths) is built in
// memory, the fields the input selects are overwritten with values taken raw
// from the input (so NaN, inf, 1e308, -0 and denormals come easily), and the
// table is written with WriteTableHdf5 and read back with ReadTableHdf5.  The
// reader must refuse it with an InputError or return exactly what was written
// (bit for bit) keeping the promises of table_promises.h.
//
// Input: one byte saying which groups follow, then each selected group in this
// order (a short input leaves the rest at the valid values):
//   bit 0  facet_length_nm, ambient_index, cutoff_deg        3 float64
//   bit 1  white_xyz                                         3 float64
//   bit 2  wavelength start, step, end (nm)                  3 float64
//   bit 3  axis lengths (1 byte: 2 bits each, +1), then every axis value as float64
//   bit 4  node patches: a count byte, then (node byte, valid byte, flags byte, L* float64) each
//   bit 5  film and substrate rows: a count byte each (0..7), then (λ, n, k) float64 per row
//   bit 6  store a reflectance array (when the grid has at most 64 wavelengths)
//   bit 7  a provenance text attribute: name length byte, name, value = the rest
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "common/io/table_io.h"
#include "fuzz_target.h"
#include "table_promises.h"

namespace {

using filmcolor::Table;

// Takes bytes from the front of the input; past its end, the fallbacks.
class ByteReader {
 public:
  ByteReader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  std::uint8_t Byte(std::uint8_t fallback = 0) { return pos_ < size_ ? data_[pos_++] : fallback; }
  double Double(double fallback) {
    if (size_ - pos_ < sizeof(double)) return fallback;
    double value = 0;
    std::memcpy(&value, data_ + pos_, sizeof value);
    pos_ += sizeof value;
    return value;
  }
  std::string Text(std::size_t length) {
    const std::size_t n = std::min(length, size_ - pos_);
    std::string s(reinterpret_cast<const char*>(data_ + pos_), n);
    pos_ += n;
    return s;
  }
  std::string Rest() { return Text(size_ - pos_); }

 private:
  const std::uint8_t* data_;
  std::size_t size_, pos_ = 0;
};

std::vector<double> Axis(ByteReader& in, std::size_t n, double first, double step) {
  std::vector<double> axis(n);
  for (std::size_t i = 0; i < n; ++i) axis[i] = in.Double(first + step * static_cast<double>(i));
  return axis;
}

// Rows (λ, n, k) on `grid`, or, with `in`, as many as its count byte says
// with the values it gives.
filmcolor::MaterialTable Material(ByteReader* in, const filmcolor::WavelengthGrid& grid, double n, double k) {
  filmcolor::MaterialTable m;
  m.id = "fuzz";
  const std::size_t rows = in ? in->Byte() % 8 : grid.size();
  for (std::size_t i = 0; i < rows; ++i) {
    const double lambda_nm = grid.at(i);
    m.wavelength_nm.push_back(in ? in->Double(lambda_nm) : lambda_nm);
    m.n.push_back(in ? in->Double(n) : n);
    m.k.push_back(in ? in->Double(k) : k);
  }
  return m;
}

// Node arrays of a valid table on the current axes: Lab varies with the node, all valid.
void FillNodes(Table& t) {
  const std::size_t nodes = t.axes.NodeCount();
  t.lab.assign(nodes * 3, 0.0f);
  t.xyz.assign(nodes * 3, 50.0f);
  t.valid.assign(nodes, 1);
  t.flags.assign(nodes, 0);
  for (std::size_t i = 0; i < nodes; ++i) t.lab[3 * i] = 40.0f + static_cast<float>(i);
}

bool SameBits(const void* a, const void* b, std::size_t bytes) { return bytes == 0 || std::memcmp(a, b, bytes) == 0; }
template <typename T>
bool SameBits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && SameBits(a.data(), b.data(), a.size() * sizeof(T));
}

Table TableFromInput(ByteReader& in) {
  const std::uint8_t groups = in.Byte();
  Table t;
  t.grid = filmcolor::WavelengthGrid{400, 100, 700};
  t.axes.d0_nm = {110, 120};
  t.axes.theta_m_deg = {-5, 0, 5};
  t.axes.roughness = {0, 30};
  t.cutoff_deg = 20;
  t.white_xyz[0] = 95.047, t.white_xyz[1] = 100, t.white_xyz[2] = 108.883;
  if (groups & 1) {
    t.facet_length_nm = in.Double(t.facet_length_nm);
    t.ambient_index = in.Double(t.ambient_index);
    t.cutoff_deg = in.Double(t.cutoff_deg);
  }
  if (groups & 2)
    for (double& w : t.white_xyz) w = in.Double(w);
  if (groups & 4) {
    t.grid.start_nm = in.Double(t.grid.start_nm);
    t.grid.step_nm = in.Double(t.grid.step_nm);
    t.grid.end_nm = in.Double(t.grid.end_nm);
  }
  if (groups & 8) {
    const std::uint8_t lengths = in.Byte(0x15);
    t.axes.d0_nm = Axis(in, 1 + (lengths & 3), 110, 10);
    t.axes.theta_m_deg = Axis(in, 1 + ((lengths >> 2) & 3), -5, 5);
    t.axes.roughness = Axis(in, 1 + ((lengths >> 4) & 3), 0, 30);
  }
  FillNodes(t);
  if (groups & 16) {
    const std::size_t patches = in.Byte();
    for (std::size_t p = 0; p < patches; ++p) {
      const std::size_t node = in.Byte() % t.valid.size();
      t.valid[node] = in.Byte();
      t.flags[node] = in.Byte();
      t.lab[3 * node] = static_cast<float>(in.Double(t.lab[3 * node]));
    }
  }
  // The materials follow the grid unless the input gives their rows; a grid
  // of more than 64 wavelengths keeps the valid 4 rows (the reader must see the mismatch).
  const double intervals = (t.grid.end_nm - t.grid.start_nm) / t.grid.step_nm;
  const bool small_grid = std::isfinite(intervals) && intervals >= 0 && intervals <= 63;
  const filmcolor::WavelengthGrid rows_grid = small_grid ? t.grid : filmcolor::WavelengthGrid{400, 100, 700};
  ByteReader* rows_from = (groups & 32) ? &in : nullptr;
  t.film = Material(rows_from, rows_grid, 2.5, 0.0);
  t.substrate = Material(rows_from, rows_grid, 2.5, 3.0);
  if ((groups & 64) && small_grid) t.reflectance.assign(t.axes.SpectrumCount() * t.grid.size(), 0.25f);
  if (groups & 128) {
    const std::string name = in.Text(in.Byte());
    t.text_attrs[name] = in.Rest();
  }
  return t;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ByteReader in(data, size);
  const Table written = TableFromInput(in);
  const std::string path = (filmcolor_fuzz::ScratchDir::Get().path() / "attributes.h5").string();
  return filmcolor_fuzz::RefusingInputErrors([&] {
    filmcolor::TableWriteOptions uncompressed;
    uncompressed.deflate_level = 0;
    filmcolor::WriteTableHdf5(written, path, uncompressed);  // refuses reserved names and NUL bytes
    filmcolor::TableSelection everything;
    everything.read_reflectance = true;
    const Table read = filmcolor::ReadTableHdf5(path, everything);
    filmcolor_fuzz::CheckTablePromises(read, true);
    using filmcolor_fuzz::CheckPromise;
    CheckPromise(SameBits(read.axes.d0_nm, written.axes.d0_nm) &&
                     SameBits(read.axes.theta_m_deg, written.axes.theta_m_deg) &&
                     SameBits(read.axes.roughness, written.axes.roughness),
                 "the axes read back differ from those written");
    CheckPromise(SameBits(read.lab, written.lab) && SameBits(read.valid, written.valid) &&
                     SameBits(read.flags, written.flags) && SameBits(read.reflectance, written.reflectance),
                 "the node arrays read back differ from those written");
    CheckPromise(SameBits(&read.facet_length_nm, &written.facet_length_nm, sizeof(double)) &&
                     SameBits(&read.ambient_index, &written.ambient_index, sizeof(double)) &&
                     SameBits(&read.cutoff_deg, &written.cutoff_deg, sizeof(double)) &&
                     SameBits(read.white_xyz, written.white_xyz, sizeof written.white_xyz),
                 "the solver attributes read back differ from those written");
    CheckPromise(SameBits(read.film.n, written.film.n) && SameBits(read.substrate.k, written.substrate.k),
                 "the materials read back differ from those written");
  });
}
