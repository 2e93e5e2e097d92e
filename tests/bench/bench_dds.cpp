// Round trip Scene -> Predictions through `intentloop predictor serve` (cv) in
// another process, against ddsperf's ping-pong with the Scene's payload size,
// in the same run, both on the loopback-only configuration: with DDS Security
// (intentloop's default; ddsperf given the same plugins, CA and governance in
// its configuration), and without (--dds-insecure; plain ddsperf). Two
// clients: one answering from the Predictions listener (ddsperf's default
// ping), one waiting on a waitset as `intentloop run` does (against ddsperf's
// waitset ping).
//
//   build/tests/bench/bench_dds [--agents 100] [--targets 10] [--rounds 1000] [--domain 41]

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>
#include <spawn.h>
#include <sys/wait.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <optional>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "bridge/dds/endpoint.hpp"
#include "bridge/dds/security.hpp"
#include "bridge/dds/messages.hpp"
#include "bridge/sumo/process.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "predictor/predictor.hpp"
#include "predictor/intents/static_intents.hpp"

using namespace intentloop;
using namespace std::chrono_literals;

extern char** environ;

namespace {

// `quiet`: the child's stdout goes to /dev/null (ddsperf pong prints its stats).
pid_t spawn(std::vector<std::string> argv, bool quiet = false) {
  std::vector<char*> args;
  for (std::string& a : argv) args.push_back(a.data());
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (quiet) posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("cannot start " + argv[0]);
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

struct PeerRoundTrip {
  double median_us = -1.0;  // twice ddsperf's median latency
  double mean_us = -1.0;    // twice ddsperf's mean latency
  double counted_us = -1.0; // the report's second divided by its round-trip count
};

// ddsperf ping against ddsperf pong, `size` bytes, each side triggered by a
// listener or a waitset, from its last report. ddsperf prints half the round
// trip (its one-way estimate; ddsperf.c divides by 2), so the round trip is
// twice that; the count of trips in the report's second checks it.
PeerRoundTrip ddsperf_round_trip(std::size_t size, std::uint32_t domain, const std::string& ping_mode, const std::string& pong_mode,
                                 const std::optional<dds::SecurityFiles>& security) {
  const std::string uri =
      "<Domain Id=\"" + std::to_string(domain) + "\"/><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
      "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer Address=\"127.0.0.1\"/></Peers></Discovery>" +
      (security ? dds::security_config_xml(*security, dds::Identity::bridge) : std::string());
  ::setenv("CYCLONEDDS_URI", uri.c_str(), 1);
  const pid_t pong = spawn({"ddsperf", "-D", "8", "pong", pong_mode}, true);
  std::this_thread::sleep_for(300ms);
  const ProcessResult ping =
      run_process({"ddsperf", "-D", "5", "ping", "size", std::to_string(size), ping_mode}, {.check = false});
  stop(pong);
  ::unsetenv("CYCLONEDDS_URI");
  PeerRoundTrip trip;
  const std::regex pattern(R"(size \d+ mean ([0-9.]+)us min [0-9.]+us 50% ([0-9.]+)us .* cnt (\d+))");
  for (std::sregex_iterator it(ping.stdout_text.begin(), ping.stdout_text.end(), pattern), end; it != end; ++it) {
    trip.mean_us = 2.0 * std::stod((*it)[1]);
    trip.median_us = 2.0 * std::stod((*it)[2]);
    trip.counted_us = 1e6 / std::stod((*it)[3]);
  }
  return trip;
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

using SceneWriter = dds::Writer<intentloop_msg_Scene>;
using PredictionsReader = dds::Reader<intentloop_msg_Predictions>;

// Round trips with this thread waiting on a waitset for each answer, as
// `intentloop run` does: one wake-up per trip. The first 50 warm up.
std::vector<double> waitset_round_trips(const SceneWriter& scenes, const PredictionsReader& answers,
                                        const std::deque<dds::SceneMessage>& messages) {
  std::vector<double> rtt_us;
  for (std::size_t r = 0; r < messages.size(); ++r) {
    const std::uint64_t step = messages[r].get().step;
    const auto t0 = std::chrono::steady_clock::now();
    scenes.write(messages[r].get());
    bool got = false;
    while (!got && answers.take(2000ms, [&](const intentloop_msg_Predictions& a) { got = a.step == step; })) {
    }
    if (!got) return {};
    if (r >= 50) rtt_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  return rtt_us;
}

// Round trips with each answer's listener writing the next scene on Cyclone's
// receive thread, as ddsperf's default ping does: no thread wakes in between.
std::vector<double> listener_round_trips(const SceneWriter& scenes, PredictionsReader& answers,
                                         const std::deque<dds::SceneMessage>& messages) {
  std::vector<double> rtt_us;
  std::mutex mutex;
  std::condition_variable finished;
  std::size_t next = 0;
  auto sent_at = std::chrono::steady_clock::now();
  answers.listen([&](const intentloop_msg_Predictions& a) {
    std::lock_guard lock(mutex);
    if (next == 0 || next > messages.size() || a.step != messages[next - 1].get().step) return;
    const auto now = std::chrono::steady_clock::now();
    if (next > 50) rtt_us.push_back(std::chrono::duration<double, std::micro>(now - sent_at).count());
    if (next == messages.size()) {
      ++next;
      finished.notify_one();
      return;
    }
    sent_at = std::chrono::steady_clock::now();
    scenes.write(messages[next++].get());
  });
  std::unique_lock lock(mutex);
  next = 1;
  sent_at = std::chrono::steady_clock::now();
  scenes.write(messages[0].get());
  const bool done = finished.wait_for(lock, 60s, [&] { return next > messages.size(); });
  lock.unlock();
  answers.stop_listening();
  return done ? rtt_us : std::vector<double>{};
}

void report(const char* client, const std::vector<double>& rtt_us, const PeerRoundTrip& peer, const char* peer_modes) {
  const double ours = percentile(rtt_us, 0.5);
  std::printf("  %s client: round trip median %.1f us, p90 %.1f us, p99 %.1f us\n", client, ours, percentile(rtt_us, 0.9),
              percentile(rtt_us, 0.99));
  std::printf("    ddsperf %s: round trip median %.1f us (mean %.1f us; 1 s / its count of trips: %.1f us)\n", peer_modes,
              peer.median_us, peer.mean_us, peer.counted_us);
  std::printf("    ratio of medians: %.2fx (target <= 1.5x)\n", ours / peer.median_us);
}

struct Measured {
  std::vector<double> listener_us, waitset_us;
  PeerRoundTrip peer_listener, peer_waitset;
  std::size_t payload = 0;
};

// Ours and ddsperf's round trips on `domain` (and the two after it for ddsperf),
// with DDS Security from `security` or without.
std::optional<Measured> measure(std::uint32_t domain, const std::optional<dds::SecurityFiles>& security, int agents, int targets,
                                int rounds) {
  const dds::MapContent map = straight_road();
  const Scene scene = scene_of(agents, targets);
  dds::DomainOptions options{.domain_id = domain, .insecure = !security};
  if (security) options.security_dir = security->dir;
  dds::Participant p(options);
  dds::Writer<intentloop_msg_LaneMap> maps(p, intentloop_msg_LaneMap_desc, dds::kMapTopic, dds::Durability::transient_local);
  maps.write(dds::LaneMapMessage(map).get());
  dds::Writer<intentloop_msg_Scene> scenes(p, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_);
  dds::Reader<intentloop_msg_Predictions> answers(p, intentloop_msg_Predictions_desc, dds::kPredictionsTopic, dds::Durability::volatile_);
  std::vector<std::string> argv = {INTENTLOOP_CLI, "predictor", "serve", "--predictor", "cv", "--domain", std::to_string(domain)};
  if (security) argv.insert(argv.end(), {"--dds-security", security->dir.string()});
  else argv.push_back("--dds-insecure");
  const pid_t node = spawn(argv);
  if (!scenes.wait_for_match(20s) || !answers.wait_for_match(20s)) {
    stop(node);
    std::fprintf(stderr, "bench_dds: the predictor node did not match\n");
    return std::nullopt;
  }
  // Messages built beforehand: the clock covers the write, the trip and the take.
  std::deque<dds::SceneMessage> messages;
  for (int r = 0; r < rounds + 50; ++r) messages.emplace_back(scene, "bench", static_cast<std::uint64_t>(r + 50), std::string());
  const auto& first = messages.front().get();
  Measured m;
  m.payload = first.x_m._length * 8 * 4 + first.valid._length + first.agent_ids._length * 12 + first.targets._length * 4;
  m.waitset_us = waitset_round_trips(scenes, answers, messages);
  m.listener_us = listener_round_trips(scenes, answers, messages);
  stop(node);
  if (m.waitset_us.empty() || m.listener_us.empty()) {
    std::fprintf(stderr, "bench_dds: the predictor node stopped answering\n");
    return std::nullopt;
  }
  m.peer_listener = ddsperf_round_trip(m.payload, domain + 1, "listener", "listener", security);
  m.peer_waitset = ddsperf_round_trip(m.payload, domain + 2, "waitset", "listener", security);
  return m;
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
  // ddsperf's topics are not intentloop's: its own CA lets every topic through.
  const std::filesystem::path security_dir =
      std::filesystem::temp_directory_path() / ("intentloop-bench-dds-security-" + std::to_string(::getuid()));
  std::filesystem::remove_all(security_dir);  // made afresh each run, so it always grants what this version asks
  const dds::SecurityFiles security = dds::ensure_security_files(security_dir, "*");
  const auto secure = measure(domain, security, agents, targets, rounds);
  const auto open = measure(domain + 10, std::nullopt, agents, targets, rounds);
  if (!secure || !open) return 1;
  const NodeCosts costs = node_costs(straight_road(), scene_of(agents, targets));
  std::printf("Scene (%d agents, %d targets, ~%zu B) -> Predictions via `predictor serve --predictor cv`, %d rounds\n", agents, targets,
              secure->payload, rounds);
  std::printf("with DDS Security (ours and ddsperf's: authentication, access control, encrypted discovery and data):\n");
  report("listener", secure->listener_us, secure->peer_listener, "ping listener, pong listener");
  report("waitset", secure->waitset_us, secure->peer_waitset, "ping waitset, pong listener");
  std::printf("without (--dds-insecure; plain ddsperf):\n");
  report("listener", open->listener_us, open->peer_listener, "ping listener, pong listener");
  report("waitset", open->waitset_us, open->peer_waitset, "ping waitset, pong listener");
  std::printf("  node's work, in process (median): Scene -> scene %.1f us, cv predict %.1f us, Predictions message %.1f us\n",
              costs.convert_us, costs.predict_us, costs.answer_us);
  return 0;
}
