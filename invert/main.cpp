// invert: microscope colours → facet tilt and film thickness (see invert_app.h).
#include <iostream>

#include "common/cli/huge_pages.h"
#include "invert/invert_app.h"

int main(int argc, char** argv) {
  filmcolor::UseTransparentHugePages(argv);  // may re-execute the program once
  return filmcolor::RunInvert(std::vector<std::string>(argv, argv + argc), std::cout, std::cerr);
}
