#pragma once
// A running SUMO simulation, sampled every step through TraCI subscriptions.
// Two backends behind one interface: libsumo (SUMO embedded in this process,
// the default; one simulation per process) and libtraci (SUMO as a child
// process over TCP on a free loopback port).

#include <Eigen/Core>

#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "predictor/agent_class.hpp"

namespace intentloop {

enum class SumoBackend : std::uint8_t { libsumo, libtraci };
const char* to_string(SumoBackend backend);

/// SUMO failed to start, or died or failed while running. The message has what
/// SUMO reported.
class SumoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One agent at one step, in the net's frame.
struct AgentState {
  std::string id;
  AgentClass agent_class = AgentClass::vehicle;
  Eigen::Vector2d centre_m = Eigen::Vector2d::Zero();  ///< Vehicles: SUMO's front bumper moved back by length / 2.
  double heading_rad = 0.0;                            ///< Math convention (SUMO's navigational angle converted).
  double speed_mps = 0.0;
  Eigen::Vector2d velocity_mps = Eigen::Vector2d::Zero();  ///< speed along the heading.
  double accel_mps2 = 0.0;  ///< Speed change over the last step (0 at departure).
  double length_m = 0.0;
  double width_m = 0.0;
  std::string lane_id;      ///< "" off the lanes.
};

/// The state of a traffic light: its id and SUMO's link state string
/// (character i is link index i: r, y, g, G, s, u, o, O).
struct SignalState {
  std::string id;
  std::string state;
};

struct Frame {
  std::int64_t step = 0;  ///< Steps since the start.
  double time_s = 0.0;
  std::vector<AgentState> agents;    ///< Sorted by id.
  std::vector<SignalState> signals;  ///< Sorted by id.
};

struct SessionOptions {
  SumoBackend backend = SumoBackend::libsumo;
  bool gui = false;                     ///< Run sumo-gui (libtraci only) for a person to watch.
  std::vector<std::string> extra_args;  ///< Appended to the sumo command line.
};

class SumoSession {
 public:
  virtual ~SumoSession() = default;
  /// Advances one step and samples every vehicle, cyclist and pedestrian.
  virtual Frame step() = 0;
  /// Vehicles and persons still to come or running; 0 when the demand is exhausted.
  virtual int expected_agents() = 0;
  virtual double time_s() const = 0;
  /// The SUMO process id (libtraci), or this process's (libsumo).
  virtual long sumo_pid() const = 0;
};

/// Starts `sumo -c sumocfg`. Throws SumoError with SUMO's message if it fails,
/// and for a second libsumo session while one is open in this process.
std::unique_ptr<SumoSession> open_session(const std::filesystem::path& sumocfg, const SessionOptions& options = {});

}  // namespace intentloop
