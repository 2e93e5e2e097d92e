// Injected rule violations in real SUMO: each type's trajectory signature, the
// kinematic bounds of the scripted ones, the deviation label against a run
// without the violation, and the labels in recorded datasets.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <numbers>
#include <optional>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "sim/traffic/maneuver.hpp"
#include "sim/record/record.hpp"
#include "sim/scenario/scenario.hpp"
#include "sim/traffic/violations/injector.hpp"
#include "sim/traffic/violations/kind.hpp"
#include "tests/support/nets.hpp"

#include "tests/support/violation_scenarios.hpp"

namespace intentloop {
namespace {

using test::scenario_text;
using test::ScratchDir;

// Long straight blocks, two lanes each way, no turnarounds: every U-turn is illegal.

TEST(RecordBook, LabelsListEveryLabelledAgentSortedAsLabelGivesIt) {
  // What record hands the sampler's thread at a step: every agent's label at once.
  violations::RecordBook book;
  const std::size_t b = book.add("veh_b", ViolationType::speeding, 10.0, "");
  book.open_phase(b, ViolationPhase::over_limit, 12.0);
  book.close_phase(b, 14.0);
  const std::size_t a = book.add("veh_a", ViolationType::offroad, 20.0, "");
  book.open_phase(a, ViolationPhase::leave_road, 20.0);  // still open
  book.add("veh_c", ViolationType::red_light, 5.0, "");  // no behaviour yet: labels nothing
  const std::vector<std::string> agents = {"veh_a", "veh_b", "veh_c", "veh_d"};
  for (const double t : {0.0, 3.0, 4.0, 11.0, 13.0, 13.95, 15.0, 30.0}) {
    const std::vector<AgentViolationLabel> all = book.labels(t, 8.0, 0.1);
    EXPECT_TRUE(std::is_sorted(all.begin(), all.end(), [](const auto& x, const auto& y) { return x.agent < y.agent; })) << t;
    std::size_t labelled = 0;
    for (const std::string& agent : agents) {
      const ViolationLabel one = book.label(agent, t, 8.0, 0.1);
      const auto it = std::find_if(all.begin(), all.end(), [&](const AgentViolationLabel& l) { return l.agent == agent; });
      if (one.type == ViolationType::none) {
        EXPECT_EQ(it, all.end()) << agent << " at " << t;
        continue;
      }
      ++labelled;
      ASSERT_NE(it, all.end()) << agent << " at " << t;
      EXPECT_EQ(it->label.type, one.type);
      EXPECT_EQ(it->label.phase, one.phase);
      EXPECT_EQ(it->label.start_s, one.start_s);
    }
    EXPECT_EQ(all.size(), labelled) << t;
  }
  // The windows (t, t + 8]: at 4 s only the speeding, at 13 s both, at 30 s the open off-road drive.
  ASSERT_EQ(book.labels(4.0, 8.0, 0.1).size(), 1u);
  EXPECT_EQ(book.labels(4.0, 8.0, 0.1)[0].agent, "veh_b");
  ASSERT_EQ(book.labels(13.0, 8.0, 0.1).size(), 2u);
  EXPECT_EQ(book.labels(13.0, 8.0, 0.1)[0].agent, "veh_a");
  EXPECT_TRUE(book.labels(3.0, 8.0, 0.1).empty());
  ASSERT_EQ(book.labels(30.0, 8.0, 0.1).size(), 1u);
  EXPECT_EQ(book.labels(30.0, 8.0, 0.1)[0].label.phase, ViolationPhase::leave_road);
}

TEST(ViolationSpecs, BadValuesNameTheKeyAndLine) {
  ScratchDir dir("violation-specs");
  const auto expect_error = [&](const std::string& violations, const std::string& fragment) {
    const auto file = test::write_text(dir.path(), "bad.yaml", scenario_text(violations));
    try {
      load_scenario(file);
      ADD_FAILURE() << "accepted: " << violations;
    } catch (const ScenarioError& e) {
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("bad.yaml:"), std::string::npos) << e.what();
    }
  };
  expect_error("  jaywalking: {fraction: 0.1}\n", "unknown key 'violations.jaywalking'");
  expect_error("  speeding: {fraction: 1.5}\n", "'violations.speeding.fraction' must be at most 1");
  expect_error("  speeding: {fraction: 0.1, per_hour: 3}\n", "not both");
  expect_error("  lane_cut: {target: sideways}\n", "'violations.lane_cut.target'");
  expect_error("  red_light: {clearance: 3}\n", "unknown key 'violations.red_light.clearance'");
  expect_error("  offroad: {per_hour: -2}\n", "'violations.offroad.per_hour' must be non-negative");
  // Defaults for a type named without keys.
  const Scenario s = load_scenario(test::write_text(dir.path(), "ok.yaml", scenario_text("  offroad:\n  speeding: {duration: 5}\n")));
  ASSERT_EQ(s.violations.types.size(), 2u);
  EXPECT_EQ(s.violations.types[0].type, ViolationType::offroad);
  EXPECT_GT(s.violations.types[0].per_hour, 0.0);
  EXPECT_DOUBLE_EQ(s.violations.types[0].after_s, s.warmup_s);
  EXPECT_DOUBLE_EQ(s.violations.types[1].duration_s, 5.0);
}
}  // namespace
}  // namespace intentloop
