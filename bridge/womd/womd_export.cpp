#include "bridge/womd/womd_export.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <unordered_map>
#include <fstream>

#include <unistd.h>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "bridge/data/dataset.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/womd/tfrecord.hpp"
#include "common/atomic_file.hpp"
#include "common/parallel.hpp"
#include "common/progress.hpp"
#include "womd.pb.h"

#include <google/protobuf/arena.h>

namespace intentloop::womd {
namespace {

namespace pb = waymo::open_dataset;

constexpr int kSteps = kHistorySteps + kFutureSteps;  // 91: WOMD's 1.1 s of history with the current step, and 8 s
constexpr double kMphPerMps = 1.0 / 0.44704;
// WOMD's boxes have a height; SUMO's agents do not. Typical ones, documented in WOMD.md.
constexpr double kVehicleHeight_m = 1.5, kCyclistHeight_m = 1.7, kPedestrianHeight_m = 1.75;

pb::Track::ObjectType object_type(AgentClass c) {
  switch (c) {
    case AgentClass::vehicle: return pb::Track::TYPE_VEHICLE;
    case AgentClass::cyclist: return pb::Track::TYPE_CYCLIST;
    case AgentClass::pedestrian: return pb::Track::TYPE_PEDESTRIAN;
  }
  return pb::Track::TYPE_OTHER;
}

double height_m(AgentClass c) {
  return c == AgentClass::vehicle ? kVehicleHeight_m : c == AgentClass::cyclist ? kCyclistHeight_m : kPedestrianHeight_m;
}

void add_state(pb::Track& track, const StateRow& s, bool valid, AgentClass c) {
  pb::ObjectState* o = track.add_states();
  o->set_valid(valid);
  if (!valid) return;
  o->set_center_x(s.x_m), o->set_center_y(s.y_m);  // z unset: SUMO's agents are on the ground (reads as 0)
  o->set_length(s.length_m), o->set_width(s.width_m), o->set_height(static_cast<float>(height_m(c)));
  o->set_heading(s.heading_rad), o->set_velocity_x(s.vx_mps), o->set_velocity_y(s.vy_mps);
}

// One track: the 11 states of the past, then the 80 of the future.
template <class Future, class FutureValid>
void add_track(pb::Scenario& out, int id, AgentClass c, const Past& past, const Future& future, const FutureValid& future_valid) {
  pb::Track* t = out.add_tracks();
  t->set_id(id);
  t->set_object_type(object_type(c));
  for (int k = 0; k < kHistorySteps; ++k) add_state(*t, past.states[static_cast<std::size_t>(k)], past.valid[static_cast<std::size_t>(k)] != 0, c);
  for (int k = 0; k < kFutureSteps; ++k) add_state(*t, future[static_cast<std::size_t>(k)], future_valid[static_cast<std::size_t>(k)] != 0, c);
}

pb::TrafficSignalLaneState::State lane_state(char letter) {
  switch (letter) {
    case 'r': case 's': return pb::TrafficSignalLaneState::LANE_STATE_STOP;
    case 'y': case 'u': return pb::TrafficSignalLaneState::LANE_STATE_CAUTION;
    case 'g': case 'G': return pb::TrafficSignalLaneState::LANE_STATE_GO;
    default: return pb::TrafficSignalLaneState::LANE_STATE_UNKNOWN;  // o, O: off
  }
}

// What of one run's net the scenarios need: lanes by SUMO id, and the
// signalled connections as the lanes WOMD's lane states name.
struct RunMap {
  SumoNet net;
  std::map<std::string, LaneId> lane_of;
  struct Signal {
    LaneId lane = 0;            ///< The connection's internal lane, or its incoming lane in a net without them.
    Eigen::Vector2d stop_m;     ///< The incoming lane's end.
    std::size_t link = 0;       ///< Column in DatasetSignals::states.
  };
  std::vector<Signal> signals;
};

RunMap run_map(const std::filesystem::path& dataset, const Dataset& ds, std::size_t run) {
  RunMap m{parse_sumo_net(read_embedded_net(dataset, ds.runs[run]), dataset.string() + ":/nets/" + ds.runs[run].net_hash), {}, {}};
  const auto& lanes = m.net.graph.lanes();
  for (LaneId i = 0; i < lanes.size(); ++i) m.lane_of.emplace(lanes[i].id, i);
  if (run >= ds.signals.size()) return m;
  const DatasetSignals& sig = ds.signals[run];
  for (std::size_t l = 0; l < sig.links.size(); ++l) {
    const auto from = m.lane_of.find(sig.links[l].from_lane), to = m.lane_of.find(sig.links[l].to_lane);
    if (from == m.lane_of.end() || to == m.lane_of.end()) continue;
    // The connection's first internal lane: the one whose chain of internal lanes (a left turn has two) reaches `to`.
    const auto reaches_to = [&](LaneId via) {
      for (int hops = 0; hops < 8 && lanes[via].function == LaneFunction::internal; ++hops) {
        const auto& next = lanes[via].successors;
        if (std::find(next.begin(), next.end(), to->second) != next.end()) return true;
        if (next.empty()) return false;
        via = next.front();
      }
      return false;
    };
    LaneId lane = from->second;
    for (LaneId via : lanes[from->second].successors) {
      if (reaches_to(via)) lane = via;
    }
    m.signals.push_back({lane, lanes[from->second].shape.back(), l});
  }
  return m;
}

// Feature ids past the lanes' rows (WOMD.md): a lane's right and left side lines, then its stop sign.
struct FeatureIds {
  std::int64_t lanes = 0;
  std::int64_t side(LaneId lane, bool left) const { return lanes + 2 * std::int64_t(lane) + (left ? 1 : 0); }
  std::int64_t stop_sign(LaneId lane) const { return 3 * lanes + std::int64_t(lane); }
};

// The centreline moved half the lane's width to one side.
std::vector<Eigen::Vector2d> side_line(const Lane& l, bool left) {
  std::vector<Eigen::Vector2d> out;
  const std::size_t n = l.shape.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d along = l.shape[std::min(i + 1, n - 1)] - l.shape[i == 0 ? 0 : i - 1];
    const Eigen::Vector2d normal = Eigen::Vector2d(-along.y(), along.x()).normalized();
    out.push_back(l.shape[i] + (left ? 0.5 : -0.5) * l.width_m * normal);
  }
  return out;
}

// An oncoming road lane right beside the lane's left side (a two-way road's other half), or kNoId.
LaneId oncoming_beside(const LaneGraph& g, LaneId id) {
  const Lane& l = g.lane(id);
  const LaneNode& mid = g.node(l.first_node + l.node_count / 2);
  const Eigen::Vector2d left(-std::sin(mid.heading_rad), std::cos(mid.heading_rad));
  const Eigen::Vector2d probe = mid.position + (0.5 * l.width_m + 1.0) * left;  // a metre into the neighbouring lane
  for (const NodeHit& h : g.nearest_nodes(probe, 4, AgentClass::vehicle)) {
    const LaneNode& n = g.node(h.node);
    const Lane& other = g.lane(n.lane);
    const double turn = std::abs(std::remainder(n.heading_rad - mid.heading_rad, 2 * M_PI));
    if (other.function == LaneFunction::normal && other.edge_id != l.edge_id && turn > 2.6 && h.distance_m < 0.5 * other.width_m) return n.lane;
  }
  return kNoId;
}

template <class Feature>
void set_polyline(Feature& f, const std::vector<Eigen::Vector2d>& line) {
  for (const Eigen::Vector2d& p : line) {
    pb::MapPoint* q = f.add_polyline();
    q->set_x(p.x()), q->set_y(p.y());
  }
}

void add_boundary(pb::LaneCenter& c, const Lane& l, bool left, std::int64_t feature, pb::RoadLine::RoadLineType type) {
  pb::BoundarySegment* b = left ? c.add_left_boundaries() : c.add_right_boundaries();
  b->set_lane_start_index(0), b->set_lane_end_index(static_cast<int>(l.shape.size()) - 1);
  b->set_boundary_feature_id(feature), b->set_boundary_type(type);
}

// The lane's side as a road edge of its own, named as the lane's boundary there.
void add_road_edge(pb::Scenario& out, pb::LaneCenter& c, const Lane& l, bool left, std::int64_t feature) {
  pb::MapFeature* f = out.add_map_features();
  f->set_id(feature);
  f->mutable_road_edge()->set_type(pb::RoadEdge::TYPE_ROAD_EDGE_BOUNDARY);
  set_polyline(*f->mutable_road_edge(), side_line(l, left));
  add_boundary(c, l, left, feature, pb::RoadLine::TYPE_UNKNOWN);
}

// A road lane's side lines (WOMD.md): a road edge right of lane 0; between lanes of an edge a
// white line, broken where vehicles may change; left of the last lane a double yellow centre line
// where an oncoming lane runs beside it, else a road edge. Each line is written once.
void add_sides(pb::Scenario& out, const LaneGraph& g, LaneId id, const std::set<LaneId>& kept, const FeatureIds& ids, pb::LaneCenter& c) {
  const Lane& l = g.lane(id);
  if (l.function != LaneFunction::normal) return;
  const auto road = [&](LaneId n) {  // a sidewalk beside a road is its edge
    return n != kNoId && (g.lane(n).permitted.contains(AgentClass::vehicle) || g.lane(n).permitted.contains(AgentClass::cyclist));
  };
  if (!road(l.right.lane)) {
    add_road_edge(out, c, l, false, ids.side(id, false));
  } else if (kept.contains(l.right.lane)) {
    add_boundary(c, l, false, ids.side(l.right.lane, true), pb::RoadLine::TYPE_UNKNOWN);  // the right neighbour's left line
  }
  std::int64_t feature = ids.side(id, true);
  pb::RoadLine::RoadLineType type = pb::RoadLine::TYPE_SOLID_DOUBLE_YELLOW;
  if (road(l.left.lane)) {
    const bool change = l.left.permitted.contains(AgentClass::vehicle) || g.lane(l.left.lane).right.permitted.contains(AgentClass::vehicle);
    type = change ? pb::RoadLine::TYPE_BROKEN_SINGLE_WHITE : pb::RoadLine::TYPE_SOLID_SINGLE_WHITE;
  } else if (const LaneId other = oncoming_beside(g, id); other == kNoId) {
    add_road_edge(out, c, l, true, feature);
    return;
  } else if (other < id && kept.contains(other)) {
    add_boundary(c, l, true, ids.side(other, true), type);  // the oncoming lane wrote the centre line
    return;
  }
  pb::MapFeature* f = out.add_map_features();
  f->set_id(feature);
  f->mutable_road_line()->set_type(type);
  set_polyline(*f->mutable_road_line(), side_line(l, true));
  add_boundary(c, l, true, feature, type);
}

// Stop signs where a connection from an exported lane has SUMO's stop state (s: stop sign, w: all-way stop).
void add_stop_signs(pb::Scenario& out, const SumoNet& net, const std::set<LaneId>& kept, const FeatureIds& ids) {
  std::set<LaneId> done;
  for (const SumoConnection& c : net.connections) {
    if ((c.state != 's' && c.state != 'w') || !kept.contains(c.from) || !done.insert(c.from).second) continue;
    pb::MapFeature* f = out.add_map_features();
    f->set_id(ids.stop_sign(c.from));
    f->mutable_stop_sign()->add_lane(c.from);
    const Eigen::Vector2d at = net.graph.lane(c.from).shape.back();
    f->mutable_stop_sign()->mutable_position()->set_x(at.x()), f->mutable_stop_sign()->mutable_position()->set_y(at.y());
  }
}

void add_lane(pb::Scenario& out, const LaneGraph& g, LaneId id, const std::set<LaneId>& kept) {
  const Lane& lane = g.lane(id);
  pb::MapFeature* f = out.add_map_features();
  f->set_id(id);
  if (lane.function == LaneFunction::crossing) {
    // A crossing's centreline and width as its polygon: the two long sides.
    const Eigen::Vector2d a = lane.shape.front(), b = lane.shape.back();
    const Eigen::Vector2d along = (b - a).norm() > 1e-9 ? Eigen::Vector2d((b - a).normalized()) : Eigen::Vector2d(1.0, 0.0);
    const Eigen::Vector2d side = 0.5 * lane.width_m * Eigen::Vector2d(-along.y(), along.x());
    for (const Eigen::Vector2d& p : {Eigen::Vector2d(a + side), Eigen::Vector2d(b + side), Eigen::Vector2d(b - side), Eigen::Vector2d(a - side)}) {
      pb::MapPoint* q = f->mutable_crosswalk()->add_polygon();
      q->set_x(p.x()), q->set_y(p.y());
    }
    return;
  }
  pb::LaneCenter* c = f->mutable_lane();
  c->set_speed_limit_mph(lane.speed_limit_mps * kMphPerMps);
  const bool bikes_only = lane.permitted.contains(AgentClass::cyclist) && !lane.permitted.contains(AgentClass::vehicle);
  c->set_type(bikes_only ? pb::LaneCenter::TYPE_BIKE_LANE : pb::LaneCenter::TYPE_SURFACE_STREET);
  c->set_interpolating(lane.function == LaneFunction::internal);  // WOMD's flag for a lane through an intersection
  for (const Eigen::Vector2d& p : lane.shape) {
    pb::MapPoint* q = c->add_polyline();
    q->set_x(p.x()), q->set_y(p.y());
  }
  for (LaneId e : lane.predecessors) if (kept.contains(e)) c->add_entry_lanes(e);
  for (LaneId e : lane.successors) if (kept.contains(e)) c->add_exit_lanes(e);
  auto neighbour = [&](const LaneChange& change, pb::LaneNeighbor* n) {
    n->set_feature_id(change.lane);
    n->set_self_start_index(0), n->set_self_end_index(static_cast<int>(lane.shape.size()) - 1);
    n->set_neighbor_start_index(0), n->set_neighbor_end_index(static_cast<int>(g.lane(change.lane).shape.size()) - 1);
  };
  if (lane.left.lane != kNoId && kept.contains(lane.left.lane) && lane.left.permitted.contains(AgentClass::vehicle)) neighbour(lane.left, c->add_left_neighbors());
  if (lane.right.lane != kNoId && kept.contains(lane.right.lane) && lane.right.permitted.contains(AgentClass::vehicle)) neighbour(lane.right, c->add_right_neighbors());
  add_sides(out, g, id, kept, FeatureIds{static_cast<std::int64_t>(g.lanes().size())}, *c);
}

// Positions in square cells as wide as the radius: a point's neighbours within
// the radius are in its own cell and the eight around it.
class PositionGrid {
 public:
  PositionGrid(const std::vector<Eigen::Vector2d>& positions, double cell_m) : cell_m_(cell_m) {
    for (const Eigen::Vector2d& p : positions) cells_[key(cell_of(p.x()), cell_of(p.y()))].push_back(p);
  }
  /// Whether a position lies within `radius_m` (at most the cell size) of `q`.
  bool near(const Eigen::Vector2d& q, double radius_m) const {
    const std::int64_t cx = cell_of(q.x()), cy = cell_of(q.y());
    for (std::int64_t dx = -1; dx <= 1; ++dx) {
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        const auto it = cells_.find(key(cx + dx, cy + dy));
        if (it == cells_.end()) continue;
        for (const Eigen::Vector2d& p : it->second) {
          if ((p - q).squaredNorm() <= radius_m * radius_m) return true;
        }
      }
    }
    return false;
  }

