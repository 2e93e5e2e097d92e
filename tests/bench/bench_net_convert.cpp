// Converting the Berlin net into a lane graph, against sumolib.net.readNet on the
// same file, in the same run: in process (load_sumo_net), and as a user runs it
// (`intentloop map info --json`, a whole process: start-up, conversion, output).
// Also the CLI's start-up alone (`intentloop --help`). Prints each and the ratios.
//
//   build/tests/bench/bench_net_convert [--net PATH] [google-benchmark flags]

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "bridge/sumo/process.hpp"
#include "bridge/sumo/sumo_net.hpp"

namespace {

std::string g_net;

void BM_LoadSumoNet(benchmark::State& state) {
  for (auto _ : state) {
    intentloop::SumoNet net = intentloop::load_sumo_net(g_net);
    benchmark::DoNotOptimize(net.graph.nodes().data());
  }
}
// Repetitions, and the best of them is compared: the 2-core VM is noisy, and the
// peer is also taken as its best run.
BENCHMARK(BM_LoadSumoNet)->Unit(benchmark::kMillisecond)->MinTime(0.5)->Repetitions(8);

// sumolib's readNet timed inside python (interpreter start-up excluded), best of 5.
double sumolib_seconds(const std::string& net) {
  const std::string code =
      "import os,sys,time\n"
      "sys.path.append(os.path.join(os.environ.get('SUMO_HOME','/usr/share/sumo'),'tools'))\n"
      "import sumolib\n"
      "best=1e9\n"
      "for _ in range(5):\n"
      "  t=time.perf_counter(); sumolib.net.readNet(sys.argv[1], withInternal=True); best=min(best,time.perf_counter()-t)\n"
      "print(best)\n";
  const auto r = intentloop::run_process({intentloop::system_python(), "-c", code, net});
  return std::stod(r.stdout_text);
}

// Best wall time of `argv` as a process, of `runs` runs.
double best_process_seconds(const std::vector<std::string>& argv, int runs) {
  double best = 1e9;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    intentloop::run_process(argv);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.run_type != Run::RT_Iteration) continue;
      const double s = run.GetAdjustedRealTime() / 1e3;  // ms -> s
      if (ours_s == 0 || s < ours_s) ours_s = s;
    }
  }
  double ours_s = 0;
};

}  // namespace

int main(int argc, char** argv) {
  g_net = (intentloop::sumo_home() / "tools/game/DRT/osm.net.xml").string();
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--net") == 0 && i + 1 < argc) {
      g_net = argv[++i];
      continue;
    }
    args.push_back(argv[i]);
  }
  int n = static_cast<int>(args.size());
  benchmark::Initialize(&n, args.data());
  std::printf("net: %s\n", g_net.c_str());
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  const double help_s = best_process_seconds({INTENTLOOP_CLI, "--help"}, 10);
  const double cli_s = best_process_seconds({INTENTLOOP_CLI, "map", "info", g_net, "--json"}, 10);
  const double peer_s = sumolib_seconds(g_net);
  std::printf("\nintentloop load_sumo_net, in process (best of 8) : %8.1f ms\n", reporter.ours_s * 1e3);
  std::printf("intentloop map info --json, a process (best of 10): %8.1f ms\n", cli_s * 1e3);
  std::printf("intentloop --help, a process (best of 10)         : %8.1f ms  (target <= 50 ms)\n", help_s * 1e3);
  std::printf("sumolib readNet (best of 5)                       : %8.1f ms\n", peer_s * 1e3);
  std::printf("ratio sumolib / load_sumo_net                     : %8.1fx  (target >= 20x)\n", peer_s / reporter.ours_s);
  std::printf("ratio sumolib / map info                          : %8.1fx  (target >= 20x)\n", peer_s / cli_s);
  return 0;
}
