#include "sim/scenario/net_wait_points.hpp"

#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>

#include <pugixml.hpp>

#include "common/atomic_file.hpp"

namespace intentloop {
namespace {

using LinkKey = std::tuple<std::string, std::string, std::string, std::string>;  // from, to, fromLane, toLane

pugi::xml_node load_net(pugi::xml_document& doc, const std::filesystem::path& file) {
  const pugi::xml_parse_result parsed = doc.load_file(file.c_str());
  if (!parsed) throw std::runtime_error(file.string() + ": not a SUMO net (" + parsed.description() + ")");
  const pugi::xml_node net = doc.child("net");
  if (!net) throw std::runtime_error(file.string() + ": no <net> element");
  return net;
}

// Each link of a normal edge whose internal lane ends at an internal
// junction: the length of that first part, m (where its drivers wait).
std::map<LinkKey, double> wait_points(const std::filesystem::path& file) {
  pugi::xml_document doc;
  const pugi::xml_node net = load_net(doc, file);
  std::map<std::string, double> lane_length_m;
  for (const pugi::xml_node e : net.children("edge")) {
    for (const pugi::xml_node l : e.children("lane")) lane_length_m[l.attribute("id").as_string()] = l.attribute("length").as_double();
  }
  std::set<std::string> split;  // internal lanes followed by another internal lane
  for (const pugi::xml_node c : net.children("connection")) {
    const std::string from = c.attribute("from").as_string();
    if (!from.starts_with(':') || !c.attribute("via")) continue;
    split.insert(from + "_" + c.attribute("fromLane").as_string());
  }
  std::map<LinkKey, double> out;
  for (const pugi::xml_node c : net.children("connection")) {
    const std::string from = c.attribute("from").as_string(), via = c.attribute("via").as_string();
    if (from.starts_with(':') || !split.contains(via)) continue;
    const auto length = lane_length_m.find(via);
    if (length == lane_length_m.end()) throw std::runtime_error(file.string() + ": connection via lane '" + via + "', which it does not have");
    out[{from, c.attribute("to").as_string(), c.attribute("fromLane").as_string(), c.attribute("toLane").as_string()}] = length->second;
  }
  return out;
}

}  // namespace

std::size_t write_earlier_wait_points(const std::filesystem::path& narrow, const std::filesystem::path& wide,
                                      const std::filesystem::path& out, double min_gain_m) {
  const std::map<LinkKey, double> narrow_m = wait_points(narrow), wide_m = wait_points(wide);
  pugi::xml_document file;  // pugixml escapes the ids
  pugi::xml_node connections = file.append_child("connections");
  std::size_t moved = 0;
  for (const auto& [key, wide_wait_m] : wide_m) {
    const auto n = narrow_m.find(key);
    if (n == narrow_m.end() || n->second > wide_wait_m - min_gain_m) continue;
    const auto& [from, to, from_lane, to_lane] = key;
    pugi::xml_node c = connections.append_child("connection");
    c.append_attribute("from") = from.c_str();
    c.append_attribute("to") = to.c_str();
    c.append_attribute("fromLane") = from_lane.c_str();
    c.append_attribute("toLane") = to_lane.c_str();
    std::ostringstream pos;
    pos.precision(2);
    pos << std::fixed << n->second;
    c.append_attribute("contPos") = pos.str().c_str();
    ++moved;
  }
  std::ostringstream x;
  file.save(x, "  ");
  write_file_atomically(out, x.str());
  return moved;
}

}  // namespace intentloop
