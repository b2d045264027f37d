// The camera's departures of a synthetic scene and its correcting frames
// (lutgen/scene_flat.h), checked pixel by pixel against the formulas on a
// noiseless 16-bit frame through a linear camera.
#include <gtest/gtest.h>

#include <cmath>

#include "common/io/cie_files.h"
#include "lutgen/scene.h"
#include "lutgen/scene_flat.h"

namespace filmcolor {
namespace {

const CieData& Cie() {
  static const CieData cie = LoadCieData();
  return cie;
}

TEST(SceneFlat, PerChannelVignettingDarkLevelAndTheFlatAndDarkFramesAreAsStated) {
  const FacetFilmModel model(DefaultFacetModelConfig(), Cie());
  SceneOptions so;
  so.width = 48;
  so.height = 40;
  so.bits = 16;
  so.noise_dn = 0;
  so.camera.curve = ToneCurve::kGamma;  // linear: code = linear · 65535
  so.camera.gamma = 1.0;
  const Scene plain = RenderScene(model, so);
  SceneOptions vo = so;
  vo.vignetting_rgb = {0.2, 0.1, 0.05};
  vo.vignetting_x = 0.3;
  vo.vignetting_y = 0.7;
  vo.dark_level_dn = 100;
  vo.dark_gradient_dn = 40;
  vo.flat_frames = true;
  vo.flat_level = 0.6;
  const Scene v = RenderScene(model, vo);
  // The frames do not change the image's own bits.
  SceneOptions fo = so;
  fo.flat_frames = true;
  const Scene with_frames = RenderScene(model, fo);
  EXPECT_EQ(with_frames.image.rgb, plain.image.rgb);
  EXPECT_EQ(with_frames.xyz_model, plain.xyz_model);
  ASSERT_EQ(v.flat_frame.width, 48);
  ASSERT_EQ(v.dark_frame.height, 40);
  const double rc2 = 0.25 * (48.0 * 48 + 40.0 * 40);
  for (std::size_t i = 0; i < plain.mask.size(); ++i) {
    const double x = static_cast<double>(i % 48), y = static_cast<double>(i / 48);
    const double rr = ((x + 0.5 - 0.3 * 48) * (x + 0.5 - 0.3 * 48) + (y + 0.5 - 0.7 * 40) * (y + 0.5 - 0.7 * 40)) / rc2;
    const double dark = 100 + 40 * ((x + 0.5) / 48 - 0.5);
    for (int c = 0; c < 3; ++c) {
      const double f = 1 - vo.vignetting_rgb[static_cast<std::size_t>(c)] * rr;
      // code = round(linear · f · 65535 + dark), the plain code being round(linear · 65535).
      const double expected = plain.image.rgb[3 * i + static_cast<std::size_t>(c)] * f + dark;
      ASSERT_NEAR(v.image.rgb[3 * i + static_cast<std::size_t>(c)], expected, 1.5) << i << " " << c;
      // The flat: the white diffuser at 0.6 through the same fall-off and dark.
      ASSERT_NEAR(v.flat_frame.rgb[3 * i + static_cast<std::size_t>(c)], 0.6 * 65535 * f + dark, 0.002 * 65535 * 0.6)
          << i;
      ASSERT_NEAR(v.dark_frame.rgb[3 * i + static_cast<std::size_t>(c)], dark, 0.5) << i;
    }
  }
  // The truth colour is the radiance reaching the camera: unchanged.
  EXPECT_EQ(v.xyz_model, plain.xyz_model);
}

TEST(SceneFlat, OptionsOutOfRangeAreRefused) {
  SceneOptions so;
  so.vignetting_rgb = {0.1, 0.95, 0.1};
  EXPECT_THROW(ValidateSceneOptions(so), QuantityError);
  so = SceneOptions{};
  so.dark_level_dn = 2;
  so.dark_gradient_dn = 6;  // the left edge would fall below 0
  EXPECT_THROW(ValidateSceneOptions(so), QuantityError);
  so = SceneOptions{};
  so.flat_level = 0;
  EXPECT_THROW(ValidateSceneOptions(so), QuantityError);
}

}  // namespace
}  // namespace filmcolor
