#include "common/cli/huge_pages.h"

#include <unistd.h>

#include <cstdlib>
#include <fstream>

namespace filmcolor {

std::optional<std::string> HugePageTunables(const char* opt_out, const char* tunables, std::string_view thp_mode,
                                            bool sanitized) {
  constexpr std::string_view kTunable = "glibc.malloc.hugetlb";
  if (sanitized || thp_mode != "madvise") return std::nullopt;
  if (opt_out != nullptr && std::string_view(opt_out) == "0") return std::nullopt;
  const std::string previous = tunables != nullptr ? tunables : "";
  if (previous.find(kTunable) != std::string::npos) return std::nullopt;
  return (previous.empty() ? "" : previous + ":") + std::string(kTunable) + "=1";
}

std::string TransparentHugePageMode() {
  std::ifstream in("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  if (!std::getline(in, line)) return "";
  const auto open = line.find('['), close = line.find(']');
  if (open == std::string::npos || close == std::string::npos || close < open) return "";
  return line.substr(open + 1, close - open - 1);
}

bool BuiltWithSanitizer() {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  return true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
  return true;
#else
  return false;
#endif
#else
  return false;
#endif
}

std::optional<std::string> HugePageTunablesHere() {
  return HugePageTunables(std::getenv("FILMCOLOR_HUGE_PAGES"), std::getenv("GLIBC_TUNABLES"),
                          TransparentHugePageMode(), BuiltWithSanitizer());
}

namespace {

// Puts the tunable into this process's GLIBC_TUNABLES when it helps; true if
// it is now there.
bool AddHugePageTunable() {
  const std::optional<std::string> with = HugePageTunablesHere();
  return with && setenv("GLIBC_TUNABLES", with->c_str(), 1) == 0;
}

}  // namespace

void ExecWithTransparentHugePages(const char* program, char** argv) {
  AddHugePageTunable();  // without it the program runs with 4 KiB pages
  execv(program, argv);
}

void UseTransparentHugePages(char** argv) {
  if (argv == nullptr || argv[0] == nullptr) return;
  const char* previous = std::getenv("GLIBC_TUNABLES");
  const std::string kept = previous != nullptr ? previous : "";
  // Only with the tunable in place: the re-executed process must see it, or
  // it would execute itself again.
  if (!AddHugePageTunable()) return;
  execv("/proc/self/exe", argv);
  // The exec failed (no /proc, a sandbox): carry on with ordinary pages.
  if (previous != nullptr)
    setenv("GLIBC_TUNABLES", kept.c_str(), 1);
  else
    unsetenv("GLIBC_TUNABLES");
}

}  // namespace filmcolor
