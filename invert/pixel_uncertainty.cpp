#include "invert/pixel_uncertainty.h"

#include <cmath>
#include <limits>

#include "common/colour/ciede2000.h"
#include "invert/camera.h"

namespace filmcolor {

PixelUncertainty PixelThetaUncertainty(const Vec3& node_lab, const Vec3& tangent_lab_per_deg,
                                       const std::array<std::uint16_t, 3>& codes,
                                       const std::array<double, 3>& sigma_dn, const CameraDecoder& decoder,
                                       double gain, const Vec3& white, double theta_m_deg, double facet_length_nm,
                                       double rounding_spacing_deg, const LinearCorrection& correction) {
  constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
  // ⟨a, b⟩_G with G the CIEDE2000 metric at the node's colour, the
  // quadratic form of ΔE00² for small differences (common/colour/ciede2000.h
  // LinearisedDeltaE2000).  Not ΔE00 by polarisation: near neutral colours
  // a noise step of a few codes turns the hue by tens of degrees, ΔE00's
  // mean hue jumps where the hues are 180° apart, and the polarised products
  // broke Cauchy–Schwarz — the orthogonal part came out 0 for every channel
  // (measured: a grey-cyan colour at 3 DN predicted 0.08 ΔE00 for an
  // observed 1.3, and 3.9 % of an in-model frame's pixels were masked).
  const Ciede2000Quadratic g = LinearisedDeltaE2000(node_lab);
  const auto inner = [&](const Vec3& a, const Vec3& b) {
    return g.wL * a[0] * b[0] + g.qaa * a[1] * b[1] + 0.5 * g.qab * (a[1] * b[2] + a[2] * b[1]) + g.qbb * a[2] * b[2];
  };
  // The tangent scaled to a small step (0.01°): the metric is local.
  constexpr double kStepDeg = 0.01;
  const Vec3 t{kStepDeg * tangent_lab_per_deg[0], kStepDeg * tangent_lab_per_deg[1], kStepDeg * tangent_lab_per_deg[2]};
  const double tt2 = inner(t, t);
  if (!(tt2 > 0) || !std::isfinite(tt2)) return {kNan, kNan, kNan};
  const double tt = std::sqrt(tt2);
  double var = 0, orthogonal = 0;
  for (int k = 0; k < 3; ++k) {
    const double s = sigma_dn[static_cast<std::size_t>(k)];
    if (!(s > 0) || !std::isfinite(s)) return {kNan, kNan, kNan};
    std::array<double, 3> lo{static_cast<double>(codes[0]), static_cast<double>(codes[1]), static_cast<double>(codes[2])};
    std::array<double, 3> hi = lo;
    lo[static_cast<std::size_t>(k)] -= s;
    hi[static_cast<std::size_t>(k)] += s;
    const Vec3 a = XyzImageToLab(decoder.XyzAt(lo[0], lo[1], lo[2], correction), gain, white);
    const Vec3 b = XyzImageToLab(decoder.XyzAt(hi[0], hi[1], hi[2], correction), gain, white);
    const Vec3 u{0.5 * (b[0] - a[0]), 0.5 * (b[1] - a[1]), 0.5 * (b[2] - a[2])};
    const double c = inner(t, u);
    var += c * c;
    orthogonal += std::max(0.0, inner(u, u) - c * c / tt2);
  }
  // ⟨c′, c′⟩_G per deg² is (tt / step)²; the rounding along the curve.
  const double along_per_deg = tt / kStepDeg;
  const double rounding = rounding_spacing_deg * rounding_spacing_deg * along_per_deg * along_per_deg / 12.0;
  // Var θ̂ in units of the step: Σ ⟨t, u⟩² / ⟨t, t⟩²; ⟨t, t⟩ = tt².
  const double sd_deg = kStepDeg * std::sqrt(var) / (tt * tt);
  const double sec = 1.0 / std::cos(DegToRad(theta_m_deg));
  return {sd_deg, facet_length_nm * sec * sec * DegToRad(sd_deg), std::sqrt(orthogonal + rounding)};
}

}  // namespace filmcolor
