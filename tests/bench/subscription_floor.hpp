#pragma once
// The floor under `record`'s speed: libsumo stepping a scenario while
// subscribing every vehicle's and person's position, angle, speed and lane
// (what intentloop samples), and the departures and teleport ends, and
// reading all results each step, or stepping alone. Nothing of intentloop's
// own work is in it. Shared by
// bench_subscriptions and bench_record, so that record's ratio to the floor
// comes from one run.

#include <libsumo/libsumo.h>

#include <chrono>
#include <cstddef>
#include <string>
#include <vector>

namespace intentloop::bench {

/// Wall seconds to step `sumocfg` to `end_s` (or until the demand is done);
/// `agent_steps` counts the agent states read.
inline double step_all(const std::string& sumocfg, double end_s, bool subscribe, std::size_t& agent_steps) {
  const std::vector<int> vars = {libsumo::VAR_POSITION, libsumo::VAR_ANGLE, libsumo::VAR_SPEED, libsumo::VAR_LANE_ID};
  const auto start = std::chrono::steady_clock::now();
  libsumo::Simulation::start({"sumo", "-c", sumocfg, "--no-step-log"});
  if (subscribe) {
    libsumo::Simulation::subscribe(std::vector<int>{libsumo::VAR_DEPARTED_VEHICLES_IDS, libsumo::VAR_DEPARTED_PERSONS_IDS,
                                                    libsumo::VAR_TELEPORT_ENDING_VEHICLES_IDS});
  }
  agent_steps = 0;
  while (libsumo::Simulation::getMinExpectedNumber() > 0 && libsumo::Simulation::getTime() < end_s) {
    libsumo::Simulation::step();
    if (!subscribe) continue;
    const auto sim = libsumo::Simulation::getSubscriptionResults();
    for (const auto& id : static_cast<const libsumo::TraCIStringList&>(*sim.at(libsumo::VAR_DEPARTED_VEHICLES_IDS)).value) {
      libsumo::Vehicle::subscribe(id, vars);
    }
    for (const auto& id : static_cast<const libsumo::TraCIStringList&>(*sim.at(libsumo::VAR_DEPARTED_PERSONS_IDS)).value) {
      libsumo::Person::subscribe(id, vars);
    }
    agent_steps += libsumo::Vehicle::getAllSubscriptionResults().size() + libsumo::Person::getAllSubscriptionResults().size();
  }
  libsumo::Simulation::close();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace intentloop::bench