 private:
  std::int64_t cell_of(double v) const { return static_cast<std::int64_t>(std::floor(v / cell_m_)); }
  static std::uint64_t key(std::int64_t x, std::int64_t y) {
    return (static_cast<std::uint64_t>(x) << 32) ^ (static_cast<std::uint64_t>(y) & 0xFFFFFFFFULL);
  }
  double cell_m_;
  std::unordered_map<std::uint64_t, std::vector<Eigen::Vector2d>> cells_;
};

// The road lanes and crossings with a node within the radius of any track's position at t.
std::set<LaneId> lanes_near(const LaneGraph& g, const std::vector<Eigen::Vector2d>& positions, double radius_m) {
  std::set<LaneId> kept;
  const PositionGrid grid(positions, radius_m);
  const auto& lanes = g.lanes();
  for (LaneId id = 0; id < lanes.size(); ++id) {
    const Lane& l = lanes[id];
    if (l.function == LaneFunction::walkingarea) continue;
    if (l.function != LaneFunction::crossing && !l.permitted.contains(AgentClass::vehicle) && !l.permitted.contains(AgentClass::cyclist)) continue;
    for (NodeId n = l.first_node; n <= l.last_node(); ++n) {
      if (grid.near(g.node(n).position, radius_m)) {
        kept.insert(id);
        break;
      }
    }
  }
  return kept;
}

