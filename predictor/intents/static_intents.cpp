#include "predictor/intents/static_intents.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <random>
#include <stdexcept>

#include "common/atomic_file.hpp"

namespace intentloop {
namespace {

constexpr const char* kFormat = "intentloop-static-intents";
constexpr int kVersion = 1;

Eigen::Matrix2Xd to_matrix(const std::vector<Eigen::Vector2d>& points) {
  Eigen::Matrix2Xd m(2, static_cast<Eigen::Index>(points.size()));
  for (std::size_t i = 0; i < points.size(); ++i) m.col(static_cast<Eigen::Index>(i)) = points[i];
  return m;
}

// Endpoints after 8 s of constant acceleration and yaw rate, from the origin
// heading +x. The ranges are plausible urban kinematics per class; a prior, not data.
struct KinematicPrior {
  double max_speed_mps, max_accel_mps2, max_decel_mps2, max_yaw_rate_rps, max_lateral_accel_mps2;
};

std::vector<Eigen::Vector2d> prior_endpoints(const KinematicPrior& prior, std::uint32_t seed, int count) {
  std::mt19937 rng(seed);
  auto uniform = [&](double lo, double hi) {
    return lo + (hi - lo) * (static_cast<double>(rng()) / 4294967296.0);
  };
  std::vector<Eigen::Vector2d> out;
  out.reserve(static_cast<std::size_t>(count));
  constexpr double kHorizon = 8.0, kDt = 0.1;
  for (int i = 0; i < count; ++i) {
    const double v0 = uniform(0.0, prior.max_speed_mps);
    const double accel = uniform(-prior.max_decel_mps2, prior.max_accel_mps2);
    // Most motion is straight: 60 % of the samples keep a near-zero yaw rate.
    const bool turning = uniform(0.0, 1.0) < 0.4;
    const double yaw_rate = turning ? uniform(-prior.max_yaw_rate_rps, prior.max_yaw_rate_rps)
                                    : uniform(-0.02, 0.02);
    double x = 0, y = 0, heading = 0, v = v0;
    for (double t = 0; t < kHorizon - 1e-9; t += kDt) {
      v = std::clamp(v + accel * kDt, 0.0, prior.max_speed_mps);
      // Limit the yaw rate so lateral acceleration stays plausible at speed.
      const double omega = v > 0.1 ? std::clamp(yaw_rate, -prior.max_lateral_accel_mps2 / v, prior.max_lateral_accel_mps2 / v) : yaw_rate;
      heading += omega * kDt;
      x += v * std::cos(heading) * kDt;
      y += v * std::sin(heading) * kDt;
    }
    out.emplace_back(x, y);
  }
  return out;
}

}  // namespace

StaticIntents fit_static_intents(const ClassEndpoints& endpoints, const KMeansParams& params, std::string provenance) {
  StaticIntents out;
  out.k = params.k;
  out.provenance = std::move(provenance);
  for (AgentClass c : kAgentClasses) {
    const auto& pts = endpoints[static_cast<std::size_t>(c)];
    if (pts.empty()) {
      throw std::runtime_error(std::string("fit_static_intents: no endpoints for class '") + std::string(to_string(c)) + "'");
    }
    out.points[static_cast<std::size_t>(c)] = kmeans(to_matrix(pts), {}, params).centres;
  }
  return out;
}

StaticIntents load_static_intents(const std::filesystem::path& path) {
  const std::string where = path.string();
  std::ifstream in(path);
  if (!in) throw std::runtime_error(where + ": cannot open static intention points");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error(where + ": not valid JSON: " + e.what());
  }
  if (!j.is_object() || j.value("format", "") != kFormat) {
    throw std::runtime_error(where + ": field 'format' must be \"" + kFormat + "\"");
  }
  if (j.value("version", -1) != kVersion) {
    throw std::runtime_error(where + ": field 'version' must be " + std::to_string(kVersion));
  }
  if (!j.contains("k") || !j["k"].is_number_integer() || j["k"].get<int>() < 1) {
    throw std::runtime_error(where + ": field 'k' must be a positive integer");
  }
  StaticIntents out;
  out.k = j["k"].get<int>();
  out.provenance = j.value("provenance", "");
  if (!j.contains("classes") || !j["classes"].is_object()) throw std::runtime_error(where + ": field 'classes' is missing");
  for (const auto& [name, value] : j["classes"].items()) {
    if (!parse_agent_class(name)) throw std::runtime_error(where + ": unknown class 'classes." + name + "'");
  }
  for (AgentClass c : kAgentClasses) {
    const std::string field = "classes." + std::string(to_string(c));
    const auto it = j["classes"].find(std::string(to_string(c)));
    if (it == j["classes"].end()) throw std::runtime_error(where + ": field '" + field + "' is missing");
    if (!it->is_array() || it->size() != static_cast<std::size_t>(out.k)) {
      throw std::runtime_error(where + ": field '" + field + "' must hold k = " + std::to_string(out.k) + " points, has " +
                               std::to_string(it->is_array() ? it->size() : 0));
    }
    Eigen::Matrix2Xd m(2, out.k);
    for (int i = 0; i < out.k; ++i) {
      const auto& p = (*it)[static_cast<std::size_t>(i)];
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number() ||
          !std::isfinite(p[0].get<double>()) || !std::isfinite(p[1].get<double>())) {
        throw std::runtime_error(where + ": " + field + "[" + std::to_string(i) + "] must be [x_m, y_m], two finite numbers");
      }
      m(0, i) = p[0].get<double>();
      m(1, i) = p[1].get<double>();
    }
    out.points[static_cast<std::size_t>(c)] = std::move(m);
  }
  return out;
}

void save_static_intents(const StaticIntents& intents, const std::filesystem::path& path) {
  nlohmann::ordered_json j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["frame"] = "agent: origin at the agent's centre, +x along its heading, +y to its left";
  j["units"] = "m";
  j["k"] = intents.k;
  j["provenance"] = intents.provenance;
  for (AgentClass c : kAgentClasses) {
    auto& arr = j["classes"][std::string(to_string(c))];
    arr = nlohmann::ordered_json::array();
    const auto& m = intents.of(c);
    for (Eigen::Index i = 0; i < m.cols(); ++i) arr.push_back({m(0, i), m(1, i)});
  }
  write_file_atomically(path, j.dump(1) + "\n");
}

const StaticIntents& default_static_intents() {
  static const StaticIntents intents = [] {
    ClassEndpoints endpoints;
    endpoints[static_cast<std::size_t>(AgentClass::vehicle)] = prior_endpoints({20.0, 2.0, 3.0, 0.25, 3.0}, 1, 6000);
    endpoints[static_cast<std::size_t>(AgentClass::cyclist)] = prior_endpoints({8.0, 1.0, 2.0, 0.35, 2.0}, 2, 6000);
    endpoints[static_cast<std::size_t>(AgentClass::pedestrian)] = prior_endpoints({2.2, 0.5, 1.0, 0.4, 1.0}, 3, 6000);
    return fit_static_intents(endpoints, {.k = 64, .seed = 0},
                              "built-in kinematic prior (constant acceleration and yaw rate over 8 s, seeded); "
                              "replace with `intentloop intents fit-static` on recorded data");
  }();
  return intents;
}

}  // namespace intentloop
