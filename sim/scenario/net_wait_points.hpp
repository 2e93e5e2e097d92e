#pragma once
// Where a driver waits inside a junction for a foe: where its front clears
// the foe's path.
//
// netconvert places a link's internal junction (the point inside the junction
// where a turner waits for the foes it must yield to) where the turner's lane
// outline, widened to `--internal-junctions.vehicle-width`, meets the foe
// lane's, or, where they touch already at the junction's edge, at a fallback
// far inside. The front of a car waiting there can stand in the foe's path:
// on grid_urban a right-turner beside a bike lane waited 0.9 m from its
// centre, in the way of the bicycles going straight (most of grid_urban's
// SUMO-own collisions); a U-turner merging into a through lane on Berlin
// 1.1 m from its centre. Neither SUMO's drivers nor its collision model see
// the waiting car's corners. So each car's link waits at the last point of
// its internal lane where the corners of its front clear every foe lane (and
// the internal lanes that follow it) by half a foe's width and a margin: a
// connection's `contPos`, never later than netconvert's. A bicycle's link
// keeps netconvert's point: moved back along its curve, a left-turning
// bicycle waited beside the cars turning from the lane next to it.

#include <cstddef>
#include <filesystem>

namespace intentloop {

/// What a waiting front must clear, m.
struct WaitClearance {
  double car_half_width_m = 0.9;      ///< a car's, the waiter's or the foe's
  double bicycle_half_width_m = 0.33;  ///< on a lane bicycles alone use
  double margin_m = 0.2;              ///< between the waiter's corner and the foe's side
  double min_wait_m = 0.1;            ///< the earliest wait point on the internal lane
  double min_gain_m = 0.05;           ///< a wait point moved by less stays where netconvert put it
};

/// Writes `out`: a netconvert connection file giving each car link of the
/// SUMO net `net` whose internal junction is not clear of its foes (above) a
/// `contPos` where it is. Pedestrian crossings are not foes here (SUMO has
/// cars wait before them at the stop line). Throws std::runtime_error naming
/// the file on a net that does not parse or names a lane it lacks. Returns
/// how many links it moves.
std::size_t write_clear_wait_points(const std::filesystem::path& net, const std::filesystem::path& out,
                                    const WaitClearance& clearance = {});

}  // namespace intentloop
