#include "bridge/womd/womd_export.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <unordered_map>

#include <unistd.h>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "bridge/data/dataset.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/womd/tfrecord.hpp"
#include "common/atomic_file.hpp"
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
    LaneId lane = from->second;
    for (LaneId via : lanes[from->second].successors) {
      const auto& next = lanes[via].successors;
      if (lanes[via].function == LaneFunction::internal && std::find(next.begin(), next.end(), to->second) != next.end()) lane = via;
    }
    m.signals.push_back({lane, lanes[from->second].shape.back(), l});
  }
  return m;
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
  return {{"track_index", track_index}, {"agent_id", s.agent_id}, {"violation", std::string(to_string(s.violation))},
          {"violation_phase", std::string(to_string(s.violation_phase))}, {"deviation_m", num(s.deviation_m)},
          {"sumo_contact", s.sumo_contact}};
}

struct Built {
  pb::Scenario& scenario;  // on the caller's arena: millions of small messages, freed at once
  nlohmann::ordered_json labels;
};

// One scene: its targets first (the tracks to predict), then their neighbours, then the map and the signals.
Built build_scenario(const Dataset& ds, const std::vector<std::size_t>& members, const RunMap& m, const ExportOptions& o,
                     pb::Scenario& scenario) {
  Built b{scenario, {}};
  const Sample& first = ds.samples[members.front()];
  const std::size_t run = ds.sample_run[members.front()];
  const DatasetRun& r = ds.runs[run];
  b.scenario.set_scenario_id(scenario_id(r.scenario, r.seed, first.time_s));
  const double step_s = ds.meta.step_length_s;
  for (int k = 0; k < kSteps; ++k) b.scenario.add_timestamps_seconds(first.time_s + (k - (kHistorySteps - 1)) * step_s);
  b.scenario.set_current_time_index(kHistorySteps - 1);
  std::map<std::string, int> index_of;
  std::vector<Eigen::Vector2d> positions;
  nlohmann::ordered_json ids = nlohmann::ordered_json::array(), targets = nlohmann::ordered_json::array();
  for (std::size_t i : members) {
    const Sample& s = ds.samples[i];
    const int index = static_cast<int>(index_of.size());
    index_of.emplace(s.agent_id, index);
    add_track(b.scenario, index, s.agent_class, s.past, s.future, s.future_valid);
    b.scenario.add_tracks_to_predict()->set_track_index(index);
    targets.push_back(target_label(s, index));
    ids.push_back(s.agent_id);
    positions.emplace_back(s.past.states.back().x_m, s.past.states.back().y_m);
  }
  for (std::size_t i : members) {
    for (const Neighbour& nb : ds.samples[i].neighbours) {
      if (!index_of.emplace(nb.id, static_cast<int>(index_of.size())).second) continue;
      add_track(b.scenario, index_of.at(nb.id), nb.agent_class, nb.past(), nb.future().states, nb.future().valid);
      ids.push_back(nb.id);
      if (nb.past().valid.back()) positions.emplace_back(nb.past().states.back().x_m, nb.past().states.back().y_m);
    }
  }
  // No SDC in an open-loop recording: the ego when there is one, else the first target (WOMD.md).
  const auto ego = index_of.find("ego");
  b.scenario.set_sdc_track_index(ego != index_of.end() ? ego->second : 0);
  const std::set<LaneId> kept = lanes_near(m.net.graph, positions, o.map_radius_m);
  for (LaneId id : kept) add_lane(b.scenario, m.net.graph, id, kept);
  add_signals(b.scenario, m, run < ds.signals.size() ? &ds.signals[run] : nullptr, first.time_s, step_s, kept);
  b.labels = {{"run", r.scenario}, {"seed", r.seed}, {"time_s", first.time_s}, {"track_ids", ids}, {"targets", targets}};
  return b;
}

std::string shard_name(std::size_t shard, std::size_t shards) {
  char name[64];
  std::snprintf(name, sizeof name, "womd.tfrecord-%05zu-of-%05zu", shard, shards);
  return name;
}

}  // namespace

std::string scenario_id(const std::string& scenario, std::uint64_t seed, double time_s) {
  return scenario + "-seed" + std::to_string(seed) + "-t" + std::to_string(std::llround(time_s * 10.0));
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
  void commit() {
    std::filesystem::create_directories(out_dir_);
    for (const std::string& name : names_) std::filesystem::rename(stage_ / name, out_dir_ / name);
  }

 private:
  std::filesystem::path out_dir_, stage_;
  std::vector<std::string> names_;
};

ExportStats export_womd(const std::filesystem::path& dataset, const std::filesystem::path& out_dir, const ExportOptions& options) {
  if (options.shard_size == 0) throw std::invalid_argument("--shard-size must be at least 1");
  const Dataset ds = read_dataset(dataset, true);
  const std::vector<std::vector<std::size_t>> groups = scene_groups(ds);
  if (groups.empty()) throw std::runtime_error(dataset.string() + ": no samples, so no scenario to export");
  std::map<std::size_t, RunMap> maps;
  ExportStats stats;
  stats.shards = (groups.size() + options.shard_size - 1) / options.shard_size;
  nlohmann::ordered_json labels = {{"format", "intentloop-womd-labels"}, {"dataset", dataset.string()}, {"scenarios", nlohmann::ordered_json::object()}};
  Progress progress("export womd", static_cast<double>(groups.size()), options.progress);
  StagedFiles files(std::filesystem::absolute(out_dir).lexically_normal());
  std::string shard;
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const std::size_t run = ds.sample_run[groups[g].front()];
    if (!maps.contains(run)) maps.emplace(run, run_map(dataset, ds, run));
    google::protobuf::Arena arena;
    Built b = build_scenario(ds, groups[g], maps.at(run), options, *google::protobuf::Arena::CreateMessage<pb::Scenario>(&arena));
    stats.tracks += static_cast<std::size_t>(b.scenario.tracks_size());
    stats.targets += static_cast<std::size_t>(b.scenario.tracks_to_predict_size());
    stats.map_features += static_cast<std::size_t>(b.scenario.map_features_size());
    labels["scenarios"][b.scenario.scenario_id()] = std::move(b.labels);
    append_record(shard, b.scenario.SerializeAsString());
    if ((g + 1) % options.shard_size == 0 || g + 1 == groups.size()) {
      files.write(shard_name(g / options.shard_size, stats.shards), shard);
      shard.clear();
    }
    ++stats.scenarios;
    progress.update(static_cast<double>(g + 1), std::to_string(g + 1) + " scenarios");
  }
  progress.finish(std::to_string(stats.scenarios) + " scenarios");
  files.write("labels.json", labels.dump(1) + "\n");
  files.commit();
  return stats;
}

}  // namespace intentloop::womd
