#include "predictor/model/scene_inputs.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

#include "common/math_util.hpp"

namespace intentloop {

namespace {

// A k-d tree over 2-D points (nanoflann adaptor).
struct Cloud {
  std::vector<double> xy;
  std::size_t kdtree_get_point_count() const { return xy.size() / 2; }
  double kdtree_get_pt(std::size_t i, std::size_t dim) const { return xy[2 * i + dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};
using CloudTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, 2, std::uint32_t>;

class PointIndex {
 public:
  explicit PointIndex(std::vector<double> xy) : cloud_{std::move(xy)}, tree_(2, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(16)) {}
  std::size_t size() const { return cloud_.kdtree_get_point_count(); }
  // Up to k indices, nearest first (ties by index, so the order is deterministic).
  std::vector<std::uint32_t> nearest(const Eigen::Vector2d& p, std::size_t k) const {
    k = std::min(k, size());
    std::vector<std::uint32_t> idx(k);
    std::vector<double> d2(k);
    if (k == 0) return idx;
    idx.resize(tree_.knnSearch(p.data(), k, idx.data(), d2.data()));
    std::vector<std::size_t> order(idx.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return d2[a] < d2[b] || (d2[a] == d2[b] && idx[a] < idx[b]); });
    std::vector<std::uint32_t> out;
    out.reserve(order.size());
    for (std::size_t o : order) out.push_back(idx[o]);
    return out;
  }
  void within(const Eigen::Vector2d& p, double radius_m, std::vector<std::uint32_t>& out) const {
    std::vector<std::pair<std::uint32_t, double>> found;
    tree_.radiusSearch(p.data(), radius_m * radius_m, found, nanoflann::SearchParams(32, 0.0f, false));
    for (const auto& f : found) out.push_back(f.first);
  }

 private:
  Cloud cloud_;
  CloudTree tree_;
};

std::vector<Eigen::Vector2d> resample_shape(const std::vector<Eigen::Vector2d>& shape, double spacing_m) {
  std::vector<double> cumulative;
  std::vector<Eigen::Vector2d> out;
  resample_uniform(shape, spacing_m, cumulative, [&](double, std::size_t, const Eigen::Vector2d& p) { out.push_back(p); });
  return out;
}

// Per-lane signal flags at t: signalled, red, yellow, green (SUMO's letters).
std::map<LaneId, std::array<float, 4>> signal_flags(const Scene& scene) {
  std::map<LaneId, std::array<float, 4>> out;
  for (const SignalLinkState& s : scene.signals) {
    auto& f = out[s.from];
    f[0] = 1.0f;
    switch (s.state) {
      case 'r': case 'u': case 's': f[1] = 1.0f; break;  // must stop (u: red-yellow, s: stop then go)
      case 'y': case 'Y': f[2] = 1.0f; break;
      case 'g': case 'G': f[3] = 1.0f; break;
      default: break;  // o, O: off
    }
  }
  return out;
}

Eigen::Vector2d rotate(const Eigen::Vector2d& v, double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

}  // namespace

struct MapPolylines::Index {
  explicit Index(std::vector<double> xy) : points(std::move(xy)) {}
  PointIndex points;
};

MapPolylines::MapPolylines(const LaneGraph& graph, const MtrModelConfig& config) : graph_(graph) {
  const auto per = static_cast<std::size_t>(config.map_points_per_polyline);
  for (LaneId lane = 0; lane < graph.lanes().size(); ++lane) {
    const std::vector<Eigen::Vector2d> pts = resample_shape(graph.lane(lane).shape, config.map_point_spacing_m);
    for (std::size_t start = 0; start + 1 < pts.size();) {
      const std::size_t end = std::min(start + per - 1, pts.size() - 1);
      Polyline p;
      p.lane = lane;
      p.holds_lane_end = end == pts.size() - 1;
      p.points.assign(pts.begin() + static_cast<std::ptrdiff_t>(start), pts.begin() + static_cast<std::ptrdiff_t>(end) + 1);
      for (const auto& q : p.points) p.centre += q;
      p.centre /= static_cast<double>(p.points.size());
      const Eigen::Vector2d d = p.points.back() - p.points.front();
      p.heading_rad = std::atan2(d.y(), d.x());
      lanes_.push_back(std::move(p));
      start = end;
    }
  }
  std::vector<double> xy;
  xy.reserve(2 * lanes_.size());
  for (const Polyline& p : lanes_) xy.insert(xy.end(), {p.centre.x(), p.centre.y()});
  index_ = std::make_unique<Index>(std::move(xy));
}

MapPolylines::~MapPolylines() = default;
MapPolylines::MapPolylines(MapPolylines&&) noexcept = default;

std::vector<std::uint32_t> MapPolylines::near(const std::vector<Eigen::Vector2d>& points, double radius_m) const {
  std::vector<std::uint32_t> out;
  for (const auto& p : points) index_->points.within(p, radius_m, out);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

namespace {

void write_agent(const AgentHistory& a, const MtrModelConfig& c, float* feat, std::uint8_t* valid) {
  const double h0 = a.heading_rad[kHistorySteps - 1];
  const Eigen::Vector2d p0 = a.xy[kHistorySteps - 1];
  std::array<Eigen::Vector2d, kHistorySteps> v{};
  for (std::size_t h = 0; h < kHistorySteps; ++h) {
    v[h] = a.speed_mps[h] * Eigen::Vector2d(std::cos(a.heading_rad[h] - h0), std::sin(a.heading_rad[h] - h0));
  }
  for (std::size_t h = 0; h < kHistorySteps; ++h) {
    float* f = feat + h * kAgentFeatures;
    valid[h] = a.valid[h] ? 1 : 0;
    if (!a.valid[h]) continue;
    const Eigen::Vector2d p = rotate(a.xy[h] - p0, -h0) / c.position_scale_m;
    // MTR's acceleration: the difference to the previous step; step 0 copies step 1.
    const std::size_t prev = h == 0 ? 0 : h - 1, cur = h == 0 ? 1 : h;
    const bool has_accel = a.valid[prev] && a.valid[cur];
    const Eigen::Vector2d acc = has_accel ? Eigen::Vector2d((v[cur] - v[prev]) / kStepLength_s) : Eigen::Vector2d::Zero();
    const double dh = a.heading_rad[h] - h0;
    const float vals[] = {float(p.x()), float(p.y()), float(std::cos(dh)), float(std::sin(dh)), float(v[h].x() / c.speed_scale_mps),
                          float(v[h].y() / c.speed_scale_mps), float(acc.x() / c.speed_scale_mps), float(acc.y() / c.speed_scale_mps),
                          float(a.length_m / 5.0), float(a.width_m / 5.0)};
    std::copy(std::begin(vals), std::end(vals), f);
    f[10 + static_cast<int>(a.agent_class)] = 1.0f;
    f[13 + h] = 1.0f;
    f[24] = 1.0f;
  }
}

void write_polyline(const MapPolylines::Polyline& p, const Lane& lane, const std::array<float, 4>* signal, const MtrModelConfig& c,
                    float* feat, std::uint8_t* valid) {
  const std::size_t n = p.points.size();
  for (std::size_t i = 0; i < n; ++i) {
    float* f = feat + i * kMapFeatures;
    valid[i] = 1;
    const Eigen::Vector2d q = rotate(p.points[i] - p.centre, -p.heading_rad) / c.position_scale_m;
    const Eigen::Vector2d d = i + 1 < n ? Eigen::Vector2d(p.points[i + 1] - p.points[i]) : Eigen::Vector2d(p.points[i] - p.points[i - 1]);
    const double dir = std::atan2(d.y(), d.x()) - p.heading_rad;
    f[0] = float(q.x());
    f[1] = float(q.y());
    f[2] = float(std::cos(dir));
    f[3] = float(std::sin(dir));
    for (AgentClass k : kAgentClasses) f[4 + static_cast<int>(k)] = lane.permitted.contains(k) ? 1.0f : 0.0f;
    f[7 + static_cast<int>(lane.function)] = 1.0f;
    f[11] = float(lane.speed_limit_mps / 30.0);
    if (signal && p.holds_lane_end) std::copy(signal->begin(), signal->end(), f + 12);
  }
}

void write_future(const AgentFuture& fu, const Eigen::Vector2d& p0, double h0, float* out, std::uint8_t* valid) {
  for (std::size_t k = 0; k < kFutureSteps; ++k) {
    valid[k] = fu.valid[k];
    if (!fu.valid[k]) continue;
    const Eigen::Vector2d p = rotate(fu.xy[k].cast<double>() - p0, -h0);
    const Eigen::Vector2d v = rotate(fu.velocity[k].cast<double>(), -h0);
    out[k * 4 + 0] = float(p.x());
    out[k * 4 + 1] = float(p.y());
    out[k * 4 + 2] = float(v.x());
    out[k * 4 + 3] = float(v.y());
  }
}

}  // namespace

namespace {

// Agent tokens: every agent valid at t (targets always), in scene order; with
// `crop`, only those near one of `around`.
std::vector<std::size_t> agent_tokens(const Scene& scene, const std::vector<std::size_t>& targets, const std::vector<std::size_t>& around,
                                      double radius_m, bool crop) {
  std::vector<std::uint8_t> is_target(scene.agents.size(), 0);
  for (std::size_t t : targets) is_target[t] = 1;
  std::vector<std::size_t> out;
  for (std::size_t a = 0; a < scene.agents.size(); ++a) {
    const AgentHistory& h = scene.agents[a];
    if (!h.valid[kHistorySteps - 1]) continue;
    bool keep = is_target[a] || !crop;
    for (std::size_t t = 0; !keep && t < around.size(); ++t) {
      keep = (h.xy.back() - scene.agents[around[t]].xy.back()).norm() <= radius_m;
    }
    if (keep) out.push_back(a);
  }
  return out;
}

void fill_neighbours(SceneInputs& in) {
  std::vector<double> xy;
  xy.reserve(2 * static_cast<std::size_t>(in.tokens()));
  for (std::int64_t t = 0; t < in.tokens(); ++t) xy.insert(xy.end(), {in.token_pose[3 * t], in.token_pose[3 * t + 1]});
  const PointIndex index(std::move(xy));
  in.token_neighbours.assign(static_cast<std::size_t>(in.tokens() * in.neighbours), -1);
  for (std::int64_t t = 0; t < in.tokens(); ++t) {
    const Eigen::Vector2d p(in.token_pose[3 * t], in.token_pose[3 * t + 1]);
    const auto near = index.nearest(p, static_cast<std::size_t>(in.neighbours));
    // Itself first, so that a token always attends to at least itself.
    std::int64_t* row = &in.token_neighbours[static_cast<std::size_t>(t * in.neighbours)];
    row[0] = t;
    int k = 1;
    for (std::uint32_t j : near) {
      if (j != t && k < in.neighbours) row[k++] = j;
    }
  }
}

void fill_target_context(SceneInputs& in, const MtrModelConfig& c) {
  std::vector<double> axy, pxy;
  for (int a = 0; a < in.agents; ++a) axy.insert(axy.end(), {in.token_pose[3 * a], in.token_pose[3 * a + 1]});
  for (int p = 0; p < in.polylines; ++p) {
    const std::size_t t = 3 * static_cast<std::size_t>(in.agents + p);
    pxy.insert(pxy.end(), {in.token_pose[t], in.token_pose[t + 1]});
  }
  const PointIndex agents(std::move(axy)), polylines(std::move(pxy));
  in.target_context_agents.assign(static_cast<std::size_t>(in.targets * in.target_agents), -1);
  in.target_context_polylines.assign(static_cast<std::size_t>(in.targets * in.target_polylines), -1);
  for (int t = 0; t < in.targets; ++t) {
    const std::size_t tok = 3 * static_cast<std::size_t>(in.target_token[t]);
    const Eigen::Vector2d p(in.token_pose[tok], in.token_pose[tok + 1]);
    const double h = in.token_pose[tok + 2];
    const auto na = agents.nearest(p, static_cast<std::size_t>(in.target_agents));
    for (std::size_t k = 0; k < na.size(); ++k) in.target_context_agents[t * in.target_agents + k] = na[k];
    const Eigen::Vector2d ahead = p + c.map_center_offset_m * Eigen::Vector2d(std::cos(h), std::sin(h));
    const auto np = polylines.nearest(ahead, static_cast<std::size_t>(in.target_polylines));
    for (std::size_t k = 0; k < np.size(); ++k) in.target_context_polylines[t * in.target_polylines + k] = in.agents + np[k];
  }
}

}  // namespace

void set_intention_points(SceneInputs& in, const std::vector<const Eigen::Matrix2Xd*>& intention_points) {
  if (intention_points.size() != static_cast<std::size_t>(in.targets)) {
    throw std::invalid_argument("set_intention_points: one intention point set per target");
  }
  in.queries = static_cast<int>(intention_points.front()->cols());
  in.intention_points.clear();
  in.intention_points.reserve(static_cast<std::size_t>(in.targets * in.queries * 2));
  for (const Eigen::Matrix2Xd* pts : intention_points) {
    if (pts->cols() != in.queries) throw std::invalid_argument("set_intention_points: targets differ in their number of intention points");
    for (int q = 0; q < in.queries; ++q) in.intention_points.insert(in.intention_points.end(), {float((*pts)(0, q)), float((*pts)(1, q))});
  }
}

SceneInputs build_scene_inputs(const MapPolylines& map, const Scene& scene, const std::vector<std::size_t>& targets,
                               const std::vector<const Eigen::Matrix2Xd*>& intention_points, const MtrModelConfig& c, bool crop,
                               const std::vector<AgentFuture>* futures) {
  if (intention_points.size() != targets.size()) throw std::invalid_argument("build_scene_inputs: one intention point set per target");
  SceneInputs in = build_scene_inputs(map, scene, targets, c, crop, futures);
  set_intention_points(in, intention_points);
  return in;
}

namespace {

// The frame and a token start at an agent's state at t: it must be there.
void check_present(const Scene& scene, const std::vector<std::size_t>& agents, const char* role) {
  for (std::size_t t : agents) {
    const AgentHistory& a = scene.agents.at(t);
    if (!a.valid[kHistorySteps - 1] || !a.xy.back().allFinite()) {
      throw std::invalid_argument(std::string("build_scene_inputs: ") + role + " '" + a.id + "' has no valid, finite state at t");
    }
  }
}

// The agents' tokens: each history in the scene frame, and its pose at t.
std::vector<std::int64_t> write_agent_tokens(const Scene& scene, const MtrModelConfig& c, SceneInputs& in) {
  const std::size_t H = kHistorySteps;
  in.agent_points.assign(in.scene_agent.size() * H * kAgentFeatures, 0.0f);
  in.agent_valid.assign(in.scene_agent.size() * H, 0);
  std::vector<std::int64_t> token_of_agent(scene.agents.size(), -1);
  for (std::size_t i = 0; i < in.scene_agent.size(); ++i) {
    const AgentHistory& a = scene.agents[in.scene_agent[i]];
    token_of_agent[in.scene_agent[i]] = static_cast<std::int64_t>(i);
    write_agent(a, c, &in.agent_points[i * H * kAgentFeatures], &in.agent_valid[i * H]);
    const Eigen::Vector2d p = a.xy.back() - in.origin;
    in.token_pose.insert(in.token_pose.end(), {float(p.x()), float(p.y()), float(a.heading_rad.back())});
  }
  return token_of_agent;
}

// The map's tokens: the polylines `polys`, with their lanes' signals, and their poses.
void write_map_tokens(const MapPolylines& map, const Scene& scene, const std::vector<std::uint32_t>& polys,
                      const MtrModelConfig& c, SceneInputs& in) {
  const std::size_t L = static_cast<std::size_t>(in.points_per_polyline);
  const auto signals = signal_flags(scene);
  in.map_points.assign(polys.size() * L * kMapFeatures, 0.0f);
  in.map_valid.assign(polys.size() * L, 0);
  for (std::size_t i = 0; i < polys.size(); ++i) {
    const MapPolylines::Polyline& p = map.polyline(polys[i]);
    const auto sig = signals.find(p.lane);
    write_polyline(p, map.graph().lane(p.lane), sig == signals.end() ? nullptr : &sig->second, c, &in.map_points[i * L * kMapFeatures],
                   &in.map_valid[i * L]);
    const Eigen::Vector2d q = p.centre - in.origin;
    in.token_pose.insert(in.token_pose.end(), {float(q.x()), float(q.y()), float(p.heading_rad)});
  }
}

// Training only: the ground-truth futures of the targets and of every agent token.
void write_futures(const Scene& scene, const std::vector<std::size_t>& targets, const std::vector<AgentFuture>& futures,
                   SceneInputs& in) {
  auto write = [&](const std::vector<std::size_t>& agents, std::vector<float>& out, std::vector<std::uint8_t>& valid) {
    out.assign(agents.size() * kFutureSteps * kFutureFeatures, 0.0f);
    valid.assign(agents.size() * kFutureSteps, 0);
    for (std::size_t i = 0; i < agents.size(); ++i) {
      const AgentHistory& a = scene.agents[agents[i]];
      write_future(futures.at(agents[i]), a.xy.back(), a.heading_rad.back(), &out[i * kFutureSteps * kFutureFeatures],
                   &valid[i * kFutureSteps]);
    }
  };
  write(targets, in.target_future, in.target_future_valid);
  write(in.scene_agent, in.agent_future, in.agent_future_valid);
}

}  // namespace

SceneInputs build_scene_inputs(const MapPolylines& map, const Scene& scene, const std::vector<std::size_t>& targets,
                               const MtrModelConfig& c, bool crop, const std::vector<AgentFuture>* futures) {
  if (targets.empty()) throw std::invalid_argument("build_scene_inputs: no targets");
  SceneInputs in;
  in.targets = static_cast<int>(targets.size());
  in.points_per_polyline = c.map_points_per_polyline;
  in.neighbours = c.encoder_neighbours;
  in.target_agents = c.target_agents;
  in.target_polylines = c.target_polylines;
  check_present(scene, targets, "target");
  // The frame, the crop and the map come from the scene's context (default:
  // the targets), so that a target's inputs do not depend on its co-targets.
  const std::vector<std::size_t>& around = scene.context.empty() ? targets : scene.context;
  if (!scene.context.empty()) check_present(scene, around, "context agent");  // else: the targets, checked
  std::vector<Eigen::Vector2d> around_xy;
  for (std::size_t t : around) around_xy.push_back(scene.agents[t].xy.back());
  for (const Eigen::Vector2d& xy : around_xy) in.origin += xy;
  in.origin /= static_cast<double>(around.size());

  in.scene_agent = agent_tokens(scene, targets, around, c.agent_radius_m, crop);
  in.agents = static_cast<int>(in.scene_agent.size());
  const std::vector<std::uint32_t> polys = map.near(around_xy, c.map_radius_m);
  in.polylines = static_cast<int>(polys.size());
  in.token_pose.reserve(3 * static_cast<std::size_t>(in.tokens()));
  const std::vector<std::int64_t> token_of_agent = write_agent_tokens(scene, c, in);
  write_map_tokens(map, scene, polys, c, in);
  fill_neighbours(in);

  for (std::size_t t = 0; t < targets.size(); ++t) {
    in.target_token.push_back(token_of_agent[targets[t]]);
    in.target_speed_mps.push_back(float(scene.agents[targets[t]].speed_mps.back()));
  }
  fill_target_context(in, c);
  if (futures) write_futures(scene, targets, *futures, in);
  return in;
}

std::vector<int> nms_select(const std::vector<Eigen::Vector2d>& endpoints, const std::vector<double>& scores, int modes,
                            double distance_m) {
  std::vector<int> order(scores.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return scores[a] > scores[b]; });
  std::vector<int> taken, suppressed;
  for (int i : order) {
    if (static_cast<int>(taken.size()) == modes) break;
    bool covered = false;
    for (int j : taken) covered = covered || (endpoints[i] - endpoints[j]).norm() < distance_m;
    (covered ? suppressed : taken).push_back(i);
  }
  for (std::size_t k = 0; static_cast<int>(taken.size()) < modes && k < suppressed.size(); ++k) taken.push_back(suppressed[k]);
  return taken;
}

}  // namespace intentloop
