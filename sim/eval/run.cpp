#include "sim/eval/run.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>

#include "bridge/data/dataset.hpp"
#include "bridge/dds/messages.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/data/sample_cutter.hpp"
#include "predictor/intents/static_intents.hpp"
#include "sim/traffic/corner_speed.hpp"
#include "sim/eval/eval.hpp"
#include "sim/eval/live_scoring.hpp"
#include "common/progress.hpp"
#include "sim/traffic/violations/injector.hpp"

extern char** environ;  // POSIX: the environment a spawned predictor inherits

namespace intentloop {
namespace {

using namespace std::chrono_literals;

// Asks a predictor about one tick's scene.
class TickPredictor {
 public:
  virtual ~TickPredictor() = default;
  virtual std::vector<TargetPrediction> predict(const Scene& scene, std::uint64_t step) = 0;
};

class InprocPredictor final : public TickPredictor {
 public:
  InprocPredictor(const LaneGraph& graph, const StaticIntents& statics, const RunOptions& o)
      : generator_(graph, statics), predictor_(make_predictor(o.predictor, generator_, o.intents, o.threads)) {}
  std::vector<TargetPrediction> predict(const Scene& scene, std::uint64_t) override { return predictor_->predict(scene); }

 private:
  IntentGenerator generator_;
  std::unique_ptr<Predictor> predictor_;
};

// `intentloop predictor serve` started for the run, stopped with it.
class SpawnedNode {
 public:
  SpawnedNode(const RunOptions& o) {
    std::vector<std::string> argv = {o.intentloop_binary.string(), "predictor", "serve", "--predictor", o.predictor, "--intents",
                                     std::string(to_string(o.intents)), "--domain", std::to_string(o.domain.domain_id), "--threads", std::to_string(o.threads),
                                     "--static", o.static_intents.empty() ? std::string("builtin") : o.static_intents.string()};
    if (!o.domain.config_file.empty()) argv.insert(argv.end(), {"--dds-config", o.domain.config_file.string()});
    if (!o.domain.security_dir.empty()) argv.insert(argv.end(), {"--dds-security", o.domain.security_dir.string()});
    if (o.domain.insecure) argv.push_back("--dds-insecure");
    std::vector<char*> args;
    for (std::string& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    if (posix_spawn(&pid_, args[0], nullptr, nullptr, args.data(), environ) != 0) {
      throw std::runtime_error("cannot start the predictor node " + argv[0]);
    }
  }
  ~SpawnedNode() {
    ::kill(pid_, SIGTERM);
    int status = 0;
    ::waitpid(pid_, &status, 0);
  }
  SpawnedNode(const SpawnedNode&) = delete;
  SpawnedNode& operator=(const SpawnedNode&) = delete;

 private:
  pid_t pid_ = -1;
};

class DdsPredictor final : public TickPredictor {
 public:
  DdsPredictor(const SumoNet& net, const std::string& run_id, const RunOptions& o)
      : options_(o), run_id_(run_id), map_(dds::map_content_of(net, run_id, "")), participant_(o.domain),
        maps_(participant_, intentloop_msg_LaneMap_desc, dds::kMapTopic, dds::Durability::transient_local),
        scenes_(participant_, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_),
        answers_(participant_, intentloop_msg_Predictions_desc, dds::kPredictionsTopic, dds::Durability::volatile_) {
    maps_.write(dds::LaneMapMessage(map_).get());
    if (o.spawn) node_ = std::make_unique<SpawnedNode>(o);
    // A node may take a while to start (loading a model): at least 15 s to appear.
    const auto wait = std::chrono::milliseconds(static_cast<long>(1000 * std::max(o.timeout_s, 15.0)));
    if (!scenes_.wait_for_match(wait) || !answers_.wait_for_match(wait)) {
      throw std::runtime_error("no predictor on DDS domain " + std::to_string(o.domain.domain_id) + " within " +
                               std::to_string(wait.count() / 1000) + " s (start `intentloop predictor serve`, or pass --spawn)");
    }
  }

  std::vector<TargetPrediction> predict(const Scene& scene, std::uint64_t step) override {
    // The scene's states in the map's link order (the first state of a link
    // wins; a link the scene does not name is off).
    std::map<std::pair<LaneId, LaneId>, char> state_of;
    for (const SignalLinkState& s : scene.signals) state_of.try_emplace({s.from, s.to}, s.state);
    std::string lights;
    for (const dds::SignalLinkSpec& link : map_.signal_links) {
      const auto it = state_of.find({link.from, link.to});
      lights += it == state_of.end() ? 'O' : it->second;
    }
    scenes_.write(dds::SceneMessage(scene, run_id_, step, lights).get());
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(options_.timeout_s);
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      std::optional<dds::ReceivedPredictions> got;
      if (left.count() > 0) answers_.take(left, [&](const intentloop_msg_Predictions& m) { got = dds::predictions_from(m, scene.agents.size()); });
      if (got && got->run_id == run_id_ && got->step == step) return std::move(got->targets);
      if (!got && std::chrono::steady_clock::now() >= deadline) {
        throw std::runtime_error("predictor '" + options_.predictor + "' did not answer tick " + std::to_string(step) + " (t = " +
                                 std::to_string(scene.time_s) + " s) within " + std::to_string(options_.timeout_s) + " s");
      }
    }
  }

