#include "common/io/table_io.h"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <optional>
#include <set>
#include <sstream>
#include <tuple>
#include <type_traits>
#include <vector>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/core/text.h"
#include "common/io/hdf5_chunks.h"
#include "common/io/hdf5_output_file.h"
#include "common/io/hdf5_util.h"

namespace filmcolor {
namespace {

constexpr const char* kRegenerateHint = "regenerate the table with `lutgen table`";

// Root attribute names that the format itself owns; provenance attributes may
// not use them.
const std::set<std::string>& ReservedRootAttributes() {
  static const std::set<std::string> names = {
      "format",          "format_version",      "facet_length_nm",
      "ambient_index",   "cutoff_deg",          "white_xyz",
      "wavelength_start_nm", "wavelength_step_nm", "wavelength_end_nm"};
  return names;
}

// ---------------------------------------------------------------------------
// HDF5 plumbing

std::string ShapeToString(const std::vector<hsize_t>& dims) {
  std::ostringstream os;
  os << "[";
  for (std::size_t i = 0; i < dims.size(); ++i) os << (i ? ", " : "") << dims[i];
  os << "]";
  return os.str();
}

std::size_t ElementCount(const std::vector<hsize_t>& dims) {
  std::size_t n = 1;
  for (hsize_t d : dims) n *= static_cast<std::size_t>(d);
  return n;
}

// The element count of `dims` when it fits in std::size_t together with its
// bytes (`element_size` each); nullopt when the product overflows.
std::optional<std::size_t> CheckedElementCount(const std::vector<hsize_t>& dims, std::size_t element_size) {
  std::size_t n = 1;
  for (hsize_t d : dims)
    if (__builtin_mul_overflow(n, static_cast<std::size_t>(d), &n)) return std::nullopt;
  std::size_t bytes = 0;
  if (__builtin_mul_overflow(n, element_size, &bytes)) return std::nullopt;
  return n;
}

const char* TypeClassName(H5T_class_t c) {
  switch (c) {
    case H5T_INTEGER: return "integer";
    case H5T_FLOAT: return "float";
    case H5T_STRING: return "string";
    case H5T_COMPOUND: return "compound";
    case H5T_ARRAY: return "array";
    default: return "other";
  }
}

// ---------------------------------------------------------------------------
// Writing

// Wraps HDF5 calls of one table write; every failure becomes an InputError
// naming the destination (the final path, never the temporary one).
class TableFileWriter {
 public:
  TableFileWriter(std::string where, const TableWriteOptions& opt) : where_(std::move(where)), opt_(opt) {}
  bool Compressed() const { return opt_.deflate_level > 0; }

  [[noreturn]] void Fail(const std::string& what) const { throw InputError(where_ + ": " + what); }

  H5Id Require(hid_t id, H5Id::Closer closer, const std::string& step) const {
    if (id < 0) FailHdf5(step);
    return H5Id(id, closer);
  }
  void Require(herr_t status, const std::string& step) const {
    if (status < 0) FailHdf5(step);
  }
  [[noreturn]] void FailHdf5(const std::string& step) const {
    const std::string detail = TakeHdf5ErrorDetail();
    Fail("cannot write the table (" + step + (detail.empty() ? "" : ": " + detail) + ")");
  }

