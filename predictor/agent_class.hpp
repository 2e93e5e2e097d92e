#pragma once
// The three agent classes the predictor distinguishes, and sets of them.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace intentloop {

enum class AgentClass : std::uint8_t { vehicle = 0, cyclist = 1, pedestrian = 2 };

inline constexpr std::array<AgentClass, 3> kAgentClasses = {AgentClass::vehicle, AgentClass::cyclist,
                                                            AgentClass::pedestrian};

constexpr std::string_view to_string(AgentClass agent_class) {
  switch (agent_class) {
    case AgentClass::vehicle: return "vehicle";
    case AgentClass::cyclist: return "cyclist";
    case AgentClass::pedestrian: return "pedestrian";
  }
  return "unknown";
}

std::optional<AgentClass> parse_agent_class(std::string_view name);

/// A set of agent classes, one bit per class.
class ClassSet {
 public:
  constexpr ClassSet() = default;
  static constexpr ClassSet all() { return ClassSet(0b111); }
  static constexpr ClassSet of(AgentClass c) { return ClassSet(bit(c)); }

  constexpr bool contains(AgentClass c) const { return (bits_ & bit(c)) != 0; }
  constexpr bool empty() const { return bits_ == 0; }
  constexpr void insert(AgentClass c) { bits_ = static_cast<std::uint8_t>(bits_ | bit(c)); }
  constexpr ClassSet operator&(ClassSet other) const { return ClassSet(bits_ & other.bits_); }
  constexpr ClassSet operator|(ClassSet other) const { return ClassSet(bits_ | other.bits_); }
  constexpr bool operator==(const ClassSet&) const = default;
  constexpr std::uint8_t bits() const { return bits_; }

  /// "vehicle cyclist", in class order; "" for the empty set.
  std::string to_string() const;

 private:
  constexpr explicit ClassSet(unsigned bits) : bits_(static_cast<std::uint8_t>(bits)) {}
  static constexpr unsigned bit(AgentClass c) { return 1u << static_cast<unsigned>(c); }
  std::uint8_t bits_ = 0;
};

}  // namespace intentloop
