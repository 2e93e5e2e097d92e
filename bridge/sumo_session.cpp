#include "bridge/sumo_session.hpp"

#include <cstdlib>

#include "bridge/process.hpp"

namespace intentloop {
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
