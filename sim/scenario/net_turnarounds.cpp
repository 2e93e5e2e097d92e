#include "sim/scenario/net_turnarounds.hpp"

#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include <pugixml.hpp>

#include "common/atomic_file.hpp"
#include "sim/scenario/net_xml.hpp"

namespace intentloop {

std::size_t write_turnaround_deletions(const std::filesystem::path& in, const std::filesystem::path& out) {
  pugi::xml_document doc;
  const pugi::xml_node net = load_net_xml(doc, in);
  std::map<std::string, std::string> to_node;             // normal edge -> the junction it ends at
  std::map<std::string, std::set<std::string>> out_edges;  // junction -> the normal edges leaving it
  for (const pugi::xml_node e : net.children("edge")) {
    if (std::string(e.attribute("function").as_string()) == "internal") continue;
    to_node[e.attribute("id").as_string()] = e.attribute("to").as_string();
    out_edges[e.attribute("from").as_string()].insert(e.attribute("id").as_string());
  }
  std::set<std::pair<std::string, std::string>> deleted;
  for (const pugi::xml_node c : net.children("connection")) {
    if (std::string(c.attribute("dir").as_string()) != "t") continue;
    const std::string from = c.attribute("from").as_string(), to = c.attribute("to").as_string();
    const auto node = to_node.find(from);
    if (node == to_node.end()) continue;  // an internal lane's own link
    const std::set<std::string>& ways_out = out_edges[node->second];
    const bool dead_end = ways_out.size() == 1 && ways_out.contains(to);
    if (!dead_end) deleted.emplace(from, to);
  }
  pugi::xml_document file;  // pugixml escapes the ids
  pugi::xml_node connections = file.append_child("connections");
  for (const auto& [from, to] : deleted) {
    pugi::xml_node d = connections.append_child("delete");
    d.append_attribute("from") = from.c_str();
    d.append_attribute("to") = to.c_str();
  }
  std::ostringstream x;
  file.save(x, "  ");
  write_file_atomically(out, x.str());
  return deleted.size();
}

}  // namespace intentloop
