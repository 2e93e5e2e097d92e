#pragma once
// Injected rule violations: picks vehicles by the scenario's rates, drives them
// through TraCI (scripted paths for U-turns, lane cuts and off-road stops;
// SUMO's own driver with changed settings for speeding and red lights) and
// keeps the record that labels the samples.

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/traffic/violations/spec.hpp"

namespace intentloop {

/// One injected violation of one vehicle.
struct ViolationRecord {
  std::string agent;
  ViolationType type = ViolationType::none;
  double start_s = 0.0;
  double end_s = std::numeric_limits<double>::infinity();  ///< Infinite while it lasts.
  std::string detail;  ///< What it did, for people: edges, lanes, the light.
  /// The behaviour itself, in time order: what labels samples. Empty when it
  /// never happened (a speeder that never got fast enough, a red-light runner
  /// whose light had turned).
  std::vector<PhaseSpan> phases;
};

struct ViolationLabel {
  ViolationType type = ViolationType::none;
  ViolationPhase phase = ViolationPhase::none;
  double start_s = std::numeric_limits<double>::quiet_NaN();  ///< When the phase began.
};

/// One agent's label (ViolationInjector::labels).
struct AgentViolationLabel {
  std::string agent;
  ViolationLabel label;
};

class ViolationInjector {
 public:
  ViolationInjector(const ViolationsSpec& spec, const SumoNet& net, std::uint64_t seed, double step_length_s);
  ~ViolationInjector();
  ViolationInjector(const ViolationInjector&) = delete;
  ViolationInjector& operator=(const ViolationInjector&) = delete;

  /// Call with each frame as it comes from the session: advances running
  /// violations and starts new ones. The commands take effect in the next step.
  void act(const Frame& frame, SumoSession& session);
  /// Never picks `agent` (the ego, which our planner drives).
  void spare(const std::string& agent);
  /// Starts `type` on `agent` now, if its manoeuvre fits here, aimed at
  /// `target` (the ego): its path keeps clear of everyone but the target. A
  /// lane cut goes to the lane next to it. Uses the scenario's settings for
  /// the type, or its defaults. Recorded and labelled like any other.
  bool start_aimed(ViolationType type, const std::string& agent, const std::string& target, const Frame& frame,
                   SumoSession& session);
  /// Ends what still runs at the end of the run.
  void finish(double time_s);

  const std::vector<ViolationRecord>& records() const;
  /// The earliest violation phase of `agent` that overlaps the window
  /// (time_s, time_s + horizon_s].
  ViolationLabel label(const std::string& agent, double time_s, double horizon_s) const;
  /// label() of every agent labelled in that window, sorted by agent; the
  /// others are unlabelled. The book changes as violations go on, so the
  /// samples at time_s are labelled from this at the step that completes them.
  std::vector<AgentViolationLabel> labels(double time_s, double horizon_s) const;
  /// Whether a scripted violation drives `agent` now (its position is ours, not SUMO's driver's).
  bool scripts(const std::string& agent) const;
  /// Red-light runs whose vehicle did not enter the junction on red after all.
  std::size_t red_light_misses() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace intentloop