 private:
  RunOptions options_;
  std::string run_id_;
  dds::MapContent map_;
  dds::Participant participant_;
  dds::Writer<intentloop_msg_LaneMap> maps_;
  dds::Writer<intentloop_msg_Scene> scenes_;
  dds::Reader<intentloop_msg_Predictions> answers_;
  std::unique_ptr<SpawnedNode> node_;
};

// The scene of one tick: every agent with a full history is a target; the
// others they see come along, with the signal states.
Scene scene_of_tick(const std::vector<Sample>& samples, const Frame& frame, const SumoNet& net) {
  std::vector<const Sample*> targets;
  for (const Sample& s : samples) targets.push_back(&s);
  Scene scene = scene_of_samples(targets);
  scene.time_s = frame.time_s;
  scene.signals = signal_link_states(net, frame);
  return scene;
}

}  // namespace

void run_live(const Scenario& scenario, std::uint64_t seed, const RunOptions& options, const std::filesystem::path& out_dir) {
  const double horizon_s = kFutureSteps * scenario.step_length_s;
  if (scenario.duration_s < scenario.warmup_s + horizon_s + options.tick_s) {
    throw std::invalid_argument(scenario.source.string() + ": a run of " + std::to_string(scenario.duration_s) +
                                " s has no tick with its 8 s future after the " + std::to_string(scenario.warmup_s) +
                                " s warm-up; run longer (--duration)");
  }
  const CompiledScenario compiled = build_scenario(scenario, seed, options.cache_dir);
  const SumoNet net = load_sumo_net(compiled.net_file);
  const StaticIntents statics = options.static_intents.empty() ? default_static_intents() : load_static_intents(options.static_intents);
  const std::string run_id = scenario.name + "-seed-" + std::to_string(seed);
  std::unique_ptr<TickPredictor> predictor;
  if (options.transport == Transport::inproc) predictor = std::make_unique<InprocPredictor>(net.graph, statics, options);
  else predictor = std::make_unique<DdsPredictor>(net, run_id, options);
  SampleCutter store({.step_length_s = scenario.step_length_s, .sample_every_s = options.tick_s, .warmup_s = scenario.warmup_s,
                    .end_s = scenario.duration_s, .seed = seed});
  std::unique_ptr<ViolationInjector> injector;
  if (scenario.violations.any()) injector = std::make_unique<ViolationInjector>(scenario.violations, net, seed, scenario.step_length_s);
  std::unique_ptr<SumoSession> session = open_session(compiled.sumocfg, options.session);
  LiveScorer scorer(net, injector.get());
  CornerSpeedGovernor corners(net.graph, {.max_lateral_accel_mps2 = scenario.corner_lateral_accel_mps2});
  const auto steps = static_cast<std::int64_t>(std::llround(scenario.duration_s / scenario.step_length_s));
  Progress progress("run " + scenario.name + " (" + options.predictor + ")", static_cast<double>(steps), options.progress);
  for (std::int64_t step = 1; step <= steps; ++step) {
    const Frame frame = session->step();
    if (injector) injector->act(frame, *session);
    corners.act(frame, *session, injector.get());
    store.push(frame);
    if (store.is_sample_step(frame.step)) {
      const std::vector<Sample> now = store.samples_at(frame.step);
      if (!now.empty()) {
        const std::int64_t tick = tick_index(frame.time_s);
        std::vector<TargetPrediction> answers;
        try {
          answers = predictor->predict(scene_of_tick(now, frame, net), static_cast<std::uint64_t>(frame.step));
        } catch (const std::exception& e) {  // the predictor names itself; the run is ours to name
          throw std::runtime_error(scenario.source.string() + " seed " + std::to_string(compiled.seed) + ": " + e.what());
        }
        for (TargetPrediction& p : answers) scorer.expect(tick, now.at(p.agent).agent_id, std::move(p));
      }
    }
    scorer.take(store.take_ready());
    progress.update(static_cast<double>(step), std::to_string(scorer.samples().size()) + " scored");
  }
  progress.finish(std::to_string(scorer.samples().size()) + " samples scored");
  std::filesystem::create_directories(out_dir);
  if (options.dump) {
    DatasetWriter writer(out_dir / "data.h5", {.step_length_s = scenario.step_length_s, .sample_every_s = options.tick_s});
    const std::uint16_t run = writer.add_run({scenario.name, compiled.hash, seed, compiled.net_file.string(),
                                              std::filesystem::absolute(scenario.source).string()});
    std::vector<Sample> batch;
    for (const Sample& s : scorer.samples()) {
      if (!batch.empty() && batch.back().time_s != s.time_s) writer.write(std::exchange(batch, {}), run);
      batch.push_back(s);
    }
    writer.write(batch, run);
    writer.commit();
    dump_predictions(out_dir / "predictions.h5", scorer.objects_with_context());
  }
  scorer.write({options.predictor, options.intents, scenario.source.string() + " seed " + std::to_string(seed), 0, BucketRules::womd2024,
                kBootstrapResamples},
               out_dir);
}

}  // namespace intentloop
