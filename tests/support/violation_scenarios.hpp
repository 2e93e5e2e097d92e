#pragma once
// The scenario the violation tests drive: a 3x3 grid of 300 m blocks with
// traffic lights and the given `violations:` section.

#include <string>

namespace intentloop::test {

inline std::string scenario_text(const std::string& violations, double duration_s = 100.0, int lanes = 2) {
  return "name: violations\n"
         "network:\n"
         "  generate: grid\n"
         "  size: 3\n"
         "  block_length: 300\n"
         "  lanes: " + std::to_string(lanes) + "\n"
         "  junction_type: traffic_light\n"
         "  turnarounds: false\n"
         "demand:\n"
         "  vehicle: {period: 2.0}\n"
         "duration: " + std::to_string(duration_s) + "\n"
         "warmup: 5\n"
         "seed: 3\n" +
         (violations.empty() ? std::string() : "violations:\n" + violations);
}

}  // namespace intentloop::test
