#include "predictor/map/lane_graph.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <numbers>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include "common/flat_string_map.hpp"
#include "common/math_util.hpp"

namespace intentloop {

const char* to_string(LaneFunction function) {
  switch (function) {
    case LaneFunction::normal: return "normal";
    case LaneFunction::internal: return "internal";
    case LaneFunction::crossing: return "crossing";
    case LaneFunction::walkingarea: return "walkingarea";
  }
  return "unknown";
}

namespace {

// nanoflann dataset adaptor over a subset of the graph's nodes.
// nanoflann dataset adaptor: the positions of one class's nodes, copied into one
// contiguous array so that tree building does not chase node indices.
struct NodeCloud {
  std::vector<NodeId> ids;
  std::vector<double> xy;  // x0, y0, x1, y1, ...

  std::size_t kdtree_get_point_count() const { return ids.size(); }
  double kdtree_get_pt(std::size_t i, std::size_t dim) const { return xy[2 * i + dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

using NodeTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, NodeCloud>, NodeCloud, 2, std::uint32_t>;

std::string where(const std::string& source, const LaneSpec& spec) {
  std::ostringstream out;
  out << source;
  if (spec.source_line > 0) out << ':' << spec.source_line;
  out << ": lane '" << spec.id << "'";
  return out.str();
}

// Resamples a polyline at uniform arc length so that consecutive nodes are at most
// `max_spacing_m` apart; both ends are kept. A node's heading is the direction of
// the chord to the next node (the last node repeats its predecessor's), the
// definition the paper uses for lane heading.
void resample(const std::vector<Eigen::Vector2d>& shape, double max_spacing_m, LaneId lane, std::vector<LaneNode>& out) {
  // Scratch buffers reused across lanes: per-lane allocations add up on city nets.
  thread_local std::vector<double> cumulative, segment_heading;
  thread_local std::vector<std::size_t> segment_of;
  const std::size_t begin = out.size();
  segment_of.clear();
  resample_uniform(shape, max_spacing_m, cumulative, [&](double s, std::size_t seg, const Eigen::Vector2d& p) {
    LaneNode node;
    node.position = p;
    node.arc_length_m = s;
    node.lane = lane;
    out.push_back(node);
    segment_of.push_back(seg);
  });
  const std::size_t segments = segment_of.size() - 1;
  // A chord inside one shape segment has that segment's direction, so most nodes
  // reuse one atan2 per segment; chords that cut a corner get their own.
  segment_heading.resize(shape.size() - 1);
  for (std::size_t k = 0; k + 1 < shape.size(); ++k) {
    const Eigen::Vector2d d = shape[k + 1] - shape[k];
    segment_heading[k] = std::atan2(d.y(), d.x());
  }
  for (std::size_t i = 0; i < segments; ++i) {
    LaneNode& node = out[begin + i];
    if (segment_of[i] == segment_of[i + 1]) {
      node.heading_rad = segment_heading[segment_of[i]];
    } else {
      const Eigen::Vector2d d = out[begin + i + 1].position - node.position;
      node.heading_rad = std::atan2(d.y(), d.x());
    }
  }
  out.back().heading_rad = out[out.size() - 2].heading_rad;
}

}  // namespace

// The k-d trees are built on first use: converting a map (map info, render) does
// not need them, and queries from several threads build each tree once.
struct LaneGraph::SpatialIndex {
  struct ClassTree {
    std::once_flag built;
    NodeCloud cloud;
    std::unique_ptr<NodeTree> tree;
  };
  ClassTree classes[3];
  // Keys view the lanes' own ids: lanes_ is reserved before the first lane is
  // added and never grows after (LaneGraph::add_lane), so they stay put.
  FlatStringMap<LaneId> lane_by_id;
  // Where a lane change from a node lands, per node and side (left, right):
  // each entry computed on first use. Threads may compute one twice, with the
  // same result.
  std::once_flag lane_changes_allocated;
  std::unique_ptr<std::atomic<NodeId>[]> lane_change_node;

  const ClassTree& tree_for(AgentClass c, const std::vector<Lane>& lanes, const std::vector<LaneNode>& nodes) {
    ClassTree& t = classes[static_cast<int>(c)];
    std::call_once(t.built, [&] {
      for (const Lane& lane : lanes) {
        if (!lane.permitted.contains(c)) continue;
        for (NodeId n = lane.first_node; n <= lane.last_node(); ++n) {
          t.cloud.ids.push_back(n);
          t.cloud.xy.push_back(nodes[n].position.x());
          t.cloud.xy.push_back(nodes[n].position.y());
        }
      }
      t.tree = std::make_unique<NodeTree>(2, t.cloud, nanoflann::KDTreeSingleIndexAdaptorParams(32));
    });
    return t;
  }
};

LaneGraph::LaneGraph() : index_(std::make_unique<SpatialIndex>()) {}
LaneGraph::LaneGraph(LaneGraph&&) noexcept = default;
LaneGraph& LaneGraph::operator=(LaneGraph&&) noexcept = default;
LaneGraph::~LaneGraph() = default;

LaneGraph LaneGraph::build(std::vector<LaneSpec> specs, const std::vector<LaneLink>& successor_links,
                           const std::vector<LaneLink>& opposite_links, const std::string& source,
                           LaneGraphOptions options) {
  if (!(options.max_node_spacing_m > 0.0) || !std::isfinite(options.max_node_spacing_m)) {
    throw MapError(source + ": max node spacing must be a positive number of metres, got " +
                   std::to_string(options.max_node_spacing_m));
  }
  if (specs.size() >= kNoId) throw MapError(source + ": too many lanes (" + std::to_string(specs.size()) + ")");
  LaneGraph graph;
  graph.source_ = source;
  graph.options_ = options;
  graph.reserve_nodes_for(specs);
  for (std::size_t i = 0; i < specs.size(); ++i) graph.add_lane(specs[i], static_cast<LaneId>(i));
  graph.add_links(successor_links, opposite_links);
  graph.add_lane_changes(specs);
  graph.compute_extent();
  return graph;
}

void LaneGraph::reserve_nodes_for(const std::vector<LaneSpec>& specs) {
  lanes_.reserve(specs.size());
  // Reserving the nodes up front avoids regrowing a ~10 MB array on city nets
  // (page faults dominate conversion time on a VM).
  double expected_nodes = 0.0, longest_m = 0.0;
  const LaneSpec* longest = nullptr;
  for (const LaneSpec& spec : specs) {
    double length = 0.0;
    for (std::size_t i = 1; i < spec.shape.size(); ++i) length += (spec.shape[i] - spec.shape[i - 1]).norm();
    if (!std::isfinite(length)) continue;  // add_lane names the non-finite coordinate
    expected_nodes += std::ceil(length / options_.max_node_spacing_m) + 2.0;
    if (length > longest_m || longest == nullptr) longest_m = length, longest = &spec;
  }
  // Compared as doubles: an astronomically long shape must not wrap around.
  if (!(expected_nodes <= static_cast<double>(options_.max_nodes))) {
    std::ostringstream what;
    what << source_ << ": the lanes would need " << expected_nodes << " nodes at " << options_.max_node_spacing_m
         << " m spacing, more than the " << options_.max_nodes << " allowed; the longest, "
         << (longest != nullptr ? where(source_, *longest) : std::string("?")) << ", is " << longest_m << " m long";
    throw MapError(what.str());
  }
  nodes_.reserve(static_cast<std::size_t>(expected_nodes));
  index_->lane_by_id.reserve(specs.size());
}

namespace {

void check_spec(const std::string& source, const LaneSpec& spec) {
  if (!(spec.width_m > 0.0) || !std::isfinite(spec.width_m)) {
    throw MapError(where(source, spec) + ": width must be positive, got " + std::to_string(spec.width_m));
  }
  if (!(spec.speed_limit_mps >= 0.0) || !std::isfinite(spec.speed_limit_mps)) {
    throw MapError(where(source, spec) + ": speed must be non-negative, got " + std::to_string(spec.speed_limit_mps));
  }
  for (const auto& p : spec.shape) {
    if (!p.allFinite()) throw MapError(where(source, spec) + ": shape has a non-finite coordinate");
  }
  if (spec.shape.size() < 2) {
    throw MapError(where(source, spec) + ": shape has " + std::to_string(spec.shape.size()) + " point(s), a lane needs at least 2");
  }
}

// Drops consecutive duplicate points in place.
void drop_repeated_points(const std::string& source, LaneSpec& spec) {
  std::vector<Eigen::Vector2d>& shape = spec.shape;
  shape.erase(std::unique(shape.begin(), shape.end(),
                          [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return (a - b).norm() <= 1e-9; }),
              shape.end());
  if (shape.size() >= 2) return;
  // SUMO writes zero-length internal lanes for some junction geometries; keep
  // them (their links matter) with a tiny stub along the edge direction so that
  // they have a heading. Any other lane of zero length is broken.
  if (spec.function != LaneFunction::internal) throw MapError(where(source, spec) + ": shape has no two distinct points");
  shape.push_back(shape.front() + Eigen::Vector2d(1e-3, 0.0));
}

}  // namespace

void LaneGraph::add_lane(LaneSpec& spec, LaneId id) {
  if (index_->lane_by_id.find(spec.id) != nullptr) throw MapError(where(source_, spec) + " is defined twice");
  if (lanes_.size() == lanes_.capacity()) throw std::logic_error("LaneGraph::add_lane: lanes not reserved");
  check_spec(source_, spec);
  drop_repeated_points(source_, spec);
  Lane lane;
  lane.id = std::move(spec.id);
  lane.edge_id = std::move(spec.edge_id);
  lane.index = spec.index;
  lane.function = spec.function;
  lane.length_m = spec.length_m;
  lane.width_m = spec.width_m;
  lane.speed_limit_mps = spec.speed_limit_mps;
  lane.vclasses = spec.vclasses.value_or(VClassSet::of_classes(spec.permitted));
  lane.permitted = lane.vclasses.agent_classes();
  lane.first_node = static_cast<NodeId>(nodes_.size());
  resample(spec.shape, options_.max_node_spacing_m, id, nodes_);
  lane.node_count = static_cast<std::uint32_t>(nodes_.size() - lane.first_node);
  lane.shape = std::move(spec.shape);
  lanes_.push_back(std::move(lane));
  index_->lane_by_id.try_emplace(lanes_.back().id, id);
  if (nodes_.size() >= kNoId) throw MapError(source_ + ": too many lane nodes");
}

void LaneGraph::add_links(const std::vector<LaneLink>& successor_links, const std::vector<LaneLink>& opposite_links) {
  auto check_link = [&](const LaneLink& link, const char* what) {
    if (link.from >= lanes_.size() || link.to >= lanes_.size()) {
      throw MapError(source_ + ": " + what + " link " + std::to_string(link.from) + " -> " + std::to_string(link.to) +
                     " names a lane outside the " + std::to_string(lanes_.size()) + " lanes");
    }
  };
  for (const LaneLink& link : successor_links) {
    check_link(link, "successor");
    auto& succ = lanes_[link.from].successors;
    if (std::find(succ.begin(), succ.end(), link.to) == succ.end()) {
      succ.push_back(link.to);
      lanes_[link.to].predecessors.push_back(link.from);
    }
  }
  for (const LaneLink& link : opposite_links) {
    check_link(link, "opposite");
    auto& opp = lanes_[link.from].opposites;
    if (std::find(opp.begin(), opp.end(), link.to) == opp.end()) opp.push_back(link.to);
  }
}

// Neighbours: lanes of the same edge one index apart. Specs are grouped by edge
// through the id map so that input order does not matter.
void LaneGraph::add_lane_changes(const std::vector<LaneSpec>& specs) {
  // Keys view the lanes' own edge ids (lanes_ is not resized here): no copies.
  std::unordered_map<std::string_view, std::vector<LaneId>> lanes_by_edge;
  lanes_by_edge.reserve(lanes_.size());
  for (LaneId id = 0; id < lanes_.size(); ++id) lanes_by_edge[lanes_[id].edge_id].push_back(id);
  for (auto& [edge, ids] : lanes_by_edge) {
    for (LaneId a : ids) {
      for (LaneId b : ids) {
        Lane& la = lanes_[a];
        const Lane& lb = lanes_[b];
        const VClassSet both = la.vclasses & lb.vclasses;
        auto change = [&](LaneId to, ClassSet marked, const std::optional<VClassSet>& marked_vclasses) {
          const VClassSet v = marked_vclasses.value_or(VClassSet::of_classes(marked)) & both;
          return LaneChange{to, v, v.agent_classes()};
        };
        if (lb.index == la.index + 1) la.left = change(b, specs[a].change_left, specs[a].change_left_vclasses);
        if (lb.index == la.index - 1) la.right = change(b, specs[a].change_right, specs[a].change_right_vclasses);
      }
    }
  }
}

// Bounding box and the widest vehicle lane (bounds the drivable-area search radius).
void LaneGraph::compute_extent() {
  bbox_min_ = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  bbox_max_ = -bbox_min_;
  for (const Lane& lane : lanes_) {
    for (const auto& p : lane.shape) {
      bbox_min_ = bbox_min_.cwiseMin(p);
      bbox_max_ = bbox_max_.cwiseMax(p);
    }
    if (lane.permitted.contains(AgentClass::vehicle)) max_vehicle_half_width_m_ = std::max(max_vehicle_half_width_m_, 0.5 * lane.width_m);
  }
  if (lanes_.empty()) bbox_min_ = bbox_max_ = Eigen::Vector2d::Zero();
}

std::optional<LaneId> LaneGraph::find_lane(const std::string& id) const {
  const LaneId* lane = index_->lane_by_id.find(id);
  if (lane == nullptr) return std::nullopt;
  return *lane;
}

NodeId LaneGraph::node_at(LaneId lane_id, double arc_length_m) const {
  const Lane& lane = lanes_.at(lane_id);
  const double total = nodes_[lane.last_node()].arc_length_m;
  if (lane.node_count < 2 || total <= 0.0) return lane.first_node;
  // Nodes are uniformly spaced, so the index follows from the arc length directly.
  const double step = total / static_cast<double>(lane.node_count - 1);
  const double clamped = std::clamp(arc_length_m, 0.0, total);
  return lane.first_node + static_cast<NodeId>(std::lround(clamped / step));
}

NodeId LaneGraph::lane_change_node(NodeId from, LaneSide side) const {
  std::call_once(index_->lane_changes_allocated, [&] {
    index_->lane_change_node = std::make_unique<std::atomic<NodeId>[]>(2 * nodes_.size());
    for (std::size_t i = 0; i < 2 * nodes_.size(); ++i) index_->lane_change_node[i].store(kNoId, std::memory_order_relaxed);
  });
  const LaneNode& start = nodes_.at(from);  // checked before it indexes the cache
  std::atomic<NodeId>& cached = index_->lane_change_node[2 * std::size_t{from} + (side == LaneSide::left ? 0 : 1)];
  NodeId to = cached.load(std::memory_order_relaxed);
  if (to != kNoId) return to;
  const Lane& lane = lanes_[start.lane];
  const LaneId target = side == LaneSide::left ? lane.left.lane : lane.right.lane;
  if (target == kNoId) return kNoId;
  to = nearest_node_on_lane(target, start.position);
  cached.store(to, std::memory_order_relaxed);
  return to;
}

NodeId LaneGraph::nearest_node_on_lane(LaneId lane_id, const Eigen::Vector2d& point) const {
  const Lane& lane = lanes_.at(lane_id);
  // Project onto the lane's shape to get an arc length, then pick the nearest node
  // around it; exact for the resampled polyline since nodes lie on the shape.
  double best_dist = std::numeric_limits<double>::infinity();
  double best_arc = 0.0;
  double arc = 0.0;
  for (std::size_t i = 0; i + 1 < lane.shape.size(); ++i) {
    const Eigen::Vector2d a = lane.shape[i];
    const Eigen::Vector2d ab = lane.shape[i + 1] - a;
    const double len = ab.norm();
    const double t = len > 0.0 ? std::clamp((point - a).dot(ab) / (len * len), 0.0, 1.0) : 0.0;
    const double d = (a + t * ab - point).norm();
    if (d < best_dist) {
      best_dist = d;
      best_arc = arc + t * len;
    }
    arc += len;
  }
  const NodeId guess = node_at(lane_id, best_arc);
  NodeId best = guess;
  double best_node_dist = (nodes_[guess].position - point).norm();
  for (NodeId n : {guess - 1, guess + 1}) {
    if (n < lane.first_node || n > lane.last_node()) continue;
    const double d = (nodes_[n].position - point).norm();
    if (d < best_node_dist) {
      best_node_dist = d;
      best = n;
    }
  }
  return best;
}

std::vector<NodeHit> LaneGraph::nearest_nodes(const Eigen::Vector2d& point, std::size_t k, AgentClass agent_class) const {
  const auto& [once, cloud, tree] = index_->tree_for(agent_class, lanes_, nodes_);
  std::vector<NodeHit> hits;
  if (k == 0 || cloud.ids.empty()) return hits;
  k = std::min(k, cloud.ids.size());
  std::vector<std::uint32_t> indices(k);
  std::vector<double> dist_sq(k);
  const double query[2] = {point.x(), point.y()};
  const std::size_t found = tree->knnSearch(query, k, indices.data(), dist_sq.data());
  hits.reserve(found);
  for (std::size_t i = 0; i < found; ++i) hits.push_back({cloud.ids[indices[i]], std::sqrt(dist_sq[i])});
  return hits;
}

std::vector<NodeHit> LaneGraph::nearest_nodes(const Eigen::Vector2d& point, std::size_t k, VClass vclass) const {
  // The class tree holds every lane of the prediction class; most lanes admit
  // most vClasses, so a few hits more than k are almost always enough.
  const AgentClass c = agent_class_of(vclass);
  const std::size_t total = index_->tree_for(c, lanes_, nodes_).cloud.ids.size();
  for (std::size_t ask = k + 8;; ask *= 4) {
    std::vector<NodeHit> hits = nearest_nodes(point, ask, c);
    std::erase_if(hits, [&](const NodeHit& h) { return !lanes_[nodes_[h.node].lane].vclasses.contains(vclass); });
    if (hits.size() >= k || ask >= total) {
      if (hits.size() > k) hits.resize(k);
      return hits;
    }
  }
}

std::optional<double> LaneGraph::distance_to_vehicle_centreline_m(const Eigen::Vector2d& point, double search_radius_m,
                                                                  std::optional<VClass> vclass) const {
  const auto& vehicle = index_->tree_for(AgentClass::vehicle, lanes_, nodes_);
  const double query[2] = {point.x(), point.y()};
  std::vector<std::pair<std::uint32_t, double>> found;
  vehicle.tree->radiusSearch(query, search_radius_m * search_radius_m, found, nanoflann::SearchParams(32, 0.0f, false));
  std::optional<double> best;
  for (const auto& [i, dsq] : found) {
    const NodeId n = vehicle.cloud.ids[i];
    const Lane& lane = lanes_[nodes_[n].lane];
    if (vclass && !lane.vclasses.contains(*vclass)) continue;
    // The nearest point of the polyline lies on a segment touching a node in range.
    for (NodeId m : {n - 1, n + 1}) {
      if (m < lane.first_node || m > lane.last_node()) continue;
      const double d = point_segment_distance_m(point, nodes_[n].position, nodes_[m].position);
      if (!best || d < *best) best = d;
    }
  }
  return best;
}

bool LaneGraph::is_drivable(const Eigen::Vector2d& point, std::optional<VClass> vclass) const {
  // A point within w/2 of a segment at most `spacing` long is within this radius of
  // the segment's nearer end node, so the radius search cannot miss it.
  const double spacing = options_.max_node_spacing_m;
  const double radius = std::sqrt(0.25 * spacing * spacing + max_vehicle_half_width_m_ * max_vehicle_half_width_m_) + 1e-9;
  const auto& vehicle = index_->tree_for(AgentClass::vehicle, lanes_, nodes_);
  const double query[2] = {point.x(), point.y()};
  // Fast path, the common case of an agent on its lane: within half a lane width
  // of the nearest node is inside that lane's polygon (round joins).
  std::uint32_t nearest = 0;
  double nearest_sq = 0.0;
  if (vehicle.tree->knnSearch(query, 1, &nearest, &nearest_sq) == 0) return false;
  const NodeId nearest_node = vehicle.cloud.ids[nearest];
  const Lane& nearest_lane = lanes_[nodes_[nearest_node].lane];
  const double nearest_half_width = 0.5 * nearest_lane.width_m;
  const bool admitted = !vclass || nearest_lane.vclasses.contains(*vclass);
  if (nearest_sq <= nearest_half_width * nearest_half_width && admitted) return true;
  if (nearest_sq > radius * radius) return false;
  thread_local std::vector<std::pair<std::uint32_t, double>> found;  // reused: this runs per agent per step
  found.clear();
  vehicle.tree->radiusSearch(query, radius * radius, found, nanoflann::SearchParams(32, 0.0f, false));
  for (const auto& [i, dsq] : found) {
    const NodeId n = vehicle.cloud.ids[i];
    const Lane& lane = lanes_[nodes_[n].lane];
    if (vclass && !lane.vclasses.contains(*vclass)) continue;
    const double half_width = 0.5 * lane.width_m;
    for (NodeId m : {n - 1, n + 1}) {
      if (m < lane.first_node || m > lane.last_node()) continue;
      if (point_segment_distance_m(point, nodes_[n].position, nodes_[m].position) <= half_width) return true;
    }
  }
  return false;
}

LaneGraphCounts LaneGraph::counts() const {
  LaneGraphCounts c;
  c.lanes = lanes_.size();
  c.nodes = nodes_.size();
  for (const Lane& lane : lanes_) {
    ++c.lanes_by_function[static_cast<int>(lane.function)];
    for (AgentClass ac : kAgentClasses) {
      if (lane.permitted.contains(ac)) ++c.lanes_by_class[static_cast<int>(ac)];
    }
    for (int v = 0; v < kVClassCount; ++v) c.lanes_by_vclass[static_cast<std::size_t>(v)] += lane.vclasses.contains(static_cast<VClass>(v));
    c.successor_links += lane.successors.size();
    c.opposite_links += lane.opposites.size();
    if (lane.left.lane != kNoId && !lane.left.permitted.empty()) ++c.lane_change_links;
    if (lane.right.lane != kNoId && !lane.right.permitted.empty()) ++c.lane_change_links;
  }
  return c;
}

}  // namespace intentloop
