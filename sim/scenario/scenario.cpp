#include "sim/scenario/scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>

#include "bridge/sumo/process.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "common/atomic_file.hpp"
#include "common/content_hash.hpp"
#include "common/time_base.hpp"
#include "common/yaml_fields.hpp"
#include "sim/scenario/net_fillet.hpp"
#include "sim/scenario/net_turnarounds.hpp"
#include "sim/scenario/net_wait_points.hpp"

namespace intentloop {

using Fields = YamlFields<ScenarioError>;
namespace {


// $SUMO_HOME and ${SUMO_HOME} are expanded; relative paths are taken from the scenario's folder.
std::filesystem::path resolve_path(const std::string& text, const std::filesystem::path& base) {
  std::string s = text;
  for (const std::string token : {"${SUMO_HOME}", "$SUMO_HOME"}) {
    for (std::size_t pos; (pos = s.find(token)) != std::string::npos;) s.replace(pos, token.size(), sumo_home().string());
  }
  std::filesystem::path p(s);
  return p.is_absolute() ? p : base / p;
}

ClassDemand read_demand(Fields& demand, const std::string& key, const std::filesystem::path& base) {
  ClassDemand d;
  if (!demand.has(key)) {
    demand.take(key);
    return d;
  }
  Fields f = demand.child(key);
  d.period_s = f.positive("period", 0.0, true);
  d.min_distance_m = f.positive("min_distance", 0.0, true);
  const YAML::Node routes = f.take("routes");
  if (routes) {
    if (!routes.IsSequence()) f.fail(routes, "'" + f.name("routes") + "' must be a list of route files");
    for (const auto& r : routes) {
      const auto path = resolve_path(r.as<std::string>(), base);
      if (!std::filesystem::exists(path)) f.fail(r, "route file '" + path.string() + "' does not exist");
      d.route_files.push_back(std::filesystem::absolute(path).lexically_normal());  // the sumocfg lives elsewhere
    }
  }
  if (d.period_s > 0.0 && !d.route_files.empty()) {
    f.fail(routes, "'" + f.name("routes") + "' and '" + f.name("period") + "' exclude each other");
  }
  f.finish();
  return d;
}

std::string fmt(double v) {
  std::ostringstream out;
  out << std::setprecision(17) << v;
  return out.str();
}

// Junction geometry every net is compiled with, generated or shipped (a
// shipped net's own header would otherwise restore its settings; the Bologna
// nets ship with corner detail 0 and no turn-speed limit, so SUMO's drivers
// take right angles at full speed). Turns get round corners and finely
// sampled internal lanes, and drivers slow to 5.5 m/s2 of lateral
// acceleration through them (netconvert's default). A left-turner waits
// inside the junction at its internal junction, placed by default for a
// crossing vehicle 3 m wide instead of netconvert's 1.8
// (`network.internal_junction_vehicle_width`): at 1.8 m the waiting car's
// front corner reached into the oncoming through lane on the OSM nets, where
// a car with a body (ours, and the ego) could not pass, and both waited for
// each other for good (issue 37; Berlin seeds 2, 6 and 7).
// One decimal where it is exact ("3.0", as the nets compiled before this key
// had in their headers), else every digit.
std::string option_value(double v) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(1) << v;
  return std::stod(out.str()) == v ? out.str() : fmt(v);
}

std::vector<std::string> junction_geometry_args(const NetworkSpec& n) {
  return {"--junctions.corner-detail",
          "5",
          "--junctions.internal-link-detail",
          "20",
          "--junctions.limit-turn-speed",
          "4.0",
          "--internal-junctions.vehicle-width",
          option_value(n.internal_junction_vehicle_width_m)};
}

std::map<std::string, std::string> tool_env() { return {{"SUMO_HOME", sumo_home().string()}}; }

// netconvert on the SUMO net `in` with `extra` options and every net's junction geometry, into `out`.
void reconvert_net(const NetworkSpec& n, const std::filesystem::path& in, const std::vector<std::string>& extra,
                   const std::filesystem::path& out) {
  std::vector<std::string> argv = {"netconvert", "--sumo-net-file", in.string()};
  argv.insert(argv.end(), extra.begin(), extra.end());
  const std::vector<std::string> geometry = junction_geometry_args(n);
  argv.insert(argv.end(), geometry.begin(), geometry.end());
  argv.insert(argv.end(), {"--output-file", out.string()});
  run_process(argv, {.environment = tool_env()});
}

// Each car link waits inside a junction where its front clears its foes' paths
// (sim/scenario/net_wait_points.hpp): `out` compiled again with those points.
void clear_wait_points(const NetworkSpec& n, const std::filesystem::path& out) {
  const std::filesystem::path moves(out.string() + ".wait.con.xml"), moved(out.string() + ".moved.net.xml");
  if (write_clear_wait_points(out, moves) > 0) {
    reconvert_net(n, out, {"--connection-files", moves.string()}, moved);
    std::filesystem::rename(moved, out);
  }
  std::filesystem::remove(moves);
}

std::string network_key(const NetworkSpec& n) {
  std::ostringstream k;
  for (const std::string& arg : junction_geometry_args(n)) k << arg << ' ';
  k << "gen=" << n.generate << ";size=" << n.size << ";len=" << fmt(n.block_length_m) << ";circles=" << n.circles
    << ";lanes=" << n.lanes << ";jt=" << n.junction_type << ";sw=" << n.sidewalks << ";bike=" << n.bike_lanes
    << ";cross=" << n.crossings << ";turn=" << n.turn_lanes << ";ta=" << n.turnarounds << ";speed=" << fmt(n.speed_mps)
    << ";file=" << n.file.string() << ";esw=" << n.enrich_sidewalks << ";ecr=" << n.enrich_crossings
    << ";eop=" << n.enrich_opposites << ";fillet=" << n.fillet_corners << ";wait=clear";
  return k.str();
}

// Builds `final_dir` by calling `fill(tmp_dir)`; renamed into place only on success.
void build_folder(const std::filesystem::path& final_dir, const std::function<void(const std::filesystem::path&)>& fill) {
  if (std::filesystem::exists(final_dir)) return;
  const auto tmp = temporary_sibling(final_dir);
  std::filesystem::create_directories(tmp);
  try {
    fill(tmp);
    std::error_code ec;
    std::filesystem::rename(tmp, final_dir, ec);
    if (ec) {
      // Another process built it first: theirs is as good as ours.
      std::filesystem::remove_all(tmp);
      if (!std::filesystem::exists(final_dir)) throw std::filesystem::filesystem_error("rename", tmp, final_dir, ec);
    }
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove_all(tmp, ignored);
    throw;
  }
}

void build_net(const NetworkSpec& n, const std::filesystem::path& out) {
  std::filesystem::path net = out;
  if (!n.generate.empty()) {
    std::vector<std::string> argv = {"netgenerate"};
    if (n.generate == "grid") {
      argv.insert(argv.end(), {"--grid", "--grid.number", std::to_string(n.size), "--grid.length", fmt(n.block_length_m)});
    } else if (n.generate == "spider") {
      argv.insert(argv.end(), {"--spider", "--spider.arm-number", std::to_string(n.size), "--spider.circle-number",
                               std::to_string(n.circles), "--spider.space-radius", fmt(n.block_length_m)});
    } else {
      argv.insert(argv.end(), {"--rand", "--rand.iterations", std::to_string(n.size), "--rand.min-distance",
                               fmt(n.block_length_m), "--rand.grid", "--seed", "1"});
    }
    argv.insert(argv.end(), {"--default.lanenumber", std::to_string(n.lanes), "--default.speed", fmt(n.speed_mps),
                             "--default-junction-type", n.junction_type});
    if (n.sidewalks) argv.push_back("--sidewalks.guess");
    if (n.bike_lanes) argv.push_back("--bikelanes.guess");
    if (n.crossings) argv.push_back("--crossings.guess");
    if (n.turn_lanes > 0) argv.insert(argv.end(), {"--turn-lanes", std::to_string(n.turn_lanes)});
    if (!n.turnarounds) argv.push_back("--no-turnarounds");
    const std::vector<std::string> geometry = junction_geometry_args(n);
    argv.insert(argv.end(), geometry.begin(), geometry.end());
    argv.insert(argv.end(), {"--output-file", out.string()});
    run_process(argv, {.environment = tool_env()});
    net = out;
  }
  if (n.generate.empty() || n.enrich_sidewalks || n.enrich_crossings || n.enrich_opposites) {
    std::filesystem::path in = n.generate.empty() ? n.file : std::filesystem::path(out.string() + ".plain.net.xml");
    if (!n.generate.empty()) std::filesystem::rename(out, in);
    if (n.fillet_corners) {
      const std::filesystem::path rounded(out.string() + ".rounded.net.xml");
      fillet_net_edges(in, rounded);
      if (!n.generate.empty()) std::filesystem::remove(in);
      in = rounded;
    }
    std::vector<std::string> extra;
    const std::filesystem::path deletions(out.string() + ".turnarounds.con.xml");
    if (n.generate.empty() && !n.turnarounds) {
      write_turnaround_deletions(in, deletions);
      extra.insert(extra.end(), {"--connection-files", deletions.string()});
    }
    if (n.enrich_sidewalks) extra.push_back("--sidewalks.guess");
    if (n.enrich_crossings) extra.push_back("--crossings.guess");
    if (n.enrich_opposites) extra.push_back("--opposites.guess");
    reconvert_net(n, in, extra, out);
    if (!n.generate.empty() || n.fillet_corners) std::filesystem::remove(in);
    std::filesystem::remove(deletions);
  }
  clear_wait_points(n, out);
}

void build_demand(const Scenario& s, std::uint64_t seed, const std::filesystem::path& net, const std::filesystem::path& dir,
                  std::vector<std::filesystem::path>& route_files) {
  struct ClassRun {
    const ClassDemand* demand;
    const char* name;
    std::vector<std::string> extra;
  };
  const std::vector<ClassRun> runs = {
      // --remove-loops: a random trip that starts (or ends) facing away from
      // its goal is routed through a turnaround on the spot, a half circle of a
      // lane's width that no 5 m car can drive; its body swept across the
      // cars behind it (Berlin: 291 of 556 routes, most of its SUMO-own
      // collisions). With it the trip starts after (ends before) the turn.
      {&s.vehicle, "vehicle", {"--vehicle-class", "passenger", "--vclass", "passenger", "--prefix", "veh", "--remove-loops"}},
      {&s.cyclist, "cyclist", {"--vehicle-class", "bicycle", "--vclass", "bicycle", "--prefix", "bike", "--remove-loops"}},
      {&s.pedestrian, "pedestrian", {"--pedestrians", "--prefix", "ped"}},
  };
  const auto random_trips = (sumo_home() / "tools/randomTrips.py").string();
  int stream = 0;
  for (const ClassRun& run : runs) {
    ++stream;
    if (!run.demand->route_files.empty()) {
      for (const auto& r : run.demand->route_files) route_files.push_back(r);
      continue;
    }
    if (!(run.demand->period_s > 0.0)) continue;
    const auto routes = dir / (std::string(run.name) + ".rou.xml");
    std::vector<std::string> argv = {system_python(), random_trips, "--net-file", net.string(),
                                     "--route-file", routes.string(), "--output-trip-file",
                                     (dir / (std::string(run.name) + ".trips.xml")).string(), "--begin", "0", "--end",
                                     fmt(s.duration_s), "--period", fmt(run.demand->period_s), "--seed",
                                     // Each class its own stream, so adding cyclists leaves the cars unchanged.
                                     std::to_string(seed * 3 + static_cast<std::uint64_t>(stream)), "--validate"};
    if (run.demand->min_distance_m > 0.0) argv.insert(argv.end(), {"--min-distance", fmt(run.demand->min_distance_m)});
    argv.insert(argv.end(), run.extra.begin(), run.extra.end());
    run_process(argv, {.working_directory = dir, .environment = tool_env()});
    if (!std::filesystem::exists(routes)) {
      throw ScenarioError(s.source.string() + ": randomTrips wrote no routes for " + run.name + " (no valid trips on this net?)");
    }
    route_files.push_back(routes);
  }
}

// What of the ego changes SUMO's inputs (the planner's constants do not).
std::string ego_key(const EgoSpec& e) {
  std::string k = "ego=1;vclass=" + e.vclass + ";depart=" + fmt(e.depart_s) + ";size=" + fmt(e.length_m) + "x" + fmt(e.width_m) +
                  ";from=" + e.from + ";to=" + e.to + ";route=";
  for (const std::string& edge : e.route) k += edge + " ";
  if (e.cut_in) {
    k += ";cut_in=" + fmt(e.cut_in->depart_after_ego_s) + ":";
    for (const std::string& edge : e.cut_in->edges) k += edge + " ";
  }
  return k;
}

// ego.rou.xml: the ego's type and its route (or trip), after checking its edges exist.
std::filesystem::path write_ego_routes(const Scenario& s, const std::filesystem::path& net_file, const std::filesystem::path& dir) {
  const EgoSpec& e = *s.ego;
  const SumoNet net = load_sumo_net(net_file);
  std::set<std::string> edges;
  for (const Lane& l : net.graph.lanes()) edges.insert(l.edge_id);
  std::vector<std::string> named = e.route;
  if (named.empty()) named = {e.from, e.to};
  for (const std::string& edge : named) {
    if (!edges.contains(edge)) {
      throw ScenarioError(s.source.string() + ":" + std::to_string(e.route_line) + ": 'ego' names edge '" + edge +
                          "', which the net " + net_file.string() + " does not have");
    }
  }
  std::ostringstream x;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<routes>\n"
    << "  <vType id=\"intentloop_ego\" vClass=\"" << e.vclass << "\" length=\"" << fmt(e.length_m) << "\" width=\""
    << fmt(e.width_m) << "\" minGap=\"" << fmt(e.planner.min_gap_m) << "\" color=\"1,0,0\"/>\n";
  const std::string common = std::string(" id=\"") + kEgoId + "\" type=\"intentloop_ego\" depart=\"" + fmt(e.depart_s) +
                             "\" departLane=\"best\" departSpeed=\"0\"";
  if (!e.route.empty()) {
    std::string list;
    for (const std::string& edge : e.route) list += (list.empty() ? "" : " ") + edge;
    x << "  <vehicle" << common << ">\n    <route edges=\"" << list << "\"/>\n  </vehicle>\n";
  } else {
    x << "  <trip" << common << " from=\"" << e.from << "\" to=\"" << e.to << "\"/>\n";
  }
  if (e.cut_in) {
    // Leftmost car lane of its first edge: it overtakes the ego there before it cuts in.
    int left = -1;
    for (const Lane& l : net.graph.lanes()) {
      if (l.edge_id == e.cut_in->edges.front() && l.vclasses.contains(VClass::passenger)) left = std::max(left, l.index);
    }
    for (const std::string& edge : e.cut_in->edges) {
      if (!edges.contains(edge)) {
        throw ScenarioError(s.source.string() + ": 'ego.events.cut_in.edges' names edge '" + edge + "', which the net does not have");
      }
    }
    std::string list;
    for (const std::string& edge : e.cut_in->edges) list += (list.empty() ? "" : " ") + edge;
    x << "  <vehicle id=\"" << kCutInId << "\" type=\"intentloop_ego\" depart=\"" << fmt(e.depart_s + e.cut_in->depart_after_ego_s)
      << "\" departLane=\"" << left << "\" departSpeed=\"max\" color=\"1,0.5,0\">\n    <route edges=\"" << list << "\"/>\n  </vehicle>\n";
  }
  x << "</routes>\n";
  const auto path = dir / "ego.rou.xml";
  write_file_atomically(path, x.str());
  return path;
}

}  // namespace

