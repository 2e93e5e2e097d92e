// intentloop map info: needs neither SUMO nor anything else heavy, so the
// front (front_main.cpp) runs it in its own process.

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "bridge/sumo/sumo_net.hpp"
#include "common/allocator.hpp"
#include "predictor/map/lane_graph_summary.hpp"
#include "sim/cli/commands.hpp"

namespace intentloop::cli {
namespace {

/// What `map info` grows the heap by at once, in huge pages: Berlin's lane
/// graph and the parsed net take about 40 MB.
constexpr std::size_t kMapInfoHeapBytes = 64u << 20;

// The answer is out: the process ends without freeing the net and its graph
// block by block (about a tenth of the command's CPU time on Berlin), as compilers do.
[[noreturn]] void exit_without_teardown() {
  std::cout.flush();
  std::fflush(stdout);
  std::_Exit(std::ferror(stdout) ? 1 : 0);
}

}  // namespace

void add_map_info_command(CLI::App* map) {
  struct InfoArgs {
    std::string net;
    bool json = false;
    double spacing_m = 1.0;
  };
  auto info_args = std::make_shared<InfoArgs>();
  CLI::App* info = map->add_subcommand("info", "Count lanes, nodes and links of a .net.xml");
  info->add_option("NET", info_args->net, "SUMO network (.net.xml)")->required();
  info->add_flag("--json", info_args->json, "Print JSON instead of a table");
  info->add_option("--node-spacing-m", info_args->spacing_m, "Maximum distance between lane nodes")
      ->default_val(1.0)->check(CLI::PositiveNumber);
  info->callback([info_args] {
    prefer_huge_pages(kMapInfoHeapBytes);
    const SumoNet net = load_sumo_net(info_args->net, {.max_node_spacing_m = info_args->spacing_m});
    const nlohmann::json s = lane_graph_summary(net.graph);
    if (info_args->json) {
      std::cout << s.dump(2) << '\n';
      exit_without_teardown();
    }
    std::printf("%s\n", info_args->net.c_str());
    std::printf("  lanes              %zu\n", s["lanes"].get<std::size_t>());
    for (const auto& [k, v] : s["lanes_by_function"].items()) std::printf("    %-16s %zu\n", k.c_str(), v.get<std::size_t>());
    std::printf("  lanes by class (a lane counts for each class it admits; vehicle = passenger cars)\n");
    for (const auto& [k, v] : s["lanes_by_class"].items()) std::printf("    %-18s %zu\n", k.c_str(), v.get<std::size_t>());
    std::printf("  lanes by vClass\n");
    for (const auto& [k, v] : s["lanes_by_vclass"].items()) std::printf("    %-18s %zu\n", k.c_str(), v.get<std::size_t>());
    std::printf("  nodes              %zu (at most %.2f m apart)\n", s["nodes"].get<std::size_t>(), info_args->spacing_m);
    std::printf("  successor links    %zu\n", s["successor_links"].get<std::size_t>());
    std::printf("  lane-change links  %zu\n", s["lane_change_links"].get<std::size_t>());
    std::printf("  opposite links     %zu\n", s["opposite_links"].get<std::size_t>());
    const auto& b = s["bbox"];
    std::printf("  bbox               [%.1f, %.1f] - [%.1f, %.1f] m\n", b["min_x_m"].get<double>(),
                b["min_y_m"].get<double>(), b["max_x_m"].get<double>(), b["max_y_m"].get<double>());
    exit_without_teardown();
  });
}

}  // namespace intentloop::cli
