// intentloop demo: the quick start's main job on the built-in default scenario
// (scenarios/grid_small.yaml): compile it, record it in SUMO, and show the
// static, dynamic and mixed intention points of a recorded vehicle with its
// ground-truth future.

#include <cstdio>
#include <memory>

#include "bridge/dataset.hpp"
#include "bridge/scoring.hpp"
#include "bridge/sumo_net.hpp"
#include "predictor/atomic_file.hpp"
#include "predictor/intent_generator.hpp"
#include "predictor/model/mtr.hpp"
#include "sim/cli/commands.hpp"
#include "sim/intents_view.hpp"
#include "sim/map_view.hpp"
#include "sim/record.hpp"

namespace intentloop::cli {
void register_demo_command(CLI::App& app) {
  struct DemoArgs {
    std::string scenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_small.yaml";
    std::string out_dir = "out/demo";
    std::string cache_dir = "build/cache";
    std::string model = std::string(INTENTLOOP_SOURCE_DIR) + "/results/models/mixed";
  };
  auto args = std::make_shared<DemoArgs>();
  CLI::App* demo = app.add_subcommand("demo", "Run the main job on the built-in default scenario (grid_small)");
  demo->add_option("--scenario", args->scenario, "Scenario file")->capture_default_str();
  demo->add_option("-o,--out", args->out_dir, "Output folder")->capture_default_str();
  demo->add_option("--cache", args->cache_dir, "Cache folder for compiled scenarios")->capture_default_str();
  demo->add_option("--model", args->model, "Trained model whose six modes the figures draw ('none': no predictions)")->capture_default_str();
  demo->callback([args] {
    const std::filesystem::path out(args->out_dir);
    const Scenario scenario = load_scenario(args->scenario);
    std::printf("[1/5] scenario %s: compiling the net and routes\n", scenario.name.c_str());
    const CompiledScenario compiled = build_scenario(scenario, scenario.seed, args->cache_dir);
    const SumoNet net = load_sumo_net(compiled.net_file);
    const nlohmann::json summary = lane_graph_summary(net.graph);
    write_file_atomically(out / "map_info.json", summary.dump(2) + "\n");
    std::printf("      %zu lanes, %zu nodes, %zu successor links\n", summary["lanes"].get<std::size_t>(),
                summary["nodes"].get<std::size_t>(), summary["successor_links"].get<std::size_t>());

    std::printf("[2/5] map figure\n");
    render_lane_graph(net.graph, out / "map.png");
    std::printf("      %s\n", (out / "map.png").c_str());

    std::printf("[3/5] recording %.0f s of SUMO at 10 Hz\n", scenario.duration_s);
    RecordOptions options;
    options.cache_dir = args->cache_dir;
    const auto dataset_path = out / (scenario.name + ".h5");
    const RecordStats stats = record_dataset(scenario, options, dataset_path);
    std::printf("      %s: %zu samples (vehicle %zu, cyclist %zu, pedestrian %zu)\n", dataset_path.c_str(), stats.samples,
                stats.samples_by_class[0], stats.samples_by_class[1], stats.samples_by_class[2]);

    std::printf("[4/5] static, dynamic and mixed intention points of a recorded vehicle\n");
    const Dataset ds = read_dataset(dataset_path);
    const IntentGenerator generator(net.graph, static_intents_of(""));
    std::unique_ptr<Predictor> model;
    if (args->model != "none" && is_model_path(args->model)) model = make_predictor(args->model, generator, IntentMode::mixed, 2);
    // The model's six modes for sample s, predicted in its scene (every sample of that time).
    auto predict_modes = [&](const Sample& s, nlohmann::json& record) {
      std::vector<const Sample*> members{&s};
      for (const Sample& o : ds.samples) {
        if (o.time_s == s.time_s && &o != &s) members.push_back(&o);
      }
      Scene scene = scene_of_samples(members);
      if (!ds.signals.empty()) scene.signals = signals_at(ds.signals.front(), scene.time_s, net.graph);
      scene.targets = {0};
      std::vector<std::vector<Eigen::Vector2d>> paths;
      const std::vector<TargetPrediction> predicted = model->predict(scene);
      for (const Trajectory& m : predicted.at(0).modes) {
        paths.emplace_back(m.xy.begin(), m.xy.end());
        record["model_mode_scores"].push_back(m.score);
      }
      return paths;
    };
    // The figure and JSON of one sample, if its vehicle gets dynamic points.
    auto show = [&](const Sample& s, const std::string& stem) {
      const StateRow& now = s.track.history.back();
      const auto end = ground_truth_endpoint(s);
      if (!end) return false;
      IntentFigure fig;
      fig.agent = {.position_m = {now.x_m, now.y_m}, .heading_rad = now.heading_rad, .speed_mps = now.speed_mps};
      fig.agent_length_m = now.length_m;
      fig.agent_width_m = now.width_m;
      fig.ground_truth = ground_truth_path(s);
      for (IntentMode m : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed}) fig.intents.push_back(generator.generate(fig.agent, m));
      if (fig.intents[1].mode_used != IntentMode::dynamic) return false;
      nlohmann::json modes;
      for (const Intents& in : fig.intents) {
        const Eigen::Vector2d local_end = to_agent_frame(fig.agent, *end);
        const double nearest = (in.points.colwise() - local_end).colwise().norm().minCoeff();
        modes[std::string(to_string(in.mode_requested))] = {{"mode_used", to_string(in.mode_used)},
                                                           {"nearest_point_to_endpoint_m", nearest}};
        std::printf("      %-8s nearest intention point to the ground-truth endpoint: %5.2f m\n",
                    std::string(to_string(in.mode_requested)).c_str(), nearest);
      }
      modes["agent"] = s.agent_id;
      modes["time_s"] = s.time_s;
      modes["violation"] = to_string(s.violation);
      modes["endpoint_road_graph_deviation_m"] = road_graph_deviation_m(net.graph, fig.intents[1].road_graph, *end);
      if (model) {
        fig.predictions = predict_modes(s, modes);
        std::printf("      the trained model's six modes (mixed points) drawn dark, scores in %s.json\n", stem.c_str());
      }
      render_intents(net.graph, fig, out / (stem + ".png"));
      write_file_atomically(out / (stem + ".json"), modes.dump(2) + "\n");
      std::printf("      %s (agent %s at t = %.1f s, %s)\n", (out / (stem + ".png")).c_str(), s.agent_id.c_str(), s.time_s,
                  std::string(to_string(s.violation)).c_str());
      return true;
    };
    // The first vehicle sample, well into the run, that moves on the map.
    bool shown = false;
    for (const Sample& s : ds.samples) {
      const StateRow& now = s.track.history.back();
      if (s.agent_class != AgentClass::vehicle || s.violation != ViolationType::none || s.time_s < scenario.warmup_s + 10.0 ||
          now.speed_mps < 5.0) {
        continue;
      }
      if ((shown = show(s, "intents"))) break;
    }
    if (!shown) throw std::runtime_error(dataset_path.string() + ": no moving, lane-associated vehicle sample to show");

    // The paper's point: a road graph has no anchor for an illegal manoeuvre.
    std::printf("[5/5] the same for a vehicle about to violate a rule (injected)\n");
    for (const auto& [type, n] : stats.violations_by_type) std::printf("      injected %s: %zu\n", type.c_str(), n);
    const Sample* pick = nullptr;
    for (ViolationType wanted : {ViolationType::illegal_uturn, ViolationType::offroad, ViolationType::lane_cut}) {
      for (const Sample& s : ds.samples) {
        if (s.violation == wanted && s.violation_start_s >= s.time_s && s.violation_start_s <= s.time_s + 2.0) {
          pick = &s;
          break;
        }
      }
      if (pick != nullptr && show(*pick, "intents_violation")) break;
      pick = nullptr;
    }
    if (pick == nullptr) std::printf("      no U-turn, off-road or lane-cut sample in this run\n");
  });
}

}  // namespace intentloop::cli
