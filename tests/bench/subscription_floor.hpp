#pragma once
// The floor under `record`'s speed: libsumo stepping a scenario while
// subscribing every vehicle's and person's position, angle, speed and lane
// (what intentloop samples), the departures and teleport ends, and every
// traffic light's state (the dataset's signal states), and reading all
// results each step, or stepping alone. Nothing of intentloop's
// own work is in it. Shared by
// bench_subscriptions and bench_record, so that record's ratio to the floor
// comes from one run.

#include <libsumo/libsumo.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <thread>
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
    for (const std::string& tl : libsumo::TrafficLight::getIDList()) {
      libsumo::TrafficLight::subscribe(tl, std::vector<int>{libsumo::TL_RED_YELLOW_GREEN_STATE});
    }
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
    static_cast<void>(libsumo::TrafficLight::getAllSubscriptionResults());  // read as record reads them
  }
  libsumo::Simulation::close();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// step_all while another thread keeps the second core busy with
/// deflate-like work (passes over a 4 MiB buffer), as record's writer thread
/// does: what that costs the simulation on this machine.
inline double step_all_beside_a_busy_core(const std::string& sumocfg, double end_s, std::size_t& agent_steps) {
  std::atomic<bool> done{false};
  std::thread busy([&] {
    std::vector<std::uint32_t> buffer(1u << 20, 1u);
    std::uint32_t sum = 0;
    while (!done.load(std::memory_order_relaxed)) {
      for (std::uint32_t& v : buffer) sum = v = v * 2654435761u + sum;
    }
    static_cast<void>(sum);
  });
  const double s = step_all(sumocfg, end_s, true, agent_steps);
  done = true;
  busy.join();
  return s;
}

}  // namespace intentloop::bench
