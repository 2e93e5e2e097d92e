#include <algorithm>
#include <cmath>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "predictor/predictor.hpp"
#include "predictor/adaptive/adaptive.hpp"
#include "common/parallel.hpp"
#include "predictor/model/mtr.hpp"
#include "predictor/python/python_plugin.hpp"

namespace intentloop {

AgentPose AgentHistory::current_pose() const {
  AgentPose pose;
  pose.position_m = xy[kHistorySteps - 1];
  pose.heading_rad = heading_rad[kHistorySteps - 1];
  pose.speed_mps = speed_mps[kHistorySteps - 1];
  pose.agent_class = agent_class;
  pose.vclass = vclass;
  return pose;
}

TargetPrediction predict_alone(const Predictor& predictor, const AgentHistory& agent) {
  Scene scene;
  scene.agents = {agent};
  scene.targets = {0};
  std::vector<TargetPrediction> out = predictor.predict(scene);
  return std::move(out.at(0));
}

namespace {

// The baselines see each target alone: no neighbours, no map beyond their
// intention points. They share the scene loop and the score normalisation.
class PerAgentPredictor : public Predictor {
 public:
  explicit PerAgentPredictor(int threads = 1) : threads_(std::max(1, threads)) {}

  std::vector<TargetPrediction> predict(const Scene& scene) const final {
    std::vector<TargetPrediction> out(scene.targets.size());
    auto predict_range = [&](std::size_t begin, std::size_t end) {
      for (std::size_t i = begin; i < end; ++i) {
        const std::size_t t = scene.targets[i];
        out[i] = predict_agent(scene.agents.at(t));
        out[i].agent = t;
        normalise_scores(out[i].modes);
      }
    };
    // Targets are independent: contiguous slices on threads give the same bytes as one thread.
    parallel_slices(out.size(), threads_, predict_range);
    return out;
  }

 protected:
  virtual TargetPrediction predict_agent(const AgentHistory& agent) const = 0;

 private:
  // Probabilities, as MTR gives: uniform when every score is zero.
  static void normalise_scores(std::vector<Trajectory>& modes) {
    double total = 0.0;
    for (const Trajectory& m : modes) total += m.score;
    for (Trajectory& m : modes) m.score = total > 0.0 ? m.score / total : 1.0 / static_cast<double>(modes.size());
  }

  int threads_;
};

// Integrates speed and yaw rate (with acceleration) forward from t.
Trajectory roll_out(const AgentHistory& a, double accel_mps2, double yaw_rate_rps) {
  Trajectory traj;
  Eigen::Vector2d p = a.xy[kHistorySteps - 1];
  double heading = a.heading_rad[kHistorySteps - 1];
  double v = a.speed_mps[kHistorySteps - 1];
  // Straight roll-outs take one cos/sin (the same values every step would give).
  const Eigen::Vector2d straight(std::cos(heading), std::sin(heading));
  for (int i = 0; i < kFutureSteps; ++i) {
    const double v_next = std::max(0.0, v + accel_mps2 * kStepLength_s);
    const double v_mid = 0.5 * (v + v_next);
    const double h_mid = heading + 0.5 * yaw_rate_rps * kStepLength_s;
    p += v_mid * kStepLength_s * (yaw_rate_rps == 0.0 ? straight : Eigen::Vector2d(std::cos(h_mid), std::sin(h_mid)));
    heading += yaw_rate_rps * kStepLength_s;
    v = v_next;
    traj.xy[static_cast<std::size_t>(i)] = p;
  }
  return traj;
}

class ConstantVelocity final : public PerAgentPredictor {
 public:
  std::string name() const override { return "cv"; }

 protected:
  TargetPrediction predict_agent(const AgentHistory& a) const override { return {0, {roll_out(a, 0.0, 0.0)}, std::nullopt}; }
};

class Ctra final : public PerAgentPredictor {
 public:
  std::string name() const override { return "ctra"; }

