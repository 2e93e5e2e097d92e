#pragma once
// Where a driver waits inside a junction for a foe: never past where SUMO's
// own vehicle width would have it wait.
//
// netconvert places a link's internal junction (the point inside the junction
// where a turner waits for the foes it must yield to) where the turner's lane
// outline, widened to `--internal-junctions.vehicle-width`, meets the foe
// lane's. We compile every net for a 3 m vehicle (sim/scenario/scenario.cpp,
// issue 37), which moves most of these points back, away from the foe. But
// where the foe lane lies right beside the turner's approach (a bike lane
// beside a right-turner's lane, centres 2.1 m apart on grid_urban), the widened
// outlines touch already at the junction's edge, and netconvert falls back to
// a point far inside: a right-turner on grid_urban then waits with its front
// 0.9 m from the bike lane's centre, its corner in the path of the bicycles
// going straight (most of grid_urban's SUMO-own collisions), where at netconvert's
// 1.8 m it waits 1.9 m from it. So the net is compiled at both widths, and each
// link waits at the earlier of its two points (a connection's `contPos`).

#include <cstddef>
#include <filesystem>

namespace intentloop {

/// netconvert's own vehicle width for internal junctions, m.
inline constexpr double kNetconvertVehicleWidth_m = 1.8;

/// Writes `out`: a netconvert connection file giving each link of the SUMO
/// net `wide` a `contPos` where the same net compiled at a narrower vehicle
/// width (`narrow`) has the link's internal junction more than `min_gain_m`
/// earlier on its internal lane. Throws std::runtime_error naming the file on
/// a net that does not parse or names a lane it lacks. Returns how many links
/// it moves.
std::size_t write_earlier_wait_points(const std::filesystem::path& narrow, const std::filesystem::path& wide,
                                      const std::filesystem::path& out, double min_gain_m = 0.05);

}  // namespace intentloop
