#pragma once
// Where a SUMO vehicle's body is, given where SUMO puts its front.
//
// SUMO moves a vehicle's front bumper along its lanes and reports it with an
// angle: the chord from the back to the front, each placed on its lane. That
// angle jumps by 20-35 degrees where the front enters or the back leaves a
// junction's internal lane, and the front itself jumps sideways where a
// continuous lane change is cut short at a lane's end, so a centre placed
// half a length behind the front along any heading derived from them swings
// across the road (12-38 m/s2 of lateral acceleration from positions on the
// real nets). A car's rear axle does not jump when its front wheels do: it
// is pulled along the line towards them (a tractrix, the kinematic bicycle
// model). So the reported centre is pulled that way, half a length behind
// the front: each step it moves on the line from the new front through where
// it was, to half a length from the front. Its path then bends at most as
// the front's does, spread over half a length of travel, and on a smooth
// lane it drives the lane's own curve, slightly inside it.
//
// SUMO also slides a standing or creeping vehicle sideways (a lane change
// finishing at 0.5 m/s in a queue), and then counts the lane it left as
// free: a follower drives up into it. A pulled body would stay half in the
// old lane, turned across it, and overlap that follower. So the sideways part
// of the front's motion carries the whole body along with it in proportion as
// the vehicle is slow (`slide`: 1 standing, 0 from walking pace on); only at
// speed is it pulled. A vehicle that stands still keeps its centre (hold) and
// turns on the spot to SUMO's angle, the footprint SUMO counts.

#include <cmath>

#include <Eigen/Core>

namespace intentloop {

class BodyFollower {
 public:
  /// Puts the centre half a length behind `front_m` along `heading_rad` (a
  /// departure, a teleport, a vehicle placed by a script).
  void reset(const Eigen::Vector2d& front_m, double heading_rad, double length_m) {
    front_m_ = front_m;
    centre_m_ = front_m - 0.5 * length_m * Eigen::Vector2d(std::cos(heading_rad), std::sin(heading_rad));
  }

  /// Moves the centre with the front's new position: slides it by `slide`
  /// (0 to 1) of the front's motion across the body, then pulls it to half
  /// a length from the front. A front that has not moved leaves it where it was.
  void pull(const Eigen::Vector2d& front_m, double length_m, double slide = 0.0) {
    const Eigen::Vector2d hitch = front_m_ - centre_m_;
    if (slide > 0.0 && hitch.norm() > 1e-9) {
      const Eigen::Vector2d along = hitch.normalized(), moved = front_m - front_m_;
      centre_m_ += slide * (moved - moved.dot(along) * along);
    }
    front_m_ = front_m;
    const Eigen::Vector2d to_front = front_m - centre_m_;
    const double gap_m = to_front.norm();
    if (gap_m > 1e-9) centre_m_ = front_m - (0.5 * length_m / gap_m) * to_front;
  }

  /// A standing vehicle: the front is noted, the centre stays where it is.
  void hold(const Eigen::Vector2d& front_m) { front_m_ = front_m; }

  const Eigen::Vector2d& centre_m() const { return centre_m_; }

  /// The direction from the centre to the front, radians: where the body points.
  double heading_rad(const Eigen::Vector2d& front_m) const {
    const Eigen::Vector2d hitch = front_m - centre_m_;
    return std::atan2(hitch.y(), hitch.x());
  }

 private:
  Eigen::Vector2d front_m_ = Eigen::Vector2d::Zero();
  Eigen::Vector2d centre_m_ = Eigen::Vector2d::Zero();
};

}  // namespace intentloop