namespace {

double probability(Fields& f, const std::string& key, double fallback) {
  const double v = f.positive(key, fallback, true);
  if (v > 1.0) f.fail(f.take(key), "'" + f.name(key) + "' is a probability, at most 1");
  return v;
}

// The proposal planner's keys (sim/ego/pdm_planner.hpp, sim/ego/EGO.md).
void read_proposal_planner(Fields& f, PlannerParams& p) {
  const std::string kind = f.get<std::string>("kind", to_string(p.kind));
  if (kind == "pdm") p.kind = PlannerKind::pdm;
  else if (kind == "conflict-stop") p.kind = PlannerKind::conflict_stop;
  else f.fail(f.take("kind"), "'" + f.name("kind") + "' must be pdm or conflict-stop, got '" + kind + "'");
  if (const YAML::Node fractions = f.take("speed_fractions")) {
    if (!fractions.IsSequence() || fractions.size() == 0) f.fail(fractions, "'" + f.name("speed_fractions") + "' must be a non-empty list");
    p.speed_fractions.clear();
    for (const auto& v : fractions) {
      const double x = v.as<double>();
      if (!(x > 0.0 && x <= 1.0)) f.fail(v, "'" + f.name("speed_fractions") + "' holds fractions in (0, 1], got " + v.Scalar());
      p.speed_fractions.push_back(x);
    }
  }
  if (const YAML::Node offsets = f.take("lateral_offsets")) {
    if (!offsets.IsSequence()) f.fail(offsets, "'" + f.name("lateral_offsets") + "' must be a list of offsets in m (left positive), [] for none");
    p.lateral_offsets_m.clear();
    for (const auto& v : offsets) {
      const double x = v.as<double>();
      // Beyond half a narrow lane pair SUMO would put the ego's centre on the neighbour lane.
      if (!(x != 0.0 && std::abs(x) <= 1.5)) f.fail(v, "'" + f.name("lateral_offsets") + "' holds non-zero offsets within ±1.5 m, got " + v.Scalar());
      p.lateral_offsets_m.push_back(x);
    }
  }
  p.lateral_ramp_s = f.positive("lateral_ramp", p.lateral_ramp_s);
  p.lateral_ramp_min_m = f.positive("lateral_ramp_min", p.lateral_ramp_min_m);
  p.lateral_into_next_lane = f.get<bool>("lateral_into_next_lane", p.lateral_into_next_lane);
  p.lateral_switch_gain = f.positive("lateral_switch_gain", p.lateral_switch_gain, true);
  if (p.lateral_switch_gain > 1.0) f.fail(f.take("lateral_switch_gain"), "'" + f.name("lateral_switch_gain") + "' is a share of the score, at most 1");
  p.proposal_horizon_s = f.positive("proposal_horizon", p.proposal_horizon_s);
  if (p.proposal_horizon_s > kFutureSteps * kStepLength_s + 1e-9) f.fail(f.take("proposal_horizon"), "'" + f.name("proposal_horizon") + "' must be at most 8 s");
  p.risk_budget = probability(f, "risk_budget", p.risk_budget);
  p.yielding_mode_weight = probability(f, "yielding_mode_weight", p.yielding_mode_weight);
  p.contingency_s = f.positive("contingency", p.contingency_s, true);
  p.contingency_p_min = probability(f, "contingency_p_min", p.contingency_p_min);
  p.agent_comfortable_decel_mps2 = f.positive("agent_comfortable_decel", p.agent_comfortable_decel_mps2);
  p.emergency_time_s = f.positive("emergency_time", p.emergency_time_s, true);
  p.ttc_bound_s = f.positive("ttc_bound", p.ttc_bound_s);
  p.comfort_max_accel_mps2 = f.positive("comfort_max_accel", p.comfort_max_accel_mps2);
  p.comfort_max_decel_mps2 = f.positive("comfort_max_decel", p.comfort_max_decel_mps2);
  p.comfort_max_jerk_mps3 = f.positive("comfort_max_jerk", p.comfort_max_jerk_mps3);
  p.progress_weight = f.positive("progress_weight", p.progress_weight, true);
  p.ttc_weight = f.positive("ttc_weight", p.ttc_weight, true);
  p.comfort_weight = f.positive("comfort_weight", p.comfort_weight, true);
  if (p.progress_weight + p.ttc_weight + p.comfort_weight <= 0.0) f.fail(f.take("progress_weight"), "the proposal score's weights sum to 0");
  p.min_progress_m = f.positive("min_progress", p.min_progress_m, true);
}

}  // namespace

