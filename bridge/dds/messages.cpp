#include "bridge/dds/messages.hpp"

#include <bit>
#include <cmath>

namespace intentloop::dds {
namespace {

// A C sequence pointing at a vector's data; DDS only reads it while writing.
template <class Seq, class T>
void view(Seq& seq, std::vector<T>& v) {
  seq._maximum = seq._length = static_cast<std::uint32_t>(v.size());
  seq._buffer = v.data();
  seq._release = false;
}

template <class Seq>
std::size_t length_of(const Seq& seq) {
  return seq._buffer == nullptr ? 0 : seq._length;
}

char* chars(const std::string& s) { return const_cast<char*>(s.c_str()); }

[[noreturn]] void bad(const std::string& what) { throw MessageError(what); }

template <class Seq>
void expect_length(const Seq& seq, std::size_t expected, const std::string& message, const char* field) {
  if (length_of(seq) != expected) {
    bad(message + ": " + field + " has " + std::to_string(length_of(seq)) + " entries, expected " + std::to_string(expected));
  }
}

template <class Seq>
void expect_finite(const Seq& seq, const std::string& message, const char* field) {
  // A double is not finite when its exponent bits are all set: one integer
  // pass (it vectorises) says whether to look for the culprit.
  constexpr std::uint64_t kExponent = 0x7ff0000000000000ULL;
  std::uint64_t any = 0;
  for (std::size_t i = 0; i < length_of(seq); ++i) {
    any |= static_cast<std::uint64_t>((std::bit_cast<std::uint64_t>(seq._buffer[i]) & kExponent) == kExponent);
  }
  if (any == 0) return;
  for (std::size_t i = 0; i < length_of(seq); ++i) {
    if (!std::isfinite(seq._buffer[i])) bad(message + ": " + field + "[" + std::to_string(i) + "] is not finite");
  }
}

std::string text(const char* s) { return s == nullptr ? std::string() : std::string(s); }

}  // namespace

MapContent map_content_of(const SumoNet& net, const std::string& run_id, const std::string& net_hash) {
  MapContent m;
  m.run_id = run_id;
  m.net_hash = net_hash;
  const LaneGraph& g = net.graph;
  m.max_node_spacing_m = g.options().max_node_spacing_m;
  for (LaneId id = 0; id < g.lanes().size(); ++id) {
    const Lane& l = g.lane(id);
    LaneSpec spec;
    spec.id = l.id;
    spec.edge_id = l.edge_id;
    spec.index = l.index;
    spec.function = l.function;
    spec.shape = l.shape;
    spec.length_m = l.length_m;
    spec.width_m = l.width_m;
    spec.speed_limit_mps = l.speed_limit_mps;
    spec.vclasses = l.vclasses;
    // What the graph keeps of the markings is enough: it is intersected with both lanes again.
    spec.change_left_vclasses = l.left.vclasses;
    spec.change_right_vclasses = l.right.vclasses;
    m.lanes.push_back(std::move(spec));
    for (LaneId s : l.successors) m.successors.push_back({id, s});
    for (LaneId o : l.opposites) m.opposites.push_back({id, o});
  }
  for (const SumoConnection& c : net.connections) {
    if (!c.traffic_light.empty() && c.link_index >= 0) m.signal_links.push_back({c.from, c.to, c.traffic_light, c.link_index});
  }
  return m;
}

LaneGraph lane_graph_of(const MapContent& map) {
  return LaneGraph::build(map.lanes, map.successors, map.opposites, "map of run '" + map.run_id + "' (" + map.net_hash + ")",
                          {.max_node_spacing_m = map.max_node_spacing_m});
}

LaneMapMessage::LaneMapMessage(const MapContent& map) : map_(map) {
  shapes_.resize(map.lanes.size());
  lanes_.resize(map.lanes.size());
  for (std::size_t i = 0; i < map.lanes.size(); ++i) {
    const LaneSpec& s = map.lanes[i];
    for (const auto& p : s.shape) shapes_[i].insert(shapes_[i].end(), {p.x(), p.y()});
    intentloop_msg_Lane& l = lanes_[i];
    l.id = chars(s.id);
    l.edge_id = chars(s.edge_id);
    l.index = s.index;
    l.function = static_cast<std::uint8_t>(s.function);
    l.length_m = s.length_m;
    l.width_m = s.width_m;
    l.speed_limit_mps = s.speed_limit_mps;
    l.vclasses = s.vclasses.value_or(VClassSet::of_classes(s.permitted)).bits();
    l.change_left_vclasses = s.change_left_vclasses.value_or(VClassSet::of_classes(s.change_left)).bits();
    l.change_right_vclasses = s.change_right_vclasses.value_or(VClassSet::of_classes(s.change_right)).bits();
    view(l.shape_xy_m, shapes_[i]);
  }
  for (const LaneLink& k : map.successors) successors_.push_back({k.from, k.to});
  for (const LaneLink& k : map.opposites) opposites_.push_back({k.from, k.to});
  for (const SignalLinkSpec& s : map.signal_links) signals_.push_back({s.from, s.to, chars(s.traffic_light), s.link_index});
  msg_.run_id = chars(map.run_id);
  msg_.net_hash = chars(map.net_hash);
  msg_.max_node_spacing_m = map.max_node_spacing_m;
  view(msg_.lanes, lanes_);
  view(msg_.successors, successors_);
  view(msg_.opposites, opposites_);
  view(msg_.signal_links, signals_);
}

MapContent map_content_from(const intentloop_msg_LaneMap& msg) {
  MapContent m;
  m.run_id = text(msg.run_id);
  m.net_hash = text(msg.net_hash);
  const std::string where = "map of run '" + m.run_id + "'";
  if (!(msg.max_node_spacing_m > 0.0) || !std::isfinite(msg.max_node_spacing_m)) bad(where + ": max_node_spacing_m is not positive");
  m.max_node_spacing_m = msg.max_node_spacing_m;
  const std::size_t n = length_of(msg.lanes);
  for (std::size_t i = 0; i < n; ++i) {
    const intentloop_msg_Lane& l = msg.lanes._buffer[i];
    const std::string lane = where + ", lane " + std::to_string(i) + " ('" + text(l.id) + "')";
    if (length_of(l.shape_xy_m) % 2 != 0) bad(lane + ": shape_xy_m has an odd number of coordinates");
    if (l.function > 3) bad(lane + ": function " + std::to_string(l.function) + " is not 0 to 3");
    expect_finite(l.shape_xy_m, lane, "shape_xy_m");
    LaneSpec s;
    s.id = text(l.id);
    s.edge_id = text(l.edge_id);
    s.index = l.index;
    s.function = static_cast<LaneFunction>(l.function);
    s.length_m = l.length_m;
    s.width_m = l.width_m;
    s.speed_limit_mps = l.speed_limit_mps;
    s.vclasses = VClassSet::from_bits(l.vclasses);
    s.change_left_vclasses = VClassSet::from_bits(l.change_left_vclasses);
    s.change_right_vclasses = VClassSet::from_bits(l.change_right_vclasses);
    for (std::size_t k = 0; k + 1 < length_of(l.shape_xy_m); k += 2) s.shape.emplace_back(l.shape_xy_m._buffer[k], l.shape_xy_m._buffer[k + 1]);
    m.lanes.push_back(std::move(s));
  }
  auto links = [&](const auto& seq, const char* field) {
    std::vector<LaneLink> out;
    for (std::size_t i = 0; i < length_of(seq); ++i) {
      const auto& k = seq._buffer[i];
      if (k.from_lane >= n || k.to_lane >= n) bad(where + ": " + field + "[" + std::to_string(i) + "] names a lane outside the " + std::to_string(n));
      out.push_back({k.from_lane, k.to_lane});
    }
    return out;
  };
  m.successors = links(msg.successors, "successors");
  m.opposites = links(msg.opposites, "opposites");
  for (std::size_t i = 0; i < length_of(msg.signal_links); ++i) {
    const auto& s = msg.signal_links._buffer[i];
    if (s.from_lane >= n || s.to_lane >= n) bad(where + ": signal_links[" + std::to_string(i) + "] names a lane outside the map");
    m.signal_links.push_back({s.from_lane, s.to_lane, text(s.traffic_light), s.link_index});
  }
  return m;
}

SceneMessage::SceneMessage(const Scene& scene, const std::string& run_id, std::uint64_t step, const std::string& signal_states)
    : run_id_(run_id), signal_states_(signal_states) {
  for (const AgentHistory& a : scene.agents) {
    ids_.push_back(a.id.c_str());
    classes_.push_back(static_cast<std::uint8_t>(a.agent_class));
    vclasses_.push_back(static_cast<std::uint8_t>(a.vclass));
    length_.push_back(static_cast<float>(a.length_m));
    width_.push_back(static_cast<float>(a.width_m));
    for (std::size_t k = 0; k < kHistorySteps; ++k) {
      x_.push_back(a.xy[k].x());
      y_.push_back(a.xy[k].y());
      heading_.push_back(a.heading_rad[k]);
      speed_.push_back(a.speed_mps[k]);
      valid_.push_back(a.valid[k] ? 1 : 0);
    }
  }
  for (std::size_t t : scene.targets) targets_.push_back(static_cast<std::uint32_t>(t));
  msg_.run_id = chars(run_id_);
  msg_.step = step;
  msg_.time_s = scene.time_s;
  msg_.agent_ids._maximum = msg_.agent_ids._length = static_cast<std::uint32_t>(ids_.size());
  msg_.agent_ids._buffer = const_cast<char**>(ids_.data());
  msg_.agent_ids._release = false;
  view(msg_.agent_classes, classes_);
  view(msg_.vclasses, vclasses_);
  view(msg_.length_m, length_);
  view(msg_.width_m, width_);
  view(msg_.x_m, x_);
  view(msg_.y_m, y_);
  view(msg_.heading_rad, heading_);
  view(msg_.speed_mps, speed_);
  view(msg_.valid, valid_);
  view(msg_.targets, targets_);
  msg_.ego = scene.ego ? static_cast<std::int32_t>(*scene.ego) : -1;
  msg_.signal_states._maximum = msg_.signal_states._length = static_cast<std::uint32_t>(signal_states_.size());
  msg_.signal_states._buffer = signal_states_.data();
  msg_.signal_states._release = false;
}

namespace {
std::string scene_where(const ReceivedScene& s) { return "Scene of run '" + s.run_id + "' step " + std::to_string(s.step); }
}  // namespace

ReceivedScene scene_from(const intentloop_msg_Scene& msg, const MapContent& map) {
  ReceivedScene out = scene_from(msg);
  attach_signals(out, map);
  return out;
}

void attach_signals(ReceivedScene& scene, const MapContent& map) {
  if (scene.signal_states.size() != map.signal_links.size()) {
    bad(scene_where(scene) + ": signal_states has " + std::to_string(scene.signal_states.size()) + " entries, expected " +
        std::to_string(map.signal_links.size()));
  }
  Scene& s = scene.scene;
  s.signals.clear();
  s.signals.reserve(map.signal_links.size());
  for (std::size_t i = 0; i < map.signal_links.size(); ++i) {
    s.signals.push_back({map.signal_links[i].from, map.signal_links[i].to, scene.signal_states[i]});
  }
}

ReceivedScene scene_from(const intentloop_msg_Scene& msg) {
  ReceivedScene out;
  out.run_id = text(msg.run_id);
  out.step = msg.step;
  const std::string where = scene_where(out);
  const std::size_t n = length_of(msg.agent_ids);
  if (n > kMaxSceneAgents) bad(where + ": agent_ids has " + std::to_string(n) + " entries, at most " + std::to_string(kMaxSceneAgents));
  expect_length(msg.agent_classes, n, where, "agent_classes");
  expect_length(msg.vclasses, n, where, "vclasses");
  expect_length(msg.length_m, n, where, "length_m");
  expect_length(msg.width_m, n, where, "width_m");
  for (const auto* seq : {&msg.x_m, &msg.y_m, &msg.heading_rad, &msg.speed_mps}) {
    const char* field = seq == &msg.x_m ? "x_m" : seq == &msg.y_m ? "y_m" : seq == &msg.heading_rad ? "heading_rad" : "speed_mps";
    expect_length(*seq, n * kHistorySteps, where, field);
    expect_finite(*seq, where, field);
  }
  expect_length(msg.valid, n * kHistorySteps, where, "valid");
  if (!std::isfinite(msg.time_s)) bad(where + ": time_s is not finite");
  Scene& s = out.scene;
  s.time_s = msg.time_s;
  s.agents.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    AgentHistory& a = s.agents[i];
    a.id = text(msg.agent_ids._buffer[i]);
    if (msg.agent_classes._buffer[i] > 2) bad(where + ": agent_classes[" + std::to_string(i) + "] is not 0, 1 or 2");
    if (msg.vclasses._buffer[i] >= kVClassCount) bad(where + ": vclasses[" + std::to_string(i) + "] is no vClass");
    a.agent_class = static_cast<AgentClass>(msg.agent_classes._buffer[i]);
    a.vclass = static_cast<VClass>(msg.vclasses._buffer[i]);
    a.length_m = msg.length_m._buffer[i];
    a.width_m = msg.width_m._buffer[i];
    if (!(a.length_m > 0.0) || !(a.width_m > 0.0)) bad(where + ": agent '" + a.id + "' has a non-positive size");
    for (std::size_t k = 0; k < kHistorySteps; ++k) {
      const std::size_t j = i * kHistorySteps + k;
      a.xy[k] = {msg.x_m._buffer[j], msg.y_m._buffer[j]};
      a.heading_rad[k] = msg.heading_rad._buffer[j];
      a.speed_mps[k] = msg.speed_mps._buffer[j];
      a.valid[k] = msg.valid._buffer[j] != 0;
    }
  }
  for (std::size_t i = 0; i < length_of(msg.targets); ++i) {
    if (msg.targets._buffer[i] >= n) bad(where + ": targets[" + std::to_string(i) + "] names no agent");
    s.targets.push_back(msg.targets._buffer[i]);
  }
  if (msg.ego >= 0) {
    if (static_cast<std::size_t>(msg.ego) >= n) bad(where + ": ego names no agent");
    s.ego = static_cast<std::size_t>(msg.ego);
  }
  out.signal_states.assign(msg.signal_states._buffer, msg.signal_states._buffer + length_of(msg.signal_states));
  return out;
}