// The signals of the exported lanes, every step.
void add_signals(pb::Scenario& out, const RunMap& m, const DatasetSignals* sig, double time_s, double step_s, const std::set<LaneId>& kept) {
  for (int k = 0; k < kSteps; ++k) {
    pb::DynamicMapState* d = out.add_dynamic_map_states();
    if (!sig || sig->times_s.empty()) continue;
    // Signals are recorded at sample times: each step carries the latest recorded state at or before it.
    const double at = time_s + (k - (kHistorySteps - 1)) * step_s;
    const auto after = std::upper_bound(sig->times_s.begin(), sig->times_s.end(), at + 1e-6);
    if (after == sig->times_s.begin()) continue;
    const auto row = static_cast<std::size_t>(after - sig->times_s.begin() - 1);
    for (const RunMap::Signal& s : m.signals) {
      if (!kept.contains(s.lane)) continue;
      pb::TrafficSignalLaneState* ls = d->add_lane_states();
      ls->set_lane(s.lane);
      ls->set_state(lane_state(sig->states[row * sig->links.size() + s.link]));
      ls->mutable_stop_point()->set_x(s.stop_m.x()), ls->mutable_stop_point()->set_y(s.stop_m.y());
    }
  }
}

nlohmann::ordered_json target_label(const Sample& s, int track_index) {
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr); };
  return {{"track_index", track_index}, {"agent_id", s.agent_id}, {"vclass", s.vclass}, {"lane_id", s.lane_id},
          {"violation", std::string(to_string(s.violation))}, {"violation_phase", std::string(to_string(s.violation_phase))},
          {"violation_start_s", num(s.violation_start_s)}, {"deviation_m", num(s.deviation_m)}, {"sumo_contact", s.sumo_contact}};
}

