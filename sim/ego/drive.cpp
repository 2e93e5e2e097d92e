#include "sim/ego/drive.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <cstring>

#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "common/atomic_file.hpp"
#include "common/content_hash.hpp"
#include "predictor/intents/static_intents.hpp"
#include "predictor/map/vclass.hpp"
#include "sim/traffic/corner_speed.hpp"
#include "sim/ego/jaywalker.hpp"
#include "sim/ego/oracle.hpp"
#include "sim/ego/pdm_planner.hpp"
#include "sim/viz/replay.hpp"
#include "sim/ego/right_of_way.hpp"
#include "sim/ego/route_path.hpp"
#include "sim/eval/live_scoring.hpp"
#include "common/progress.hpp"
#include "sim/traffic/violations/injector.hpp"
#include "common/read_file.hpp"

namespace intentloop {
namespace {

// The last 11 states of every agent present, for the predictor's histories.
class Histories {
 public:
  void push(const Frame& frame) {
    for (const AgentState& a : frame.agents) {
      auto& q = states_[a.id];
      q.push_back({frame.step, a});
      if (q.size() > static_cast<std::size_t>(kHistorySteps)) q.pop_front();
    }
    // Agents gone for longer than a history can forget theirs.
    for (auto it = states_.begin(); it != states_.end();) {
      if (frame.step - it->second.back().first >= kHistorySteps) it = states_.erase(it);
      else ++it;
    }
  }

  AgentHistory history(const AgentState& now, std::int64_t step) const {
    AgentHistory h;
    h.id = now.id;
    h.agent_class = now.agent_class;
    h.vclass = vclass_of_agent(now.vclass);
    h.length_m = now.length_m;
    h.width_m = now.width_m;
    for (const auto& [s, a] : states_.at(now.id)) {
      const std::int64_t k = kHistorySteps - 1 - (step - s);
      if (k < 0 || k >= kHistorySteps) continue;
      const auto i = static_cast<std::size_t>(k);
      h.xy[i] = a.centre_m;
      h.heading_rad[i] = a.heading_rad;
      h.speed_mps[i] = a.speed_mps;
      h.valid[i] = true;
    }
    return h;
  }

 private:
  std::map<std::string, std::deque<std::pair<std::int64_t, AgentState>>> states_;
};

// Asks the run's predictor about the agents near the ego; "none" sees them
// standing where they are.
class NearPredictor {
 public:
  NearPredictor(const LaneGraph& graph, const DriveOptions& o)
      : generator_(graph, o.static_intents.empty() ? default_static_intents() : load_static_intents(o.static_intents)),
        name_(o.predictor) {
    if (!is_reference_arm(name_)) predictor_ = make_predictor(name_, generator_, o.intents);
  }

  std::vector<PredictedAgent> predict(Scene scene) const {
    std::vector<PredictedAgent> out;
    if (scene.targets.empty()) return out;
    std::vector<TargetPrediction> predictions;
    if (predictor_) {
      predictions = predictor_->predict(scene);
    } else {
      for (std::size_t t : scene.targets) {
        Trajectory standing;
        standing.xy.fill(scene.agents[t].xy[kHistorySteps - 1]);
        predictions.push_back({t, {standing}, std::nullopt});
      }
    }
    for (TargetPrediction& p : predictions) {
      const AgentHistory& a = scene.agents.at(p.agent);
      out.push_back({a.id, a.length_m, a.width_m, a.heading_rad[kHistorySteps - 1], std::move(p)});
    }
    return out;
  }

