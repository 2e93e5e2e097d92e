#include "bridge/data/violation_label.hpp"

namespace intentloop {
namespace {
constexpr std::array<std::string_view, kViolationTypeCount> kNames = {"none",     "illegal_uturn", "lane_cut",
                                                                      "offroad",  "speeding",      "red_light"};
}  // namespace

constexpr std::array<std::string_view, kViolationPhaseCount> kPhaseNames = {"none",   "manoeuvre",  "leave_road",
                                                                            "parked", "over_limit", "red_entry"};

std::string_view to_string(ViolationPhase phase) { return kPhaseNames.at(static_cast<std::size_t>(phase)); }

std::optional<ViolationPhase> violation_phase_from_string(std::string_view name) {
  for (std::size_t i = 0; i < kPhaseNames.size(); ++i) {
    if (kPhaseNames[i] == name) return static_cast<ViolationPhase>(i);
  }
  return std::nullopt;
}

std::string_view to_string(ViolationType type) { return kNames.at(static_cast<std::size_t>(type)); }

std::optional<ViolationType> violation_from_string(std::string_view name) {
  for (std::size_t i = 0; i < kNames.size(); ++i) {
    if (kNames[i] == name) return static_cast<ViolationType>(i);
  }
  return std::nullopt;
}

}  // namespace intentloop
