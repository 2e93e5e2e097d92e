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

// The node's state between the listener thread (scenes) and the serving loop
// (maps). Scenes are answered on Cyclone's receive thread (no wake-up between
// the sample and the predictor); maps are taken by the loop. A scene that
// comes before its run's map waits for it. The mutex hands the model over.
class Node {
 public:
  explicit Node(const PredictorNodeOptions& options)
      : o_(options),
        participant_(options.domain),
        maps_(participant_, intentloop_msg_LaneMap_desc, kMapTopic, Durability::transient_local),
        scenes_(participant_, intentloop_msg_Scene_desc, kSceneTopic, Durability::volatile_),
        answers_(participant_, intentloop_msg_Predictions_desc, kPredictionsTopic, Durability::volatile_) {}

  PredictorNodeStats serve(const std::atomic<bool>& stop) {
    if (o_.log != nullptr) {
      std::fprintf(o_.log, "predictor %s: serving on DDS domain %u\n", o_.predictor.c_str(), o_.domain.domain_id);
      std::fflush(o_.log);
    }
    scenes_.listen([this](const intentloop_msg_Scene& m) { on_scene(m); });
    // Stops the listener before the state it uses goes, however this returns.
    struct StopListening {
      Endpoint& reader;
      ~StopListening() { reader.stop_listening(); }
    } stop_listening{scenes_};
    while (!stop.load()) {
      maps_.take(100ms, [this](const intentloop_msg_LaneMap& m) { on_map(m); });
      std::lock_guard lock(mutex_);
      if (failure_) std::rethrow_exception(failure_);
    }
    scenes_.stop_listening();
    log("stopped after " + std::to_string(stats_.scenes) + " scenes (" + std::to_string(stats_.rejected) + " rejected)");
    return stats_;
  }

 private:
  void log(const std::string& line) {
    if (o_.log == nullptr) return;
    std::fprintf(o_.log, "predictor %s: %s\n", o_.predictor.c_str(), line.c_str());
    std::fflush(o_.log);
  }

  void on_scene(const intentloop_msg_Scene& m) {
    const auto t0 = std::chrono::steady_clock::now();
    std::lock_guard lock(mutex_);
    if (failure_) return;
    try {
      ReceivedScene scene = scene_from(m);
      if (model_ && model_->map.run_id == scene.run_id) answer(std::move(scene), t0);
      else waiting_ = std::move(scene);
    } catch (const MessageError& e) {
      ++stats_.rejected;
      log(std::string("rejected a scene: ") + e.what());
    }
  }

  // A new map (a new run) replaces the model.
  void on_map(const intentloop_msg_LaneMap& m) {
    std::unique_ptr<MapModel> next;
    std::string error;
    try {
      next = model_of(map_content_from(m), o_);
    } catch (const std::exception& e) {
      error = e.what();
    }
    std::lock_guard lock(mutex_);
    if (!next) {
      ++stats_.rejected;
      log("rejected a map: " + error);
      return;
    }
    model_ = std::move(next);
    ++stats_.maps;
    log("map of run '" + model_->map.run_id + "': " + std::to_string(model_->graph->lanes().size()) + " lanes");
    if (waiting_ && waiting_->run_id == model_->map.run_id) answer(*std::exchange(waiting_, std::nullopt), std::chrono::steady_clock::now());
  }

  // Under the mutex.
  void answer(ReceivedScene scene, std::chrono::steady_clock::time_point t0) {
    try {
      attach_signals(scene, model_->map);
      const std::vector<TargetPrediction> predictions = model_->predictor->predict(scene.scene);
      const double compute_s = seconds_since(t0);
      answers_.write(PredictionsMessage(predictions, scene.run_id, scene.step, o_.predictor, compute_s).get());
      ++stats_.scenes;
      latencies_.add(seconds_since(t0));
      latencies_.maybe_log(o_.log, o_.predictor);
    } catch (const MessageError& e) {
      ++stats_.rejected;
      log(std::string("rejected a scene: ") + e.what());
    } catch (...) {
      failure_ = std::current_exception();
    }
  }

  const PredictorNodeOptions& o_;
  Participant participant_;
  Reader<intentloop_msg_LaneMap> maps_;
  Reader<intentloop_msg_Scene> scenes_;
  Writer<intentloop_msg_Predictions> answers_;
  PredictorNodeStats stats_;
  std::unique_ptr<MapModel> model_;
  Latencies latencies_;
  std::mutex mutex_;
  std::exception_ptr failure_;
  std::optional<ReceivedScene> waiting_;
};

}  // namespace

PredictorNodeStats serve_predictions(const PredictorNodeOptions& options, const std::atomic<bool>& stop) {
  // Fails here, before any DDS traffic, on an unknown predictor.
  check_predictor_name(options.predictor);
  Node node(options);
  return node.serve(stop);
}

}  // namespace intentloop::dds
