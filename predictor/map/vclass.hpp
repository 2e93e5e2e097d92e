#pragma once
// SUMO's vehicle classes (vClass, SUMO 1.15) and sets of them: what a lane
// admits, and what each agent is. "Vehicle" as a prediction class is any road
// motor class; permissions are per vClass, so a bus-only lane is not a car's.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "predictor/agent_class.hpp"

namespace intentloop {

enum class VClass : std::uint8_t {
  private_, emergency, authority, army, vip, passenger, hov, taxi, bus, coach, delivery, truck, trailer,
  motorcycle, moped, evehicle, custom1, custom2,  // the road motor classes
  bicycle, pedestrian, tram, rail_urban, rail, rail_electric, rail_fast, ship,
};
inline constexpr int kVClassCount = 26;
inline constexpr int kMotorVClassCount = 18;  ///< The first 18 are road motor classes.

/// SUMO's names, in enum order.
inline constexpr std::array<std::string_view, kVClassCount> kVClassNames = {
    "private", "emergency", "authority", "army", "vip", "passenger", "hov", "taxi", "bus", "coach", "delivery", "truck",
    "trailer", "motorcycle", "moped", "evehicle", "custom1", "custom2", "bicycle", "pedestrian", "tram", "rail_urban",
    "rail", "rail_electric", "rail_fast", "ship"};

constexpr std::string_view to_string(VClass v) { return kVClassNames[static_cast<std::size_t>(v)]; }

/// A SUMO name, or one of the deprecated aliases SUMO 1.15 still reads
/// (public_emergency, public_authority, public_transport); nullopt otherwise.
std::optional<VClass> parse_vclass(std::string_view name);

/// An agent's vClass from the name SUMO reports: unknown or empty names count as
/// passenger cars, the class every permission check is made for by default.
VClass vclass_of_agent(std::string_view name);

constexpr bool is_motor(VClass v) { return static_cast<int>(v) < kMotorVClassCount; }

/// The prediction class of a vClass (rail and ships count as vehicles).
constexpr AgentClass agent_class_of(VClass v) {
  return v == VClass::bicycle ? AgentClass::cyclist : v == VClass::pedestrian ? AgentClass::pedestrian : AgentClass::vehicle;
}

/// A set of vClasses, one bit each.
class VClassSet {
 public:
  constexpr VClassSet() = default;
  static constexpr VClassSet all() { return VClassSet((1u << kVClassCount) - 1); }
  static constexpr VClassSet motor() { return VClassSet((1u << kMotorVClassCount) - 1); }
  static constexpr VClassSet of(VClass v) { return VClassSet(bit(v)); }
  /// The set with these bits (bits past the last vClass are dropped).
  static constexpr VClassSet from_bits(std::uint32_t bits) { return VClassSet(bits & all().bits_); }
  /// Every vClass of the given prediction classes: vehicle = the road motor
  /// classes, cyclist = bicycle, pedestrian = pedestrian.
  static VClassSet of_classes(ClassSet classes);

  constexpr bool contains(VClass v) const { return (bits_ & bit(v)) != 0; }
  constexpr bool empty() const { return bits_ == 0; }
  constexpr void insert(VClass v) { bits_ |= bit(v); }
  constexpr void erase(VClass v) { bits_ &= ~bit(v); }
  constexpr VClassSet operator&(VClassSet o) const { return VClassSet(bits_ & o.bits_); }
  constexpr VClassSet operator|(VClassSet o) const { return VClassSet(bits_ | o.bits_); }
  constexpr VClassSet operator~() const { return VClassSet(~bits_ & all().bits_); }
  constexpr bool operator==(const VClassSet&) const = default;
  constexpr std::uint32_t bits() const { return bits_; }

  /// The prediction classes with at least one member here (rail and ships excepted).
  ClassSet agent_classes() const;

 private:
  constexpr explicit VClassSet(std::uint32_t bits) : bits_(bits) {}
  static constexpr std::uint32_t bit(VClass v) { return 1u << static_cast<unsigned>(v); }
  std::uint32_t bits_ = 0;
};

/// SUMO's lane permissions: `allow` wins over `disallow`; with neither,
/// everything is allowed. Both are space-separated vClass lists, "all" allowed;
/// unknown names are ignored.
VClassSet vclasses_from_permissions(const char* allow, const char* disallow);

/// The set as an `allow` list vclasses_from_permissions reads back: "all",
/// or the names in enum order, space-separated ("" for none).
std::string permission_list(VClassSet set);

}  // namespace intentloop
