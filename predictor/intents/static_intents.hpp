#pragma once
// Static intention points: per class, k-means centres of ground-truth trajectory
// endpoints in the agent frame (origin at the agent's centre, +x along its
// heading, +y to its left, metres), as MTR uses them.

#include <Eigen/Core>

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "predictor/agent_class.hpp"
#include "predictor/intents/kmeans.hpp"

namespace intentloop {

struct StaticIntents {
  int k = 64;
  std::array<Eigen::Matrix2Xd, 3> points;  ///< Per AgentClass, 2 x k.
  std::string provenance;                  ///< How the set was made.

  const Eigen::Matrix2Xd& of(AgentClass c) const { return points[static_cast<std::size_t>(c)]; }
};

/// Endpoints per class (agent frame), the input to fitting.
using ClassEndpoints = std::array<std::vector<Eigen::Vector2d>, 3>;

/// k-means per class. A class without endpoints is an error naming it; a class
/// with fewer distinct endpoints than k is padded by the k-means rule.
StaticIntents fit_static_intents(const ClassEndpoints& endpoints, const KMeansParams& params, std::string provenance);

/// Reads the JSON written by save_static_intents. Throws std::runtime_error naming
/// the file and the field for a missing class, a wrong number of points, a point
/// that is not two finite numbers, or an unknown format/version.
StaticIntents load_static_intents(const std::filesystem::path& path);

/// Writes the documented JSON format (see predictor/intents/INTENTS.md), atomically.
void save_static_intents(const StaticIntents& intents, const std::filesystem::path& path);

/// The built-in default: k-means of endpoints of a kinematic prior (random
/// speeds, accelerations and yaw rates per class over 8 s, seeded), used until a
/// set fitted on recorded data is given. Computed once per process.
const StaticIntents& default_static_intents();

}  // namespace intentloop
