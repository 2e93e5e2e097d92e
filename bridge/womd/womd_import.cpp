#include "bridge/womd/womd_import.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <memory>
#include <charconv>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>
#include <string>

#include <google/protobuf/arena.h>
#include <google/protobuf/unknown_field_set.h>
#include <nlohmann/json.hpp>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/womd/tfrecord.hpp"
#include "bridge/womd/womd_export.hpp"
#include "common/progress.hpp"
#include "common/read_file.hpp"
#include "womd.pb.h"

namespace intentloop::womd {
namespace {

namespace pb = waymo::open_dataset;
using Json = nlohmann::json;

constexpr int kSteps = kHistorySteps + kFutureSteps;  // 91
constexpr double kStep_s = 0.1;
constexpr double kMpsPerMph = 0.44704;
// WOMD's lanes have no width; SUMO's default lane width stands in (WOMD.md).
constexpr double kDefaultLaneWidth_m = 3.2;
// Scenario fields WOMD defines that we do not read: lidar (12) and camera tokens (13).
constexpr std::array<int, 2> kKnownUnread = {12, 13};

[[noreturn]] void fail(const std::string& where, const std::string& message) { throw std::runtime_error(where + ": " + message); }

// What an `export womd` wrote beside the records (WOMD.md, labels.json).
struct LaneRow {
  std::string id;
  double width_m = 0, length_m = 0;
  std::string allow, change_left, change_right;
};
struct Labels {
  std::filesystem::path file;
  Json scenarios = Json::object();
  std::map<std::string, std::map<std::int64_t, LaneRow>> lanes_of_net;  // net hash -> feature id -> row
};

Labels read_labels(const std::filesystem::path& file) {
  Labels l;
  l.file = file;
  Json j;
  try {
    j = Json::parse(read_file_bytes(file));
  } catch (const std::exception& e) {
    fail(file.string(), std::string("not a labels file: ") + e.what());
  }
  if (j.value("format", "") != "intentloop-womd-labels") fail(file.string(), "format is not \"intentloop-womd-labels\"");
  try {
    l.scenarios = j.at("scenarios");
    const Json nets = j.value("nets", Json::object());
    for (const auto& [hash, net] : nets.items()) {
      for (const Json& r : net.at("lanes")) {
        l.lanes_of_net[hash][r.at(0).get<std::int64_t>()] = {r.at(1), r.at(2), r.at(3), r.at(4), r.at(5), r.at(6)};
      }
    }
  } catch (const Json::exception& e) {
    fail(file.string(), std::string("malformed labels: ") + e.what());
  }
  return l;
}

struct WomdTrack {  // one of a Scenario's tracks, read
  int id = 0;
  AgentClass agent_class = AgentClass::vehicle;
  std::array<StateRow, kSteps> states{};
  std::array<std::uint8_t, kSteps> valid{};
};

struct MapLane {
  std::int64_t id = 0;
  LaneFunction function = LaneFunction::normal;
  std::vector<Eigen::Vector2d> shape;
  double speed_mps = 0, width_m = kDefaultLaneWidth_m;
  pb::LaneCenter::LaneType type = pb::LaneCenter::TYPE_UNDEFINED;
  std::vector<std::int64_t> exits;
  std::vector<std::int64_t> left, right;  // neighbours as WOMD lists them
};

struct Scene {
  std::string where;  // "FILE: record N (scenario ID)"
  std::string_view record;  // its bytes, in the mapped file: read again to write it
  std::string scenario_id;
  double time_s = 0;
  std::vector<WomdTrack> tracks;
  std::vector<int> targets;  // track indices
  std::map<std::int64_t, MapLane> lanes;
  std::vector<std::pair<std::int64_t, char>> signals;  // lane-state lane at t, SUMO's letter for its state
  const Json* label = nullptr;
};

// A speed limit in m/s from mph, on SUMO's two decimals where it lies within rounding of them.
double speed_from_mph(double mph) {
  const double mps = mph * kMpsPerMph;
  const double two_decimals = std::round(mps * 100.0) / 100.0;
  return std::abs(two_decimals - mps) < 1e-9 ? two_decimals : mps;
}

void check_fields(const pb::Scenario& s, const std::string& where) {
  const google::protobuf::UnknownFieldSet& unknown = s.GetReflection()->GetUnknownFields(s);
  std::string numbers;
  for (int i = 0; i < unknown.field_count(); ++i) {
    const int n = unknown.field(i).number();
    if (std::find(kKnownUnread.begin(), kKnownUnread.end(), n) != kKnownUnread.end()) continue;
    numbers += (numbers.empty() ? "" : ", ") + std::to_string(n);
  }
  if (!numbers.empty()) fail(where, "has fields a Scenario does not define (numbers " + numbers + "): a proto of another type?");
  if (s.scenario_id().empty()) fail(where, "scenario_id is empty: not a Scenario?");
  if (s.timestamps_seconds_size() != kSteps || s.current_time_index() != kHistorySteps - 1) {
    fail(where, "timestamps_seconds has " + std::to_string(s.timestamps_seconds_size()) + " steps, current_time_index " +
                    std::to_string(s.current_time_index()) + "; import needs 91 and 10 (1 s of history, 8 s of future: WOMD's test split has no future)");
  }
  for (int k = 1; k < kSteps; ++k) {
    if (std::abs(s.timestamps_seconds(k) - s.timestamps_seconds(k - 1) - kStep_s) > 1e-3) {
      fail(where, "timestamps_seconds[" + std::to_string(k) + "] is not 0.1 s after the step before");
    }
  }
  if (s.tracks_to_predict_size() == 0) fail(where, "tracks_to_predict is empty: nothing to predict");
}

WomdTrack read_track(const pb::Track& t, const std::string& where) {
  WomdTrack out;
  out.id = t.id();
  switch (t.object_type()) {
    case pb::Track::TYPE_VEHICLE: out.agent_class = AgentClass::vehicle; break;
    case pb::Track::TYPE_PEDESTRIAN: out.agent_class = AgentClass::pedestrian; break;
    case pb::Track::TYPE_CYCLIST: out.agent_class = AgentClass::cyclist; break;
    default: fail(where, "object_type " + std::to_string(t.object_type()) + " (unset or other)");
  }
  if (t.states_size() != kSteps) fail(where, "has " + std::to_string(t.states_size()) + " states, not 91");
  for (int k = 0; k < kSteps; ++k) {
    const pb::ObjectState& o = t.states(k);
    const auto uk = static_cast<std::size_t>(k);
    out.valid[uk] = o.valid() ? 1 : 0;
    if (!o.valid()) continue;
    StateRow& r = out.states[uk];
    r = {static_cast<float>(o.center_x()), static_cast<float>(o.center_y()), o.heading(), o.velocity_x(), o.velocity_y(),
         static_cast<float>(std::hypot(double(o.velocity_x()), double(o.velocity_y()))), 0.0F, o.length(), o.width()};
    for (float v : {r.x_m, r.y_m, r.heading_rad, r.vx_mps, r.vy_mps, r.length_m, r.width_m}) {
      if (!std::isfinite(v)) fail(where, "state " + std::to_string(k) + " is not finite");
    }
    // WOMD has no acceleration: the speed's change over the step, 0 where the step before is unknown (as record does at departure).
    if (k > 0 && out.valid[uk - 1]) r.accel_mps2 = static_cast<float>((double(r.speed_mps) - out.states[uk - 1].speed_mps) / kStep_s);
  }
  return out;
}

std::vector<Eigen::Vector2d> points(const google::protobuf::RepeatedPtrField<pb::MapPoint>& ps) {
  std::vector<Eigen::Vector2d> out;
  for (const pb::MapPoint& p : ps) {
    const Eigen::Vector2d q(p.x(), p.y());
    if (out.empty() || q != out.back()) out.push_back(q);
  }
  return out;
}

// Lanes and crosswalks; road lines, road edges and stop signs say nothing our lane graph holds (WOMD.md).
void read_map(const pb::Scenario& s, Scene& scene) {
  for (const pb::MapFeature& f : s.map_features()) {
    MapLane lane;
    lane.id = f.id();
    if (f.has_lane()) {
      const pb::LaneCenter& c = f.lane();
      lane.shape = points(c.polyline());
      lane.function = c.interpolating() ? LaneFunction::internal : LaneFunction::normal;
      if (!std::isfinite(c.speed_limit_mph()) || c.speed_limit_mph() < 0) {
        fail(scene.where, "map_features id " + std::to_string(f.id()) + ": speed_limit_mph " + std::to_string(c.speed_limit_mph()));
      }
      lane.speed_mps = speed_from_mph(c.speed_limit_mph());
      lane.type = c.type();
      lane.exits.assign(c.exit_lanes().begin(), c.exit_lanes().end());
      for (const pb::LaneNeighbor& n : c.left_neighbors()) lane.left.push_back(n.feature_id());
      for (const pb::LaneNeighbor& n : c.right_neighbors()) lane.right.push_back(n.feature_id());
      if (lane.shape.size() < 2) continue;  // a point is no lane (WOMD has a few)
    } else if (f.has_crosswalk() && f.crosswalk().polygon_size() == 4) {
      // Export's rectangle: the centreline joins the middles of its short sides.
      const auto p = points(f.crosswalk().polygon());
      if (p.size() != 4) continue;
      lane.function = LaneFunction::crossing;
      lane.shape = {0.5 * (p[0] + p[3]), 0.5 * (p[1] + p[2])};
      lane.width_m = (p[0] - p[3]).norm();
      lane.speed_mps = 2.78;  // SUMO's crossing speed
      if (!(lane.width_m > 0) || lane.shape[0] == lane.shape[1]) continue;
    } else {
      continue;
    }
    for (const Eigen::Vector2d& q : lane.shape) {
      if (!q.allFinite()) fail(scene.where, "map_features id " + std::to_string(f.id()) + ": a point is not finite");
    }
    scene.lanes.emplace(lane.id, std::move(lane));
  }
}

// SUMO's letter for a WOMD lane state: what the dataset's signal states hold.
char signal_letter(pb::TrafficSignalLaneState::State state) {
  switch (state) {
    case pb::TrafficSignalLaneState::LANE_STATE_STOP:
    case pb::TrafficSignalLaneState::LANE_STATE_ARROW_STOP:
    case pb::TrafficSignalLaneState::LANE_STATE_FLASHING_STOP: return 'r';
    case pb::TrafficSignalLaneState::LANE_STATE_CAUTION:
    case pb::TrafficSignalLaneState::LANE_STATE_ARROW_CAUTION:
    case pb::TrafficSignalLaneState::LANE_STATE_FLASHING_CAUTION: return 'y';
    case pb::TrafficSignalLaneState::LANE_STATE_GO:
    case pb::TrafficSignalLaneState::LANE_STATE_ARROW_GO: return 'G';
    default: return 'O';
  }
}

// `with_map`: also its lanes and lane states (the first pass; the second reads the tracks again, not the map).
Scene read_scene(std::string_view bytes, const std::string& where, const Labels* labels, bool with_map) {
  google::protobuf::Arena arena;
  auto* s = google::protobuf::Arena::CreateMessage<pb::Scenario>(&arena);
  if (!s->ParseFromArray(bytes.data(), static_cast<int>(bytes.size()))) fail(where, "not a waymo.open_dataset.Scenario (protobuf cannot parse it)");
  Scene scene;
  scene.record = bytes;
  scene.where = where + " (scenario " + (s->scenario_id().empty() ? "without id" : s->scenario_id()) + ")";
  check_fields(*s, scene.where);
  scene.scenario_id = s->scenario_id();
  scene.time_s = s->timestamps_seconds(kHistorySteps - 1);
  for (int i = 0; i < s->tracks_size(); ++i) scene.tracks.push_back(read_track(s->tracks(i), scene.where + ": tracks[" + std::to_string(i) + "]"));
  for (const pb::RequiredPrediction& p : s->tracks_to_predict()) {
    const int i = p.track_index();
    if (i < 0 || i >= s->tracks_size()) fail(scene.where, "tracks_to_predict names track_index " + std::to_string(i) + " of " + std::to_string(s->tracks_size()));
    if (!scene.tracks[static_cast<std::size_t>(i)].valid[kHistorySteps - 1]) {
      fail(scene.where, "tracks_to_predict: track_index " + std::to_string(i) + " has no valid state at current_time_index");
    }
    scene.targets.push_back(i);
  }
  if (with_map) read_map(*s, scene);
  if (with_map && s->dynamic_map_states_size() > kHistorySteps - 1) {
    for (const pb::TrafficSignalLaneState& ls : s->dynamic_map_states(kHistorySteps - 1).lane_states()) {
      scene.signals.emplace_back(ls.lane(), signal_letter(ls.state()));
    }
  }
  if (labels) {
    const auto it = labels->scenarios.find(scene.scenario_id);
    if (it == labels->scenarios.end()) fail(scene.where, "not in " + labels->file.string());
    scene.label = &*it;
  }
  return scene;
}


// ---- The map: a minimal .net.xml our reader takes (edges, lanes, connections; no junctions).

std::string xml_escaped(std::string_view text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// The shortest text that reads back as the same double.
std::string number(double v) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, end);
}

struct Placed {
  std::string edge;
  int index = 0;
};

// Lanes WOMD lists as each other's only left and right neighbour become one
// edge, indexed from the right, so the lane graph offers the change between
// them (WOMD.md); every other lane is an edge of its own.
std::map<std::int64_t, Placed> place_without_labels(const std::map<std::int64_t, MapLane>& lanes) {
  std::map<std::int64_t, std::int64_t> left_of, right_of;
  for (const auto& [id, l] : lanes) {
    if (l.left.size() != 1 || !lanes.contains(l.left[0])) continue;
    const MapLane& other = lanes.at(l.left[0]);
    if (other.right.size() == 1 && other.right[0] == id && other.function == l.function) left_of[id] = other.id, right_of[other.id] = id;
  }
  // An edge is named after its rightmost lane; a junction's edges start with ':' as SUMO's do.
  const auto edge_of = [](std::int64_t id, const MapLane& l) { return (l.function == LaneFunction::internal ? ":w" : "w") + std::to_string(id); };
  std::map<std::int64_t, Placed> placed;
  for (const auto& [id, l] : lanes) {
    if (right_of.contains(id)) continue;  // not the rightmost of its edge
    const std::string edge = edge_of(id, l);
    int index = 0;
    for (std::int64_t at = id;; at = left_of.at(at)) {
      placed[at] = {edge, index++};
      if (!left_of.contains(at) || placed.contains(left_of.at(at))) break;
    }
  }
  for (const auto& [id, l] : lanes) {
    if (!placed.contains(id)) placed[id] = {edge_of(id, l), 0};  // a ring of neighbours
  }
  return placed;
}

std::map<std::int64_t, Placed> place_with_labels(const std::map<std::int64_t, MapLane>& lanes, const std::map<std::int64_t, LaneRow>& rows,
                                                 const std::string& where) {
  std::map<std::int64_t, Placed> placed;
  for (const auto& [id, l] : lanes) {
    const auto row = rows.find(id);
    if (row == rows.end()) fail(where, "map_features id " + std::to_string(id) + " has no row in the labels' lanes");
    const std::size_t cut = row->second.id.rfind('_');
    if (cut == std::string::npos) fail(where, "the labels' lane '" + row->second.id + "' is not <edge>_<index>");
    placed[id] = {row->second.id.substr(0, cut), std::stoi(row->second.id.substr(cut + 1))};
  }
  return placed;
}

double polyline_length_m(const std::vector<Eigen::Vector2d>& shape) {
  double s = 0;
  for (std::size_t i = 1; i < shape.size(); ++i) s += (shape[i] - shape[i - 1]).norm();
  return s;
}

std::string lane_xml(const MapLane& l, const Placed& at, const LaneRow* row) {
  std::string x = "    <lane id=\"" + xml_escaped(at.edge + "_" + std::to_string(at.index)) + "\" index=\"" + std::to_string(at.index) +
                  "\" speed=\"" + number(l.speed_mps) + "\" length=\"" + number(row ? row->length_m : polyline_length_m(l.shape)) +
                  "\" width=\"" + number(row ? row->width_m : l.width_m) + "\"";
  if (row) {
    x += " allow=\"" + row->allow + "\" changeLeft=\"" + row->change_left + "\" changeRight=\"" + row->change_right + "\"";
  } else if (l.function == LaneFunction::crossing) {
    x += " allow=\"pedestrian\"";
  } else if (l.type == pb::LaneCenter::TYPE_BIKE_LANE) {
    x += " allow=\"bicycle\"";
  } else {
    x += l.type == pb::LaneCenter::TYPE_FREEWAY ? " disallow=\"pedestrian bicycle\"" : " disallow=\"pedestrian\"";
  }
  x += " shape=\"";
  for (std::size_t i = 0; i < l.shape.size(); ++i) x += (i ? " " : "") + number(l.shape[i].x()) + "," + number(l.shape[i].y());
  return x + "\"/>\n";
}

const char* function_name(LaneFunction f) {
  return f == LaneFunction::internal ? "internal" : f == LaneFunction::crossing ? "crossing" : "normal";
}

// The run's net.
std::string net_xml(const std::map<std::int64_t, Placed>& placed, const std::map<std::int64_t, MapLane>& lanes,
                    const std::map<std::int64_t, LaneRow>* rows, const std::string& where) {
  std::map<std::string, std::map<int, std::int64_t>> edges;  // edge -> index -> feature
  std::vector<std::string> edge_order;                       // by their lanes' lowest feature id
  for (const auto& [id, at] : placed) {
    if (!edges.contains(at.edge)) edge_order.push_back(at.edge);
    if (!edges[at.edge].emplace(at.index, id).second) fail(where, "two lanes are lane " + std::to_string(at.index) + " of edge " + at.edge);
  }
  std::string x = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- imported from WOMD by intentloop: lanes and links only -->\n<net version=\"1.9\">\n";
  for (const std::string& e : edge_order) {
    const MapLane& first = lanes.at(edges.at(e).begin()->second);
    x += "  <edge id=\"" + xml_escaped(e) + "\" function=\"" + function_name(first.function) + "\">\n";
    for (const auto& [index, id] : edges.at(e)) x += lane_xml(lanes.at(id), placed.at(id), rows ? &rows->at(id) : nullptr);
    x += "  </edge>\n";
  }
  for (const auto& [id, l] : lanes) {
    for (std::int64_t next : l.exits) {
      if (!placed.contains(next)) continue;  // outside the scenario's excerpt
      const Placed &a = placed.at(id), &b = placed.at(next);
      x += "  <connection from=\"" + xml_escaped(a.edge) + "\" to=\"" + xml_escaped(b.edge) + "\" fromLane=\"" + std::to_string(a.index) +
           "\" toLane=\"" + std::to_string(b.index) + "\"/>\n";
    }
  }
  return x + "</net>\n";
}


// ---- The samples of a scene.

const char* default_vclass(AgentClass c) {
  return c == AgentClass::vehicle ? "passenger" : c == AgentClass::cyclist ? "bicycle" : "pedestrian";
}

struct Agent {
  std::string id, vclass;
  const WomdTrack* track = nullptr;
  std::shared_ptr<Neighbour::States> states;
};

std::vector<Agent> agents_of(const Scene& sc) {
  std::vector<Agent> agents;
  for (std::size_t k = 0; k < sc.tracks.size(); ++k) {
    const WomdTrack& t = sc.tracks[k];
    Agent a{std::to_string(t.id), default_vclass(t.agent_class), &t, std::make_shared<Neighbour::States>()};
    if (sc.label) {
      a.id = sc.label->at("track_ids").at(k).get<std::string>();
      a.vclass = sc.label->at("track_vclasses").at(k).get<std::string>();
    }
    std::copy_n(t.states.begin(), kHistorySteps, a.states->past.states.begin());
    std::copy_n(t.valid.begin(), kHistorySteps, a.states->past.valid.begin());
    std::copy_n(t.states.begin() + kHistorySteps, kFutureSteps, a.states->future.states.begin());
    std::copy_n(t.valid.begin() + kHistorySteps, kFutureSteps, a.states->future.valid.begin());
    agents.push_back(std::move(a));
  }
  return agents;
}

void apply_label(const Json& target, Sample& s, const std::string& where) {
  s.lane_id = target.value("lane_id", "");
  const auto violation = violation_from_string(target.at("violation").get<std::string>());
  const auto phase = violation_phase_from_string(target.at("violation_phase").get<std::string>());
  if (!violation || !phase) fail(where, "labels of " + s.agent_id + ": unknown violation or phase");
  s.violation = *violation;
  s.violation_phase = *phase;
  auto num = [&](const char* key) { return target.contains(key) && target[key].is_number() ? target[key].get<double>() : std::nan(""); };
  s.violation_start_s = num("violation_start_s");
  s.deviation_m = num("deviation_m");
  s.sumo_contact = target.value("sumo_contact", false);
}

// The targets, with every other agent present at t within the radius as a
// neighbour, sorted by id (as record cuts them: bridge/data/sample_cutter.cpp).
std::vector<Sample> scene_samples(const Scene& sc, std::uint64_t seed, double radius_m) {
  const std::vector<Agent> agents = agents_of(sc);
  std::vector<std::size_t> present;
  for (std::size_t k = 0; k < agents.size(); ++k) if (agents[k].track->valid[kHistorySteps - 1]) present.push_back(k);
  std::sort(present.begin(), present.end(), [&](std::size_t a, std::size_t b) { return agents[a].id < agents[b].id; });
  std::map<int, const Json*> label_of;
  if (sc.label) for (const Json& t : sc.label->at("targets")) label_of[t.at("track_index").get<int>()] = &t;
  std::vector<Sample> out;
  const double radius_sq = radius_m * radius_m;
  for (const int k : sc.targets) {
    const Agent& a = agents[static_cast<std::size_t>(k)];
    Sample& s = out.emplace_back();
    s.agent_id = a.id, s.agent_class = a.track->agent_class, s.vclass = a.vclass, s.time_s = sc.time_s, s.seed = seed;
    s.past = a.states->past;
    s.future = a.states->future.states;
    s.future_valid = a.states->future.valid;
    if (sc.label) {
      if (!label_of.contains(k)) fail(sc.where, "the labels have no target with track_index " + std::to_string(k));
      apply_label(*label_of.at(k), s, sc.where);
    }
    const StateRow& me = a.track->states[kHistorySteps - 1];
    for (std::size_t o : present) {
      if (o == static_cast<std::size_t>(k)) continue;
      const StateRow& it = agents[o].track->states[kHistorySteps - 1];
      const double dx = it.x_m - me.x_m, dy = it.y_m - me.y_m;  // float differences, as the cutter takes them
      if (dx * dx + dy * dy > radius_sq) continue;
      s.neighbours.push_back({agents[o].id, agents[o].track->agent_class, agents[o].vclass, agents[o].states});
    }
  }
  return out;
}

// ---- Runs: a scenario each, or with labels the run it was exported from.

struct Run {
  DatasetRun run;
  std::string net_hash;  // the exported run's net, with labels
  std::map<std::int64_t, MapLane> lanes;  // the union of its scenes' lanes (an exported run's scenes hold excerpts of one net)
  std::vector<Scene> scenes;              // checked, without their tracks and lanes: they are read again to be written
};

std::string run_key(const Scene& sc) {
  if (!sc.label) return std::string(kWomdRunPrefix) + sc.scenario_id;
  return sc.label->at("run").get<std::string>() + "\n" + std::to_string(sc.label->at("seed").get<std::uint64_t>());
}

void add_scene(std::vector<Run>& runs, std::map<std::string, std::size_t>& run_of, Scene sc, const std::filesystem::path& file) {
  const std::string key = run_key(sc);
  auto [it, fresh] = run_of.try_emplace(key, runs.size());
  if (fresh) {
    Run& r = runs.emplace_back();
    r.run.scenario = sc.label ? sc.label->at("run").get<std::string>() : key;
    r.run.seed = sc.label ? sc.label->at("seed").get<std::uint64_t>() : 0;
    r.run.scenario_file = "womd:" + file.string();
    r.run.net_file = r.run.scenario_file;
    r.net_hash = sc.label ? sc.label->value("net", "") : "";
  }
  Run& r = runs[it->second];
  for (auto& [id, l] : sc.lanes) r.lanes.try_emplace(id, std::move(l));
  sc.lanes.clear();
  sc.tracks = {};  // a scene's tracks are megabytes: held once, while it is written
  r.scenes.push_back(std::move(sc));
}

// The normal lane a junction's internal lane comes from (forwards: goes to), or kNoId.
LaneId normal_end(const LaneGraph& g, LaneId lane, bool forwards) {
  for (int hops = 0; lane != kNoId && g.lane(lane).function != LaneFunction::normal && hops < 8; ++hops) {
    const auto& next = forwards ? g.lane(lane).successors : g.lane(lane).predecessors;
    lane = next.empty() ? kNoId : next.front();
  }
  return lane;
}

// The run's signals (bridge/data/DATASET.md) from its scenes' lane states at t: a link per
// signalled lane, from the lane before its junction to the lane after it; 'O' (off) where a
// scene does not list the lane.
DatasetSignals run_signals(const Run& r, const std::map<std::int64_t, Placed>& placed, const LaneGraph& g) {
  DatasetSignals out;
  std::map<std::int64_t, std::size_t> link_of;
  for (const Scene& sc : r.scenes) {
    for (const auto& [feature, letter] : sc.signals) {
      const auto at = placed.find(feature);
      if (at == placed.end() || link_of.contains(feature)) continue;
      const auto lane = g.find_lane(at->second.edge + "_" + std::to_string(at->second.index));
      if (!lane) continue;
      const bool junction = g.lane(*lane).function != LaneFunction::normal;
      const LaneId from = junction ? normal_end(g, *lane, false) : *lane;
      const LaneId to = normal_end(g, g.lane(*lane).successors.empty() ? kNoId : g.lane(*lane).successors.front(), true);
      if (from == kNoId || to == kNoId) continue;
      link_of.emplace(feature, out.links.size());
      out.links.push_back({g.lane(from).id, g.lane(to).id, "womd", static_cast<int>(out.links.size())});
    }
  }
  if (out.links.empty()) return out;
  for (const Scene& sc : r.scenes) {
    out.times_s.push_back(sc.time_s);
    const std::size_t row = out.states.size();
    out.states.resize(row + out.links.size(), 'O');
    for (const auto& [feature, letter] : sc.signals) {
      if (const auto l = link_of.find(feature); l != link_of.end()) out.states[row + l->second] = letter;
    }
  }
  return out;
}

// A file's bytes, mapped: records are views into it, and the page cache holds it, not our heap.
class MappedFile {
 public:
  explicit MappedFile(const std::filesystem::path& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) fail(path.string(), std::string("cannot open: ") + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd);
      fail(path.string(), "not a regular file");
    }
    size_ = static_cast<std::size_t>(st.st_size);
    if (size_ > 0) data_ = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd, 0);
    ::close(fd);
    if (data_ == MAP_FAILED) fail(path.string(), std::string("cannot map: ") + std::strerror(errno));
  }
  ~MappedFile() {
    if (data_ != nullptr && data_ != MAP_FAILED) ::munmap(data_, size_);
  }
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  std::string_view bytes() const { return size_ == 0 ? std::string_view() : std::string_view(static_cast<const char*>(data_), size_); }

 private:
  void* data_ = nullptr;
  std::size_t size_ = 0;
};

