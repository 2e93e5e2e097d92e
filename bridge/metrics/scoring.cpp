#include "bridge/metrics/scoring.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <map>
#include <stdexcept>

#include "bridge/data/hdf5_util.hpp"
#include "common/atomic_file.hpp"

namespace intentloop {

namespace {

AgentHistory history_of(const std::string& id, AgentClass agent_class, const std::string& vclass, const Past& past) {
  AgentHistory h;
  h.id = id;
  h.agent_class = agent_class;
  h.vclass = vclass_of_agent(vclass);
  for (std::size_t i = 0; i < kHistorySteps; ++i) {
    const StateRow& r = past.states[i];
    h.xy[i] = {r.x_m, r.y_m};
    h.heading_rad[i] = r.heading_rad;
    h.speed_mps[i] = r.speed_mps;
    h.valid[i] = past.valid[i] != 0;
  }
  // The size is the same at every step; the last valid step has it.
  for (std::size_t i = kHistorySteps; i-- > 0;) {
    if (!h.valid[i]) continue;
    h.length_m = past.states[i].length_m;
    h.width_m = past.states[i].width_m;
    break;
  }
  return h;
}

}  // namespace

AgentHistory history_of(const Sample& s) { return history_of(s.agent_id, s.agent_class, s.vclass, s.past); }

AgentHistory history_of(const Neighbour& nb) { return history_of(nb.id, nb.agent_class, nb.vclass, nb.past()); }

namespace {

GtState gt_of(const StateRow& r, bool valid) {
  return {{r.x_m, r.y_m}, r.heading_rad, {r.vx_mps, r.vy_mps}, valid};
}

}  // namespace

ObjectPrediction object_of(const Sample& s, const TargetPrediction& prediction) {
  ObjectPrediction o;
  o.agent_class = s.agent_class;
  o.length_m = s.past.states.back().length_m;
  o.width_m = s.past.states.back().width_m;
  o.current = gt_of(s.past.states.back(), s.past.valid.back() != 0);
  for (int i = 0; i < kFutureSteps; ++i) {
    o.future[static_cast<std::size_t>(i)] = gt_of(s.future[static_cast<std::size_t>(i)], s.future_valid[static_cast<std::size_t>(i)] != 0);
  }
  for (const Trajectory& t : prediction.modes) {
    PredictedTrajectory p;
    for (int step = 0; step < kPredictionSteps; ++step) p.xy[static_cast<std::size_t>(step)] = t.xy[static_cast<std::size_t>(future_index_of(step))];
    p.score = t.score;
    o.predictions.push_back(p);
  }
  return o;
}

ObjectPrediction context_object_of(const Neighbour& nb, std::int64_t scene) {
  ObjectPrediction o;
  o.agent_class = nb.agent_class;
  const Past& past = nb.past();
  o.length_m = past.states.back().length_m;
  o.width_m = past.states.back().width_m;
  o.current = gt_of(past.states.back(), past.valid.back() != 0);
  for (std::size_t i = 0; i < kFutureSteps; ++i) o.future[i] = gt_of(nb.future().states[i], nb.future().valid[i] != 0);
  o.scene = scene;
  return o;
}

std::vector<SignalLinkState> signal_link_states(const SumoNet& net, const Frame& frame) {
  std::vector<SignalLinkState> out;
  for (const SumoConnection& c : net.connections) {
    if (c.traffic_light.empty() || c.link_index < 0) continue;
    out.push_back({c.from, c.to, link_state(frame.signals, c.traffic_light, c.link_index)});
  }
  return out;
}

std::vector<SignalLinkState> signals_at(const DatasetSignals& signals, double time_s, const LaneGraph& graph) {
  std::vector<SignalLinkState> out;
  const auto it = std::lower_bound(signals.times_s.begin(), signals.times_s.end(), time_s - 1e-6);
  if (it == signals.times_s.end() || std::abs(*it - time_s) > 1e-6) return out;
  const auto row = static_cast<std::size_t>(it - signals.times_s.begin());
  for (std::size_t l = 0; l < signals.links.size(); ++l) {
    const auto from = graph.find_lane(signals.links[l].from_lane), to = graph.find_lane(signals.links[l].to_lane);
    if (from && to) out.push_back({*from, *to, signals.states[row * signals.links.size() + l]});
  }
  return out;
}

Scene scene_of_samples(const std::vector<const Sample*>& samples) {
  Scene scene;
  if (samples.empty()) return scene;
  scene.time_s = samples.front()->time_s;
  std::map<std::string, std::size_t> position;  // agent id -> index in scene.agents
  for (const Sample* s : samples) {
    position[s->agent_id] = scene.agents.size();
    scene.targets.push_back(scene.agents.size());
    scene.agents.push_back(history_of(*s));
  }
  for (const Sample* s : samples) {
    for (const Neighbour& nb : s->neighbours) {
      if (position.try_emplace(nb.id, scene.agents.size()).second) scene.agents.push_back(history_of(nb));
    }
  }
  return scene;
}

std::vector<std::vector<std::size_t>> scene_groups(const Dataset& ds, int stride) {
  std::map<std::pair<std::uint16_t, std::int64_t>, std::size_t> group_of;
  std::vector<std::vector<std::size_t>> groups;
  for (std::size_t i = 0; i < ds.samples.size(); ++i) {
    const auto key = std::make_pair(ds.sample_run[i], tick_index(ds.samples[i].time_s));
    const auto [it, fresh] = group_of.try_emplace(key, groups.size());
    if (fresh) groups.emplace_back();
    groups[it->second].push_back(i);
  }
  std::vector<std::vector<std::size_t>> kept;
  for (std::size_t g = 0; g < groups.size(); g += static_cast<std::size_t>(std::max(1, stride))) kept.push_back(std::move(groups[g]));
  return kept;
}

Scene scene_of_group(const Dataset& ds, const std::vector<std::size_t>& members, const LaneGraph& graph) {
  std::vector<const Sample*> samples;
  for (std::size_t i : members) samples.push_back(&ds.samples[i]);
  Scene scene = scene_of_samples(samples);
  const std::uint16_t run = ds.sample_run[members.front()];
  if (run < ds.signals.size()) scene.signals = signals_at(ds.signals[run], scene.time_s, graph);
  return scene;
}

void append_scene_context(const std::vector<const Sample*>& samples, const std::function<std::int64_t(std::size_t)>& scene_of,
                          std::vector<ObjectPrediction>& objects) {
  std::set<std::pair<std::int64_t, std::string>> seen;
  for (std::size_t i = 0; i < samples.size(); ++i) seen.insert({scene_of(i), samples[i]->agent_id});
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const std::int64_t scene = scene_of(i);
    for (const Neighbour& nb : samples[i]->neighbours) {
      if (seen.insert({scene, nb.id}).second) objects.push_back(context_object_of(nb, scene));
    }
  }
}