 private:
  IntentGenerator generator_;
  std::string name_;
  std::unique_ptr<Predictor> predictor_;
};

OtherStep other_of(const AgentState& a) {
  return {BoxState(a), a.id, a.agent_class};
}

// The tightest obstacle ahead: the leader, or the stop line of a red (or a
// yellow it can still stop for) light.
std::optional<Obstacle> obstacle_ahead(SumoSession& session, const Frame& frame, const AgentState& ego, const PlannerParams& p) {
  std::optional<Obstacle> best;
  const auto leader = session.leader(kEgoId, 150.0);
  if (leader) {
    double speed = 0.0;
    for (const AgentState& a : frame.agents) {
      if (a.id == leader->id) speed = a.speed_mps;
    }
    // SUMO's gap already leaves out the ego's minGap, which IDM counts itself.
    best = Obstacle{leader->gap_m + p.min_gap_m, speed, "leader " + leader->id, leader->id};
  }
  for (const NextSignal& s : session.next_signals(kEgoId)) {

    const bool red = s.state == 'r' || s.state == 'u';
    const bool stoppable_yellow = s.state == 'y' && ego.speed_mps * ego.speed_mps < 2.0 * p.comfortable_decel_mps2 * s.distance_m;
    if ((red || stoppable_yellow) && (!best || s.distance_m < best->gap_m)) {
      // The leader, if any, stays the one the conflict check leaves to IDM.
      best = Obstacle{s.distance_m, 0.0, std::string("red light ") + s.traffic_light, leader ? leader->id : ""};
    }
    break;  // only the next light matters
  }
  return best;
}

// Whether `p` lies inside the polygon (even-odd rule).
bool inside(const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& p) {
  bool in = false;
  for (std::size_t i = 0, j = polygon.size() - 1; i < polygon.size(); j = i++) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[j];
    if ((a.y() > p.y()) != (b.y() > p.y()) && p.x() < a.x() + (p.y() - a.y()) * (b.x() - a.x()) / (b.y() - a.y())) in = !in;
  }
  return in;
}

// The drivable-area check of nuPlan: every corner, moved the margin inwards,
// on a lane the ego may use or inside a junction.
bool corners_on_road(const SumoNet& net, const AgentState& ego, VClass vclass, double margin_m) {
  const Eigen::Vector2d f(std::cos(ego.heading_rad), std::sin(ego.heading_rad)), l(-f.y(), f.x());
  const double hl = std::max(0.0, 0.5 * ego.length_m - margin_m), hw = std::max(0.0, 0.5 * ego.width_m - margin_m);
  for (const double a : {-1.0, 1.0}) {
    for (const double b : {-1.0, 1.0}) {
      const Eigen::Vector2d corner = ego.centre_m + a * hl * f + b * hw * l;
      if (net.graph.is_drivable(corner, vclass)) continue;
      if (std::none_of(net.junction_shapes.begin(), net.junction_shapes.end(),
                       [&](const std::vector<Eigen::Vector2d>& j) { return inside(j, corner); })) {
        return false;
      }
    }
  }
  return true;
}

// The event's cutter when it is in a lane beside the ego, ahead within the
// event's gaps, on a road with two lanes this way (so the cut goes to the ego's).
std::optional<std::pair<std::string, double>> cut_in_candidate(const Frame& frame, const AgentState& ego, const Lane& ego_lane,
                                                                const LaneGraph& graph, const CutInSpec& c) {
  std::optional<std::pair<std::string, double>> best;
  const Eigen::Vector2d forward(std::cos(ego.heading_rad), std::sin(ego.heading_rad));
  for (const LaneId side : {ego_lane.left.lane, ego_lane.right.lane}) {
    if (side == kNoId) continue;
    const Lane& beside = graph.lane(side);
    const LaneId across = beside.left.lane == kNoId ? beside.right.lane : beside.left.lane;
    if (beside.left.lane != kNoId && beside.right.lane != kNoId) continue;  // three lanes or more: the cut could go elsewhere
    if (across != graph.find_lane(ego_lane.id)) continue;
    for (const AgentState& a : frame.agents) {
      if (a.id != kCutInId || a.lane_id != beside.id || a.speed_mps < c.min_speed_mps) continue;
      const double gap = (a.centre_m - ego.centre_m).dot(forward) - 0.5 * (a.length_m + ego.length_m);
      if (gap >= c.min_gap_m && gap <= c.max_gap_m && (!best || gap < best->second)) best = std::make_pair(a.id, gap);
    }
  }
  return best;
}

// What one tick of the run keeps.
struct TickRecord {
  EgoStep ego;
  EgoCommand command;
  std::string lane_id;
  std::string obstacle;  // what IDM followed ("" on a free road)
  std::string proposal;  // the proposal planner's choice ("idm 0.6", "stop", "emergency"); "" for conflict-stop
  double lateral_offset_m = 0.0;  // the ego's centre off its route's centreline, as planned (left positive)
  bool way_free = true;  // no red light, no leader within IDM's standstill gap (and a metre)
};

// Everything the run collects until it is scored.
// A stress event that happened.
struct EventRecord {
  std::string type;   // cut_in, oncoming_uturn, red_light_runner
  double time_s = 0.0;
  std::string agent;
  double gap_m = 0.0;  // cut_in: ahead of the ego, bumper to bumper; the others: the distance the event was chosen at
  double window_s = 10.0;
};

struct RunLog {
  std::vector<EventRecord> events;
  std::vector<TickRecord> ticks;
  std::vector<std::vector<OtherStep>> others;  // per tick, within 150 m of the ego
  std::vector<ConflictBrake> brakes;
  double distance_m = 0.0;
  bool departed = false, arrived = false;
};

// An oncoming vehicle ahead of the ego, on the road's other side, within the distances.
std::optional<std::pair<std::string, double>> oncoming_candidate(const Frame& frame, const AgentState& ego, const AimedEventSpec& e) {
  std::optional<std::pair<std::string, double>> best;
  const Eigen::Vector2d f(std::cos(ego.heading_rad), std::sin(ego.heading_rad));
  for (const AgentState& a : frame.agents) {
    if (a.agent_class != AgentClass::vehicle || a.id == kEgoId || a.speed_mps < 3.0) continue;
    const Eigen::Vector2d rel = a.centre_m - ego.centre_m;
    const double ahead = rel.dot(f), lateral = std::abs(f.x() * rel.y() - f.y() * rel.x());
    const bool facing = std::cos(a.heading_rad - ego.heading_rad) < -0.85;
    if (facing && lateral < 12.0 && ahead >= e.min_distance_m && ahead <= e.max_distance_m && (!best || ahead < best->second)) {
      best = std::make_pair(a.id, ahead);
    }
  }
  return best;
}

// Vehicles that have red at the junction whose green the ego is about to
// take, nearest their stop line first.
std::vector<std::pair<std::string, double>> red_light_candidates(SumoSession& session, const Frame& frame, const AgentState& ego,
                                                                 const AimedEventSpec& e) {
  std::vector<std::pair<std::string, double>> out;
  const std::vector<NextSignal> mine = session.next_signals(kEgoId);
  if (mine.empty() || (mine.front().state != 'g' && mine.front().state != 'G')) return out;
  if (mine.front().distance_m < e.min_distance_m || mine.front().distance_m > e.max_distance_m) return out;
  for (const AgentState& a : frame.agents) {
    if (a.agent_class != AgentClass::vehicle || a.id == kEgoId || (a.centre_m - ego.centre_m).norm() > 120.0) continue;
    const std::vector<NextSignal> theirs = session.next_signals(a.id);
    if (theirs.empty() || theirs.front().traffic_light != mine.front().traffic_light || theirs.front().state != 'r') continue;
    out.emplace_back(a.id, theirs.front().distance_m);
  }
  std::sort(out.begin(), out.end(), [](const auto& x, const auto& y) { return x.second < y.second || (x.second == y.second && x.first < y.first); });
  return out;
}

bool has_event(const RunLog& log, const std::string& type) {
  return std::any_of(log.events.begin(), log.events.end(), [&](const EventRecord& e) { return e.type == type; });
}

// Starts each of the ego's stress events once, when its moment comes.
void trigger_events(const EgoSpec& spec, const Frame& frame, const AgentState& ego, const Lane& on, const SumoNet& net,
                    SumoSession& session, ViolationInjector& injector, RunLog& log) {
  const double t = frame.time_s;
  if (on.function != LaneFunction::normal) return;
  if (spec.cut_in && !has_event(log, "cut_in") && t >= std::max(0.0, spec.cut_in->after_s) &&
      ego.speed_mps >= spec.cut_in->min_ego_speed_mps) {
    const auto c = cut_in_candidate(frame, ego, on, net.graph, *spec.cut_in);
    if (c && injector.start_aimed(ViolationType::lane_cut, c->first, kEgoId, frame, session)) {
      log.events.push_back({"cut_in", t, c->first, c->second, spec.cut_in->window_s});
    }
  }
  if (spec.oncoming_uturn && !has_event(log, "oncoming_uturn") && t >= spec.oncoming_uturn->after_s) {
    const auto c = oncoming_candidate(frame, ego, *spec.oncoming_uturn);
    if (c && injector.start_aimed(ViolationType::illegal_uturn, c->first, kEgoId, frame, session)) {
      log.events.push_back({"oncoming_uturn", t, c->first, c->second, spec.oncoming_uturn->window_s});
    }
  }
  if (spec.red_light_runner && !has_event(log, "red_light_runner") && t >= spec.red_light_runner->after_s) {
    for (const auto& [id, distance] : red_light_candidates(session, frame, ego, *spec.red_light_runner)) {
      if (injector.start_aimed(ViolationType::red_light, id, kEgoId, frame, session)) {
        log.events.push_back({"red_light_runner", t, id, distance, spec.red_light_runner->window_s});
        break;
      }
    }
  }
}

Scene scene_near_ego(const Frame& frame, const Histories& histories, const AgentState& ego, const SumoNet& net, double radius_m) {
  Scene scene;
  scene.time_s = frame.time_s;
  for (const AgentState& a : frame.agents) {
    const bool is_ego = a.id == kEgoId;
    if (!is_ego && (a.centre_m - ego.centre_m).norm() > radius_m) continue;
    if (is_ego) scene.ego = scene.agents.size();
    else scene.targets.push_back(scene.agents.size());
    scene.agents.push_back(histories.history(a, frame.step));
  }
  scene.signals = signal_link_states(net, frame);
  return scene;
}


nlohmann::json collision_json(const Collision& c) {
  return {{"time_s", c.time_s}, {"agent", c.agent}, {"class", to_string(c.agent_class)}, {"kind", to_string(c.kind)},
          {"at_fault", c.at_fault}, {"other_had_to_yield", c.other_had_to_yield}, {"ego_speed_mps", c.ego_speed_mps}};
}

}  // namespace

