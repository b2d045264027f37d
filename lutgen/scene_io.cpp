// Writing and reading the files of a synthetic scene (see scene_io.h).
#include "lutgen/scene_io.h"

#include <algorithm>
#include <filesystem>
#include <functional>

#include "common/core/atomic_file.h"
#include "common/core/errors.h"
#include "common/io/hdf5_output_file.h"
#include "common/io/hdf5_util.h"
#include "common/io/hdf5_writer.h"
#include "common/io/image_io.h"
#include "common/io/run_manifest.h"
#include "common/io/truth_io.h"

namespace filmcolor {

SceneFilePaths SceneFiles(const std::string& dir) {
  const std::filesystem::path d(dir);
  return {(d / "image.png").string(), (d / "height.tiff").string(), (d / "truth.h5").string(),
          (d / "flat.png").string(), (d / "dark.png").string()};
}

void WriteSceneFiles(const Scene& scene, const SceneOptions& o, const SceneProvenance& provenance,
                     const std::string& dir, const std::string& option, const std::string& run_id) {
  if (dir.empty()) throw InputError(option + ": an output folder is required");
  OutputFolderGuard folder(dir, option);
  StagedOutputs staged;  // the three files appear together or not at all
  const SceneFilePaths files = SceneFiles(dir);
  WriteRgbPng(staged.Stage(files.image, option), scene.image, option);
  WriteFloatTiff(staged.Stage(files.height, option), scene.width, scene.height, scene.height_um, option);
  if (scene.flat_frame.width > 0) WriteRgbPng(staged.Stage(files.flat, option), scene.flat_frame, option);
  if (scene.dark_frame.width > 0) WriteRgbPng(staged.Stage(files.dark, option), scene.dark_frame, option);
  WriteSceneTruthHdf5(scene, o, provenance, staged.Stage(files.truth, option), option);
  // One unit for readers (common/io/run_manifest.h): the earlier manifest
  // withdrawn before the renames, this run's written after them.
  if (!run_id.empty()) WithdrawRunManifest(dir);
  // A flat and dark of an earlier scene in the folder would not match this one.
  std::vector<std::string> stale;
  if (scene.flat_frame.width == 0) stale.push_back(files.flat);
  if (scene.dark_frame.width == 0) stale.push_back(files.dark);
  staged.CommitAll(stale);
  if (!run_id.empty()) WriteRunManifest(dir, run_id, "lutgen scene", staged.committed());
  folder.Keep();
}

namespace {

// Step 7's options, the mixed-pixel bits and a turned specimen's θs
// (lutgen/scene_mixing.h); the maps only when the departure is on.
void WriteMixingTruth(const Hdf5Writer& w, hid_t f, const Scene& s, const SceneOptions& o) {
  const std::vector<hsize_t> dims = {static_cast<hsize_t>(s.height), static_cast<hsize_t>(s.width)};
  if (!s.mixed.empty()) w.Write(f, "mixed", dims, s.mixed);
  if (!s.specimen_theta_m_deg.empty()) w.Write(f, "specimen_theta_m_deg", dims, s.specimen_theta_m_deg);
  const SceneMixingOptions& m = o.mixing;
  w.Attr(f, "defocus_psf", DefocusPsfName(m.defocus_psf));
  w.AttrInt(f, "bayer", m.bayer ? 1 : 0);
  w.AttrInt(f, "jpeg_quality", m.jpeg_quality);
  std::size_t mixed = 0;
  for (std::uint8_t b : s.mixed) mixed += b != 0;
  for (const auto& [name, value] : std::vector<std::pair<const char*, double>>{
           {"defocus_px", m.defocus_px},
           {"specimen_tilt_deg", m.specimen_tilt_deg},
           {"specimen_tilt_direction_deg", m.specimen_tilt_direction_deg},
           {"mixed_pixels", static_cast<double>(mixed)},
           {"equivalent_d0_nm", m.specimen_tilt_deg != 0 ? s.stats.specimen_tilt_equivalent.d0_nm : o.d0_nm},
           {"equivalent_gain", o.gain * s.stats.specimen_tilt_equivalent.gain_factor}})
    w.Attr(f, name, value);
}

}  // namespace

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
  const Hdf5Writer w(option + " " + OutputPathShown(path));
  {
    Hdf5OutputFile file(out.temp_path(), option + " " + OutputPathShown(path));  // first declared: closed after every object in it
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
    w.Attr(f, "mask_codes", "0 valid, 1 shadow, 2 saturated, 7 outlier (dust or a darkened grain boundary; as invert's result.h5)");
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
        {"noise_correlation_px", o.noise_correlation_px},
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
        {"d0_gradient_nm", o.d0_gradient_nm},
        {"d0_gradient_direction_deg", o.d0_gradient_direction_deg},
        {"tilt_ramp_deg", o.tilt_ramp_deg},
        {"vignetting", o.vignetting},
        {"vignetting_x", o.vignetting_x},
        {"vignetting_y", o.vignetting_y},
        {"dust_fraction", o.dust_fraction},
        {"dust_radius_px", o.dust_radius_px},
        {"boundary_fraction", o.boundary_fraction},
        {"boundary_factor", o.boundary_factor},
        {"vignetting_r", o.vignetting_rgb[0]},
        {"vignetting_g", o.vignetting_rgb[1]},
        {"vignetting_b", o.vignetting_rgb[2]},
        {"dark_level_dn", o.dark_level_dn},
        {"dark_gradient_dn", o.dark_gradient_dn},
        {"flat_frames", o.flat_frames ? 1.0 : 0.0},
        {"flat_level", o.flat_level},
        {"outlier_pixels", static_cast<double>(s.stats.outlier_pixels)},
        {"dust_discs", static_cast<double>(s.stats.dust_discs)},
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
    WriteMixingTruth(w, f, s, o);
    file.Close();
  }
  out.Commit();
}


}  // namespace filmcolor
