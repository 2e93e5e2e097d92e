#pragma once
// Parsing the decimal numbers of SUMO's files quickly and exactly.

#include <charconv>
#include <cstdint>

namespace intentloop {

// std::from_chars for a double, first trying the form SUMO writes ("-12.34":
// at most 15 digits, no exponent). Such a number is an integer below 2^53
// divided by a power of ten at most 10^15, both exact doubles, so one
// division rounds it correctly (Clinger's fast path): the same bits as
// from_chars, at a fraction of its cost on the ~400,000 coordinates of a
// city net. Anything else goes to from_chars.
inline std::from_chars_result parse_double(const char* first, const char* last, double& value) {
  static constexpr double kPow10[] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
  auto is_digit = [](char c) { return c >= '0' && c <= '9'; };
  const char* p = first;
  const bool negative = p != last && *p == '-';
  if (negative) ++p;
  std::uint64_t mantissa = 0;
  int digits = 0, fraction_digits = 0;
  for (; p != last && is_digit(*p); ++p, ++digits) mantissa = 10 * mantissa + static_cast<unsigned>(*p - '0');
  const bool integer_part = digits > 0;
  if (p != last && *p == '.') {
    for (++p; p != last && is_digit(*p); ++p, ++digits, ++fraction_digits) mantissa = 10 * mantissa + static_cast<unsigned>(*p - '0');
  }
  const bool unusual = p != last && (*p == 'e' || *p == 'E' || *p == '.');
  if (!integer_part || fraction_digits == 0 || digits > 15 || unusual) return std::from_chars(first, last, value);
  const double magnitude = static_cast<double>(mantissa) / kPow10[fraction_digits];
  value = negative ? -magnitude : magnitude;
  return {p, std::errc()};
}

}  // namespace intentloop
