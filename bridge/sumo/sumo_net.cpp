#include "bridge/sumo/sumo_net.hpp"

#include <algorithm>
#include <cmath>
#include <array>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <exception>
#include <fstream>
#include <memory>
#include <span>
#include <sstream>
#include <string_view>
#include <unordered_map>

#include "common/flat_string_map.hpp"
#include "common/parse_double.hpp"
#include "bridge/sumo/xml_scanner.hpp"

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
  // One pass over the text reads the lanes as they pass and notes the rest;
  // what refers to lanes (neighbours, connections) is resolved once all are
  // read, so a file may list its elements in any order.
  SumoNet parse() {
    scan();
    read_neighbours();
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
  // the graph is built, the text's memory holds its nodes, instead of fresh
  // pages the kernel must zero: what a city net's conversion mostly waits for.
  void release_text() {
    lanes_of_edge_ = {};  // their keys point into the text
    allowed_ = {};
    disallowed_ = {};
    neighbours_ = {};
    connection_tags_ = {};
    junction_tags_ = {};
    owned_text_.reset();
    given_text_ = {};
    text_ = {};
  }

  // `offset`: of the element's tag in the text; negative names no line.
  [[noreturn]] void fail(std::ptrdiff_t offset, const std::string& message) {
    std::ostringstream out;
    out << path_.string();
    if (offset >= 0) out << ':' << line_at(text(), offset);
    out << ": " << message;
    throw MapError(out.str());
  }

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

  // Malformed XML is reported before anything the elements say, wherever in
  // the file each is: the first error of content is kept until the scan ends.
  void scan() {
    XmlScanner xml(text_);
    // Capacities from the file's size (Berlin: a lane per ~600 bytes, a
    // connection per ~420); a net unlike that only grows the vectors.
    specs_.reserve(text_.size() / 600);
    connection_tags_.reserve(text_.size() / 420);
    bool in_edge = false, in_lane = false;
    try {
      for (XmlScanner::Event e; (e = xml.next()) != XmlScanner::Event::end;) {
        if (e == XmlScanner::Event::close) {
          in_edge = in_edge && xml.depth() >= 2;
          in_lane = in_lane && xml.depth() >= 3;
          continue;
        }
        const char* name = xml.name();
        const auto offset = static_cast<std::ptrdiff_t>(xml.offset());
        const std::span<const XmlAttribute> attributes = xml.attributes();
        switch (xml.depth()) {
          case 1: content([&] { check_root(name, offset); }); break;
          case 2:
            in_edge = name_is(name, "edge");
            if (in_edge) content([&] { begin_edge(attributes, offset); });
            else if (name_is(name, "connection")) note_connection(attributes, offset);
            else if (name_is(name, "junction")) note_junction(attributes, offset);
            break;
          case 3:
            in_lane = in_edge && name_is(name, "lane");
            if (in_lane) content([&] { read_lane(attributes, offset); });
            break;
          case 4:
            if (in_lane && name_is(name, "neigh")) note_neighbour(attributes, offset);
            break;
          default: break;
        }
      }
    } catch (const XmlError& error) {
      throw MapError(path_.string() + ":" + std::to_string(line_at(text(), static_cast<std::ptrdiff_t>(error.offset()))) +
                     ": malformed XML: " + error.what());
    }
    if (first_error_) std::rethrow_exception(first_error_);
  }

  // Reads content unless an earlier element was bad; keeps the first error.
  template <class Read>
  void content(Read read) {
    if (first_error_) return;
    try {
      read();
    } catch (const MapError&) {
      first_error_ = std::current_exception();
    }
  }

  void check_root(const char* name, std::ptrdiff_t offset) {
    if (!name_is(name, "net")) {
      fail(offset, std::string("not a SUMO network: the root element is <") + name + ">, expected <net>");
    }
  }

  // The value of attribute `name`, the first if it is given twice; nullptr if none.
  template <std::size_t N>
  static const char* value_of(std::span<const XmlAttribute> attributes, const char (&name)[N]) {
    for (const XmlAttribute& a : attributes) {
      if (name_is(a.name, name)) return a.value;
    }
    return nullptr;
  }

  // A bound for parsing a value: every value ends in a NUL inside the text,
  // which stops a number as any other character does, so the text's end
  // serves and the value need not be measured first.
  const char* value_end() const { return text_.data() + text_.size(); }

  // An attribute given twice (malformed XML) counts as its first, as
  // value_of finds it.
  static void keep_first(const char*& slot, const char* value) {
    if (slot == nullptr) slot = value;
  }

  // What an error names ("lane 'a_0'"), spelled out only on an error: making
  // the string for every lane was a measurable part of reading a city net.
  struct Owner {
    const char* before;
    std::string_view id;
    const char* after;
    std::string str() const { return before + std::string(id) + after; }
  };

  // `text`: the attribute's value, nullptr if it is missing.
  double number(std::ptrdiff_t offset, const char* text, const char* attribute, const Owner& owner, bool required,
                double fallback) {
    if (text == nullptr) {
      if (required) fail(offset, owner.str() + " has no '" + attribute + "' attribute");
      return fallback;
    }
    double value = 0.0;
    const auto [end, ec] = parse_double(text, value_end(), value);
    if (ec != std::errc() || *end != '\0' || !std::isfinite(value)) {
      fail(offset, owner.str() + " has a bad '" + attribute + "' value '" + text + "'");
    }
    return value;
  }

  // An integer attribute, or `fallback` if it is missing or not a whole integer.
  static int integer_or(const char* text, int fallback) {
    if (text == nullptr) return fallback;
    int value = 0;
    const char* end = text + std::strlen(text);
    const auto [stop, ec] = std::from_chars(text, end, value);
    return ec == std::errc() && stop == end && stop != text ? value : fallback;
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

  std::vector<Eigen::Vector2d> parse_shape(std::ptrdiff_t offset, const char* value, const Owner& owner) {
    if (value == nullptr) fail(offset, owner.str() + " has no 'shape' attribute");
    std::vector<Eigen::Vector2d> points;
    const char* p = value;
    const char* end = value_end();
    while (*p != '\0') {
      while (*p == ' ') ++p;
      if (*p == '\0') break;
      double xyz[3] = {0, 0, 0};
      int dims = 0;
      while (dims < 3) {
        const auto [next, ec] = parse_double(p, end, xyz[dims]);
        if (ec != std::errc()) fail(offset, owner.str() + " has a malformed shape near '" + std::string(p, strnlen(p, 20)) + "'");
        ++dims;
        p = next;
        if (*p == ',') ++p;
        else break;
      }
      if (dims < 2) fail(offset, owner.str() + " has a shape point with fewer than two coordinates");
      points.emplace_back(xyz[0], xyz[1]);
    }
    return points;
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

  // An <edge>: its lanes follow, until the next <edge>.
  void begin_edge(std::span<const XmlAttribute> attributes, std::ptrdiff_t offset) {
    const char* id = value_of(attributes, "id");
    const char* function_name = value_of(attributes, "function");
    if (id == nullptr) id = "";
    if (function_name == nullptr) function_name = "";
    edge_id_ = id;
    if (edge_id_.empty()) fail(offset, "<edge> without an 'id'");
    bool ok = true;
    edge_function_ = edge_function(function_name, ok);
    // Edge ids point into the text, which outlives the map.
    auto [lanes, fresh] = lanes_of_edge_.try_emplace(std::string_view(id, edge_id_.size()),
                                                     EdgeLanes{static_cast<LaneId>(specs_.size()), 0});
    if (!fresh) fail(offset, "edge '" + edge_id_ + "' is defined twice");
    if (!ok) fail(offset, "edge '" + edge_id_ + "' has an unknown function '" + function_name + "'");
    edge_lanes_ = lanes;  // no edge is added while its lanes are read
  }

  struct LaneAttributes {
    const char *id = nullptr, *index = nullptr, *speed = nullptr, *length = nullptr, *width = nullptr, *shape = nullptr;
    const char *allow = nullptr, *disallow = nullptr;
  };

  // One pass over the attributes instead of a lookup per name: this dominates
  // conversion time on city-sized nets.
  LaneAttributes lane_attributes(std::span<const XmlAttribute> attributes, LaneSpec& spec) {
    LaneAttributes a;
    for (const XmlAttribute& attribute : attributes) {
      const char* name = attribute.name;
      const char* value = attribute.value;
      if (name_is(name, "id")) keep_first(a.id, value);
      else if (name_is(name, "index")) keep_first(a.index, value);
      else if (name_is(name, "speed")) keep_first(a.speed, value);
      else if (name_is(name, "length")) keep_first(a.length, value);
      else if (name_is(name, "width")) keep_first(a.width, value);
      else if (name_is(name, "shape")) keep_first(a.shape, value);
      else if (name_is(name, "allow")) keep_first(a.allow, value);
      else if (name_is(name, "disallow")) keep_first(a.disallow, value);
      else if (name_is(name, "changeLeft")) spec.change_left_vclasses = permissions(value, nullptr);
      else if (name_is(name, "changeRight")) spec.change_right_vclasses = permissions(value, nullptr);
    }
    return a;
  }

  void read_lane(std::span<const XmlAttribute> attributes, std::ptrdiff_t offset) {
    LaneSpec spec;
    const LaneAttributes a = lane_attributes(attributes, spec);
    spec.id = a.id != nullptr ? a.id : "";
    if (spec.id.empty()) fail(offset, "a <lane> of edge '" + edge_id_ + "' has no 'id'");
    const Owner owner{"lane '", spec.id, "'"};
    spec.edge_id = edge_id_;
    spec.function = edge_function_;
    const double index = number(offset, a.index, "index", owner, true, 0);
    // A lane's index on its edge; anything else (fuzz_net found 8.9e61) is not one, and
    // converting it to int would be undefined.
    if (!(index >= 0.0 && index <= kMaxLaneIndex && index == std::floor(index))) {
      fail(offset, owner.str() + " has index '" + a.index + "', not a lane index (0 to " + std::to_string(kMaxLaneIndex) + ")");
    }
    spec.index = static_cast<int>(index);
    spec.speed_limit_mps = number(offset, a.speed, "speed", owner, true, 0);
    spec.length_m = number(offset, a.length, "length", owner, true, 0);
    spec.width_m = number(offset, a.width, "width", owner, false, 3.2);  // SUMO's default lane width
    if (!(spec.width_m > 0.0)) fail(offset, owner.str() + " has a non-positive width " + a.width);
    if (spec.speed_limit_mps < 0.0) fail(offset, owner.str() + " has a negative speed " + a.speed);
    spec.shape = parse_shape(offset, a.shape, owner);
    if (spec.shape.size() < 2) {
      fail(offset, owner.str() + " has a shape of " + std::to_string(spec.shape.size()) + " point(s); a lane needs at least 2");
    }
    if (spec.function != LaneFunction::internal &&
        std::all_of(spec.shape.begin(), spec.shape.end(), [&](const Eigen::Vector2d& p) { return p == spec.shape[0]; })) {
      fail(offset, owner.str() + " has a shape of length zero");
    }
    spec.vclasses = permissions(a.allow, a.disallow);
    spec.permitted = spec.vclasses->agent_classes();
    ++edge_lanes_->count;
    specs_.push_back(std::move(spec));
  }

  void note_neighbour(std::span<const XmlAttribute> attributes, std::ptrdiff_t offset) {
    if (first_error_) return;
    const char* lane = value_of(attributes, "lane");
    neighbours_.push_back({static_cast<LaneId>(specs_.size() - 1), lane != nullptr ? lane : "", offset});
  }

  void read_neighbours() {
    for (const Neighbour& n : neighbours_) {
      const LaneId other = lane_by_id(n.lane);
      if (other == kNoId) fail(n.offset, std::string("<neigh> names unknown lane '") + n.lane + "'");
      opposite_links_.push_back({n.of, other});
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

  // What a <connection> or <junction> says, kept (as views of the text) until the lanes are all read.
  struct ConnectionTag {
    std::ptrdiff_t offset;
    const char *from, *to, *from_lane, *to_lane, *via, *dir, *tl, *link_index, *state;
  };
  struct JunctionTag {
    std::ptrdiff_t offset;
    const char *id, *type, *shape;
  };
  struct Neighbour {
    LaneId of;
    const char* lane;
    std::ptrdiff_t offset;
  };

  void note_connection(std::span<const XmlAttribute> attributes, std::ptrdiff_t offset) {
    if (first_error_) return;
    ConnectionTag c{offset, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr};
    for (const XmlAttribute& a : attributes) {
      const char* name = a.name;
      if (name_is(name, "from")) keep_first(c.from, a.value);
      else if (name_is(name, "to")) keep_first(c.to, a.value);
      else if (name_is(name, "fromLane")) keep_first(c.from_lane, a.value);
      else if (name_is(name, "toLane")) keep_first(c.to_lane, a.value);
      else if (name_is(name, "via")) keep_first(c.via, a.value);
      else if (name_is(name, "dir")) keep_first(c.dir, a.value);
      else if (name_is(name, "tl")) keep_first(c.tl, a.value);
      else if (name_is(name, "linkIndex")) keep_first(c.link_index, a.value);
      else if (name_is(name, "state")) keep_first(c.state, a.value);
    }
    connection_tags_.push_back(c);
  }

  void note_junction(std::span<const XmlAttribute> attributes, std::ptrdiff_t offset) {
    if (first_error_) return;
    junction_tags_.push_back({offset, value_of(attributes, "id"), value_of(attributes, "type"), value_of(attributes, "shape")});
  }

  static const char* or_empty(const char* value) { return value != nullptr ? value : ""; }

  LaneId lane_of(const ConnectionTag& conn, const char* edge, const char* index, const char* edge_attr) {
    const LaneId lane = lane_at(or_empty(edge), integer_or(index, -1));
    if (lane == kNoId) {
      fail(conn.offset, std::string("<connection> ") + edge_attr + " names unknown lane '" + or_empty(edge) + "_" +
                            or_empty(index) + "'");
    }
    return lane;
  }

  void read_junctions() {
    for (const JunctionTag& j : junction_tags_) {
      const std::string_view type = or_empty(j.type);
      if (type == "internal" || type == "dead_end" || j.shape == nullptr) continue;
      std::vector<Eigen::Vector2d> outline = parse_shape(j.offset, j.shape, Owner{"<junction id=\"", or_empty(j.id), "\">"});
      if (outline.size() >= 3) junction_shapes_.push_back(std::move(outline));
    }
  }

  void read_connections() {
    successor_links_.reserve(connection_tags_.size());
    connections_.reserve(connection_tags_.size());
    for (const ConnectionTag& tag : connection_tags_) {
      SumoConnection c;
      c.from = lane_of(tag, tag.from, tag.from_lane, "from/fromLane");
      c.to = lane_of(tag, tag.to, tag.to_lane, "to/toLane");
      if (const char* via = or_empty(tag.via); *via != '\0') {
        c.via = lane_by_id(via);
        if (c.via == kNoId) fail(tag.offset, std::string("<connection> via names unknown lane '") + via + "'");
      }
      const char* dir = or_empty(tag.dir);
      c.direction = *dir != '\0' ? dir[0] : 's';
      if (const char* state = or_empty(tag.state); *state != '\0') c.state = state[0];
      c.traffic_light = or_empty(tag.tl);
      c.link_index = integer_or(tag.link_index, -1);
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
  std::span<char> text_;                // either, read in place
  std::exception_ptr first_error_;      // of content, met during the scan
  std::vector<LaneSpec> specs_;
  struct EdgeLanes {
    LaneId first = 0;
    std::uint32_t count = 0;
  };
  FlatStringMap<EdgeLanes> lanes_of_edge_;
  std::string edge_id_;  // of the <edge> whose lanes are being read
  LaneFunction edge_function_ = LaneFunction::normal;
  EdgeLanes* edge_lanes_ = nullptr;
  std::unordered_map<std::string_view, VClassSet> allowed_, disallowed_;  // by the list's text
  std::vector<Neighbour> neighbours_;
  std::vector<ConnectionTag> connection_tags_;
  std::vector<JunctionTag> junction_tags_;
  std::vector<LaneLink> successor_links_;
  std::vector<LaneLink> opposite_links_;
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