PlannerParams read_planner(Fields& f) {
  PlannerParams p;
  p.max_accel_mps2 = f.positive("max_accel", p.max_accel_mps2);
  p.comfortable_decel_mps2 = f.positive("comfortable_decel", p.comfortable_decel_mps2);
  p.time_headway_s = f.positive("time_headway", p.time_headway_s, true);
  p.min_gap_m = f.positive("min_gap", p.min_gap_m, true);
  p.accel_exponent = f.positive("accel_exponent", p.accel_exponent);
  p.speed_limit_factor = f.positive("speed_limit_factor", p.speed_limit_factor);
  p.corner_lateral_accel_mps2 = f.positive("corner_lateral_accel", p.corner_lateral_accel_mps2, true);
  p.horizon_s = f.positive("horizon", p.horizon_s);
  if (p.horizon_s > kFutureSteps * kStepLength_s + 1e-9) f.fail(f.take("horizon"), "'" + f.name("horizon") + "' must be at most 8 s");
  p.conflict_margin_m = f.positive("conflict_margin", p.conflict_margin_m, true);
  p.lateral_margin_m = f.positive("lateral_margin", p.lateral_margin_m, true);
  p.p_min = f.positive("p_min", p.p_min, true);
  if (p.p_min > 1.0) f.fail(f.take("p_min"), "'" + f.name("p_min") + "' is a probability, at most 1");
  p.near_radius_m = f.positive("near_radius", p.near_radius_m);
  p.max_decel_mps2 = f.positive("max_decel", p.max_decel_mps2);
  p.max_jerk_mps3 = f.positive("max_jerk", p.max_jerk_mps3);
  p.stop_buffer_m = f.positive("stop_buffer", p.stop_buffer_m, true);
  read_proposal_planner(f, p);
  f.finish();
  return p;
}