std::optional<Eigen::Vector2d> ground_truth_endpoint(const Sample& s) {
  for (int i = kFutureSteps - 1; i >= 0; --i) {
    if (s.future_valid[static_cast<std::size_t>(i)]) return Eigen::Vector2d(s.future[static_cast<std::size_t>(i)].x_m, s.future[static_cast<std::size_t>(i)].y_m);
  }
  return std::nullopt;
}

std::optional<Eigen::Vector2d> agent_frame_endpoint_8s(const Sample& s) {
  if (!s.future_valid[kFutureSteps - 1]) return std::nullopt;
  const StateRow& end = s.future[kFutureSteps - 1];
  return to_agent_frame(history_of(s).current_pose(), Eigen::Vector2d(end.x_m, end.y_m));
}

double ground_truth_deviation_m(const LaneGraph& graph, const Sample& s,
                                const std::function<const RoadGraph&(const std::vector<NodeId>&, VClass)>& road_graph_of) {
  const auto endpoint = ground_truth_endpoint(s);
  if (s.agent_class != AgentClass::vehicle || !endpoint) return std::numeric_limits<double>::quiet_NaN();
  const AgentPose pose = history_of(s).current_pose();
  const LaneAssociation association = associate_lane(graph, pose);
  if (!association.ok()) return std::numeric_limits<double>::quiet_NaN();
  return road_graph_deviation_m(graph, road_graph_of(association.start_nodes, pose.vclass), *endpoint);
}

