// common/cli/huge_pages: when a program is started (by its launcher) or
// re-executes itself with glibc.malloc.hugetlb=1, and that the program gets
// the same arguments and every tunable the user had set.
#include "common/cli/huge_pages.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>

namespace filmcolor {
namespace {

TEST(HugePageTunables, AddedOnlyInMadviseModeWithoutASanitizerOrOptOut) {
  EXPECT_EQ(HugePageTunables(nullptr, nullptr, "madvise", false), "glibc.malloc.hugetlb=1");
  EXPECT_EQ(HugePageTunables(nullptr, "glibc.malloc.check=0", "madvise", false),
            "glibc.malloc.check=0:glibc.malloc.hugetlb=1");
  EXPECT_EQ(HugePageTunables("1", nullptr, "madvise", false), "glibc.malloc.hugetlb=1");
  // "always" needs no advice; "never" and no THP cannot use it.
  EXPECT_FALSE(HugePageTunables(nullptr, nullptr, "always", false));
  EXPECT_FALSE(HugePageTunables(nullptr, nullptr, "never", false));
  EXPECT_FALSE(HugePageTunables(nullptr, nullptr, "", false));
  // The opt-out, a sanitizer's allocator, and a tunable already chosen (by
  // the user, or by the first start of this very program) are kept.
  EXPECT_FALSE(HugePageTunables("0", nullptr, "madvise", false));
  EXPECT_FALSE(HugePageTunables(nullptr, nullptr, "madvise", true));
  EXPECT_FALSE(HugePageTunables(nullptr, "glibc.malloc.hugetlb=0", "madvise", false));
  EXPECT_FALSE(HugePageTunables(nullptr, "glibc.malloc.check=0:glibc.malloc.hugetlb=1", "madvise", false));
}

// Runs `program` (the probe or its launcher) under `env` (arguments of
// env(1)) and returns what it prints.
std::string RunProbe(const std::string& env, const std::string& program = FILMCOLOR_HUGE_PAGES_PROBE) {
  const std::string command = "env -u PROBE_STARTS " + env + " " + program + " 'one arg' two 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return "(popen failed)";
  std::string out;
  char buffer[256];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) out += buffer;
  const int status = pclose(pipe);
  return status == 0 ? out : out + "(exit status " + std::to_string(status) + ")";
}

TEST(UseTransparentHugePages, ReexecutesWithTheTunableAndTheSameArguments) {
  const auto expected = HugePageTunables(nullptr, "glibc.malloc.check=0", TransparentHugePageMode(),
                                         BuiltWithSanitizer());
  const std::string tunables = expected ? *expected : "glibc.malloc.check=0";
  const std::string starts = expected ? "2" : "1";  // the first start, then the re-executed one
  EXPECT_EQ(RunProbe("-u FILMCOLOR_HUGE_PAGES GLIBC_TUNABLES=glibc.malloc.check=0"),
            "GLIBC_TUNABLES=" + tunables + "\nstarts=" + starts + "\narg=one arg\narg=two\n")
      << "THP mode '" << TransparentHugePageMode() << "'";
}

TEST(UseTransparentHugePages, OptOutRunsTheProgramAsItIs) {
  EXPECT_EQ(RunProbe("-u GLIBC_TUNABLES FILMCOLOR_HUGE_PAGES=0"),
            "GLIBC_TUNABLES=(unset)\nstarts=1\narg=one arg\narg=two\n");
}

// lutgen and invert are launchers: the program they start has the tunable
// from its first start (starts=1: no re-exec, no second load of its
// libraries) and the same arguments.
TEST(Launcher, StartsTheProgramOnceWithTheTunableAndTheSameArguments) {
  const auto expected = HugePageTunables(nullptr, "glibc.malloc.check=0", TransparentHugePageMode(),
                                         BuiltWithSanitizer());
  const std::string tunables = expected ? *expected : "glibc.malloc.check=0";
  EXPECT_EQ(RunProbe("-u FILMCOLOR_HUGE_PAGES GLIBC_TUNABLES=glibc.malloc.check=0", FILMCOLOR_HUGE_PAGES_LAUNCHER),
            "GLIBC_TUNABLES=" + tunables + "\nstarts=1\narg=one arg\narg=two\n")
      << "THP mode '" << TransparentHugePageMode() << "'";
  EXPECT_EQ(RunProbe("-u GLIBC_TUNABLES FILMCOLOR_HUGE_PAGES=0", FILMCOLOR_HUGE_PAGES_LAUNCHER),
            "GLIBC_TUNABLES=(unset)\nstarts=1\narg=one arg\narg=two\n");
}

// A launcher without its program beside it says so and exits 127 (the
// shell's "cannot execute").
TEST(Launcher, MissingProgramIsOneLineAndExit127) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("filmcolor_launcher_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path alone = dir / "launcher";
  fs::copy_file(FILMCOLOR_HUGE_PAGES_LAUNCHER, alone, fs::copy_options::overwrite_existing);
  const std::string out = RunProbe("", alone.string());
  fs::remove_all(dir);
  EXPECT_EQ(out, alone.string() + ": cannot start " + (dir / "huge_pages_probe").string() +
                     ": No such file or directory; expected it beside this launcher\n(exit status " +
                     std::to_string(127 << 8) + ")");
}

}  // namespace
}  // namespace filmcolor
