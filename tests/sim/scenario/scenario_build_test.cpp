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
#include <Eigen/Core>

#include <algorithm>
#include <iterator>
#include <sstream>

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


// Lanes of a compiled net: id -> polyline, and the lanes bicycles alone use.
struct NetLanes {
  std::map<std::string, std::vector<Eigen::Vector2d>> shape;
  std::set<std::string> bike_only;
};
NetLanes lanes_of(const pugi::xml_node net) {
  NetLanes out;
  for (const pugi::xml_node e : net.children("edge")) {
    for (const pugi::xml_node l : e.children("lane")) {
      std::vector<Eigen::Vector2d> pts;
      std::istringstream in(l.attribute("shape").as_string());
      for (std::string xy; in >> xy;) pts.emplace_back(std::stod(xy.substr(0, xy.find(','))), std::stod(xy.substr(xy.find(',') + 1)));
      out.shape[l.attribute("id").as_string()] = pts;
      if (std::string(l.attribute("allow").as_string()) == "bicycle") out.bike_only.insert(l.attribute("id").as_string());
    }
  }
  return out;
}
double distance_to_polyline_m(const Eigen::Vector2d& p, const std::vector<Eigen::Vector2d>& line) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < line.size(); ++i) best = std::min(best, point_segment_distance_m(p, line[i], line[i + 1]));
  return best;
}

TEST(ScenarioBuild, ARightTurnerWaitsForTheBicyclesBesideItBeforeTheirLane) {
  // A grid with bike lanes beside the car lanes (grid_urban's layout). A car
  // turning right crosses the bike lane's straight path and waits for it at
  // its internal junction: there its front must be clear of the bicycles
  // (half a car, 0.9 m, plus half a bicycle, 0.33 m). Compiled for a 3 m
  // vehicle alone, netconvert put that point 0.9 m from the bike lane's centre.
  ScratchDir dir("wait_points");
  const auto file = test::write_text(dir.path(), "g.yaml",
                                     "name: g\nnetwork: {generate: grid, size: 3, block_length: 100, lanes: 2, sidewalks: true, "
                                     "bike_lanes: true, crossings: true}\ndemand:\n  vehicle: {period: 5.0}\nduration: 20\nwarmup: 0\nseed: 1\n");
  const CompiledScenario c = build_scenario(load_scenario(file), 1, dir / "cache");
  pugi::xml_document doc;
  ASSERT_TRUE(doc.load_file(c.net_file.c_str()));
  const NetLanes lanes = lanes_of(doc.child("net"));
  std::set<std::string> split;  // internal lanes that end at an internal junction
  for (const pugi::xml_node k : doc.child("net").children("connection")) {
    if (std::string(k.attribute("from").as_string()).starts_with(':') && k.attribute("via")) {
      split.insert(std::string(k.attribute("from").as_string()) + "_" + k.attribute("fromLane").as_string());
    }
  }
  std::size_t right_turners = 0;
  for (const pugi::xml_node k : doc.child("net").children("connection")) {
    const std::string via = k.attribute("via").as_string();
    if (std::string(k.attribute("dir").as_string()) != "r" || !split.contains(via) || lanes.bike_only.contains(via)) continue;
    const std::vector<Eigen::Vector2d>& first_part = lanes.shape.at(via);
    const std::string junction = via.substr(0, via.rfind('_', via.rfind('_') - 1) + 1);  // ":B1_"
    for (const std::string& bike : lanes.bike_only) {
      // The bike lane beside the turner's approach: it starts within 2.5 m of the turner's lane.
      if (!bike.starts_with(junction) || (lanes.shape.at(bike).front() - first_part.front()).norm() > 2.5) continue;
      if (std::abs((lanes.shape.at(bike).back() - lanes.shape.at(bike).front()).normalized().dot(
              (first_part[1] - first_part[0]).normalized())) < 0.99) continue;  // its straight path only
      ++right_turners;
      EXPECT_GE(distance_to_polyline_m(first_part.back(), lanes.shape.at(bike)), 0.9 + 0.33)
          << via << " waits in the path of " << bike;
    }
  }
  EXPECT_GT(right_turners, 4u) << "the grid has right-turners beside bike lanes";
}

TEST(ScenarioBuild, RandomTripsNeitherStartNorEndWithATurnaround) {
  // On Berlin half of randomTrips' routes began or ended with a U-turn on the
  // spot (an edge followed by its reverse), which no car can drive.
  ScratchDir dir("trips");
  const auto file = test::write_text(
      dir.path(), "b.yaml",
      "name: b\nnetwork: {file: " + test::shipped_net("tools/game/DRT/osm.net.xml").string() +
          "}\ndemand:\n  vehicle: {period: 1.0, min_distance: 300}\n  cyclist: {period: 4.0}\nduration: 120\nwarmup: 0\nseed: 1\n");
  const CompiledScenario c = build_scenario(load_scenario(file), 1, dir / "cache");
  for (const char* cls : {"vehicle", "cyclist"}) {
    pugi::xml_document doc;
    ASSERT_TRUE(doc.load_file((c.dir / (std::string(cls) + ".rou.xml")).c_str()));
    const auto reverse = [](const std::string& a, const std::string& b) { return a == "-" + b || b == "-" + a; };
    std::size_t routes = 0;
    for (const pugi::xml_node r : doc.child("routes").children("vehicle")) {
      std::istringstream in(r.child("route").attribute("edges").as_string());
      std::vector<std::string> edges{std::istream_iterator<std::string>(in), {}};
      ASSERT_GE(edges.size(), 1u);
      ++routes;
      if (edges.size() < 2) continue;
      EXPECT_FALSE(reverse(edges[0], edges[1])) << cls << " " << r.attribute("id").as_string() << " starts with a U-turn";
      EXPECT_FALSE(reverse(edges[edges.size() - 2], edges.back())) << cls << " " << r.attribute("id").as_string() << " ends with one";
    }
    EXPECT_GT(routes, 20u) << cls;
  }
}

}  // namespace
}  // namespace intentloop
