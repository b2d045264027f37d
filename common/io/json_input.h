// Parsing the JSON documents the programs read (camera profiles): one parser
// with the rules every reader shares.  A document may nest at most
// kMaxJsonDepth objects and arrays (nlohmann's dump() and destructor recurse,
// and a valid document 100 000 levels deep overflows the stack), and an
// object may not hold the same key twice (nlohmann would keep the last one
// silently, so the file would not say what it seems to).
// Include only from .cpp files that link nlohmann_json.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace filmcolor {

inline constexpr int kMaxJsonDepth = 64;

// Parses `text`; on a refusal throws InputError `prefix` + one line: "is not
// valid JSON (...)", "nests objects and arrays deeper than 64 levels; ..." or
// "has the key \"k\" twice in one object; ...".  `prefix` names the file
// ("PATH: camera profile: ").
nlohmann::json ParseJsonDocument(const std::string& text, const std::string& prefix);

}  // namespace filmcolor
