#include "bridge/sumo/sumo_net.hpp"

#include <pugixml.hpp>

#include <algorithm>
#include <cmath>
#include <array>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <span>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include "common/flat_string_map.hpp"
#include "common/parse_double.hpp"

namespace intentloop {
namespace {

// Edges with more lanes than this are not roads.
constexpr int kMaxLaneIndex = 1000;

// Whether NUL-terminated `name` is `literal`: compared inline, a character at a
// time, stopping at the first difference (so never past name's end); no
// strlen per attribute, which was a few percent of reading a city net.
template <std::size_t N>
bool name_is(const char* name, const char (&literal)[N]) {
  for (std::size_t i = 0; i < N; ++i) {
    if (name[i] != literal[i]) return false;
  }
  return true;
}

// 1-based line of a byte offset; only computed on errors.
int line_at(std::string_view text, std::ptrdiff_t offset) {
  if (offset < 0) return 0;
  const auto end = text.begin() + static_cast<std::ptrdiff_t>(std::min(static_cast<std::size_t>(offset), text.size()));
  return 1 + static_cast<int>(std::count(text.begin(), end, '\n'));
}

// Entities are decoded (ids may carry them); line-ending and attribute-whitespace
// normalisation are skipped: SUMO writes neither, and they cost a pass over 5 MB.
constexpr unsigned kParseFlags = pugi::parse_escapes | pugi::parse_cdata;

class NetReader {
 public:
  NetReader(std::filesystem::path path, LaneGraphOptions options) : path_(std::move(path)), options_(options) {}

  /// Reads the file at path_.
  SumoNet read() {
    load_text();
    return parse();
  }

  /// Parses `text`; path_ only names it in errors.
  SumoNet read(std::string text) {
    if (text.empty()) throw MapError(path_.string() + ": net is empty");
    given_text_ = std::move(text);
    text_ = {given_text_.data(), given_text_.size()};
    return parse();
  }

 private:
  SumoNet parse() {
    parse_xml();
    const pugi::xml_node net = doc_.document_element();
    if (std::strcmp(net.name(), "net") != 0) {
      fail(net, std::string("not a SUMO network: the root element is <") + net.name() + ">, expected <net>");
    }
    sort_elements(net);
    read_lanes();
    read_connections();
    read_junctions();
    release_text();
    bool has_vehicle_lane = std::any_of(specs_.begin(), specs_.end(),
                                        [](const LaneSpec& s) { return s.permitted.contains(AgentClass::vehicle); });
    if (!has_vehicle_lane) {
      throw MapError(path_.string() + ": no lane permits vehicles (" + std::to_string(specs_.size()) +
                     " lanes read); dynamic intents need a road network");
    }
    LaneGraph graph = LaneGraph::build(std::move(specs_), successor_links_, opposite_links_, path_.string(), options_);
    return SumoNet{path_, std::move(graph), std::move(connections_), std::move(junction_shapes_)};
  }

  // Everything the graph needs is copied out of the text by now. Freed before
  // the graph is built, the text's and the DOM's memory (Berlin: 15 MB) holds
  // its nodes, instead of fresh pages the kernel must zero: what a city net's
  // conversion mostly waits for.
  void release_text() {
    lanes_of_edge_ = {};  // their keys point into the text
    allowed_ = {};
    disallowed_ = {};
    neigh_nodes_ = {};
    edge_elements_ = {};
    junction_elements_ = {};
    connection_elements_ = {};
    doc_.reset();
    owned_text_.reset();
    given_text_ = {};
    text_ = {};
  }

  [[noreturn]] void fail(const pugi::xml_node& node, const std::string& message) {
    std::ostringstream out;
    out << path_.string();
    if (node) out << ':' << line_of(node);
    out << ": " << message;
    throw MapError(out.str());
  }

  int line_of(const pugi::xml_node& node) const { return line_at(text(), node.offset_debug()); }
  std::string_view text() const { return {text_.data(), text_.size()}; }

