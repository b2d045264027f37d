// common/cli/huge_pages: when a program re-executes itself with
// glibc.malloc.hugetlb=1, and that the re-executed program gets the same
// arguments and every tunable the user had set.
#include "common/cli/huge_pages.h"

#include <gtest/gtest.h>

#include <cstdio>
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

// Runs the probe under `env` (arguments of env(1)) and returns what it prints.
std::string RunProbe(const std::string& env) {
  const std::string command = "env -u PROBE_STARTS " + env + " " + FILMCOLOR_HUGE_PAGES_PROBE + " 'one arg' two 2>&1";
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

}  // namespace
}  // namespace filmcolor
