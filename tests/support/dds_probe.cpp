// A DDS participant for the isolation test (tests/bridge/dds/dds_isolation_test.cpp),
// run in a network namespace of its own as another host would: with the
// bridge's certificate or none, it looks for a predictor node and, if it sees
// one, sends it a map and a scene.
//   dds_probe --domain D --config CYCLONE.xml --net NET.xml --seconds S (--security DIR | --insecure)
// Prints "discovered=0|1 answered=0|1" and exits 0; 2 on bad arguments.

#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>

#include "bridge/dds/endpoint.hpp"
#include "bridge/dds/messages.hpp"
#include "bridge/sumo/sumo_net.hpp"

using namespace intentloop;
using namespace std::chrono_literals;

namespace {

// One walker standing at the net's first lane node: enough for the node to answer.
Scene one_walker(const LaneGraph& graph) {
  Scene scene;
  AgentHistory a;
  a.id = "probe";
  a.agent_class = AgentClass::pedestrian;
  a.vclass = VClass::pedestrian;
  a.length_m = 0.5;
  a.width_m = 0.5;
  for (std::size_t k = 0; k < kHistorySteps; ++k) {
    a.xy[k] = graph.node(0).position;
    a.heading_rad[k] = 0.0;
    a.valid[k] = true;
  }
  scene.agents = {a};
  scene.targets = {0};
  return scene;
}

}  // namespace

int main(int argc, char** argv) {
  dds::DomainOptions domain;
  std::string net_file;
  double seconds = 5.0;
  bool security_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--domain" && has_value) domain.domain_id = static_cast<std::uint32_t>(std::stoul(argv[++i]));
    else if (a == "--config" && has_value) domain.config_file = argv[++i];
    else if (a == "--net" && has_value) net_file = argv[++i];
    else if (a == "--seconds" && has_value) seconds = std::stod(argv[++i]);
    else if (a == "--security" && has_value) domain.security_dir = argv[++i], security_given = true;
    else if (a == "--insecure") domain.insecure = true, security_given = true;
    else {
      std::fprintf(stderr, "dds_probe: unknown argument '%s'\n", argv[i]);
      return 2;
    }
  }
  if (net_file.empty() || !security_given) {
    std::fprintf(stderr, "dds_probe: needs --net and one of --security DIR and --insecure\n");
    return 2;
  }
  const auto wait = std::chrono::milliseconds(static_cast<long>(1000 * seconds));
  const SumoNet net = load_sumo_net(net_file);
  const dds::MapContent content = dds::map_content_of(net, "probe-run", "hash");
  dds::Participant me(domain);
  dds::Writer<intentloop_msg_LaneMap> maps(me, intentloop_msg_LaneMap_desc, dds::kMapTopic, dds::Durability::transient_local);
  dds::Writer<intentloop_msg_Scene> scenes(me, intentloop_msg_Scene_desc, dds::kSceneTopic, dds::Durability::volatile_);
  dds::Reader<intentloop_msg_Predictions> answers(me, intentloop_msg_Predictions_desc, dds::kPredictionsTopic, dds::Durability::volatile_);
  const bool discovered = scenes.wait_for_match(wait);
  bool answered = false;
  if (discovered) {
    const dds::LaneMapMessage map_message(content);
    maps.write(map_message.get());
    const Scene scene = one_walker(net.graph);
    const std::string lights(content.signal_links.size(), 'r');
    for (std::uint64_t step = 1; step <= 5 && !answered; ++step) {
      scenes.write(dds::SceneMessage(scene, "probe-run", step, lights).get());
      answers.take(wait / 5, [&](const intentloop_msg_Predictions&) { answered = true; });
    }
  }
  std::printf("discovered=%d answered=%d\n", discovered ? 1 : 0, answered ? 1 : 0);
  return 0;
}
