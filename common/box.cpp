#include "common/box.hpp"

#include <cmath>

namespace intentloop {

bool boxes_overlap(const Eigen::Vector2d& ca, double ha, double la, double wa, const Eigen::Vector2d& cb, double hb, double lb,
                   double wb) {
  // Separating-axis test on the four edge normals; strict, so touching boxes do not overlap.
  const Eigen::Vector2d axes[4] = {{std::cos(ha), std::sin(ha)}, {-std::sin(ha), std::cos(ha)},
                                   {std::cos(hb), std::sin(hb)}, {-std::sin(hb), std::cos(hb)}};
  const Eigen::Vector2d d = cb - ca;
  for (const Eigen::Vector2d& axis : axes) {
    const double ra = 0.5 * la * std::abs(axis.dot(axes[0])) + 0.5 * wa * std::abs(axis.dot(axes[1]));
    const double rb = 0.5 * lb * std::abs(axis.dot(axes[2])) + 0.5 * wb * std::abs(axis.dot(axes[3]));
    if (std::abs(d.dot(axis)) >= ra + rb) return false;
  }
  return true;
}

}  // namespace intentloop
