#pragma once
// Weighted k-means in the plane: k-means++ seeding and Hamerly's exact
// acceleration of Lloyd's iterations. Deterministic for a seed.

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace intentloop {

enum class KMeansAlgorithm : std::uint8_t {
  hamerly,  ///< Lloyd's iterations with Hamerly's distance bounds: same result, fewer distances.
  lloyd,    ///< Plain Lloyd, the reference.
};

struct KMeansParams {
  int k = 64;
  std::uint64_t seed = 0;
  /// Candidates tried per k-means++ step, keeping the one that lowers the
  /// potential most ("greedy" k-means++). 0 means 2 + floor(ln k), as scikit-learn does.
  int local_trials = 0;
  int max_iterations = 300;
  KMeansAlgorithm algorithm = KMeansAlgorithm::hamerly;
};

struct KMeansResult {
  Eigen::Matrix2Xd centres;          ///< 2 x k, always exactly k columns.
  std::vector<int> assignment;       ///< Centre of each input point.
  double inertia = 0.0;              ///< Sum of weight x squared distance to the assigned centre.
  int iterations = 0;                ///< Assignment passes after seeding.
  bool converged = false;            ///< No point changed centre in the last pass.
  std::size_t distinct_points = 0;   ///< Distinct input points with positive weight.
  /// Fewer distinct points than k: every distinct point is a centre, and the
  /// remaining centres repeat them in order of decreasing weight (ties: input
  /// order), so callers still get k centres. Inertia is then 0.
  bool padded = false;
};

/// Clusters the columns of `points` (2 x n). `weights` is empty (all 1) or has n
/// non-negative entries, not all zero. Throws std::invalid_argument on k < 1, no
/// points, mismatched or invalid weights, or non-finite coordinates.
KMeansResult kmeans(const Eigen::Matrix2Xd& points, const std::vector<double>& weights, const KMeansParams& params);

/// Weighted inertia of `centres` for `points` (each point to its nearest centre).
double kmeans_inertia(const Eigen::Matrix2Xd& points, const std::vector<double>& weights, const Eigen::Matrix2Xd& centres);

}  // namespace intentloop
