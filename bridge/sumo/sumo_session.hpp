#pragma once
// A running SUMO simulation, sampled every step through TraCI.
// Two backends behind one interface: libsumo (SUMO embedded in this process,
// the default; one simulation per process; read by its getters) and libtraci
// (SUMO as a child process over TCP on a free loopback port; read by
// subscriptions, one round trip a step).

#include <Eigen/Core>

#include <filesystem>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "common/box.hpp"
#include "predictor/agent_class.hpp"

namespace intentloop {

/// SUMO's default lane-change mode (0b011001010101).
inline constexpr int kDefaultLaneChangeMode = 1621;

enum class SumoBackend : std::uint8_t { libsumo, libtraci };
const char* to_string(SumoBackend backend);

/// SUMO failed to start, or died or failed while running. The message has what
/// SUMO reported.
class SumoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One agent at one step, in the net's frame. Its box: vehicles' centre is
/// SUMO's front bumper moved back by length / 2 (the body model), the heading
/// SUMO's navigational angle converted to the math convention.
struct AgentState : BoxState {
  std::string id;
  AgentClass agent_class = AgentClass::vehicle;
  Eigen::Vector2d velocity_mps = Eigen::Vector2d::Zero();  ///< speed along the heading.
  double accel_mps2 = 0.0;  ///< Speed change over the last step (0 at departure).
  std::string lane_id;      ///< "" off the lanes.
  std::string vclass;       ///< SUMO's vehicle class (passenger, bus, bicycle, ...); "pedestrian" for persons.
  bool teleported = false;  ///< SUMO put it here by a teleport in this step (its way out of a jam): its track breaks.
};

/// The state of a traffic light: its id and SUMO's link state string
/// (character i is link index i: r, y, g, G, s, u, o, O).
struct SignalState {
  std::string id;
  std::string state;
};

/// The letter of one signalled link in a frame's signals (sorted by id), or
/// 'O', SUMO's "off", for a light that reports no state for the link.
char link_state(const std::vector<SignalState>& signals, const std::string& traffic_light, int link_index);

struct Frame {
  std::int64_t step = 0;  ///< Steps since the start.
  double time_s = 0.0;
  std::vector<AgentState> agents;    ///< Sorted by id.
  std::vector<SignalState> signals;  ///< Sorted by id.
};

/// The next traffic light on a vehicle's route (TraCI getNextTLS).
struct NextSignal {
  std::string traffic_light;
  int link_index = -1;
  double distance_m = 0.0;  ///< From the vehicle's front to the stop line.
  char state = 'o';         ///< The link's current state: r, y, g, G, ...
};

/// A link from a vehicle's lane onto its route's next edge (TraCI lane.getLinks).
struct NextLink {
  std::string to_lane;   ///< The normal lane it leads to.
  std::string via_lane;  ///< Its first internal lane ("" in a net without them).
  char state = 'O';      ///< SUMO's link state now: G g r y u s m M = O ...
};

struct Leader {
  std::string id;
  double gap_m = 0.0;  ///< Front of this vehicle to the back of the leader, minus minGap.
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
  /// Whether the simulation lives in this process (libsumo): a fork of the
  /// process (run_in_fork) then carries an exact copy of it, to step ahead in.
  virtual bool in_process() const = 0;

  // Vehicle control, for injected violations. Each call takes effect in the next
  // step() and throws SumoError naming the vehicle when SUMO rejects it.

