#pragma once
// What every violation type shares, and the small interface each implements.
// The injector (injector.cpp) picks vehicles by the scenario's rates; a Kind
// decides whether its violation can start on a vehicle, and the Running it
// returns drives the vehicle until the violation is over. Each type lives in
// its own file: illegal_uturn.cpp, lane_cut.cpp, offroad.cpp, speeding.cpp,
// red_light.cpp.

#include <Eigen/Core>

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/traffic/maneuver.hpp"
#include "sim/traffic/violations/injector.hpp"

namespace intentloop::violations {

/// A vehicle's place on a normal vehicle lane.
struct Where {
  LaneId lane = kNoId;
  NodeId node = kNoId;        ///< The lane node level with the vehicle.
  Eigen::Vector2d forward, left;
  double lateral_m = 0.0;    ///< The vehicle's centre left of the lane centreline.
  double remaining_m = 0.0;  ///< Along the lane to its end.
};

/// The road around a vehicle, as the scripted manoeuvres need it. Built once
/// per run from the net.
class Road {
 public:
  Road(const SumoNet& net, double step_s);

  const SumoNet& net() const { return net_; }
  const LaneGraph& graph() const { return net_.graph; }
  double step_s() const { return step_s_; }

  /// Normal vehicle lanes of an edge, right to left; nullptr for none.
  const std::vector<LaneId>* edge_lanes(const std::string& edge) const;
  /// Whether a connection leads from one edge to the other.
  bool connected(const std::string& from_edge, const std::string& to_edge) const;

  /// Where `a` is, when on a normal vehicle lane.
  std::optional<Where> where_is(const AgentState& a) const;
  /// The lane centreline from level with the vehicle to the lane's end.
  std::vector<Eigen::Vector2d> centreline_ahead(const Where& w, const Eigen::Vector2d& centre_m) const;
  /// Whether the lane keeps its heading (within 8 degrees) for `length_m` ahead.
  bool straight_ahead(const Where& w, double length_m) const;
  /// Opposite-direction vehicle lanes of other edges level with `point`, as
  /// (lane, offset to the left of `forward`), nearest first.
  std::vector<std::pair<LaneId, double>> oncoming_lanes(const Eigen::Vector2d& point, const Eigen::Vector2d& forward,
                                                        const std::string& own_edge) const;
  /// Whether a scripted drive meets nobody: every other agent of `frame`, moved
  /// on at its velocity, stays 4 m clear of the path up to 2 s past its end.
  bool path_is_free(const std::vector<Pose>& poses, const Frame& frame, const std::string& self) const;
  /// An agent path_is_free does not keep clear of: the ego a stress event is
  /// aimed at ("" for none).
  void aim_at(std::string agent) { aimed_at_ = std::move(agent); }

 private:
  const SumoNet& net_;
  double step_s_;
  std::unordered_map<std::string, std::vector<LaneId>> edge_lanes_;
  std::set<std::pair<std::string, std::string>> connected_edges_;
  std::string aimed_at_;
};

/// The violations of a run and their phases: what labels the samples.
class RecordBook {
 public:
  /// A new record of `agent` starting at `time_s`; returns its index.
  std::size_t add(const std::string& agent, ViolationType type, double time_s, std::string detail);
  ViolationRecord& at(std::size_t record) { return records_[record]; }

  /// Opens a phase at t; a phase of the same kind that ended less than
  /// `merge_s` ago is reopened instead.
  void open_phase(std::size_t record, ViolationPhase phase, double t, double merge_s = 0.0);
  /// Closes the open phase, if any, at t.
  void close_phase(std::size_t record, double t);
  bool phase_open(std::size_t record) const;
  /// Closes the open phase and ends the record at t, unless it has ended.
  void end(std::size_t record, double t);

  const std::vector<ViolationRecord>& records() const { return records_; }
  /// The earliest phase of `agent` with a step in (time_s, time_s + horizon_s].
  ViolationLabel label(const std::string& agent, double time_s, double horizon_s, double step_s) const;
  /// label() of every agent whose label is not none, sorted by agent.
  std::vector<AgentViolationLabel> labels(double time_s, double horizon_s, double step_s) const;

  std::size_t red_light_misses = 0;  ///< Red-light runs that did not enter on red.

 private:
  // label() over one agent's records.
  ViolationLabel label_of(const std::vector<std::size_t>& records, double time_s, double horizon_s, double step_s) const;

  std::vector<ViolationRecord> records_;
  std::unordered_map<std::string, std::vector<std::size_t>> records_of_;
};

/// A violation in progress.
class Running {
 public:
  explicit Running(std::size_t record) : record_(record) {}
  virtual ~Running() = default;
  /// One step with the vehicle's state in `frame`; false when the violation is over.
  virtual bool advance(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) = 0;
  /// Whether it places the vehicle itself (SUMO's driver is out of the loop).
  virtual bool scripted() const { return false; }
  std::size_t record() const { return record_; }

 private:
  std::size_t record_;
};

/// A violation driven along a scripted path, one pose per step. While it
/// drives, SUMO starts no lane change of the vehicle.
class ScriptedRun : public Running {
 public:
  ScriptedRun(std::size_t record, std::vector<Pose> poses) : Running(record), poses_(std::move(poses)) {}
  /// Opens `phase` and puts the vehicle on the first pose (one step after
  /// `time_s`'s state: it must be the next frame's).
  void start(const std::string& id, ViolationPhase phase, double time_s, SumoSession& session, RecordBook& book);
  bool advance(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) final;
  bool scripted() const final { return true; }

 protected:
  /// Called each step once the path is driven; false when the violation is over.
  virtual bool after_path(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) = 0;
  /// Gives the vehicle back to SUMO's driver and ends the record.
  void hand_back(const std::string& id, double time_s, SumoSession& session, RecordBook& book);
  const std::vector<Pose>& poses() const { return poses_; }

 private:
  std::vector<Pose> poses_;
  std::size_t next_pose_ = 0;
};

/// One violation type: whether, and how, it starts on an eligible vehicle.
class Kind {
 public:
  virtual ~Kind() = default;
  /// Scripted kinds drive a path and start only along the lane (see injector.cpp).
  virtual bool scripted() const = 0;
  /// Starts the violation `spec` on `a` at `w` if it can (recording it in
  /// `book`); nullptr when it cannot start here and now.
  virtual std::unique_ptr<Running> try_start(const ViolationSpec& spec, const AgentState& a, const Where& w, const Frame& frame,
                                             SumoSession& session, RecordBook& book) const = 0;
};

std::unique_ptr<Kind> make_illegal_uturn(const Road& road);
std::unique_ptr<Kind> make_lane_cut(const Road& road);
std::unique_ptr<Kind> make_offroad(const Road& road);
std::unique_ptr<Kind> make_speeding(const Road& road);
std::unique_ptr<Kind> make_red_light(const Road& road);

/// "12.345": three decimals, for the records' details.
std::string fmt3(double v);

}  // namespace intentloop::violations
