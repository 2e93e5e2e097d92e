// WOMD in and out (bridge/womd/WOMD.md): export then import gives the same
// samples and the same eval metrics, a submission written by independent
// Python code scores as our constant velocity, and bad input is named.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/womd/tfrecord.hpp"
#include "common/read_file.hpp"
#include "tests/support/nets.hpp"
#include "womd.pb.h"

namespace intentloop {
namespace {

namespace pb = waymo::open_dataset;
using Json = nlohmann::json;

const std::string kDataset = std::string(INTENTLOOP_SOURCE_DIR) + "/tests/data/fuzz/grid_small_20s.h5";  // 20 s, with violations
const std::string kTools = std::string(INTENTLOOP_SOURCE_DIR) + "/tests/tools/";

class Womd : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = std::filesystem::temp_directory_path() / ("intentloop-womd-" + std::to_string(::getpid()) + "-" +
                                                    ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
  }
  void TearDown() override { std::filesystem::remove_all(dir); }

  static ProcessResult cli(std::vector<std::string> args) {
    args.insert(args.begin(), INTENTLOOP_CLI);
    return run_process(args, {.check = false});
  }
  // An export whose map covers every lane the intents reach: a round trip is exact then.
  std::filesystem::path exported() {
    const auto out = dir / "womd";
    const ProcessResult e = cli({"export", "womd", kDataset, "-o", out.string(), "--map-radius", "2000", "-q"});
    EXPECT_EQ(e.exit_code, 0) << e.stderr_text;
    return out;
  }
  Json eval(const std::string& data, const std::vector<std::string>& how, const std::string& name) {
    std::vector<std::string> args = {"eval", data, "-q", "--no-plots", "-o", (dir / name).string()};
    args.insert(args.end(), how.begin(), how.end());
    const ProcessResult r = cli(args);
    EXPECT_EQ(r.exit_code, 0) << r.stderr_text;
    return Json::parse(read_file_bytes(dir / name / "metrics.json"));
  }
  std::filesystem::path dir;
};

// Every number of two metrics.json alike: minADE, minFDE and the top mode's mean score and ECE within
// `tolerance_m` (speeds come back as |velocity| in float, so they and the scores that follow them may
// differ in the last bits), the rest exactly.
void expect_same_metrics(const Json& a, const Json& b, double tolerance_m, const std::string& at = "") {
  if (a.is_object()) {
    for (const auto& [key, value] : a.items()) {
      if (key == "dataset" || key == "predictor") continue;
      ASSERT_TRUE(b.contains(key)) << at << "/" << key;
      expect_same_metrics(value, b[key], tolerance_m, at + "/" + key);
    }
  } else if (a.is_array()) {
    ASSERT_EQ(a.size(), b.size()) << at;
    for (std::size_t i = 0; i < a.size(); ++i) expect_same_metrics(a[i], b[i], tolerance_m, at + "[" + std::to_string(i) + "]");
  } else if (a.is_number_float() && (at.find("min_ade_m") != std::string::npos || at.find("min_fde_m") != std::string::npos ||
                                     at.find("top_mode_confidence") != std::string::npos || at.find("top_mode_ece") != std::string::npos)) {
    EXPECT_NEAR(a.get<double>(), b.get<double>(), tolerance_m) << at;
  } else {
    EXPECT_EQ(a, b) << at;
  }
}

TEST_F(Womd, ExportThenImportGivesTheSameSamplesAndTheSameEvalMetrics) {
  const auto out = exported();
  const auto back = dir / "back.h5";
  const ProcessResult i = cli({"import", "womd", (out / "womd.tfrecord-00000-of-00001").string(), "-o", back.string(), "-q"});
  ASSERT_EQ(i.exit_code, 0) << i.stderr_text;
  EXPECT_NE(i.stdout_text.find("3 scenarios as 1 run, 36 samples"), std::string::npos) << i.stdout_text;
  EXPECT_NE(i.stdout_text.find("labels from"), std::string::npos) << "the labels beside the records are found: " << i.stdout_text;
  const Dataset a = read_dataset(kDataset), b = read_dataset(back);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_EQ(a.runs.at(0).scenario, b.runs.at(0).scenario);
  EXPECT_EQ(a.runs.at(0).seed, b.runs.at(0).seed);
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    const Sample &s = a.samples[k], &t = b.samples[k];
    EXPECT_EQ(s.agent_id, t.agent_id) << k;
    EXPECT_EQ(s.vclass, t.vclass) << k;
    EXPECT_EQ(s.time_s, t.time_s) << k;
    EXPECT_EQ(s.lane_id, t.lane_id) << k;
    EXPECT_EQ(s.violation, t.violation) << k;
    EXPECT_EQ(s.violation_phase, t.violation_phase) << k;
    EXPECT_EQ(std::isnan(s.deviation_m), std::isnan(t.deviation_m)) << k;
    if (!std::isnan(s.deviation_m)) {
      EXPECT_EQ(s.deviation_m, t.deviation_m) << k;
    }
    EXPECT_EQ(s.past.valid, t.past.valid) << k;
    EXPECT_EQ(s.future_valid, t.future_valid) << k;
    for (std::size_t h = 0; h < s.past.states.size(); ++h) {
      const StateRow &p = s.past.states[h], &q = t.past.states[h];
      EXPECT_TRUE(p.x_m == q.x_m && p.y_m == q.y_m && p.heading_rad == q.heading_rad && p.vx_mps == q.vx_mps && p.length_m == q.length_m)
          << s.agent_id << " step " << h;
      EXPECT_NEAR(p.speed_mps, q.speed_mps, 1e-5 * (1.0 + p.speed_mps)) << s.agent_id << " step " << h;
    }
    for (std::size_t f = 0; f < s.future.size(); ++f) EXPECT_TRUE(s.future[f].x_m == t.future[f].x_m && s.future[f].y_m == t.future[f].y_m);
    ASSERT_EQ(s.neighbours.size(), t.neighbours.size()) << s.agent_id;
    for (std::size_t n = 0; n < s.neighbours.size(); ++n) EXPECT_EQ(s.neighbours[n].id, t.neighbours[n].id);
  }
  // The signals come back for every exported link, WOMD's GO standing for SUMO's minor green too.
  ASSERT_EQ(a.signals.size(), 1u);
  ASSERT_EQ(b.signals.size(), 1u);
  const DatasetSignals &sa = a.signals[0], &sb = b.signals[0];
  EXPECT_EQ(sa.times_s, sb.times_s);
  std::map<std::pair<std::string, std::string>, std::size_t> original;
  for (std::size_t l = 0; l < sa.links.size(); ++l) original.emplace(std::pair(sa.links[l].from_lane, sa.links[l].to_lane), l);
  EXPECT_GT(sb.links.size(), sa.links.size() / 2);
  for (std::size_t l = 0; l < sb.links.size(); ++l) {
    const auto it = original.find({sb.links[l].from_lane, sb.links[l].to_lane});
    ASSERT_NE(it, original.end()) << sb.links[l].from_lane << " -> " << sb.links[l].to_lane;
    for (std::size_t t = 0; t < sb.times_s.size(); ++t) {
      const char was = sa.states[t * sa.links.size() + it->second], is = sb.states[t * sb.links.size() + l];
      EXPECT_EQ(was == 'g' ? 'G' : was, is) << sb.links[l].from_lane << " at " << sb.times_s[t];
    }
  }
  for (const std::string p : {"cv", "intent-kinematic"}) {
    expect_same_metrics(eval(kDataset, {"--predictor", p}, "a_" + p), eval(back.string(), {"--predictor", p}, "b_" + p), 1e-5);
  }
  // Without the labels: one run per scenario, WOMD's ids; exported again, the same scenario ids.
  const auto foreign = dir / "foreign.h5";
  ASSERT_EQ(cli({"import", "womd", (out / "womd.tfrecord-00000-of-00001").string(), "--no-labels", "-o", foreign.string(), "-q"}).exit_code, 0);
  const Dataset f = read_dataset(foreign);
  ASSERT_EQ(f.runs.size(), 3u);
  EXPECT_EQ(f.runs[0].scenario, "womd:grid_small-seed1-t100");
  ASSERT_EQ(cli({"export", "womd", foreign.string(), "-o", (dir / "again").string(), "-q"}).exit_code, 0);
  const Json labels = Json::parse(read_file_bytes(dir / "again" / "labels.json"));
  EXPECT_TRUE(labels["scenarios"].contains("grid_small-seed1-t100")) << labels["scenarios"].dump().substr(0, 300);
}

