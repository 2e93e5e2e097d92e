// The intentloop binary as a user runs it.

#include <gtest/gtest.h>

#include <fstream>

#include "bridge/process.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

ProcessResult cli(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {INTENTLOOP_CLI};
  argv.insert(argv.end(), args.begin(), args.end());
  return run_process(argv, {.check = false});
}

class Cli : public ::testing::Test {
 protected:
  test::ScratchDir dir{"cli"};
};

TEST_F(Cli, HelpListsSubcommands) {
  const ProcessResult r = cli({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* sub : {"map", "demo"}) EXPECT_NE(r.stdout_text.find(sub), std::string::npos) << sub;
  EXPECT_EQ(cli({"map", "--help"}).exit_code, 0);
  EXPECT_NE(cli({"no-such-command"}).exit_code, 0);
}

TEST_F(Cli, MapInfoJsonHasTheCounts) {
  const auto net = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "3", "--sidewalks.guess",
                                                       "--crossings.guess", "-j", "traffic_light"});
  const ProcessResult r = cli({"map", "info", net.string(), "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto j = nlohmann::json::parse(r.stdout_text);
  const auto facts = test::net_facts(net);
  EXPECT_EQ(j["lanes"], facts["lanes"]);
  EXPECT_EQ(j["lanes_by_function"], facts["lanes_by_function"]);
  EXPECT_EQ(j["lanes_by_class"], facts["lanes_by_class"]);
  for (const char* key : {"nodes", "successor_links", "lane_change_links", "opposite_links", "bbox"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_GT(j["nodes"].get<int>(), j["lanes"].get<int>());
  EXPECT_LT(j["bbox"]["min_x_m"].get<double>(), j["bbox"]["max_x_m"].get<double>());

  const ProcessResult table = cli({"map", "info", net.string()});
  EXPECT_EQ(table.exit_code, 0);
  EXPECT_NE(table.stdout_text.find("successor links"), std::string::npos);
}

TEST_F(Cli, MapRenderWritesPngAndSvg) {
  const auto net = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "2"});
  for (const char* name : {"map.png", "map.svg"}) {
    const auto out = dir / name;
    const ProcessResult r = cli({"map", "render", net.string(), "-o", out.string(), "--size-px", "400"});
    ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
    std::ifstream in(out, std::ios::binary);
    std::string head(8, '\0');
    in.read(head.data(), 8);
    if (std::string(name).ends_with(".png")) EXPECT_EQ(head.substr(1, 3), "PNG");
    else EXPECT_NE(head.find('<'), std::string::npos);
  }
}

TEST_F(Cli, BadNetFailsCleanlyWithoutOutput) {
  const auto broken = test::write_text(dir.path(), "broken.net.xml", "<net><edge id=\"e\"><lane id=");
  const auto out = dir / "map.png";
  const ProcessResult r = cli({"map", "render", broken.string(), "-o", out.string()});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("broken.net.xml"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(out));
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().string().find(".tmp."), std::string::npos) << entry.path();
  }
  const ProcessResult info = cli({"map", "info", (dir / "nope.net.xml").string()});
  EXPECT_NE(info.exit_code, 0);
  EXPECT_NE(info.stderr_text.find("nope.net.xml"), std::string::npos);
}

TEST_F(Cli, DemoRunsOnTheDefaultScenario) {
  const ProcessResult r = cli({"demo", "--out", (dir / "out").string(), "--cache", (dir / "cache").string()});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  EXPECT_TRUE(std::filesystem::exists(dir / "out/map.png"));
  const auto j = nlohmann::json::parse(std::ifstream(dir / "out/map_info.json"));
  EXPECT_GT(j["lanes"].get<int>(), 100);
}

}  // namespace
}  // namespace intentloop