namespace {

// The ticks as liveness reads them: where the ego stands, and what it brakes for.
std::vector<LivenessTick> liveness_ticks(const RunLog& log) {
  std::vector<LivenessTick> out;
  for (std::size_t i = 0; i < log.ticks.size(); ++i) {
    const TickRecord& r = log.ticks[i];
    LivenessTick k{r.ego.time_s, r.ego.speed_mps, junction_of_internal_lane(r.lane_id), r.way_free, "", 0.0};
    if (r.command.braking_for_conflict && r.command.conflict) {
      k.braking_for = r.command.conflict->agent;
      k.braking_for_speed_mps = std::numeric_limits<double>::infinity();  // out of sight: not known to stand
      for (const OtherStep& o : log.others[i]) {
        if (o.id == k.braking_for) k.braking_for_speed_mps = o.speed_mps;
      }
    }
    out.push_back(std::move(k));
  }
  return out;
}

// What a run and each of its event windows are scored by.
struct WindowMetrics {
  std::vector<Collision> collisions;
  std::size_t at_fault_collisions = 0;
  std::optional<double> min_ttc_s;
  std::size_t hard_brakes = 0;
};

WindowMetrics window_metrics(const std::vector<EgoStep>& ego, const std::vector<std::vector<OtherStep>>& others,
                             const ClosedLoopThresholds& t) {
  WindowMetrics w;
  w.collisions = find_collisions(ego, others, t);
  for (const Collision& c : w.collisions) w.at_fault_collisions += c.at_fault ? 1 : 0;
  for (std::size_t i = 0; i < ego.size(); ++i) {
    const auto ttc = time_to_collision_s(ego[i], others[i], t);
    if (ttc && (!w.min_ttc_s || *ttc < *w.min_ttc_s)) w.min_ttc_s = ttc;
  }
  w.hard_brakes = static_cast<std::size_t>(count_hard_brakes(ego, t));
  return w;
}

nlohmann::json or_null(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(nullptr); }

// A brake was a false alarm when the agent's simulated future never met the plan it braked on.
std::vector<bool> false_alarms(const RunLog& log, const std::vector<EgoStep>& ego, const PlannerParams& planner, nlohmann::json& brakes) {
  std::map<std::int64_t, std::size_t> tick_of;
  for (std::size_t i = 0; i < ego.size(); ++i) tick_of[tick_index(ego[i].time_s)] = i;
  brakes = nlohmann::json::array();
  std::vector<bool> out;
  for (const ConflictBrake& b : log.brakes) {
    std::vector<std::optional<OtherStep>> future(kFutureSteps);
    for (int k = 0; k < kFutureSteps; ++k) {
      const auto it = tick_of.find(tick_index(b.time_s) + k + 1);
      if (it == tick_of.end()) continue;
      for (const OtherStep& o : log.others[it->second]) {
        if (o.id == b.agent) future[static_cast<std::size_t>(k)] = o;
      }
    }
    const bool real = conflict_happened(b, future, planner);
    out.push_back(!real);
    brakes.push_back({{"time_s", b.time_s}, {"agent", b.agent}, {"false_alarm", !real}});
  }
  return out;
}

struct EventTotals {
  std::size_t at_fault_collisions = 0, hard_brakes = 0;
  std::optional<double> min_ttc_s;
};

// Each stress event's window: the run's metrics from its start for window_s.
nlohmann::json event_windows(const RunLog& log, const std::vector<EgoStep>& ego, const std::vector<bool>& false_alarm,
                             const ClosedLoopThresholds& t, EventTotals& totals) {
  nlohmann::json events = nlohmann::json::array();
  for (const EventRecord& ev : log.events) {
    auto inside = [&](double time_s) { return time_s + 1e-9 >= ev.time_s && time_s < ev.time_s + ev.window_s; };
    std::vector<EgoStep> e;
    std::vector<std::vector<OtherStep>> o;
    for (std::size_t i = 0; i < ego.size(); ++i) {
      if (!inside(ego[i].time_s)) continue;
      e.push_back(ego[i]);
      o.push_back(log.others[i]);
    }
    const WindowMetrics w = window_metrics(e, o, t);
    std::size_t in_window = 0, alarms = 0;
    for (std::size_t b = 0; b < log.brakes.size(); ++b) {
      if (!inside(log.brakes[b].time_s)) continue;
      ++in_window;
      alarms += false_alarm[b] ? 1 : 0;
    }
    totals.at_fault_collisions += w.at_fault_collisions;
    totals.hard_brakes += w.hard_brakes;
    if (w.min_ttc_s && (!totals.min_ttc_s || *w.min_ttc_s < *totals.min_ttc_s)) totals.min_ttc_s = w.min_ttc_s;
    events.push_back({{"type", ev.type}, {"time_s", ev.time_s}, {"agent", ev.agent}, {"gap_m", ev.gap_m}, {"window_s", ev.window_s},
                      {"at_fault_collisions", w.at_fault_collisions}, {"min_ttc_s", or_null(w.min_ttc_s)},
                      {"hard_brakes", w.hard_brakes}, {"conflict_brakes", in_window}, {"false_alarm_brakes", alarms}});
  }
  return events;
}

nlohmann::json liveness_json(const Liveness& live) {
  nlohmann::json deadlocks = nlohmann::json::array();
  for (const Deadlock& d : live.deadlocks) {
    deadlocks.push_back({{"start_s", d.start_s}, {"end_s", d.end_s}, {"agent", d.agent}, {"junction", d.junction}});
  }
  return {{"standing_free_s", live.standing_free_s}, {"longest_junction_standstill_s", live.longest_junction_standstill_s},
          {"longest_standstill_junction", live.longest_standstill_junction}, {"deadlocks", deadlocks}};
}

// nuPlan's multipliers and weighted parts of the run's score.
ClosedLoopScore score_parts(const std::vector<EgoStep>& ego, const WindowMetrics& run, const ComfortResult& comfort,
                            const ClosedLoopThresholds& t) {
  ClosedLoopScore parts;
  parts.no_at_fault_collisions = run.at_fault_collisions > 0 ? 0.0 : 1.0;
  parts.drivable_area = std::all_of(ego.begin(), ego.end(), [](const EgoStep& e) { return e.corners_on_road; }) ? 1.0 : 0.0;
  parts.driving_direction = driving_direction_compliance(ego, t);
  parts.ttc_within_bound = !run.min_ttc_s || *run.min_ttc_s >= t.ttc_bound_s ? 1.0 : 0.0;
  parts.speed_limit = speed_limit_compliance(ego, t);
  parts.comfort = comfort.comfortable ? 1.0 : 0.0;
  return parts;
}

nlohmann::json metrics_json(const DriveSummary& s, const WindowMetrics& run, const ComfortResult& comfort, const ClosedLoopScore& parts,
                            std::size_t events, const EventTotals& ev, const Liveness& live) {
  return {{"at_fault_collisions", s.at_fault_collisions},
          {"collisions", s.collisions},
          {"min_ttc_s", or_null(run.min_ttc_s)},
          {"hard_brakes", s.hard_brakes},
          {"conflict_brakes", s.conflict_brakes},
          {"false_alarm_brakes", s.false_alarm_brakes},
          {"comfort_worst", comfort.worst},
          {"no_at_fault_collisions", parts.no_at_fault_collisions},
          {"drivable_area", parts.drivable_area},
          {"driving_direction", parts.driving_direction},
          {"ttc_within_bound", parts.ttc_within_bound},
          {"speed_limit", parts.speed_limit},
          {"comfort", parts.comfort},
          {"score_without_progress", s.score.score},
          {"events", events},
          {"event_at_fault_collisions", ev.at_fault_collisions},
          {"event_min_ttc_s", or_null(ev.min_ttc_s)},
          {"event_hard_brakes", ev.hard_brakes},
          {"standing_free_s", live.standing_free_s},
          {"longest_junction_standstill_s", live.longest_junction_standstill_s},
          {"deadlocks", live.deadlocks.size()}};
}

DriveSummary score_run(const RunLog& log, const DriveOptions& options, const PlannerParams& planner, nlohmann::json& out) {
  const ClosedLoopThresholds& t = options.thresholds;
  std::vector<EgoStep> ego;
  for (const TickRecord& r : log.ticks) ego.push_back(r.ego);
  const WindowMetrics run = window_metrics(ego, log.others, t);
  const ComfortResult comfort = comfort_of(ego, t);
  const Liveness live = liveness_of(liveness_ticks(log), t);
  nlohmann::json brakes;
  const std::vector<bool> false_alarm = false_alarms(log, ego, planner, brakes);
  DriveSummary s;
  s.departed = log.departed;
  s.arrived = log.arrived;
  s.distance_m = log.distance_m;
  s.conflict_brakes = log.brakes.size();
  s.false_alarm_brakes = static_cast<std::size_t>(std::count(false_alarm.begin(), false_alarm.end(), true));
  s.collisions = run.collisions.size();
  s.at_fault_collisions = run.at_fault_collisions;
  s.hard_brakes = run.hard_brakes;
  s.min_ttc_s = run.min_ttc_s ? *run.min_ttc_s : -1.0;
  const ClosedLoopScore parts = score_parts(ego, run, comfort, t);
  s.score = combine_score(parts);
  EventTotals totals;
  out["events"] = event_windows(log, ego, false_alarm, t, totals);
  nlohmann::json cs = nlohmann::json::array();
  for (const Collision& c : run.collisions) cs.push_back(collision_json(c));
  out["ego"] = {{"departed", s.departed}, {"arrived", s.arrived}, {"distance_m", s.distance_m},
                {"driven_s", ego.empty() ? 0.0 : ego.back().time_s - ego.front().time_s}};
  out["collisions"] = cs;
  out["liveness"] = liveness_json(live);
  out["conflict_brakes"] = brakes;
  out["metrics"] = metrics_json(s, run, comfort, parts, log.events.size(), totals, live);
  return s;
}

std::string ego_csv(const RunLog& log) {
  std::ostringstream csv;
  csv.precision(10);
  csv << "time_s,x_m,y_m,heading_rad,speed_mps,accel_cmd_mps2,idm_accel_mps2,braking_for_conflict,conflict_agent,lane_id,"
         "idm_obstacle,corners_on_road,proposal,lateral_offset_m\n";
  for (const TickRecord& r : log.ticks) {
    csv << r.ego.time_s << ',' << r.ego.centre_m.x() << ',' << r.ego.centre_m.y() << ',' << r.ego.heading_rad << ','
        << r.ego.speed_mps << ',' << r.command.accel_mps2 << ',' << r.command.idm_accel_mps2 << ','
        << (r.command.braking_for_conflict ? 1 : 0) << ',' << (r.command.conflict ? r.command.conflict->agent : "") << ','
        << r.lane_id << ',' << r.obstacle << ',' << (r.ego.corners_on_road ? 1 : 0) << ',' << r.proposal << ',' << r.lateral_offset_m << '\n';
  }
  return csv.str();
}

}  // namespace

