// Where a driver waits inside a junction (sim/scenario/net_wait_points.hpp),
// on a hand-made net whose answers are worked out below.

#include <gtest/gtest.h>

#include <pugixml.hpp>

#include "sim/scenario/net_wait_points.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

// A car link from edge "a" whose internal lane :J_0_0 runs along y = 0 from
// x = 0 to its internal junction at x = 10 (:J_5_0 after it). It yields to
// :J_1_0, crossing at x = 10 (north to south), which leads on to :J_6_0,
// running west along y = 1.5 from x = 10 to x = 5. A pedestrian crossing
// :J_c0_0 lies across the car's path at x = 9, and a bicycle link :J_2_0
// waits at its end in :J_1_0's path too.
std::string junction_net(bool with_successor) {
  std::string net = R"(<net>
  <edge id="a"><lane id="a_0" length="10" shape="-10,0 0,0"/></edge>
  <edge id=":J_0" function="internal"><lane id=":J_0_0" length="10" shape="0,0 10,0"/></edge>
  <edge id=":J_5" function="internal"><lane id=":J_5_0" length="5" shape="10,0 15,0"/></edge>
  <edge id=":J_1" function="internal"><lane id=":J_1_0" length="20" shape="10,10 10,-10"/></edge>
  <edge id=":J_6" function="internal"><lane id=":J_6_0" length="5" shape="10,1.5 5,1.5"/></edge>
  <edge id=":J_c0" function="crossing"><lane id=":J_c0_0" allow="pedestrian" length="8" shape="9,-4 9,4"/></edge>
  <edge id="bk" ><lane id="bk_0" allow="bicycle" length="10" shape="-10,-1 0,-1"/></edge>
  <edge id=":J_2" function="internal"><lane id=":J_2_0" allow="bicycle" length="10" shape="0,-1 10,-1"/></edge>
  <edge id=":J_7" function="internal"><lane id=":J_7_0" allow="bicycle" length="5" shape="10,-1 15,-1"/></edge>
  <junction id=":J_5_0" type="internal" x="10" y="0" incLanes=":J_0_0" intLanes=":J_1_0 :J_c0_0"/>
  <junction id=":J_7_0" type="internal" x="10" y="-1" incLanes=":J_2_0" intLanes=":J_1_0"/>
  <connection from="a" to="b" fromLane="0" toLane="0" via=":J_0_0" dir="s" state="m"/>
  <connection from=":J_0" to="b" fromLane="0" toLane="0" via=":J_5_0" dir="s" state="m"/>
  <connection from="bk" to="b" fromLane="0" toLane="1" via=":J_2_0" dir="s" state="m"/>
  <connection from=":J_2" to="b" fromLane="0" toLane="1" via=":J_7_0" dir="s" state="m"/>
)";
  if (with_successor) net += R"(  <connection from=":J_1" to="c" fromLane="0" toLane="0" via=":J_6_0" dir="r" state="M"/>
)";
  return net + "</net>\n";
}

// The contPos the connection file gives the car's link, or -1 when it has none.
double car_wait_m(const std::filesystem::path& file) {
  pugi::xml_document doc;
  EXPECT_TRUE(doc.load_file(file.c_str()));
  double out = -1.0;
  for (const pugi::xml_node c : doc.child("connections").children("connection")) {
    EXPECT_STREQ(c.attribute("from").as_string(), "a") << "only the car's link moves";
    out = c.attribute("contPos").as_double();
  }
  return out;
}

TEST(WaitPoints, ACarWaitsWhereItsFrontCornersClearTheFoeAndWhereTheFoeGoesOn) {
  test::ScratchDir dir("wait_points_unit");
  // The foe's centreline at x = 10: each front corner must stay 0.9 + 0.2 m
  // from it, so the front waits at x <= 8.9 (in steps of 0.1 m from 10).
  const auto alone = test::write_text(dir.path(), "alone.net.xml", junction_net(false));
  EXPECT_EQ(write_clear_wait_points(alone, dir / "alone.con.xml"), 1u);
  EXPECT_NEAR(car_wait_m(dir / "alone.con.xml"), 8.9, 0.11);
  // The foe's next lane along y = 1.5 from x = 5: the left corner (y = 0.9)
  // clears its end (5, 1.5) by 1.1 m only where 5 - x >= sqrt(1.1^2 - 0.6^2) = 0.92.
  const auto on = test::write_text(dir.path(), "on.net.xml", junction_net(true));
  EXPECT_EQ(write_clear_wait_points(on, dir / "on.con.xml"), 1u);
  EXPECT_NEAR(car_wait_m(dir / "on.con.xml"), 4.08, 0.1);
  // A wider margin moves it further back.
  EXPECT_EQ(write_clear_wait_points(alone, dir / "wide.con.xml", {.margin_m = 1.0}), 1u);
  EXPECT_NEAR(car_wait_m(dir / "wide.con.xml"), 8.1, 0.11);
}

TEST(WaitPoints, ABrokenNetIsRefusedNamingTheFile) {
  test::ScratchDir dir("wait_points_bad");
  const auto bad = test::write_text(dir.path(), "bad.net.xml", "<net><edge id=\"a\">");
  try {
    write_clear_wait_points(bad, dir / "x.con.xml");
    FAIL() << "a broken net was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.net.xml"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "x.con.xml"));
}

}  // namespace
}  // namespace intentloop
