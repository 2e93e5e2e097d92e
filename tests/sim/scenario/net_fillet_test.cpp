// The bridge's body model and the nets' rounded corners (issue 32): the
// centre a vehicle reports bends no more than a car's would, whatever SUMO
// does with its front, and a rounded edge keeps its ends and loses its kinks.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <vector>

#include <pugixml.hpp>

#include "bridge/sumo/body_follower.hpp"
#include "bridge/sumo/heading.hpp"
#include "sim/scenario/net_fillet.hpp"

namespace intentloop {
namespace {
TEST(NetFillet, AnArcReplacesEachInteriorVertexAndTheEndsStay) {
  const std::vector<Eigen::Vector2d> shape = {{0, 0}, {100, 0}, {100, 60}, {160, 60}};
  const auto rounded = fillet_polyline(shape);
  ASSERT_GT(rounded.size(), 20u);
  EXPECT_EQ(rounded.front(), shape.front());
  EXPECT_EQ(rounded.back(), shape.back());
  // No turn between consecutive segments beyond the arc step, and the first
  // arc has the radius half the shorter segment allows (30 m for 90 degrees).
  double largest_turn_deg = 0.0, min_radius_m = 1e9;
  for (std::size_t i = 1; i + 1 < rounded.size(); ++i) {
    const Eigen::Vector2d a = rounded[i] - rounded[i - 1], b = rounded[i + 1] - rounded[i];
    const double turn = std::acos(std::clamp(a.dot(b) / (a.norm() * b.norm()), -1.0, 1.0));
    largest_turn_deg = std::max(largest_turn_deg, turn * 180.0 / std::numbers::pi);
    if (turn > 1e-6) min_radius_m = std::min(min_radius_m, 0.5 * (a.norm() + b.norm()) / turn);
  }
  EXPECT_LE(largest_turn_deg, 3.0 + 1e-6);
  EXPECT_NEAR(min_radius_m, 30.0, 1.0);
  // Straight pieces survive between the arcs: the middle segment's midpoint is on the shape.
  bool through_middle = false;
  for (const auto& p : rounded) through_middle |= (p - Eigen::Vector2d(100, 30)).norm() < 1e-6;
  EXPECT_TRUE(through_middle);
  // A straight line, or a slight bend, is left alone.
  EXPECT_EQ(fillet_polyline({{0, 0}, {50, 0.1}, {100, 0}}).size(), 3u);
}

TEST(NetFillet, RoundsNormalEdgesOnlyAndNamesABadPoint) {
  const auto dir = std::filesystem::temp_directory_path() / "intentloop_fillet_test";
  std::filesystem::create_directories(dir);
  const auto in = dir / "in.net.xml", out = dir / "out.net.xml";
  std::ofstream(in) << "<net><edge id=\"a\" from=\"j0\" to=\"j1\" shape=\"0,0 50,0 50,50\"><lane id=\"a_0\" shape=\"0,0 50,0 50,50\"/></edge>"
                       "<edge id=\":j1_0\" function=\"internal\"><lane id=\":j1_0_0\" shape=\"50,50 50,60 60,60\"/></edge>"
                       "<edge id=\"b\" shape=\"0,0 10,0\"/></net>";
  EXPECT_GT(fillet_net_edges(in, out), 10u);
  pugi::xml_document doc;
  ASSERT_TRUE(doc.load_file(out.c_str()));
  auto edge = [&](const char* id) { return doc.child("net").find_child_by_attribute("edge", "id", id); };
  EXPECT_GT(std::string(edge("a").attribute("shape").value()).size(), 100u);
  EXPECT_STREQ(edge("a").child("lane").attribute("shape").value(), "0,0 50,0 50,50");  // netconvert rebuilds lanes
  EXPECT_STREQ(edge(":j1_0").child("lane").attribute("shape").value(), "50,50 50,60 60,60");
  EXPECT_STREQ(edge("b").attribute("shape").value(), "0,0 10,0");

  std::ofstream(in) << "<net><edge id=\"bad\" shape=\"0,0 5,x 9,9\"/></net>";
  try {
    fillet_net_edges(in, out);
    ADD_FAILURE() << "a bad shape point was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("5,x"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(in.string()), std::string::npos);
  }
  std::filesystem::remove_all(dir);
}
}  // namespace
}  // namespace intentloop
