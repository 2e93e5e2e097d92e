#pragma once
// The Predictor interface every predictor implements, and the baselines:
// constant velocity, constant turn rate and acceleration, and an
// intent-following kinematic predictor. The learned model is predictor/model/.

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "predictor/intents/intent_generator.hpp"
#include "predictor/map/lane_graph.hpp"
#include "common/time_base.hpp"

namespace intentloop {


/// What a predictor sees of an agent: its 1 s history in the map frame.
struct AgentHistory {
  std::string id;
  AgentClass agent_class = AgentClass::vehicle;
  VClass vclass = VClass::passenger;  ///< SUMO's class, for lane permissions.
  std::array<Eigen::Vector2d, kHistorySteps> xy{};
  std::array<double, kHistorySteps> heading_rad{};
  std::array<double, kHistorySteps> speed_mps{};
  std::array<bool, kHistorySteps> valid{};
  double length_m = 4.5, width_m = 1.8;

  /// The pose at t (index 10) as the intent generator takes it.
  AgentPose current_pose() const;
};

/// The state of one signalled connection at t.
struct SignalLinkState {
  LaneId from = kNoId, to = kNoId;  ///< Lanes of the predictor's lane graph.
  char state = 'O';                 ///< SUMO's letter: r, y, g, G, s, u, o, O.
};

/// One scene at time t: what every predictor is asked about. The lane graph is
/// the predictor's own, given at construction.
struct Scene {
  double time_s = 0.0;
  std::vector<AgentHistory> agents;   ///< Every agent present, targets or not.
  std::vector<std::size_t> targets;   ///< Indices into `agents` to predict.
  /// Whose surroundings a predictor that crops the scene around its targets
  /// sees (the MTR model): a superset of `targets`; empty, the targets. A
  /// caller that splits one scene's targets over predictors sets it to all of
  /// them, so that each target's answer does not depend on the split.
  std::vector<std::size_t> context;
  std::optional<std::size_t> ego;     ///< Index into `agents`, when there is an ego.
  std::vector<SignalLinkState> signals;
};

/// One predicted future at 10 Hz in the map frame, with its probability.
struct Trajectory {
  std::array<Eigen::Vector2d, kFutureSteps> xy{};
  double score = 1.0;
};

/// Tempers a target's mode probabilities: s^(1/T), renormalised (T > 1
/// flattens, T < 1 sharpens; the order of the modes is kept).
inline void temper_scores(std::vector<Trajectory>& modes, double temperature) {
  if (temperature == 1.0 || modes.empty()) return;
  double total = 0.0;
  for (Trajectory& m : modes) total += (m.score = std::pow(std::max(m.score, 0.0), 1.0 / temperature));
  for (Trajectory& m : modes) m.score = total > 0.0 ? m.score / total : 1.0 / static_cast<double>(modes.size());
}

/// A target's prediction.
struct TargetPrediction {
  std::size_t agent = 0;           ///< Index into Scene::agents.
  std::vector<Trajectory> modes;   ///< At most 6, best first; scores are probabilities that sum to 1.
  /// The intention points used, the mode used and its fallback, when the
  /// predictor uses intention points (agent frame).
  std::optional<Intents> intents;
};

class Predictor {
 public:
  virtual ~Predictor() = default;
  virtual std::string name() const = 0;
  /// Every target of the scene in one call, in Scene::targets order.
  virtual std::vector<TargetPrediction> predict(const Scene& scene) const = 0;
};

/// `agent` alone in a scene, as the only target.
TargetPrediction predict_alone(const Predictor& predictor, const AgentHistory& agent);

/// The velocity at t, held for 8 s. One mode.
std::unique_ptr<Predictor> make_constant_velocity();

/// Yaw rate and acceleration from the last 0.5 s of history, held for 8 s (speed
/// never negative). One mode.
std::unique_ptr<Predictor> make_ctra();

struct IntentKinematicParams {
  double nms_distance_m = 2.5;       ///< MTR's endpoint NMS.
  double max_accel_mps2 = 3.0;       ///< Speed profiles are clamped to these.
  double max_decel_mps2 = 5.0;
  double comfortable_lateral_mps2 = 3.0;  ///< Scale of the curvature penalty in the score.
  double comfortable_accel_mps2 = 1.5;    ///< Scale of the acceleration penalty in the score.
};

/// One trajectory per intention point: a quadratic Bézier path from the agent,
/// tangent to its heading, to the point, driven with the constant acceleration
/// that reaches it at 8 s (clamped). Scored by how gentle that is (acceleration
/// and curvature), then NMS at 2.5 m on endpoints down to 6.
/// `threads` > 1 splits a scene's targets over that many threads (same output).
std::unique_ptr<Predictor> make_intent_kinematic(const IntentGenerator& generator, IntentMode mode,
                                                 IntentKinematicParams params = {}, int threads = 1);

/// The names make_predictor knows: "cv, ctra, intent-kinematic", any path
/// to a trained MTR model (predictor/model/mtr.hpp), and py:FILE.py:CLASS, a
/// Python predictor (predictor/python/PYTHON.md).
inline constexpr const char* kPredictorNames = "cv, ctra, intent-kinematic";
/// Whether `name` is one of kPredictorNames (a built-in predictor, not a model path).
bool is_builtin_predictor(const std::string& name);
/// Throws std::invalid_argument unless make_predictor knows `name`.
void check_predictor_name(const std::string& name);
/// Throws std::invalid_argument when `mode` does not suit the named predictor:
/// an adaptive bundle runs only adaptive, a single trained model never.
void check_predictor_intents(const std::string& name, IntentMode mode);
/// A predictor by name; `generator` (and its lane graph) must outlive it.
/// IntentMode::adaptive: intent-kinematic as dynamic where a target follows
/// the road graph and mixed elsewhere (ConformityParams' default tolerance),
/// or an adaptive bundle's two models (predictor/adaptive/adaptive.hpp).
/// Throws std::invalid_argument naming the unknown name. `threads`: see
/// make_intent_kinematic (cv and ctra, a few microseconds per target, use one).
std::unique_ptr<Predictor> make_predictor(const std::string& name, const IntentGenerator& generator, IntentMode mode,
                                          int threads = 1);
/// Whether the named predictor queries intention points (and so has an intent mode).
bool uses_intention_points(const std::string& name);

}  // namespace intentloop
