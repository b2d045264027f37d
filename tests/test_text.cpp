// Text helpers (common/core/text.h): FormatNumber against printf's %g (the
// definition it documents), SplitOn's fields, the two number parsers.
#include "common/core/text.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <limits>
#include <string>
#include <vector>

namespace filmcolor {
namespace {

std::string PrintfG(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

TEST(FormatNumber, IsPrintfGAtEachPrecision) {
  const double inf = std::numeric_limits<double>::infinity();
  for (const double v : {0.0, -0.0, 0.1, 1e-7, 123456789.0, -2.5, 1.0 / 3.0, 118.0, 6553500.0, 1e300, inf, -inf})
    for (const int digits : {4, 6, 10, 17}) EXPECT_EQ(FormatNumber(v, digits), PrintfG(v, digits)) << v << " " << digits;
  EXPECT_EQ(FormatNumber(0.1), "0.1");
  EXPECT_EQ(FormatNumber(1.0 / 3.0), "0.3333333333");  // 10 digits by default
  EXPECT_EQ(FormatNumber(123456789.0, 6), "1.23457e+08");
  EXPECT_EQ(FormatRangeNm(405, 635), "405-635 nm");
}

TEST(SplitOn, KeepsEmptyFields) {
  using V = std::vector<std::string>;
  EXPECT_EQ(SplitOn("a,,b", ','), (V{"a", "", "b"}));
  EXPECT_EQ(SplitOn("", ','), (V{""}));
  EXPECT_EQ(SplitOn("a,", ','), (V{"a", ""}));
  EXPECT_EQ(SplitOn(":a", ':'), (V{"", "a"}));
  EXPECT_EQ(SplitOn("380:780:5", ':'), (V{"380", "780", "5"}));
  EXPECT_EQ(SplitOn("no separator", ';'), (V{"no separator"}));
}

TEST(ParseNumber, WholeTokensOnly) {
  double v = 0;
  EXPECT_EQ(ParseNumber("+3e-3", &v), NumberParse::kOk);
  EXPECT_EQ(v, 3e-3);
  EXPECT_EQ(ParseNumber("1.5x", &v), NumberParse::kNotANumber);
  EXPECT_EQ(ParseNumber("", &v), NumberParse::kNotANumber);
  EXPECT_EQ(ParseNumber("nan", &v), NumberParse::kNotFinite);
  EXPECT_EQ(ParseNumber("1e999", &v), NumberParse::kNotFinite);
  EXPECT_EQ(ParseWholeNumber(" 12.5 "), 12.5);
  EXPECT_FALSE(ParseWholeNumber("12,5"));
  EXPECT_FALSE(ParseWholeNumber(""));
}

TEST(UtcNowIso8601, IsTheCurrentUtcTimeInIso8601) {
  // Against the C library's own reading of the clock, parsed back (timegm).
  const std::time_t before = std::time(nullptr);
  const std::string s = UtcNowIso8601();
  const std::time_t after = std::time(nullptr);
  ASSERT_EQ(s.size(), 20u) << s;
  std::tm tm{};
  ASSERT_EQ(std::sscanf(s.c_str(), "%4d-%2d-%2dT%2d:%2d:%2dZ", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
                        &tm.tm_min, &tm.tm_sec),
            6)
      << s;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  const std::time_t t = timegm(&tm);
  EXPECT_LE(before, t) << s;
  EXPECT_LE(t, after) << s;
}

TEST(PrintableText, EscapesControlsC1ControlsAndBytesThatAreNotUtf8) {
  // RFC 3629's boundaries: what is valid UTF-8 passes, the rest is \xNN.
  EXPECT_EQ(PrintableText("plain a.png"), "plain a.png");
  EXPECT_EQ(PrintableText("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x94\xac"), "caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x94\xac");
  EXPECT_EQ(PrintableText(std::string("a\0b", 3)), "a\\x00b");
  EXPECT_EQ(PrintableText("\x1b[31m"), "\\x1b[31m");
  EXPECT_EQ(PrintableText("\x7f"), "\\x7f");
  EXPECT_EQ(PrintableText("\xc2\x9b" "31m"), "\\xc2\\x9b31m");  // U+009B, a control-sequence introducer
  EXPECT_EQ(PrintableText("\xc2\xa0"), "\xc2\xa0");              // U+00A0, the first after the C1 block
  EXPECT_EQ(PrintableText("caf\xe9"), "caf\\xe9");                // Latin-1, not UTF-8
  EXPECT_EQ(PrintableText("\xc0\xaf"), "\\xc0\\xaf");             // an overlong '/'
  EXPECT_EQ(PrintableText("\xed\xa0\x80"), "\\xed\\xa0\\x80");    // a surrogate
  EXPECT_EQ(PrintableText("\xf4\x90\x80\x80"), "\\xf4\\x90\\x80\\x80");  // above U+10FFFF
  EXPECT_EQ(PrintableText("\xe2\x82"), "\\xe2\\x82");             // cut short
  EXPECT_EQ(PrintableText("\x80x"), "\\x80x");                    // a stray continuation byte
  char32_t cp = 0;
  EXPECT_EQ(Utf8SequenceAt("\xe2\x82\xac", 0, &cp), 3u);
  EXPECT_EQ(cp, U'\u20ac');
  EXPECT_EQ(Utf8SequenceAt("\xff", 0), 0u);
}

}  // namespace
}  // namespace filmcolor