 protected:
  TargetPrediction predict_agent(const AgentHistory& a) const override {
    // Rates over the last 0.5 s (5 steps), where the history is valid.
    constexpr int kNow = kHistorySteps - 1, kBack = kHistorySteps - 6;
    double accel = 0.0, yaw_rate = 0.0;
    if (a.valid[kNow] && a.valid[kBack]) {
      const double dt = (kNow - kBack) * kStepLength_s;
      accel = (a.speed_mps[kNow] - a.speed_mps[kBack]) / dt;
      yaw_rate = angle_difference_rad(a.heading_rad[kNow], a.heading_rad[kBack]) / dt;
    }
    return {0, {roll_out(a, accel, yaw_rate)}, std::nullopt};
  }
};

class IntentKinematic final : public PerAgentPredictor {
 public:
  IntentKinematic(const IntentGenerator& generator, IntentMode mode, IntentKinematicParams params, int threads)
      : PerAgentPredictor(threads), generator_(generator), mode_(mode), params_(params) {}

  std::string name() const override { return "intent-kinematic"; }

 protected:
  TargetPrediction predict_agent(const AgentHistory& a) const override {
    const AgentPose pose = a.current_pose();
    Intents intents = generator_.generate(pose, mode_);
    std::vector<Candidate> candidates;
    candidates.reserve(static_cast<std::size_t>(intents.points.cols()));
    for (Eigen::Index i = 0; i < intents.points.cols(); ++i) {
      candidates.push_back(follow(pose, intents.points.col(i)));
    }
    // Best first, then NMS on endpoints: keep a candidate only if it is farther
    // than nms_distance_m from every kept one.
    std::vector<std::size_t> order(candidates.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t x, std::size_t y) { return candidates[x].traj.score > candidates[y].traj.score; });
    TargetPrediction result;
    std::vector<bool> kept(candidates.size(), false);
    std::vector<Eigen::Vector2d> kept_ends;
    for (std::size_t i : order) {
      const Candidate& c = candidates[i];
      const bool near = std::any_of(kept_ends.begin(), kept_ends.end(),
                                    [&](const Eigen::Vector2d& e) { return (e - c.end).norm() < params_.nms_distance_m; });
      if (near) continue;
      kept[i] = true;
      kept_ends.push_back(c.end);
      result.modes.push_back(c.traj);
      if (result.modes.size() == 6) break;
    }
    // Fewer than 6 survive NMS: fill with the best suppressed ones, as MTR does.
    for (std::size_t i : order) {
      if (result.modes.size() == 6) break;
      if (!kept[i]) result.modes.push_back(candidates[i].traj);
    }
    result.intents = std::move(intents);
    return result;
  }

 private:
  struct Candidate {
    Trajectory traj;
    Eigen::Vector2d end;
  };

  Candidate follow(const AgentPose& pose, const Eigen::Vector2d& goal_local) const {
    // Quadratic Bézier in the agent frame: start at the origin along +x, end at
    // the goal; the control point on the x axis keeps the start tangent.
    const double control = std::max(0.5 * goal_local.norm(), 0.1);
    const Eigen::Vector2d c(control, 0.0);
    constexpr int kSamples = 64;
    std::array<Eigen::Vector2d, kSamples + 1> path;
    std::array<double, kSamples + 1> arc{};
    for (int k = 0; k <= kSamples; ++k) {
      const double u = static_cast<double>(k) / kSamples;
      path[static_cast<std::size_t>(k)] = 2 * (1 - u) * u * c + u * u * goal_local;
      if (k > 0) arc[static_cast<std::size_t>(k)] = arc[static_cast<std::size_t>(k - 1)] +
                                                    (path[static_cast<std::size_t>(k)] - path[static_cast<std::size_t>(k - 1)]).norm();
    }
    const double length = arc.back();
    const double horizon = kFutureSteps * kStepLength_s;
    const double v0 = pose.speed_mps;
    const double accel = std::clamp(2.0 * (length - v0 * horizon) / (horizon * horizon), -params_.max_decel_mps2,
                                    params_.max_accel_mps2);
    // Curvature of the path, from the heading change over its length.
    double turn = 0.0;
    for (int k = 1; k < kSamples; ++k) {
      const Eigen::Vector2d d1 = path[static_cast<std::size_t>(k)] - path[static_cast<std::size_t>(k - 1)];
      const Eigen::Vector2d d2 = path[static_cast<std::size_t>(k + 1)] - path[static_cast<std::size_t>(k)];
      turn += std::abs(angle_difference_rad(std::atan2(d2.y(), d2.x()), std::atan2(d1.y(), d1.x())));
    }
    const double mean_speed = std::max(0.0, length / horizon);
    const double lateral = length > 1e-6 ? mean_speed * mean_speed * turn / length : 0.0;
    Candidate out;
    out.traj.score = std::exp(-0.5 * std::pow(accel / params_.comfortable_accel_mps2, 2) -
                              0.5 * std::pow(lateral / params_.comfortable_lateral_mps2, 2));
    double s = 0.0, v = v0;
    std::size_t k = 0;
    for (int i = 0; i < kFutureSteps; ++i) {
      const double v_next = std::max(0.0, v + accel * kStepLength_s);
      s = std::min(length, s + 0.5 * (v + v_next) * kStepLength_s);
      v = v_next;
      while (k + 1 < arc.size() && arc[k + 1] < s) ++k;
      const double seg = k + 1 < arc.size() ? arc[k + 1] - arc[k] : 0.0;
      const double t = seg > 0.0 ? (s - arc[k]) / seg : 0.0;
      const Eigen::Vector2d local = k + 1 < path.size() ? path[k] + t * (path[k + 1] - path[k]) : path.back();
      out.traj.xy[static_cast<std::size_t>(i)] = to_map_frame(pose, local);
    }
    out.end = out.traj.xy.back();
    return out;
  }

