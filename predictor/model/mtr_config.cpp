#include "predictor/model/mtr_config.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "common/read_file.hpp"
#include "predictor/agent_class.hpp"
#include "common/yaml_fields.hpp"

namespace intentloop {

namespace {

struct ConfigError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
using Fields = YamlFields<ConfigError>;

MtrModelConfig read_model(Fields f) {
  MtrModelConfig m;
  m.d_model = f.count("d_model", m.d_model, 8);
  m.heads = f.count("heads", m.heads, 1);
  if (m.d_model % m.heads != 0 || m.d_model % 4 != 0) {
    f.fail(f.take("heads"), "'model.d_model' (" + std::to_string(m.d_model) + ") must be a multiple of 4 and of 'model.heads' (" +
                                std::to_string(m.heads) + ")");
  }
  m.ffn_multiplier = f.count("ffn_multiplier", m.ffn_multiplier, 1);
  m.encoder_layers = f.count("encoder_layers", m.encoder_layers, 0);
  m.decoder_layers = f.count("decoder_layers", m.decoder_layers, 1);
  m.encoder_neighbours = f.count("encoder_neighbours", m.encoder_neighbours, 1);
  m.agent_hidden = f.count("agent_hidden", m.agent_hidden, 4);
  m.map_hidden = f.count("map_hidden", m.map_hidden, 4);
  m.map_points_per_polyline = f.count("map_points_per_polyline", m.map_points_per_polyline, 2);
  m.map_point_spacing_m = f.positive("map_point_spacing_m", m.map_point_spacing_m);
  m.map_radius_m = f.positive("map_radius_m", m.map_radius_m);
  m.agent_radius_m = f.positive("agent_radius_m", m.agent_radius_m);
  m.target_agents = f.count("target_agents", m.target_agents, 1);
  m.target_polylines = f.count("target_polylines", m.target_polylines, 1);
  m.map_center_offset_m = f.get<double>("map_center_offset_m", m.map_center_offset_m);
  m.query_polylines = f.count("query_polylines", m.query_polylines, 1);
  if (m.query_polylines > m.target_polylines) {
    f.fail(f.take("query_polylines"), "'model.query_polylines' must not exceed 'model.target_polylines'");
  }
  m.position_scale_m = f.positive("position_scale_m", m.position_scale_m);
  m.speed_scale_mps = f.positive("speed_scale_mps", m.speed_scale_mps);
  m.anchored_output = f.get<bool>("anchored_output", m.anchored_output);
  m.output_every_steps = f.count("output_every_steps", m.output_every_steps, 1);
  if (80 % m.output_every_steps != 0) f.fail(f.take("output_every_steps"), "'model.output_every_steps' must divide 80");
  m.modes = f.count("modes", m.modes, 1);
  m.nms_distance_m = f.positive("nms_distance_m", m.nms_distance_m, true);
  if (f.has("score_temperature")) {
    Fields t = f.child("score_temperature");
    for (const AgentClass c : kAgentClasses) {
      double& v = m.score_temperature[static_cast<std::size_t>(c)];
      v = t.positive(std::string(to_string(c)), v);
    }
    t.finish();
  }
  f.finish();
  return m;
}

MtrTrainConfig read_train(Fields f) {
  MtrTrainConfig t;
  t.epochs = f.count("epochs", t.epochs, 1);
  t.targets_per_step = f.count("targets_per_step", t.targets_per_step, 1);
  t.learning_rate = f.positive("learning_rate", t.learning_rate);
  t.weight_decay = f.positive("weight_decay", t.weight_decay, true);
  t.decay_epochs = f.get<std::vector<int>>("decay_epochs", t.decay_epochs);
  t.decay_factor = f.positive("decay_factor", t.decay_factor);
  t.grad_clip_norm = f.positive("grad_clip_norm", t.grad_clip_norm);
  t.weight_reg = f.positive("weight_reg", t.weight_reg, true);
  t.weight_vel = f.positive("weight_vel", t.weight_vel, true);
  t.weight_cls = f.positive("weight_cls", t.weight_cls, true);
  t.weight_dense = f.positive("weight_dense", t.weight_dense, true);
  t.scene_stride = f.count("scene_stride", t.scene_stride, 1);
  t.seed = f.get<std::uint64_t>("seed", t.seed);
  t.patience = f.count("patience", t.patience, 0);
  f.finish();
  return t;
}

}  // namespace

MtrConfig parse_mtr_config(const std::string& yaml, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(source + ": not YAML: " + e.what());
  }
  try {
    Fields f(root, source, "");
    MtrConfig c;
    c.name = f.get<std::string>("name", c.name);
    if (f.has("model")) c.model = read_model(f.child("model"));
    if (f.has("train")) c.train = read_train(f.child("train"));
    f.finish();
    return c;
  } catch (const ConfigError& e) {
    throw std::runtime_error(e.what());
  }
}