namespace {

// The run's injected violations, the events' included: what the ego met.
nlohmann::json violations_json(ViolationInjector* injector, double end_s) {
  nlohmann::json out = nlohmann::json::array();
  if (!injector) return out;
  injector->finish(end_s);
  for (const ViolationRecord& v : injector->records()) {
    nlohmann::json phases = nlohmann::json::array();
    for (const PhaseSpan& ph : v.phases) phases.push_back({{"phase", to_string(ph.phase)}, {"start_s", ph.start_s}, {"end_s", ph.end_s}});
    out.push_back({{"agent", v.agent}, {"type", to_string(v.type)}, {"start_s", v.start_s},
                   {"end_s", std::isfinite(v.end_s) ? nlohmann::json(v.end_s) : nlohmann::json(nullptr)}, {"phases", phases}});
  }
  return out;
}

// Off its lane's centre by more than this (SUMO's lateral lane position), the ego is changing lanes.
constexpr double kChangingLane_m = 0.05;

// Drives the ego one tick at a time and keeps what the run is scored on.
class EgoDriver {
 public:
  EgoDriver(const EgoSpec& spec, const SumoNet& net, const NearPredictor& predictor, ViolationInjector* injector,
            SumoSession& session, const DriveOptions& options, const SampleCutter& store, LiveScorer& scorer,
            const CornerSpeedOptions& corners)
      : spec_(spec), p_(spec.planner), net_(net), predictor_(predictor), injector_(injector), session_(session), options_(options),
        vclass_(vclass_of_agent(spec.vclass)), store_(store), scorer_(scorer),
        corners_(net.graph, corners), rules_(net, session) {
    if (spec.jaywalker) walker_.emplace(*spec.jaywalker);
    centre_only_params_ = p_;
    centre_only_params_.lateral_offsets_m.clear();
  }

