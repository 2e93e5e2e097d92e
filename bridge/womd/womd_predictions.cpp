#include "bridge/womd/womd_predictions.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "bridge/data/dataset.hpp"
#include "bridge/womd/womd_export.hpp"
#include "common/read_file.hpp"
#include "womd.pb.h"

namespace intentloop::womd {
namespace {

namespace pb = waymo::open_dataset;

constexpr int k2HzPoints = 16, kStepsPer2Hz = 5;
constexpr std::size_t kMaxModes = 6;  // WOMD discards the rest

SubmittedMode read_mode(const pb::ScoredTrajectory& t, const std::string& where) {
  SubmittedMode m{{t.trajectory().center_x().begin(), t.trajectory().center_x().end()},
                  {t.trajectory().center_y().begin(), t.trajectory().center_y().end()}, t.confidence()};
  const std::size_t n = m.x.size();
  if (n != m.y.size() || (n != k2HzPoints && n != kFutureSteps)) {
    throw std::runtime_error(where + ": a trajectory has " + std::to_string(m.x.size()) + " center_x and " + std::to_string(m.y.size()) +
                             " center_y, not 16 (2 Hz) or 80 (10 Hz) of each");
  }
  const auto finite = [](float v) { return std::isfinite(v); };
  if (!std::all_of(m.x.begin(), m.x.end(), finite) || !std::all_of(m.y.begin(), m.y.end(), finite) || !std::isfinite(m.confidence)) {
    throw std::runtime_error(where + ": a trajectory or its confidence is not finite");
  }
  return m;
}

void read_file(const std::filesystem::path& file, Submission& out) {
  pb::MotionChallengeSubmission sub;
  const std::string bytes = read_file_bytes(file);
  if (!sub.ParseFromString(bytes) || !sub.GetReflection()->GetUnknownFields(sub).empty()) {
    throw std::runtime_error(file.string() + ": not a waymo.open_dataset.MotionChallengeSubmission");
  }
  if (sub.submission_type() == pb::MotionChallengeSubmission::INTERACTION_PREDICTION) {
    throw std::runtime_error(file.string() + ": an interaction (joint) submission; eval scores motion predictions");
  }
  for (const pb::ChallengeScenarioPredictions& s : sub.scenario_predictions()) {
    const std::string where = file.string() + ": scenario " + s.scenario_id();
    if (!s.has_single_predictions()) throw std::runtime_error(where + ": no single_predictions (joint predictions are not scored)");
    auto [scenario, fresh] = out.scenarios.try_emplace(s.scenario_id());
    if (!fresh) throw std::runtime_error(where + ": given twice");
    for (const pb::SingleObjectPrediction& p : s.single_predictions().predictions()) {
      const std::string at = where + ": object " + std::to_string(p.object_id());
      std::vector<SubmittedMode> modes;
      for (int k = 0; k < p.trajectories_size() && modes.size() < kMaxModes; ++k) modes.push_back(read_mode(p.trajectories(k), at));
      if (modes.empty()) throw std::runtime_error(at + ": no trajectories");
      if (!scenario->second.emplace(p.object_id(), std::move(modes)).second) throw std::runtime_error(at + ": given twice");
    }
  }
}

// 80 steps at 10 Hz: 2 Hz points joined linearly, from the position at t.
Trajectory to_trajectory(const SubmittedMode& m, const Eigen::Vector2d& now) {
  Trajectory t;
  if (m.x.size() == kFutureSteps) {
    for (int i = 0; i < kFutureSteps; ++i) t.xy[static_cast<std::size_t>(i)] = {m.x[static_cast<std::size_t>(i)], m.y[static_cast<std::size_t>(i)]};
    return t;
  }
  auto point = [&](int j) { return j == 0 ? now : Eigen::Vector2d(m.x[static_cast<std::size_t>(j - 1)], m.y[static_cast<std::size_t>(j - 1)]); };
  for (int n = 1; n <= kFutureSteps; ++n) {
    const int j = n / kStepsPer2Hz, r = n % kStepsPer2Hz;
    const double w = static_cast<double>(r) / kStepsPer2Hz;
    t.xy[static_cast<std::size_t>(n - 1)] = r == 0 ? point(j) : Eigen::Vector2d((1.0 - w) * point(j) + w * point(j + 1));
  }
  return t;
}

class SubmissionPredictor final : public Predictor {
 public:
  SubmissionPredictor(std::shared_ptr<const Submission> sub, DatasetRun run, ObjectIds ids)
      : sub_(std::move(sub)), run_(std::move(run)), ids_(std::move(ids)) {}
  std::string name() const override { return "predictions " + sub_->source; }

  std::vector<TargetPrediction> predict(const Scene& scene) const override {
    const std::string sid = scenario_id(run_, scene.time_s);
    const auto s = sub_->scenarios.find(sid);
    if (s == sub_->scenarios.end()) throw std::runtime_error(sub_->source + ": no predictions for scenario " + sid);
    std::vector<TargetPrediction> out;
    for (std::size_t target : scene.targets) {
      const AgentHistory& a = scene.agents.at(target);
      const int object = ids_.at(a.id);
      const auto p = s->second.find(object);
      if (p == s->second.end()) {
        throw std::runtime_error(sub_->source + ": scenario " + sid + ": no prediction for object " + std::to_string(object) + " (agent " + a.id + ")");
      }
      out.push_back(prediction(p->second, target, a.xy[kHistorySteps - 1]));
    }
    return out;
  }

 private:
  static TargetPrediction prediction(const std::vector<SubmittedMode>& modes, std::size_t agent, const Eigen::Vector2d& now) {
    std::vector<std::size_t> order(modes.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return modes[a].confidence > modes[b].confidence; });
    double total = 0;
    for (const SubmittedMode& m : modes) total += std::max(0.0F, m.confidence);
    TargetPrediction tp{agent, {}, std::nullopt};
    for (std::size_t k : order) {
      Trajectory t = to_trajectory(modes[k], now);
      t.score = total > 0 ? std::max(0.0F, modes[k].confidence) / total : 1.0 / static_cast<double>(modes.size());
      tp.modes.push_back(t);
    }
    return tp;
  }

  std::shared_ptr<const Submission> sub_;
  DatasetRun run_;
  ObjectIds ids_;
};

}  // namespace

Submission read_submission(const std::vector<std::filesystem::path>& files) {
  Submission out;
  for (const auto& f : files) {
    out.source += (out.source.empty() ? "" : ", ") + f.string();
    read_file(f, out);
  }
  return out;
}

std::unique_ptr<Predictor> make_submission_predictor(std::shared_ptr<const Submission> submission, const DatasetRun& run,
                                                     std::map<std::string, int> object_ids) {
  return std::make_unique<SubmissionPredictor>(std::move(submission), run, std::move(object_ids));
}

}  // namespace intentloop::womd
