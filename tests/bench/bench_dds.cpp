// Round trip Scene -> Predictions through `intentloop predictor serve` (cv) in
// another process, against ddsperf's ping-pong with the Scene's payload size,
// in the same run, both on the loopback-only configuration.
//
//   build/tests/bench/bench_dds [--agents 100] [--targets 10] [--rounds 1000] [--domain 41]

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "bridge/dds/endpoint.hpp"
#include "bridge/dds/messages.hpp"
#include "bridge/process.hpp"
#include "predictor/intent_generator.hpp"
#include "predictor/predictor.hpp"
#include "predictor/static_intents.hpp"

using namespace intentloop;
using namespace std::chrono_literals;

extern char** environ;

namespace {

pid_t spawn(std::vector<std::string> argv) {
  std::vector<char*> args;
  for (std::string& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  pid_t pid = -1;
  if (posix_spawnp(&pid, args[0], nullptr, nullptr, args.data(), environ) != 0) throw std::runtime_error("cannot start " + argv[0]);
  return pid;
}

void stop(pid_t pid) {
  ::kill(pid, SIGTERM);
  int status = 0;
  ::waitpid(pid, &status, 0);
}

// A straight two-lane road: the node needs a map before it answers.
dds::MapContent straight_road() {
  dds::MapContent m;
  m.run_id = "bench";
  for (int i = 0; i < 2; ++i) {
    LaneSpec s;
    s.id = "e_" + std::to_string(i);
    s.edge_id = "e";
    s.index = i;
    s.shape = {{0.0, 3.2 * i}, {500.0, 3.2 * i}};
    s.length_m = 500.0;
    s.permitted = ClassSet::all();
    m.lanes.push_back(s);
  }
  return m;
}

Scene scene_of(int agents, int targets) {
  Scene s;
  s.time_s = 10.0;
  for (int i = 0; i < agents; ++i) {
    AgentHistory a;
    a.id = "veh" + std::to_string(i);
    for (std::size_t k = 0; k < kHistorySteps; ++k) {
      a.xy[k] = {5.0 * i + static_cast<double>(k), 1.6};
      a.speed_mps[k] = 10.0;
      a.valid[k] = true;
    }
    s.agents.push_back(a);
    if (i < targets) s.targets.push_back(static_cast<std::size_t>(i));
  }
  return s;
}

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
}

// ddsperf ping against ddsperf pong, `size` bytes: the median of its last report, in us.
double ddsperf_median_us(std::size_t size, std::uint32_t domain) {
  const std::string uri =
      "<Domain Id=\"" + std::to_string(domain) + "\"/><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
      "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer Address=\"127.0.0.1\"/></Peers></Discovery>";
  ::setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  const pid_t pong = spawn({"ddsperf", "-D", "8", "pong"});
  std::this_thread::sleep_for(300ms);
  const ProcessResult ping = run_process({"ddsperf", "-D", "5", "ping", "size", std::to_string(size)}, {.check = false});
  stop(pong);
  ::unsetenv("CYCLONEDDS_URI");
  double median = -1.0;
  const std::regex pattern(R"(size \d+ mean [0-9.]+us min [0-9.]+us 50% ([0-9.]+)us)");
  for (std::sregex_iterator it(ping.stdout_text.begin(), ping.stdout_text.end(), pattern), end; it != end; ++it) median = std::stod((*it)[1]);
  return median;
}

// The node's own work per scene, in this process (medians over 2,000 scenes, us).
struct NodeCosts {
  double convert_us, predict_us, answer_us;
};

NodeCosts node_costs(const dds::MapContent& map, const Scene& scene) {
  const LaneGraph graph = dds::lane_graph_of(map);
  const IntentGenerator generator(graph, default_static_intents());
  const std::unique_ptr<Predictor> cv = make_predictor("cv", generator, IntentMode::mixed);
  const dds::SceneMessage m(scene, "bench", 1, std::string());
  std::vector<double> convert, predict, answer;
  for (int i = 0; i < 2000; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const dds::ReceivedScene received = dds::scene_from(m.get(), map);
    const auto t1 = std::chrono::steady_clock::now();
    const std::vector<TargetPrediction> p = cv->predict(received.scene);
    const auto t2 = std::chrono::steady_clock::now();
    const dds::PredictionsMessage out(p, received.run_id, received.step, "cv", 0.0);
    const auto t3 = std::chrono::steady_clock::now();
    convert.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    predict.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count());
    answer.push_back(std::chrono::duration<double, std::micro>(t3 - t2).count());
  }
  return {percentile(convert, 0.5), percentile(predict, 0.5), percentile(answer, 0.5)};
}

}  // namespace

