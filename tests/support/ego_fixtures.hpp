#pragma once
// A straight route and an ego on it, for the planner and closed-loop metric tests.

#include "sim/ego/planner.hpp"

namespace intentloop::test {

inline EgoPath straight_path(double limit_mps = 13.89) {
  std::vector<EgoPath::Point> points;
  for (int i = 0; i <= 300; i += 10) points.push_back({{static_cast<double>(i), 0.0}, static_cast<double>(i), limit_mps});
  return EgoPath(points);
}

inline EgoKinematics ego_at(double x, double speed_mps) {
  EgoKinematics e;
  e.centre_m = {x, 0.0};
  e.speed_mps = speed_mps;
  return e;
}

}  // namespace intentloop::test
