#include "invert/truth_compare.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/colour/ciede2000.h"
#include "common/core/errors.h"
#include "common/io/hdf5_util.h"
#include "invert/camera.h"
#include "invert/inversion.h"

namespace filmcolor {
namespace {

// Reads a numeric dataset as float with its dimensions; false when absent.
bool ReadFloatDataset(hid_t file, const std::string& name, std::vector<float>& out, std::vector<hsize_t>& dims) {
  if (H5Lexists(file, name.c_str(), H5P_DEFAULT) <= 0) return false;
  const H5Id ds(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!ds.valid()) return false;
  const H5Id space(H5Dget_space(ds.get()), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank <= 0) return false;
  dims.assign(static_cast<std::size_t>(rank), 0);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  std::size_t n = 1;
  for (hsize_t d : dims) n *= static_cast<std::size_t>(d);
  out.resize(n);
  return H5Dread(ds.get(), H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) >= 0;
}

double ReadDoubleAttribute(hid_t file, const char* name, const std::string& path) {
  if (H5Aexists(file, name) <= 0) throw InputError(path + ": missing attribute `" + std::string(name) + "`");
  const H5Id a(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
  double v = 0;
  if (!a.valid() || H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v) < 0)
    throw InputError(path + ": cannot read attribute `" + std::string(name) + "`");
  return v;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

TruthComparison CompareWithTruth(const std::string& truth_path, int full_width, int full_height,
                                 const RgbImage& image, const InversionResult& result, const Vec3& white) {
  const Hdf5ErrorSilencer silence;
  const H5Id file(H5Fopen(truth_path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) throw InputError("--truth " + truth_path + ": cannot open as HDF5 (expected lutgen scene's truth.h5)");
  std::vector<float> theta, thickness, mask, xyz;
  std::vector<hsize_t> dims, xyz_dims;
  const std::vector<hsize_t> expected = {static_cast<hsize_t>(full_height), static_cast<hsize_t>(full_width)};
  for (const auto& [name, target] : {std::pair<const char*, std::vector<float>*>{"theta_m_deg", &theta},
                                     {"thickness_nm", &thickness},
                                     {"mask", &mask}}) {
    if (!ReadFloatDataset(file.get(), name, *target, dims))
      throw InputError("--truth " + truth_path + ": missing dataset `" + name + "`");
    if (dims != expected)
      throw InputError("--truth " + truth_path + ": `" + name + "` is " + std::to_string(dims.size() > 1 ? dims[1] : 0) +
                       " x " + std::to_string(dims.empty() ? 0 : dims[0]) + ", expected the image's " +
                       std::to_string(full_width) + " x " + std::to_string(full_height));
  }
  const bool has_xyz = ReadFloatDataset(file.get(), "xyz_model", xyz, xyz_dims) && xyz_dims.size() == 3 &&
                       xyz_dims[0] == expected[0] && xyz_dims[1] == expected[1] && xyz_dims[2] == 3;
  const double truth_gain = ReadDoubleAttribute(file.get(), "gain", "--truth " + truth_path);

  TruthComparison c;
  std::vector<double> theta_err, d_err;
  double floor_sum = 0, abs_sq = 0, unamb_theta_sq = 0, unamb_d_sq = 0;
  for (int y = 0; y < result.height; ++y)
    for (int x = 0; x < result.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * result.width + x;
      const std::size_t t = static_cast<std::size_t>(y + result.region.y) * full_width + (x + result.region.x);
      if (!HasAnswer(result.mask[i]) || mask[t] != 0) continue;
      theta_err.push_back(std::abs(static_cast<double>(result.theta_m_deg[i]) - theta[t]));
      d_err.push_back(std::abs(static_cast<double>(result.thickness_nm[i]) - thickness[t]));
      const double abs_err = std::abs(std::abs(static_cast<double>(result.theta_m_deg[i])) - std::abs(theta[t]));
      abs_sq += abs_err * abs_err;
      if (result.mask[i] == kMaskValid) {
        ++c.unambiguous_pixels;
        unamb_theta_sq += theta_err.back() * theta_err.back();
        unamb_d_sq += d_err.back() * d_err.back();
      }
      if (has_xyz) {
        const Vec3 truth_lab = XyzToLab({xyz[t * 3], xyz[t * 3 + 1], xyz[t * 3 + 2]}, white);
        const Vec3 pixel_lab = XyzImageToLab(
            PixelToXyzImage(image.rgb[i * 3], image.rgb[i * 3 + 1], image.rgb[i * 3 + 2], image.max_code()),
            truth_gain, white);
        floor_sum += DeltaE2000(truth_lab, pixel_lab);
      }
    }
  c.compared_pixels = theta_err.size();
  if (c.compared_pixels == 0) throw InputError("--truth " + truth_path + ": no pixel is valid in both the result and the truth");
  double st = 0, sd = 0;
  for (std::size_t k = 0; k < theta_err.size(); ++k) {
    st += theta_err[k] * theta_err[k];
    sd += d_err[k] * d_err[k];
    c.theta_max_deg = std::max(c.theta_max_deg, theta_err[k]);
  }
  const double n = static_cast<double>(c.compared_pixels);
  c.theta_rms_deg = std::sqrt(st / n);
  c.d_rms_nm = std::sqrt(sd / n);
  c.abs_theta_rms_deg = std::sqrt(abs_sq / n);
  if (c.unambiguous_pixels) {
    c.theta_rms_unambiguous_deg = std::sqrt(unamb_theta_sq / static_cast<double>(c.unambiguous_pixels));
    c.d_rms_unambiguous_nm = std::sqrt(unamb_d_sq / static_cast<double>(c.unambiguous_pixels));
  }
  c.theta_p95_deg = Percentile(theta_err, 0.95);
  c.d_p95_nm = Percentile(d_err, 0.95);
  c.noise_floor_de00 = has_xyz ? floor_sum / n : std::numeric_limits<double>::quiet_NaN();
  return c;
}

}  // namespace filmcolor
