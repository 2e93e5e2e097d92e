#include "sim/demo/demo.hpp"

#include <cstdio>
#include <memory>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "bridge/data/dataset.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "common/atomic_file.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "predictor/map/lane_graph_summary.hpp"
#include "predictor/model/mtr.hpp"
#include "sim/record/record.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/viz/intents_view.hpp"
#include "sim/viz/map_view.hpp"

namespace intentloop {
namespace {

// The recorded samples and what draws their intention points.
class IntentShow {
 public:
  IntentShow(const DemoOptions& o, const SumoNet& net, const Dataset& ds)
      : out_(o.out_dir), net_(net), ds_(ds), generator_(net.graph, load_static_intents(o.static_intents)) {
    if (o.model != "none" && is_model_path(o.model)) model_ = make_predictor(o.model, generator_, IntentMode::mixed, 2);
  }

  // The figure and JSON of one sample, if its vehicle gets dynamic points.
  bool show(const Sample& s, const std::string& stem) {
    const auto end = ground_truth_endpoint(s);
    if (!end) return false;
    IntentFigure fig = figure_of(s);
    if (fig.intents[1].mode_used != IntentMode::dynamic) return false;
    nlohmann::json modes = nearest_points(fig, *end);
    modes["agent"] = s.agent_id;
    modes["time_s"] = s.time_s;
    modes["violation"] = to_string(s.violation);
    modes["endpoint_road_graph_deviation_m"] = road_graph_deviation_m(net_.graph, fig.intents[1].road_graph, *end);
    if (model_) {
      fig.predictions = predict_modes(s, modes);
      std::printf("      the trained model's six modes (mixed points) drawn dark, scores in %s.json\n", stem.c_str());
    }
    render_intents(net_.graph, fig, out_ / (stem + ".png"));
    write_file_atomically(out_ / (stem + ".json"), modes.dump(2) + "\n");
    std::printf("      %s (agent %s at t = %.1f s, %s)\n", (out_ / (stem + ".png")).c_str(), s.agent_id.c_str(), s.time_s,
                std::string(to_string(s.violation)).c_str());
    return true;
  }

 private:
  IntentFigure figure_of(const Sample& s) const {
    const StateRow& now = s.past.states.back();
    IntentFigure fig;
    fig.agent = {.position_m = {now.x_m, now.y_m}, .heading_rad = now.heading_rad, .speed_mps = now.speed_mps};
    fig.agent_length_m = now.length_m;
    fig.agent_width_m = now.width_m;
    fig.ground_truth = ground_truth_path(s);
    for (IntentMode m : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed}) fig.intents.push_back(generator_.generate(fig.agent, m));
    return fig;
  }

  // How close each mode's nearest point comes to the ground-truth endpoint.
  static nlohmann::json nearest_points(const IntentFigure& fig, const Eigen::Vector2d& end) {
    nlohmann::json modes;
    for (const Intents& in : fig.intents) {
      const Eigen::Vector2d local_end = to_agent_frame(fig.agent, end);
      const double nearest = (in.points.colwise() - local_end).colwise().norm().minCoeff();
      modes[std::string(to_string(in.mode_requested))] = {{"mode_used", to_string(in.mode_used)}, {"nearest_point_to_endpoint_m", nearest}};
      std::printf("      %-8s nearest intention point to the ground-truth endpoint: %5.2f m\n",
                  std::string(to_string(in.mode_requested)).c_str(), nearest);
    }
    return modes;
  }

  // The model's six modes for sample s, predicted in its scene (every sample of that time).
  std::vector<std::vector<Eigen::Vector2d>> predict_modes(const Sample& s, nlohmann::json& record) const {
    std::vector<const Sample*> members{&s};
    for (const Sample& o : ds_.samples) {
      if (o.time_s == s.time_s && &o != &s) members.push_back(&o);
    }
    Scene scene = scene_of_samples(members);
    if (!ds_.signals.empty()) scene.signals = signals_at(ds_.signals.front(), scene.time_s, net_.graph);
    scene.targets = {0};
    std::vector<std::vector<Eigen::Vector2d>> paths;
    const std::vector<TargetPrediction> predicted = model_->predict(scene);
    for (const Trajectory& m : predicted.at(0).modes) {
      paths.emplace_back(m.xy.begin(), m.xy.end());
      record["model_mode_scores"].push_back(m.score);
    }
    return paths;
  }

