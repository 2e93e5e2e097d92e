// intentloop intents gen | show | fit-static

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>

#include <nlohmann/json.hpp>

#include "bridge/data/dataset.hpp"
#include "bridge/metrics/scoring.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "predictor/intents/static_intents.hpp"
#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"
#include "sim/viz/intents_view.hpp"

namespace intentloop::cli {
namespace {

struct PoseArgs {
  std::string net;
  double x_m = 0, y_m = 0, heading_deg = 0, speed_mps = 0;
  std::string agent_class = "vehicle";
  std::string static_file;
  std::uint64_t seed = 0;
  double mixed_dynamic_weight = 3.0;
  double speed_margin_mps = 6.7056;
  double horizon_s = 8.0;
  bool strict_association = false;
};

void add_pose_options(CLI::App* cmd, PoseArgs& a) {
  cmd->add_option("NET", a.net, "SUMO network (.net.xml)")->required();
  cmd->add_option("--x", a.x_m, "Agent centre x in the net's frame [m]")->required();
  cmd->add_option("--y", a.y_m, "Agent centre y in the net's frame [m]")->required();
  cmd->add_option("--heading-deg", a.heading_deg, "Agent heading, math convention: 0 = +x (east), counter-clockwise [deg]")
      ->required();
  cmd->add_option("--speed-mps", a.speed_mps, "Agent speed [m/s]")->default_val(0.0);
  cmd->add_option("--class", a.agent_class, "vehicle | cyclist | pedestrian")
      ->default_val("vehicle")->check(CLI::IsMember({"vehicle", "cyclist", "pedestrian"}));
  cmd->add_option("--static", a.static_file, kStaticOptionHelp);
  cmd->add_option("--seed", a.seed, "k-means seed")->default_val(0);
  cmd->add_option("--mixed-dynamic-weight", a.mixed_dynamic_weight, "Weight of dynamic vs static (1) points in mixed")
      ->default_val(3.0)->check(CLI::PositiveNumber);
  cmd->add_option("--speed-margin-mps", a.speed_margin_mps, "Added to the speed limit in the road graph (15 mph)")
      ->default_val(6.7056)->check(CLI::NonNegativeNumber);
  cmd->add_option("--horizon-s", a.horizon_s, "Road-graph travel-time budget [s]")->default_val(8.0)->check(CLI::PositiveNumber);
  cmd->add_flag("--strict-association", a.strict_association,
                "Associate with the single nearest lane node or fall back (default: the nearest that passes the heading check)");
}

AgentPose pose_of(const PoseArgs& a) {
  AgentPose pose;
  pose.position_m = {a.x_m, a.y_m};
  pose.heading_rad = a.heading_deg * std::numbers::pi / 180.0;
  pose.speed_mps = a.speed_mps;
  pose.agent_class = *parse_agent_class(a.agent_class);
  return pose;
}

IntentParams params_of(const PoseArgs& a) {
  IntentParams p;
  p.seed = a.seed;
  p.mixed_dynamic_weight = a.mixed_dynamic_weight;
  p.road_graph.speed_margin_mps = a.speed_margin_mps;
  p.road_graph.horizon_s = a.horizon_s;
  p.association.strict_nearest = a.strict_association;
  return p;
}

StaticIntents statics_of(const PoseArgs& a) {
  return static_intents_of(a.static_file);
}

nlohmann::ordered_json intents_json(const LaneGraph& graph, const Intents& in, bool with_road_graph) {
  nlohmann::ordered_json j;
  j["mode_requested"] = to_string(in.mode_requested);
  j["mode_used"] = to_string(in.mode_used);
  j["fallback_reason"] = in.mode_used == in.mode_requested ? "none" : std::string(to_string(in.fallback));
  j["frame"] = "agent";
  j["points"] = nlohmann::ordered_json::array();
  for (Eigen::Index i = 0; i < in.points.cols(); ++i) j["points"].push_back({in.points(0, i), in.points(1, i)});
  j["start_nodes"] = nlohmann::ordered_json::array();
  for (NodeId n : in.start_nodes) {
    const LaneNode& node = graph.node(n);
    j["start_nodes"].push_back({{"node", n},
                                {"lane", graph.lane(node.lane).id},
                                {"arc_length_m", node.arc_length_m},
                                {"x_m", node.position.x()},
                                {"y_m", node.position.y()}});
  }
  j["road_graph_nodes"] = in.road_graph.nodes.size();
  j["kmeans_padded"] = in.kmeans_padded;
  if (with_road_graph) {
    auto& rg = j["road_graph"];
    rg = nlohmann::ordered_json::array();
    for (const ReachedNode& r : in.road_graph.nodes) {
      const LaneNode& node = graph.node(r.node);
      rg.push_back({{"x_m", node.position.x()}, {"y_m", node.position.y()}, {"travel_time_s", r.travel_time_s}});
    }
  }
  return j;
}

// The 8 s endpoints (agent frame) of every sample of the datasets, per class;
// `source` gets the scenarios and seeds they were recorded from.
ClassEndpoints dataset_endpoints(const std::vector<std::string>& files, std::string& source) {
  ClassEndpoints out;
  for (const std::string& file : files) {
    if (file.ends_with(".csv")) throw std::runtime_error(file + ": an endpoints CSV is read alone, not among datasets");
    const Dataset data = read_dataset(file, false);
    for (const Sample& s : data.samples) {
      if (const auto e = agent_frame_endpoint_8s(s)) out[static_cast<std::size_t>(s.agent_class)].push_back(*e);
    }
    for (const DatasetRun& run : data.runs) {
      source += (source.empty() ? "" : "; ") + run.scenario + " seed " + std::to_string(run.seed) + " (hash " +
                run.scenario_hash + ")";
    }
  }
  return out;
}

// Endpoints file: CSV with header class,x_m,y_m (agent frame).
ClassEndpoints read_endpoints_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open endpoints file");
  ClassEndpoints out;
  std::string line;
  int line_no = 0;
  if (!std::getline(in, line) || (++line_no, line.rfind("class,x_m,y_m", 0) != 0)) {
    throw std::runtime_error(path + ":1: expected the header 'class,x_m,y_m'");
  }
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    std::stringstream row(line);
    std::string cls, xs, ys;
    if (!std::getline(row, cls, ',') || !std::getline(row, xs, ',') || !std::getline(row, ys, ',')) {
      throw std::runtime_error(path + ":" + std::to_string(line_no) + ": expected class,x_m,y_m");
    }
    const auto c = parse_agent_class(cls);
    if (!c) throw std::runtime_error(path + ":" + std::to_string(line_no) + ": unknown class '" + cls + "'");
    double x = 0, y = 0;
    try {
      std::size_t ex = 0, ey = 0;
      x = std::stod(xs, &ex);
      y = std::stod(ys, &ey);
      if (ex != xs.size() || ey != ys.size() || !std::isfinite(x) || !std::isfinite(y)) throw std::invalid_argument("");
    } catch (const std::exception&) {
      throw std::runtime_error(path + ":" + std::to_string(line_no) + ": x_m and y_m must be finite numbers");
    }
    out[static_cast<std::size_t>(*c)].emplace_back(x, y);
  }
  return out;
}