  /// SUMO's drivers slow for corners (sim/traffic/corner_speed.hpp); the ego is our planner's.
  void govern_corners(const Frame& frame) { corners_.act(frame, session_, injector_, kEgoId); }

  // One frame; false once the ego has arrived (left the simulation).
  bool step(const Frame& frame, Progress& progress, double done) {
    histories_.push(frame);
    if (walker_) walker_->act(frame, session_);
    const auto it = std::find_if(frame.agents.begin(), frame.agents.end(), [](const AgentState& a) { return a.id == kEgoId; });
    if (it == frame.agents.end()) {
      if (log_.departed) {
        log_.arrived = true;
        return false;
      }
      progress.update(done, "waiting for the ego");
      return true;
    }
    if (!log_.departed) depart();
    const auto lane = it->lane_id.empty() ? std::nullopt : net_.graph.find_lane(it->lane_id);
    if (!lane) {
      progress.update(done, "ego off its lanes");
      return true;  // between lanes for a step (SUMO places it on one again)
    }
    tick(frame, *it, *lane);
    progress.update(done, "ego at " + std::to_string(static_cast<int>(log_.distance_m)) + " m");
    return true;
  }

  const RunLog& log() const { return log_; }

 private:
  void depart() {
    log_.departed = true;
    route_ = std::make_unique<RouteLanes>(net_.graph, session_.route(kEgoId));
    if (expert()) return;                      // SUMO's driver keeps it
    session_.set_speed_mode(kEgoId, 0);        // our planner, not SUMO's driver, sets its speed ...
    session_.set_lane_change_mode(kEgoId, 0);  // ... and its lanes
  }

  bool expert() const { return options_.predictor == kExpertPredictor; }

  // The expert: SUMO drives the ego; the tick only triggers the events and records.
  void expert_tick(const Frame& frame, const AgentState& ego, LaneId lane) {
    const Lane& on = net_.graph.lane(lane);
    if (on.function != LaneFunction::internal) route_->advance_to(on.edge_id);
    trigger_events(frame, ego, on, lane);
    EgoCommand command;
    command.accel_mps2 = command.idm_accel_mps2 = ego.accel_mps2;
    command.speed_mps = ego.speed_mps;
    record(frame, ego, on, lane, command, obstacle_ahead(session_, frame, ego, p_), "sumo", session_.lateral_lane_offset_m(kEgoId));
    if (replay_) show(frame, ego, command, ReplayFrame{.decision = "sumo"});
  }

  // Onto a lane of the route's next edge, where the current one does not lead
  // there (once back on the centreline). Whether a change is due.
  bool keep_to_route(const Lane& on, LaneId lane) {
    if (on.function == LaneFunction::internal) return false;
    if (const auto index = route_->advance_to(on.edge_id)) {
      const int side = route_->lane_change_towards_route(lane, *index, vclass_);
      if (side != 0 && lateral_.on_centreline()) session_.change_lane(kEgoId, on.index + side, spec_.lane_change_s);
      return side != 0;
    }
    return false;
  }

