// Writing and reading the files of a synthetic scene (see scene_io.h).
#include "lutgen/scene_io.h"

#include <algorithm>
#include <filesystem>
#include <functional>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/io/hdf5_util.h"
#include "common/io/hdf5_writer.h"
#include "common/io/image_io.h"

namespace filmcolor {
namespace {

constexpr const char* kTruthFormatName = "filmcolor-scene-truth";
constexpr double kTruthFormatVersion = 1;

// Reading: every failure names the file.
class TruthReader {
 public:
  explicit TruthReader(std::string path) : path_(std::move(path)) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status status = fs::status(path_, ec);
    if (!fs::exists(status)) Fail("the file does not exist");
    if (fs::is_directory(status)) Fail("is a folder, expected a truth.h5 file");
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

SceneFilePaths SceneFiles(const std::string& dir) {
  const std::filesystem::path d(dir);
  return {(d / "image.png").string(), (d / "height.tiff").string(), (d / "truth.h5").string()};
}

void WriteSceneFiles(const Scene& scene, const SceneOptions& o, const SceneProvenance& provenance,
                     const std::string& dir, const std::string& option) {
  std::error_code ec;
  if (dir.empty()) throw InputError(option + ": an output folder is required");
  if (!std::filesystem::is_directory(dir, ec))
    throw InputError(option + ": the output folder '" + dir + "' does not exist");
  const SceneFilePaths files = SceneFiles(dir);
  WriteRgbPng(files.image, scene.image, option);
  WriteFloatTiff(files.height, scene.width, scene.height, scene.height_um, option);
  WriteSceneTruthHdf5(scene, o, provenance, files.truth, option);
}

void WriteSceneTruthHdf5(const Scene& s, const SceneOptions& o, const SceneProvenance& provenance,
                         const std::string& path, const std::string& option) {
  const std::size_t n = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height);
  FILMCOLOR_CHECK_EQ(s.theta_m_deg.size(), n);
  FILMCOLOR_CHECK_EQ(s.thickness_nm.size(), n);
  FILMCOLOR_CHECK_EQ(s.grain_id.size(), n);
  FILMCOLOR_CHECK_EQ(s.mask.size(), n);
  FILMCOLOR_CHECK_EQ(s.macro_height_um.size(), n);
  FILMCOLOR_CHECK_EQ(s.macro_tilt_deg.size(), n);
  FILMCOLOR_CHECK_EQ(s.grain_theta_m_deg.size(), s.grain_thickness_nm.size());
  const Hdf5ErrorSilencer silence;
  AtomicOutput out(path, option);
  const Hdf5Writer w(option + " " + path);
  {
    H5Id file = w.Check(H5Fcreate(out.temp_path().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose,
                        "the file");
    const hid_t f = file.get();
    const std::vector<hsize_t> dims = {static_cast<hsize_t>(s.height), static_cast<hsize_t>(s.width)};
    const std::vector<hsize_t> grain_dims = {static_cast<hsize_t>(s.grain_theta_m_deg.size())};
    w.Write(f, "theta_m_deg", dims, s.theta_m_deg);
    w.Write(f, "thickness_nm", dims, s.thickness_nm);
    w.Write(f, "grain_id", dims, s.grain_id);
    w.Write(f, "mask", dims, s.mask);
    w.Write(f, "macro_height_um", dims, s.macro_height_um);
    w.Write(f, "macro_tilt_deg", dims, s.macro_tilt_deg);
    if (!s.xyz_model.empty())
      w.Write(f, "xyz_model", {dims[0], dims[1], 3}, s.xyz_model);
    w.Write(f, "grain_theta_m_deg", grain_dims, s.grain_theta_m_deg);
    w.Write(f, "grain_thickness_nm", grain_dims, s.grain_thickness_nm);

    w.Attr(f, "format", kTruthFormatName);
    w.Attr(f, "format_version", kTruthFormatVersion);
    w.Attr(f, "mask_codes", "0 valid, 1 shadow, 2 saturated (as invert's result.h5)");
    w.Attr(f, "model", SceneModelName(o.model));
    w.Attr(f, "tilt_distribution", TiltDistributionName(o.tilt_distribution));
    w.AttrInt(f, "width", o.width);
    w.AttrInt(f, "height", o.height);
    w.AttrInt(f, "bits", o.bits);
    w.AttrU64(f, "seed", o.seed);
    w.AttrInt(f, "shadows", o.shadows ? 1 : 0);
    const std::vector<std::pair<const char*, double>> numbers = {
        {"d0_nm", o.d0_nm},
        {"roughness", o.roughness},
        {"gain", o.gain},
        {"noise_dn", o.noise_dn},
        {"pixel_size_nm", o.pixel_size_nm},
        {"correlation_length_px", o.correlation_length_px},
        {"slope_fraction", o.slope_fraction},
        {"slope_tilt_deg", o.slope_tilt_deg},
        {"slope_tilt_sd_deg", o.slope_tilt_sd_deg},
        {"terrace_tilt_deg", o.terrace_tilt_deg},
        {"pit_fraction", o.pit_fraction},
        {"pit_radius_px", o.pit_radius_px},
        {"pit_tilt_deg", o.pit_tilt_deg},
        {"pit_tilt_sd_deg", o.pit_tilt_sd_deg},
        {"height_step_um", o.height_step_um},
        {"grain_size_px", o.grain_size_px},
        {"tilt_centre_weight", o.tilt_centre_weight},
        {"tilt_centre_sd_deg", o.tilt_centre_sd_deg},
        {"tilt_side_mean_deg", o.tilt_side_mean_deg},
        {"tilt_side_sd_deg", o.tilt_side_sd_deg},
        {"tilt_positive_fraction", o.tilt_positive_fraction},
        {"tilt_uniform_max_deg", o.tilt_uniform_max_deg},
        {"cutoff_margin_deg", o.cutoff_margin_deg},
        {"thickness_sd_nm", o.thickness_sd_nm},
        {"pixel_tilt_jitter_deg", o.pixel_tilt_jitter_deg},
        {"shadow_tilt_deg", o.shadow_tilt_deg},
        {"shadow_factor", o.shadow_factor},
        {"saturate_fraction", o.saturate_fraction},
        {"saturate_level", o.saturate_level},
        {"escape_cutoff_deg", s.stats.escape_cutoff_deg},
        {"grain_tilt_max_deg", s.stats.grain_tilt_max_deg},
        {"tilt_uniform_half_width_deg", s.stats.tilt_uniform_half_width_deg},
        {"grains", static_cast<double>(s.stats.grains)},
        {"sloped_regions", static_cast<double>(s.stats.sloped_regions)},
        {"pits", static_cast<double>(s.stats.pits)},
        {"shadow_pixels", static_cast<double>(s.stats.shadow_pixels)},
        {"saturated_pixels", static_cast<double>(s.stats.saturated_pixels)},
        {"spectra", static_cast<double>(s.stats.spectra)},
    };
    for (const auto& [name, value] : numbers) w.Attr(f, name, value);
    for (const auto& [name, value] : provenance.text) w.Attr(f, name, value);
    for (const auto& [name, value] : provenance.number) w.Attr(f, name, value);
    if (file.Close() < 0) w.Fail("the file (close)");
  }
  out.Commit();
}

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
  return t;
}

}  // namespace filmcolor
