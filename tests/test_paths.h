// The reference data the tests check against: published data copied into
// tests/data/ (see its README.md for sources and licences), so that a plain
// clone checks itself.  The build defines FILMCOLOR_SOURCE_DIR.
#pragma once

#include <string>

namespace filmcolor_test {

inline std::string DataDir() { return std::string(FILMCOLOR_SOURCE_DIR) + "/tests/data"; }

}  // namespace filmcolor_test
