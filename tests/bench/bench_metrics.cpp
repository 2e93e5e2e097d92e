// WOMD metrics over 100k objects (6 modes each): objects per second.
//
//   build/tests/bench/bench_metrics [--objects N]

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "bridge/metrics/motion_metrics.hpp"

using namespace intentloop;

int main(int argc, char** argv) {
  std::size_t n = 100000;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--objects") == 0) n = std::stoul(argv[i + 1]);
  }
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> speed(0.0, 15.0), turn(-0.3, 0.3), noise(-3.0, 3.0), score(0.0, 1.0);
  std::vector<ObjectPrediction> objects(n);
  for (auto& o : objects) {
    o.agent_class = static_cast<AgentClass>(rng() % 3);
    const double v = speed(rng), w = turn(rng);
    o.current = {{0, 0}, 0.0, {v, 0}, true};
    double x = 0, y = 0, h = 0;
    for (int i = 0; i < 80; ++i) {
      h += w * 0.1;
      x += v * 0.1 * std::cos(h);
      y += v * 0.1 * std::sin(h);
      o.future[static_cast<std::size_t>(i)] = {{x, y}, h, {v * std::cos(h), v * std::sin(h)}, rng() % 50 != 0};
    }
    for (int m = 0; m < 6; ++m) {
      PredictedTrajectory p;
      const Eigen::Vector2d off(noise(rng), noise(rng));
      for (int s = 0; s < kPredictionSteps; ++s) p.xy[static_cast<std::size_t>(s)] = o.future[static_cast<std::size_t>(5 * s + 4)].xy + off * (s + 1) / 16.0;
      p.score = score(rng);
      o.predictions.push_back(p);
    }
  }
  double best = 1e9;
  MotionMetrics m;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t = std::chrono::steady_clock::now();
    m = evaluate_motion(objects);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count());
  }
  std::printf("%zu objects x 6 modes: %.3f s (best of 3), %.0f objects/s; vehicle minFDE@8s %.3f m, mAP %.3f\n", n, best,
              static_cast<double>(n) / best, m.cells[0][2].min_fde_m, m.cells[0][2].map);
  return 0;
}