void add_gen_command(CLI::App* intents) {
  struct GenArgs : PoseArgs {
    std::string mode = "dynamic";
    bool json = false;
    bool road_graph = false;
  };
  auto gen_args = std::make_shared<GenArgs>();
  CLI::App* gen = intents->add_subcommand("gen", "Intention points for one agent pose");
  add_pose_options(gen, *gen_args);
  gen->add_option("--mode", gen_args->mode, "static | dynamic | mixed")
      ->default_val("dynamic")->check(CLI::IsMember({"static", "dynamic", "mixed"}));
  gen->add_flag("--json", gen_args->json, "Print JSON");
  gen->add_flag("--road-graph", gen_args->road_graph, "Include every road-graph node in the JSON");
  gen->callback([gen_args] {
    const SumoNet net = load_sumo_net(gen_args->net);
    const IntentGenerator generator(net.graph, statics_of(*gen_args), params_of(*gen_args));
    const Intents in = generator.generate(pose_of(*gen_args), *parse_intent_mode(gen_args->mode));
    const auto j = intents_json(net.graph, in, gen_args->road_graph);
    if (gen_args->json) {
      std::cout << j.dump(1) << '\n';
      return;
    }
    std::printf("mode %s -> %s (fallback: %s)\n", gen_args->mode.c_str(), j["mode_used"].get<std::string>().c_str(),
                j["fallback_reason"].get<std::string>().c_str());
    std::printf("start nodes: %zu, road-graph nodes: %zu, points: %ld (agent frame, m)\n", in.start_nodes.size(),
                in.road_graph.nodes.size(), static_cast<long>(in.points.cols()));
    for (Eigen::Index i = 0; i < in.points.cols(); ++i) {
      std::printf("  %7.2f %7.2f%s", in.points(0, i), in.points(1, i), i % 4 == 3 ? "\n" : "");
    }
  });
}

