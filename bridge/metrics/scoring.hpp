#pragma once
// Scoring predictions against recorded futures: conversions from dataset samples,
// per-sample numbers for the legality analysis, metrics split by violation label,
// and a dump of every prediction for outside checks.

#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "bridge/data/dataset.hpp"
#include "bridge/metrics/motion_metrics.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/data/sample_cutter.hpp"
#include "predictor/predictor.hpp"
#include "predictor/map/road_graph.hpp"

namespace intentloop {

/// The predictor's view of a sample's target (its 1 s history).
AgentHistory history_of(const Sample& sample);

/// A sample and a prediction as the metrics take them: ground truth from the
/// sample, the 10 Hz modes subsampled to the 2 Hz prediction steps.
ObjectPrediction object_of(const Sample& sample, const TargetPrediction& prediction);

/// A neighbour's view for a predictor: its history, as history_of gives a target's.
AgentHistory history_of(const Neighbour& neighbour);

/// Another agent of a sample's scene as the metrics take it: ground truth only,
/// no predictions, so it is never scored but predictions that run into it
/// count as overlaps.
ObjectPrediction context_object_of(const Neighbour& neighbour, std::int64_t scene);

/// The scene of samples cut at one time: their targets in order, then every
/// other agent they see, once each (no signal states).
Scene scene_of_samples(const std::vector<const Sample*>& samples);

/// A dataset's samples grouped by scene (run and time), each group in sample
/// order, the groups by their first sample; every `stride`-th group only.
std::vector<std::vector<std::size_t>> scene_groups(const Dataset& ds, int stride = 1);

/// The scene of one of those groups, with its run's signal states.
Scene scene_of_group(const Dataset& ds, const std::vector<std::size_t>& members, const LaneGraph& graph);

/// The state in `frame` of every signalled connection of the net, in the
/// net's connection order: a scene's signals.
std::vector<SignalLinkState> signal_link_states(const SumoNet& net, const Frame& frame);

/// The signal states of a run at `time_s` (a sample time of `signals`), on the
/// predictor's lane graph; empty at other times.
std::vector<SignalLinkState> signals_at(const DatasetSignals& signals, double time_s, const LaneGraph& graph);

/// Each sample's neighbours that are not targets of the same scene (too young
/// for a full history), appended as scene-context objects (context_object_of),
/// in sample order. `scene_of(i)` is sample i's scene id.
void append_scene_context(const std::vector<const Sample*>& samples, const std::function<std::int64_t(std::size_t)>& scene_of,
                          std::vector<ObjectPrediction>& objects);

/// The sample's ground-truth endpoint: its last valid future position.
std::optional<Eigen::Vector2d> ground_truth_endpoint(const Sample& sample);

/// The position at t + 8 s in the agent frame at t (origin at its centre, +x
/// along its heading, +y to its left), as MTR's static intention points are
/// fit; nullopt when the agent is gone before 8 s.
std::optional<Eigen::Vector2d> agent_frame_endpoint_8s(const Sample& sample);

/// The paper's deviation label: the distance of the sample's ground-truth
/// endpoint from the road graph expanded at its pose at t, for its vClass. NaN for cyclists,
/// pedestrians, a sample without a valid future, or a vehicle that no lane is
/// associated with (it would fall back to static points).
double ground_truth_deviation_m(const LaneGraph& graph, const Sample& sample);
/// The same, with `road_graph_of` giving the road graph of a set of start
/// nodes for a vClass, so that a cache can stand in for the expansion.
double ground_truth_deviation_m(const LaneGraph& graph, const Sample& sample,
                                const std::function<const RoadGraph&(const std::vector<NodeId>&, VClass)>& road_graph_of);

/// The deviation label of vehicle samples. A vehicle waiting in a queue is
/// associated with the same lane nodes second after second, so recent road
/// graphs are kept and reused: the expansion is most of the labelling's cost.
class DeviationLabeller {
 public:
  /// Sets every sample's deviation_m (NaN where ground_truth_deviation_m gives NaN).
  void label(const LaneGraph& graph, std::vector<Sample>& samples);

 private:
  static constexpr std::size_t kCapacity = 1024;  // road graphs of a few thousand nodes each
  using Key = std::pair<VClass, std::vector<NodeId>>;  // road graphs differ by the vClass's permissions
  const LaneGraph* graph_ = nullptr;
  std::map<Key, RoadGraph> cache_;
  std::deque<Key> order_;
};

/// The sample's valid future positions in order (map frame), for figures.
std::vector<Eigen::Vector2d> ground_truth_path(const Sample& sample);

struct SampleScore {
  std::size_t index = 0;
  std::string agent_id;
  AgentClass agent_class = AgentClass::vehicle;
  double time_s = 0;
  std::uint16_t run = 0;
  std::string violation = "none";
  double deviation_m = std::numeric_limits<double>::quiet_NaN();  ///< GT endpoint to the road graph (vehicles).
  std::string mode_used;     ///< Intent mode after fallback ("" without intents).
  std::string fallback;      ///< Fallback reason ("none" when not needed).
  std::array<double, 3> min_ade_m{}, min_fde_m{};  ///< Per horizon; NaN where not evaluable.
  std::array<int, 3> miss{};                       ///< 1 miss, 0 hit, -1 not evaluable.
};

/// minADE, minFDE and miss of one object, per horizon, as evaluate_motion counts them.
SampleScore score_object(const ObjectPrediction& object);

struct EvalTables {
  MotionMetrics overall;
  std::map<std::string, MotionMetrics> by_violation;  ///< "none" and each violation type present.
};

/// `scores[i]` labels `objects[i]`; objects past the scores are scene context.
EvalTables evaluate_split(const std::vector<ObjectPrediction>& objects, const std::vector<SampleScore>& scores,
                          BucketRules rules = BucketRules::womd2024);

/// predictions.h5: every object's 6 predictions at 2 Hz with scores, its
/// ground truth, box and scene, so that the metrics can be recomputed outside
/// (schema in bridge/metrics/METRICS.md). Written atomically.
void dump_predictions(const std::filesystem::path& path, const std::vector<ObjectPrediction>& objects);

}  // namespace intentloop
