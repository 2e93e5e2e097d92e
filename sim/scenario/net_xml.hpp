#pragma once
// What the net passes (fillet, turnarounds, wait points) read from a SUMO
// .net.xml the same way: its <net> element and its shape attributes.

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <pugixml.hpp>

namespace intentloop {

/// Loads `file` into `doc` and returns its <net> element; throws
/// std::runtime_error naming the file when it does not parse or has none.
pugi::xml_node load_net_xml(pugi::xml_document& doc, const std::filesystem::path& file);

/// The points of a SUMO shape ("x,y x,y ..."); throws std::runtime_error
/// naming the file, the element and the point that is not two finite numbers.
std::vector<Eigen::Vector2d> parse_shape(const char* text, const std::filesystem::path& file, const std::string& element);

}  // namespace intentloop
