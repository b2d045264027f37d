// lutgen: tabulates simulated CIELAB colours of anodized titanium (see lutgen_app.h).
// Built as lutgen-core; users run the launcher `lutgen` (common/cli/launcher_main.cpp).
#include <iostream>

#include "lutgen/lutgen_app.h"

int main(int argc, char** argv) {
  return filmcolor::RunLutgen(std::vector<std::string>(argv, argv + argc), std::cout, std::cerr);
}