double ground_truth_deviation_m(const LaneGraph& graph, const Sample& s) {
  RoadGraph expanded;
  return ground_truth_deviation_m(graph, s, [&](const std::vector<NodeId>& starts, VClass vclass) -> const RoadGraph& {
    expanded = expand_road_graph(graph, starts, {.vclass = vclass});
    return expanded;
  });
}

void DeviationLabeller::label(const LaneGraph& graph, std::vector<Sample>& samples) {
  if (&graph != graph_) {
    graph_ = &graph;
    cache_.clear();
    order_.clear();
  }
  const auto cached = [&](const std::vector<NodeId>& starts, VClass vclass) -> const RoadGraph& {
    Key key{vclass, starts};
    auto it = cache_.find(key);
    if (it == cache_.end()) {
      if (order_.size() >= kCapacity) {
        cache_.erase(order_.front());
        order_.pop_front();
      }
      it = cache_.emplace(key, expand_road_graph(graph, starts, {.vclass = vclass})).first;
      order_.push_back(std::move(key));
    }
    return it->second;
  };
  for (Sample& s : samples) s.deviation_m = ground_truth_deviation_m(graph, s, cached);
}

std::vector<Eigen::Vector2d> ground_truth_path(const Sample& s) {
  std::vector<Eigen::Vector2d> path;
  for (int i = 0; i < kFutureSteps; ++i) {
    if (s.future_valid[static_cast<std::size_t>(i)]) path.emplace_back(s.future[static_cast<std::size_t>(i)].x_m, s.future[static_cast<std::size_t>(i)].y_m);
  }
  return path;
}

SampleScore score_object(const ObjectPrediction& o) {
  // The same numbers evaluate_motion accumulates, for one object.
  SampleScore score;
  score.agent_class = o.agent_class;
  const MotionMetrics m = evaluate_motion({o});
  for (std::size_t h = 0; h < kHorizons.size(); ++h) {
    const MetricCell& cell = m.cells[static_cast<std::size_t>(o.agent_class)][h];
    score.min_ade_m[h] = cell.ade_count > 0 ? cell.min_ade_m : std::nan("");
    score.min_fde_m[h] = cell.fde_count > 0 ? cell.min_fde_m : std::nan("");
    score.miss[h] = cell.mr_count > 0 ? static_cast<int>(cell.miss_rate) : -1;
  }
  return score;
}

EvalTables evaluate_split(const std::vector<ObjectPrediction>& objects, const std::vector<SampleScore>& scores,
                          BucketRules rules) {
  if (scores.size() > objects.size()) throw std::invalid_argument("evaluate_split: more scores than objects");
  EvalTables t;
  t.overall = evaluate_motion(objects, nullptr, rules);
  std::map<std::string, std::vector<std::size_t>> groups;
  for (std::size_t i = 0; i < scores.size(); ++i) groups[scores[i].violation].push_back(i);
  if (!groups.contains("none")) groups["none"];
  for (const auto& [label, group] : groups) t.by_violation[label] = evaluate_motion(objects, &group, rules);
  return t;
}

