#include "bridge/dds/predictor_node.hpp"

#include <algorithm>
#include <chrono>
#include <exception>
#include <mutex>
#include <optional>
#include <utility>
#include <vector>

#include "bridge/dds/messages.hpp"

namespace intentloop::dds {
namespace {

using namespace std::chrono_literals;

// The predictor of one map: its lane graph, intent generator and predictor.
struct MapModel {
  MapContent map;
  std::unique_ptr<LaneGraph> graph;
  std::unique_ptr<IntentGenerator> generator;
  std::unique_ptr<Predictor> predictor;
};

std::unique_ptr<MapModel> model_of(MapContent map, const PredictorNodeOptions& options) {
  auto m = std::make_unique<MapModel>();
  m->map = std::move(map);
  m->graph = std::make_unique<LaneGraph>(lane_graph_of(m->map));
  m->generator = std::make_unique<IntentGenerator>(*m->graph, options.static_intents);
  m->predictor = make_predictor(options.predictor, *m->generator, options.intents, options.threads);
  return m;
}

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

class Latencies {
 public:
  void add(double s) { values_.push_back(s); }
  // Every 100 scenes: median and worst since the last line.
  void maybe_log(std::FILE* log, const std::string& predictor) {
    if (values_.size() < 100 || log == nullptr) return;
    std::sort(values_.begin(), values_.end());
    std::fprintf(log, "predictor %s: %zu scenes, latency median %.2f ms, max %.2f ms\n", predictor.c_str(), values_.size(),
                 1e3 * values_[values_.size() / 2], 1e3 * values_.back());
    std::fflush(log);
    values_.clear();
  }

 private:
  std::vector<double> values_;
};

}  // namespace

PredictorNodeStats serve_predictions(const PredictorNodeOptions& options, const std::atomic<bool>& stop) {
  // Fails here, before any DDS traffic, on an unknown predictor.
  check_predictor_name(options.predictor);
  Participant participant(options.domain);
  Reader<intentloop_msg_LaneMap> maps(participant, intentloop_msg_LaneMap_desc, kMapTopic, Durability::transient_local);
  Reader<intentloop_msg_Scene> scenes(participant, intentloop_msg_Scene_desc, kSceneTopic, Durability::volatile_);
  Writer<intentloop_msg_Predictions> answers(participant, intentloop_msg_Predictions_desc, kPredictionsTopic, Durability::volatile_);
  PredictorNodeStats stats;
  std::unique_ptr<MapModel> model;
  if (options.log != nullptr) {
    std::fprintf(options.log, "predictor %s: serving on DDS domain %u\n", options.predictor.c_str(), options.domain.domain_id);
    std::fflush(options.log);
  }
  Latencies latencies;
  auto log = [&](const std::string& line) {
    if (options.log == nullptr) return;
    std::fprintf(options.log, "predictor %s: %s\n", options.predictor.c_str(), line.c_str());
    std::fflush(options.log);
  };
  // Scenes are answered on Cyclone's receive thread (no wake-up between the
  // sample and the predictor); maps are taken here. A scene that comes before
  // its run's map waits for it. The mutex hands the model over.
  std::mutex model_mutex;
  std::exception_ptr failure;
  std::optional<ReceivedScene> waiting;
  auto answer = [&](ReceivedScene scene, std::chrono::steady_clock::time_point t0) {
    try {
      attach_signals(scene, model->map);
      const std::vector<TargetPrediction> predictions = model->predictor->predict(scene.scene);
      const double compute_s = seconds_since(t0);
      answers.write(PredictionsMessage(predictions, scene.run_id, scene.step, options.predictor, compute_s).get());
      ++stats.scenes;
      latencies.add(seconds_since(t0));
      latencies.maybe_log(options.log, options.predictor);
    } catch (const MessageError& e) {
      ++stats.rejected;
      log(std::string("rejected a scene: ") + e.what());
    } catch (...) {
      failure = std::current_exception();
    }
  };
  scenes.listen([&](const intentloop_msg_Scene& m) {
    const auto t0 = std::chrono::steady_clock::now();
    std::lock_guard lock(model_mutex);
    if (failure) return;
    try {
      ReceivedScene scene = scene_from(m);
      if (model && model->map.run_id == scene.run_id) answer(std::move(scene), t0);
      else waiting = std::move(scene);
    } catch (const MessageError& e) {
      ++stats.rejected;
      log(std::string("rejected a scene: ") + e.what());
    }
  });
  // Stops the listener before the state it uses goes, however this returns.
  struct StopListening {
    Endpoint& reader;
    ~StopListening() { reader.stop_listening(); }
  } stop_listening{scenes};
  while (!stop.load()) {
    // A new map (a new run) replaces the model.
    maps.take(100ms, [&](const intentloop_msg_LaneMap& m) {
      std::unique_ptr<MapModel> next;
      std::string error;
      try {
        next = model_of(map_content_from(m), options);
      } catch (const std::exception& e) {
        error = e.what();
      }
      std::lock_guard lock(model_mutex);
      if (!next) {
        ++stats.rejected;
        log("rejected a map: " + error);
        return;
      }
      model = std::move(next);
      ++stats.maps;
      log("map of run '" + model->map.run_id + "': " + std::to_string(model->graph->lanes().size()) + " lanes");
      if (waiting && waiting->run_id == model->map.run_id) answer(*std::exchange(waiting, std::nullopt), std::chrono::steady_clock::now());
    });
    std::lock_guard lock(model_mutex);
    if (failure) std::rethrow_exception(failure);
  }
  scenes.stop_listening();
  log("stopped after " + std::to_string(stats.scenes) + " scenes (" + std::to_string(stats.rejected) + " rejected)");
  return stats;
}

}  // namespace intentloop::dds
