// The XML scanner against pugixml on every net SUMO ships: the same elements
// in the same order, at the same depth, with the same attributes and values.

#include <gtest/gtest.h>

#include <pugixml.hpp>

#include <filesystem>
#include <string>
#include <vector>

#include "bridge/sumo/xml_scanner.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

// "depth name a=v;b=w;" for every element, in document order.
void pugixml_elements(const pugi::xml_node& node, int depth, std::vector<std::string>& out) {
  for (pugi::xml_node child = node.first_child(); child; child = child.next_sibling()) {
    if (child.type() != pugi::node_element) continue;
    std::string line = std::to_string(depth) + " " + child.name() + " ";
    for (pugi::xml_attribute a = child.first_attribute(); a; a = a.next_attribute()) line += std::string(a.name()) + "=" + a.value() + ";";
    out.push_back(line);
    pugixml_elements(child, depth + 1, out);
  }
}

std::vector<std::string> scanner_elements(std::string text) {
  XmlScanner xml(text);
  std::vector<std::string> out;
  for (XmlScanner::Event e; (e = xml.next()) != XmlScanner::Event::end;) {
    if (e != XmlScanner::Event::open) continue;
    std::string line = std::to_string(xml.depth()) + " " + xml.name() + " ";
    for (const XmlAttribute& a : xml.attributes()) line += std::string(a.name) + "=" + a.value + ";";
    out.push_back(line);
  }
  return out;
}

TEST(XmlScannerOnSumoNets, ReadsEveryShippedNetAsPugixmlDoes) {
  std::vector<std::filesystem::path> nets;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(test::shipped_net(""))) {
    const std::string name = entry.path().filename().string();
    if (entry.is_regular_file() && name.size() > 8 && name.ends_with(".net.xml")) nets.push_back(entry.path());
  }
  ASSERT_GE(nets.size(), 10u) << "SUMO's shipped nets not found under " << test::shipped_net("");
  for (const auto& net : nets) {
    std::string text = test::read_bytes(net);
    pugi::xml_document doc;
    ASSERT_TRUE(doc.load_buffer(text.data(), text.size(), pugi::parse_escapes | pugi::parse_cdata, pugi::encoding_utf8)) << net;
    std::vector<std::string> expected;
    pugixml_elements(doc, 1, expected);
    const std::vector<std::string> got = scanner_elements(text);
    ASSERT_EQ(got.size(), expected.size()) << net;
    for (std::size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i], expected[i]) << net << ", element " << i;
  }
}

}  // namespace
}  // namespace intentloop