  void WriteStringAttribute(hid_t obj, const std::string& name, const std::string& value) const {
    if (value.find('\0') != std::string::npos)
      Fail("text attribute `" + name + "` contains a NUL byte");
    const std::string step = "attribute `" + name + "`";
    H5Id type = Require(H5Tcopy(H5T_C_S1), H5Tclose, step);
    Require(H5Tset_size(type.get(), H5T_VARIABLE), step);
    Require(H5Tset_cset(type.get(), H5T_CSET_UTF8), step);
    H5Id space = Require(H5Screate(H5S_SCALAR), H5Sclose, step);
    H5Id attr = Require(H5Acreate2(obj, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
                        H5Aclose, step);
    const char* text = value.c_str();
    Require(H5Awrite(attr.get(), type.get(), &text), step);
  }

  // A float64 attribute: scalar when count == 1 and !as_array, else 1-D [count].
  void WriteDoubleAttribute(hid_t obj, const std::string& name, const double* values, std::size_t count,
                            bool as_array = false) const {
    const std::string step = "attribute `" + name + "`";
    const hsize_t dims[1] = {count};
    H5Id space = (count == 1 && !as_array) ? Require(H5Screate(H5S_SCALAR), H5Sclose, step)
                                           : Require(H5Screate_simple(1, dims, nullptr), H5Sclose, step);
    H5Id attr = Require(H5Acreate2(obj, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                        H5Aclose, step);
    Require(H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, values), step);
  }

  void WriteIntAttribute(hid_t obj, const std::string& name, int value) const {
    const std::string step = "attribute `" + name + "`";
    H5Id space = Require(H5Screate(H5S_SCALAR), H5Sclose, step);
    H5Id attr = Require(H5Acreate2(obj, name.c_str(), H5T_STD_I32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                        H5Aclose, step);
    Require(H5Awrite(attr.get(), H5T_NATIVE_INT, &value), step);
  }

  // Creates dataset `name` under `loc` with shape `dims` and writes `data`
  // (in row-major order of `dims`).  With `chunk` non-empty the dataset is
  // chunked and filtered per the options; otherwise it is contiguous.
  void WriteDataset(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type,
                    const std::vector<hsize_t>& dims, const std::vector<hsize_t>& chunk, const void* data) const {
    const std::string step = "dataset `" + name + "`";
    H5Id space = Require(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose, step);
    const auto fail = [&](const std::string& what) { FailHdf5(step + ", " + what); };
    const ChunkFilters filters{opt_.deflate_level, opt_.shuffle};
    H5Id dcpl;
    if (!chunk.empty()) {
      dcpl = ChunkedDatasetProperties(chunk, filters, fail);
    } else {
      dcpl = Require(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, step);
      // Every element is written, so never spend time writing fill values.
      Require(H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_NEVER), step);
    }
    H5Id dataset = Require(H5Dcreate2(loc, name.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(),
                                      H5P_DEFAULT),
                           H5Dclose, step);
    if (ElementCount(dims) == 0) return;  // HDF5 refuses a null buffer even for no elements
    if (!chunk.empty())
      WriteChunksParallel(dataset.get(), mem_type, dims, chunk, data, filters, fail);
    else
      Require(H5Dwrite(dataset.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), step);
    Require(dataset.Close(), step);
  }

  void WriteMaterial(hid_t group, const std::string& name, const MaterialTable& m) const {
    FILMCOLOR_CHECK_EQ(m.n.size(), m.wavelength_nm.size());
    FILMCOLOR_CHECK_EQ(m.k.size(), m.wavelength_nm.size());
    // rows [nm][3] = (λ nm, n, k)
    std::vector<double> rows(m.wavelength_nm.size() * 3);
    for (std::size_t i = 0; i < m.wavelength_nm.size(); ++i) {
      rows[3 * i + 0] = m.wavelength_nm[i];
      rows[3 * i + 1] = m.n[i];
      rows[3 * i + 2] = m.k[i];
    }
    WriteDataset(group, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {m.wavelength_nm.size(), 3}, {}, rows.data());
    const std::string step = "dataset `/materials/" + name + "`";
    H5Id dataset = Require(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, step);
    WriteStringAttribute(dataset.get(), "id", m.id);
    WriteStringAttribute(dataset.get(), "source_hash", m.source_hash);
  }

 private:
  std::string where_;
  TableWriteOptions opt_;
};

void CheckTableShapes(const Table& t) {
  const TableAxes& a = t.axes;
  FILMCOLOR_CHECK_LE(std::size_t{1}, a.nD0());
  FILMCOLOR_CHECK_LE(std::size_t{1}, a.nTheta());
  FILMCOLOR_CHECK_LE(std::size_t{1}, a.nAlpha());
  FILMCOLOR_CHECK_EQ(t.lab.size(), a.NodeCount() * 3);
  FILMCOLOR_CHECK_EQ(t.xyz.size(), a.NodeCount() * 3);
  FILMCOLOR_CHECK_EQ(t.valid.size(), a.NodeCount());
  FILMCOLOR_CHECK_EQ(t.flags.size(), a.NodeCount());
  if (!t.reflectance.empty()) FILMCOLOR_CHECK_EQ(t.reflectance.size(), a.SpectrumCount() * t.grid.size());
}

// Writes everything into the already created HDF5 file `file`.
void WriteTableContents(const TableFileWriter& w, hid_t file, const Table& t) {
  const TableAxes& a = t.axes;
  const hsize_t nD0 = a.nD0(), nTheta = a.nTheta(), nAlpha = a.nAlpha();

  // Root attributes: format, typed solver inputs, then provenance.
  H5Id root = w.Require(H5Gopen2(file, "/", H5P_DEFAULT), H5Gclose, "root group");
  w.WriteStringAttribute(root.get(), "format", kTableFormatName);
  w.WriteIntAttribute(root.get(), "format_version", kTableFormatVersion);
  w.WriteDoubleAttribute(root.get(), "facet_length_nm", &t.facet_length_nm, 1);
  w.WriteDoubleAttribute(root.get(), "ambient_index", &t.ambient_index, 1);
  w.WriteDoubleAttribute(root.get(), "cutoff_deg", &t.cutoff_deg, 1);
  w.WriteDoubleAttribute(root.get(), "white_xyz", t.white_xyz, 3, /*as_array=*/true);
  w.WriteDoubleAttribute(root.get(), "wavelength_start_nm", &t.grid.start_nm, 1);
  w.WriteDoubleAttribute(root.get(), "wavelength_step_nm", &t.grid.step_nm, 1);
  w.WriteDoubleAttribute(root.get(), "wavelength_end_nm", &t.grid.end_nm, 1);
  for (const auto& [name, value] : t.text_attrs) {
    if (ReservedRootAttributes().count(name))
      w.Fail("attribute name `" + name + "` is reserved by the table format");
    w.WriteStringAttribute(root.get(), name, value);
  }
  for (const auto& [name, value] : t.number_attrs) {
    if (ReservedRootAttributes().count(name))
      w.Fail("attribute name `" + name + "` is reserved by the table format");
    if (t.text_attrs.count(name)) w.Fail("attribute `" + name + "` is both a text and a number attribute");
    w.WriteDoubleAttribute(root.get(), name, &value, 1);
  }

  // Axes: small, contiguous.
  {
    H5Id axes = w.Require(H5Gcreate2(file, "axes", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose, "group /axes");
    w.WriteDataset(axes.get(), "D0_nm", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {nD0}, {}, a.d0_nm.data());
    w.WriteDataset(axes.get(), "theta_m_deg", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {nTheta}, {},
                   a.theta_m_deg.data());
    w.WriteDataset(axes.get(), "roughness", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {nAlpha}, {}, a.roughness.data());
  }

  // Node arrays, chunked by D0 slice (see the chunk rule in table_io.h) when
  // compressed; uncompressed they are contiguous, D0 the slowest axis, so a
  // D0 window is still one byte range (and HDF5 writes each in one go).
  const bool chunked = w.Compressed();
  const auto chunk = [&](std::vector<hsize_t> c) { return chunked ? c : std::vector<hsize_t>{}; };
  const hsize_t colour_chunk_alpha = AlphaChunkLength(a.nTheta(), a.nAlpha(), 3 * sizeof(float));
  const hsize_t byte_chunk_alpha = AlphaChunkLength(a.nTheta(), a.nAlpha(), 1);
  // lab, xyz: [nD0][nθ][nα][3]
  w.WriteDataset(file, "lab", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {nD0, nTheta, nAlpha, 3},
                 chunk({1, nTheta, colour_chunk_alpha, 3}), t.lab.data());
  w.WriteDataset(file, "xyz", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {nD0, nTheta, nAlpha, 3},
                 chunk({1, nTheta, colour_chunk_alpha, 3}), t.xyz.data());
  // valid, flags: [nD0][nθ][nα]
  w.WriteDataset(file, "valid", H5T_STD_U8LE, H5T_NATIVE_UINT8, {nD0, nTheta, nAlpha},
                 chunk({1, nTheta, byte_chunk_alpha}), t.valid.data());
  w.WriteDataset(file, "flags", H5T_STD_U8LE, H5T_NATIVE_UINT8, {nD0, nTheta, nAlpha},
                 chunk({1, nTheta, byte_chunk_alpha}), t.flags.data());
  if (!t.reflectance.empty()) {
    // reflectance: [nD0][nθ][nλ]
    const hsize_t nLambda = t.grid.size();
    const hsize_t theta_chunk =
        std::min<hsize_t>(nTheta, std::max<hsize_t>(1, kTableChunkTargetBytes / (nLambda * sizeof(float))));
    w.WriteDataset(file, "reflectance", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, {nD0, nTheta, nLambda},
                   chunk({1, theta_chunk, nLambda}), t.reflectance.data());
  }

  // Materials actually used.
  H5Id materials =
      w.Require(H5Gcreate2(file, "materials", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose, "group /materials");
  w.WriteMaterial(materials.get(), "film", t.film);
  w.WriteMaterial(materials.get(), "substrate", t.substrate);
}

// ---------------------------------------------------------------------------
// Reading

// One open table file; every check failure is an InputError naming the file.
class TableFileReader {
 public:
  TableFileReader(std::string path, const ReadLimits& limits) : path_(std::move(path)), limits_(limits) {
    namespace fs = std::filesystem;
    const std::string cannot_open = path_ + ": not a filmcolor table (cannot open as HDF5";
    if (const std::string problem = InputFileProblem(path_); !problem.empty())
      throw InputError(cannot_open + ": the path " + problem + ")");
    if (H5Fis_hdf5(path_.c_str()) <= 0) {
      TakeHdf5ErrorDetail();
      throw InputError(cannot_open + ": no HDF5 signature)");
    }
    std::error_code ec;
    file_bytes_ = fs::file_size(path_, ec);
    file_ = H5Id(H5Fopen(path_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!file_.valid()) {
      const std::string detail = TakeHdf5ErrorDetail();
      throw InputError(cannot_open + (detail.empty() ? "" : ": " + detail) + ")");
    }
    root_ = H5Id(H5Gopen2(file_.get(), "/", H5P_DEFAULT), H5Gclose);
    if (!root_.valid()) FailHdf5("cannot open the root group");
  }

  [[noreturn]] void Fail(const std::string& what) const { throw InputError(path_ + ": " + what); }
  [[noreturn]] void FailRegenerate(const std::string& what) const { Fail(what + "; " + kRegenerateHint); }
  [[noreturn]] void FailHdf5(const std::string& what) const {
    const std::string detail = TakeHdf5ErrorDetail();
    FailRegenerate(what + (detail.empty() ? "" : " (" + detail + ")"));
  }

  // Refuses files of another format or a newer format version.
  void CheckFormat() const {
    if (H5Aexists(root_.get(), "format") <= 0)
      FailRegenerate("not a filmcolor table (no `format` attribute)");
    const std::string format = ReadStringAttribute(root_.get(), "format", "root attribute `format`");
    if (format != kTableFormatName)
      FailRegenerate("not a filmcolor table (format is '" + format + "', expected '" + kTableFormatName + "')");
    const long long version = ReadIntegerAttribute("format_version");
    if (version > kTableFormatVersion)
      Fail("written by a newer filmcolor (format_version " + std::to_string(version) + " > " +
           std::to_string(kTableFormatVersion) + "); regenerate it with this version's `lutgen table` or upgrade");
    if (version < 1)
      FailRegenerate("invalid format_version " + std::to_string(version) + " (expected " +
                     std::to_string(kTableFormatVersion) + ")");
  }

  // Opens an attribute of `obj` (described as `what` in messages), refusing the file when it is missing.
  H5Id OpenAttribute(hid_t obj, const std::string& name, const std::string& what) const {
    if (H5Aexists(obj, name.c_str()) <= 0) FailRegenerate("missing " + what);
    H5Id attr(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose);
    if (!attr.valid()) FailHdf5("cannot open " + what);
    return attr;
  }

  std::string ReadStringAttribute(hid_t obj, const std::string& name, const std::string& what) const {
    H5Id attr = OpenAttribute(obj, name, what);
    return ReadString(attr.get(), what);
  }

  // Reads a scalar string attribute, variable- or fixed-length, of any character set.
  std::string ReadString(hid_t attr, const std::string& what) const {
    H5Id type(H5Aget_type(attr), H5Tclose);
    if (!type.valid()) FailHdf5("cannot read " + what);
    if (H5Tget_class(type.get()) != H5T_STRING)
      FailRegenerate(what + " is of type " + TypeClassName(H5Tget_class(type.get())) + ", expected a string");
    H5Id space(H5Aget_space(attr), H5Sclose);
    if (!space.valid() || H5Sget_simple_extent_npoints(space.get()) != 1)
      FailRegenerate(what + " is not a single string");
    // The file's own string type serves as memory type: strings have no byte
    // order, and HDF5 does not convert between ASCII and UTF-8.
    if (H5Tis_variable_str(type.get()) > 0) {
      char* text = nullptr;
      if (H5Aread(attr, type.get(), &text) < 0) FailHdf5("cannot read " + what);
      std::string value = text ? text : "";
      H5free_memory(text);
      return value;
    }
    const std::size_t size = H5Tget_size(type.get());
    if (size > file_bytes_)  // an attribute's value is stored in the file itself
      FailRegenerate(what + " claims " + std::to_string(size) + " characters, more than the file's " +
                     std::to_string(file_bytes_) + " bytes");
    std::vector<char> buffer(size + 1, '\0');
    if (H5Aread(attr, type.get(), buffer.data()) < 0) FailHdf5("cannot read " + what);
    return std::string(buffer.data(), strnlen(buffer.data(), size));
  }

  // Reads a numeric attribute with exactly `count` elements as float64.
  std::vector<double> ReadNumberAttribute(hid_t obj, const std::string& name, std::size_t count,
                                          const std::string& what) const {
    H5Id attr = OpenAttribute(obj, name, what);
    H5Id type(H5Aget_type(attr.get()), H5Tclose);
    H5Id space(H5Aget_space(attr.get()), H5Sclose);
    if (!type.valid() || !space.valid()) FailHdf5("cannot read " + what);
    const H5T_class_t type_class = H5Tget_class(type.get());
    if (type_class != H5T_FLOAT && type_class != H5T_INTEGER)
      FailRegenerate(what + " is of type " + TypeClassName(type_class) + ", expected a number");
    const hssize_t found = H5Sget_simple_extent_npoints(space.get());
    if (found != static_cast<hssize_t>(count))
      FailRegenerate(what + " has " + std::to_string(found) + " element(s), expected " + std::to_string(count));
    std::vector<double> values(count);
    if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, values.data()) < 0) FailHdf5("cannot read " + what);
    return values;
  }

  double ReadRootDouble(const std::string& name) const { return ReadRootDoubles(name, 1)[0]; }
  std::vector<double> ReadRootDoubles(const std::string& name, std::size_t count) const {
    return ReadNumberAttribute(root_.get(), name, count, "root attribute `" + name + "`");
  }

  long long ReadIntegerAttribute(const std::string& name) const {
    const std::string what = "root attribute `" + name + "`";
    H5Id attr = OpenAttribute(root_.get(), name, what);
    H5Id type(H5Aget_type(attr.get()), H5Tclose);
    H5Id space(H5Aget_space(attr.get()), H5Sclose);
    if (!type.valid() || !space.valid()) FailHdf5("cannot read " + what);
    if (H5Tget_class(type.get()) != H5T_INTEGER)
      FailRegenerate(what + " is of type " + TypeClassName(H5Tget_class(type.get())) + ", expected an integer");
    if (H5Sget_simple_extent_npoints(space.get()) != 1) FailRegenerate(what + " is not a single integer");
    long long value = 0;
    if (H5Aread(attr.get(), H5T_NATIVE_LLONG, &value) < 0) FailHdf5("cannot read " + what);
    return value;
  }

  // Opens a required dataset, naming it when it (or a group on its path) is missing.
  H5Id OpenDataset(const std::string& dataset_path) const {
    // H5Lexists needs every intermediate group to exist, so test each prefix.
    std::size_t pos = 0;
    while (pos != std::string::npos) {
      pos = dataset_path.find('/', pos + 1);
      const std::string prefix = dataset_path.substr(0, pos);
      if (H5Lexists(file_.get(), prefix.c_str(), H5P_DEFAULT) <= 0) {
        TakeHdf5ErrorDetail();
        FailRegenerate("missing dataset `" + dataset_path + "`");
      }
    }
    H5Id dataset(H5Dopen2(file_.get(), dataset_path.c_str(), H5P_DEFAULT), H5Dclose);
    if (!dataset.valid()) FailHdf5("`" + dataset_path + "` is not a dataset");
    return dataset;
  }

  bool HasLink(const std::string& link_path) const {
    const htri_t exists = H5Lexists(file_.get(), link_path.c_str(), H5P_DEFAULT);
    TakeHdf5ErrorDetail();
    return exists > 0;
  }

  std::vector<hsize_t> Shape(hid_t dataset, const std::string& dataset_path) const {
    H5Id space(H5Dget_space(dataset), H5Sclose);
    const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
    if (rank < 0) FailHdf5("cannot read the shape of dataset `" + dataset_path + "`");
    std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
    if (rank > 0 && H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0)
      FailHdf5("cannot read the shape of dataset `" + dataset_path + "`");
    return dims;
  }

  void CheckTypeClass(hid_t dataset, const std::string& dataset_path, H5T_class_t expected) const {
    H5Id type(H5Dget_type(dataset), H5Tclose);
    if (!type.valid()) FailHdf5("cannot read the type of dataset `" + dataset_path + "`");
    const H5T_class_t found = H5Tget_class(type.get());
    if (found != expected)
      FailRegenerate("dataset `" + dataset_path + "` is of type " + TypeClassName(found) + ", expected " +
                     TypeClassName(expected));
  }

  // Opens a required dataset and checks its type class and shape.
  H5Id OpenChecked(const std::string& dataset_path, H5T_class_t type_class,
                   const std::vector<hsize_t>& expected_shape, const std::string& shape_source) const {
    H5Id dataset = OpenDataset(dataset_path);
    CheckTypeClass(dataset.get(), dataset_path, type_class);
    const std::vector<hsize_t> found = Shape(dataset.get(), dataset_path);
    if (found != expected_shape)
      FailRegenerate("dataset `" + dataset_path + "` has shape " + ShapeToString(found) + ", expected " +
                     ShapeToString(expected_shape) + " " + shape_source);
    return dataset;
  }

  // Refuses a chunked dataset with unwritten chunks (common/io/hdf5_chunks.h, CountChunks).
  void RequireEveryChunkStored(hid_t dataset, const std::string& dataset_path) const {
    const ChunkCount c = CountChunks(
        dataset, [&](const std::string& what) { FailHdf5("dataset `" + dataset_path + "`: " + what); });
    if (!c.complete())
      FailRegenerate("dataset `" + dataset_path + "` has " + std::to_string(c.stored) + " of " +
                     std::to_string(c.needed) + " chunks written; the rest would read as zeros");
  }

  // Checks the hyperslab [start, start + count) of `dataset` before anything
  // is allocated (common/io/hdf5_chunks.h, PlanCheckedRead: no filter but
  // shuffle and deflate, every chunk written and able to decode to its size,
  // contiguous data inside the file) and returns what reading it holds.
  CheckedRead PlanHyperslab(hid_t dataset, const std::string& dataset_path, hid_t mem_type,
                            const std::vector<hsize_t>& start, const std::vector<hsize_t>& count) const {
    const std::optional<std::size_t> n = CheckedElementCount(count, H5Tget_size(mem_type));
    if (!n) FailRegenerate("dataset `" + dataset_path + "` claims " + ShapeToString(count) + " elements, more than "
                           "any memory holds");
    RequireEveryChunkStored(dataset, dataset_path);
    // Work in proportion to the file, not to what it claims: stored data
    // (raw, or deflated chunks, every one present) cannot decode to more than
    // deflate's largest ratio, 1032:1, of the file.
    if (*n / kMaxDeflateRatio > file_bytes_ / H5Tget_size(mem_type) + 1)
      FailRegenerate("dataset `" + dataset_path + "` claims " + ShapeToString(count) + " elements, more than its " +
                     std::to_string(file_bytes_) + "-byte file can hold");
    return PlanCheckedRead(dataset, mem_type, start, count, DatasetFailure(dataset_path));
  }

  // Refuses holding `bytes` at once for `claim` ("the table claims 3 x 4 x 5
  // nodes") past the memory limit.
  void RequireWithinLimit(std::uint64_t bytes, const std::string& claim) const {
    if (!limits_.Allows(bytes)) Fail(claim + limits_.OverLimitText(bytes));
  }

  // Reads the hyperslab [start, start + count) of `dataset` (row-major over
  // `count`), checked as PlanHyperslab says and against the memory limit
  // with `held` bytes already held.
  template <typename T>
  std::vector<T> ReadHyperslab(hid_t dataset, const std::string& dataset_path, hid_t mem_type,
                               const std::vector<hsize_t>& start, const std::vector<hsize_t>& count,
                               std::uint64_t held = 0) const {
    FILMCOLOR_CHECK_EQ(H5Tget_size(mem_type), sizeof(T));
    const CheckedRead plan = PlanHyperslab(dataset, dataset_path, mem_type, start, count);
    RequireWithinLimit(SaturatingAdd(held, plan.total()),
                       "dataset `" + dataset_path + "` claims " + ShapeToString(count) + " elements");
    std::vector<T> values(static_cast<std::size_t>(plan.box_bytes / sizeof(T)));
    if (values.empty()) return values;
    ReadCheckedBox(dataset, mem_type, start, count, values.data(), DatasetFailure(dataset_path));
    return values;
  }

  // What a failed check of a dataset says: "PATH: dataset `NAME`: DETAIL; regenerate ...".
  std::function<void(const std::string&)> DatasetFailure(const std::string& dataset_path) const {
    return [this, dataset_path](const std::string& detail) {
      FailRegenerate("dataset `" + dataset_path + "`: " + detail);
    };
  }

  // Reads one axis: 1-D float, at least one value, finite, strictly ascending.
  // `held`: bytes of the axes read before it (the memory limit counts them).
  std::vector<double> ReadAxis(const std::string& dataset_path, std::uint64_t held = 0) const {
    H5Id dataset = OpenDataset(dataset_path);
    CheckTypeClass(dataset.get(), dataset_path, H5T_FLOAT);
    const std::vector<hsize_t> shape = Shape(dataset.get(), dataset_path);
    if (shape.size() != 1 || shape[0] == 0)
      FailRegenerate("axis `" + dataset_path + "` has shape " + ShapeToString(shape) +
                     ", expected a 1-D array of at least one value");
    std::vector<double> axis =
        ReadHyperslab<double>(dataset.get(), dataset_path, H5T_NATIVE_DOUBLE, {0}, shape, held);
    for (std::size_t i = 0; i < axis.size(); ++i) {
      if (!std::isfinite(axis[i]))
        FailRegenerate("axis `" + dataset_path + "` has a non-finite value at index " + std::to_string(i));
      if (i > 0 && !(axis[i] > axis[i - 1])) {
        FailRegenerate("axis `" + dataset_path + "` is not strictly ascending at index " + std::to_string(i) + " (" +
                       FormatNumber(axis[i - 1], 17) + " then " + FormatNumber(axis[i], 17) + ")");
      }
    }
    return axis;
  }

  // An axis whose values must lie in [lo, hi] (the physics' domain).
  void RequireAxisWithin(const std::vector<double>& axis, const std::string& dataset_path, double lo, double hi,
                         const std::string& expected) const {
    if (axis.front() < lo || axis.back() > hi)
      FailRegenerate("axis `" + dataset_path + "` spans " + FormatNumber(axis.front(), 6) + " .. " +
                     FormatNumber(axis.back(), 6) + ", expected " + expected);
  }

  TableAxes ReadAxes() const {
    TableAxes axes;
    axes.d0_nm = ReadAxis("/axes/D0_nm");
    axes.theta_m_deg = ReadAxis("/axes/theta_m_deg", sizeof(double) * axes.d0_nm.size());
    axes.roughness = ReadAxis("/axes/roughness", sizeof(double) * (axes.d0_nm.size() + axes.theta_m_deg.size()));
    RequireAxisWithin(axes.d0_nm, "/axes/D0_nm", 0.0, 1e6, "thicknesses within 0 .. 1e6 nm");
    RequireAxisWithin(axes.theta_m_deg, "/axes/theta_m_deg", -89.0, 89.0, "tilts within -89 .. 89 deg");
    RequireAxisWithin(axes.roughness, "/axes/roughness", 0.0, 1e6, "lobe exponents within 0 .. 1e6");
    // Node indices are 32-bit throughout the solver (NodeMatch::node).
    const std::optional<std::size_t> nodes =
        CheckedElementCount({axes.d0_nm.size(), axes.theta_m_deg.size(), axes.roughness.size(), 3}, sizeof(float));
    if (!nodes || *nodes / 3 >= std::size_t{0xffffffffu})
      FailRegenerate("the axes give " + std::to_string(axes.d0_nm.size()) + " x " +
                     std::to_string(axes.theta_m_deg.size()) + " x " + std::to_string(axes.roughness.size()) +
                     " nodes, more than the 4294967295 a table may hold");
    return axes;
  }

  // Opens a material dataset, [n, 3] floats; `shape` is set to its shape.
  H5Id OpenMaterial(const std::string& dataset_path, std::vector<hsize_t>& shape) const {
    H5Id dataset = OpenDataset(dataset_path);
    CheckTypeClass(dataset.get(), dataset_path, H5T_FLOAT);
    shape = Shape(dataset.get(), dataset_path);
    if (shape.size() != 2 || shape[1] != 3)
      FailRegenerate("dataset `" + dataset_path + "` has shape " + ShapeToString(shape) +
                     ", expected [n, 3] (wavelength nm, n, k)");
    return dataset;
  }

  // Reads a material opened by OpenMaterial, with `held` bytes already held.
  MaterialTable ReadMaterial(hid_t dataset, const std::string& dataset_path, const std::vector<hsize_t>& shape,
                             std::uint64_t held) const {
    // rows [nm][3] = (λ nm, n, k)
    const std::vector<double> rows =
        ReadHyperslab<double>(dataset, dataset_path, H5T_NATIVE_DOUBLE, {0, 0}, shape, held);
    MaterialTable m;
    const std::size_t n_rows = static_cast<std::size_t>(shape[0]);
    m.wavelength_nm.resize(n_rows);
    m.n.resize(n_rows);
    m.k.resize(n_rows);
    for (std::size_t i = 0; i < n_rows; ++i) {
      m.wavelength_nm[i] = rows[3 * i + 0];
      m.n[i] = rows[3 * i + 1];
      m.k[i] = rows[3 * i + 2];
      // A physical medium: n > 0 and k >= 0 (absorbing, not amplifying).
      if (!(std::isfinite(m.wavelength_nm[i]) && m.n[i] > 0 && std::isfinite(m.n[i]) && m.k[i] >= 0 &&
            std::isfinite(m.k[i])))
        FailRegenerate("dataset `" + dataset_path + "` row " + std::to_string(i) + " is (" +
                       FormatNumber(m.wavelength_nm[i], 6) + " nm, n " + FormatNumber(m.n[i], 6) + ", k " +
                       FormatNumber(m.k[i], 6) + "), expected a finite wavelength, n > 0 and k >= 0");
    }
    m.id = ReadStringAttribute(dataset, "id", "attribute `id` of `" + dataset_path + "`");
    m.source_hash = ReadStringAttribute(dataset, "source_hash", "attribute `source_hash` of `" + dataset_path + "`");
    return m;
  }

  // Every root attribute the format does not own, as provenance.  Strings go
  // to text_attrs, single numbers to number_attrs; anything else is skipped.
  void ReadProvenance(Table& t) const {
    std::vector<std::string> names;
    auto collect = [](hid_t, const char* name, const H5A_info_t*, void* client) -> herr_t {
      static_cast<std::vector<std::string>*>(client)->push_back(name);
      return 0;
    };
    if (H5Aiterate2(root_.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names) < 0)
      FailHdf5("cannot list the root attributes");
    for (const std::string& name : names) {
      if (ReservedRootAttributes().count(name)) continue;
      const std::string what = "root attribute `" + name + "`";
      H5Id attr = OpenAttribute(root_.get(), name, what);
      H5Id type(H5Aget_type(attr.get()), H5Tclose);
      H5Id space(H5Aget_space(attr.get()), H5Sclose);
      if (!type.valid() || !space.valid()) FailHdf5("cannot read " + what);
      const H5T_class_t type_class = H5Tget_class(type.get());
      const bool single = H5Sget_simple_extent_npoints(space.get()) == 1;
      if (type_class == H5T_STRING && single) {
        t.text_attrs[name] = ReadString(attr.get(), what);
      } else if ((type_class == H5T_FLOAT || type_class == H5T_INTEGER) && single) {
        double value = 0;
        if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &value) < 0) FailHdf5("cannot read " + what);
        t.number_attrs[name] = value;
      }
    }
  }

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  ReadLimits limits_;
  std::uintmax_t file_bytes_ = 0;
  H5Id file_;  // declared before root_: destroyed after it
  H5Id root_;
};

// Checks a half-open selection [first, last) against an axis of `size` values.
std::pair<std::size_t, std::size_t> ResolveRange(const TableFileReader& reader,
                                                 const std::optional<std::pair<std::size_t, std::size_t>>& range,
                                                 std::size_t size, const std::string& axis_name) {
  if (!range) return {0, size};
  const auto [first, last] = *range;
  if (!(first < last && last <= size))
    reader.Fail(axis_name + " index range [" + std::to_string(first) + ", " + std::to_string(last) +
                ") is empty or beyond the table's " + std::to_string(size) + " " + axis_name + " values");
  return {first, last};
}

// The root attributes the solver computes with, within their physics.
void CheckSolverAttributes(const TableFileReader& reader, const Table& t) {
  const auto require = [&](bool ok, const std::string& name, double value, const std::string& expected) {
    if (!ok)
      reader.FailRegenerate("root attribute `" + name + "` is " + FormatNumber(value, 6) + ", expected " + expected);
  };
  require(std::isfinite(t.facet_length_nm) && t.facet_length_nm >= 0 && t.facet_length_nm <= 1e6, "facet_length_nm",
          t.facet_length_nm, "a facet length L within 0 .. 1e6 nm");
  require(std::isfinite(t.ambient_index) && t.ambient_index >= 1 && t.ambient_index <= 10, "ambient_index",
          t.ambient_index, "an ambient index N0 within 1 .. 10");
  require(std::isfinite(t.cutoff_deg) && t.cutoff_deg >= 0 && t.cutoff_deg <= 90, "cutoff_deg", t.cutoff_deg,
          "an escape cutoff within 0 .. 90 deg");
  for (int c = 0; c < 3; ++c)
    require(std::isfinite(t.white_xyz[c]) && t.white_xyz[c] > 0 && t.white_xyz[c] < 1e6,
            "white_xyz[" + std::to_string(c) + "]", t.white_xyz[c], "a positive, finite white point");
}

// `/valid` must say exactly what `/flags` says (valid = none of bits 0-3),
// and a valid node's colour must be finite.
void CheckNodeArrays(const TableFileReader& reader, const Table& t) {
  const std::size_t nodes = t.valid.size();
  std::size_t disagree = nodes, non_finite = nodes;  // first offending node (nodes = none)
#pragma omp parallel for reduction(min : disagree, non_finite)
  for (std::size_t i = 0; i < nodes; ++i) {
    if ((t.valid[i] != 0) != ((t.flags[i] & kNodeInvalidFlags) == 0) || t.valid[i] > 1) disagree = std::min(disagree, i);
    if (!t.valid[i]) continue;
    bool finite = std::isfinite(t.lab[3 * i]) && std::isfinite(t.lab[3 * i + 1]) && std::isfinite(t.lab[3 * i + 2]);
    if (!t.xyz.empty())
      finite = finite && std::isfinite(t.xyz[3 * i]) && std::isfinite(t.xyz[3 * i + 1]) && std::isfinite(t.xyz[3 * i + 2]);
    if (!finite) non_finite = std::min(non_finite, i);
  }
  if (disagree < nodes)
    reader.FailRegenerate("`/valid` and `/flags` disagree at node " + std::to_string(disagree) + " (valid " +
                          std::to_string(t.valid[disagree]) + ", flags " + std::to_string(t.flags[disagree]) +
                          "); expected valid = 1 exactly when flags has none of bits 0-3");
  if (non_finite < nodes)
    reader.FailRegenerate("valid node " + std::to_string(non_finite) + " has a non-finite colour");
}

}  // namespace

std::size_t AlphaChunkLength(std::size_t n_theta, std::size_t n_alpha, std::size_t bytes_per_node) {
  FILMCOLOR_CHECK_LE(std::size_t{1}, n_theta);
  FILMCOLOR_CHECK_LE(std::size_t{1}, n_alpha);
  FILMCOLOR_CHECK_LE(std::size_t{1}, bytes_per_node);
  const std::size_t longest =
      std::min(n_alpha, std::max<std::size_t>(1, kTableChunkTargetBytes / (n_theta * bytes_per_node)));
  // Balance the chunks along α so that the last one is not mostly padding
  // (nα = 40 with at most 25 per chunk → 2 chunks of 20, not 25 + 15 of 25).
  const std::size_t chunks = (n_alpha + longest - 1) / longest;
  return (n_alpha + chunks - 1) / chunks;
}

void WriteTableHdf5(const Table& t, const std::string& path, const TableWriteOptions& opt) {
  CheckTableShapes(t);
  // Messages name the file ("table file PATH: ..."); the command line adds its flag.
  const std::string where = "table file " + OutputPathShown(path);
  if (opt.deflate_level < 0 || opt.deflate_level > 9)
    throw InputError(where + ": deflate level must be 0..9, got " + std::to_string(opt.deflate_level));
  const Hdf5ErrorSilencer silence;
  AtomicOutput output(path, "table file");  // destroyed last: removes the temporary file on failure
  const TableFileWriter writer(where, opt);
  if (opt.deflate_level > 0 && H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0)
    writer.Fail("this HDF5 library has no deflate filter; write with deflate level 0");
  {
    Hdf5OutputFile file(output.temp_path(), where);  // first declared: closed after every object in it
    WriteTableContents(writer, file.get(), t);
    file.Close();  // every object is closed by now: flushes and releases the file
  }
  output.Commit();
}

Table ReadTableHdf5(const std::string& path, const TableSelection& sel, const ReadLimits& limits) {
  const Hdf5ErrorSilencer silence;
  const TableFileReader reader(path, limits);
  reader.CheckFormat();
  const TableAxes file_axes = reader.ReadAxes();
  const hsize_t nD0 = file_axes.nD0(), nTheta = file_axes.nTheta(), nAlpha = file_axes.nAlpha();

  Table t;
  // Typed attributes the solver needs.
  t.facet_length_nm = reader.ReadRootDouble("facet_length_nm");
  t.ambient_index = reader.ReadRootDouble("ambient_index");
  t.cutoff_deg = reader.ReadRootDouble("cutoff_deg");
  const std::vector<double> white = reader.ReadRootDoubles("white_xyz", 3);
  std::copy(white.begin(), white.end(), t.white_xyz);
  CheckSolverAttributes(reader, t);
  const double start_nm = reader.ReadRootDouble("wavelength_start_nm");
  const double step_nm = reader.ReadRootDouble("wavelength_step_nm");
  const double end_nm = reader.ReadRootDouble("wavelength_end_nm");
  try {
    t.grid = WavelengthGrid::Make(start_nm, step_nm, end_nm, path + ": wavelength attributes");
  } catch (const InputError& e) {
    throw InputError(std::string(e.what()) + "; " + kRegenerateHint);
  }
  const hsize_t nLambda = t.grid.size();

  // Selected sub-axes.
  const auto [d0_first, d0_last] = ResolveRange(reader, sel.d0_range, file_axes.nD0(), "D0");
  const auto [alpha_first, alpha_last] = ResolveRange(reader, sel.alpha_range, file_axes.nAlpha(), "alpha");
  t.axes.d0_nm.assign(file_axes.d0_nm.begin() + static_cast<std::ptrdiff_t>(d0_first),
                      file_axes.d0_nm.begin() + static_cast<std::ptrdiff_t>(d0_last));
  t.axes.theta_m_deg = file_axes.theta_m_deg;
  t.axes.roughness.assign(file_axes.roughness.begin() + static_cast<std::ptrdiff_t>(alpha_first),
                          file_axes.roughness.begin() + static_cast<std::ptrdiff_t>(alpha_last));
  const hsize_t sel_nD0 = d0_last - d0_first, sel_nAlpha = alpha_last - alpha_first;

  // Node arrays: colours [nD0][nθ][nα][3], masks [nD0][nθ][nα], each read as
  // one hyperslab; the reflectance [nD0][nθ][nλ]; the materials [nλ][3].
  // Every dataset is opened and checked first (PlanHyperslab), and what the
  // table will hold at once against the memory limit, before any is read.
  const std::string from_axes = "from the axes";
  const std::vector<hsize_t> colour_start = {d0_first, 0, alpha_first, 0};
  const std::vector<hsize_t> colour_count = {sel_nD0, nTheta, sel_nAlpha, 3};
  const std::vector<hsize_t> mask_start = {d0_first, 0, alpha_first};
  const std::vector<hsize_t> mask_count = {sel_nD0, nTheta, sel_nAlpha};
  struct Pending {
    std::string name;
    H5Id dataset;
    hid_t mem_type;
    std::vector<hsize_t> start, count;
  };
  std::vector<Pending> arrays;
  arrays.push_back({"/lab", reader.OpenChecked("/lab", H5T_FLOAT, {nD0, nTheta, nAlpha, 3}, from_axes),
                    H5T_NATIVE_FLOAT, colour_start, colour_count});
  if (sel.read_xyz)
    arrays.push_back({"/xyz", reader.OpenChecked("/xyz", H5T_FLOAT, {nD0, nTheta, nAlpha, 3}, from_axes),
                      H5T_NATIVE_FLOAT, colour_start, colour_count});
  arrays.push_back({"/valid", reader.OpenChecked("/valid", H5T_INTEGER, {nD0, nTheta, nAlpha}, from_axes),
                    H5T_NATIVE_UINT8, mask_start, mask_count});
  arrays.push_back({"/flags", reader.OpenChecked("/flags", H5T_INTEGER, {nD0, nTheta, nAlpha}, from_axes),
                    H5T_NATIVE_UINT8, mask_start, mask_count});
  if (sel.read_reflectance && reader.HasLink("/reflectance"))
    arrays.push_back({"/reflectance",
                      reader.OpenChecked("/reflectance", H5T_FLOAT, {nD0, nTheta, nLambda},
                                         "from the axes and the wavelength grid"),
                      H5T_NATIVE_FLOAT, {d0_first, 0, 0}, {sel_nD0, nTheta, nLambda}});
  std::vector<hsize_t> film_shape, substrate_shape;
  const H5Id film = reader.OpenMaterial("/materials/film", film_shape);
  const H5Id substrate = reader.OpenMaterial("/materials/substrate", substrate_shape);
  for (const hsize_t rows : {film_shape[0], substrate_shape[0]})
    if (rows != nLambda)
      reader.FailRegenerate("the materials hold " + std::to_string(rows) + " wavelengths, the wavelength attributes " +
                            std::to_string(nLambda));
  std::uint64_t held = 0, working = 0;  // the arrays, and the largest working buffers of one read
  for (const Pending& a : arrays) {
    const CheckedRead plan = reader.PlanHyperslab(a.dataset.get(), a.name, a.mem_type, a.start, a.count);
    held = SaturatingAdd(held, plan.box_bytes);
    working = std::max(working, plan.working_bytes);
  }
  for (const auto& [dataset, name, shape] : {std::tuple<hid_t, const char*, const std::vector<hsize_t>*>{
                                                 film.get(), "/materials/film", &film_shape},
                                             {substrate.get(), "/materials/substrate", &substrate_shape}}) {
    // The rows, then the material's three columns.
    const CheckedRead plan = reader.PlanHyperslab(dataset, name, H5T_NATIVE_DOUBLE, {0, 0}, *shape);
    held = SaturatingAdd(held, SaturatingMul(2, plan.box_bytes));
    working = std::max(working, plan.working_bytes);
  }
  reader.RequireWithinLimit(SaturatingAdd(held, working),
                            "the table claims " + std::to_string(sel_nD0) + " x " + std::to_string(nTheta) + " x " +
                                std::to_string(sel_nAlpha) + " nodes");

  // Read in the order planned; `read` counts the bytes of the arrays held so far.
  std::uint64_t read = 0;
  std::size_t next = 0;
  const auto read_next = [&](auto& out) {
    using T = typename std::decay_t<decltype(out)>::value_type;
    const Pending& a = arrays[next++];
    out = reader.ReadHyperslab<T>(a.dataset.get(), a.name, a.mem_type, a.start, a.count, read);
    read = SaturatingAdd(read, SaturatingMul(out.size(), sizeof(T)));
  };
  read_next(t.lab);
  if (sel.read_xyz) read_next(t.xyz);
  read_next(t.valid);
  read_next(t.flags);
  if (next < arrays.size()) read_next(t.reflectance);

  CheckNodeArrays(reader, t);
  t.film = reader.ReadMaterial(film.get(), "/materials/film", film_shape, read);
  read = SaturatingAdd(read, 2 * 3 * sizeof(double) * t.film.wavelength_nm.size());  // its rows and columns
  t.substrate = reader.ReadMaterial(substrate.get(), "/materials/substrate", substrate_shape, read);
  reader.ReadProvenance(t);
  return t;
}

TableAxes ReadTableAxes(const std::string& path, const ReadLimits& limits) {
  const Hdf5ErrorSilencer silence;
  const TableFileReader reader(path, limits);
  reader.CheckFormat();
  return reader.ReadAxes();
}

}  // namespace filmcolor