  /// Puts a vehicle's centre at `centre_m` with heading `heading_rad` (math
  /// convention), on or off the lanes (moveToXY, keepRoute 2). SUMO drops a
  /// vehicle left off the lanes, so one kept off-road must be placed every step.
  /// The vehicle's reported speed is then `speed_mps` (SUMO's own speed of a
  /// vehicle moved this way is its planner's, not the motion's).
  virtual void place_vehicle(const std::string& id, const Eigen::Vector2d& centre_m, double heading_rad, double speed_mps) = 0;
  /// As place_vehicle, but on the vehicle's own route (moveToXY keepRoute 3):
  /// SUMO keeps its route and puts it on the route's nearest lane, the centre
  /// off that lane's centreline as placed (without the sublane model too).
  virtual void place_on_route(const std::string& id, const Eigen::Vector2d& centre_m, double heading_rad, double speed_mps) = 0;
  /// Hands a placed vehicle back to SUMO's driver.
  virtual void release_vehicle(const std::string& id) = 0;
  /// Takes a vehicle out of the simulation (it leaves the frames, as on arrival).
  virtual void remove_vehicle(const std::string& id) = 0;
  /// SUMO's speed mode bits (31 default; 7 ignores right of way and red lights).
  virtual void set_speed_mode(const std::string& id, int mode) = 0;
  /// SUMO's lane-change mode bits (kDefaultLaneChangeMode; 0: SUMO starts no lane change of its own).
  virtual void set_lane_change_mode(const std::string& id, int mode) = 0;
  /// The vehicle's lateral offset from its lane's centre (TraCI getLateralLanePosition):
  /// non-zero while a continuous lane change is under way.
  virtual double lateral_lane_offset_m(const std::string& id) = 0;
  /// The factor on the speed limit that the driver aims for.
  virtual void set_speed_factor(const std::string& id, double factor) = 0;
  virtual double speed_factor(const std::string& id) = 0;
  virtual void set_max_accel(const std::string& id, double accel_mps2) = 0;
  virtual double max_accel(const std::string& id) = 0;
  /// The vehicle's own top speed (its type's, TraCI setMaxSpeed): a cap on any
  /// speed SUMO's driver picks, without touching the lanes' limits.
  virtual void set_max_speed(const std::string& id, double speed_mps) = 0;
  virtual double max_speed(const std::string& id) = 0;
  virtual std::vector<NextSignal> next_signals(const std::string& id) = 0;
  /// The links from the vehicle's (normal) lane onto its route's next edge; none on an internal lane or the last edge.
  virtual std::vector<NextLink> next_links(const std::string& id) = 0;
  /// The incoming lanes of the links that the link from `from_lane` to
  /// `to_lane` must yield to (TraCI lane.getFoes: the junction's response bits).
  virtual std::vector<std::string> lane_foes(const std::string& from_lane, const std::string& to_lane) = 0;
  /// The vehicle ahead on the route within `lookahead_m`, if any.
  virtual std::optional<Leader> leader(const std::string& id, double lookahead_m) = 0;
  virtual std::vector<std::string> route(const std::string& id) = 0;
  /// Simulation time of the traffic light's next phase switch.
  virtual double next_switch_s(const std::string& traffic_light) = 0;
  /// The speed the vehicle has after the next step (TraCI setSpeed; with speed
  /// mode 0 SUMO neither limits nor checks it). Negative: back to SUMO's own.
  virtual void set_speed(const std::string& id, double speed_mps) = 0;
  /// Starts a change to lane `lane_index` of the vehicle's edge, held for
  /// `duration_s` (the change itself is continuous, lanechange.duration).
  virtual void change_lane(const std::string& id, int lane_index, double duration_s) = 0;
  /// Reroutes to `edge`; false when SUMO finds no route there.
  virtual bool change_target(const std::string& id, const std::string& edge) = 0;

  // Scripted pedestrians (the jaywalker event): added, placed every step, removed.

  /// Adds a standing pedestrian `id` at `pos_m` along `edge`; it appears in the frames from the next step.
  virtual void add_person(const std::string& id, const std::string& edge, double pos_m) = 0;
  /// Puts the pedestrian's centre at `centre_m`, on or off the walkable lanes (moveToXY, keepRoute 2).
  virtual void place_person(const std::string& id, const std::string& edge, const Eigen::Vector2d& centre_m, double heading_rad) = 0;
  virtual void remove_person(const std::string& id) = 0;
};

/// Starts `sumo -c sumocfg`. Throws SumoError with SUMO's message if it fails,
/// and for a second libsumo session while one is open in this process.
std::unique_ptr<SumoSession> open_session(const std::filesystem::path& sumocfg, const SessionOptions& options = {});

}  // namespace intentloop
