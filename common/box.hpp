#pragma once
// The one type for a body on the road at one moment: where its centre is,
// where it points, how fast it goes and how big it is. The recorded agents
// (AgentState), the ego and the others as the closed loop sees them
// (EgoKinematics, EgoStep, OtherStep) are each a BoxState plus what only they
// carry, so every box test takes the same type.

#include <Eigen/Core>

namespace intentloop {

struct BoxState {
  Eigen::Vector2d centre_m = Eigen::Vector2d::Zero();
  double heading_rad = 0.0;  ///< Math convention: 0 along +x, counter-clockwise.
  double speed_mps = 0.0;    ///< Along the heading.
  double length_m = 4.5;     ///< Along the heading (a passenger car unless set).
  double width_m = 1.8;
};

/// Whether two oriented boxes overlap with positive area (touching is not overlap).
bool boxes_overlap(const Eigen::Vector2d& centre_a, double heading_a, double length_a, double width_a,
                   const Eigen::Vector2d& centre_b, double heading_b, double length_b, double width_b);
inline bool boxes_overlap(const BoxState& a, const BoxState& b) {
  return boxes_overlap(a.centre_m, a.heading_rad, a.length_m, a.width_m, b.centre_m, b.heading_rad, b.length_m, b.width_m);
}

}  // namespace intentloop