void read_ego_route(Fields& f, const YAML::Node& node, EgoSpec& e) {
  const YAML::Node route = f.take("route");
  const bool has_route = static_cast<bool>(route), has_od = f.has("from") || f.has("to");
  if (has_route == has_od) f.fail(node, "'ego' needs either 'route' (a list of edges) or both 'from' and 'to'");
  if (has_route) {
    if (!route.IsSequence() || route.size() == 0) f.fail(route, "'ego.route' must be a non-empty list of edge ids");
    for (const auto& edge : route) e.route.push_back(edge.as<std::string>());
    e.route_line = route.Mark().line + 1;
  } else {
    e.from = f.get<std::string>("from", "");
    e.to = f.get<std::string>("to", "");
    if (e.from.empty() || e.to.empty()) f.fail(node, "'ego' needs both 'from' and 'to'");
    e.route_line = f.take("from").Mark().line + 1;
  }
}

CutInSpec read_cut_in(Fields& events, Fields& ego_fields, const EgoSpec& e) {
  const YAML::Node cut_in = events.take("cut_in");
  CutInSpec c;
  c.after_s = -1.0;
  if (!cut_in.IsNull()) {
    Fields ci = events.child("cut_in");
    c.after_s = ci.has("after") ? ci.positive("after", 0.0, true) : -1.0;
    c.min_gap_m = ci.positive("min_gap", c.min_gap_m, true);
    c.max_gap_m = ci.positive("max_gap", c.max_gap_m);
    c.min_ego_speed_mps = ci.positive("min_ego_speed", c.min_ego_speed_mps, true);
    c.min_speed_mps = ci.positive("min_speed", c.min_speed_mps, true);
    c.depart_after_ego_s = ci.positive("depart_after_ego", c.depart_after_ego_s, true);
    if (const YAML::Node edges = ci.take("edges")) {
      if (!edges.IsSequence() || edges.size() == 0) ci.fail(edges, "'ego.events.cut_in.edges' must be a non-empty list of edge ids");
      for (const auto& edge : edges) c.edges.push_back(edge.as<std::string>());
    }
    c.window_s = ci.positive("window", c.window_s);
    if (c.max_gap_m <= c.min_gap_m) ci.fail(cut_in, "'ego.events.cut_in.max_gap' must exceed 'min_gap'");
    ci.finish();
  }
  if (c.edges.empty()) {
    if (e.route.empty()) ego_fields.fail(cut_in, "'ego.events.cut_in' needs 'edges' when the ego has 'from' and 'to'");
    c.edges.assign(e.route.begin(), e.route.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(2, e.route.size())));
  }
  return c;
}