// What WOMD's lanes do not say of ours, for an exact import (WOMD.md): one row per exported lane.
nlohmann::ordered_json lane_rows(const LaneGraph& g, const std::set<LaneId>& lanes) {
  nlohmann::ordered_json rows = nlohmann::ordered_json::array();
  for (LaneId id : lanes) {
    const Lane& l = g.lane(id);
    rows.push_back({id, l.id, l.width_m, l.length_m, permission_list(l.vclasses), permission_list(l.left.vclasses),
                    permission_list(l.right.vclasses)});
  }
  return rows;
}

struct Built {
  pb::Scenario& scenario;  // on the caller's arena: millions of small messages, freed at once
  nlohmann::ordered_json labels;
  std::set<LaneId> lanes;  // the map features' lanes
};

// One scene: its targets first (the tracks to predict), then their neighbours, then the map and the signals.
Built build_scenario(const Dataset& ds, const std::vector<std::size_t>& members, const RunMap& m, const ObjectIds& object_id,
                     const ExportOptions& o, pb::Scenario& scenario) {
  Built b{scenario, {}, {}};
  const Sample& first = ds.samples[members.front()];
  const std::size_t run = ds.sample_run[members.front()];
  const DatasetRun& r = ds.runs[run];
  b.scenario.set_scenario_id(scenario_id(r, first.time_s));
  const double step_s = ds.meta.step_length_s;
  for (int k = 0; k < kSteps; ++k) b.scenario.add_timestamps_seconds(first.time_s + (k - (kHistorySteps - 1)) * step_s);
  b.scenario.set_current_time_index(kHistorySteps - 1);
  std::map<std::string, int> index_of;
  std::vector<Eigen::Vector2d> positions;
  nlohmann::ordered_json ids = nlohmann::ordered_json::array(), vclasses = nlohmann::ordered_json::array(),
                         targets = nlohmann::ordered_json::array();
  for (std::size_t i : members) {
    const Sample& s = ds.samples[i];
    const int index = static_cast<int>(index_of.size());
    index_of.emplace(s.agent_id, index);
    add_track(b.scenario, object_id.at(s.agent_id), s.agent_class, s.past, s.future, s.future_valid);
    b.scenario.add_tracks_to_predict()->set_track_index(index);
    targets.push_back(target_label(s, index));
    ids.push_back(s.agent_id);
    vclasses.push_back(s.vclass);
    positions.emplace_back(s.past.states.back().x_m, s.past.states.back().y_m);
  }
  for (std::size_t i : members) {
    for (const Neighbour& nb : ds.samples[i].neighbours) {
      if (!index_of.emplace(nb.id, static_cast<int>(index_of.size())).second) continue;
      add_track(b.scenario, object_id.at(nb.id), nb.agent_class, nb.past(), nb.future().states, nb.future().valid);
      ids.push_back(nb.id);
      vclasses.push_back(nb.vclass);
      if (nb.past().valid.back()) positions.emplace_back(nb.past().states.back().x_m, nb.past().states.back().y_m);
    }
  }
  // No SDC in an open-loop recording: the ego when there is one, else the first target (WOMD.md).
  const auto ego = index_of.find("ego");
  b.scenario.set_sdc_track_index(ego != index_of.end() ? ego->second : 0);
  b.lanes = lanes_near(m.net.graph, positions, o.map_radius_m);
  for (LaneId id : b.lanes) add_lane(b.scenario, m.net.graph, id, b.lanes);
  add_stop_signs(b.scenario, m.net, b.lanes, FeatureIds{static_cast<std::int64_t>(m.net.graph.lanes().size())});
  add_signals(b.scenario, m, run < ds.signals.size() ? &ds.signals[run] : nullptr, first.time_s, step_s, b.lanes);
  b.labels = {{"run", r.scenario}, {"seed", r.seed}, {"time_s", first.time_s}, {"net", r.net_hash},
              {"track_ids", ids}, {"track_vclasses", vclasses}, {"targets", targets}};
  return b;
}

