#pragma once
// Round corners for the edges of a shipped net, before netconvert builds its
// lanes.
//
// OpenStreetMap nets draw a curve as a polyline, and SUMO drives a vehicle's
// front along it exactly: at a 39-degree vertex in the middle of a Bologna
// street the front turns instantly, which is unbounded lateral acceleration
// at any speed. Each interior vertex of every normal edge's geometry is
// replaced by a circular arc tangent to both of its segments, as large as
// half of each segment allows (so neighbouring arcs never overlap and every
// segment keeps a straight piece), sampled finely. The edge still starts and
// ends where it did, so junctions, connections and the lanes' offsets are
// netconvert's as before; only the kinks are gone.

#include <filesystem>
#include <vector>

#include <Eigen/Core>

namespace intentloop {

struct FilletOptions {
  double min_turn_deg = 0.5;       ///< Vertices that turn less stay as they are.
  double max_arc_step_deg = 3.0;   ///< Largest turn between two points of an arc.
  double segment_share = 0.5;      ///< Of each segment, what one arc may take.
};

/// `points` with every interior vertex replaced by a tangent arc; the two ends
/// stay where they are.
std::vector<Eigen::Vector2d> fillet_polyline(const std::vector<Eigen::Vector2d>& points, const FilletOptions& options = {});

/// Writes `out`: `in` (a SUMO .net.xml) with the `shape` of every normal edge,
/// and of every lane whose shape netconvert keeps (`customShape`), filleted.
/// Throws std::runtime_error naming the file and the element on bad input.
/// Returns how many points the arcs added.
std::size_t fillet_net_edges(const std::filesystem::path& in, const std::filesystem::path& out, const FilletOptions& options = {});

}  // namespace intentloop