  const IntentGenerator& generator_;
  IntentMode mode_;
  IntentKinematicParams params_;
};

}  // namespace

std::unique_ptr<Predictor> make_constant_velocity() { return std::make_unique<ConstantVelocity>(); }
std::unique_ptr<Predictor> make_ctra() { return std::make_unique<Ctra>(); }
std::unique_ptr<Predictor> make_intent_kinematic(const IntentGenerator& generator, IntentMode mode,
                                                 IntentKinematicParams params, int threads) {
  return std::make_unique<IntentKinematic>(generator, mode, params, threads);
}

bool is_builtin_predictor(const std::string& name) { return name == "cv" || name == "ctra" || name == "intent-kinematic"; }

void check_predictor_name(const std::string& name) {
  if (const auto py = python_predictor_name(name)) {
    if (!std::filesystem::is_regular_file(py->file)) throw std::invalid_argument("predictor '" + name + "': no such Python file " + py->file);
    return;
  }
  if (!is_builtin_predictor(name) && !is_model_path(name) && !is_adaptive_bundle(name)) {
    throw std::invalid_argument("unknown predictor '" + name + "' (" + kPredictorNames + ", a trained model's folder or " +
                                kModelFileName + ", an adaptive bundle's folder, or py:FILE.py:CLASS)");
  }
}

void check_predictor_intents(const std::string& name, IntentMode mode) {
  if (is_adaptive_bundle(name) && mode != IntentMode::adaptive) {
    throw std::invalid_argument("predictor '" + name + "' is an adaptive bundle (" + kAdaptiveFileName + "): run it with --intents adaptive");
  }
  if (mode == IntentMode::adaptive && is_model_path(name) && !is_adaptive_bundle(name)) {
    throw std::invalid_argument("predictor '" + name + "': --intents adaptive needs two models, an adaptive bundle's folder (" +
                                kAdaptiveFileName + ", written by intentloop fit-adaptive), not one model");
  }
}

std::unique_ptr<Predictor> make_predictor(const std::string& name, const IntentGenerator& generator, IntentMode mode, int threads) {
  check_predictor_name(name);
  check_predictor_intents(name, mode);
  if (name == "cv") return make_constant_velocity();
  if (name == "ctra") return make_ctra();
  if (name == "intent-kinematic" && mode == IntentMode::adaptive) {
    return make_adaptive(make_intent_kinematic(generator, IntentMode::dynamic, {}, threads),
                         make_intent_kinematic(generator, IntentMode::mixed, {}, threads), generator, {});
  }
  if (name == "intent-kinematic") return make_intent_kinematic(generator, mode, {}, threads);
  if (const auto py = python_predictor_name(name)) return python_plugin().make(py->file, py->class_name, py->options);
  if (is_adaptive_bundle(name)) return make_adaptive_predictor(load_adaptive_bundle(name), generator, threads);
  return MtrModel::load(name).predictor(generator, mode, threads);
}

bool uses_intention_points(const std::string& name) {
  return name == "intent-kinematic" || is_model_path(name) || is_adaptive_bundle(name);
}

}  // namespace intentloop