// An event aimed at the ego from `min_m` to `max_m` ahead (oncoming U-turn, red-light runner).
std::optional<AimedEventSpec> read_aimed_event(Fields& events, const char* key, double min_m, double max_m) {
  if (!events.has(key)) {
    events.take(key);
    return std::nullopt;
  }
  AimedEventSpec a{0.0, min_m, max_m, 10.0};
  if (events.take(key).IsNull()) return a;
  Fields ev = events.child(key);
  a.after_s = ev.positive("after", a.after_s, true);
  a.min_distance_m = ev.positive("min_distance", a.min_distance_m, true);
  a.max_distance_m = ev.positive("max_distance", a.max_distance_m);
  a.window_s = ev.positive("window", a.window_s);
  if (a.max_distance_m <= a.min_distance_m) ev.fail(events.take(key), "'" + ev.name("max_distance") + "' must exceed 'min_distance'");
  ev.finish();
  return a;
}

std::optional<JaywalkerSpec> read_jaywalker(Fields& events) {
  if (!events.has("jaywalker")) {
    events.take("jaywalker");
    return std::nullopt;
  }
  JaywalkerSpec j;
  if (events.take("jaywalker").IsNull()) return j;
  Fields jw = events.child("jaywalker");
  j.after_s = jw.positive("after", j.after_s, true);
  j.distance_m = jw.positive("distance", j.distance_m);
  j.speed_mps = jw.positive("speed", j.speed_mps);
  if (j.speed_mps > 3.0) jw.fail(events.take("jaywalker"), "'" + jw.name("speed") + "' must be at most 3 m/s (a pedestrian's)");
  j.beyond_m = jw.positive("beyond", j.beyond_m, true);
  j.min_ego_speed_mps = jw.positive("min_ego_speed", j.min_ego_speed_mps, true);
  j.window_s = jw.positive("window", j.window_s);
  jw.finish();
  return j;
}

