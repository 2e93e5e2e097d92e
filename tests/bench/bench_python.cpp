// The per-scene cost of a Python predictor's call (issue 38's budget: 1 ms
// for 100 agents and 10 targets), beside the in-process cv on the same scene:
// a Python model that returns fixed arrays (so the time is the call: the
// scene's numpy arrays, the GIL, the answer's checks) and the numpy cv example.
//
//   build/tests/bench/bench_python [--scenes N]

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "predictor/predictor.hpp"
#include "predictor/python/python_plugin.hpp"

using namespace intentloop;

namespace {

Scene busy_scene(int agents, int targets) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> where(-50.0, 50.0), speed(0.0, 14.0), heading(-3.1, 3.1);
  Scene s;
  s.time_s = 12.0;
  for (int i = 0; i < agents; ++i) {
    AgentHistory a;
    a.id = "veh" + std::to_string(i);
    const Eigen::Vector2d at(where(rng), where(rng));
    const double h = heading(rng), v = speed(rng);
    for (int k = 0; k < kHistorySteps; ++k) {
      a.xy[static_cast<std::size_t>(k)] = at + (k - 10) * 0.1 * v * Eigen::Vector2d(std::cos(h), std::sin(h));
      a.heading_rad[static_cast<std::size_t>(k)] = h;
      a.speed_mps[static_cast<std::size_t>(k)] = v;
      a.valid[static_cast<std::size_t>(k)] = true;
    }
    s.agents.push_back(a);
  }
  for (int t = 0; t < targets; ++t) s.targets.push_back(static_cast<std::size_t>(t));
  return s;
}

// Best of `rounds` mean times per scene over `scenes` calls, in microseconds.
double per_scene_us(const Predictor& p, const Scene& scene, int scenes) {
  double best = 1e18;
  for (int round = 0; round < 5; ++round) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < scenes; ++i) (void)p.predict(scene);
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count() / scenes);
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  int scenes = 2000;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--scenes") == 0) scenes = std::stoi(argv[i + 1]);
  }
  const auto fixed = std::filesystem::temp_directory_path() / "intentloop_bench_fixed.py";
  std::ofstream(fixed) << "import numpy as np\nclass Fixed:\n    def __init__(self):\n        self.xy = np.zeros((10, 6, 80, 2))\n"
                          "        self.scores = np.full((10, 6), 1 / 6)\n    def predict(self, scene):\n        return self.xy, self.scores\n";
  const Scene scene = busy_scene(100, 10);
  const auto cv = make_constant_velocity();
  const auto call = python_plugin().make(fixed.string(), "Fixed", {});
  const auto numpy_cv = python_plugin().make(std::string(INTENTLOOP_SOURCE_DIR) + "/predictor/python/examples/constant_velocity.py", "ConstantVelocity", {});
  const double cv_us = per_scene_us(*cv, scene, scenes), call_us = per_scene_us(*call, scene, scenes);
  const double numpy_us = per_scene_us(*numpy_cv, scene, std::max(1, scenes / 20));
  std::printf("scene: 100 agents, 10 targets; best of 5 means over %d scenes\n", scenes);
  std::printf("in-process cv          %8.1f us/scene\n", cv_us);
  std::printf("Python call (fixed)    %8.1f us/scene  (budget 1000 us; %.1fx cv)\n", call_us, call_us / cv_us);
  std::printf("numpy cv example       %8.1f us/scene  (%.1fx cv)\n", numpy_us, numpy_us / cv_us);
  std::filesystem::remove(fixed);
}
