#include "common/io/json_input.h"

#include <set>
#include <vector>

#include "common/core/errors.h"
#include "common/core/text.h"

namespace filmcolor {
namespace {

using Json = nlohmann::json;

// Follows the parse event by event: one entry per open object (the keys seen
// in it) or array (no keys).
class StructureCheck {
 public:
  explicit StructureCheck(std::string prefix) : prefix_(std::move(prefix)) {}

  bool operator()(int /*depth*/, Json::parse_event_t event, const Json& parsed) {
    switch (event) {
      case Json::parse_event_t::object_start:
      case Json::parse_event_t::array_start:
        if (open_.size() >= static_cast<std::size_t>(kMaxJsonDepth))
          throw InputError(prefix_ + "nests objects and arrays deeper than " + std::to_string(kMaxJsonDepth) +
                           " levels; expected at most " + std::to_string(kMaxJsonDepth));
        open_.push_back({event == Json::parse_event_t::object_start, {}});
        break;
      case Json::parse_event_t::object_end:
      case Json::parse_event_t::array_end:
        if (!open_.empty()) open_.pop_back();
        break;
      case Json::parse_event_t::key:
        if (!open_.empty() && open_.back().is_object && !open_.back().keys.insert(parsed.get<std::string>()).second)
          throw InputError(prefix_ + "has the key \"" + PrintableText(parsed.get<std::string>()) +
                           "\" twice in one object; expected each key once");
        break;
      case Json::parse_event_t::value: break;
    }
    return true;
  }

 private:
  struct Open {
    bool is_object;
    std::set<std::string> keys;
  };
  std::string prefix_;
  std::vector<Open> open_;
};

}  // namespace

Json ParseJsonDocument(const std::string& text, const std::string& prefix) {
  try {
    return Json::parse(text, StructureCheck(prefix));
  } catch (const Json::exception& e) {  // parse_error, or out_of_range for a number overflow
    std::string what = e.what();
    if (const auto pos = what.find("] "); pos != std::string::npos) what = what.substr(pos + 2);
    for (char& ch : what)  // the parser quotes what it read: keep the message printable
      if (static_cast<unsigned char>(ch) < 0x20 || static_cast<unsigned char>(ch) >= 0x7f) ch = '?';
    throw InputError(prefix + "is not valid JSON (" + what + ")");
  }
}

}  // namespace filmcolor