void read_ego_events(Fields& f, EgoSpec& e) {
  if (!f.has("events")) {
    f.take("events");
    return;
  }
  Fields events = f.child("events");
  if (events.has("cut_in")) e.cut_in = read_cut_in(events, f, e);
  e.oncoming_uturn = read_aimed_event(events, "oncoming_uturn", 25.0, 70.0);
  e.red_light_runner = read_aimed_event(events, "red_light_runner", 10.0, 50.0);
  e.jaywalker = read_jaywalker(events);
  events.finish();
}

EgoSpec read_ego(Fields& f, const YAML::Node& node) {
  EgoSpec e;
  read_ego_route(f, node, e);
  e.vclass = f.get<std::string>("vclass", e.vclass);
  e.depart_s = f.positive("depart", e.depart_s < 0.0 ? 0.0 : e.depart_s, true);
  if (!f.has("depart")) e.depart_s = -1.0;
  e.length_m = f.positive("length", e.length_m);
  e.width_m = f.positive("width", e.width_m);
  e.lane_change_s = f.positive("lane_change", e.lane_change_s);
  if (f.has("planner")) {
    Fields planner = f.child("planner");
    e.planner = read_planner(planner);
  } else {
    f.take("planner");
  }
  read_ego_events(f, e);
  f.finish();
  return e;
}

ViolationSpec read_violation(Fields& section, ViolationType type) {
  const std::string key(to_string(type));
  ViolationSpec v = default_violation_spec(type);
  if (section.take(key).IsNull()) return v;  // `type:` with nothing after it: the defaults
  Fields f = section.child(key);
  const bool has_fraction = f.has("fraction"), has_per_hour = f.has("per_hour");
  if (has_fraction && has_per_hour) f.fail(section.take(key), "'violations." + key + "' takes one of 'fraction' and 'per_hour', not both");
  if (has_fraction || has_per_hour) v.fraction = v.per_hour = 0.0;
  v.fraction = f.positive("fraction", v.fraction, true);
  if (v.fraction > 1.0) f.fail(section.take(key)["fraction"], "'violations." + key + ".fraction' must be at most 1, got " + std::to_string(v.fraction));
  v.per_hour = f.positive("per_hour", v.per_hour, true);
  v.after_s = f.get<double>("after", v.after_s);
  v.min_lanes = f.count("min_lanes", v.min_lanes, 1);
  v.min_speed_limit_mps = f.positive("min_speed_limit", v.min_speed_limit_mps, true);
  if (f.has("max_speed_limit")) v.max_speed_limit_mps = f.positive("max_speed_limit", v.max_speed_limit_mps);
  else f.take("max_speed_limit");  // unbounded
  v.min_speed_mps = f.positive("min_speed", v.min_speed_mps, true);
  KinematicLimits& k = v.limits;
  switch (type) {
    case ViolationType::illegal_uturn:
    case ViolationType::lane_cut:
    case ViolationType::offroad:
      k.max_speed_mps = f.positive("max_speed", k.max_speed_mps);
      k.max_accel_mps2 = f.positive("max_accel", k.max_accel_mps2);
      k.max_decel_mps2 = f.positive("max_decel", k.max_decel_mps2);
      k.max_lateral_accel_mps2 = f.positive("max_lateral_accel", k.max_lateral_accel_mps2);
      k.max_yaw_rate_rad_s = f.positive("max_yaw_rate", k.max_yaw_rate_rad_s);
      k.min_turn_radius_m = f.positive("min_turn_radius", k.min_turn_radius_m);
      k.max_yaw_accel_rad_s2 = f.positive("max_yaw_accel", k.max_yaw_accel_rad_s2);
      k.max_jerk_mps3 = f.positive("max_jerk", k.max_jerk_mps3);
      break;
    default:
      break;
  }
  if (type == ViolationType::lane_cut) {
    v.lanes = f.count("lanes", v.lanes, 1);
    v.hold_s = f.positive("hold", v.hold_s, true);
    const YAML::Node target = f.take("target");
    if (target) {
      const std::string t = target.as<std::string>();
      if (t == "any") v.target = LaneCutTarget::any;
      else if (t == "same_direction") v.target = LaneCutTarget::same_direction;
      else if (t == "oncoming") v.target = LaneCutTarget::oncoming;
      else f.fail(target, "'violations.lane_cut.target' must be any, same_direction or oncoming, got '" + t + "'");
    }
  } else if (type == ViolationType::offroad) {
    v.clearance_m = f.positive("clearance", v.clearance_m);
    v.park_s = f.positive("park", v.park_s, true);
  } else if (type == ViolationType::speeding) {
    v.over_limit_mps = f.positive("over_limit", v.over_limit_mps);
    k.max_accel_mps2 = f.positive("max_accel", k.max_accel_mps2);
    v.duration_s = f.positive("duration", v.duration_s);
    v.label_over_limit_mps = f.positive("label_over_limit", v.label_over_limit_mps);
  } else if (type == ViolationType::red_light) {
    v.max_distance_m = f.positive("max_distance", v.max_distance_m);
  }
  f.finish();
  if (v.min_speed_limit_mps > v.max_speed_limit_mps) {
    f.fail(section.take(key), "'violations." + key + "': min_speed_limit is above max_speed_limit");
  }
  return v;
}

