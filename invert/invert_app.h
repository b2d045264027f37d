// The `invert` command line as a library function (tests run it in-process).
//
//   invert --image IMG --table T.h5 --out DIR [--mode paper|free] [--roi x,y,w,h|flat]
//          [--height H --height-unit um|nm --height-scale S --pixel-size NM]
//          [--gain V|auto] [--d0 NM] [--roughness A] [--shadow-l L] [--max-de E]
//          [--knn K] [--search certified|kdtree|kdtree-lab|exhaustive] [--no-colour-cache] [--camera PROFILE.json] ...
//   invert calibrate --image CHART --corners x0,y0,...,x3,y3 --out PROFILE.json ...  (invert/calibrate_app.h)
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace filmcolor {

// args[0] is the program name.  Returns the exit code; one-line errors to
// `err`, the closing summary table to `out`.
int RunInvert(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace filmcolor