  void load_text() {
    std::error_code ec;
    if (!std::filesystem::exists(path_, ec)) throw MapError(path_.string() + ": net file does not exist");
    std::ifstream in(path_, std::ios::binary | std::ios::ate);
    if (!in) throw MapError(path_.string() + ": cannot open net file: " + std::strerror(errno));
    const auto size = static_cast<std::size_t>(in.tellg());
    if (size == 0) throw MapError(path_.string() + ": net file is empty");
    // Uninitialised: std::string's resize would write 5 MB of zeros (city
    // nets) only for the read to overwrite them.
    owned_text_.reset(new char[size]);
    in.seekg(0);
    if (!in.read(owned_text_.get(), static_cast<std::streamsize>(size))) {
      throw MapError(path_.string() + ": cannot read net file: " + std::strerror(errno));
    }
    text_ = {owned_text_.get(), size};
  }

  void parse_xml() {
    const pugi::xml_parse_result result =
        doc_.load_buffer_inplace(text_.data(), text_.size(), kParseFlags, pugi::encoding_utf8);
    if (!result) {
      throw MapError(path_.string() + ":" + std::to_string(line_at(text(), result.offset)) +
                     ": malformed XML: " + result.description());
    }
  }

  // A bound for parsing a value: parsed in place, every value ends in a NUL
  // inside the text, which stops a number as any other character does, so
  // the text's end serves and the value need not be measured first.
  const char* value_end(const char* value) const {
    const char* text_end = text_.data() + text_.size();
    const std::less<const char*> before;  // a total order for any two pointers
    if (!before(value, text_.data()) && before(value, text_end)) return text_end;
    return value + std::strlen(value);  // pugixml's "" for a missing value
  }

  // What an error names ("lane 'a_0'"), spelled out only on an error: making
  // the string for every lane was a measurable part of reading a city net.
  struct Owner {
    const char* before;
    std::string_view id;
    const char* after;
    std::string str() const { return before + std::string(id) + after; }
  };

  double number(const pugi::xml_node& node, const pugi::xml_attribute& attr, const char* attribute,
                const Owner& owner, bool required, double fallback) {
    if (!attr) {
      if (required) fail(node, owner.str() + " has no '" + attribute + "' attribute");
      return fallback;
    }
    const char* text = attr.value();
    double value = 0.0;
    const auto [end, ec] = parse_double(text, value_end(text), value);
    if (ec != std::errc() || *end != '\0' || !std::isfinite(value)) {
      fail(node, owner.str() + " has a bad '" + attribute + "' value '" + text + "'");
    }
    return value;
  }

  // A lane's permissions, parsed once per distinct list: a city net's lanes
  // share a handful of long allow/disallow lists.
  VClassSet permissions(const char* allow, const char* disallow) {
    auto cached = [](auto& sets, const char* list, auto parse) {
      auto [it, fresh] = sets.try_emplace(std::string_view(list));
      if (fresh) it->second = parse();
      return it->second;
    };
    if (allow != nullptr) return cached(allowed_, allow, [&] { return vclasses_from_permissions(allow, nullptr); });
    if (disallow == nullptr) return VClassSet::all();
    return cached(disallowed_, disallow, [&] { return vclasses_from_permissions(nullptr, disallow); });
  }

  std::vector<Eigen::Vector2d> parse_shape(const pugi::xml_node& node, const pugi::xml_attribute& attr,
                                           const Owner& owner) {
    if (!attr) fail(node, owner.str() + " has no 'shape' attribute");
    std::vector<Eigen::Vector2d> points;
    const char* p = attr.value();
    const char* end = value_end(p);
    while (*p != '\0') {
      while (*p == ' ') ++p;
      if (*p == '\0') break;
      double xyz[3] = {0, 0, 0};
      int dims = 0;
      while (dims < 3) {
        const auto [next, ec] = parse_double(p, end, xyz[dims]);
        if (ec != std::errc()) fail(node, owner.str() + " has a malformed shape near '" + std::string(p, strnlen(p, 20)) + "'");
        ++dims;
        p = next;
        if (*p == ',') ++p;
        else break;
      }
      if (dims < 2) fail(node, owner.str() + " has a shape point with fewer than two coordinates");
      points.emplace_back(xyz[0], xyz[1]);
    }
    return points;
  }

