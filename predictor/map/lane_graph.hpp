#pragma once
// The lane graph: lanes resampled into nodes, their topology, and spatial queries.
//
// It is map-format agnostic: a reader (bridge/sumo_net for SUMO) fills LaneSpecs
// and links, and LaneGraph::build validates them and derives everything else
// (nodes, predecessors, neighbours, k-d trees). A LaneGraph is immutable once built.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "predictor/agent_class.hpp"
#include "common/math_util.hpp"
#include "predictor/map/vclass.hpp"

namespace intentloop {

using LaneId = std::uint32_t;  ///< Index into LaneGraph::lanes().
using NodeId = std::uint32_t;  ///< Index into LaneGraph::nodes().
inline constexpr std::uint32_t kNoId = std::numeric_limits<std::uint32_t>::max();

enum class LaneFunction : std::uint8_t { normal = 0, internal = 1, crossing = 2, walkingarea = 3 };
inline constexpr int kLaneFunctionCount = 4;
const char* to_string(LaneFunction function);

/// A map that cannot become a lane graph. The message names the map and the element.
class MapError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One lane as a map describes it; the input to LaneGraph::build.
struct LaneSpec {
  std::string id;
  std::string edge_id;
  int index = 0;  ///< Position on its edge; 0 is the rightmost lane.
  LaneFunction function = LaneFunction::normal;
  std::vector<Eigen::Vector2d> shape;  ///< Centreline, in driving direction, metres.
  double length_m = 0.0;               ///< Length the map declares (may differ from the shape's).
  double width_m = 3.2;
  double speed_limit_mps = 13.89;
  ClassSet permitted;                      ///< Classes allowed on the lane (ignored when `vclasses` is set).
  ClassSet change_left = ClassSet::all();  ///< Classes the markings allow to change to index + 1.
  ClassSet change_right = ClassSet::all(); ///< Classes the markings allow to change to index - 1.
  /// The map's full permission sets per vClass. Where one is unset it follows
  /// from the ClassSet above (vehicle = every road motor class).
  std::optional<VClassSet> vclasses, change_left_vclasses, change_right_vclasses;
  int source_line = 0;  ///< Line in the map file, for error messages; 0 if unknown.
};

/// A directed link between two lanes of a spec list, by position in that list.
struct LaneLink {
  LaneId from = kNoId;
  LaneId to = kNoId;
};

struct LaneGraphOptions {
  double max_node_spacing_m = 1.0;  ///< Centrelines are resampled so consecutive nodes are at most this far apart.
  /// A graph needing more nodes is refused before any is made: 20 million nodes
  /// are 20,000 km of lanes at 1 m (Berlin's net has 212,647), and a damaged
  /// coordinate would otherwise ask for gigabytes (found by tests/fuzz/fuzz_net).
  std::size_t max_nodes = 20'000'000;
};

/// Which neighbour of a lane: to its left or to its right.
enum class LaneSide : std::uint8_t { left, right };

/// A neighbouring lane on the same edge, and which classes may change onto it.
struct LaneChange {
  LaneId lane = kNoId;  ///< kNoId when there is no neighbour on that side.
  VClassSet vclasses;   ///< vClasses for which the markings allow the change and both lanes admit the class.
  ClassSet permitted;   ///< The prediction classes of `vclasses`.
};

struct Lane {
  std::string id;
  std::string edge_id;
  int index = 0;
  LaneFunction function = LaneFunction::normal;
  double length_m = 0.0;  ///< As declared by the map.
  double width_m = 0.0;
  double speed_limit_mps = 0.0;
  VClassSet vclasses;  ///< vClasses admitted (SUMO's allow / disallow).
  ClassSet permitted;  ///< Their prediction classes: vehicle if any road motor class is admitted.
  std::vector<Eigen::Vector2d> shape;  ///< The map's centreline, consecutive duplicates removed.
  NodeId first_node = 0;               ///< Nodes first_node .. first_node + node_count - 1, in order.
  std::uint32_t node_count = 0;
  std::vector<LaneId> successors;    ///< Lanes entered from this lane's end (internal lanes included).
  std::vector<LaneId> predecessors;  ///< Lanes whose end enters this lane.
  LaneChange left;                   ///< Neighbour at index + 1.
  LaneChange right;                  ///< Neighbour at index - 1.
  std::vector<LaneId> opposites;     ///< Opposite-direction lanes (SUMO <neigh>).

