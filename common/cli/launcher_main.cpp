// The launcher that `lutgen` and `invert` are (common/cli/huge_pages.h says
// why): it executes the program proper, FILMCOLOR_LAUNCHED ("lutgen-core",
// "invert-core"), from its own folder with the same arguments, with 2 MiB
// pages for the heap when they help.  It links only huge_pages.cpp (and libc;
// libstdc++ statically), so it adds about 3 ms to a start (25 ms for the
// programs' own shared libraries on the benchmark machine).
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <string>

#include "common/cli/huge_pages.h"

#ifndef FILMCOLOR_LAUNCHED
#error "FILMCOLOR_LAUNCHED must name the program to launch"
#endif

namespace {

// This executable's folder with a trailing '/': from /proc/self/exe, else
// from argv[0] when it holds a '/' ("" when neither does: the exec then
// looks in the working folder, and fails with a message if it is not there).
std::string OwnFolder(const char* argv0) {
  char path[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", path, sizeof path - 1);
  std::string self = n > 0 ? std::string(path, static_cast<std::size_t>(n)) : std::string(argv0 ? argv0 : "");
  const std::size_t slash = self.rfind('/');
  return slash == std::string::npos ? std::string() : self.substr(0, slash + 1);
}

}  // namespace

int main(int /*argc*/, char** argv) {
  const std::string program = OwnFolder(argv[0]) + FILMCOLOR_LAUNCHED;
  filmcolor::ExecWithTransparentHugePages(program.c_str(), argv);
  std::fprintf(stderr, "%s: cannot start %s: %s; expected it beside this launcher\n",
               argv[0] != nullptr ? argv[0] : FILMCOLOR_LAUNCHED, program.c_str(), std::strerror(errno));
  return 127;
}
