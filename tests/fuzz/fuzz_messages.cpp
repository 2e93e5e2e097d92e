// libFuzzer harness: the validation of what arrives over DDS
// (bridge/dds/messages.cpp): a LaneMap, a Scene against it, and Predictions
// for it, built field by field from the fuzzer's bytes, with any lengths and
// values (NaN, infinities, indices out of range) Cyclone's deserializer can
// hand over. Each must become our types or be refused with MessageError.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <deque>
#include <string>
#include <vector>

#include "bridge/dds/messages.hpp"

namespace {

using namespace intentloop;

// Keeps every buffer a message points into alive for one input.
class Builder {
 public:
  explicit Builder(FuzzedDataProvider& in) : in_(in) {}

  char* text(std::size_t max_length = 16) {
    strings_.push_back(in_.ConsumeRandomLengthString(max_length));
    return strings_.back().data();
  }
  std::uint32_t length(std::uint32_t max) { return in_.ConsumeIntegralInRange<std::uint32_t>(0, max); }
  template <class T, class Seq>
  void numbers(Seq& seq, std::uint32_t n) {
    auto& buffer = buffers<T>().emplace_back(n);
    for (T& v : buffer) v = value<T>();
    seq._length = seq._maximum = n;
    seq._buffer = buffer.data();
    seq._release = false;
  }
  template <class T, class Seq>
  void numbers(Seq& seq) { numbers<T>(seq, length(64)); }
  template <class T>
  T value() {
    if constexpr (std::is_floating_point_v<T>) return in_.ConsumeFloatingPoint<T>();
    else if constexpr (std::is_same_v<T, char>) return static_cast<char>(in_.ConsumeIntegral<std::uint8_t>());
    else return in_.ConsumeIntegral<T>();
  }
  template <class T>
  std::deque<std::vector<T>>& buffers() {
    if constexpr (std::is_same_v<T, double>) return doubles_;
    else if constexpr (std::is_same_v<T, float>) return floats_;
    else if constexpr (std::is_same_v<T, std::uint32_t>) return u32_;
    else if constexpr (std::is_same_v<T, char>) return chars_;
    else return u8_;
  }

  intentloop_msg_LaneMap map() {
    intentloop_msg_LaneMap m{};
    m.run_id = text();
    m.net_hash = text();
    m.max_node_spacing_m = value<double>();
    const std::uint32_t lanes = length(8);
    lanes_.emplace_back(lanes);
    for (intentloop_msg_Lane& l : lanes_.back()) {
      l.id = text(8);
      l.edge_id = text(8);
      l.index = value<std::int32_t>();
      l.function = value<std::uint8_t>();
      l.length_m = value<double>();
      l.width_m = value<double>();
      l.speed_limit_mps = value<double>();
      l.vclasses = value<std::uint32_t>();
      l.change_left_vclasses = value<std::uint32_t>();
      l.change_right_vclasses = value<std::uint32_t>();
      numbers<double>(l.shape_xy_m, length(12));
    }
    m.lanes = {lanes, lanes, lanes_.back().data(), false};
    m.successors = links(m.successors);
    m.opposites = links(m.opposites);
    const std::uint32_t signals = length(4);
    signals_.emplace_back(signals);
    for (intentloop_msg_SignalLink& s : signals_.back()) {
      s.from_lane = value<std::uint32_t>() % 10;
      s.to_lane = value<std::uint32_t>() % 10;
      s.traffic_light = text(4);
      s.link_index = value<std::int32_t>();
    }
    m.signal_links = {signals, signals, signals_.back().data(), false};
    return m;
  }

  template <class Seq>
  Seq links(Seq) {
    const std::uint32_t n = length(8);
    links_.emplace_back(n);
    for (intentloop_msg_LaneLink& k : links_.back()) k = {value<std::uint32_t>() % 10, value<std::uint32_t>() % 10};
    return {n, n, links_.back().data(), false};
  }