  NodeId last_node() const { return first_node + node_count - 1; }
};

struct LaneNode {
  Eigen::Vector2d position;
  double heading_rad = 0.0;    ///< Math convention: 0 = +x, counter-clockwise, in (-pi, pi].
  double arc_length_m = 0.0;   ///< Along the lane's shape from its first node.
  LaneId lane = kNoId;
};

struct NodeHit {
  NodeId node = kNoId;
  double distance_m = 0.0;
};

struct LaneGraphCounts {
  std::size_t lanes = 0;
  std::size_t lanes_by_function[kLaneFunctionCount] = {};
  std::size_t lanes_by_class[3] = {};  ///< A lane counts once for each class it permits.
  std::array<std::size_t, kVClassCount> lanes_by_vclass{};  ///< Likewise per vClass.
  std::size_t nodes = 0;
  std::size_t successor_links = 0;     ///< Directed lane -> successor pairs.
  std::size_t lane_change_links = 0;   ///< Directed lane -> neighbour pairs permitted for at least one class.
  std::size_t opposite_links = 0;      ///< Directed lane -> opposite-lane pairs.
};

class LaneGraph {
 public:
  /// Validates the specs and links and builds the graph. `source` names the map in
  /// error messages. Throws MapError on a lane with fewer than two distinct shape
  /// points, a non-positive width, a negative speed limit, a duplicate lane id or a
  /// link to a lane outside the list.
  static LaneGraph build(std::vector<LaneSpec> specs, const std::vector<LaneLink>& successor_links,
                         const std::vector<LaneLink>& opposite_links, const std::string& source,
                         LaneGraphOptions options = {});

  LaneGraph(LaneGraph&&) noexcept;
  LaneGraph& operator=(LaneGraph&&) noexcept;
  ~LaneGraph();

  const std::vector<Lane>& lanes() const { return lanes_; }
  const std::vector<LaneNode>& nodes() const { return nodes_; }
  const Lane& lane(LaneId id) const { return lanes_.at(id); }
  const LaneNode& node(NodeId id) const { return nodes_.at(id); }
  std::optional<LaneId> find_lane(const std::string& id) const;
  const LaneGraphOptions& options() const { return options_; }
  const std::string& source() const { return source_; }

  /// The node of `lane` nearest to arc length `arc_length_m` (clamped to the lane).
  NodeId node_at(LaneId lane, double arc_length_m) const;

  /// The node of `lane` nearest to `point`, searched near the arc length that the
  /// point projects to. Used for lane changes between parallel lanes.
  NodeId nearest_node_on_lane(LaneId lane, const Eigen::Vector2d& point) const;

  /// The node a lane change from `from` to its lane's `side` neighbour lands on:
  /// nearest_node_on_lane of that lane at `from`, remembered (road-graph
  /// expansions ask for the same ones again and again). kNoId without a lane there.
  NodeId lane_change_node(NodeId from, LaneSide side) const;

  /// Up to k nodes of lanes permitting `agent_class`, nearest first.
  std::vector<NodeHit> nearest_nodes(const Eigen::Vector2d& point, std::size_t k, AgentClass agent_class) const;
  /// Up to k nodes of lanes admitting `vclass`, nearest first.
  std::vector<NodeHit> nearest_nodes(const Eigen::Vector2d& point, std::size_t k, VClass vclass) const;

  /// Whether `point` lies on a lane admitting `vclass` (a road motor class), or
  /// without one on any road motor lane: within half the lane width of its
  /// centreline (the lane polygon with round joins).
  bool is_drivable(const Eigen::Vector2d& point, std::optional<VClass> vclass = std::nullopt) const;

  /// Distance from `point` to the nearest centreline segment of a lane admitting
  /// `vclass` (any road motor lane without one), looked up among the nodes within
  /// `search_radius_m`; nullopt if none is that close.
  std::optional<double> distance_to_vehicle_centreline_m(const Eigen::Vector2d& point, double search_radius_m,
                                                         std::optional<VClass> vclass = std::nullopt) const;

  /// Lower-left and upper-right corner of all lane shapes.
  std::pair<Eigen::Vector2d, Eigen::Vector2d> bounding_box() const { return {bbox_min_, bbox_max_}; }

  LaneGraphCounts counts() const;

 private:
  LaneGraph();
  struct SpatialIndex;

  // The steps of build(), in order.
  void reserve_nodes_for(const std::vector<LaneSpec>& specs);
  void add_lane(LaneSpec& spec, LaneId id);
  void add_links(const std::vector<LaneLink>& successor_links, const std::vector<LaneLink>& opposite_links);
  void add_lane_changes(const std::vector<LaneSpec>& specs);
  void compute_extent();

  std::string source_;
  LaneGraphOptions options_;
  std::vector<Lane> lanes_;
  std::vector<LaneNode> nodes_;
  Eigen::Vector2d bbox_min_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d bbox_max_ = Eigen::Vector2d::Zero();
  double max_vehicle_half_width_m_ = 0.0;
  std::unique_ptr<SpatialIndex> index_;
};


}  // namespace intentloop