PredictionsMessage::PredictionsMessage(const std::vector<TargetPrediction>& predictions, const std::string& run_id, std::uint64_t step,
                                       const std::string& predictor, double compute_s)
    : run_id_(run_id), predictor_(predictor) {
  std::size_t modes = 0, points = 0;
  for (const TargetPrediction& p : predictions) {
    modes += std::min(p.modes.size(), kMaxModes);
    points += p.intents ? static_cast<std::size_t>(p.intents->points.cols()) : 0;
  }
  for (auto* v : {&targets_, &intent_begin_, &intent_count_}) v->reserve(predictions.size());
  for (auto* v : {&mode_count_, &mode_requested_, &mode_used_, &fallback_}) v->reserve(predictions.size());
  probability_.reserve(modes);
  xy_.reserve(modes * kFutureSteps * 2);
  points_.reserve(points * 2);
  for (const TargetPrediction& p : predictions) {
    targets_.push_back(static_cast<std::uint32_t>(p.agent));
    const std::size_t k = std::min(p.modes.size(), kMaxModes);
    mode_count_.push_back(static_cast<std::uint8_t>(k));
    for (std::size_t m = 0; m < k; ++m) {  // packed: only the modes given
      probability_.push_back(p.modes[m].score);
      for (std::size_t s = 0; s < kFutureSteps; ++s) {
        xy_.push_back(p.modes[m].xy[s].x());
        xy_.push_back(p.modes[m].xy[s].y());
      }
    }
    mode_requested_.push_back(p.intents ? static_cast<std::uint8_t>(p.intents->mode_requested) : 255);
    mode_used_.push_back(p.intents ? static_cast<std::uint8_t>(p.intents->mode_used) : 255);
    fallback_.push_back(p.intents ? static_cast<std::uint8_t>(p.intents->fallback) : 0);
    intent_begin_.push_back(static_cast<std::uint32_t>(points_.size() / 2));
    const Eigen::Index np = p.intents ? p.intents->points.cols() : 0;
    intent_count_.push_back(static_cast<std::uint32_t>(np));
    for (Eigen::Index c = 0; c < np; ++c) {
      points_.push_back(p.intents->points(0, c));
      points_.push_back(p.intents->points(1, c));
    }
  }
  msg_.run_id = chars(run_id_);
  msg_.step = step;
  msg_.predictor = chars(predictor_);
  view(msg_.targets, targets_);
  view(msg_.mode_count, mode_count_);
  view(msg_.xy_m, xy_);
  view(msg_.probability, probability_);
  view(msg_.intent_mode_requested, mode_requested_);
  view(msg_.intent_mode_used, mode_used_);
  view(msg_.fallback, fallback_);
  view(msg_.intent_begin, intent_begin_);
  view(msg_.intent_count, intent_count_);
  view(msg_.intent_points_xy_m, points_);
  msg_.compute_s = compute_s;
}

