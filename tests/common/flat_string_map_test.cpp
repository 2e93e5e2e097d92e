#include "common/flat_string_map.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace intentloop {
namespace {

TEST(FlatStringMap, FindsEveryKeyItWasGivenAndNoOther) {
  std::vector<std::string> keys;
  for (int i = 0; i < 5000; ++i) keys.push_back("edge_" + std::to_string(i * 7919 % 100003) + (i % 3 == 0 ? "_long_suffix" : ""));
  keys.push_back("");  // an empty id is a key too
  FlatStringMap<int> map;  // not reserved: it grows
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const auto [value, added] = map.try_emplace(keys[i], static_cast<int>(i));
    ASSERT_TRUE(added) << keys[i];
    ASSERT_EQ(*value, static_cast<int>(i));
  }
  EXPECT_EQ(map.size(), keys.size());
  for (std::size_t i = 0; i < keys.size(); ++i) {
    const int* value = map.find(keys[i]);
    ASSERT_NE(value, nullptr) << keys[i];
    EXPECT_EQ(*value, static_cast<int>(i));
  }
  EXPECT_EQ(map.find("edge_"), nullptr);
  EXPECT_EQ(map.find("edge_0_long_suffi"), nullptr);
  EXPECT_EQ(FlatStringMap<int>().find("x"), nullptr);
}

TEST(FlatStringMap, ASecondInsertKeepsTheFirstValue) {
  FlatStringMap<int> map;
  map.reserve(2);
  const std::string a = "a_0", same = "a_0";
  EXPECT_TRUE(map.try_emplace(a, 1).second);
  const auto [value, added] = map.try_emplace(same, 2);
  EXPECT_FALSE(added);
  EXPECT_EQ(*value, 1);
  EXPECT_EQ(map.size(), 1u);
}

}  // namespace
}  // namespace intentloop
