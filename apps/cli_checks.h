// Validators of numeric command-line options, with messages a user can act on (CLI11's own
// CLI::NonNegativeNumber / CLI::Range print "Value 0 not in range 0.000000 to 1797693...(309
// digits)" and call a word "not in range" where it is not a number).
//
// Conventions: each validator checks the option's text before CLI11 converts it. An integer
// validator accepts exactly a decimal integer (optional sign, nothing else) within [lo, hi];
// on failure CLI11 throws CLI::ValidationError and the CLI prints one line
// "lcollision: error: --threads: expected a non-negative integer, got 'abc' (see --help)".
// hi defaults to INT_MAX (options stored in an int); pass LLONG_MAX for long long options.
#pragma once
#include <CLI/CLI.hpp>

#include <charconv>
#include <cfloat>
#include <cctype>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <system_error>

namespace lcol::cli {

// Integers in [lo, hi]. `what` describes them for the message ("a non-negative integer"),
// `desc` for --help ("NONNEGATIVE", as CLI11 writes it); `say_max`: name hi in the message
// about a value that is too big.
inline CLI::Validator integer_in(long long lo, long long hi, const std::string& what,
                                 const std::string& desc, bool say_max = true) {
  return CLI::Validator(
      [lo, hi, what, say_max](std::string& s) -> std::string {
        const char* b = s.data();
        const char* e = b + s.size();
        if (b != e && *b == '+') ++b;
        long long v = 0;
        const auto [p, ec] = std::from_chars(b, e, v);
        const std::string got = "got '" + s + "'";
        if (b == e || p != e || (ec != std::errc() && ec != std::errc::result_out_of_range))
          return "expected " + what + ", " + got;
        if (ec == std::errc::result_out_of_range || v > hi)
          return "expected " + what + (say_max ? " of at most " + std::to_string(hi) : "") + ", " +
                 got;
        if (v < lo) return "expected " + what + ", " + got;
        return "";
      },
      desc);
}

// >= 0, stored in an int (or, with hi = LLONG_MAX, a long long).
inline CLI::Validator non_negative_integer(long long hi = INT_MAX) {
  return integer_in(0, hi, "a non-negative integer", "NONNEGATIVE");
}

// >= 1, stored in an int (or, with hi = LLONG_MAX, a long long).
inline CLI::Validator positive_integer(long long hi = INT_MAX) {
  return integer_in(1, hi, "a positive integer", "POSITIVE");
}

// An integer from lo to hi (both included).
inline CLI::Validator integer_from_to(long long lo, long long hi) {
  const std::string range = std::to_string(lo) + " to " + std::to_string(hi);
  return integer_in(lo, hi, "an integer from " + range,
                    "[" + std::to_string(lo) + " - " + std::to_string(hi) + "]", false);
}

// Real numbers in [lo, hi] (options stored in a double, or integers where the range is all
// that matters: CLI11 then rejects a fraction in its conversion). Accepts finite decimal
// numbers that strtod reads in full ("1e-3", "0.5", "2", "+2"); "abc", "nan", "inf", hex
// ("0x10", which strtod reads as 16), leading blanks and out-of-range values get "expected
// WHAT, got 'X'".
inline CLI::Validator number_in(double lo, double hi, const std::string& what, const std::string& desc) {
  return CLI::Validator(
      [lo, hi, what](std::string& s) -> std::string {
        const size_t digits = !s.empty() && (s[0] == '+' || s[0] == '-') ? 1 : 0;
        const bool hex = s.size() > digits + 1 && s[digits] == '0' && (s[digits + 1] == 'x' || s[digits + 1] == 'X');
        if (s.empty() || std::isspace(static_cast<unsigned char>(s[0])) || hex)
          return "expected " + what + ", got '" + s + "'";
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(v) || !(v >= lo && v <= hi))
          return "expected " + what + ", got '" + s + "'";
        return "";
      },
      desc);
}

// >= 0 (a drop-in for CLI::NonNegativeNumber).
inline CLI::Validator non_negative_number() {
  return number_in(0, DBL_MAX, "a non-negative number", "NONNEGATIVE");
}

// > 0 (a drop-in for CLI::PositiveNumber).
inline CLI::Validator positive_number() {
  return number_in(DBL_TRUE_MIN, DBL_MAX, "a positive number", "POSITIVE");
}

// [lo, hi] (a drop-in for CLI::Range(lo, hi)).
inline CLI::Validator number_range(double lo, double hi) {
  char b[96];
  std::snprintf(b, sizeof b, "a number from %g to %g", lo, hi);
  char d[96];
  std::snprintf(d, sizeof d, "[%g - %g]", lo, hi);
  return number_in(lo, hi, b, d);
}

// A seed: a decimal integer from 0 to 2^64 - 1, nothing else (CLI11 itself turns "-1" and
// "18446744073709551616" into 2^64 - 1 without a word, so two different seeds gave one file).
inline CLI::Validator seed_value() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        unsigned long long v = 0;
        const char* b = s.data();
        const char* e = b + s.size();
        const auto [p, ec] = std::from_chars(b, e, v);
        if (b == e || p != e || ec != std::errc())
          return "expected a seed, an integer from 0 to 18446744073709551615, got '" + s + "'";
        return "";
      },
      "UINT64");
}

}  // namespace lcol::cli
