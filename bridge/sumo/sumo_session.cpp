#include "bridge/sumo/sumo_session.hpp"

#include <algorithm>
#include <cstdlib>

#include "bridge/sumo/process.hpp"

namespace intentloop {

char link_state(const std::vector<SignalState>& signals, const std::string& traffic_light, int link_index) {
  const auto light = std::lower_bound(signals.begin(), signals.end(), traffic_light,
                                      [](const SignalState& s, const std::string& id) { return s.id < id; });
  const bool known = light != signals.end() && light->id == traffic_light && link_index >= 0 &&
                     static_cast<std::size_t>(link_index) < light->state.size();
  return known ? light->state[static_cast<std::size_t>(link_index)] : 'O';
}
namespace detail {
std::unique_ptr<SumoSession> make_libsumo_session(const std::filesystem::path& sumocfg, const SessionOptions& options);
std::unique_ptr<SumoSession> make_libtraci_session(const std::filesystem::path& sumocfg, const SessionOptions& options);
}  // namespace detail

const char* to_string(SumoBackend backend) { return backend == SumoBackend::libsumo ? "libsumo" : "libtraci"; }

std::unique_ptr<SumoSession> open_session(const std::filesystem::path& sumocfg, const SessionOptions& options) {
  if (!std::filesystem::exists(sumocfg)) throw SumoError(sumocfg.string() + ": SUMO configuration does not exist");
  // Without SUMO_HOME, sumo rejects randomTrips' route files ("invalid document structure").
  ::setenv("SUMO_HOME", sumo_home().c_str(), 0);
  return options.backend == SumoBackend::libsumo ? detail::make_libsumo_session(sumocfg, options)
                                                 : detail::make_libtraci_session(sumocfg, options);
}

}  // namespace intentloop