void add_show_command(CLI::App* intents) {
  struct ShowArgs : PoseArgs {
    std::string output;
  };
  auto show_args = std::make_shared<ShowArgs>();
  CLI::App* show = intents->add_subcommand("show", "Draw the static, dynamic and mixed points of one agent pose");
  add_pose_options(show, *show_args);
  show->add_option("-o,--output", show_args->output, "Output figure (.png or .svg)")->required();
  show->callback([show_args] {
    const SumoNet net = load_sumo_net(show_args->net);
    const IntentGenerator generator(net.graph, statics_of(*show_args), params_of(*show_args));
    IntentFigure fig;
    fig.agent = pose_of(*show_args);
    for (IntentMode m : {IntentMode::static_points, IntentMode::dynamic, IntentMode::mixed}) {
      fig.intents.push_back(generator.generate(fig.agent, m));
    }
    render_intents(net.graph, fig, show_args->output);
    std::printf("wrote %s (dynamic: %s)\n", show_args->output.c_str(),
                fig.intents[1].mode_used == IntentMode::dynamic ? "used" : std::string(to_string(fig.intents[1].fallback)).c_str());
  });
}

void add_fit_static_command(CLI::App* intents) {
  struct FitArgs {
    std::vector<std::string> inputs;
    std::string output;
    int k = 64;
    std::uint64_t seed = 0;
  };
  auto fit_args = std::make_shared<FitArgs>();
  CLI::App* fit = intents->add_subcommand(
      "fit-static", "Fit static intention points: per class, k-means of ground-truth endpoints (agent frame)");
  fit->add_option("DATA", fit_args->inputs, "Datasets (.h5 from `record`): 8 s ground-truth endpoints in the agent frame; "
                                           "or one endpoints CSV with header class,x_m,y_m")->required();
  fit->add_option("-o,--output", fit_args->output, "Output JSON")->required();
  fit->add_option("-k", fit_args->k, "Points per class")->default_val(64)->check(CLI::Range(1, 4096));
  fit->add_option("--seed", fit_args->seed, "k-means seed")->default_val(0);
  fit->callback([fit_args] {
    const bool csv = fit_args->inputs.size() == 1 && fit_args->inputs[0].ends_with(".csv");
    std::string source;
    const ClassEndpoints endpoints = csv ? read_endpoints_csv(fit_args->inputs[0]) : dataset_endpoints(fit_args->inputs, source);
    if (csv) source = fit_args->inputs[0];
    const std::string provenance = "k-means (k = " + std::to_string(fit_args->k) + ", seed " + std::to_string(fit_args->seed) +
                                   ") of 8 s ground-truth endpoints in the agent frame: vehicle " +
                                   std::to_string(endpoints[0].size()) + ", cyclist " + std::to_string(endpoints[1].size()) +
                                   ", pedestrian " + std::to_string(endpoints[2].size()) + " samples of " + source;
    const StaticIntents fitted = fit_static_intents(endpoints, {.k = fit_args->k, .seed = fit_args->seed}, provenance);
    save_static_intents(fitted, fit_args->output);
    std::printf("wrote %s (%d points per class; endpoints: vehicle %zu, cyclist %zu, pedestrian %zu)\n",
                fit_args->output.c_str(), fit_args->k, endpoints[0].size(), endpoints[1].size(), endpoints[2].size());
  });
}

}  // namespace

void register_intents_commands(CLI::App& app) {
  CLI::App* intents = app.add_subcommand("intents", describe("intents"));
  intents->require_subcommand(1);
  add_gen_command(intents);
  add_show_command(intents);
  add_fit_static_command(intents);
}

}  // namespace intentloop::cli
