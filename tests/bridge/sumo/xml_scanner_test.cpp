// The SUMO net reader's XML scanner on hand-written documents: what it reads,
// and where and why it rejects malformed XML.

#include "bridge/sumo/xml_scanner.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace intentloop {
namespace {

// Every event as text: "+name(a=1,b=2)@depth", "-name@depth", in order.
std::vector<std::string> events_of(std::string text) {
  XmlScanner xml(text);
  std::vector<std::string> out;
  for (XmlScanner::Event e; (e = xml.next()) != XmlScanner::Event::end;) {
    std::string line = (e == XmlScanner::Event::open ? "+" : "-") + std::string(xml.name());
    if (e == XmlScanner::Event::open) {
      line += "(";
      for (const XmlAttribute& a : xml.attributes()) line += std::string(a.name) + "=" + a.value + ";";
      line += ")";
    }
    out.push_back(line + "@" + std::to_string(xml.depth()));
  }
  return out;
}

TEST(XmlScanner, ReadsTagsAttributesAndDepthPastWhatItSkips) {
  const std::vector<std::string> events = events_of(
      "\xEF\xBB\xBF<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<!-- a <comment> -->\n"
      "<!DOCTYPE net [ <!ENTITY x \"y\"> ]>\n"
      "<net version='1.9'>\n  text <![CDATA[ <not a tag/> ]]>\n"
      "  <edge id=\"a\"  function = \"internal\"><lane id=\"a_0\" shape=\"0,0 1,1\"/></edge>\n"
      "  <?pi inside?><empty></empty>\n</net >\n<!-- after -->\n");
  const std::vector<std::string> expected = {"+net(version=1.9;)@1",
                                             "+edge(id=a;function=internal;)@2",
                                             "+lane(id=a_0;shape=0,0 1,1;)@3",
                                             "-lane@2",
                                             "-edge@1",
                                             "+empty()@2",
                                             "-empty@1",
                                             "-net@0"};
  EXPECT_EQ(events, expected);
}

TEST(XmlScanner, DecodesReferencesAndLeavesUnknownOnesAsTheyAre) {
  const std::vector<std::string> events =
      events_of("<n a=\"&lt;&gt;&amp;&quot;&apos;\" b='&#65;&#x42;&#x20AC;\"' c=\"x&y;&z&#0;&#x110000;\" d=\"\"/>");
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0], "+n(a=<>&\"';b=AB\xE2\x82\xAC\";c=x&y;&z&#0;&#x110000;;d=;)@1");
}

TEST(XmlScanner, GivesEachTagsOffset) {
  std::string text = "<net>\n  <edge id=\"e\"/>\n</net>";
  XmlScanner xml(text);
  ASSERT_EQ(xml.next(), XmlScanner::Event::open);
  EXPECT_EQ(xml.offset(), 0u);
  ASSERT_EQ(xml.next(), XmlScanner::Event::open);
  EXPECT_EQ(xml.offset(), 8u);
  ASSERT_EQ(xml.next(), XmlScanner::Event::close);  // the self-closing tag's close
  EXPECT_STREQ(xml.name(), "edge");
  ASSERT_EQ(xml.next(), XmlScanner::Event::close);
  EXPECT_EQ(xml.offset(), 23u);
  EXPECT_EQ(xml.next(), XmlScanner::Event::end);
  EXPECT_EQ(xml.next(), XmlScanner::Event::end);
}

// The error a malformed document raises: its offset and message.
std::pair<std::size_t, std::string> error_of(std::string text) {
  try {
    XmlScanner xml(text);
    while (xml.next() != XmlScanner::Event::end) {
    }
  } catch (const XmlError& e) {
    return {e.offset(), e.what()};
  }
  return {0, "no error"};
}

TEST(XmlScanner, RejectsMalformedXmlSayingWhereAndWhy) {
  struct Case {
    const char* text;
    std::size_t offset;
    const char* message;
  };
  const Case cases[] = {
      {"", 0, "no root element"},
      {"  <!-- only -->", 15, "no root element"},
      {"<net><edge></net>", 11, "</net> does not close <edge>"},
      {"<net>\n<edge>", 6, "<edge> is not closed"},
      {"<net/></edge>", 6, "</edge> closes no element"},
      {"<net/><net/>", 6, "a second root element"},
      {"<net a></net>", 6, "attribute 'a' has no '='"},
      {"<net a=1></net>", 7, "the value of attribute 'a' is not quoted"},
      {"<net a=\"1></net>", 7, "an attribute value is not closed"},
      {"<net a=\"1\"b=\"2\"/>", 10, "unexpected 'b' in <net>"},
      {"<net a=\"1\"", 0, "the text ends inside <net>"},
      {"<net", 4, "the text ends inside a tag"},
      {"<net/><", 6, "the text ends inside a tag"},
      {"<net><!x></net>", 5, "unknown markup '<!'"},
      {"<net><!-- open </net>", 5, "a comment is not closed"},
      {"<![CDATA[x]]><net/>", 0, "CDATA outside the root element"},
      {"<net><></net>", 6, "expected the name of an element"},
      {"<net =\"1\"/>", 5, "expected the name of an attribute"},
      {"<net/ >", 4, "expected '/>'"},
  };
  for (const Case& c : cases) {
    const auto [offset, message] = error_of(c.text);
    EXPECT_NE(message.find(c.message), std::string::npos) << "'" << c.text << "': " << message;
    EXPECT_EQ(offset, c.offset) << "'" << c.text << "': " << message;
  }
  // A NUL byte where markup should be is malformed, not an end.
  const auto [offset, message] = error_of(std::string("<net>\0</net>\0", 13));
  EXPECT_EQ(message, "no error");  // character data may hold anything; the scanner does not read it
  const auto nul_name = error_of(std::string("<ne\0t/>", 7));
  EXPECT_EQ(nul_name.first, 3u) << nul_name.second;
}

}  // namespace
}  // namespace intentloop
