#pragma once
// `intentloop drive`: one closed-loop run. SUMO drives everyone but the ego;
// our planner drives the ego (SUMO's speed and lane-change control of it off),
// asking a predictor about the agents near it at every 0.1 s tick, and the run
// is scored with the closed-loop metrics (sim/ego/EGO.md).

#include <cstdint>
#include <filesystem>
#include <string>

#include "bridge/sumo/sumo_session.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "sim/ego/closed_loop_metrics.hpp"
#include "sim/ego/oracle.hpp"
#include "sim/scenario/scenario.hpp"

namespace intentloop {

/// Reference predictors beside make_predictor's: "none" sees the agents where
/// they are now, standing still (an ego that reacts only to the current state);
/// "oracle" sees, as each agent's one mode, the future SUMO is about to produce
/// with the ego on IDM's plan (libsumo only: a fork of the process steps ahead).
inline constexpr const char* kOraclePredictor = "oracle";
/// Not a predictor: the ego driven by SUMO's own driver (its default speed and
/// lane-change modes, no planner, no predictions), the reference a sweep
/// weighs progress against (nuPlan's expert).
inline constexpr const char* kExpertPredictor = "expert";
inline constexpr const char* kDrivePredictorNames = "cv, ctra, intent-kinematic, none, oracle, expert";

/// The names that are no predictor of make_predictor's: none, oracle, expert.
bool is_reference_arm(const std::string& name);

struct DriveOptions {
  std::string predictor = "intent-kinematic";
  IntentMode intents = IntentMode::mixed;
  std::filesystem::path static_intents;  ///< Empty: the built-in set.
  SessionOptions session;
  std::filesystem::path cache_dir = "build/cache";
  bool progress = true;
  ClosedLoopThresholds thresholds;
  /// The oracle looks ahead again once the ego has left the plan of its last
  /// look-ahead by more than these, or after so many ticks; in between, that
  /// future holds (shifted by the ticks since).
  OracleTolerances oracle;
  /// Also write the run as a video here (.mp4 or .gif, sim/viz/replay.hpp); empty: none.
  std::filesystem::path replay;
  /// Recorded in closed_loop.json, so `intentloop replay` can drive the run again:
  /// the violation scale and duration the CLI applied to the scenario (negative: its own).
  double violation_scale = 1.0;
  double duration_override_s = -1.0;
};

struct DriveSummary {
  bool departed = false, arrived = false;
  double distance_m = 0.0;  ///< Driven along its path.
  ClosedLoopScore score;    ///< progress and making_progress are 1 here: a report sets them against a reference run.
  std::size_t at_fault_collisions = 0, collisions = 0, hard_brakes = 0, conflict_brakes = 0, false_alarm_brakes = 0;
  double min_ttc_s = -1.0;  ///< Negative when no track ever came within the TTC horizon.
};

/// Runs `scenario` (it must have an `ego:` section) for one seed, writing
/// closed_loop.json and ego.csv into out_dir atomically at the end; a failed
/// run writes neither. Throws ScenarioError without an ego section, and
/// std::runtime_error naming the ego when it never enters.
DriveSummary drive_closed_loop(const Scenario& scenario, std::uint64_t seed, const DriveOptions& options,
                               const std::filesystem::path& out_dir);

}  // namespace intentloop
