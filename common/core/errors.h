// Errors: bad input versus programming errors (bad input gets one line naming what was wrong; a bug is an internal error).
//
// `InputError` is thrown for anything a user can get wrong: a missing or
// malformed file, NaN in a material table, an impossible range.  Its message
// is one line that names the file or option, what was found and what was
// expected; the programs print it and exit non-zero.
//
// `FILMCOLOR_CHECK_*` are programming-error checks that print both operands.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace filmcolor {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An input value outside its valid range, named as the model names it:
// `quantity` ("ambient index n0", "D0 axis"), `detail` what was expected and
// what was found ("expected a finite real index >= 1, got 0.500000").
// what() is "quantity: detail".  The libraries do not know the command line;
// a front end that knows which flag gave the quantity shows "FLAG: detail"
// instead (common/cli/cli_util.h, WithFlagNames).
class QuantityError : public InputError {
 public:
  QuantityError(const std::string& quantity, const std::string& detail)
      : InputError(quantity + ": " + detail), quantity_(quantity), detail_(detail) {}
  const std::string& quantity() const { return quantity_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string quantity_, detail_;
};

namespace detail {
[[noreturn]] inline void CheckFailed(const char* file, int line, const std::string& what) {
  std::ostringstream os;
  os << file << ":" << line << ": check failed: " << what;
  throw std::logic_error(os.str());
}
}  // namespace detail

}  // namespace filmcolor

#define FILMCOLOR_CHECK(cond)                                                 \
  do {                                                                        \
    if (!(cond)) ::filmcolor::detail::CheckFailed(__FILE__, __LINE__, #cond); \
  } while (0)

#define FILMCOLOR_CHECK_OP(a, op, b)                                            \
  do {                                                                          \
    const auto& va_ = (a);                                                      \
    const auto& vb_ = (b);                                                      \
    if (!(va_ op vb_)) {                                                        \
      std::ostringstream os_;                                                   \
      os_ << #a " " #op " " #b " (" << va_ << " vs " << vb_ << ")";             \
      ::filmcolor::detail::CheckFailed(__FILE__, __LINE__, os_.str());          \
    }                                                                           \
  } while (0)

#define FILMCOLOR_CHECK_EQ(a, b) FILMCOLOR_CHECK_OP(a, ==, b)
#define FILMCOLOR_CHECK_LT(a, b) FILMCOLOR_CHECK_OP(a, <, b)
#define FILMCOLOR_CHECK_LE(a, b) FILMCOLOR_CHECK_OP(a, <=, b)
