// intentloop demo: the quick start's main job on the built-in default scenario.

#include <cstdio>
#include <fstream>
#include <memory>

#include "bridge/sumo_net.hpp"
#include "predictor/atomic_file.hpp"
#include "sim/cli/commands.hpp"
#include "sim/default_scenario.hpp"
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
    std::printf("[1/3] default scenario network\n");
    const auto net_path = default_scenario_net(args->cache_dir);
    std::printf("      %s\n", net_path.c_str());
    std::printf("[2/3] lane graph\n");
    const SumoNet net = load_sumo_net(net_path);
    const nlohmann::json summary = lane_graph_summary(net.graph);
    write_file_atomically(out / "map_info.json", summary.dump(2) + "\n");
    std::printf("      %zu lanes, %zu nodes, %zu successor links -> %s\n", summary["lanes"].get<std::size_t>(),
                summary["nodes"].get<std::size_t>(), summary["successor_links"].get<std::size_t>(),
                (out / "map_info.json").c_str());
    std::printf("[3/3] map figure\n");
    render_lane_graph(net.graph, out / "map.png");
    std::printf("      %s\n", (out / "map.png").c_str());
  });
}

}  // namespace intentloop::cli