  std::filesystem::path out_;
  const SumoNet& net_;
  const Dataset& ds_;
  IntentGenerator generator_;
  std::unique_ptr<Predictor> model_;
};

void write_map(const SumoNet& net, const std::filesystem::path& out) {
  const nlohmann::json summary = lane_graph_summary(net.graph);
  write_file_atomically(out / "map_info.json", summary.dump(2) + "\n");
  std::printf("      %zu lanes, %zu nodes, %zu successor links\n", summary["lanes"].get<std::size_t>(),
              summary["nodes"].get<std::size_t>(), summary["successor_links"].get<std::size_t>());
  std::printf("[2/5] map figure\n");
  render_lane_graph(net.graph, out / "map.png");
  std::printf("      %s\n", (out / "map.png").c_str());
}

// The first vehicle sample, well into the run, that moves on the map.
void show_a_legal_vehicle(IntentShow& shows, const Dataset& ds, const Scenario& scenario, const std::filesystem::path& dataset_path) {
  for (const Sample& s : ds.samples) {
    const StateRow& now = s.past.states.back();
    if (s.agent_class != AgentClass::vehicle || s.violation != ViolationType::none || s.time_s < scenario.warmup_s + 10.0 ||
        now.speed_mps < 5.0) {
      continue;
    }
    if (shows.show(s, "intents")) return;
  }
  throw std::runtime_error(dataset_path.string() + ": no moving, lane-associated vehicle sample to show");
}

// The paper's point: a road graph has no anchor for an illegal manoeuvre.
void show_a_violator(IntentShow& shows, const Dataset& ds) {
  for (ViolationType wanted : {ViolationType::illegal_uturn, ViolationType::offroad, ViolationType::lane_cut}) {
    for (const Sample& s : ds.samples) {
      if (s.violation == wanted && s.violation_start_s >= s.time_s && s.violation_start_s <= s.time_s + 2.0) {
        if (shows.show(s, "intents_violation")) return;
        break;
      }
    }
  }
  std::printf("      no U-turn, off-road or lane-cut sample in this run\n");
}

}  // namespace

void run_demo(const DemoOptions& options) {
  const std::filesystem::path& out = options.out_dir;
  const Scenario scenario = load_scenario(options.scenario);
  std::printf("[1/5] scenario %s: compiling the net and routes\n", scenario.name.c_str());
  const CompiledScenario compiled = build_scenario(scenario, scenario.seed, options.cache_dir);
  const SumoNet net = load_sumo_net(compiled.net_file);
  write_map(net, out);

  std::printf("[3/5] recording %.0f s of SUMO at 10 Hz\n", scenario.duration_s);
  RecordOptions record;
  record.cache_dir = options.cache_dir;
  const auto dataset_path = out / (scenario.name + ".h5");
  const RecordStats stats = record_dataset(scenario, record, dataset_path);
  std::printf("      %s: %zu samples (vehicle %zu, cyclist %zu, pedestrian %zu)\n", dataset_path.c_str(), stats.samples,
              stats.samples_by_class[0], stats.samples_by_class[1], stats.samples_by_class[2]);

  std::printf("[4/5] static, dynamic and mixed intention points of a recorded vehicle\n");
  const Dataset ds = read_dataset(dataset_path);
  IntentShow shows(options, net, ds);
  show_a_legal_vehicle(shows, ds, scenario, dataset_path);

  std::printf("[5/5] the same for a vehicle about to violate a rule (injected)\n");
  for (const auto& [type, n] : stats.violations_by_type) std::printf("      injected %s: %zu\n", type.c_str(), n);
  show_a_violator(shows, ds);
}

}  // namespace intentloop
