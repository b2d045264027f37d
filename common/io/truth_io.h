// A synthetic scene's truth file (`lutgen scene` writes DIR/truth.h5,
// lutgen/scene_io.cpp): the format's name and version and the one reader,
// for tests and for validating `invert` against it (invert/truth_compare.h).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/io/read_limits.h"

namespace filmcolor {

inline constexpr const char* kTruthFormatName = "filmcolor-scene-truth";
inline constexpr double kTruthFormatVersion = 1;

struct SceneTruth {
  int width = 0, height = 0;
  std::vector<float> theta_m_deg, thickness_nm, macro_height_um, macro_tilt_deg;  // [y][x]
  std::vector<std::int32_t> grain_id;                                             // [y][x]
  std::vector<std::uint8_t> mask;                                                 // [y][x]
  std::vector<float> grain_theta_m_deg, grain_thickness_nm;                       // [grain]
  // The forward model's XYZ before the camera, [y][x][3]; empty when the file has none.
  std::vector<float> xyz_model;
  // Optional: the mixed-pixel bits (lutgen/scene_mixing.h) and a turned
  // specimen's θs, [y][x]; empty when the file has none.
  std::vector<std::uint8_t> mixed;
  std::vector<float> specimen_theta_m_deg;
  std::uint64_t seed = 0;
  std::map<std::string, std::string> text_attrs;
  std::map<std::string, double> number_attrs;  // every numeric root attribute (seed too, rounded)
};
// Throws InputError naming the file for a missing file, a different format,
// a width, height or grain count that is not a whole number in range, a
// missing / misshapen dataset, a dataset HDF5's own filter pipeline would
// have to decode (any filter but shuffle and deflate), unwritten or short
// data (common/io/hdf5_chunks.h, ReadCheckedBox), or datasets that would
// hold more than `limits` allows (common/io/read_limits.h).
SceneTruth ReadSceneTruthHdf5(const std::string& path, const ReadLimits& limits = {});

}  // namespace filmcolor