  // One pass over <net>'s children sorts out the elements read and sizes the
  // tables: growing them lane by lane moved every spec several times and
  // touched twice the memory.
  void sort_elements(const pugi::xml_node& net) {
    std::size_t lanes = 0;
    for (pugi::xml_node child = net.first_child(); child; child = child.next_sibling()) {
      const std::string_view name = child.name();
      if (name == "connection") {
        connection_elements_.push_back(child);
      } else if (name == "junction") {
        junction_elements_.push_back(child);
      } else if (name == "edge") {
        edge_elements_.push_back(child);
        for (pugi::xml_node lane = child.child("lane"); lane; lane = lane.next_sibling("lane")) ++lanes;
      }
    }
    specs_.reserve(lanes);
    lanes_of_edge_.reserve(edge_elements_.size());
    successor_links_.reserve(connection_elements_.size());
    connections_.reserve(connection_elements_.size());
  }

  static LaneFunction edge_function(std::string_view name, bool& ok) {
    ok = true;
    if (name.empty() || name == "normal" || name == "connector") return LaneFunction::normal;
    if (name == "internal") return LaneFunction::internal;
    if (name == "crossing") return LaneFunction::crossing;
    if (name == "walkingarea") return LaneFunction::walkingarea;
    ok = false;
    return LaneFunction::normal;
  }

