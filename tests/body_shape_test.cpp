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

#include "bridge/body_follower.hpp"
#include "bridge/heading.hpp"
#include "sim/net_fillet.hpp"

namespace intentloop {
namespace {

constexpr double kDt = 0.1, kLength = 5.0;

// Largest lateral acceleration of a path sampled every kDt, by central
// differences over +-0.2 s (as tests/tools/smoothness.py measures it).
double largest_lateral_accel(const std::vector<Eigen::Vector2d>& path) {
  double largest = 0.0;
  for (std::size_t i = 2; i + 2 < path.size(); ++i) {
    const Eigen::Vector2d v = (path[i + 2] - path[i - 2]) / (4 * kDt);
    const Eigen::Vector2d a = (path[i + 2] - 2 * path[i] + path[i - 2]) / (4 * kDt * kDt);
    if (v.norm() > 2.0) largest = std::max(largest, std::abs(v.x() * a.y() - v.y() * a.x()) / v.norm());
  }
  return largest;
}

// A front driving at `speed` along a polyline with a 40 degree kink.
std::vector<Eigen::Vector2d> kinked_front_path(double speed_mps) {
  const double turn = 40.0 * std::numbers::pi / 180.0;
  std::vector<Eigen::Vector2d> path;
  for (int i = 0; i < 100; ++i) {
    const double s = speed_mps * kDt * i - 30.0;
    path.push_back(s < 0 ? Eigen::Vector2d(s, 0.0) : Eigen::Vector2d(s * std::cos(turn), s * std::sin(turn)));
  }
  return path;
}

TEST(BodyFollower, TheCentreRoundsAKinkTheFrontTakesAtSpeed) {
  const auto front = kinked_front_path(10.0);
  BodyFollower body;
  body.reset(front.front(), 0.0, kLength);
  std::vector<Eigen::Vector2d> centre;
  for (const auto& f : front) {
    body.pull(f, kLength);
    centre.push_back(body.centre_m());
    EXPECT_NEAR((f - body.centre_m()).norm(), 0.5 * kLength, 1e-9);
  }
  // The front's own path: v x turn over the 0.2 s half-window, 35 m/s2.
  EXPECT_GT(largest_lateral_accel(front), 30.0);
  // The centre turns over half a body length of travel instead: v^2 sin(turn) / (L/2) at most.
  EXPECT_LT(largest_lateral_accel(centre), 10.0 * 10.0 * std::sin(40.0 * std::numbers::pi / 180.0) / (0.5 * kLength));
  EXPECT_LT(largest_lateral_accel(centre), 0.5 * largest_lateral_accel(front));
}

TEST(BodyFollower, AStandingCarWhoseFrontSlidesSidewaysSlidesWithItAndDoesNotSpin) {
  // SUMO finishing a lane change at 0.5 m/s of lateral speed in a queue: the
  // bridge slides a standing body along (slide 1), so it ends in the lane SUMO
  // put it in; pulled (slide 0), it would stay turned across the old one.
  BodyFollower slid, pulled;
  Eigen::Vector2d front(0.0, 0.0);
  slid.reset(front, 0.0, kLength);
  pulled.reset(front, 0.0, kLength);
  double heading = 0.0;
  for (int i = 0; i < 64; ++i) {
    front.y() += 0.05;
    slid.pull(front, kLength, 1.0);
    pulled.pull(front, kLength, 0.0);
    heading = follow_heading_rad(heading, slid.heading_rad(front), 0.5, kLength, kDt, 0.0);
  }
  EXPECT_EQ(heading, 0.0);
  EXPECT_NEAR((slid.centre_m() - Eigen::Vector2d(-2.5, 3.2)).norm(), 0.0, 1e-9);
  EXPECT_NEAR(slid.heading_rad(front), 0.0, 1e-9);
  // Pulled along a tractrix: x = -(L/2) / cosh(3.2 m / (L/2)), the body turned by over 40 degrees.
  EXPECT_NEAR(pulled.centre_m().x(), -0.5 * kLength / std::cosh(3.2 / (0.5 * kLength)), 0.05);
  EXPECT_GT(std::abs(pulled.heading_rad(front)), 40.0 * std::numbers::pi / 180.0);
}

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
