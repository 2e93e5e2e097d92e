// Dynamic intention points per vehicle on the Berlin net: 200 vehicle poses on
// its lanes with small random offsets; median and p99 per agent of lane
// association, Dijkstra and k-means. Peer, in the same run: scikit-learn's
// KMeans (k-means++, n_init=1) on the same road-graph points.
//
//   build/tests/bench/bench_intents [--net PATH] [--agents N] [--seed S]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <numbers>
#include <numeric>
#include <unistd.h>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bridge/sumo/process.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "predictor/intents/intent_generator.hpp"

using namespace intentloop;

namespace {

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

void print_row(const char* name, const std::vector<double>& seconds) {
  std::printf("  %-22s median %8.3f ms   p99 %8.3f ms\n", name, 1e3 * percentile(seconds, 0.5), 1e3 * percentile(seconds, 0.99));
}

}  // namespace

int main(int argc, char** argv) {
  std::string net_path = (sumo_home() / "tools/game/DRT/osm.net.xml").string();
  int agents = 200;
  unsigned seed = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--net") == 0) net_path = argv[i + 1];
    else if (std::strcmp(argv[i], "--agents") == 0) agents = std::stoi(argv[i + 1]);
    else if (std::strcmp(argv[i], "--seed") == 0) seed = static_cast<unsigned>(std::stoul(argv[i + 1]));
  }
  const SumoNet net = load_sumo_net(net_path);
  const LaneGraph& g = net.graph;
  const IntentGenerator gen(g, default_static_intents());
  (void)g.nearest_nodes({0, 0}, 1, AgentClass::vehicle);  // build the k-d tree outside the timings

  std::vector<LaneId> lanes;
  for (LaneId id = 0; id < g.lanes().size(); ++id) {
    const Lane& l = g.lane(id);
    if (l.function == LaneFunction::normal && l.permitted.contains(AgentClass::vehicle) && l.node_count > 5) lanes.push_back(id);
  }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> offset(-0.5, 0.5), heading_noise(-5.0, 5.0);

  std::vector<double> t_assoc, t_dijkstra, t_kmeans, t_total, n_points, inertia;
  std::vector<char> padded;
  std::string dump;
  int fallbacks = 0;
  while (static_cast<int>(t_total.size()) < agents) {
    const Lane& lane = g.lane(lanes[rng() % lanes.size()]);
    const LaneNode& node = g.node(lane.first_node + static_cast<NodeId>(rng() % lane.node_count));
    AgentPose pose;
    pose.position_m = node.position + Eigen::Vector2d(offset(rng), offset(rng));
    pose.heading_rad = node.heading_rad + heading_noise(rng) * std::numbers::pi / 180.0;
    Intents best;
    double best_total = 1e9;
    // Best of 3 per agent: the 2-core VM is noisy.
    for (int rep = 0; rep < 3; ++rep) {
      Intents in = gen.generate(pose, IntentMode::dynamic);
      const double total = in.timings.association_s + in.timings.road_graph_s + in.timings.kmeans_s;
      if (total < best_total) {
        best_total = total;
        best = std::move(in);
      }
    }
    if (best.mode_used != IntentMode::dynamic) {
      ++fallbacks;
      continue;
    }
    t_assoc.push_back(best.timings.association_s);
    t_dijkstra.push_back(best.timings.road_graph_s);
    t_kmeans.push_back(best.timings.kmeans_s);
    t_total.push_back(best_total);
    padded.push_back(best.kmeans_padded ? 1 : 0);
    // The same points k-means saw, for the peer, and our inertia on them.
    Eigen::Matrix2Xd pts(2, static_cast<Eigen::Index>(best.road_graph.nodes.size()));
    for (std::size_t i = 0; i < best.road_graph.nodes.size(); ++i) {
      pts.col(static_cast<Eigen::Index>(i)) = to_agent_frame(pose, g.node(best.road_graph.nodes[i].node).position);
    }
    n_points.push_back(static_cast<double>(pts.cols()));
    inertia.push_back(kmeans_inertia(pts, {}, best.points));
    const auto n = static_cast<std::uint32_t>(pts.cols());
    dump.append(reinterpret_cast<const char*>(&n), 4);
    dump.append(reinterpret_cast<const char*>(pts.data()), sizeof(double) * 2 * n);
  }

  const std::string points_file = "/tmp/intentloop-bench-intents-" + std::to_string(::getpid()) + ".bin";
  std::ofstream(points_file, std::ios::binary) << dump;
  const auto script = std::string(INTENTLOOP_SOURCE_DIR) + "/tests/bench/sklearn_kmeans.py";
  const ProcessResult peer = run_process({system_python(), script, points_file, "64"});
  std::remove(points_file.c_str());
  std::vector<double> sk_seconds, inertia_ratio;
  std::istringstream lines(peer.stdout_text);
  std::string line;
  int worse = 0, compared = 0;
  for (std::size_t i = 0; std::getline(lines, line); ++i) {
    const auto j = nlohmann::json::parse(line);
    if (j["seconds"].is_null()) continue;  // fewer road-graph nodes than k
    sk_seconds.push_back(j["seconds"].get<double>());
    if (padded[i]) continue;
    const double ratio = inertia[i] / j["inertia"].get<double>();
    inertia_ratio.push_back(ratio);
    ++compared;
    worse += ratio > 1.0 + 1e-9;
  }

  std::printf("net: %s\n", net_path.c_str());
  std::printf("agents: %d associated (%d sampled poses fell back), road-graph nodes median %.0f, p99 %.0f\n",
              agents, fallbacks, percentile(n_points, 0.5), percentile(n_points, 0.99));
  std::printf("intentloop, per agent (best of 3 runs each):\n");
  print_row("lane association", t_assoc);
  print_row("Dijkstra", t_dijkstra);
  print_row("k-means (64)", t_kmeans);
  print_row("total", t_total);
  std::printf("scikit-learn %s KMeans (k-means++, n_init=1), best of 3 per agent:\n", "1.2");
  print_row("k-means (64)", sk_seconds);
  std::printf("k-means speed-up, median sklearn / median ours: %.1fx (target >= 3x)\n",
              percentile(sk_seconds, 0.5) / percentile(t_kmeans, 0.5));
  std::printf("inertia ours / sklearn over %d agents: median %.4f, mean %.4f; ours higher on %d\n", compared,
              percentile(inertia_ratio, 0.5),
              std::accumulate(inertia_ratio.begin(), inertia_ratio.end(), 0.0) /
                  static_cast<double>(std::max<std::size_t>(1, inertia_ratio.size())),
              worse);
  std::printf("end-to-end median %.3f ms per agent (target <= 1 ms)\n", 1e3 * percentile(t_total, 0.5));
  return 0;
}
