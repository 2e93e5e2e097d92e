#pragma once
// Reads a SUMO .net.xml into a LaneGraph.
//
// TraCI in SUMO 1.15 does not expose lane-change permissions, <neigh> or edge
// functions, so the file itself is the source of truth for the map.

#include <filesystem>
#include <string>
#include <vector>

#include "predictor/map/lane_graph.hpp"

namespace intentloop {

/// One <connection>, resolved to lane ids of the graph.
struct SumoConnection {
  LaneId from = kNoId;
  LaneId to = kNoId;
  LaneId via = kNoId;    ///< First internal lane of the connection, kNoId when the net has none.
  char direction = 's';  ///< SUMO dir: s, t, l, r, L, R, T.
  std::string traffic_light;  ///< tlLogic id controlling the link, "" if uncontrolled.
  int link_index = -1;        ///< Index into that tlLogic's state string, -1 if uncontrolled.
  char state = 'M';           ///< SUMO's link state: M major, m minor, s stop sign, w all-way stop, = equal, o/O off, …
};

struct SumoNet {
  std::filesystem::path path;
  LaneGraph graph;
  std::vector<SumoConnection> connections;  ///< In file order.
  /// Outlines of the junctions vehicles cross (not internal or dead-end ones):
  /// drivable area that no lane polygon covers whole.
  std::vector<std::vector<Eigen::Vector2d>> junction_shapes;
};

/// Loads and validates a SUMO network. Throws MapError naming the file, and the line
/// and element where there is one, for a missing or unreadable file, malformed XML,
/// a root other than <net>, bad lane attributes, connections to unknown lanes, or a
/// net with no lane that permits vehicles.
SumoNet load_sumo_net(const std::filesystem::path& path, LaneGraphOptions options = {});

/// The same for a net already in memory (one embedded in a dataset); `name`
/// stands for the file in errors and becomes SumoNet::path.
SumoNet parse_sumo_net(std::string text, const std::filesystem::path& name, LaneGraphOptions options = {});

/// Prediction classes admitted by SUMO vClass permissions
/// (vclasses_from_permissions, then VClassSet::agent_classes): "vehicle" when
/// any road motor class (passenger, bus, truck, motorcycle, …) is admitted; rail
/// and ships do not count.
ClassSet classes_from_permissions(const char* allow, const char* disallow);

}  // namespace intentloop
