#include "sim/scenario/net_wait_points.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <pugixml.hpp>

#include "common/atomic_file.hpp"
#include "common/math_util.hpp"
#include "sim/scenario/net_xml.hpp"

namespace intentloop {
namespace {

using Polyline = std::vector<Eigen::Vector2d>;

struct NetLane {
  Polyline shape;
  bool bicycles_only = false, pedestrians_only = false;
};

struct WaitNet {
  std::map<std::string, NetLane> lanes;
  std::map<std::string, std::string> next_internal;           // internal lane -> the internal lane after it
  std::map<std::string, std::vector<std::string>> foes;       // internal junction -> its foe lanes
};

WaitNet read_wait_net(const pugi::xml_node net, const std::filesystem::path& file) {
  WaitNet w;
  for (const pugi::xml_node e : net.children("edge")) {
    for (const pugi::xml_node l : e.children("lane")) {
      const std::string allow = l.attribute("allow").as_string(), id = l.attribute("id").as_string();
      w.lanes[id] = {parse_shape(l.attribute("shape").as_string(), file, "lane '" + id + "'"), allow == "bicycle", allow == "pedestrian"};
    }
  }
  for (const pugi::xml_node c : net.children("connection")) {
    const std::string from = c.attribute("from").as_string();
    if (from.starts_with(':') && c.attribute("via")) {
      w.next_internal[from + "_" + c.attribute("fromLane").as_string()] = c.attribute("via").as_string();
    }
  }
  for (const pugi::xml_node j : net.children("junction")) {
    if (std::string(j.attribute("type").as_string()) != "internal") continue;
    std::istringstream in(j.attribute("intLanes").as_string());
    std::vector<std::string>& foes = w.foes[j.attribute("id").as_string()];
    for (std::string lane; in >> lane;) foes.push_back(lane);
  }
  return w;
}

double distance_m(const Eigen::Vector2d& p, const Polyline& line) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < line.size(); ++i) best = std::min(best, point_segment_distance_m(p, line[i], line[i + 1]));
  return best;
}

double length_m(const Polyline& line) {
  double s = 0.0;
  for (std::size_t i = 0; i + 1 < line.size(); ++i) s += (line[i + 1] - line[i]).norm();
  return s;
}

// The point `at_m` along `line` and the direction there.
std::pair<Eigen::Vector2d, Eigen::Vector2d> pose_at(const Polyline& line, double at_m) {
  for (std::size_t i = 0; i + 1 < line.size(); ++i) {
    const Eigen::Vector2d d = line[i + 1] - line[i];
    const double step = d.norm();
    if (step < 1e-9) continue;
    if (at_m <= step || i + 2 == line.size()) return {line[i] + std::min(at_m, step) / step * d, d / step};
    at_m -= step;
  }
  return {line.front(), Eigen::Vector2d(1.0, 0.0)};
}

// The foe lanes a waiter at internal junction `junction` must clear, with
// the internal lanes each leads on to (a foe past its own wait point is
// still in the way), and their half widths.
std::vector<std::pair<const Polyline*, double>> paths_to_clear(const WaitNet& w, const std::string& junction,
                                                               const WaitClearance& c) {
  std::vector<std::pair<const Polyline*, double>> out;
  const auto foes = w.foes.find(junction);
  if (foes == w.foes.end()) return out;
  std::set<std::string> seen;
  for (std::string lane : foes->second) {
    while (seen.insert(lane).second) {
      const auto l = w.lanes.find(lane);
      if (l == w.lanes.end() || l->second.pedestrians_only) break;
      out.emplace_back(&l->second.shape, l->second.bicycles_only ? c.bicycle_half_width_m : c.car_half_width_m);
      const auto next = w.next_internal.find(lane);
      if (next == w.next_internal.end()) break;
      lane = next->second;
    }
  }
  return out;
}

// The last point of `lane` (m from its start) at which a front of half width
// `half_width_m` clears every path, or min_wait_m where none does.
double clear_wait_m(const Polyline& lane, double half_width_m, const std::vector<std::pair<const Polyline*, double>>& paths,
                    const WaitClearance& c) {
  constexpr double kStep_m = 0.1;
  for (double at = length_m(lane); at > c.min_wait_m; at -= kStep_m) {
    const auto [front, dir] = pose_at(lane, at);
    const Eigen::Vector2d side(-dir.y(), dir.x());
    const bool clear = std::all_of(paths.begin(), paths.end(), [&](const auto& path) {
      const double need = path.second + c.margin_m;
      return distance_m(front + half_width_m * side, *path.first) >= need &&
             distance_m(front - half_width_m * side, *path.first) >= need && distance_m(front, *path.first) >= need;
    });
    if (clear) return at;
  }
  return c.min_wait_m;
}

}  // namespace

std::size_t write_clear_wait_points(const std::filesystem::path& file, const std::filesystem::path& out,
                                    const WaitClearance& clearance) {
  pugi::xml_document doc;
  const pugi::xml_node net = load_net_xml(doc, file);
  const WaitNet w = read_wait_net(net, file);
  pugi::xml_document moves;  // pugixml escapes the ids
  pugi::xml_node connections = moves.append_child("connections");
  std::size_t moved = 0;
  for (const pugi::xml_node c : net.children("connection")) {
    const std::string from = c.attribute("from").as_string(), via = c.attribute("via").as_string();
    if (from.starts_with(':') || via.empty()) continue;
    const auto next = w.next_internal.find(via);
    if (next == w.next_internal.end()) continue;  // no internal junction on this link
    const auto lane = w.lanes.find(via);
    if (lane == w.lanes.end()) throw std::runtime_error(file.string() + ": connection via lane '" + via + "', which it does not have");
    if (lane->second.bicycles_only) continue;  // netconvert's point (see the header)
    const double half_width_m = clearance.car_half_width_m;
    const double now_m = length_m(lane->second.shape);
    const double wait_m = clear_wait_m(lane->second.shape, half_width_m, paths_to_clear(w, next->second, clearance), clearance);
    if (wait_m > now_m - clearance.min_gain_m) continue;
    pugi::xml_node m = connections.append_child("connection");
    for (const char* key : {"from", "to", "fromLane", "toLane"}) m.append_attribute(key) = c.attribute(key).as_string();
    std::ostringstream pos;
    pos.precision(2);
    pos << std::fixed << wait_m;
    m.append_attribute("contPos") = pos.str().c_str();
    ++moved;
  }
  std::ostringstream x;
  moves.save(x, "  ");
  write_file_atomically(out, x.str());
  return moved;
}

}  // namespace intentloop
