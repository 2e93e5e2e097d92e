#include "sim/ego/oracle.hpp"

#include <cmath>
#include <stdexcept>

namespace intentloop {

FuturePath filled_path(const Eigen::Vector2d& now_m, const double* xy) {
  std::array<Eigen::Vector2d, kFutureSteps + 1> at;  // at[0] is now
  at[0] = now_m;
  for (int k = 0; k < kFutureSteps; ++k) at[static_cast<std::size_t>(k + 1)] = {xy[2 * k], xy[2 * k + 1]};
  std::size_t known = 0;
  for (std::size_t k = 1; k < at.size(); ++k) {
    if (std::isnan(at[k].x())) continue;
    for (std::size_t m = known + 1; m < k; ++m) {
      const double w = static_cast<double>(m - known) / static_cast<double>(k - known);
      at[m] = (1.0 - w) * at[known] + w * at[k];
    }
    known = k;
  }
  const Eigen::Vector2d velocity = known > 0 ? Eigen::Vector2d(at[known] - at[known - 1]) : Eigen::Vector2d::Zero();
  for (std::size_t k = known + 1; k < at.size(); ++k) at[k] = at[known] + static_cast<double>(k - known) * velocity;
  FuturePath out;
  std::copy(at.begin() + 1, at.end(), out.begin());
  return out;
}

FuturePath shifted_path(const FuturePath& path, int ticks) {
  FuturePath out;
  const Eigen::Vector2d& last = path[kFutureSteps - 1];
  const Eigen::Vector2d step = last - path[kFutureSteps - 2];
  for (int k = 0; k < kFutureSteps; ++k) {
    const int from = k + ticks;
    out[static_cast<std::size_t>(k)] = from < kFutureSteps ? path[static_cast<std::size_t>(from)]
                                                           : Eigen::Vector2d(last + (from - kFutureSteps + 1) * step);
  }
  return out;
}

int ForeseenFutures::ticks_it_holds(const std::vector<std::string>& ids, const Eigen::Vector2d& ego_centre_m, double ego_speed_mps,
                                    double time_s, const OracleTolerances& t) const {
  if (!time_s_) return 0;
  const auto ticks = static_cast<int>(std::llround((time_s - *time_s_) / kStepLength_s));
  if (ticks < 1 || ticks > t.max_ticks || ticks > static_cast<int>(plan_.size())) return 0;
  const PlannedPose& planned = plan_[static_cast<std::size_t>(ticks - 1)];
  if ((ego_centre_m - planned.centre_m).norm() > t.position_m || std::abs(ego_speed_mps - planned.speed_mps) > t.speed_mps) return 0;
  for (const std::string& id : ids) {
    if (!tracks_.contains(id)) return 0;
  }
  return ticks;
}

void ForeseenFutures::keep(double time_s, std::vector<PlannedPose> plan, const std::vector<std::string>& ids,
                           const std::vector<Eigen::Vector2d>& now_m, const std::vector<double>& xy) {
  if (now_m.size() != ids.size() || xy.size() != ids.size() * kFutureSteps * 2) {
    throw std::invalid_argument("a look-ahead of " + std::to_string(ids.size()) + " agents came back with " +
                                std::to_string(xy.size()) + " coordinates, not " + std::to_string(ids.size() * kFutureSteps * 2));
  }
  time_s_ = time_s;
  plan_ = std::move(plan);
  tracks_.clear();
  for (std::size_t i = 0; i < ids.size(); ++i) tracks_[ids[i]] = filled_path(now_m[i], xy.data() + 2 * i * kFutureSteps);
}

}  // namespace intentloop
