// invert: microscope colours → facet tilt and film thickness (see invert_app.h).
// Built as invert-core; users run the launcher `invert` (common/cli/launcher_main.cpp).
#include <iostream>

#include "invert/invert_app.h"

int main(int argc, char** argv) {
  return filmcolor::RunInvert(std::vector<std::string>(argv, argv + argc), std::cout, std::cerr);
}
