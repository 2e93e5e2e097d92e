#pragma once
// The floor under `record`'s speed: libsumo stepping a scenario while
// subscribing every vehicle's and person's position, angle, speed and lane
// (what intentloop samples), the departures and teleport ends, and every
// traffic light's state (the dataset's signal states), and reading all
// results each step, or stepping alone; and the same reads by libsumo's
// getters, which record's libsumo session uses. Nothing of intentloop's own
// work is in it. Shared by bench_subscriptions and bench_record, so that
// record's ratio to the floor comes from one run.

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

/// Reads what record samples of every agent of `Domain` (libsumo::Vehicle or
/// libsumo::Person) by its getters; returns how many agents.
template <class Domain>
std::size_t read_by_getters() {
  const std::vector<std::string> ids = Domain::getIDList();
  // Calls into libsumo: the compiler cannot drop them, even unused.
  for (const std::string& id : ids) {
    static_cast<void>(Domain::getPosition(id));
    static_cast<void>(Domain::getAngle(id));
    static_cast<void>(Domain::getSpeed(id));
    static_cast<void>(Domain::getLaneID(id));
  }
  return ids.size();
}

/// Wall seconds to step `sumocfg` to `end_s` while reading the same
/// variables by libsumo's getters, as record's libsumo session does (in
/// process they are cheaper than subscriptions): the floor under record's
/// own work; `agent_steps` counts the agent states read.
inline double step_all_reading_by_getters(const std::string& sumocfg, double end_s, std::size_t& agent_steps) {
  const auto start = std::chrono::steady_clock::now();
  libsumo::Simulation::start({"sumo", "-c", sumocfg, "--no-step-log"});
  const std::vector<std::string> traffic_lights = libsumo::TrafficLight::getIDList();
  libsumo::Simulation::subscribe(std::vector<int>{libsumo::VAR_DEPARTED_VEHICLES_IDS, libsumo::VAR_DEPARTED_PERSONS_IDS,
                                                  libsumo::VAR_TELEPORT_ENDING_VEHICLES_IDS, libsumo::VAR_ARRIVED_VEHICLES_IDS,
                                                  libsumo::VAR_ARRIVED_PERSONS_IDS});
  agent_steps = 0;
  while (libsumo::Simulation::getMinExpectedNumber() > 0 && libsumo::Simulation::getTime() < end_s) {
    libsumo::Simulation::step();
    static_cast<void>(libsumo::Simulation::getSubscriptionResults());  // departures, teleports, arrivals, as record reads them
    agent_steps += read_by_getters<libsumo::Vehicle>() + read_by_getters<libsumo::Person>();
    for (const std::string& tl : traffic_lights) static_cast<void>(libsumo::TrafficLight::getRedYellowGreenState(tl));
  }
  libsumo::Simulation::close();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// step_all while another thread keeps the second core busy with
/// deflate-like work (passes over a 4 MiB buffer), as record's sampler thread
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
