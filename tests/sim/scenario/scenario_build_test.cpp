// The SUMO bridge with real SUMO: scenarios, both backends, sampling, datasets
// and failures. Each test simulates a few seconds.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <signal.h>
#include <sys/types.h>

#include <atomic>
#include <cmath>
#include <numbers>
#include <cstring>
#include <chrono>
#include <fstream>
#include <limits>
#include <map>
#include <set>
#include <span>
#include <thread>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/heading.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/process.hpp"
#include "common/math_util.hpp"
#include "bridge/data/state_tracks.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "bridge/data/sample_cutter.hpp"
#include "sim/record/record.hpp"
#include "sim/record/run_sampler.hpp"
#include "sim/scenario/scenario.hpp"
#include "tests/support/nets.hpp"

#include <pugixml.hpp>

#include "tests/support/bridge_fixture.hpp"

namespace intentloop {
namespace {
using test::ScratchDir;

TEST_F(Bridge, ScenarioBuildIsCachedAndHashed) {
  const Scenario s = load_scenario(scenario_file());
  const CompiledScenario a = build_scenario(s, 1, cache());
  const auto stamp = std::filesystem::last_write_time(a.sumocfg);
  const CompiledScenario b = build_scenario(s, 1, cache());
  EXPECT_EQ(a.dir, b.dir);
  EXPECT_EQ(std::filesystem::last_write_time(b.sumocfg), stamp);  // reused, not rebuilt
  const CompiledScenario c = build_scenario(s, 2, cache());
  EXPECT_NE(a.dir, c.dir);
  EXPECT_EQ(a.net_file, c.net_file);  // one net for every seed
  EXPECT_TRUE(std::filesystem::exists(a.dir / "vehicle.rou.xml"));
  EXPECT_TRUE(std::filesystem::exists(a.dir / "pedestrian.rou.xml"));
  EXPECT_FALSE(leftovers(cache()));
}
// Turnarounds of a compiled net, by whether their junction has another way out.
struct Turnarounds {
  std::size_t at_dead_ends = 0, elsewhere = 0;
};
Turnarounds turnarounds_of(const std::filesystem::path& net_file) {
  pugi::xml_document doc;
  EXPECT_TRUE(doc.load_file(net_file.c_str())) << net_file;
  std::map<std::string, std::string> to_node;
  std::map<std::string, std::set<std::string>> out_edges;
  for (const pugi::xml_node e : doc.child("net").children("edge")) {
    if (std::string(e.attribute("function").as_string()) == "internal") continue;
    to_node[e.attribute("id").as_string()] = e.attribute("to").as_string();
    out_edges[e.attribute("from").as_string()].insert(e.attribute("id").as_string());
  }
  Turnarounds t;
  for (const pugi::xml_node c : doc.child("net").children("connection")) {
    const auto node = to_node.find(c.attribute("from").as_string());
    if (std::string(c.attribute("dir").as_string()) != "t" || node == to_node.end()) continue;
    const auto& ways = out_edges[node->second];
    (ways.size() == 1 && ways.contains(c.attribute("to").as_string()) ? t.at_dead_ends : t.elsewhere) += 1;
  }
  return t;
}

TEST(ScenarioBuild, AShippedNetKeepsItsTurnaroundsUnlessAskedAndThenAtDeadEndsOnly) {
  // Bologna acosta: OpenStreetMap's turnarounds at junctions, and dead ends.
  ScratchDir dir("turnarounds");
  const std::string net = test::shipped_net("tools/sumolib/scenario/scenarios/RealWorld/acosta/acosta_buslanes.net.xml").string();
  const Turnarounds shipped = turnarounds_of(net);
  ASSERT_GT(shipped.elsewhere, 0u) << "the shipped net has turnarounds at junctions";
  auto compiled = [&](const std::string& name, const std::string& extra) {
    const auto file = test::write_text(dir.path(), name + ".yaml",
                                       "name: " + name + "\nnetwork: {file: " + net + extra + "}\ndemand:\n  vehicle: {period: 5.0}\n"
                                       "duration: 20\nwarmup: 0\nseed: 1\n");
    return turnarounds_of(build_scenario(load_scenario(file), 1, dir / "cache").net_file);
  };
  const Turnarounds off = compiled("off", ", turnarounds: false");
  EXPECT_EQ(off.elsewhere, 0u);
  EXPECT_GT(off.at_dead_ends, 0u) << "dead ends keep their way on";
  const Turnarounds on = compiled("on", "");
  EXPECT_GT(on.elsewhere, 0u);
}

}  // namespace
}  // namespace intentloop
