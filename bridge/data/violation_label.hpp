#pragma once
// The rule violations that the sim injects, as the labels samples carry.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace intentloop {

/// Stored as uint8 in datasets (bridge/data/DATASET.md): keep the values.
enum class ViolationType : std::uint8_t { none = 0, illegal_uturn = 1, lane_cut = 2, offroad = 3, speeding = 4, red_light = 5 };
inline constexpr int kViolationTypeCount = 6;
inline constexpr std::array<ViolationType, 5> kInjectedViolations = {
    ViolationType::illegal_uturn, ViolationType::lane_cut, ViolationType::offroad, ViolationType::speeding,
    ViolationType::red_light};

/// "none", "illegal_uturn", "lane_cut", "offroad", "speeding", "red_light".
std::string_view to_string(ViolationType type);
std::optional<ViolationType> violation_from_string(std::string_view name);

/// What a violating vehicle was doing: the behaviour that labels samples.
/// Stored as uint8 in datasets (bridge/data/DATASET.md): keep the values.
enum class ViolationPhase : std::uint8_t {
  none = 0,
  manoeuvre = 1,   ///< illegal_uturn, lane_cut: the scripted drive.
  leave_road = 2,  ///< offroad: the drive off the road, up to the stop.
  parked = 3,      ///< offroad: standing off the road.
  over_limit = 4,  ///< speeding: above the limit by the labelling threshold.
  red_entry = 5,   ///< red_light: from entering the junction on red until leaving it.
};
inline constexpr int kViolationPhaseCount = 6;

/// "none", "manoeuvre", "leave_road", "parked", "over_limit", "red_entry".
std::string_view to_string(ViolationPhase phase);
std::optional<ViolationPhase> violation_phase_from_string(std::string_view name);

/// One phase of one injected violation, [start_s, end_s].
struct PhaseSpan {
  ViolationPhase phase = ViolationPhase::none;
  double start_s = 0.0;
  double end_s = 0.0;
};

}  // namespace intentloop