TEST_F(Womd, ASubmissionWrittenInPythonScoresAsOurConstantVelocity) {
  // tests/tools/womd_cv_submission.py reads the exported records with protobuf's Python classes and writes
  // constant velocity at 2 Hz; eval joins the points to 10 Hz. Constant velocity is a line, so the
  // metrics agree with our cv to float rounding.
  const auto out = exported();
  const auto sub = dir / "cv.bin";
  const ProcessResult w = run_process({"/usr/bin/python3", kTools + "womd_cv_submission.py", out.string(), sub.string()}, {.check = false});
  ASSERT_EQ(w.exit_code, 0) << w.stderr_text;
  expect_same_metrics(eval(kDataset, {"--predictor", "cv"}, "cv"), eval(kDataset, {"--predictions", sub.string()}, "sub"), 1e-4);
  // Three modes, the constant-velocity one with the highest confidence: it ranks first.
  const auto three = dir / "three.bin";
  ASSERT_EQ(run_process({"/usr/bin/python3", kTools + "womd_cv_submission.py", out.string(), three.string(), "--modes", "3"}, {.check = false}).exit_code, 0);
  const Json m = eval(kDataset, {"--predictions", three.string()}, "three");
  EXPECT_LE(m["overall"]["min_fde_m"].get<double>(), eval(kDataset, {"--predictor", "cv"}, "cv2")["overall"]["min_fde_m"].get<double>() + 1e-4);
  // A target without a prediction is refused by name, and nothing is written.
  const auto partial = dir / "partial.bin";
  ASSERT_EQ(run_process({"/usr/bin/python3", kTools + "womd_cv_submission.py", out.string(), partial.string(), "--drop-object"}, {.check = false}).exit_code, 0);
  const ProcessResult r = cli({"eval", kDataset, "--predictions", partial.string(), "-q", "--no-plots", "-o", (dir / "partial").string()});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.stderr_text.find("scenario grid_small-seed1-t100: no prediction for object"), std::string::npos) << r.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "partial" / "metrics.json"));
  // A scenario file is no submission.
  const ProcessResult s = cli({"eval", kDataset, "--predictions", (out / "labels.json").string(), "-q", "--no-plots", "-o", (dir / "s").string()});
  EXPECT_NE(s.exit_code, 0);
  EXPECT_NE(s.stderr_text.find("labels.json: not a waymo.open_dataset.MotionChallengeSubmission"), std::string::npos) << s.stderr_text;
}

