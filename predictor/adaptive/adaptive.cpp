#include "predictor/adaptive/adaptive.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "common/atomic_file.hpp"
#include "common/content_hash.hpp"
#include "common/yaml_fields.hpp"
#include "predictor/model/mtr.hpp"

namespace intentloop {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

AgentPose pose_at(const AgentHistory& agent, int step) {
  const auto s = static_cast<std::size_t>(step);
  return {agent.xy[s], agent.heading_rad[s], agent.speed_mps[s], agent.agent_class, agent.vclass};
}

bool finite_pose(const AgentHistory& agent, int step) {
  const auto s = static_cast<std::size_t>(step);
  return agent.valid[s] && agent.xy[s].allFinite() && std::isfinite(agent.heading_rad[s]) && std::isfinite(agent.speed_mps[s]);
}

class Adaptive final : public Predictor {
 public:
  Adaptive(std::unique_ptr<Predictor> conforming, std::unique_ptr<Predictor> otherwise, const IntentGenerator& generator,
           ConformityParams params)
      : conforming_(std::move(conforming)), otherwise_(std::move(otherwise)), generator_(generator), params_(params) {}

  std::string name() const override { return "adaptive(" + conforming_->name() + " | " + otherwise_->name() + ")"; }

  std::vector<TargetPrediction> predict(const Scene& scene) const override {
    // Split the targets, ask each predictor about its share in one call, and
    // put the answers back in Scene::targets order.
    Scene conforming = scene, otherwise = scene;
    conforming.targets.clear();
    otherwise.targets.clear();
    // Both see the whole scene's surroundings: each answer as in a call for every target.
    if (scene.context.empty()) conforming.context = otherwise.context = scene.targets;
    std::vector<bool> to_conforming(scene.targets.size());
    for (std::size_t j = 0; j < scene.targets.size(); ++j) {
      to_conforming[j] = conforms_to_road_graph(generator_, scene.agents.at(scene.targets[j]), params_);
      (to_conforming[j] ? conforming : otherwise).targets.push_back(scene.targets[j]);
    }
    std::vector<TargetPrediction> a, b;
    if (!conforming.targets.empty()) a = conforming_->predict(conforming);
    if (!otherwise.targets.empty()) b = otherwise_->predict(otherwise);
    std::vector<TargetPrediction> out;
    out.reserve(scene.targets.size());
    std::size_t ia = 0, ib = 0;
    for (std::size_t j = 0; j < scene.targets.size(); ++j) {
      TargetPrediction p = to_conforming[j] ? std::move(a.at(ia++)) : std::move(b.at(ib++));
      if (p.intents) {
        p.intents->mode_requested = IntentMode::adaptive;
        const bool vehicle = scene.agents[scene.targets[j]].agent_class == AgentClass::vehicle;
        if (!to_conforming[j] && vehicle && p.intents->fallback == FallbackReason::none) {
          p.intents->fallback = FallbackReason::history_off_road_graph;
        }
      }
      out.push_back(std::move(p));
    }
    return out;
  }

 private:
  std::unique_ptr<Predictor> conforming_, otherwise_;
  const IntentGenerator& generator_;
  ConformityParams params_;
};

double tolerance_of(YamlFields<std::runtime_error>& f) {
  const YAML::Node v = f.take("max_deviation_m");
  if (!v) f.fail(v, "'max_deviation_m' is missing");
  double d = 0.0;
  try {
    d = v.as<double>();
  } catch (const YAML::Exception&) {
    f.fail(v, "'max_deviation_m' has a bad value '" + (v.IsScalar() ? v.Scalar() : std::string("<not a scalar>")) + "'");
  }
  // .inf is allowed: the dynamic model wherever the association succeeds.
  if (std::isnan(d) || d < 0.0) f.fail(v, "'max_deviation_m' must be non-negative (or .inf), got " + v.Scalar());
  return d;
}

// A model named by `key`, whose weights must hash to `key`_hash.
std::filesystem::path model_of(YamlFields<std::runtime_error>& f, const std::string& key, const std::filesystem::path& folder) {
  const YAML::Node v = f.take(key);
  if (!v || !v.IsScalar()) f.fail(v, "'" + key + "' must name a trained model's folder");
  const std::filesystem::path p = (folder / v.Scalar()).lexically_normal();
  if (!is_model_path(p.string())) f.fail(v, "'" + key + "' names " + p.string() + ", which holds no " + kModelFileName);
  const std::string fitted = f.get<std::string>(key + "_hash", "");
  if (fitted.empty()) f.fail(v, "'" + key + "_hash' is missing");
  if (const std::string now = model_weights_hash(p); now != fitted) {
    f.fail(v, "'" + key + "' names " + p.string() + ", whose weights (hash " + now + ") are not those fitted (" + fitted +
                  "): refit with intentloop fit-adaptive");
  }
  return p;
}

}  // namespace

