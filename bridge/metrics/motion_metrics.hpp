#pragma once
// Waymo Open Motion Dataset metrics, as the official code computes them
// (waymo-open-dataset motion_metrics.cc, challenge config; trajectory buckets of
// the March 2024 classifier with right U-turns binned with right turns). Every
// definition is spelled out in bridge/metrics/METRICS.md.

#include <Eigen/Core>

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "predictor/agent_class.hpp"
#include "common/box.hpp"
#include "common/time_base.hpp"

namespace intentloop {

inline constexpr int kMaxModes = 6;          ///< Top-K predictions scored.

/// The three measurement horizons: prediction step, seconds, and miss thresholds.
struct Horizon {
  int prediction_step;  ///< 0-based 2 Hz index: 5, 9, 15.
  double seconds;       ///< 3, 5, 8.
  double lateral_threshold_m;
  double longitudinal_threshold_m;
  int future_index() const { return future_index_of(prediction_step); }  ///< 0-based 10 Hz future index: 29, 49, 79.
};
inline constexpr std::array<Horizon, 3> kHorizons = {Horizon{5, 3.0, 1.0, 2.0}, Horizon{9, 5.0, 1.8, 3.6},
                                                     Horizon{15, 8.0, 3.0, 6.0}};

/// Ground-truth state at one 10 Hz step.
struct GtState {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  double heading_rad = 0.0;
  Eigen::Vector2d velocity_mps = Eigen::Vector2d::Zero();
  bool valid = false;
};

struct PredictedTrajectory {
  std::array<Eigen::Vector2d, kPredictionSteps> xy;  ///< Map frame, 0.5 s … 8.0 s.
  double score = 0.0;                                ///< Confidence, compared across objects for mAP.
};

/// One predicted object: its class, its current and future ground truth, and
/// the predictions in the order the predictor ranks them (only the first 6 count).
/// An object without predictions is scene context: never scored, but the
/// others' predictions overlap it.
struct ObjectPrediction {
  AgentClass agent_class = AgentClass::vehicle;
  GtState current;                       ///< At t (must be valid).
  std::array<GtState, kFutureSteps> future;        ///< t + 0.1 s … t + 8.0 s.
  std::vector<PredictedTrajectory> predictions;
  double length_m = 0.0, width_m = 0.0;  ///< Box of the object, for overlap.
  /// Objects with the same scene id (>= 0) were predicted at the same time in the
  /// same run; overlap is checked against the others' ground truth. -1: none.
  std::int64_t scene = -1;
};

enum class TrajectoryBucket : std::uint8_t {
  stationary, straight, straight_left, straight_right, left_u_turn, left_turn, right_u_turn, right_turn
};
inline constexpr int kBucketCount = 8;
const char* to_string(TrajectoryBucket bucket);

/// Which version of WOMD's trajectory classifier buckets mAP.
enum class BucketRules : std::uint8_t {
  womd2024,  ///< March 2024 onward (waymo-open-dataset 62b97ad): the default.
  mtr,       ///< 2021 to February 2024: what MTR's published numbers and the paper used.
};
/// "2024" or "mtr".
const char* to_string(BucketRules rules);
std::optional<BucketRules> bucket_rules_from_string(const std::string& name);

/// WOMD's classifier (ClassifyTrack): start = current state, end = last valid
/// future state. Returns false (no bucket) without a valid future state.
/// The two versions differ in their thresholds (stationary 3 / 5 m, straight
/// 2.5 / 5 m, U-turn dx < 0 / -5 m), in normalising the heading change (2024
/// only) and in the right-turn branch (the older needs a heading change below
/// -30 degrees as well as dy < 0).
bool classify_trajectory(const GtState& current, const std::array<GtState, kFutureSteps>& future, TrajectoryBucket& bucket,
                         BucketRules rules = BucketRules::womd2024);

/// 0.5 below 1.4 m/s, 1.0 above 11 m/s, linear in between.
double speed_scale(double speed_mps);

/// Lateral and longitudinal error of `predicted` against `gt` in the frame of
/// the ground-truth heading, each within its threshold times `scale`.
bool is_match(const Eigen::Vector2d& predicted, const GtState& gt, double lateral_threshold_m,
              double longitudinal_threshold_m, double scale);

/// One entry of a precision-recall curve.
struct PrEntry {
  double score;
  bool true_positive;
};
/// PASCAL VOC "all points" AP: entries sorted by score descending with false
/// positives first on ties, precision made monotone from the right.
double average_precision(std::vector<PrEntry> entries, std::size_t ground_truths);

/// Bins of [0, 1] the top mode's calibration is measured in.
inline constexpr int kCalibrationBins = 10;

/// One (class, horizon) cell.
struct MetricCell {
  double min_ade_m = 0, min_fde_m = 0, miss_rate = 0, map = 0, soft_map = 0, overlap_rate = 0;
  /// The top mode's calibration (METRICS.md): how often the highest-scored
  /// mode matches (WOMD's miss thresholds), its mean normalised score, and
  /// the expected calibration error of that score in kCalibrationBins bins.
  double top_mode_hit_rate = 0, top_mode_confidence = 0, top_mode_ece = 0;
  std::size_t ade_count = 0, fde_count = 0, mr_count = 0, overlap_count = 0;
  std::array<double, kBucketCount> bucket_ap{};       ///< NaN for empty buckets.
  std::array<std::size_t, kBucketCount> bucket_count{};
};

struct MotionMetrics {
  /// [class][horizon]
  std::array<std::array<MetricCell, 3>, 3> cells;
  /// Mean over the three horizons of a class (NaN where no horizon has data).
  MetricCell class_mean(AgentClass c) const;
};

/// Evaluates objects: minADE, minFDE, miss rate, mAP, soft mAP and overlap rate per class and
/// horizon. Each object's first 6 scores are normalised to sum to 1 (uniform when
/// they sum to 0), as MTR's evaluation does, before they are compared across objects.
/// With `subset`, only those objects are scored, but overlap is still checked
/// against every object of the same scene (a split by label must not hide the
/// agents its objects run into).
MotionMetrics evaluate_motion(const std::vector<ObjectPrediction>& objects, const std::vector<std::size_t>* subset = nullptr,
                              BucketRules rules = BucketRules::womd2024);

/// One object's mAP inputs per horizon: its trajectory bucket (none without a
/// bucket, predictions or ground truth at the horizon) and its entries in
/// score order, as evaluate_motion counts them (normalised scores; the first
/// matching mode a true positive).
struct ObjectMapEntries {
  std::array<std::optional<TrajectoryBucket>, 3> bucket;
  std::array<std::vector<PrEntry>, 3> entries;
};
ObjectMapEntries object_map_entries(const ObjectPrediction& object, BucketRules rules = BucketRules::womd2024);

/// mAP per class and horizon again under scene weights, without scoring
/// again: a bootstrap resample weights each scene by how often it was drawn.
/// The entries are sorted once; each call is one pass over them. Equals
/// evaluate_motion's mAP exactly when every weight is 1 (weight w acts as w
/// copies of the scene's objects).
class MapResampler {
 public:
  /// `scene_of[i]`: object i's scene, 0 ... scenes - 1.
  MapResampler(const std::vector<ObjectPrediction>& objects, const std::vector<std::uint32_t>& scene_of, BucketRules rules);
  /// [class][horizon]; NaN where no bucket has a ground truth of weight > 0.
  std::array<std::array<double, 3>, 3> map(const std::vector<double>& scene_weight) const;

 private:
  struct Entry {
    double score;
    std::uint32_t scene;
    bool true_positive;
  };
  struct Bucket {
    std::vector<Entry> entries;         ///< In average_precision's order.
    std::vector<std::uint32_t> truths;  ///< The scene of each ground truth.
  };
  std::array<std::array<std::array<Bucket, kBucketCount>, 3>, 3> buckets_;  ///< [class][horizon][bucket]
  /// AP of one bucket under the weights; NaN without ground truth.
  static double weighted_ap(const Bucket& bucket, const std::vector<double>& scene_weight);
};

}  // namespace intentloop