TEST_F(Womd, BadInputIsNamedByFileRecordAndFieldAndWritesNothing) {
  const auto out = exported();
  const std::string shard = read_file_bytes(out / "womd.tfrecord-00000-of-00001");
  const std::vector<std::string_view> records = womd::split_records(shard, "shard");
  ASSERT_EQ(records.size(), 3u);
  const auto expect_refused = [&](const std::string& name, const std::string& bytes, const std::string& message) {
    const auto file = test::write_text(dir, name, bytes);
    const auto data = dir / (name + ".h5");
    const ProcessResult r = cli({"import", "womd", file.string(), "--no-labels", "-o", data.string(), "-q"});
    EXPECT_NE(r.exit_code, 0) << name;
    EXPECT_NE(r.stderr_text.find(file.string() + ": " + message), std::string::npos) << name << ": " << r.stderr_text;
    EXPECT_FALSE(std::filesystem::exists(data)) << name;
  };
  expect_refused("truncated", shard.substr(0, shard.size() - 10), "record 2 at byte");
  std::string flipped = shard;
  flipped[static_cast<std::size_t>(records[1].data() - shard.data()) + 5] ^= 0x10;
  expect_refused("flipped", flipped, "record 1 at byte " + std::to_string(records[1].data() - shard.data() - 12) + ": data CRC mismatch");
  // Another proto in the frames: a submission.
  pb::MotionChallengeSubmission sub;
  sub.set_submission_type(pb::MotionChallengeSubmission::MOTION_PREDICTION);
  sub.add_scenario_predictions()->set_scenario_id("x");
  std::string other;
  womd::append_record(other, sub.SerializeAsString());
  expect_refused("other", other, "record 0: not a waymo.open_dataset.Scenario");
  // A scenario with nothing to predict.
  pb::Scenario s;
  ASSERT_TRUE(s.ParseFromArray(records[0].data(), static_cast<int>(records[0].size())));
  s.clear_tracks_to_predict();
  std::string empty;
  womd::append_record(empty, s.SerializeAsString());
  expect_refused("nothing", empty, "record 0 (scenario grid_small-seed1-t100): tracks_to_predict is empty");
  // A track whose states are cut short.
  ASSERT_TRUE(s.ParseFromArray(records[0].data(), static_cast<int>(records[0].size())));
  s.mutable_tracks(2)->mutable_states()->RemoveLast();
  std::string cut;
  womd::append_record(cut, s.SerializeAsString());
  expect_refused("cut", cut, "record 0 (scenario grid_small-seed1-t100): tracks[2]: has 90 states, not 91");
  // Labels that do not fit the records: the scene and the labels file are named.
  Json labels = Json::parse(read_file_bytes(out / "labels.json"));
  labels["scenarios"]["grid_small-seed1-t100"]["track_ids"] = Json::array();
  const auto bad_labels = test::write_text(dir, "bad_labels.json", labels.dump());
  const ProcessResult l = cli({"import", "womd", (out / "womd.tfrecord-00000-of-00001").string(), "--labels", bad_labels.string(), "-o",
                               (dir / "l.h5").string(), "-q"});
  EXPECT_NE(l.exit_code, 0);
  EXPECT_NE(l.stderr_text.find("record 0 (scenario grid_small-seed1-t100): its entry in " + bad_labels.string()), std::string::npos) << l.stderr_text;
  EXPECT_FALSE(std::filesystem::exists(dir / "l.h5"));
  // A map with no lane: no lane graph for the intents.
  ASSERT_TRUE(s.ParseFromArray(records[0].data(), static_cast<int>(records[0].size())));
  s.clear_map_features();
  std::string no_map;
  womd::append_record(no_map, s.SerializeAsString());
  expect_refused("no_map", no_map, "record 0 (scenario grid_small-seed1-t100): map_features: ");
}

