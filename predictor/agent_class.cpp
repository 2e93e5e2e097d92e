#include "predictor/agent_class.hpp"

namespace intentloop {

std::optional<AgentClass> parse_agent_class(std::string_view name) {
  for (AgentClass c : kAgentClasses) {
    if (name == to_string(c)) return c;
  }
  return std::nullopt;
}

std::string ClassSet::to_string() const {
  std::string out;
  for (AgentClass c : kAgentClasses) {
    if (!contains(c)) continue;
    if (!out.empty()) out += ' ';
    out += intentloop::to_string(c);
  }
  return out;
}

}  // namespace intentloop
