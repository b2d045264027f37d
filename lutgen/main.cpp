// lutgen: tabulates simulated CIELAB colours of anodized titanium (see lutgen_app.h).
#include <iostream>

#include "common/cli/huge_pages.h"
#include "lutgen/lutgen_app.h"

int main(int argc, char** argv) {
  filmcolor::UseTransparentHugePages(argv);  // may re-execute the program once
  return filmcolor::RunLutgen(std::vector<std::string>(argv, argv + argc), std::cout, std::cerr);
}
