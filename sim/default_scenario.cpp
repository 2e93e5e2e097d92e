#include "sim/default_scenario.hpp"

#include "bridge/process.hpp"
#include "predictor/atomic_file.hpp"

namespace intentloop {

std::filesystem::path default_scenario_net(const std::filesystem::path& cache_dir) {
  const std::filesystem::path net = cache_dir / "default_grid.net.xml";
  if (std::filesystem::exists(net)) return net;
  write_atomically(net, [](const std::filesystem::path& tmp) {
    run_process({"netgenerate", "--grid", "--grid.number", "4", "--grid.length", "120", "--default.lanenumber", "2",
                 "--default-junction-type", "traffic_light", "--sidewalks.guess", "--crossings.guess",
                 "--bikelanes.guess", "--no-turnarounds", "--seed", "1", "--output-file", tmp.string()},
                {.environment = {{"SUMO_HOME", sumo_home().string()}}});
  });
  return net;
}

}  // namespace intentloop
