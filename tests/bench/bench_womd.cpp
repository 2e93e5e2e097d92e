// WOMD in and out: `record` of a scenario (default grid_urban, 600 simulated
// s, seed 1), then `export womd` and `import womd` of that recording, in the
// same run, as a user runs them (whole processes). Prints wall and CPU time
// of each, scenes per second of export and import, and export against
// record (the bound: export takes no more than the recording did).
//
//   build/tests/bench/bench_womd [--scenario FILE] [--duration S] [--threads N]

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "bridge/sumo/process.hpp"

using namespace intentloop;

namespace {

struct Cost {
  double wall_s = 0, cpu_s = 0;
  std::string said;  // the command's stdout
};

double children_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

Cost cost_of(const std::vector<std::string>& argv) {
  const double cpu0 = children_cpu_s();
  const auto t = std::chrono::steady_clock::now();
  std::string said = run_process(argv).stdout_text;
  return {std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count(), children_cpu_s() - cpu0, said};
}

// "wrote DIR: N scenarios ..."
std::size_t scenes_in(const std::string& said) { return std::stoul(said.substr(said.find(": ") + 2)); }

}  // namespace

int main(int argc, char** argv) {
  std::string scenario = std::string(INTENTLOOP_SOURCE_DIR) + "/scenarios/grid_urban.yaml", duration = "600", threads = "2";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--scenario") == 0) scenario = argv[i + 1];
    else if (std::strcmp(argv[i], "--duration") == 0) duration = argv[i + 1];
    else if (std::strcmp(argv[i], "--threads") == 0) threads = argv[i + 1];
  }
  const auto dir = std::filesystem::temp_directory_path() / ("intentloop-bench-womd-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string data = (dir / "data.h5").string(), out = (dir / "womd").string(), back = (dir / "back.h5").string();
  const Cost record = cost_of({INTENTLOOP_CLI, "record", scenario, "--seeds", "1", "--duration", duration, "-q", "-o", data});
  const Cost exported = cost_of({INTENTLOOP_CLI, "export", "womd", data, "-o", out, "-q", "--threads", threads});
  std::vector<std::string> import = {INTENTLOOP_CLI, "import", "womd", "-o", back, "-q"};
  for (const auto& f : std::filesystem::directory_iterator(out)) {
    if (f.path().filename().string().starts_with("womd.tfrecord-")) import.push_back(f.path().string());
  }
  const Cost imported = cost_of(import);
  const std::size_t scenes = scenes_in(exported.said);
  std::uintmax_t bytes = 0;
  for (const auto& f : std::filesystem::directory_iterator(out)) bytes += f.file_size();
  std::printf("%s, %s s, seed 1: %zu scenes, %.0f MB of TFRecords\n", scenario.c_str(), duration.c_str(), scenes, static_cast<double>(bytes) / 1e6);
  std::printf("  record     %7.2f s wall %7.2f s CPU\n", record.wall_s, record.cpu_s);
  std::printf("  export     %7.2f s wall %7.2f s CPU  %6.1f scenes/s (wall)  export/record: %.2fx wall, %.2fx CPU (bound: <= 1)\n",
              exported.wall_s, exported.cpu_s, static_cast<double>(scenes) / exported.wall_s, exported.wall_s / record.wall_s, exported.cpu_s / record.cpu_s);
  std::printf("  import     %7.2f s wall %7.2f s CPU  %6.1f scenes/s (wall)\n", imported.wall_s, imported.cpu_s, static_cast<double>(scenes) / imported.wall_s);
  std::filesystem::remove_all(dir);
  return 0;
}