  // One step of the ego: by its speed along its lane; off the centreline (a
  // lateral proposal, or back from one) placed on its route at the offset.
  void actuate(const EgoPath& path, const AgentState& ego, const EgoCommand& command, const Proposal* chosen) {
    const LateralState next = chosen && chosen->moves_sideways ? chosen->lateral_after_step : LateralState{};
    if (lateral_.on_centreline() && next.on_centreline()) return session_.set_speed(kEgoId, command.speed_mps);
    auto [xy, heading] = path.pose_at(0.5 * (ego.speed_mps + command.speed_mps) * kStepLength_s);
    xy += next.offset_m * Eigen::Vector2d(-std::sin(heading), std::cos(heading));
    session_.place_on_route(kEgoId, xy, chosen ? chosen->poses.front().heading_rad : heading, command.speed_mps);
    lateral_ = next;
  }

  void tick(const Frame& frame, const AgentState& ego, LaneId lane) {
    if (expert()) return expert_tick(frame, ego, lane);
    const Lane& on = net_.graph.lane(lane);
    // No lateral proposals while the route wants another lane or SUMO changes to it.
    const double sumo_lateral_m = session_.lateral_lane_offset_m(kEgoId);
    const bool centre_only = keep_to_route(on, lane) || (lateral_.on_centreline() && std::abs(sumo_lateral_m) > kChangingLane_m);
    trigger_events(frame, ego, on, lane);
    const EgoKinematics k{BoxState(ego), accel_mps2_, lateral_};
    const EgoPath path = route_->path_ahead(lane, ego.centre_m, std::max(60.0, 1.2 * p_.horizon_s * 20.0), vclass_,
                                           p_.lateral_into_next_lane);
    const std::optional<Obstacle> obstacle = obstacle_ahead(session_, frame, ego, p_);
    const Scene scene = scene_near_ego(frame, histories_, ego, net_, p_.near_radius_m);
    const std::vector<PredictedAgent> near =
        options_.predictor == kOraclePredictor ? foresee(frame, scene, ego, tested_plan(path, k, obstacle)) : predictor_.predict(scene);
    // At the sample times, the predictions wait for their futures, to be scored open-loop too.
    if (store_.is_sample_step(frame.step)) {
      for (const PredictedAgent& a : near) scorer_.expect(tick_index(frame.time_s), a.id, a.prediction);
    }
    std::vector<PlannedPose> braked_on;  // the plan a conflict brake gave up
    std::string proposal;
    EgoCommand command;
    ReplayFrame shown;
    const std::vector<RatedAgent> rated = rate(frame, ego, near);
    yielding_.clear();
    for (const RatedAgent& r : rated) {
      if (r.right_of_way == RightOfWay::agent_yields) yielding_.insert(r.agent.id);
    }
    PdmDecision d;
    if (p_.kind == PlannerKind::pdm) {
      d = pdm_tick(path, k, obstacle, rated, centre_only ? centre_only_params_ : p_);
      command = d.command;
      braked_on = d.proposals.back().poses;
      proposal = d.emergency_brake ? "emergency" : d.proposals[d.chosen].name;
      if (replay_) {
        for (const Proposal& q : d.proposals) shown.proposals.push_back(q.poses);
        shown.chosen = d.chosen;
      }
    } else {
      command = plan_tick(path, k, obstacle, near, p_);
      braked_on = plan_poses(path, k, command.idm_accel_mps2, p_);
      if (replay_) shown.proposals.push_back(braked_on);
    }
    accel_mps2_ = command.accel_mps2;
    if (command.braking_for_conflict && (!braking_ || log_.brakes.back().agent != command.conflict->agent)) {
      log_.brakes.push_back({frame.time_s, command.conflict->agent, std::move(braked_on), k});
    }
    braking_ = command.braking_for_conflict;
    record(frame, ego, on, lane, command, obstacle, proposal, sumo_lateral_m);
    actuate(path, ego, command, d.proposals.empty() ? nullptr : &d.proposals[d.chosen]);
    if (replay_) {
      shown.predictions = &near;
      shown.decision = proposal.empty() ? (command.braking_for_conflict ? "conflict stop" : "idm") : proposal;
      show(frame, ego, command, std::move(shown));
    }
  }

  void show(const Frame& frame, const AgentState& ego, const EgoCommand& command, ReplayFrame shown) {
    shown.time_s = frame.time_s;
    shown.ego = &ego;
    shown.agents = &frame.agents;
    shown.braking_for = command.braking_for_conflict && command.conflict ? command.conflict->agent : "";
    shown.conflict_brakes = log_.brakes.size();
    replay_->frame(shown);
  }

 public:
  /// Every tick is drawn into `replay` from now on.
  void replay_into(ReplayWriter* replay) { replay_ = replay; }

 private:

  // The plan the oracle's look-ahead drives: the one the planner tests (IDM's
  // own; the proposal planner's full-speed proposal).
  std::vector<PlannedPose> tested_plan(const EgoPath& path, const EgoKinematics& k, const std::optional<Obstacle>& obstacle) const {
    if (p_.kind == PlannerKind::pdm) return full_speed_proposal(path, k, obstacle, p_).poses;
    return plan_poses(path, k, idm_accel_mps2(p_, k.speed_mps, desired_speed_mps(path, p_), obstacle), p_);
  }

  // The predicted agents with their right of way at the ego's junction.
  std::vector<RatedAgent> rate(const Frame& frame, const AgentState& ego, const std::vector<PredictedAgent>& near) {
    const std::optional<JunctionLink> ego_link = rules_.link_of(ego);
    std::vector<RatedAgent> out;
    for (const PredictedAgent& a : near) {
      const auto it = std::lower_bound(frame.agents.begin(), frame.agents.end(), a.id,
                                       [](const AgentState& s, const std::string& id) { return s.id < id; });
      if (it == frame.agents.end() || it->id != a.id) out.push_back({a, RightOfWay::unrelated, false});
      else out.push_back(rules_.rate(a, *it, ego_link, p_));
    }
    return out;
  }

