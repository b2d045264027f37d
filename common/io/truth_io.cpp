#include "common/io/truth_io.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "common/core/errors.h"
#include "common/core/input_file.h"
#include "common/core/text.h"
#include "common/io/hdf5_chunks.h"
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

  // Opens dataset `name`, checks its shape against `expected` and checks it
  // for reading (common/io/hdf5_chunks.h, PlanCheckedRead: no filter but
  // shuffle and deflate, every chunk written, contiguous data inside the
  // file); `plan` says what reading it holds.
  H5Id Open(const std::string& name, hid_t mem_type, const std::vector<hsize_t>& expected, CheckedRead& plan) const {
    if (H5Lexists(file_.get(), name.c_str(), H5P_DEFAULT) <= 0) {
      TakeHdf5ErrorDetail();
      Fail("missing dataset `" + name + "`; regenerate it with `lutgen scene`");
    }
    H5Id ds(H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), H5Dclose);
    if (!ds.valid()) FailHdf5("`" + name + "` is not a dataset");
    const H5Id type(H5Dget_type(ds.get()), H5Tclose);
    const H5T_class_t type_class = type.valid() ? H5Tget_class(type.get()) : H5T_NO_CLASS;
    if (type_class != H5T_INTEGER && type_class != H5T_FLOAT)
      Fail("dataset `" + name + "` is not numeric; regenerate it with `lutgen scene`");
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
    plan = PlanCheckedRead(ds.get(), mem_type, std::vector<hsize_t>(dims.size(), 0), dims, DatasetFailure(name));
    return ds;
  }

  // Reads all of a dataset Open checked.
  template <typename T>
  std::vector<T> Read(hid_t ds, const std::string& name, hid_t mem_type, const std::vector<hsize_t>& dims) const {
    std::size_t count = 1;
    for (hsize_t d : dims) count *= static_cast<std::size_t>(d);
    std::vector<T> values(count);
    if (count > 0)
      ReadCheckedBox(ds, mem_type, std::vector<hsize_t>(dims.size(), 0), dims, values.data(), DatasetFailure(name));
    return values;
  }

  std::function<void(const std::string&)> DatasetFailure(const std::string& name) const {
    return [this, name](const std::string& detail) {
      Fail("dataset `" + name + "`: " + detail + "; regenerate it with `lutgen scene`");
    };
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

SceneTruth ReadSceneTruthHdf5(const std::string& path, const ReadLimits& limits) {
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
  // Sizes from the attributes: whole numbers in range before any cast.
  const auto count_attribute = [&](const char* name, double lo, double hi) {
    const double v = t.number_attrs.count(name) ? t.number_attrs[name] : 0;
    if (!(v >= lo && v <= hi && std::floor(v) == v))
      r.Fail(std::string("root attribute `") + name + "` is " + FormatNumber(v, 6) +
             ", expected a whole number within " + FormatNumber(lo, 16) + " .. " + FormatNumber(hi, 16) +
             "; regenerate it with `lutgen scene`");
    return static_cast<hsize_t>(v);
  };
  const double int_max = std::numeric_limits<int>::max();
  const hsize_t width = count_attribute("width", 1, int_max), height = count_attribute("height", 1, int_max);
  t.width = static_cast<int>(width);
  t.height = static_cast<int>(height);
  const std::vector<hsize_t> dims = {height, width};
  const std::vector<hsize_t> grains = {count_attribute("grains", 0, 9007199254740992.0)};  // 2^53
  // Every dataset is opened and checked, then what they hold together against
  // the memory limit, before any is read.
  struct Pending {
    const char* name;
    hid_t mem_type;
    std::vector<hsize_t> dims;
    H5Id ds;
    CheckedRead plan;
  };
  std::vector<Pending> sets;
  const auto add = [&](const char* name, hid_t mem_type, const std::vector<hsize_t>& shape) {
    sets.push_back(Pending{name, mem_type, shape, H5Id(), CheckedRead()});
  };
  add("theta_m_deg", H5T_NATIVE_FLOAT, dims);
  add("thickness_nm", H5T_NATIVE_FLOAT, dims);
  add("grain_id", H5T_NATIVE_INT32, dims);
  add("mask", H5T_NATIVE_UINT8, dims);
  add("macro_height_um", H5T_NATIVE_FLOAT, dims);
  add("macro_tilt_deg", H5T_NATIVE_FLOAT, dims);
  add("grain_theta_m_deg", H5T_NATIVE_FLOAT, grains);
  add("grain_thickness_nm", H5T_NATIVE_FLOAT, grains);
  if (r.Has("xyz_model")) add("xyz_model", H5T_NATIVE_FLOAT, {dims[0], dims[1], 3});
  // Optional maps of the mixing departures and a turned specimen, by name.
  const std::size_t optional_from = sets.size();
  if (r.Has("mixed")) add("mixed", H5T_NATIVE_UINT8, dims);
  if (r.Has("specimen_theta_m_deg")) add("specimen_theta_m_deg", H5T_NATIVE_FLOAT, dims);
  std::uint64_t held = 0, working = 0;
  for (Pending& p : sets) {
    p.ds = r.Open(p.name, p.mem_type, p.dims, p.plan);
    held = SaturatingAdd(held, p.plan.box_bytes);
    working = std::max(working, p.plan.working_bytes);
  }
  if (!limits.Allows(SaturatingAdd(held, working)))
    r.Fail("the truth claims " + std::to_string(width) + " x " + std::to_string(height) + " pixels and " +
           std::to_string(grains[0]) + " grains" + limits.OverLimitText(SaturatingAdd(held, working)));
  t.theta_m_deg = r.Read<float>(sets[0].ds.get(), sets[0].name, sets[0].mem_type, sets[0].dims);
  t.thickness_nm = r.Read<float>(sets[1].ds.get(), sets[1].name, sets[1].mem_type, sets[1].dims);
  t.grain_id = r.Read<std::int32_t>(sets[2].ds.get(), sets[2].name, sets[2].mem_type, sets[2].dims);
  t.mask = r.Read<std::uint8_t>(sets[3].ds.get(), sets[3].name, sets[3].mem_type, sets[3].dims);
  t.macro_height_um = r.Read<float>(sets[4].ds.get(), sets[4].name, sets[4].mem_type, sets[4].dims);
  t.macro_tilt_deg = r.Read<float>(sets[5].ds.get(), sets[5].name, sets[5].mem_type, sets[5].dims);
  t.grain_theta_m_deg = r.Read<float>(sets[6].ds.get(), sets[6].name, sets[6].mem_type, sets[6].dims);
  t.grain_thickness_nm = r.Read<float>(sets[7].ds.get(), sets[7].name, sets[7].mem_type, sets[7].dims);
  if (r.Has("xyz_model")) t.xyz_model = r.Read<float>(sets[8].ds.get(), sets[8].name, sets[8].mem_type, sets[8].dims);
  for (std::size_t k = optional_from; k < sets.size(); ++k) {
    const Pending& p = sets[k];
    if (std::string(p.name) == "mixed")
      t.mixed = r.Read<std::uint8_t>(p.ds.get(), p.name, p.mem_type, p.dims);
    else
      t.specimen_theta_m_deg = r.Read<float>(p.ds.get(), p.name, p.mem_type, p.dims);
  }
  return t;
}

}  // namespace filmcolor
