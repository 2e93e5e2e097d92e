// intentloop demo: the quick start's main job on the built-in default scenario.

#include <cstdio>
#include <fstream>
#include <memory>

#include "bridge/sumo_net.hpp"
#include "predictor/atomic_file.hpp"
#include "sim/cli/commands.hpp"
#include "sim/default_scenario.hpp"
#include "predictor/intent_generator.hpp"
#include "sim/intents_view.hpp"
#include "sim/map_view.hpp"

namespace intentloop::cli {

void register_demo_command(CLI::App& app) {
  struct DemoArgs {
    std::string out_dir = "out/demo";
    std::string cache_dir = "build/cache";
  };
  auto args = std::make_shared<DemoArgs>();
  CLI::App* demo = app.add_subcommand("demo", "Run the main job on the built-in default scenario (a 4x4 grid)");
  demo->add_option("-o,--out", args->out_dir, "Output folder")->capture_default_str();
  demo->add_option("--cache", args->cache_dir, "Folder for generated networks")->capture_default_str();
  demo->callback([args] {
    const std::filesystem::path out(args->out_dir);
    std::printf("[1/4] default scenario network\n");
    const auto net_path = default_scenario_net(args->cache_dir);
    std::printf("      %s\n", net_path.c_str());
    std::printf("[2/4] lane graph\n");
    const SumoNet net = load_sumo_net(net_path);
    const nlohmann::json summary = lane_graph_summary(net.graph);
    write_file_atomically(out / "map_info.json", summary.dump(2) + "\n");
    std::printf("      %zu lanes, %zu nodes, %zu successor links -> %s\n", summary["lanes"].get<std::size_t>(),
                summary["nodes"].get<std::size_t>(), summary["successor_links"].get<std::size_t>(),
                (out / "map_info.json").c_str());
    std::printf("[3/4] map figure\n");
    render_lane_graph(net.graph, out / "map.png");
    std::printf("      %s\n", (out / "map.png").c_str());

    std::printf("[4/4] static, dynamic and mixed intention points of a vehicle approaching a junction\n");
    const LaneGraph& g = net.graph;
    const auto lane_id = g.find_lane("B1C1_2");
    if (!lane_id) throw std::runtime_error(net_path.string() + ": the default grid has no lane B1C1_2");
    const LaneNode& node = g.node(g.node_at(*lane_id, 30.0));
    IntentFigure fig;
    fig.agent = {.position_m = node.position, .heading_rad = node.heading_rad, .speed_mps = 10.0};
    const IntentGenerator generator(g, default_static_intents());
    nlohmann::json modes;
    for (IntentMode m : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed}) {
      fig.intents.push_back(generator.generate(fig.agent, m));
      const Intents& in = fig.intents.back();
      modes[std::string(to_string(m))] = {{"mode_used", to_string(in.mode_used)},
                                         {"road_graph_nodes", in.road_graph.nodes.size()},
                                         {"start_nodes", in.start_nodes.size()}};
      std::printf("      %-8s -> %-8s road graph %5zu nodes\n", std::string(to_string(m)).c_str(),
                  std::string(to_string(in.mode_used)).c_str(), in.road_graph.nodes.size());
    }
    render_intents(g, fig, out / "intents.png");
    write_file_atomically(out / "intents.json", modes.dump(2) + "\n");
    std::printf("      %s\n", (out / "intents.png").c_str());
  });
}

}  // namespace intentloop::cli