std::vector<std::filesystem::path> labels_candidates(const std::vector<std::filesystem::path>& files, const ImportOptions& o) {
  if (!o.use_labels) return {};
  if (o.labels) return {*o.labels};
  const auto beside = files.front().parent_path() / "labels.json";
  if (std::filesystem::exists(beside)) return {beside};
  return {};
}

// Runs `step`, naming the scene and the labels file when the labels lack what it reads of them.
template <class Step>
void with_labels(const std::string& where, const std::optional<Labels>& labels, Step&& step) {
  try {
    step();
  } catch (const Json::exception& e) {
    fail(where, "its entry in " + (labels ? labels->file.string() : std::string("the labels")) + ": " + e.what());
  }
}

}  // namespace

namespace {

// The first pass: every file mapped and split (both CRCs checked), every record read and checked,
// its scene kept without its tracks in its run. `progress` counts records, both passes.
struct FirstPass {
  std::vector<std::unique_ptr<MappedFile>> mapped;
  std::vector<Run> runs;
  std::size_t scenarios = 0;
};

FirstPass read_all(const std::vector<std::filesystem::path>& files, const std::optional<Labels>& labels, bool show_progress,
                   std::optional<Progress>& progress) {
  FirstPass out;
  std::vector<std::vector<std::string_view>> records;
  std::size_t total = 0;
  for (const auto& file : files) {
    records.push_back(split_records(out.mapped.emplace_back(std::make_unique<MappedFile>(file))->bytes(), file.string()));
    if (records.back().empty()) fail(file.string(), "no records");
    total += records.back().size();
  }
  progress.emplace("import womd", 2.0 * static_cast<double>(total), show_progress);
  std::map<std::string, std::size_t> run_of;
  for (std::size_t f = 0; f < files.size(); ++f) {
    for (std::size_t r = 0; r < records[f].size(); ++r) {
      Scene sc = read_scene(records[f][r], files[f].string() + ": record " + std::to_string(r), labels ? &*labels : nullptr, true);
      const std::string where = sc.where;
      with_labels(where, labels, [&] { add_scene(out.runs, run_of, std::move(sc), files[f]); });
      ++out.scenarios;
      progress->update(static_cast<double>(out.scenarios), "read " + std::to_string(out.scenarios) + " of " + std::to_string(total) + " scenarios");
    }
  }
  if (out.runs.size() > 65535) {
    throw std::runtime_error(files.front().string() + " ...: " + std::to_string(out.runs.size()) +
                             " runs (a scenario is a run without labels); a dataset holds at most 65,535: import the files in parts");
  }
  return out;
}

// A run's net as text and as our reader takes it (refused here, not by eval later), and where each lane went.
struct RunNet {
  std::map<std::int64_t, Placed> placed;
  std::string text;
  std::optional<SumoNet> net;
};

RunNet run_net(const Run& r, const std::optional<Labels>& labels) {
  const std::string& where = r.scenes.front().where;
  const std::map<std::int64_t, LaneRow>* rows = nullptr;
  if (labels) {
    const auto it = labels->lanes_of_net.find(r.net_hash);
    if (it == labels->lanes_of_net.end()) fail(where, "the labels have no lanes of net " + r.net_hash);
    rows = &it->second;
  }
  RunNet out;
  out.placed = rows ? place_with_labels(r.lanes, *rows, where) : place_without_labels(r.lanes);
  out.text = net_xml(out.placed, r.lanes, rows, where);
  try {
    out.net = parse_sumo_net(out.text, "the map of " + r.run.scenario);
  } catch (const MapError& e) {
    fail(where, std::string("map_features: ") + e.what());
  }
  return out;
}

}  // namespace

