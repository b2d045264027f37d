// Units: nanometres for wavelength and thickness, radians inside the code,
// degrees only at the command line and in files (docs/model.md §1).
#pragma once

namespace filmcolor {

inline constexpr double kPi = 3.14159265358979323846;

inline constexpr double DegToRad(double deg) { return deg * (kPi / 180.0); }
inline constexpr double RadToDeg(double rad) { return rad * (180.0 / kPi); }

}  // namespace filmcolor
