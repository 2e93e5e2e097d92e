#pragma once
// Per-agent logs of sampled states (a deque per agent), cut into training/scoring samples:
// one target agent at time t with 11 history steps (t - 1.0 s … t), 80 future
// steps (t + 0.1 s … t + 8.0 s) and the other agents' histories within a radius.

#include <array>
#include <cstdint>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bridge/sumo/sumo_session.hpp"
#include "bridge/data/violation_label.hpp"
#include "common/time_base.hpp"

namespace intentloop {


/// One agent state as stored in samples, map frame. The field order is the
/// dataset's (bridge/data/DATASET.md).
struct StateRow {
  float x_m = 0, y_m = 0, heading_rad = 0, vx_mps = 0, vy_mps = 0, speed_mps = 0, accel_mps2 = 0, length_m = 0, width_m = 0;
};
inline constexpr int kStateFields = 9;
inline constexpr std::array<const char*, kStateFields> kStateFieldNames = {
    "x_m", "y_m", "heading_rad", "vx_mps", "vy_mps", "speed_mps", "accel_mps2", "length_m", "width_m"};

/// An agent's states t - 1.0 s … t: what a prediction at t sees of it.
struct Past {
  std::array<StateRow, kHistorySteps> states{};
  std::array<std::uint8_t, kHistorySteps> valid{};
};

/// An agent's future after t: t + 0.1 s … t + 8.0 s.
struct Future {
  std::array<StateRow, kFutureSteps> states{};
  std::array<std::uint8_t, kFutureSteps> valid{};  ///< 0 where the agent has left the simulation.
};

/// Another agent present at a sample's time. Its states are shared by every
/// sample that sees it at that time, so a scene holds them once.
struct Neighbour {
  std::string id;
  AgentClass agent_class = AgentClass::vehicle;
  std::string vclass;  ///< SUMO's vehicle class; "pedestrian" for persons.
  struct States {
    Past past;      ///< t - 1.0 s … t, with validity.
    Future future;  ///< For the dense-prediction loss and the overlap rate.
  };
  std::shared_ptr<const States> states;
  const Past& past() const { return states->past; }
  const Future& future() const { return states->future; }
};

struct Sample {
  std::string agent_id;
  AgentClass agent_class = AgentClass::vehicle;
  std::string vclass;  ///< SUMO's vehicle class (passenger, bus, delivery, bicycle, ...); "pedestrian" for persons.
  double time_s = 0.0;
  std::uint64_t seed = 0;
  std::string lane_id;  ///< At t.
  Past past;
  std::array<StateRow, kFutureSteps> future{};
  std::array<std::uint8_t, kFutureSteps> future_valid{};  ///< 0 where the agent has left the simulation.
  std::vector<Neighbour> neighbours;                  ///< Sorted by id.
  // Labels (bridge/data/DATASET.md).
  ViolationType violation = ViolationType::none;  ///< Injected violation whose behaviour lies in (t, t + 8 s].
  ViolationPhase violation_phase = ViolationPhase::none;  ///< Which behaviour (the earliest in the window).
  double violation_start_s = std::numeric_limits<double>::quiet_NaN();  ///< When that phase began.
  double deviation_m = std::numeric_limits<double>::quiet_NaN();  ///< GT endpoint to the road graph at t (vehicles).
  /// The target collided within its window (t - 1 s, t + 8 s] with no injected
  /// violator involved: SUMO's own model let two bodies overlap (DATASET.md).
  bool sumo_contact = false;
};

struct SampleCutterParams {
  double step_length_s = 0.1;
  double sample_every_s = 1.0;
  double warmup_s = 0.0;
  double end_s = 0.0;            ///< No sample whose future window would pass this time.
  double neighbour_radius_m = 100.0;
  std::uint64_t seed = 0;
};

/// When samples are cut (steps since the start): from the warm-up on, every
/// sample_every_s, while the 8 s future fits before end_s. A sample at `step`
/// is complete with the frame of step + kFutureSteps.
class SampleSchedule {
 public:
  /// Throws std::invalid_argument for a step length that is not positive.
  explicit SampleSchedule(const SampleCutterParams& params);
  bool is_sample_step(std::int64_t step) const;
  /// Whether the frame of `step` completes the samples at step - kFutureSteps.
  bool completes_samples(std::int64_t step) const { return is_sample_step(step - kFutureSteps); }
  /// The time of `step`, as samples carry it.
  double time_s(std::int64_t step) const { return static_cast<double>(step) * step_length_s_; }

 private:
  double step_length_s_;
  double end_s_;
  std::int64_t every_steps_;
  std::int64_t warmup_steps_;
};

/// Consumes frames in step order and emits each sample as soon as its future
/// window has been simulated. Samples at one time come out sorted by agent id,
/// so the output is deterministic.
class SampleCutter {
 public:
  explicit SampleCutter(SampleCutterParams params);

  /// Adds a frame. Throws std::invalid_argument naming the agent for a non-finite
  /// state, and for frames out of step order.
  void push(const Frame& frame);

  /// Whether samples are cut at `step` (SampleSchedule).
  bool is_sample_step(std::int64_t step) const { return schedule_.is_sample_step(step); }

  /// Samples completed since the last call.
  std::vector<Sample> take_ready();

  /// Samples at `time` for every agent with a full history (futures as known so far).
  std::vector<Sample> samples_at(std::int64_t step) const;

 private:
  struct Entry {
    std::int64_t step;
    StateRow row;
    std::string lane_id;
    std::uint32_t segment;  ///< Teleports so far: a history or future spans one segment only.
  };
  struct AgentLog {
    AgentClass agent_class = AgentClass::vehicle;
    std::string vclass;
    std::deque<Entry> entries;  // consecutive steps are not guaranteed: SUMO may teleport agents away and back
    std::uint32_t segment = 0;
  };

  static const Entry* at(const AgentLog& t, std::int64_t step);
  // The states of `now`'s segment around it: a teleport ends a future and starts a history.
  static Past past_of(const AgentLog& t, const Entry& now);
  static Future future_of(const AgentLog& t, const Entry& now);

  SampleCutterParams params_;
  SampleSchedule schedule_;
  std::int64_t last_step_ = -1;
  std::map<std::string, AgentLog> logs_;
  std::vector<Sample> ready_;
};

}  // namespace intentloop
