// intentloop map info | render (info: map_info_command.cpp, which the front runs too)

#include <cstdio>
#include <iostream>
#include <memory>

#include "bridge/sumo/sumo_net.hpp"
#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/viz/map_view.hpp"

namespace intentloop::cli {

void register_map_commands(CLI::App& app) {
  CLI::App* map = app.add_subcommand("map", describe("map"));
  map->require_subcommand(1);

  add_map_info_command(map);

  struct RenderArgs {
    std::string net;
    std::string output;
    int size_px = 1600;
  };
  auto render_args = std::make_shared<RenderArgs>();
  CLI::App* render = map->add_subcommand("render", "Draw the lane graph: lanes coloured by class, with direction");
  render->add_option("NET", render_args->net, "SUMO network (.net.xml)")->required();
  render->add_option("-o,--output", render_args->output, "Output figure (.png or .svg)")->required();
  render->add_option("--size-px", render_args->size_px, "Longer side of the figure in pixels")
      ->default_val(1600)->check(CLI::Range(200, 20000));
  render->callback([render_args] {
    const SumoNet net = load_sumo_net(render_args->net);
    render_lane_graph(net.graph, render_args->output, render_args->size_px);
    std::printf("wrote %s\n", render_args->output.c_str());
  });
}

}  // namespace intentloop::cli