TEST_F(Womd, AnAllWayStopJunctionGetsAStopSignOnEachLaneIntoItAndTheSideLinesLieWhereTheLanesEnd) {
  // Four two-lane arms into an all-way stop: netconvert gives its links SUMO's state 'w'; each
  // incoming lane gets a stop sign at its end. check_womd.py checks every side line's distance.
  const auto scenario = test::plain_road_scenario(
      dir,
      "<nodes><node id=\"W\" x=\"-120\" y=\"0\"/><node id=\"C\" x=\"0\" y=\"0\" type=\"allway_stop\"/><node id=\"E\" x=\"120\" y=\"0\"/>"
      "<node id=\"S\" x=\"0\" y=\"-120\"/><node id=\"N\" x=\"0\" y=\"120\"/></nodes>",
      "<edges><edge id=\"WC\" from=\"W\" to=\"C\" numLanes=\"2\"/><edge id=\"CW\" from=\"C\" to=\"W\" numLanes=\"2\"/>"
      "<edge id=\"EC\" from=\"E\" to=\"C\" numLanes=\"2\"/><edge id=\"CE\" from=\"C\" to=\"E\" numLanes=\"2\"/>"
      "<edge id=\"SC\" from=\"S\" to=\"C\" numLanes=\"2\"/><edge id=\"CS\" from=\"C\" to=\"S\" numLanes=\"2\"/>"
      "<edge id=\"NC\" from=\"N\" to=\"C\" numLanes=\"2\"/><edge id=\"CN\" from=\"C\" to=\"N\" numLanes=\"2\"/></edges>",
      "<routes><vehicle id=\"a\" depart=\"0\"><route edges=\"WC CE\"/></vehicle>"
      "<vehicle id=\"b\" depart=\"0\"><route edges=\"SC CN\"/></vehicle></routes>",
      20, ", fillet_corners: false");
  const auto data = dir / "stop.h5";
  const ProcessResult r = cli({"record", scenario.string(), "-q", "--cache", (dir / "cache").string(), "-o", data.string()});
  ASSERT_EQ(r.exit_code, 0) << r.stderr_text;
  const auto out = dir / "womd_stop";
  ASSERT_EQ(cli({"export", "womd", data.string(), "-o", out.string(), "-q"}).exit_code, 0);
  const ProcessResult check = run_process({"/usr/bin/python3", kTools + "check_womd.py", data.string(), out.string()}, {.check = false});
  EXPECT_EQ(check.exit_code, 0) << check.stdout_text << check.stderr_text;
  const std::string shard = read_file_bytes(out / "womd.tfrecord-00000-of-00001");
  pb::Scenario s;
  ASSERT_TRUE(s.ParseFromString(std::string(womd::split_records(shard, "shard").at(0))));
  int stops = 0, edges = 0, centre = 0, broken = 0;
  for (const pb::MapFeature& f : s.map_features()) {
    stops += f.has_stop_sign();
    edges += f.has_road_edge();
    centre += f.has_road_line() && f.road_line().type() == pb::RoadLine::TYPE_SOLID_DOUBLE_YELLOW;
    broken += f.has_road_line() && f.road_line().type() == pb::RoadLine::TYPE_BROKEN_SINGLE_WHITE;
  }
  EXPECT_EQ(stops, 8) << "two lanes on each of the four roads in";
  EXPECT_EQ(edges, 8) << "the right side of each of the eight one-way halves";
  EXPECT_EQ(centre, 4) << "one centre line per two-way road, written once";
  EXPECT_EQ(broken, 8) << "between the two lanes of each half";
}

}  // namespace
}  // namespace intentloop
