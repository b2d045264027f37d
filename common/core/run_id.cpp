#include "common/core/run_id.h"

#include <cstdint>
#include <ctime>
#include <random>

namespace filmcolor {

std::string NewRunId() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &utc);
  std::random_device device;
  std::string id = std::string(stamp) + "-";
  static const char kHex[] = "0123456789abcdef";
  for (int word = 0; word < 4; ++word) {  // 4 x 32 random bits
    const std::uint32_t bits = device();
    for (int shift = 28; shift >= 0; shift -= 4) id += kHex[(bits >> shift) & 0xfu];
  }
  return id;
}

}  // namespace filmcolor
