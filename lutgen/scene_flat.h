// The camera's own departures from the model in a synthetic scene, and the
// frames a microscopist takes to correct them (`lutgen scene
// --vignetting-rgb`, `--dark-level`, `--flat-frames`); all off by default,
// and then every output is bit for bit as without them.
//
//  - Per-channel vignetting, in linear camera RGB (the lens's colour
//    shading; scene.h step 6's --vignetting scales the radiance of every
//    channel alike, before the camera): linear_c × (1 − v_c (r/r_c)²),
//    r the distance from the optical axis (vignetting_x · W, vignetting_y ·
//    H, shared with --vignetting), r_c half the frame's diagonal, v_c =
//    vignetting_rgb[c] ∈ [0, 0.9]; clamped at 0.
//  - A dark level: the sensor's offset, added in linear camera space after
//    the vignetting, dark_c(x̂) = curve_c((dark_level_dn + dark_gradient_dn ·
//    x̂) / full scale), x̂ = (x + ½)/W − ½ (so a dark frame's codes are the
//    level, rising by the gradient from left to right edge); the frame's own
//    noise (noise_dn) is then added in codes as before.
//  - The correcting frames (flat_frames): a flat, the model's white (a
//    perfect diffuser) exposed to linear level flat_level at the axis
//    (Y_image = flat_level), through --vignetting, the per-channel
//    vignetting, the dark level and the camera; and a dark frame, the dark
//    level alone; each with white noise of noise_dn from its own stream.
//    Written beside image.png as flat.png and dark.png.
#pragma once

#include <cstddef>

#include "common/colour/camera_profile.h"
#include "common/colour/colour.h"
#include "lutgen/scene.h"

namespace filmcolor {

// The QuantityErrors of the options above (called by ValidateSceneOptions).
void ValidateCameraShadingOptions(const SceneOptions& o);

// scene.h step 6's radiance vignetting at pixel i: 1 − v (r/r_c)², at least 0.
double RadianceVignetting(const SceneOptions& o, std::size_t pixel);

// The per-channel vignetting and dark level applied to a pixel's linear
// camera RGB (before the tone curve's inverse).
class CameraShading {
 public:
  CameraShading(const SceneOptions& o, const CameraProfile& camera);
  bool active() const { return active_; }
  Vec3 Apply(std::size_t pixel, const Vec3& linear) const;
  Vec3 Dark(std::size_t pixel) const;  // the dark level's linear value there

 private:
  const SceneOptions& o_;
  CameraProfile camera_;
  bool active_ = false;
  double r_corner2_ = 0;
};

// flat.png and dark.png's images into scene.flat_frame and scene.dark_frame
// (when o.flat_frames; `white` the model's white, XYZ 0–100).
void RenderFlatFrames(const SceneOptions& o, const Vec3& white, Scene& scene);

}  // namespace filmcolor