  // The oracle: the future SUMO is about to produce with the ego on IDM's
  // plan (the plan the conflict check tests), as each target's one mode. A
  // fork of this process steps its copy of the simulation over the horizon,
  // the scripted violations and stress events going on in it as they would
  // here; this process's simulation does not move. (SUMO 1.15's loadState
  // does not restore its random number generators: two loads of one state
  // part within a step, so a saved state cannot give the future that follows.)
  std::vector<PredictedAgent> foresee(const Frame& frame, const Scene& scene, const AgentState& ego, const std::vector<PlannedPose>& plan) {
    std::vector<PredictedAgent> out;
    if (scene.targets.empty()) return out;
    std::vector<std::string> ids;
    for (const std::size_t t : scene.targets) ids.push_back(scene.agents[t].id);
    const int ticks = foreseen_.ticks_it_holds(ids, ego.centre_m, ego.speed_mps, frame.time_s, options_.oracle);
    if (ticks == 0) look_ahead(frame, ego, plan);
    for (const std::size_t t : scene.targets) {
      const AgentHistory& a = scene.agents[t];
      out.push_back({a.id, a.length_m, a.width_m, a.heading_rad[kHistorySteps - 1], {t, {Trajectory{}}, std::nullopt}});
      out.back().prediction.modes[0].xy = foreseen_.future_of(a.id, ticks);
    }
    return out;
  }

  // A look-ahead from now: every agent within twice the near radius, so that
  // those about to come near are foreseen too.
  void look_ahead(const Frame& frame, const AgentState& ego, const std::vector<PlannedPose>& plan) {
    std::vector<std::string> ids;
    std::vector<Eigen::Vector2d> now_m;
    for (const AgentState& a : frame.agents) {
      if (a.id == kEgoId || (a.centre_m - ego.centre_m).norm() > 2.0 * p_.near_radius_m) continue;
      ids.push_back(a.id);
      now_m.push_back(a.centre_m);
    }
    const std::string bytes = run_in_fork([&] { return simulate_ahead(ids, plan); }, "the oracle's look-ahead at t = " +
                                                                                     std::to_string(frame.time_s) + " s");
    std::vector<double> xy(bytes.size() / sizeof(double));
    std::memcpy(xy.data(), bytes.data(), xy.size() * sizeof(double));
    foreseen_.keep(frame.time_s, plan, ids, now_m, xy);
  }

  // In the forked process: the horizon stepped with the ego on `plan`; every
  // target's centre per step (kAbsentFromLookAhead while it is not in the simulation).
  std::string simulate_ahead(const std::vector<std::string>& targets, const std::vector<PlannedPose>& plan) {
    std::vector<double> xy(targets.size() * kFutureSteps * 2, kAbsentFromLookAhead);
    std::map<std::string, std::size_t> index;
    for (std::size_t i = 0; i < targets.size(); ++i) index[targets[i]] = i;
    bool ego_present = true;
    for (int k = 0; k < kFutureSteps; ++k) {
      if (ego_present) session_.set_speed(kEgoId, plan.empty() ? 0.0 : plan[std::min<std::size_t>(k, plan.size() - 1)].speed_mps);
      const Frame frame = session_.step();
      if (injector_) injector_->act(frame, session_);
      govern_corners(frame);
      if (walker_) walker_->act(frame, session_);
      ego_present = false;
      for (const AgentState& a : frame.agents) {
        if (a.id == kEgoId) {
          ego_present = true;
          steer_ahead(frame, a);
        }
        if (const auto it = index.find(a.id); it != index.end()) {
          const std::size_t at = 2 * (it->second * kFutureSteps + static_cast<std::size_t>(k));
          xy[at] = a.centre_m.x();
          xy[at + 1] = a.centre_m.y();
        }
      }
    }
    return {reinterpret_cast<const char*>(xy.data()), xy.size() * sizeof(double)};
  }

  // The look-ahead's ego keeps to its route and meets the stress events as it would.
  void steer_ahead(const Frame& frame, const AgentState& ego) {
    if (ego.lane_id.empty()) return;
    const auto lane = net_.graph.find_lane(ego.lane_id);
    if (!lane) return;
    const Lane& on = net_.graph.lane(*lane);
    keep_to_route(on, *lane);
    trigger_events(frame, ego, on, *lane);
  }

  // The stress events whose moment has come: the violations aimed at the ego, and the jaywalker.
  void trigger_events(const Frame& frame, const AgentState& ego, const Lane& on, LaneId lane) {
    if (injector_) intentloop::trigger_events(spec_, frame, ego, on, net_, session_, *injector_, log_);
    if (walker_ && walker_->try_start(net_.graph, lane, ego, frame.time_s, session_)) {
      log_.events.push_back({"jaywalker", frame.time_s, kJaywalkerId, spec_.jaywalker->distance_m, spec_.jaywalker->window_s});
    }
  }

  void record(const Frame& frame, const AgentState& ego, const Lane& on, LaneId lane, const EgoCommand& command,
              const std::optional<Obstacle>& obstacle, const std::string& proposal, double sumo_lateral_m) {
    EgoStep e;
    e.time_s = frame.time_s;
    e.centre_m = ego.centre_m;
    e.heading_rad = ego.heading_rad;
    e.speed_mps = ego.speed_mps;
    e.length_m = ego.length_m;
    e.width_m = ego.width_m;
    e.speed_limit_mps = on.speed_limit_mps;
    e.changing_lane = std::abs(sumo_lateral_m) > kChangingLane_m;
    e.lane_heading_rad = net_.graph.node(net_.graph.nearest_node_on_lane(lane, ego.centre_m)).heading_rad;
    e.corners_on_road = corners_on_road(net_, ego, vclass_, options_.thresholds.drivable_margin_m);
    std::vector<OtherStep> others;
    for (const AgentState& a : frame.agents) {
      if (a.id != kEgoId && (a.centre_m - ego.centre_m).norm() <= 150.0) {
        others.push_back(other_of(a));
        others.back().yields_to_ego = yielding_.contains(a.id);
      }
    }
    if (last_centre_) log_.distance_m += (ego.centre_m - *last_centre_).norm();
    last_centre_ = ego.centre_m;
    const bool way_free = !obstacle || (obstacle->what.rfind("leader", 0) == 0 && obstacle->gap_m > p_.min_gap_m + 1.0);
    log_.ticks.push_back({e, command, ego.lane_id, obstacle ? obstacle->what : std::string(), proposal, lateral_.offset_m, way_free});
    log_.others.push_back(std::move(others));
  }