  void read_lanes() {
    std::vector<std::pair<LaneId, std::string>> neighbours;  // lane -> <neigh lane=...>
    for (const pugi::xml_node& edge : edge_elements_) {
      const char* id_value = nullptr;  // the first of each, as attribute() finds them
      const char* function_name = nullptr;
      for (pugi::xml_attribute a = edge.first_attribute(); a; a = a.next_attribute()) {
        if (id_value == nullptr && name_is(a.name(), "id")) id_value = a.value();
        else if (function_name == nullptr && name_is(a.name(), "function")) function_name = a.value();
      }
      if (id_value == nullptr) id_value = "";
      if (function_name == nullptr) function_name = "";
      const std::string edge_id = id_value;
      if (edge_id.empty()) fail(edge, "<edge> without an 'id'");
      bool ok = true;
      const LaneFunction function = edge_function(function_name, ok);
      // Edge ids point into the parsed buffer, which outlives the map.
      auto [slot, fresh] = lanes_of_edge_.try_emplace(std::string_view(id_value, edge_id.size()),
                                                      EdgeLanes{static_cast<LaneId>(specs_.size()), 0});
      if (!fresh) fail(edge, "edge '" + edge_id + "' is defined twice");
      EdgeLanes& edge_lanes = *slot;
      if (!ok) fail(edge, "edge '" + edge_id + "' has an unknown function '" + function_name + "'");
      for (pugi::xml_node lane = edge.child("lane"); lane; lane = lane.next_sibling("lane")) {
        // One pass over the attributes instead of a lookup per name: this loop
        // dominates conversion time on city-sized nets.
        pugi::xml_attribute id_attr, index_attr, speed_attr, length_attr, width_attr, shape_attr;
        const char* allow = nullptr;
        const char* disallow = nullptr;
        LaneSpec spec;
        for (pugi::xml_attribute a = lane.first_attribute(); a; a = a.next_attribute()) {
          const char* name = a.name();
          if (name_is(name, "id")) id_attr = a;
          else if (name_is(name, "index")) index_attr = a;
          else if (name_is(name, "speed")) speed_attr = a;
          else if (name_is(name, "length")) length_attr = a;
          else if (name_is(name, "width")) width_attr = a;
          else if (name_is(name, "shape")) shape_attr = a;
          else if (name_is(name, "allow")) allow = a.value();
          else if (name_is(name, "disallow")) disallow = a.value();
          else if (name_is(name, "changeLeft")) spec.change_left_vclasses = permissions(a.value(), nullptr);
          else if (name_is(name, "changeRight")) spec.change_right_vclasses = permissions(a.value(), nullptr);
        }
        spec.id = id_attr.value();
        if (spec.id.empty()) fail(lane, "a <lane> of edge '" + edge_id + "' has no 'id'");
        const Owner owner{"lane '", spec.id, "'"};
        spec.edge_id = edge_id;
        spec.function = function;
        const double index = number(lane, index_attr, "index", owner, true, 0);
        // A lane's index on its edge; anything else (fuzz_net found 8.9e61) is not one, and
        // converting it to int would be undefined.
        if (!(index >= 0.0 && index <= kMaxLaneIndex && index == std::floor(index))) {
          fail(lane, owner.str() + " has index '" + std::string(index_attr.value()) + "', not a lane index (0 to " +
                         std::to_string(kMaxLaneIndex) + ")");
        }
        spec.index = static_cast<int>(index);
        spec.speed_limit_mps = number(lane, speed_attr, "speed", owner, true, 0);
        spec.length_m = number(lane, length_attr, "length", owner, true, 0);
        spec.width_m = number(lane, width_attr, "width", owner, false, 3.2);  // SUMO's default lane width
        if (!(spec.width_m > 0.0)) fail(lane, owner.str() + " has a non-positive width " + width_attr.value());
        if (spec.speed_limit_mps < 0.0) fail(lane, owner.str() + " has a negative speed " + speed_attr.value());
        spec.shape = parse_shape(lane, shape_attr, owner);
        if (spec.shape.size() < 2) {
          fail(lane, owner.str() + " has a shape of " + std::to_string(spec.shape.size()) + " point(s); a lane needs at least 2");
        }
        if (function != LaneFunction::internal &&
            std::all_of(spec.shape.begin(), spec.shape.end(), [&](const Eigen::Vector2d& p) { return p == spec.shape[0]; })) {
          fail(lane, owner.str() + " has a shape of length zero");
        }
        spec.vclasses = permissions(allow, disallow);
        spec.permitted = spec.vclasses->agent_classes();
        const auto id = static_cast<LaneId>(specs_.size());
        if (spec.index < 0) fail(lane, owner.str() + " has a negative index");
        ++edge_lanes.count;
        for (pugi::xml_node neigh = lane.child("neigh"); neigh; neigh = neigh.next_sibling("neigh")) {
          neighbours.emplace_back(id, neigh.attribute("lane").value());
          neigh_nodes_.push_back(neigh);
        }
        specs_.push_back(std::move(spec));
      }
    }
    for (std::size_t i = 0; i < neighbours.size(); ++i) {
      const LaneId other = lane_by_id(neighbours[i].second);
      if (other == kNoId) fail(neigh_nodes_[i], "<neigh> names unknown lane '" + neighbours[i].second + "'");
      opposite_links_.push_back({neighbours[i].first, other});
    }
  }

  // The lane with `index` on `edge`, or kNoId. An edge's lanes are consecutive in
  // specs_, normally in index order; the scan covers files that list them otherwise.
  LaneId lane_at(std::string_view edge, int index) const {
    const EdgeLanes* lanes = lanes_of_edge_.find(edge);
    if (lanes == nullptr || index < 0) return kNoId;
    const auto [first, count] = *lanes;
    if (static_cast<std::uint32_t>(index) < count && specs_[first + static_cast<LaneId>(index)].index == index) {
      return first + static_cast<LaneId>(index);
    }
    for (LaneId l = first; l < first + count; ++l) {
      if (specs_[l].index == index) return l;
    }
    return kNoId;
  }

  // SUMO lane ids are <edge id>_<index>.
  LaneId lane_by_id(std::string_view id) const {
    const std::size_t cut = id.rfind('_');
    if (cut == std::string_view::npos) return kNoId;
    int index = -1;
    const auto [end, ec] = std::from_chars(id.data() + cut + 1, id.data() + id.size(), index);
    if (ec != std::errc() || end != id.data() + id.size()) return kNoId;
    return lane_at(id.substr(0, cut), index);
  }