int main(int argc, char** argv) {
  int agents = 100, targets = 10, rounds = 1000;
  std::uint32_t domain = 41;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--agents") == 0) agents = std::stoi(argv[i + 1]);
    else if (std::strcmp(argv[i], "--targets") == 0) targets = std::stoi(argv[i + 1]);
    else if (std::strcmp(argv[i], "--rounds") == 0) rounds = std::stoi(argv[i + 1]);
    else if (std::strcmp(argv[i], "--domain") == 0) domain = static_cast<std::uint32_t>(std::stoul(argv[i + 1]));
  }
  const dds::MapContent map = straight_road();
  const Scene scene = scene_of(agents, targets);
  dds::Participant p({.domain_id = domain});
  dds::Writer<intentloop_msg_LaneMap> maps(p, intentloop_msg_LaneMap_desc, dds::kMapTopic, dds::Durability::transient_local);
  maps.write(dds::LaneMapMessage(map).get());
  dds::Writer<intentloop_msg_Scene> scenes(p, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_);
  dds::Reader<intentloop_msg_Predictions> answers(p, intentloop_msg_Predictions_desc, dds::kPredictionsTopic, dds::Durability::volatile_);
  const pid_t node = spawn({INTENTLOOP_CLI, "predictor", "serve", "--predictor", "cv", "--domain", std::to_string(domain)});
  if (!scenes.wait_for_match(20s) || !answers.wait_for_match(20s)) {
    stop(node);
    std::fprintf(stderr, "bench_dds: the predictor node did not match\n");
    return 1;
  }
  const NodeCosts costs = node_costs(map, scene);
  std::vector<double> rtt_us;
  std::size_t payload = 0;
  for (int r = -50; r < rounds; ++r) {
    const dds::SceneMessage m(scene, "bench", static_cast<std::uint64_t>(r + 100), std::string());
    if (r == 0) {
      const auto& msg = m.get();
      payload = msg.x_m._length * 8 * 4 + msg.valid._length + msg.agent_ids._length * 12 + msg.targets._length * 4;
    }
    const auto t0 = std::chrono::steady_clock::now();
    scenes.write(m.get());
    bool got = false;
    while (!got && answers.take(2000ms, [&](const intentloop_msg_Predictions& a) { got = a.step == static_cast<std::uint64_t>(r + 100); })) {
    }
    if (!got) {
      std::fprintf(stderr, "bench_dds: no answer to round %d\n", r);
      stop(node);
      return 1;
    }
    if (r >= 0) rtt_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  stop(node);
  const double peer = ddsperf_median_us(payload, domain + 1);
  const double ours = percentile(rtt_us, 0.5);
  std::printf("Scene (%d agents, %d targets, ~%zu B) -> Predictions via `predictor serve --predictor cv`, %d rounds\n", agents, targets,
              payload, rounds);
  std::printf("  ours    : median %.1f us, p90 %.1f us, p99 %.1f us\n", ours, percentile(rtt_us, 0.9), percentile(rtt_us, 0.99));
  std::printf("  ddsperf : ping-pong %zu B, median %.1f us\n", payload, peer);
  std::printf("  ratio   : %.2fx (target <= 1.5x)\n", ours / peer);
  std::printf("  node's work, in process (median): Scene -> scene %.1f us, cv predict %.1f us, Predictions message %.1f us\n",
              costs.convert_us, costs.predict_us, costs.answer_us);
  return 0;
}
