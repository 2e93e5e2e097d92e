#include "sim/scenario/net_xml.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace intentloop {

pugi::xml_node load_net_xml(pugi::xml_document& doc, const std::filesystem::path& file) {
  const pugi::xml_parse_result parsed = doc.load_file(file.c_str(), pugi::parse_default, pugi::encoding_utf8);
  if (!parsed) throw std::runtime_error(file.string() + ": not a SUMO net (" + parsed.description() + ")");
  const pugi::xml_node net = doc.child("net");
  if (!net) throw std::runtime_error(file.string() + ": no <net> element");
  return net;
}

std::vector<Eigen::Vector2d> parse_shape(const char* text, const std::filesystem::path& file, const std::string& element) {
  std::vector<Eigen::Vector2d> points;
  std::istringstream in(text);
  std::string pair;
  while (in >> pair) {
    double x = 0.0, y = 0.0;
    char comma = 0;
    std::istringstream p(pair);
    if (!(p >> x >> comma >> y) || comma != ',' || !std::isfinite(x) || !std::isfinite(y)) {
      throw std::runtime_error(file.string() + ": " + element + ": bad shape point '" + pair + "'");
    }
    points.emplace_back(x, y);
  }
  return points;
}

}  // namespace intentloop
