#pragma once
// Where a moving SUMO vehicle's front is, without SUMO's jumps.
//
// SUMO keeps a vehicle's position along its lane when it changes lanes, but
// the lanes of one curved edge share one length while their shapes do not
// (the outer lane of a bend is longer): the front on the map jumps forward or
// back by up to a few metres in one step (3.3 m on Pasubio, 2.4 m back at
// 6 m/s). A car does not. So a step of the front whose length differs by
// more than `jump_m` from what the vehicle's speed covers is taken as SUMO's
// bookkeeping, not motion: its difference from the speed's step along the
// heading is carried as an offset, and the offset is worked off at
// `recovery_mps`, the pace of a gentle lane change, so the reported front
// comes back onto SUMO's lane within a few seconds. (A step that only turns,
// at a polyline's corner or round a turnaround, is motion: the body follower
// rounds it; judged against the heading, a U-turn's steps look backwards.)

#include <Eigen/Core>

#include <cmath>

namespace intentloop {

struct FrontCorrectionLimits {
  double jump_m = 0.5;         ///< A step this much longer or shorter than the speed's is a jump (5 m/s at 0.1 s steps).
  double recovery_mps = 1.0;   ///< How fast the offset is worked off.
};

class FrontCorrection {
 public:
  void reset() { offset_m_ = Eigen::Vector2d::Zero(); }

  /// The front to report for SUMO's `front_m`, which was at `last_front_m`
  /// a step of `dt_s` ago, for a vehicle heading along `heading_rad` that
  /// covered `travel_m` in that step by its speed.
  Eigen::Vector2d correct(const Eigen::Vector2d& front_m, const Eigen::Vector2d& last_front_m, double heading_rad, double travel_m,
                          double dt_s, const FrontCorrectionLimits& limits = {}) {
    // Judged by length alone: a front that rounds a polyline corner or a
    // turnaround's half circle turns its step, however far from the heading;
    // it does not lengthen or shorten it.
    const Eigen::Vector2d step = front_m - last_front_m, ahead(std::cos(heading_rad), std::sin(heading_rad));
    if (std::abs(step.norm() - travel_m) > limits.jump_m) offset_m_ -= step - travel_m * ahead;
    const double left_m = offset_m_.norm(), step_m = limits.recovery_mps * dt_s;
    offset_m_ = left_m <= step_m ? Eigen::Vector2d::Zero() : Eigen::Vector2d(offset_m_ * (1.0 - step_m / left_m));
    return front_m + offset_m_;
  }

  /// SUMO's front plus this is the reported one.
  const Eigen::Vector2d& offset_m() const { return offset_m_; }

 private:
  Eigen::Vector2d offset_m_ = Eigen::Vector2d::Zero();
};

}  // namespace intentloop