double history_road_graph_deviation_m(const IntentGenerator& generator, const AgentHistory& agent, double history_s) {
  const int now = kHistorySteps - 1;
  if (agent.agent_class != AgentClass::vehicle || !finite_pose(agent, now)) return kInfinity;
  const LaneAssociationParams& association = generator.params().association;
  if (!associate_lane(generator.graph(), pose_at(agent, now), association).ok()) return kInfinity;
  const int back = std::clamp(static_cast<int>(std::lround(history_s / kStepLength_s)), 0, now);
  int first = now - back;
  while (first < now && !finite_pose(agent, first)) ++first;
  if (first == now) return 0.0;  // no earlier position to follow: nothing strayed
  const LaneAssociation start = associate_lane(generator.graph(), pose_at(agent, first), association);
  if (!start.ok()) return kInfinity;
  RoadGraphParams reach = generator.params().road_graph;
  reach.vclass = agent.vclass;
  reach.horizon_s = (now - first) * kStepLength_s;
  const RoadGraph graph = expand_road_graph(generator.graph(), start.start_nodes, reach);
  double worst = 0.0;
  for (int s = first + 1; s <= now; ++s) {
    if (finite_pose(agent, s)) worst = std::max(worst, road_graph_deviation_m(generator.graph(), graph, agent.xy[static_cast<std::size_t>(s)]));
  }
  return worst;
}

bool conforms_to_road_graph(const IntentGenerator& generator, const AgentHistory& agent, const ConformityParams& params) {
  const double deviation_m = history_road_graph_deviation_m(generator, agent, params.history_s);
  return deviation_conforms(deviation_m, params.max_deviation_m);
}

std::unique_ptr<Predictor> make_adaptive(std::unique_ptr<Predictor> conforming, std::unique_ptr<Predictor> otherwise,
                                         const IntentGenerator& generator, ConformityParams params) {
  return std::make_unique<Adaptive>(std::move(conforming), std::move(otherwise), generator, params);
}

std::string model_weights_hash(const std::filesystem::path& model) {
  ContentHasher h;
  h.add_file(model_file_of(model));
  return h.hex();
}

bool is_adaptive_bundle(const std::string& name) {
  std::error_code ec;
  return std::filesystem::is_regular_file(std::filesystem::path(name) / kAdaptiveFileName, ec);
}

AdaptiveBundle load_adaptive_bundle(const std::filesystem::path& folder) {
  const std::filesystem::path file = folder / kAdaptiveFileName;
  YAML::Node root;
  try {
    root = YAML::LoadFile(file.string());
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(file.string() + ": cannot read the adaptive bundle");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(file.string() + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  YamlFields<std::runtime_error> f(root, file.string(), "");
  if (f.get<std::string>("format", "") != "intentloop-adaptive-1") f.fail(f.take("format"), "'format' must be intentloop-adaptive-1");
  AdaptiveBundle b;
  b.conforming = model_of(f, "conforming", folder);
  b.otherwise = model_of(f, "otherwise", folder);
  b.conformity.max_deviation_m = tolerance_of(f);
  b.conformity.history_s = f.positive("history_s", 1.0);
  if (b.conformity.history_s > (kHistorySteps - 1) * kStepLength_s) f.fail(f.take("history_s"), "'history_s' is longer than the 1 s history");
  f.finish();
  return b;
}

void save_adaptive_bundle(const AdaptiveBundle& b, const std::filesystem::path& folder, const std::string& comment) {
  const std::filesystem::path base = std::filesystem::absolute(folder);
  auto relative = [&](const std::filesystem::path& p) { return std::filesystem::absolute(p).lexically_normal().lexically_relative(base).string(); };
  std::ostringstream y;
  std::istringstream lines(comment);
  for (std::string line; std::getline(lines, line);) y << "# " << line << "\n";
  y << "format: intentloop-adaptive-1\n"
    << "conforming: " << relative(b.conforming) << "   # run with dynamic points where the last second followed the road graph\n"
    << "conforming_hash: \"" << (b.conforming_hash.empty() ? model_weights_hash(b.conforming) : b.conforming_hash)
    << "\"   # its model.pt's content hash at the fit\n"
    << "otherwise: " << relative(b.otherwise) << "   # run in the mode it was trained in, everywhere else\n"
    << "otherwise_hash: \"" << (b.otherwise_hash.empty() ? model_weights_hash(b.otherwise) : b.otherwise_hash) << "\"\n"
    << "max_deviation_m: ";
  if (std::isinf(b.conformity.max_deviation_m)) y << ".inf";
  else y << b.conformity.max_deviation_m;
  y << "\nhistory_s: " << b.conformity.history_s << "\n";
  std::filesystem::create_directories(folder);
  write_file_atomically(folder / kAdaptiveFileName, y.str());
}

std::unique_ptr<Predictor> make_adaptive_predictor(const AdaptiveBundle& bundle, const IntentGenerator& generator, int threads) {
  const MtrModel otherwise = MtrModel::load(bundle.otherwise);
  return make_adaptive(MtrModel::load(bundle.conforming).predictor(generator, IntentMode::dynamic, threads),
                       otherwise.predictor(generator, otherwise.trained_mode(), threads), generator, bundle.conformity);
}

}  // namespace intentloop
