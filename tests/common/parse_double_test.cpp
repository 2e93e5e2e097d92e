#include "common/parse_double.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace intentloop {
namespace {

// parse_double must be from_chars, bit for bit: same error, same end, same value.
void expect_as_from_chars(const std::string& text) {
  double ours = 1.25, theirs = 1.25;
  const auto a = parse_double(text.data(), text.data() + text.size(), ours);
  const auto b = std::from_chars(text.data(), text.data() + text.size(), theirs);
  ASSERT_EQ(a.ec, b.ec) << "'" << text << "'";
  ASSERT_EQ(a.ptr - text.data(), b.ptr - text.data()) << "'" << text << "'";
  if (a.ec == std::errc()) {
    ASSERT_EQ(std::bit_cast<std::uint64_t>(ours), std::bit_cast<std::uint64_t>(theirs)) << "'" << text << "'";
  }
}

TEST(ParseDouble, IsFromCharsOnEveryFormAndEdge) {
  for (const char* text : {"12", ".5", "5.", "-", "", "-.5", "1e5", "1.5e3", "1.5E-3", "1.2.3", "-0.00", "0.00", "inf", "-nan",
                           "abc", "1.5,2.5", "3.25 4", "0.000000000000001", "123456789012.345", "1234567890123.456",
                           "999999999999999.9", "-9007199254740.993", "00000000000001.5", "+1.5", "1.5x", "0x1.8"}) {
    expect_as_from_chars(text);
  }
}

TEST(ParseDouble, IsFromCharsOnAMillionSumoCoordinates) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> int_digits(1, 10), fraction_digits(1, 8), digit(0, 9), coin(0, 1);
  std::string text;
  for (int i = 0; i < 1'000'000; ++i) {
    text.clear();
    if (coin(rng) != 0) text += '-';
    for (int k = int_digits(rng); k > 0; --k) text += static_cast<char>('0' + digit(rng));
    text += '.';
    for (int k = fraction_digits(rng); k > 0; --k) text += static_cast<char>('0' + digit(rng));
    if (i % 3 == 0) text += ',';
    expect_as_from_chars(text);
  }
}

}  // namespace
}  // namespace intentloop
