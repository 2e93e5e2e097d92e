#pragma once
// The oracle reference's memory (sim/ego/EGO.md): the futures its last
// look-ahead foresaw, whether they still hold, and the tracks as they come
// back from the forked simulation. Pure: the fork itself is in drive.cpp.

#include <Eigen/Core>

#include <array>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/time_base.hpp"
#include "sim/ego/planner.hpp"

namespace intentloop {

using FuturePath = std::array<Eigen::Vector2d, kFutureSteps>;

/// A look-ahead's coordinate for a step in which the agent was not in the
/// simulation (it left, or SUMO moved it off the map for a while).
inline constexpr double kAbsentFromLookAhead = std::numeric_limits<double>::quiet_NaN();

/// When a look-ahead's future still holds: the ego within these of the plan
/// it was made on, at most this many ticks after it.
struct OracleTolerances {
  double position_m = 0.25;
  double speed_mps = 0.25;
  int max_ticks = 10;
};

/// A look-ahead's track of one agent, steps 1 … 80 as (x, y) pairs,
/// kAbsentFromLookAhead where it was not in the simulation, filled in: between two known steps linearly,
/// after the last known one at its last velocity (a car leaving the net drives
/// on off it, away from every plan). `now_m` is step 0.
FuturePath filled_path(const Eigen::Vector2d& now_m, const double* xy);

/// Steps 1 … 80 from now of a track foreseen `ticks` ago; past its end at its last velocity.
FuturePath shifted_path(const FuturePath& path, int ticks);

class ForeseenFutures {
 public:
  /// The ticks since the last look-ahead if its future still holds now for
  /// every agent in `ids` (all foreseen, the ego within the tolerances of the
  /// plan); 0 when a new look-ahead is due.
  int ticks_it_holds(const std::vector<std::string>& ids, const Eigen::Vector2d& ego_centre_m, double ego_speed_mps, double time_s,
                     const OracleTolerances& tolerances) const;
  /// Keeps a look-ahead made at `time_s` on `plan`: each agent's raw track
  /// (80 (x, y) pairs in `xy`, in the order of `ids`) filled from its position now.
  void keep(double time_s, std::vector<PlannedPose> plan, const std::vector<std::string>& ids, const std::vector<Eigen::Vector2d>& now_m,
            const std::vector<double>& xy);
  /// The agent's future from now, `ticks` after the look-ahead it was foreseen in.
  FuturePath future_of(const std::string& id, int ticks) const { return shifted_path(tracks_.at(id), ticks); }

 private:
  std::optional<double> time_s_;
  std::vector<PlannedPose> plan_;
  std::map<std::string, FuturePath> tracks_;
};

}  // namespace intentloop