ViolationsSpec read_violations(Fields& top) {
  ViolationsSpec out;
  if (!top.has("violations")) {
    top.take("violations");
    return out;
  }
  Fields section = top.child("violations");
  for (ViolationType type : kInjectedViolations) {
    if (section.has(std::string(to_string(type)))) out.types.push_back(read_violation(section, type));
  }
  section.finish();
  return out;
}

// Duration, warm-up, step and sampling, seeds and the drivers' settings.
void read_timing(Fields& top, const YAML::Node& root, Scenario& s) {
  s.duration_s = top.positive("duration", s.duration_s);
  s.warmup_s = top.positive("warmup", s.warmup_s, true);
  s.step_length_s = top.positive("step_length", s.step_length_s);
  // Histories, futures, metrics and models all count 0.1 s steps
  // (common/time_base.hpp); another step length would silently stretch them.
  if (std::abs(s.step_length_s - kStepLength_s) > 1e-9) {
    std::ostringstream got;
    got << s.step_length_s;
    top.fail(root["step_length"], "'step_length' must be 0.1 s (intentloop samples at 10 Hz), got " + got.str());
  }
  s.seed = top.get<std::uint64_t>("seed", s.seed);
  s.lane_change_duration_s = top.positive("lane_change_duration", s.lane_change_duration_s, true);
  s.corner_lateral_accel_mps2 = top.positive("corner_lateral_accel", s.corner_lateral_accel_mps2, true);
  s.sample_every_s = top.positive("sample_every", s.sample_every_s);
  if (s.warmup_s >= s.duration_s) top.fail(root["warmup"], "'warmup' must be shorter than 'duration'");
  const double steps_per_sample = s.sample_every_s / s.step_length_s;
  if (std::abs(steps_per_sample - std::round(steps_per_sample)) > 1e-6) {
    top.fail(root["sample_every"], "'sample_every' must be a multiple of 'step_length'");
  }
}

NetworkSpec read_network(Fields& top, const YAML::Node& root, const std::filesystem::path& base) {
  if (!top.has("network")) top.fail(root, "missing key 'network'");
  Fields net = top.child("network");
  NetworkSpec n;
  n.generate = net.get<std::string>("generate", "");
  const YAML::Node file = net.take("file");
  if (file) n.file = resolve_path(file.as<std::string>(), base);
  if (n.generate.empty() == n.file.empty()) {
    net.fail(root["network"], "'network' needs exactly one of 'generate' (grid, spider, random) and 'file'");
  }
  if (!n.generate.empty() && n.generate != "grid" && n.generate != "spider" && n.generate != "random") {
    net.fail(root["network"]["generate"], "'network.generate' must be grid, spider or random, got '" + n.generate + "'");
  }
  if (!n.file.empty() && !std::filesystem::exists(n.file)) net.fail(file, "'network.file' " + n.file.string() + " does not exist");
  n.size = net.count("size", n.size, 2);
  n.block_length_m = net.positive("block_length", n.block_length_m);
  n.circles = net.count("circles", n.circles, 1);
  n.lanes = net.count("lanes", n.lanes, 1);
  n.junction_type = net.get<std::string>("junction_type", n.junction_type);
  n.sidewalks = net.get<bool>("sidewalks", n.sidewalks);
  n.bike_lanes = net.get<bool>("bike_lanes", n.bike_lanes);
  n.crossings = net.get<bool>("crossings", n.crossings);
  n.turn_lanes = net.count("turn_lanes", n.turn_lanes, 0);
  n.turnarounds = net.get<bool>("turnarounds", n.turnarounds);
  n.speed_mps = net.positive("speed", n.speed_mps);
  n.fillet_corners = net.get<bool>("fillet_corners", n.fillet_corners);
  n.internal_junction_vehicle_width_m = net.positive("internal_junction_vehicle_width", n.internal_junction_vehicle_width_m);
  if (net.has("enrich")) {
    Fields e = net.child("enrich");
    n.enrich_sidewalks = e.get<bool>("sidewalks", false);
    n.enrich_crossings = e.get<bool>("crossings", false);
    n.enrich_opposites = e.get<bool>("opposites", false);
    e.finish();
  } else {
    net.take("enrich");
  }
  net.finish();
  return n;
}

void read_demands(Fields& top, const YAML::Node& root, const std::filesystem::path& base, Scenario& s) {
  if (!top.has("demand")) top.fail(root, "missing key 'demand'");
  Fields demand = top.child("demand");
  s.vehicle = read_demand(demand, "vehicle", base);
  s.cyclist = read_demand(demand, "cyclist", base);
  s.pedestrian = read_demand(demand, "pedestrian", base);
  demand.finish();
  if (!s.vehicle.any() && !s.cyclist.any() && !s.pedestrian.any()) top.fail(root["demand"], "'demand' has no class with traffic");
}

void read_ego_section(Fields& top, const YAML::Node& root, Scenario& s) {
  if (!top.has("ego")) {
    top.take("ego");
    return;
  }
  Fields ego = top.child("ego");
  s.ego = read_ego(ego, root["ego"]);
  if (s.ego->depart_s < 0.0) s.ego->depart_s = s.warmup_s;
  if (s.ego->depart_s >= s.duration_s) ego.fail(root["ego"]["depart"], "'ego.depart' must be before the end of the run");
}