std::string shard_name(std::size_t shard, std::size_t shards) {
  char name[64];
  std::snprintf(name, sizeof name, "womd.tfrecord-%05zu-of-%05zu", shard, shards);
  return name;
}

}  // namespace

bool is_womd_run(const DatasetRun& run) { return run.scenario.starts_with(kWomdRunPrefix); }

std::string scenario_id(const DatasetRun& run, double time_s) {
  if (is_womd_run(run)) return run.scenario.substr(kWomdRunPrefix.size());
  return run.scenario + "-seed" + std::to_string(run.seed) + "-t" + std::to_string(std::llround(time_s * 10.0));
}

std::vector<ObjectIds> object_ids(const Dataset& ds) {
  std::vector<std::set<std::string>> agents(ds.runs.size());  // one pass over the samples for every run
  for (std::size_t i = 0; i < ds.samples.size(); ++i) {
    std::set<std::string>& of_run = agents.at(ds.sample_run[i]);
    of_run.insert(ds.samples[i].agent_id);
    for (const Neighbour& nb : ds.samples[i].neighbours) of_run.insert(nb.id);
  }
  std::vector<ObjectIds> out(ds.runs.size());
  for (std::size_t run = 0; run < ds.runs.size(); ++run) {
    const bool womd = is_womd_run(ds.runs[run]);
    for (const std::string& a : agents[run]) {
      int id = static_cast<int>(out[run].size());
      if (womd) {
        const auto [end, ec] = std::from_chars(a.data(), a.data() + a.size(), id);
        if (ec != std::errc() || end != a.data() + a.size()) {
          throw std::runtime_error("run " + ds.runs[run].scenario + ": agent '" + a + "' of a run imported from WOMD is not a WOMD object id");
        }
      }
      out[run].emplace(a, id);
    }
  }
  return out;
}