  LaneId lane_of(const pugi::xml_node& conn, const pugi::xml_attribute& edge, const pugi::xml_attribute& index,
                 const char* edge_attr) {
    const LaneId lane = lane_at(edge.value(), index.as_int(-1));
    if (lane == kNoId) {
      fail(conn, std::string("<connection> ") + edge_attr + " names unknown lane '" + edge.value() + "_" + index.value() + "'");
    }
    return lane;
  }

  void read_junctions() {
    for (const pugi::xml_node& j : junction_elements_) {
      const std::string_view type = j.attribute("type").value();
      const pugi::xml_attribute shape = j.attribute("shape");
      if (type == "internal" || type == "dead_end" || !shape) continue;
      std::vector<Eigen::Vector2d> outline = parse_shape(j, shape, Owner{"<junction id=\"", j.attribute("id").value(), "\">"});
      if (outline.size() >= 3) junction_shapes_.push_back(std::move(outline));
    }
  }

  void read_connections() {
    for (const pugi::xml_node& conn : connection_elements_) {
      SumoConnection c;
      pugi::xml_attribute from, to, from_lane, to_lane, via_attr, dir_attr, tl_attr, link_attr, state_attr;
      for (pugi::xml_attribute a = conn.first_attribute(); a; a = a.next_attribute()) {
        const char* name = a.name();
        if (name_is(name, "from")) from = a;
        else if (name_is(name, "to")) to = a;
        else if (name_is(name, "fromLane")) from_lane = a;
        else if (name_is(name, "toLane")) to_lane = a;
        else if (name_is(name, "via")) via_attr = a;
        else if (name_is(name, "dir")) dir_attr = a;
        else if (name_is(name, "tl")) tl_attr = a;
        else if (name_is(name, "linkIndex")) link_attr = a;
        else if (name_is(name, "state")) state_attr = a;
      }
      c.from = lane_of(conn, from, from_lane, "from/fromLane");
      c.to = lane_of(conn, to, to_lane, "to/toLane");
      if (const char* via = via_attr.value(); *via != '\0') {
        c.via = lane_by_id(via);
        if (c.via == kNoId) fail(conn, std::string("<connection> via names unknown lane '") + via + "'");
      }
      const char* dir = dir_attr.value();
      c.direction = *dir != '\0' ? dir[0] : 's';
      if (const char* state = state_attr.value(); *state != '\0') c.state = state[0];
      c.traffic_light = tl_attr.value();
      c.link_index = link_attr.as_int(-1);
      // The lane graph links a lane to the first lane it enters: the internal lane
      // when there is one (whose own connection continues the chain), else the target.
      successor_links_.push_back({c.from, c.via != kNoId ? c.via : c.to});
      connections_.push_back(std::move(c));
    }
  }

  std::filesystem::path path_;
  LaneGraphOptions options_;
  std::unique_ptr<char[]> owned_text_;  // the file read() parses, or
  std::string given_text_;              // the text parse_sumo_net was given;
  std::span<char> text_;                // either, parsed in place
  pugi::xml_document doc_;
  std::vector<LaneSpec> specs_;
  struct EdgeLanes {
    LaneId first = 0;
    std::uint32_t count = 0;
  };
  FlatStringMap<EdgeLanes> lanes_of_edge_;
  std::unordered_map<std::string_view, VClassSet> allowed_, disallowed_;  // by the list's text
  std::vector<LaneLink> successor_links_;
  std::vector<LaneLink> opposite_links_;
  std::vector<pugi::xml_node> neigh_nodes_;
  std::vector<pugi::xml_node> edge_elements_, junction_elements_, connection_elements_;
  std::vector<SumoConnection> connections_;
  std::vector<std::vector<Eigen::Vector2d>> junction_shapes_;
};

}  // namespace

ClassSet classes_from_permissions(const char* allow, const char* disallow) {
  return vclasses_from_permissions(allow, disallow).agent_classes();
}

SumoNet load_sumo_net(const std::filesystem::path& path, LaneGraphOptions options) {
  return NetReader(path, options).read();
}

SumoNet parse_sumo_net(std::string text, const std::filesystem::path& name, LaneGraphOptions options) {
  return NetReader(name, options).read(std::move(text));
}

}  // namespace intentloop
