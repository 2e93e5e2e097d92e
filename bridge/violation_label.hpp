#pragma once
// The rule violations that the sim injects, as the labels samples carry.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace intentloop {

/// Stored as uint8 in datasets (bridge/DATASET.md): keep the values.
enum class ViolationType : std::uint8_t { none = 0, illegal_uturn = 1, lane_cut = 2, offroad = 3, speeding = 4, red_light = 5 };
inline constexpr int kViolationTypeCount = 6;
inline constexpr std::array<ViolationType, 5> kInjectedViolations = {
    ViolationType::illegal_uturn, ViolationType::lane_cut, ViolationType::offroad, ViolationType::speeding,
    ViolationType::red_light};

/// "none", "illegal_uturn", "lane_cut", "offroad", "speeding", "red_light".
std::string_view to_string(ViolationType type);
std::optional<ViolationType> violation_from_string(std::string_view name);

}  // namespace intentloop