// The files of an export, written into a folder beside the output and moved
// into it only once every scenario was built: a failure leaves nothing.
class StagedFiles {
 public:
  explicit StagedFiles(const std::filesystem::path& out_dir)
      : out_dir_(out_dir), stage_(out_dir.parent_path() / ("." + out_dir.filename().string() + ".womd-" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(stage_);
    std::filesystem::create_directories(stage_);
  }
  ~StagedFiles() {
    std::error_code ignored;
    std::filesystem::remove_all(stage_, ignored);
  }
  void write(const std::string& name, std::string_view bytes) {
    write_file_atomically(stage_ / name, bytes);
    names_.push_back(name);
  }
  /// Appends to a staged file, opened on first use (a shard is streamed, not held whole).
  void append(const std::string& name, std::string_view bytes) {
    if (open_name_ != name) {
      close();
      open_.open(stage_ / name, std::ios::binary | std::ios::trunc);
      open_name_ = name;
      names_.push_back(name);
    }
    open_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!open_) throw std::runtime_error((stage_ / name).string() + ": cannot write");
  }
  void close() {
    if (!open_.is_open()) return;
    open_.close();
    if (!open_) throw std::runtime_error((stage_ / open_name_).string() + ": cannot write");
    open_name_.clear();
  }
  void commit() {
    close();
    std::filesystem::create_directories(out_dir_);
    for (const std::string& name : names_) std::filesystem::rename(stage_ / name, out_dir_ / name);
  }