ImportStats import_womd(const std::vector<std::filesystem::path>& files, const std::filesystem::path& output, const ImportOptions& options) {
  if (files.empty()) throw std::invalid_argument("import womd: no TFRecord file given");
  if (!(options.neighbour_radius_m > 0)) throw std::invalid_argument("--neighbour-radius must be positive");
  std::optional<Labels> labels;
  for (const auto& f : labels_candidates(files, options)) labels = read_labels(f);
  ImportStats stats;
  if (labels) stats.labels = labels->file;
  std::optional<Progress> progress;
  FirstPass first = read_all(files, labels, options.progress, progress);
  stats.scenarios = first.scenarios;
  DatasetWriter writer(output, {.step_length_s = kStep_s, .sample_every_s = options.sample_every_s, .neighbour_radius_m = options.neighbour_radius_m});
  std::size_t written = 0;
  for (Run& r : first.runs) {
    RunNet net = run_net(r, labels);
    stats.lanes += r.lanes.size();
    const std::uint16_t run = writer.add_run(r.run, std::move(net.text));
    std::stable_sort(r.scenes.begin(), r.scenes.end(), [](const Scene& a, const Scene& b) { return a.time_s < b.time_s; });
    writer.add_signals(run_signals(r, net.placed, net.net->graph), run);
    for (const Scene& header : r.scenes) {
      Scene sc = read_scene(header.record, "", labels ? &*labels : nullptr, false);  // checked in the first pass
      sc.where = header.where;
      std::vector<Sample> samples;
      with_labels(sc.where, labels, [&] { samples = scene_samples(sc, r.run.seed, options.neighbour_radius_m); });
      stats.samples += samples.size();
      writer.write(samples, run);
      ++written;
      progress->update(static_cast<double>(stats.scenarios + written), "wrote " + std::to_string(written) + " scenarios");
    }
  }
  writer.commit();
  stats.runs = first.runs.size();
  progress->finish(std::to_string(stats.scenarios) + " scenarios, " + std::to_string(stats.samples) + " samples");
  return stats;
}

}  // namespace intentloop::womd