Scenario load_scenario(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw ScenarioError(path.string() + ": scenario file does not exist");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    throw ScenarioError(path.string() + ":" + std::to_string(e.mark.line + 1) + ": malformed YAML: " + e.msg);
  }
  Scenario s;
  s.source = path;
  const auto base = path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path();
  Fields top(root, path.string(), "");
  s.name = top.get<std::string>("name", path.stem().string());
  read_timing(top, root, s);
  s.network = read_network(top, root, base);
  read_demands(top, root, base, s);
  s.violations = read_violations(top);
  read_ego_section(top, root, s);
  for (ViolationSpec& v : s.violations.types) {
    if (v.after_s < 0.0) v.after_s = s.warmup_s;
  }
  top.finish();
  return s;
}

CompiledScenario build_scenario(const Scenario& s, std::uint64_t seed, const std::filesystem::path& cache_root_arg) {
  // Absolute, because the demand tools run inside the seed's folder.
  const std::filesystem::path cache_root = std::filesystem::absolute(cache_root_arg);
  ContentHasher net_hash;
  net_hash.add(network_key(s.network));
  if (!s.network.file.empty()) net_hash.add_file(s.network.file);
  const std::filesystem::path scenario_dir = cache_root / (s.name + "-net-" + net_hash.hex());
  build_folder(scenario_dir, [&](const std::filesystem::path& tmp) { build_net(s.network, tmp / "net.net.xml"); });
  const auto net = scenario_dir / "net.net.xml";

  ContentHasher h;
  h.add(net_hash.hex());
  h.add("duration=" + fmt(s.duration_s) + ";step=" + fmt(s.step_length_s));
  // What run.sumocfg sets beyond the inputs.
  h.add("sumocfg=2;lanechange.duration=" + fmt(s.lane_change_duration_s));
  h.add("trips=remove-loops");  // build_demand's randomTrips options
  for (const ClassDemand* d : {&s.vehicle, &s.cyclist, &s.pedestrian}) {
    h.add("period=" + fmt(d->period_s) + ";min=" + fmt(d->min_distance_m));
    for (const auto& r : d->route_files) h.add_file(r);
  }
  if (s.ego) h.add(ego_key(*s.ego));
  CompiledScenario c;
  c.name = s.name;
  c.hash = h.hex();
  c.seed = seed;
  c.dir = cache_root / (s.name + "-" + c.hash) / ("seed-" + std::to_string(seed));
  c.net_file = net;
  c.sumocfg = c.dir / "run.sumocfg";
  c.duration_s = s.duration_s;
  c.warmup_s = s.warmup_s;
  c.step_length_s = s.step_length_s;
  c.sample_every_s = s.sample_every_s;
  std::filesystem::create_directories(c.dir.parent_path());
  build_folder(c.dir, [&](const std::filesystem::path& tmp) {
    std::vector<std::filesystem::path> routes;
    build_demand(s, seed, net, tmp, routes);
    if (s.ego) routes.push_back(write_ego_routes(s, net, tmp));
    std::string route_list;
    for (const auto& r : routes) {
      // Files made here are referenced by name: the folder is renamed after this.
      const auto shown = r.parent_path() == tmp ? r.filename() : r;
      route_list += (route_list.empty() ? "" : ",") + shown.string();
    }
    std::ostringstream cfg;
    cfg << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<configuration>\n"
        << "  <input>\n    <net-file value=\"" << net.string() << "\"/>\n"
        << "    <route-files value=\"" << route_list << "\"/>\n  </input>\n"
        << "  <time>\n    <begin value=\"0\"/>\n    <end value=\"" << fmt(s.duration_s) << "\"/>\n"
        << "    <step-length value=\"" << fmt(s.step_length_s) << "\"/>\n  </time>\n"
        << "  <random_number>\n    <seed value=\"" << seed << "\"/>\n  </random_number>\n"
        << "  <processing>\n    <collision.action value=\"warn\"/>\n"
        << "    <lanechange.duration value=\"" << fmt(s.lane_change_duration_s) << "\"/>\n  </processing>\n"
        << "  <report>\n    <no-step-log value=\"true\"/>\n    <duration-log.disable value=\"true\"/>\n"
        << "    <no-warnings value=\"true\"/>\n  </report>\n</configuration>\n";
    write_file_atomically(tmp / "run.sumocfg", cfg.str());
  });
  return c;
}

std::vector<std::uint64_t> parse_seed_list(const std::string& text) {
  std::vector<std::uint64_t> seeds;
  std::stringstream parts(text);
  std::string part;
  auto number = [&](const std::string& s) {
    std::size_t used = 0;
    unsigned long long v = 0;
    try {
      v = std::stoull(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != s.size() || s.empty()) throw std::invalid_argument("bad seed list '" + text + "': '" + s + "' is not a number");
    return static_cast<std::uint64_t>(v);
  };
  while (std::getline(parts, part, ',')) {
    const auto dash = part.find('-');
    if (dash == std::string::npos) {
      seeds.push_back(number(part));
      continue;
    }
    const auto lo = number(part.substr(0, dash)), hi = number(part.substr(dash + 1));
    if (hi < lo || hi - lo > 100000) throw std::invalid_argument("bad seed range '" + part + "' in '" + text + "'");
    for (auto v = lo; v <= hi; ++v) seeds.push_back(v);
  }
  if (seeds.empty()) throw std::invalid_argument("empty seed list");
  return seeds;
}

}  // namespace intentloop