void dump_predictions(const std::filesystem::path& path, const std::vector<ObjectPrediction>& objects) {
  using namespace hdf5;
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    Handle fcpl(H5Pcreate(H5P_FILE_CREATE), H5Pclose, "create file properties");
    check(H5Pset_obj_track_times(fcpl.get(), false), "turn off root times");
    Handle file(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl.get(), H5P_DEFAULT), H5Fclose, "create " + tmp.string());
    const auto n = static_cast<hsize_t>(objects.size());
    std::vector<double> pred_xy(objects.size() * kMaxModes * kPredictionSteps * 2, 0.0), score(objects.size() * kMaxModes, 0.0);
    std::vector<double> gt_xy(objects.size() * kFutureSteps * 2, 0.0), gt_heading(objects.size() * kFutureSteps, 0.0), current(objects.size() * 5, 0.0);
    std::vector<std::uint8_t> gt_valid(objects.size() * kFutureSteps, 0), classes(objects.size(), 0), count(objects.size(), 0);
    std::vector<std::int64_t> scenes(objects.size());
    std::vector<double> sizes(objects.size() * 2);
    for (std::size_t i = 0; i < objects.size(); ++i) {
      const ObjectPrediction& o = objects[i];
      scenes[i] = o.scene;
      sizes[2 * i] = o.length_m;
      sizes[2 * i + 1] = o.width_m;
      classes[i] = static_cast<std::uint8_t>(o.agent_class);
      const std::size_t k = std::min<std::size_t>(o.predictions.size(), kMaxModes);
      count[i] = static_cast<std::uint8_t>(k);
      for (std::size_t m = 0; m < k; ++m) {
        score[i * kMaxModes + m] = o.predictions[m].score;
        for (int s = 0; s < kPredictionSteps; ++s) {
          const std::size_t at = ((i * kMaxModes + m) * kPredictionSteps + static_cast<std::size_t>(s)) * 2;
          pred_xy[at] = o.predictions[m].xy[static_cast<std::size_t>(s)].x();
          pred_xy[at + 1] = o.predictions[m].xy[static_cast<std::size_t>(s)].y();
        }
      }
      for (int f = 0; f < kFutureSteps; ++f) {
        const GtState& g = o.future[static_cast<std::size_t>(f)];
        gt_xy[(i * kFutureSteps + static_cast<std::size_t>(f)) * 2] = g.xy.x();
        gt_xy[(i * kFutureSteps + static_cast<std::size_t>(f)) * 2 + 1] = g.xy.y();
        gt_heading[i * kFutureSteps + static_cast<std::size_t>(f)] = g.heading_rad;
        gt_valid[i * kFutureSteps + static_cast<std::size_t>(f)] = g.valid ? 1 : 0;
      }
      const double cur[5] = {o.current.xy.x(), o.current.xy.y(), o.current.heading_rad, o.current.velocity_mps.x(),
                             o.current.velocity_mps.y()};
      std::copy(cur, cur + 5, current.begin() + static_cast<std::ptrdiff_t>(i * 5));
    }
    const hsize_t modes = kMaxModes, steps = kPredictionSteps;
    Column(file.get(), "class", H5T_NATIVE_UINT8, {}, true).append(classes.data(), n);
    Column(file.get(), "prediction_count", H5T_NATIVE_UINT8, {}, true).append(count.data(), n);
    Column(file.get(), "prediction_xy", H5T_NATIVE_DOUBLE, {modes, steps, 2}, true).append(pred_xy.data(), n);
    Column(file.get(), "prediction_score", H5T_NATIVE_DOUBLE, {modes}, true).append(score.data(), n);
    Column(file.get(), "gt_xy", H5T_NATIVE_DOUBLE, {kFutureSteps, 2}, true).append(gt_xy.data(), n);
    Column(file.get(), "gt_heading", H5T_NATIVE_DOUBLE, {kFutureSteps}, true).append(gt_heading.data(), n);
    Column(file.get(), "gt_valid", H5T_NATIVE_UINT8, {kFutureSteps}, true).append(gt_valid.data(), n);
    Column(file.get(), "current", H5T_NATIVE_DOUBLE, {5}, true).append(current.data(), n);
    Column(file.get(), "scene", H5T_NATIVE_INT64, {}, true).append(scenes.data(), n);
    Column(file.get(), "size", H5T_NATIVE_DOUBLE, {2}, true).append(sizes.data(), n);
    write_string_attribute(file.get(), "format", "intentloop-predictions");
    const int version = 2;
    write_attribute(file.get(), "schema_version", H5T_NATIVE_INT, &version);
    write_string_attribute(file.get(), "current_fields", "x_m,y_m,heading_rad,vx_mps,vy_mps");
  });
}

}  // namespace intentloop
