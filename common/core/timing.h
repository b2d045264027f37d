// Wall-clock timing of a program's stages (the `*_s` figures and the
// `timings_s` of the outputs).
#pragma once

#include <chrono>

namespace filmcolor {

// Seconds of std::chrono::steady_clock elapsed since `t0`.
inline double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace filmcolor
