// Text helpers shared by the file readers: one locale-independent number
// parser and formatter, line and field splitting, a byte-string hash and
// the time stamp of provenance.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace filmcolor {

// `v` with up to `significant_digits` significant digits, shortest form
// (printf's %g: 0.1 → "0.1", 1e-7 → "1e-07", 123456789 at 6 digits →
// "1.23457e+08"), locale-independent.  10 digits, the default, is how a
// message or provenance shows a value; 6 is the ostream default that
// figures and summaries use.
std::string FormatNumber(double v, int significant_digits = 10);
// "405-635 nm"
std::string FormatRangeNm(double min_nm, double max_nm);

std::string Trim(const std::string& s);
std::vector<std::string> SplitWhitespace(const std::string& s);
// Splits on '\n', dropping a trailing '\r' from each line (CRLF files).
std::vector<std::string> SplitLines(const std::string& text);
// Splits on every `separator`, keeping empty fields: n separators give
// n + 1 fields ("a,,b" → {"a", "", "b"}; "" → {""}; "a," → {"a", ""}).
std::vector<std::string> SplitOn(const std::string& text, char separator);

enum class NumberParse { kOk, kNotANumber, kNotFinite };

// Parses the whole token as a double (std::from_chars: locale-independent; a
// leading '+' allowed).  NaN and ±inf are reported as kNotFinite, anything
// else that is not a number as kNotANumber.
NumberParse ParseNumber(const std::string& token, double* value);

// The whole text as a number, surrounding whitespace allowed (as typed on
// a command line or in a recipe); nullopt for anything else, also for a
// value beyond double's range.  "nan" and "inf" parse (to NaN, ±inf): the
// caller says which values it accepts.
std::optional<double> ParseWholeNumber(const std::string& text);

// `bytes` safe to print in a one-line message on a terminal: control
// characters (below 0x20, 0x7f, and the C1 controls U+0080–U+009F, which
// terminals also obey: U+009B starts a control sequence) and every byte
// that is not part of valid UTF-8 as \xNN ("\x1b", "\xc2\x9b", "\xff");
// other UTF-8 text as it is.
std::string PrintableText(const std::string& bytes);

// The length (1–4) of the valid UTF-8 sequence at bytes[i] and its code
// point, or 0 where bytes[i] does not start one (a stray continuation byte,
// an overlong form, a surrogate, a value above U+10FFFF, a cut sequence).
std::size_t Utf8SequenceAt(const std::string& bytes, std::size_t i, char32_t* code_point = nullptr);

// FNV-1a 64-bit hash of a byte string, as 16 lowercase hex digits.
std::string Fnv1a64Hex(const std::string& bytes);

// The current time in UTC as ISO 8601, "2026-12-22T06:40:00Z" (provenance
// attributes of the files the programs write).
std::string UtcNowIso8601();

}  // namespace filmcolor
