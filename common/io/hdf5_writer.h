// Writing HDF5 result-type files (invert's result.h5, lutgen scene's
// truth.h5): every failure is an InputError naming the file and the step.
// Include only from .cpp files that link HDF5 (filmcolor_hdf5).
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "common/core/errors.h"
#include "common/io/hdf5_chunks.h"
#include "common/io/hdf5_util.h"

namespace filmcolor {

// `where` names the destination in messages ("output DIR/result.h5").
// HDF5 file and memory types of the element types the writers store.
template <typename T> hid_t FileType();
template <typename T> hid_t MemType();
template <> inline hid_t FileType<float>() { return H5T_IEEE_F32LE; }
template <> inline hid_t MemType<float>() { return H5T_NATIVE_FLOAT; }
template <> inline hid_t FileType<double>() { return H5T_IEEE_F64LE; }
template <> inline hid_t MemType<double>() { return H5T_NATIVE_DOUBLE; }
template <> inline hid_t FileType<std::uint8_t>() { return H5T_STD_U8LE; }
template <> inline hid_t MemType<std::uint8_t>() { return H5T_NATIVE_UINT8; }
template <> inline hid_t FileType<std::int32_t>() { return H5T_STD_I32LE; }
template <> inline hid_t MemType<std::int32_t>() { return H5T_NATIVE_INT32; }
template <> inline hid_t FileType<std::int64_t>() { return H5T_STD_I64LE; }
template <> inline hid_t MemType<std::int64_t>() { return H5T_NATIVE_INT64; }
template <> inline hid_t FileType<std::uint64_t>() { return H5T_STD_U64LE; }
template <> inline hid_t MemType<std::uint64_t>() { return H5T_NATIVE_UINT64; }

class Hdf5Writer {
 public:
  explicit Hdf5Writer(std::string where) : where_(std::move(where)) {}
  [[noreturn]] void Fail(const std::string& step) const {
    const std::string detail = TakeHdf5ErrorDetail();
    throw InputError(where_ + ": cannot write " + step + (detail.empty() ? "" : " (" + detail + ")"));
  }
  H5Id Check(hid_t id, H5Id::Closer closer, const std::string& step) const {
    if (id < 0) Fail(step);
    return H5Id(id, closer);
  }
  // The same for a vector whose element type names the HDF5 types
  // (little-endian file types): Write(file, name, dims, values).
  template <typename T>
  void Write(hid_t file, const std::string& name, const std::vector<hsize_t>& dims, const std::vector<T>& values) const {
    Dataset(file, name, FileType<T>(), MemType<T>(), sizeof(T), dims, values.data());
  }
  // A 1-, 2- or 3-D dataset in row-block chunks of ~256 KiB, shuffled and
  // deflated on all threads (common/io/hdf5_chunks.h).  No object time
  // stamps (bit-identical reruns).
  void Dataset(hid_t file, const std::string& name, hid_t file_type, hid_t mem_type, std::size_t element_size,
               const std::vector<hsize_t>& dims, const void* data) const {
    const H5Id space = Check(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose, name);
    hsize_t elements = 1;
    for (hsize_t d : dims) elements *= d;
    const auto fail = [&](const std::string& step) { Fail(name + ", " + step); };
    H5Id dcpl;
    std::vector<hsize_t> chunk = dims;
    if (elements > 0) {
      const hsize_t row = dims.back() * element_size;
      if (dims.size() == 2) chunk[0] = std::clamp<hsize_t>(262144 / std::max<hsize_t>(1, row), 1, dims[0]);
      if (dims.size() == 1) chunk[0] = std::min<hsize_t>(dims[0], 65536);
      if (dims.size() == 3)  // row blocks of [rows][width][channels]
        chunk[0] = std::clamp<hsize_t>(262144 / std::max<hsize_t>(1, dims[1] * dims[2] * element_size), 1, dims[0]);
      dcpl = ChunkedDatasetProperties(chunk, filters_, fail);
    } else {
      dcpl = Check(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, name);
      if (H5Pset_obj_track_times(dcpl.get(), false) < 0) Fail(name);
    }
    const H5Id ds = Check(
        H5Dcreate2(file, name.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT), H5Dclose, name);
    if (elements > 0) WriteChunksParallel(ds.get(), mem_type, dims, chunk, data, filters_, fail);
  }
  void Attr(hid_t obj, const std::string& name, double v) const { Scalar(obj, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &v); }
  void AttrInt(hid_t obj, const std::string& name, long long v) const {
    Scalar(obj, name, H5T_STD_I64LE, H5T_NATIVE_LLONG, &v);
  }
  void AttrU64(hid_t obj, const std::string& name, std::uint64_t v) const {
    Scalar(obj, name, H5T_STD_U64LE, H5T_NATIVE_UINT64, &v);
  }
  void Attr(hid_t obj, const std::string& name, const std::string& v) const {
    const H5Id type = Check(H5Tcopy(H5T_C_S1), H5Tclose, name);
    if (H5Tset_size(type.get(), H5T_VARIABLE) < 0 || H5Tset_cset(type.get(), H5T_CSET_UTF8) < 0) Fail(name);
    const H5Id space = Check(H5Screate(H5S_SCALAR), H5Sclose, name);
    const H5Id a = Check(H5Acreate2(obj, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
                         H5Aclose, name);
    const char* p = v.c_str();
    if (H5Awrite(a.get(), type.get(), &p) < 0) Fail(name);
  }

 private:
  void Scalar(hid_t obj, const std::string& name, hid_t file_type, hid_t mem_type, const void* v) const {
    const H5Id space = Check(H5Screate(H5S_SCALAR), H5Sclose, name);
    const H5Id a =
        Check(H5Acreate2(obj, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose, name);
    if (H5Awrite(a.get(), mem_type, v) < 0) Fail(name);
  }
  std::string where_;
  ChunkFilters filters_;  // shuffle + deflate 1
};


}  // namespace filmcolor
