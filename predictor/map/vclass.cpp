#include "predictor/map/vclass.hpp"

#include <algorithm>
#include <string>

namespace intentloop {

std::optional<VClass> parse_vclass(std::string_view name) {
  const auto it = std::find(kVClassNames.begin(), kVClassNames.end(), name);
  if (it != kVClassNames.end()) return static_cast<VClass>(it - kVClassNames.begin());
  if (name == "public_emergency") return VClass::emergency;
  if (name == "public_authority") return VClass::authority;
  if (name == "public_transport") return VClass::bus;
  return std::nullopt;
}

VClass vclass_of_agent(std::string_view name) { return parse_vclass(name).value_or(VClass::passenger); }

VClassSet VClassSet::of_classes(ClassSet classes) {
  VClassSet s;
  if (classes.contains(AgentClass::vehicle)) s = s | motor();
  if (classes.contains(AgentClass::cyclist)) s.insert(VClass::bicycle);
  if (classes.contains(AgentClass::pedestrian)) s.insert(VClass::pedestrian);
  return s;
}

ClassSet VClassSet::agent_classes() const {
  ClassSet c;
  if (!(*this & motor()).empty()) c.insert(AgentClass::vehicle);
  if (contains(VClass::bicycle)) c.insert(AgentClass::cyclist);
  if (contains(VClass::pedestrian)) c.insert(AgentClass::pedestrian);
  return c;
}

namespace {

VClassSet listed(std::string_view list) {
  VClassSet s;
  std::size_t pos = 0;
  while (pos < list.size()) {
    const std::size_t end = std::min(list.find(' ', pos), list.size());
    const std::string_view token = list.substr(pos, end - pos);
    pos = end + 1;
    if (token == "all") return VClassSet::all();
    if (const auto v = parse_vclass(token)) s.insert(*v);
  }
  return s;
}

}  // namespace

VClassSet vclasses_from_permissions(const char* allow, const char* disallow) {
  if (allow != nullptr) return listed(allow);
  if (disallow == nullptr) return VClassSet::all();
  return ~listed(disallow);
}

std::string permission_list(VClassSet set) {
  if (set == VClassSet::all()) return "all";
  std::string out;
  for (int i = 0; i < kVClassCount; ++i) {
    const auto v = static_cast<VClass>(i);
    if (!set.contains(v)) continue;
    if (!out.empty()) out += ' ';
    out += to_string(v);
  }
  return out;
}

}  // namespace intentloop