  const EgoSpec& spec_;
  const PlannerParams& p_;
  const SumoNet& net_;
  const NearPredictor& predictor_;
  ViolationInjector* injector_;
  SumoSession& session_;
  const DriveOptions& options_;
  VClass vclass_;
  Histories histories_;
  std::unique_ptr<RouteLanes> route_;
  RunLog log_;
  double accel_mps2_ = 0.0;  // the last command: the jerk bound starts from it
  LateralState lateral_;     // the ego off its route's centreline, where a lateral proposal put it
  PlannerParams centre_only_params_;  // p_ without lateral offsets
  std::optional<Eigen::Vector2d> last_centre_;
  bool braking_ = false;
  const SampleCutter& store_;
  LiveScorer& scorer_;
  std::optional<Jaywalker> walker_;
  ForeseenFutures foreseen_;  // the oracle's last look-ahead
  CornerSpeedGovernor corners_;
  JunctionRules rules_;
  ReplayWriter* replay_ = nullptr;
  std::set<std::string> yielding_;  // this tick: the predicted agents that must yield to the ego
};

}  // namespace

bool is_reference_arm(const std::string& name) { return name == "none" || name == kOraclePredictor || name == kExpertPredictor; }

DriveSummary drive_closed_loop(const Scenario& scenario, std::uint64_t seed, const DriveOptions& options,
                               const std::filesystem::path& out_dir) {
  if (!scenario.ego) throw ScenarioError(scenario.source.string() + ": `drive` needs an 'ego' section (scenarios/README.md)");
  const EgoSpec& spec = *scenario.ego;
  const CompiledScenario compiled = build_scenario(scenario, seed, options.cache_dir);
  const SumoNet net = load_sumo_net(compiled.net_file);
  const NearPredictor predictor(net.graph, options);
  std::unique_ptr<ViolationInjector> injector;
  if (scenario.violations.any() || spec.cut_in || spec.oncoming_uturn || spec.red_light_runner) {
    injector = std::make_unique<ViolationInjector>(scenario.violations, net, seed, scenario.step_length_s);
    injector->spare(kEgoId);
  }
  std::unique_ptr<SumoSession> session = open_session(compiled.sumocfg, options.session);
  if (options.predictor == kOraclePredictor && !session->in_process()) {
    throw std::runtime_error("the 'oracle' predictor needs the libsumo backend: it steps a fork of the in-process simulation ahead");
  }
  SampleCutter store({.step_length_s = scenario.step_length_s, .sample_every_s = scenario.sample_every_s, .warmup_s = scenario.warmup_s,
                    .end_s = scenario.duration_s, .seed = seed});
  LiveScorer scorer(net, injector.get());
  EgoDriver driver(spec, net, predictor, injector.get(), *session, options, store, scorer,
                   {.max_lateral_accel_mps2 = scenario.corner_lateral_accel_mps2});
  std::unique_ptr<ReplayWriter> replay;
  if (!options.replay.empty()) {
    if (options.replay.has_parent_path()) std::filesystem::create_directories(options.replay.parent_path());
    replay = std::make_unique<ReplayWriter>(options.replay, net.graph);
    driver.replay_into(replay.get());
  }
  const auto steps = static_cast<std::int64_t>(std::llround(scenario.duration_s / scenario.step_length_s));
  Progress progress("drive " + scenario.name + " (" + options.predictor + ")", static_cast<double>(steps), options.progress);
  int steps_after_arrival = 0;  // the simulation goes on until the last predictions' futures are known
  for (std::int64_t step = 1; step <= steps && steps_after_arrival < kFutureSteps; ++step) {
    const Frame frame = session->step();
    if (injector) injector->act(frame, *session);
    driver.govern_corners(frame);
    store.push(frame);
    bool driving = false;
    try {
      driving = !driver.log().arrived && driver.step(frame, progress, static_cast<double>(step));
    } catch (const SumoError&) {
      throw;  // names SUMO's configuration already
    } catch (const std::exception& e) {  // a predictor's failure, named by the run it broke
      throw std::runtime_error(scenario.source.string() + " seed " + std::to_string(seed) + ": " + e.what());
    }
    if (!driving) ++steps_after_arrival;
    scorer.take(store.take_ready());
  }
  const RunLog& log = driver.log();
  progress.finish(log.arrived ? "ego arrived" : "run ended");
  if (!log.departed) {
    throw std::runtime_error(scenario.source.string() + " seed " + std::to_string(seed) + ": the ego never entered the simulation (depart " +
                             std::to_string(spec.depart_s) + " s, run " + std::to_string(scenario.duration_s) + " s)");
  }
  nlohmann::json out = {{"scenario", scenario.name}, {"scenario_file", scenario.source.string()}, {"seed", seed},
                        {"predictor", options.predictor}, {"intents", to_string(options.intents)},
                        {"planner", options.predictor == kExpertPredictor ? "sumo" : to_string(spec.planner.kind)},
                        {"violation_scale", options.violation_scale},
                        {"duration_override_s", options.duration_override_s},
                        {"static_intents", options.static_intents.string()}};
  out["violations"] = violations_json(injector.get(), session->time_s());
  const DriveSummary summary = score_run(log, options, spec.planner, out);
  std::filesystem::create_directories(out_dir);
  out["womd"] = nullptr;
  if (!scorer.samples().empty()) {
    scorer.write({options.predictor, options.intents, scenario.source.string() + " seed " + std::to_string(seed), 0, BucketRules::womd2024,
                  kBootstrapResamples},
                 out_dir / "womd");
    const auto metrics = nlohmann::json::parse(read_file_bytes(out_dir / "womd" / "metrics.json"));
    out["womd"] = nlohmann::json::object();
    for (const char* k : {"min_ade_m", "min_fde_m", "miss_rate", "map", "overlap_rate", "objects"}) out["womd"][k] = metrics["overall"][k];
  }
  if (replay) replay->finish();
  write_file_atomically(out_dir / "ego.csv", ego_csv(log));
  write_file_atomically(out_dir / "closed_loop.json", out.dump(2) + "\n");
  return summary;
}

}  // namespace intentloop
