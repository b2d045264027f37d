// A program that starts as lutgen and invert do (UseTransparentHugePages
// first) and prints what it then sees, for tests/test_huge_pages.cpp: the
// GLIBC_TUNABLES it runs with, how many times main started (counted in the
// environment variable PROBE_STARTS, which an exec keeps) and its arguments,
// one per line.
#include <cstdlib>
#include <iostream>
#include <string>

#include "common/cli/huge_pages.h"

int main(int argc, char** argv) {
  const char* starts = std::getenv("PROBE_STARTS");
  const std::string count = std::to_string(starts != nullptr ? std::atoi(starts) + 1 : 1);
  setenv("PROBE_STARTS", count.c_str(), 1);
  filmcolor::UseTransparentHugePages(argv);
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  std::cout << "GLIBC_TUNABLES=" << (tunables != nullptr ? tunables : "(unset)") << "\n";
  std::cout << "starts=" << count << "\n";
  for (int i = 1; i < argc; ++i) std::cout << "arg=" << argv[i] << "\n";
  return 0;
}