 private:
  std::filesystem::path out_dir_, stage_;
  std::vector<std::string> names_;
  std::ofstream open_;
  std::string open_name_;
};

// One scene built and serialised, with what the run's tables need of it.
struct Encoded {
  std::string record;  // TFRecord-framed
  std::string id;
  nlohmann::ordered_json labels;
  std::set<LaneId> lanes;
  std::size_t tracks = 0, targets = 0, map_features = 0;
};

Encoded encode(const Dataset& ds, const std::vector<std::size_t>& members, const RunMap& m, const ObjectIds& ids, const ExportOptions& o) {
  google::protobuf::Arena arena;  // millions of small messages, freed at once
  Built b = build_scenario(ds, members, m, ids, o, *google::protobuf::Arena::CreateMessage<pb::Scenario>(&arena));
  Encoded e{{}, b.scenario.scenario_id(), std::move(b.labels), std::move(b.lanes), static_cast<std::size_t>(b.scenario.tracks_size()),
            static_cast<std::size_t>(b.scenario.tracks_to_predict_size()), static_cast<std::size_t>(b.scenario.map_features_size())};
  append_record(e.record, b.scenario.SerializeAsString());
  return e;
}

ExportStats export_womd(const std::filesystem::path& dataset, const std::filesystem::path& out_dir, const ExportOptions& options) {
  if (options.shard_size == 0) throw std::invalid_argument("--shard-size must be at least 1");
  const Dataset ds = read_dataset(dataset, true);
  const std::vector<std::vector<std::size_t>> groups = scene_groups(ds);
  if (groups.empty()) throw std::runtime_error(dataset.string() + ": no samples, so no scenario to export");
  std::map<std::size_t, RunMap> maps;
  const std::vector<ObjectIds> ids = object_ids(ds);
  for (const auto& g : groups) {
    const std::size_t run = ds.sample_run[g.front()];
    if (!maps.contains(run)) maps.emplace(run, run_map(dataset, ds, run));
  }
  ExportStats stats;
  stats.shards = (groups.size() + options.shard_size - 1) / options.shard_size;
  nlohmann::ordered_json labels = {{"format", "intentloop-womd-labels"}, {"dataset", dataset.string()}, {"scenarios", nlohmann::ordered_json::object()}};
  Progress progress("export womd", static_cast<double>(groups.size()), options.progress);
  StagedFiles files(std::filesystem::absolute(out_dir).lexically_normal());
  std::map<std::string, std::set<LaneId>> lanes_of_net;
  // Scenes are built by the threads a batch at a time and written in order: the same bytes as one thread.
  const std::size_t batch = 8 * static_cast<std::size_t>(std::max(1, options.threads));
  std::vector<Encoded> built;
  for (std::size_t first = 0; first < groups.size(); first += batch) {
    built.assign(std::min(batch, groups.size() - first), {});
    parallel_slices(built.size(), options.threads, [&](std::size_t begin, std::size_t end) {
      for (std::size_t k = begin; k < end; ++k) {
        const std::size_t run = ds.sample_run[groups[first + k].front()];
        built[k] = encode(ds, groups[first + k], maps.at(run), ids.at(run), options);
      }
    });
    for (std::size_t k = 0; k < built.size(); ++k) {
      Encoded& e = built[k];
      const std::size_t g = first + k;
      lanes_of_net[ds.runs[ds.sample_run[groups[g].front()]].net_hash].insert(e.lanes.begin(), e.lanes.end());
      stats.tracks += e.tracks, stats.targets += e.targets, stats.map_features += e.map_features;
      labels["scenarios"][e.id] = std::move(e.labels);
      files.append(shard_name(g / options.shard_size, stats.shards), e.record);
      ++stats.scenarios;
    }
    progress.update(static_cast<double>(stats.scenarios), std::to_string(stats.scenarios) + " scenarios");
  }
  progress.finish(std::to_string(stats.scenarios) + " scenarios");
  labels["nets"] = nlohmann::ordered_json::object();
  for (const auto& [run, m] : maps) {
    const std::string& hash = ds.runs[run].net_hash;
    if (!labels["nets"].contains(hash)) labels["nets"][hash] = {{"lanes", lane_rows(m.net.graph, lanes_of_net.at(hash))}};
  }
  files.close();
  files.write("labels.json", labels.dump(1) + "\n");
  files.commit();
  return stats;
}

}  // namespace intentloop::womd