  intentloop_msg_Scene scene() {
    intentloop_msg_Scene s{};
    s.run_id = text();
    s.step = value<std::uint64_t>();
    s.time_s = value<double>();
    const std::uint32_t agents = length(6);
    ids_.emplace_back();
    for (std::uint32_t i = 0; i < agents; ++i) ids_.back().push_back(text(6));
    s.agent_ids = {agents, agents, ids_.back().data(), false};
    const bool consistent = in_.ConsumeBool();  // mostly the lengths a real Scene has, sometimes any
    auto n = [&](std::uint32_t want) { return consistent ? want : length(80); };
    numbers<std::uint8_t>(s.agent_classes, n(agents));
    numbers<std::uint8_t>(s.vclasses, n(agents));
    numbers<float>(s.length_m, n(agents));
    numbers<float>(s.width_m, n(agents));
    numbers<double>(s.x_m, n(agents * 11));
    numbers<double>(s.y_m, n(agents * 11));
    numbers<double>(s.heading_rad, n(agents * 11));
    numbers<double>(s.speed_mps, n(agents * 11));
    numbers<std::uint8_t>(s.valid, n(agents * 11));
    numbers<std::uint32_t>(s.targets, length(6));
    s.ego = value<std::int32_t>();
    numbers<char>(s.signal_states, length(6));
    return s;
  }

  intentloop_msg_Predictions predictions() {
    intentloop_msg_Predictions p{};
    p.run_id = text();
    p.step = value<std::uint64_t>();
    p.predictor = text();
    const std::uint32_t targets = length(4);
    numbers<std::uint32_t>(p.targets, targets);
    numbers<std::uint8_t>(p.mode_count, in_.ConsumeBool() ? targets : length(8));
    numbers<double>(p.xy_m, length(6 * 160 + 4));
    numbers<double>(p.probability, length(30));
    numbers<std::uint8_t>(p.intent_mode_requested, length(6));
    numbers<std::uint8_t>(p.intent_mode_used, length(6));
    numbers<std::uint8_t>(p.fallback, length(6));
    numbers<std::uint32_t>(p.intent_begin, length(6));
    numbers<std::uint32_t>(p.intent_count, length(6));
    numbers<double>(p.intent_points_xy_m, length(300));
    p.compute_s = value<double>();
    return p;
  }

 private:
  FuzzedDataProvider& in_;
  std::deque<std::string> strings_;
  std::deque<std::vector<double>> doubles_;
  std::deque<std::vector<float>> floats_;
  std::deque<std::vector<std::uint32_t>> u32_;
  std::deque<std::vector<std::uint8_t>> u8_;
  std::deque<std::vector<char>> chars_;
  std::deque<std::vector<intentloop_msg_Lane>> lanes_;
  std::deque<std::vector<intentloop_msg_LaneLink>> links_;
  std::deque<std::vector<intentloop_msg_SignalLink>> signals_;
  std::deque<std::vector<char*>> ids_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  Builder b(in);
  const intentloop_msg_LaneMap map_msg = b.map();
  dds::MapContent map;
  bool have_map = false;
  try {
    map = dds::map_content_from(map_msg);
    (void)dds::lane_graph_of(map);
    have_map = true;
  } catch (const dds::MessageError&) {
  } catch (const MapError&) {  // a map the messages let through but the lane graph refuses: still named
  }
  const intentloop_msg_Scene scene_msg = b.scene();
  try {
    dds::ReceivedScene scene = dds::scene_from(scene_msg);
    if (have_map) dds::attach_signals(scene, map);
  } catch (const dds::MessageError&) {
  }
  const intentloop_msg_Predictions predictions_msg = b.predictions();
  try {
    (void)dds::predictions_from(predictions_msg, in.ConsumeIntegralInRange<std::size_t>(0, 8));
  } catch (const dds::MessageError&) {
  }
  return 0;
}
