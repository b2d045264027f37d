#include "common/core/kill_point.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <string>

namespace filmcolor {
namespace {

struct KillSpec {
  std::string point;
  long at = 0;  // 0: no hook
  int signal = SIGKILL;
};

KillSpec ParseSpec() {
  KillSpec spec;
  const char* text = std::getenv("FILMCOLOR_TEST_KILL_AT");
  if (!text || !*text) return spec;
  const std::string s(text);
  const std::size_t first = s.find(':');
  if (first == std::string::npos) return spec;
  const std::size_t second = s.find(':', first + 1);
  spec.point = s.substr(0, first);
  spec.at = std::strtol(s.substr(first + 1, second == std::string::npos ? std::string::npos : second - first - 1).c_str(),
                        nullptr, 10);
  if (second != std::string::npos) {
    const std::string name = s.substr(second + 1);
    spec.signal = name == "TERM" ? SIGTERM : name == "INT" ? SIGINT : name == "HUP" ? SIGHUP : SIGKILL;
  }
  return spec;
}

}  // namespace

void KillPoint(const char* point) {
  static const KillSpec spec = ParseSpec();
  static std::atomic<long> passes{0};
  if (spec.at <= 0 || spec.point != point) return;
  if (passes.fetch_add(1) + 1 == spec.at) {
    ::raise(spec.signal);
    if (spec.signal != SIGKILL) ::pause();  // the handler re-raises; nothing more of this run happens
  }
}

}  // namespace filmcolor