MtrConfig load_mtr_config(const std::filesystem::path& path) { return parse_mtr_config(read_file_bytes(path), path.string()); }

std::string to_yaml(const MtrConfig& c) {
  const MtrModelConfig& m = c.model;
  const MtrTrainConfig& t = c.train;
  std::ostringstream o;
  o.precision(17);
  o << "name: " << c.name << "\nmodel:\n"
    << "  d_model: " << m.d_model << "\n  heads: " << m.heads << "\n  ffn_multiplier: " << m.ffn_multiplier
    << "\n  encoder_layers: " << m.encoder_layers << "\n  decoder_layers: " << m.decoder_layers
    << "\n  encoder_neighbours: " << m.encoder_neighbours << "\n  agent_hidden: " << m.agent_hidden
    << "\n  map_hidden: " << m.map_hidden << "\n  map_points_per_polyline: " << m.map_points_per_polyline
    << "\n  map_point_spacing_m: " << m.map_point_spacing_m << "\n  map_radius_m: " << m.map_radius_m
    << "\n  agent_radius_m: " << m.agent_radius_m << "\n  target_agents: " << m.target_agents
    << "\n  target_polylines: " << m.target_polylines << "\n  map_center_offset_m: " << m.map_center_offset_m
    << "\n  query_polylines: " << m.query_polylines << "\n  position_scale_m: " << m.position_scale_m
    << "\n  speed_scale_mps: " << m.speed_scale_mps << "\n  anchored_output: " << (m.anchored_output ? "true" : "false")
    << "\n  output_every_steps: " << m.output_every_steps << "\n  modes: " << m.modes << "\n  nms_distance_m: " << m.nms_distance_m;
  // Only a calibrated model says so: an uncalibrated one keeps its bytes.
  if (m.score_temperature != std::array<double, 3>{1.0, 1.0, 1.0}) {
    o << "\n  score_temperature: {";
    for (const AgentClass k : kAgentClasses) {
      o << (k == AgentClass::vehicle ? "" : ", ") << to_string(k) << ": " << m.score_temperature[static_cast<std::size_t>(k)];
    }
    o << "}";
  }
  o << "\ntrain:\n"
    << "  epochs: " << t.epochs << "\n  targets_per_step: " << t.targets_per_step << "\n  learning_rate: " << t.learning_rate
    << "\n  weight_decay: " << t.weight_decay << "\n  decay_epochs: [";
  for (std::size_t i = 0; i < t.decay_epochs.size(); ++i) o << (i ? ", " : "") << t.decay_epochs[i];
  o << "]\n  decay_factor: " << t.decay_factor << "\n  grad_clip_norm: " << t.grad_clip_norm << "\n  weight_reg: " << t.weight_reg
    << "\n  weight_vel: " << t.weight_vel << "\n  weight_cls: " << t.weight_cls << "\n  weight_dense: " << t.weight_dense
    << "\n  scene_stride: " << t.scene_stride << "\n  seed: " << t.seed << "\n  patience: " << t.patience << "\n";
  return o.str();
}

}  // namespace intentloop
