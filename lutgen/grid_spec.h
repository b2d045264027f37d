// Parsing of table axes from the command line.
//
//   "START:STOP:STEP"  START, START+STEP, ... up to STOP inclusive when STOP
//                      falls on the grid (within 1e-9 of a step); e.g.
//                      "-12:12:0.1" has 241 values.
//   "A,B,C"            an explicit strictly ascending list, e.g. "0,10,30".
//   "V"                a single value (a collapsed axis).
// Values are start + i·step (no accumulated rounding), rounded to 1e-9.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace filmcolor {

// Throws InputError naming `option` for: empty text, non-numbers, NaN/inf,
// zero or negative step, STOP < START, a non-ascending list, and more than
// `max_values` values.
std::vector<double> ParseAxisSpec(const std::string& text, const std::string& option,
                                  std::size_t max_values = 100000000);

// A uniform axis centred on `centre` spanning `span` (total width) with `step`:
// centre − span/2 … centre + span/2, the ends rounded inward to the step.
std::vector<double> CentredAxis(double centre, double span, double step, const std::string& option);

}  // namespace filmcolor
