#include "common/io/truth_io.h"

#include <algorithm>
#include <filesystem>

#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/io/hdf5_util.h"

namespace filmcolor {
namespace {

// Reading: every failure names the file.
class TruthReader {
 public:
  explicit TruthReader(std::string path) : path_(std::move(path)) {
    if (const std::string problem = InputFileProblem(path_); !problem.empty())
      Fail(problem + ", expected a truth.h5 file");
    if (H5Fis_hdf5(path_.c_str()) <= 0) {
      TakeHdf5ErrorDetail();
      Fail("not an HDF5 file");
    }
    file_ = H5Id(H5Fopen(path_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!file_.valid()) FailHdf5("cannot open the file");
  }
  [[noreturn]] void Fail(const std::string& what) const { throw InputError(path_ + ": " + what); }
  [[noreturn]] void FailHdf5(const std::string& what) const {
    const std::string detail = TakeHdf5ErrorDetail();
    Fail(what + (detail.empty() ? "" : " (" + detail + ")"));
  }
  hid_t file() const { return file_.get(); }
  bool Has(const std::string& name) const { return H5Lexists(file_.get(), name.c_str(), H5P_DEFAULT) > 0; }

  template <typename T>
  std::vector<T> Read(const std::string& name, hid_t mem_type, const std::vector<hsize_t>& expected) const {
    if (H5Lexists(file_.get(), name.c_str(), H5P_DEFAULT) <= 0) {
      TakeHdf5ErrorDetail();
      Fail("missing dataset `" + name + "`; regenerate it with `lutgen scene`");
    }
    const H5Id ds(H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), H5Dclose);
    if (!ds.valid()) FailHdf5("`" + name + "` is not a dataset");
    const H5Id space(H5Dget_space(ds.get()), H5Sclose);
    const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
    std::vector<hsize_t> dims(static_cast<std::size_t>(std::max(rank, 0)));
    if (rank < 0 || (rank > 0 && H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr) < 0))
      FailHdf5("cannot read the shape of `" + name + "`");
    if (dims != expected) {
      std::string found, want;
      for (hsize_t d : dims) found += (found.empty() ? "" : " x ") + std::to_string(d);
      for (hsize_t d : expected) want += (want.empty() ? "" : " x ") + std::to_string(d);
      Fail("dataset `" + name + "` has shape [" + found + "], expected [" + want + "]");
    }
    hsize_t count = 1;
    for (hsize_t d : dims) count *= d;
    std::vector<T> values(static_cast<std::size_t>(count));
    if (count > 0 && H5Dread(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0)
      FailHdf5("cannot read `" + name + "`");
    return values;
  }

  void ReadRootAttributes(SceneTruth& t) const {
    std::vector<std::string> names;
    const auto collect = [](hid_t, const char* name, const H5A_info_t*, void* client) -> herr_t {
      static_cast<std::vector<std::string>*>(client)->push_back(name);
      return 0;
    };
    if (H5Aiterate2(file_.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names) < 0)
      FailHdf5("cannot list the root attributes");
    for (const std::string& name : names) {
      const H5Id attr(H5Aopen(file_.get(), name.c_str(), H5P_DEFAULT), H5Aclose);
      const H5Id type(attr.valid() ? H5Aget_type(attr.get()) : H5I_INVALID_HID, H5Tclose);
      const H5Id space(attr.valid() ? H5Aget_space(attr.get()) : H5I_INVALID_HID, H5Sclose);
      if (!attr.valid() || !type.valid() || !space.valid()) FailHdf5("cannot read root attribute `" + name + "`");
      if (H5Sget_simple_extent_npoints(space.get()) != 1) continue;
      const H5T_class_t type_class = H5Tget_class(type.get());
      if (type_class == H5T_STRING) {
        if (H5Tis_variable_str(type.get()) > 0) {
          char* text = nullptr;
          if (H5Aread(attr.get(), type.get(), &text) < 0) FailHdf5("cannot read root attribute `" + name + "`");
          t.text_attrs[name] = text ? text : "";
          H5free_memory(text);
        } else {
          std::vector<char> buffer(H5Tget_size(type.get()) + 1, '\0');
          if (H5Aread(attr.get(), type.get(), buffer.data()) < 0) FailHdf5("cannot read root attribute `" + name + "`");
          t.text_attrs[name] = buffer.data();
        }
      } else if (type_class == H5T_FLOAT || type_class == H5T_INTEGER) {
        double value = 0;
        if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &value) < 0) FailHdf5("cannot read root attribute `" + name + "`");
        t.number_attrs[name] = value;
        if (name == "seed" && type_class == H5T_INTEGER &&
            H5Aread(attr.get(), H5T_NATIVE_UINT64, &t.seed) < 0)
          FailHdf5("cannot read root attribute `seed`");
      }
    }
  }

 private:
  std::string path_;
  H5Id file_;
};

}  // namespace

SceneTruth ReadSceneTruthHdf5(const std::string& path) {
  const Hdf5ErrorSilencer silence;
  const TruthReader r(path);
  SceneTruth t;
  r.ReadRootAttributes(t);
  const auto format = t.text_attrs.find("format");
  if (format == t.text_attrs.end() || format->second != kTruthFormatName)
    r.Fail(std::string("not a scene truth file (format is '") +
           (format == t.text_attrs.end() ? "" : format->second) + "', expected '" + kTruthFormatName + "')");
  if (t.number_attrs["format_version"] > kTruthFormatVersion)
    r.Fail("written by a newer filmcolor (format_version " + std::to_string(t.number_attrs["format_version"]) +
           "); upgrade or regenerate it with this version's `lutgen scene`");
  if (!t.number_attrs.count("width") || !t.number_attrs.count("height"))
    r.Fail("missing root attribute `width` or `height`");
  t.width = static_cast<int>(t.number_attrs["width"]);
  t.height = static_cast<int>(t.number_attrs["height"]);
  const std::vector<hsize_t> dims = {static_cast<hsize_t>(t.height), static_cast<hsize_t>(t.width)};
  t.theta_m_deg = r.Read<float>("theta_m_deg", H5T_NATIVE_FLOAT, dims);
  t.thickness_nm = r.Read<float>("thickness_nm", H5T_NATIVE_FLOAT, dims);
  t.grain_id = r.Read<std::int32_t>("grain_id", H5T_NATIVE_INT32, dims);
  t.mask = r.Read<std::uint8_t>("mask", H5T_NATIVE_UINT8, dims);
  t.macro_height_um = r.Read<float>("macro_height_um", H5T_NATIVE_FLOAT, dims);
  t.macro_tilt_deg = r.Read<float>("macro_tilt_deg", H5T_NATIVE_FLOAT, dims);
  const std::vector<hsize_t> grains = {static_cast<hsize_t>(t.number_attrs.count("grains") ? t.number_attrs["grains"] : 0)};
  t.grain_theta_m_deg = r.Read<float>("grain_theta_m_deg", H5T_NATIVE_FLOAT, grains);
  t.grain_thickness_nm = r.Read<float>("grain_thickness_nm", H5T_NATIVE_FLOAT, grains);
  if (r.Has("xyz_model")) t.xyz_model = r.Read<float>("xyz_model", H5T_NATIVE_FLOAT, {dims[0], dims[1], 3});
  return t;
}

}  // namespace filmcolor
