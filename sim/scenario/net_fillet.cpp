#include "sim/scenario/net_fillet.hpp"
#include "sim/scenario/net_xml.hpp"

#include <pugixml.hpp>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>

namespace intentloop {
namespace {

constexpr double kDegree = std::numbers::pi / 180.0;

// The arc replacing vertex `b` between `a` and `c`, appended to `out`; false
// when the vertex turns too little to round.
bool append_arc(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c, const FilletOptions& options,
                std::vector<Eigen::Vector2d>& out) {
  const double in_m = (b - a).norm(), out_m = (c - b).norm();
  if (in_m <= 0.0 || out_m <= 0.0) return false;
  const Eigen::Vector2d u = (b - a) / in_m, w = (c - b) / out_m;
  const double turn_rad = std::atan2(u.x() * w.y() - u.y() * w.x(), u.dot(w));  // signed, left positive
  if (std::abs(turn_rad) < options.min_turn_deg * kDegree || std::abs(turn_rad) > std::numbers::pi - 1e-6) return false;
  const double tangent_m = options.segment_share * std::min(in_m, out_m);
  const double radius_m = tangent_m / std::tan(0.5 * std::abs(turn_rad));
  const Eigen::Vector2d start = b - tangent_m * u;
  const Eigen::Vector2d left(-u.y(), u.x());
  const Eigen::Vector2d centre = start + (turn_rad > 0.0 ? 1.0 : -1.0) * radius_m * left;
  const double start_angle = std::atan2(start.y() - centre.y(), start.x() - centre.x());
  const int pieces = std::max(1, static_cast<int>(std::ceil(std::abs(turn_rad) / (options.max_arc_step_deg * kDegree))));
  for (int j = 0; j <= pieces; ++j) {
    const double angle = start_angle + turn_rad * j / pieces;
    out.push_back(centre + radius_m * Eigen::Vector2d(std::cos(angle), std::sin(angle)));
  }
  return true;
}

std::string format_shape(const std::vector<Eigen::Vector2d>& points) {
  std::string text;
  char buffer[64];
  for (const Eigen::Vector2d& p : points) {
    std::snprintf(buffer, sizeof buffer, "%s%.2f,%.2f", text.empty() ? "" : " ", p.x(), p.y());
    text += buffer;
  }
  return text;
}

// Fillets the element's `shape` in place; the number of vertices rounded.
std::size_t fillet_shape(pugi::xml_node node, const std::filesystem::path& file, const FilletOptions& options) {
  pugi::xml_attribute shape = node.attribute("shape");
  if (!shape) return 0;
  const std::string element = std::string("<") + node.name() + " id=\"" + node.attribute("id").value() + "\">";
  const auto points = parse_shape(shape.value(), file, element);
  if (points.size() < 3) return 0;
  const auto rounded = fillet_polyline(points, options);
  if (rounded.size() == points.size()) return 0;
  shape.set_value(format_shape(rounded).c_str());
  return rounded.size() > points.size() ? rounded.size() - points.size() : 0;
}

}  // namespace

std::vector<Eigen::Vector2d> fillet_polyline(const std::vector<Eigen::Vector2d>& points, const FilletOptions& options) {
  if (points.size() < 3) return points;
  std::vector<Eigen::Vector2d> out = {points.front()};
  for (std::size_t i = 1; i + 1 < points.size(); ++i) {
    if (!append_arc(points[i - 1], points[i], points[i + 1], options, out)) out.push_back(points[i]);
  }
  out.push_back(points.back());
  // Arcs of neighbouring vertices may meet: drop points closer than SUMO's 0.01 m precision.
  std::vector<Eigen::Vector2d> kept = {out.front()};
  for (std::size_t i = 1; i + 1 < out.size(); ++i) {
    if ((out[i] - kept.back()).norm() > 0.05 && (out[i] - out.back()).norm() > 0.05) kept.push_back(out[i]);
  }
  kept.push_back(out.back());
  return kept;
}

std::size_t fillet_net_edges(const std::filesystem::path& in, const std::filesystem::path& out, const FilletOptions& options) {
  pugi::xml_document doc;
  pugi::xml_node net = load_net_xml(doc, in);
  std::size_t grown = 0;
  for (pugi::xml_node edge : net.children("edge")) {
    if (edge.attribute("function")) continue;  // internal lanes, crossings, walking areas: netconvert's own
    grown += fillet_shape(edge, in, options);
    for (pugi::xml_node lane : edge.children("lane")) {
      if (lane.attribute("customShape").as_bool()) grown += fillet_shape(lane, in, options);
    }
  }
  if (!doc.save_file(out.c_str(), "  ")) throw std::runtime_error(out.string() + ": cannot write");
  return grown;
}

}  // namespace intentloop
