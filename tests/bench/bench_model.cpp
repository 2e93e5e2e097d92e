// The MTR-style model's costs on this machine, in one run (default config):
// inference latency for one grid_urban scene with all its targets in one call
// (10, 50, 150, 280 targets; the targets within 50 m of one agent, and the 40
// nearest one, as the closed loop asks), intention points included; and
// training target-samples/s.
//
//   build/tests/bench/bench_model [--dataset grid_urban.h5] [--model DIR] [--threads N]
// Without --dataset it records 180 s of grid_urban; without --model it times
// freshly initialised weights of predictor/configs/default.yaml (same cost).

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

#include "common/allocator.hpp"
#include "predictor/model/mtr.hpp"
#include "sim/record/record.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/eval/train.hpp"

using namespace intentloop;
using Clock = std::chrono::steady_clock;

namespace {

double median_ms(const Predictor& p, const Scene& scene, int repeats) {
  std::vector<double> ms;
  for (int r = 0; r < repeats; ++r) {
    const auto t = Clock::now();
    const auto out = p.predict(scene);
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t).count());
    if (out.size() != scene.targets.size()) std::abort();
  }
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

Scene with_targets(const Scene& scene, std::size_t n) {
  Scene s = scene;
  s.targets.resize(std::min(n, s.targets.size()));
  return s;
}

// The targets within 50 m of the target that has the most of them.
Scene around_one_agent(const Scene& scene) {
  Scene best = scene;
  best.targets.clear();
  for (std::size_t c : scene.targets) {
    Scene s = scene;
    s.targets.clear();
    for (std::size_t t : scene.targets) {
      if ((scene.agents[t].xy.back() - scene.agents[c].xy.back()).norm() <= 50.0) s.targets.push_back(t);
    }
    if (s.targets.size() > best.targets.size()) best = s;
  }
  return best;
}

// The `n` targets nearest to the first one (itself included): a closed loop's ego and its surroundings.
Scene nearest_targets(const Scene& scene, std::size_t n) {
  Scene s = scene;
  const Eigen::Vector2d centre = scene.agents[scene.targets.front()].xy.back();
  std::stable_sort(s.targets.begin(), s.targets.end(), [&](std::size_t a, std::size_t b) {
    return (scene.agents[a].xy.back() - centre).squaredNorm() < (scene.agents[b].xy.back() - centre).squaredNorm();
  });
  s.targets.resize(std::min(n, s.targets.size()));
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  share_one_malloc_arena();  // as `intentloop train` does, before any thread starts
  std::string dataset, model_dir;
  int threads = 2;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--dataset") == 0) dataset = argv[i + 1];
    if (std::strcmp(argv[i], "--model") == 0) model_dir = argv[i + 1];
    if (std::strcmp(argv[i], "--threads") == 0) threads = std::atoi(argv[i + 1]);
  }
  const std::string source = INTENTLOOP_SOURCE_DIR;
  const auto tmp = std::filesystem::temp_directory_path() / ("intentloop-bench-model-" + std::to_string(::getpid()));
  std::filesystem::create_directories(tmp);
  if (dataset.empty()) {
    dataset = (tmp / "grid_urban.h5").string();
    RecordOptions o;
    o.progress = false;
    Scenario s = load_scenario(source + "/scenarios/grid_urban.yaml");
    s.duration_s = 180.0;
    record_dataset(s, o, dataset);
  }
  const MtrConfig config = load_mtr_config(source + "/predictor/configs/default.yaml");
  DatasetNets nets(load_static_intents(source + "/results/intents/static_64.json"));
  const std::vector<TrainingScene> scenes = training_scenes(dataset, nets);
  const MtrModel model = model_dir.empty() ? MtrModel(config, nets.statics(), IntentMode::mixed) : MtrModel::load(model_dir);
  const TrainingScene* busiest = &scenes.front();
  for (const TrainingScene& s : scenes) busiest = s.scene.targets.size() > busiest->scene.targets.size() ? &s : busiest;
  std::printf("bench_model: %s, %zu parameters, %d threads; scene at t = %.0f s with %zu targets, %zu agents\n",
              model_dir.empty() ? "fresh default-config weights" : model_dir.c_str(), model.parameter_count(), threads,
              busiest->scene.time_s, busiest->scene.targets.size(), busiest->scene.agents.size());
  std::printf("%-26s %8s %12s %12s %14s\n", "targets in one call", "targets", "static ms", "dynamic ms", "dynamic points ms");
  const auto stat = model.predictor(*busiest->generator, IntentMode::static_points, threads);
  const auto dyn = model.predictor(*busiest->generator, IntentMode::dynamic, threads);
  std::vector<std::pair<std::string, Scene>> cases;
  for (std::size_t n : {10, 50, 150, 280}) cases.emplace_back(std::to_string(n), with_targets(busiest->scene, n));
  cases.emplace_back("within 50 m of one agent", around_one_agent(busiest->scene));
  cases.emplace_back("40 nearest one agent", nearest_targets(busiest->scene, 40));
  for (const auto& [label, scene] : cases) {
    const double s_ms = median_ms(*stat, scene, 5), d_ms = median_ms(*dyn, scene, 5);
    const auto t = Clock::now();
    for (std::size_t a : scene.targets) busiest->generator->generate(scene.agents[a].current_pose(), IntentMode::dynamic);
    const double points_ms = std::chrono::duration<double, std::milli>(Clock::now() - t).count();
    std::printf("%-26s %8zu %12.1f %12.1f %14.1f\n", label.c_str(), scene.targets.size(), s_ms, d_ms, points_ms);
  }
  // Training throughput over 40 scenes, validation off; with the thread count,
  // one network on torch's threads against two replicas. Three epochs: the
  // first warms the allocator arenas and the helper thread up, so the rate is
  // the later epochs' steps (what a 45-minute run sees).
  struct TrainCase {
    int threads, replicas;
  };
  std::vector<TrainCase> train_cases = {{1, 1}};
  if (threads > 1) train_cases.insert(train_cases.end(), {{threads, 1}, {threads, 2}});
  for (const auto [t, replicas] : train_cases) {
    MtrConfig c = config;
    c.train.epochs = 3;
    std::vector<TrainingScene> part(scenes.begin(), scenes.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(40, scenes.size())));
    TrainOptions o;
    o.config = c;
    o.intents = IntentMode::static_points;
    o.out_dir = tmp / ("train_" + std::to_string(t) + "_" + std::to_string(replicas));
    o.threads = t;
    o.replicas = replicas;
    o.progress = false;
    const TrainSummary s = train_mtr(part, MtrModel(c, nets.statics(), IntentMode::static_points), o);
    const auto& rates = s.epoch_target_samples_per_s;
    double steady = 0.0;
    for (std::size_t e = 1; e < rates.size(); ++e) steady += rates[e] / static_cast<double>(rates.size() - 1);
    std::printf("training, %d thread%s, %d replica%s: %.0f target-samples/s after the first epoch (first %.0f; %d targets per step)\n", t,
                t == 1 ? "" : "s", replicas, replicas == 1 ? "" : "s", steady, rates.front(), c.train.targets_per_step);
  }
  std::filesystem::remove_all(tmp);
  return 0;
}
