// Files of a synthetic scene (`lutgen scene`), all written through
// AtomicOutput into an existing folder DIR:
//
//   DIR/image.png    the microscope image, 8- or 16-bit RGB (WriteRgbPng)
//   DIR/height.tiff  the quantised height map, float32 in µm (WriteFloatTiff)
//   DIR/flat.png, DIR/dark.png  with --flat-frames: the flat and dark frames (lutgen/scene_flat.h)
//   DIR/truth.h5     the truth, HDF5:
//     image-shaped [height][width] datasets
//       theta_m_deg (float32), thickness_nm (float32), grain_id (int32),
//       mask (uint8: 0 valid, 1 shadow, 2 saturated, as invert's result.h5),
//       macro_height_um (float32, h before quantisation),
//       macro_tilt_deg (float32, 5-point-stencil tilt of that h);
//     xyz_model float32 [height][width][3]: the truth colour (forward-model
//       XYZ at the camera, before saturation and noise);
//     per-grain [grains] datasets grain_theta_m_deg, grain_thickness_nm (float32);
//     with a mixing departure `mixed` (uint8 bits), with a turned specimen
//       `specimen_theta_m_deg` (float32), [height][width] (scene_mixing.h);
//     root attributes: format "filmcolor-scene-truth", format_version 1,
//       mask_codes, every SceneOptions value under its command-line name
//       with '_' for '-' and a unit suffix (d0_nm, roughness, gain, noise_dn,
//       seed (uint64), bits, model, width, height, pixel_size_nm,
//       grain_size_px, tilt_distribution ("mixture" or "uniform"),
//       tilt_centre_weight, tilt_positive_fraction, tilt_uniform_max_deg, ...),
//       the run's statistics (grains, escape_cutoff_deg, grain_tilt_max_deg,
//       tilt_uniform_half_width_deg, shadow_pixels, ...) and the caller's
//       provenance (film, substrate, wavelengths, facet_length_nm,
//       command_line, camera_profile, camera_profile_id, camera_profile_hash, ...).
// Datasets are chunked by row blocks, shuffled and deflated (level 1), with
// HDF5's object time stamps off so that one seed gives the same bytes.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/io/truth_io.h"
#include "lutgen/scene.h"

namespace filmcolor {

// The caller's provenance attributes, written as given.
struct SceneProvenance {
  std::map<std::string, std::string> text;
  std::map<std::string, double> number;
};

struct SceneFilePaths {
  std::string image, height, truth, flat, dark;
};
// DIR/image.png, DIR/height.tiff, DIR/truth.h5 (and with flat frames
// DIR/flat.png and DIR/dark.png, lutgen/scene_flat.h).
SceneFilePaths SceneFiles(const std::string& dir);

// Writes the three files into `dir`: an existing folder, or a new one in an
// existing parent (created here, removed again if the writing fails;
// InputError naming `option` otherwise).  The three are staged and appear
// together, only when all are written.  With a `run_id` (lutgen scene's:
// also in the provenance, so truth.h5 records it) the folder's commit is
// recorded in run.json (common/io/run_manifest.h).
void WriteSceneFiles(const Scene& scene, const SceneOptions& o, const SceneProvenance& provenance,
                     const std::string& dir, const std::string& option = "output", const std::string& run_id = "");

// truth.h5 alone.
void WriteSceneTruthHdf5(const Scene& scene, const SceneOptions& o, const SceneProvenance& provenance,
                         const std::string& path, const std::string& option = "output");


}  // namespace filmcolor