ReceivedPredictions predictions_from(const intentloop_msg_Predictions& msg, std::size_t scene_agents) {
  ReceivedPredictions out;
  out.run_id = text(msg.run_id);
  out.predictor = text(msg.predictor);
  out.step = msg.step;
  out.compute_s = msg.compute_s;
  const std::string where = "Predictions of '" + out.predictor + "' for step " + std::to_string(msg.step);
  const std::size_t n = length_of(msg.targets);
  if (n > kMaxSceneAgents) bad(where + ": targets has " + std::to_string(n) + " entries");
  expect_length(msg.mode_count, n, where, "mode_count");
  std::size_t modes = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (msg.mode_count._buffer[j] > kMaxModes) bad(where + ": mode_count[" + std::to_string(j) + "] is over " + std::to_string(kMaxModes));
    modes += msg.mode_count._buffer[j];
  }
  expect_length(msg.xy_m, modes * kFutureSteps * 2, where, "xy_m");
  expect_length(msg.probability, modes, where, "probability");
  expect_length(msg.intent_mode_requested, n, where, "intent_mode_requested");
  expect_length(msg.intent_mode_used, n, where, "intent_mode_used");
  expect_length(msg.fallback, n, where, "fallback");
  expect_length(msg.intent_begin, n, where, "intent_begin");
  expect_length(msg.intent_count, n, where, "intent_count");
  expect_finite(msg.xy_m, where, "xy_m");
  expect_finite(msg.probability, where, "probability");
  expect_finite(msg.intent_points_xy_m, where, "intent_points_xy_m");
  const std::size_t points = length_of(msg.intent_points_xy_m) / 2;
  std::size_t first_mode = 0;  // of target j, in the packed modes
  for (std::size_t j = 0; j < n; ++j) {
    TargetPrediction p;
    p.agent = msg.targets._buffer[j];
    if (p.agent >= scene_agents) bad(where + ": targets[" + std::to_string(j) + "] names no agent of the scene");
    const std::size_t k = msg.mode_count._buffer[j];
    for (std::size_t m = first_mode; m < first_mode + k; ++m) {
      Trajectory t;
      t.score = msg.probability._buffer[m];
      for (std::size_t s = 0; s < kFutureSteps; ++s) t.xy[s] = {msg.xy_m._buffer[(m * kFutureSteps + s) * 2], msg.xy_m._buffer[(m * kFutureSteps + s) * 2 + 1]};
      p.modes.push_back(t);
    }
    first_mode += k;
    if (msg.intent_mode_used._buffer[j] != 255) {
      // Used: the points of static, dynamic or mixed; requested: also adaptive.
      if (msg.intent_mode_used._buffer[j] > static_cast<std::uint8_t>(IntentMode::mixed) ||
          msg.intent_mode_requested._buffer[j] > static_cast<std::uint8_t>(IntentMode::adaptive)) {
        bad(where + ": intent_mode_used[" + std::to_string(j) + "] is not 0 to 2 or intent_mode_requested not 0 to 3");
      }
      if (msg.fallback._buffer[j] > static_cast<std::uint8_t>(FallbackReason::history_off_road_graph)) {
        bad(where + ": fallback[" + std::to_string(j) + "] is no fallback reason");
      }
      const std::size_t begin = msg.intent_begin._buffer[j], count = msg.intent_count._buffer[j];
      if (begin + count > points) bad(where + ": the intention points of target " + std::to_string(j) + " run past intent_points_xy_m");
      Intents in;
      in.mode_requested = static_cast<IntentMode>(msg.intent_mode_requested._buffer[j]);
      in.mode_used = static_cast<IntentMode>(msg.intent_mode_used._buffer[j]);
      in.fallback = static_cast<FallbackReason>(msg.fallback._buffer[j]);
      in.points.resize(2, static_cast<Eigen::Index>(count));
      for (std::size_t c = 0; c < count; ++c) {
        in.points(0, static_cast<Eigen::Index>(c)) = msg.intent_points_xy_m._buffer[2 * (begin + c)];
        in.points(1, static_cast<Eigen::Index>(c)) = msg.intent_points_xy_m._buffer[2 * (begin + c) + 1];
      }
      p.intents = std::move(in);
    }
    out.targets.push_back(std::move(p));
  }
  return out;
}

}  // namespace intentloop::dds
