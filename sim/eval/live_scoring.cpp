#include "sim/eval/live_scoring.hpp"

#include <cmath>

namespace intentloop {

void LiveScorer::expect(std::int64_t tick, const std::string& agent, TargetPrediction prediction) {
  if (prediction.intents) prediction.intents->road_graph = {};  // the points and the mode are what is kept
  pending_.insert_or_assign({tick, agent}, std::move(prediction));
}

void LiveScorer::take(std::vector<Sample> all_ready) {
  // Only what a prediction waits for is labelled: the labels cost road-graph expansions.
  std::vector<Sample> ready;
  for (Sample& s : all_ready) {
    if (pending_.contains({tick_index(s.time_s), s.agent_id})) ready.push_back(std::move(s));
  }
  if (ready.empty()) return;
  for (Sample& s : ready) {
    if (!injector_) continue;
    const ViolationLabel label = injector_->label(s.agent_id, s.time_s, kFutureSteps * kStepLength_s);
    s.violation = label.type;
    s.violation_phase = label.phase;
    s.violation_start_s = label.start_s;
  }
  deviations_.label(net_.graph, ready);
  for (Sample& s : ready) {
    const std::int64_t tick = tick_index(s.time_s);
    const auto it = pending_.find({tick, s.agent_id});  // there: filtered above
    const TargetPrediction& p = it->second;
    ObjectPrediction object = object_of(s, p);
    object.scene = tick;
    SampleScore score = score_object(object);
    score.index = samples_.size();
    score.agent_id = s.agent_id;
    score.time_s = s.time_s;
    score.violation = std::string(to_string(s.violation));
    score.deviation_m = s.deviation_m;
    if (p.intents) {
      score.mode_used = std::string(to_string(p.intents->mode_used));
      score.fallback = p.intents->mode_used == p.intents->mode_requested ? "none" : std::string(to_string(p.intents->fallback));
    }
    pending_.erase(it);
    objects_.push_back(std::move(object));
    scores_.push_back(std::move(score));
    samples_.push_back(std::move(s));
  }
}

std::vector<ObjectPrediction> LiveScorer::objects_with_context() const {
  std::vector<ObjectPrediction> objects = objects_;
  std::vector<const Sample*> samples;
  for (const Sample& s : samples_) samples.push_back(&s);
  append_scene_context(samples, [&](std::size_t i) { return tick_index(samples[i]->time_s); }, objects);
  return objects;
}

void LiveScorer::write(EvalHeader header, const std::filesystem::path& out_dir) const {
  header.samples = samples_.size();
  write_eval_outputs(header, objects_with_context(), scores_, out_dir);
}

}  // namespace intentloop
