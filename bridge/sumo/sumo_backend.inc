// The SumoSession implementation, written once and compiled twice: by
// libsumo_session.cpp (USE_LIBSUMO, namespace libsumo) and by
// libtraci_session.cpp (namespace libtraci). The two headers must not meet in
// one translation unit.

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <type_traits>
#include <unordered_map>

#include "bridge/sumo/body_follower.hpp"
#include "bridge/sumo/front_correction.hpp"
#include "bridge/sumo/heading.hpp"
#include "bridge/sumo/process.hpp"
#include "bridge/sumo/sumo_session.hpp"

extern char** environ;

namespace intentloop::detail {
namespace {

namespace api = SUMO_API;
using libsumo::TraCIDouble;
using libsumo::TraCIPosition;
using libsumo::TraCIResults;
using libsumo::TraCIString;
using libsumo::TraCIStringList;

AgentClass class_of_vclass(const std::string& vclass) {
  if (vclass == "bicycle") return AgentClass::cyclist;
  if (vclass == "pedestrian") return AgentClass::pedestrian;
  return AgentClass::vehicle;
}

#ifndef USE_LIBSUMO  // subscription results: libtraci's only
double as_double(const TraCIResults& r, int var) {
  const auto it = r.find(var);
  if (it == r.end()) return std::nan("");
  return static_cast<const TraCIDouble&>(*it->second).value;
}

std::string as_string(const TraCIResults& r, int var) {
  const auto it = r.find(var);
  if (it == r.end()) return {};
  return static_cast<const TraCIString&>(*it->second).value;
}
#endif

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  return text;
}

// From this speed on a vehicle's body is only pulled by its front, never slid
// sideways with it (bridge/sumo/body_follower.hpp): walking pace, below the
// 2 m/s from which the smoothness checks count a step as moving.
constexpr double kFullPullSpeed_mps = 1.5;
// Below this, and with a front that moves no faster, a vehicle stands, and its
// body turns to SUMO's angle at up to the largest heading step.
constexpr double kStandingSpeed_mps = 0.1;
// A step of a SUMO vehicle's front this far beyond its speed's is a move, not
// a lane change's bookkeeping (bridge/sumo/front_correction.hpp): the body starts afresh.
constexpr double kLargestBookkeepingJump_m = 20.0;
const HeadingLimits kStandingLimits{.min_turn_radius_m = 0.0};

// SUMO's navigational degrees (0 = north, clockwise) -> radians, math convention.
double heading_from_sumo_angle(double angle_deg) {
  return std::remainder((90.0 - angle_deg) * std::numbers::pi / 180.0, 2.0 * std::numbers::pi);
}

#ifndef USE_LIBSUMO
// As few variables as the samples need: every subscribed value costs an
// allocation per agent per step. Acceleration is the speed change over the
// step, which is what SUMO reports as the last step's acceleration. Over
// libtraci only: in process, the getters are cheaper (Session::read_agents).
const std::vector<int> kAgentVars = {libsumo::VAR_POSITION, libsumo::VAR_ANGLE, libsumo::VAR_SPEED, libsumo::VAR_LANE_ID};
#endif

#ifdef USE_LIBSUMO
std::atomic<bool> g_libsumo_open{false};
#endif

#ifndef USE_LIBSUMO
int free_loopback_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof addr;
  if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    if (fd >= 0) ::close(fd);
    throw SumoError("cannot find a free loopback port for SUMO");
  }
  const int port = ntohs(addr.sin_port);
  ::close(fd);
  return port;
}
#endif

#ifndef USE_LIBSUMO
// libtraci sleeps a whole second after a refused first connect. Probing the
// port with a connection would take SUMO's one client slot, so the kernel's
// socket table is read instead: is anything listening on `port`?
bool port_listening(int port) {
  char wanted[8];
  std::snprintf(wanted, sizeof wanted, ":%04X", port);
  for (const char* table : {"/proc/net/tcp", "/proc/net/tcp6"}) {
    std::ifstream in(table);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::istringstream row(line);
      std::string slot, local, remote, state;
      row >> slot >> local >> remote >> state;
      if (state == "0A" && local.size() >= 5 && local.compare(local.size() - 5, 5, wanted) == 0) return true;
    }
  }
  return false;
}
#endif

class Session final : public SumoSession {
 public:
  Session(const std::filesystem::path& sumocfg, const SessionOptions& options) : cfg_(sumocfg) {
    log_ = sumocfg.parent_path() / ("sumo-errors." + std::to_string(::getpid()) + ".log");
    std::vector<std::string> args = {options.gui ? "sumo-gui" : "sumo", "-c", sumocfg.string(), "--error-log", log_.string()};
    args.insert(args.end(), options.extra_args.begin(), options.extra_args.end());
#ifdef USE_LIBSUMO
    if (options.gui) throw SumoError("--gui needs the libtraci backend (sumo-gui runs as its own process)");
    if (g_libsumo_open.exchange(true)) throw SumoError("libsumo allows one simulation per process, and one is open");
    try {
      api::Simulation::start(args);
    } catch (const std::exception& e) {
      // libsumo may need a close() to be started again after a failed start.
      open_ = true;
      die("SUMO failed to start", e.what());
    }
    pid_ = ::getpid();
#else
    // Spawned by us rather than by libtraci so that the pid is known and SUMO's
    // output goes to its log, not to our terminal.
    // A SUMO that dies mid-run must surface as an error from the next TraCI
    // call, not as a SIGPIPE that kills this process.
    ::signal(SIGPIPE, SIG_IGN);
    const int port = free_loopback_port();
    args.insert(args.end(), {"--remote-port", std::to_string(port)});
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    // SUMO's errors reach us through --error-log; its stderr would only repeat them.
    posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = -1;
    const int err = ::posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (err != 0) throw SumoError("cannot start '" + args[0] + "': " + std::strerror(err));
    pid_ = pid;
    try {
      wait_for_listener(port);
      api::Simulation::init(port, 60, "localhost", "intentloop-" + std::to_string(port));
    } catch (const std::exception& e) {
      die("SUMO failed to start", e.what());
    }
#endif
    open_ = true;
    try {
      api::Simulation::subscribe(std::vector<int>{libsumo::VAR_DEPARTED_VEHICLES_IDS, libsumo::VAR_DEPARTED_PERSONS_IDS,
                                                  libsumo::VAR_TELEPORT_ENDING_VEHICLES_IDS, libsumo::VAR_ARRIVED_VEHICLES_IDS,
                                                  libsumo::VAR_ARRIVED_PERSONS_IDS});
      traffic_lights_ = sorted(api::TrafficLight::getIDList());
#ifndef USE_LIBSUMO
      for (const std::string& tl : traffic_lights_) api::TrafficLight::subscribe(tl, std::vector<int>{libsumo::TL_RED_YELLOW_GREEN_STATE});
#endif
    } catch (const std::exception& e) {
      die("SUMO failed after start", e.what());
    }
  }

  ~Session() override { shutdown(); }

  Frame step() override {
    Frame frame;
    try {
      api::Simulation::step();
      frame.step = ++steps_;
      frame.time_s = api::Simulation::getTime();
      time_s_ = frame.time_s;
      const TraCIResults sim = api::Simulation::getSubscriptionResults();
      note_departed(sim, libsumo::VAR_DEPARTED_VEHICLES_IDS, false);
      note_departed(sim, libsumo::VAR_DEPARTED_PERSONS_IDS, true);
      read_agents(frame, id_list(sim, libsumo::VAR_TELEPORT_ENDING_VEHICLES_IDS));
      read_signals(frame);
      // Forgotten when SUMO is done with them, not when they are out of sight:
      // a teleporting vehicle is in no list, and comes back.
      for (const int arrived : {libsumo::VAR_ARRIVED_VEHICLES_IDS, libsumo::VAR_ARRIVED_PERSONS_IDS}) {
        for (const std::string& id : id_list(sim, arrived)) known_.erase(id);
      }
    } catch (const SumoError&) {
      throw;
    } catch (const std::exception& e) {
      die("SUMO (pid " + std::to_string(pid_) + ") failed at t = " + std::to_string(time_s_) + " s", e.what());
    }
    return frame;
  }

  int expected_agents() override {
    try {
      return api::Simulation::getMinExpectedNumber();
    } catch (const std::exception& e) {
      die("SUMO (pid " + std::to_string(pid_) + ") failed at t = " + std::to_string(time_s_) + " s", e.what());
    }
  }

  double time_s() const override { return time_s_; }
  long sumo_pid() const override { return pid_; }
#ifdef USE_LIBSUMO
  bool in_process() const override { return true; }
#else
  bool in_process() const override { return false; }
#endif

  void place_vehicle(const std::string& id, const Eigen::Vector2d& centre_m, double heading_rad, double speed_mps) override {
    place(id, centre_m, heading_rad, speed_mps, 2, "place vehicle");
  }
  void place_on_route(const std::string& id, const Eigen::Vector2d& centre_m, double heading_rad, double speed_mps) override {
    place(id, centre_m, heading_rad, speed_mps, 3, "place vehicle on its route");
  }
  // moveToXY's keepRoute: 2 anywhere (the route follows the place), 3 on the route, off its lanes' centres as placed.
  void place(const std::string& id, const Eigen::Vector2d& centre_m, double heading_rad, double speed_mps, int keep_route,
             const char* what) {
    const auto known = known_.find(id);
    const double half_length_m = known == known_.end() ? 0.0 : 0.5 * known->second.length_m;
    // TraCI positions are front-bumper centres; angles are navigational degrees.
    const Eigen::Vector2d front = centre_m + half_length_m * Eigen::Vector2d(std::cos(heading_rad), std::sin(heading_rad));
    const double angle_deg = std::fmod(90.0 - heading_rad * 180.0 / std::numbers::pi + 720.0, 360.0);
    control(id, what, [&] {
      // The speed keeps SUMO's followers and the later hand-back in line with the motion.
      api::Vehicle::setSpeed(id, speed_mps);
      api::Vehicle::moveToXY(id, "", -1, front.x(), front.y(), angle_deg, keep_route);
    });
    placed_speed_[id] = speed_mps;
  }
  void release_vehicle(const std::string& id) override {
    control(id, "release vehicle", [&] { api::Vehicle::setSpeed(id, -1.0); });
  }
  void remove_vehicle(const std::string& id) override {
    control(id, "remove vehicle", [&] {
      // Unsubscribed first: SUMO would otherwise look the removed vehicle up
      // for its subscription in the next step, and fail.
      api::Vehicle::unsubscribe(id);
      api::Vehicle::remove(id);
    });
  }
  void set_speed_mode(const std::string& id, int mode) override {
    control(id, "set the speed mode of vehicle", [&] { api::Vehicle::setSpeedMode(id, mode); });
  }
  void set_lane_change_mode(const std::string& id, int mode) override {
    control(id, "set the lane-change mode of vehicle", [&] { api::Vehicle::setLaneChangeMode(id, mode); });
  }
  double lateral_lane_offset_m(const std::string& id) override {
    double v = 0.0;
    control(id, "read the lateral lane position of vehicle", [&] { v = api::Vehicle::getLateralLanePosition(id); });
    return v;
  }
  void set_speed_factor(const std::string& id, double factor) override {
    control(id, "set the speed factor of vehicle", [&] { api::Vehicle::setSpeedFactor(id, factor); });
  }
  double speed_factor(const std::string& id) override {
    double v = 1.0;
    control(id, "read the speed factor of vehicle", [&] { v = api::Vehicle::getSpeedFactor(id); });
    return v;
  }
  void set_max_accel(const std::string& id, double accel_mps2) override {
    control(id, "set the acceleration of vehicle", [&] { api::Vehicle::setAccel(id, accel_mps2); });
  }
  double max_accel(const std::string& id) override {
    double v = 0.0;
    control(id, "read the acceleration of vehicle", [&] { v = api::Vehicle::getAccel(id); });
    return v;
  }
  void set_max_speed(const std::string& id, double speed_mps) override {
    control(id, "set the top speed of vehicle", [&] { api::Vehicle::setMaxSpeed(id, speed_mps); });
  }
  double max_speed(const std::string& id) override {
    double v = 0.0;
    control(id, "read the top speed of vehicle", [&] { v = api::Vehicle::getMaxSpeed(id); });
    return v;
  }
  void set_speed(const std::string& id, double speed_mps) override {
    control(id, "set the speed of vehicle", [&] { api::Vehicle::setSpeed(id, speed_mps); });
  }
  void change_lane(const std::string& id, int lane_index, double duration_s) override {
    control(id, "change the lane of vehicle", [&] { api::Vehicle::changeLane(id, lane_index, duration_s); });
  }
  std::vector<NextSignal> next_signals(const std::string& id) override {
    std::vector<NextSignal> out;
    control(id, "read the next signals of vehicle", [&] {
      for (const auto& tls : api::Vehicle::getNextTLS(id)) out.push_back({tls.id, tls.tlIndex, tls.dist, tls.state});
    });
    return out;
  }
  std::vector<NextLink> next_links(const std::string& id) override {
    std::vector<NextLink> out;
    // SUMO 1.15's C++ API has no Vehicle::getNextLinks: the links of its lane onto its route's next edge.
    control(id, "read the next links of vehicle", [&] {
      const std::string lane = api::Vehicle::getLaneID(id);
      if (lane.empty() || lane.front() == ':') return;
      const std::vector<std::string> route = api::Vehicle::getRoute(id);
      const auto next = static_cast<std::size_t>(api::Vehicle::getRouteIndex(id)) + 1;
      if (next >= route.size()) return;
      for (const auto& l : api::Lane::getLinks(lane)) {
        if (api::Lane::getEdgeID(l.approachedLane) != route[next]) continue;
        out.push_back(NextLink{l.approachedLane, l.approachedInternal, l.state.empty() ? 'O' : l.state.front()});
      }
    });
    return out;
  }
  std::vector<std::string> lane_foes(const std::string& from_lane, const std::string& to_lane) override {
    std::vector<std::string> out;
    control(from_lane + "' to '" + to_lane, "read the foes of the link from lane", [&] { out = api::Lane::getFoes(from_lane, to_lane); });
    return out;
  }
  std::optional<Leader> leader(const std::string& id, double lookahead_m) override {
    std::optional<Leader> out;
    control(id, "read the leader of vehicle", [&] {
      const auto [leader_id, gap] = api::Vehicle::getLeader(id, lookahead_m);
      if (!leader_id.empty()) out = Leader{leader_id, gap};
    });
    return out;
  }
  std::vector<std::string> route(const std::string& id) override {
    std::vector<std::string> out;
    control(id, "read the route of vehicle", [&] { out = api::Vehicle::getRoute(id); });
    return out;
  }
  double next_switch_s(const std::string& traffic_light) override {
    double v = 0.0;
    control(traffic_light, "read the next switch of traffic light", [&] { v = api::TrafficLight::getNextSwitch(traffic_light); });
    return v;
  }
  bool change_target(const std::string& id, const std::string& edge) override {
    try {
      api::Vehicle::changeTarget(id, edge);
      return true;
    } catch (const libsumo::TraCIException&) {
      // SUMO found no route, and said so; the vehicle keeps its route.
      return false;
    } catch (const std::exception& e) {
      die("SUMO (pid " + std::to_string(pid_) + ") failed to reroute vehicle '" + id + "'", e.what());
    }
  }

  void add_person(const std::string& id, const std::string& edge, double pos_m) override {
    control(id, "add pedestrian", [&] {
      api::Person::add(id, edge, pos_m);
      api::Person::appendWaitingStage(id, 1.0e6);  // it goes where it is placed, not along a plan of SUMO's
    });
  }
  void place_person(const std::string& id, const std::string& edge, const Eigen::Vector2d& centre_m, double heading_rad) override {
    const double angle_deg = std::fmod(90.0 - heading_rad * 180.0 / std::numbers::pi + 720.0, 360.0);
    control(id, "place pedestrian", [&] { api::Person::moveToXY(id, edge, centre_m.x(), centre_m.y(), angle_deg, 2); });
  }
  void remove_person(const std::string& id) override {
    control(id, "remove pedestrian", [&] {
      api::Person::unsubscribe(id);
      api::Person::remove(id);
    });
  }

 private:
  struct Known {
    AgentClass agent_class;
    double length_m, width_m;
    std::string vclass;
    double last_speed_mps = 0.0;
    bool seen = false;
    double heading_rad = 0.0;  // as reported last step (bridge/sumo/heading.hpp)
    Eigen::Vector2d front_m = Eigen::Vector2d::Zero();
    BodyFollower body;  // a vehicle's centre, pulled by its front (bridge/sumo/body_follower.hpp)
    FrontCorrection correction;  // SUMO's jumps of the front taken out (bridge/sumo/front_correction.hpp)
  };

  // An id list among the simulation's subscription results, by reference (read
  // every step); empty when absent.
  static const std::vector<std::string>& id_list(const TraCIResults& sim, int var) {
    static const std::vector<std::string> none;
    const auto it = sim.find(var);
    return it == sim.end() ? none : static_cast<const TraCIStringList&>(*it->second).value;
  }

  // Facts of newly departed agents that do not change; over libtraci, their
  // variables are subscribed too.
  void note_departed(const TraCIResults& sim, int var, bool persons) {
    for (const std::string& id : id_list(sim, var)) {
      Known k{};
      if (persons) {
        k = {AgentClass::pedestrian, api::Person::getLength(id), api::Person::getWidth(id), "pedestrian"};
      } else {
        const std::string vclass = api::Vehicle::getVehicleClass(id);
        k = {class_of_vclass(vclass), api::Vehicle::getLength(id), api::Vehicle::getWidth(id), vclass};
      }
      known_[id] = k;
#ifndef USE_LIBSUMO
      if (persons) api::Person::subscribe(id, kAgentVars);
      else api::Vehicle::subscribe(id, kAgentVars);
#endif
    }
  }

  // An agent's variables as TraCI reports them.
  struct Reported {
    Eigen::Vector2d front_m;  // a vehicle's front-bumper centre; a person's centre
    double angle_deg = 0.0;   // navigational
    double speed_mps = 0.0;
    std::string lane_id;
  };

  // SUMO keeps a vehicle that was moved off the lanes and then left alone for a
  // while, reporting its position as INVALID_DOUBLE_VALUE: it is not in the scene.
  static bool on_map(const TraCIPosition& p) {
    return p.x != libsumo::INVALID_DOUBLE_VALUE && p.y != libsumo::INVALID_DOUBLE_VALUE;
  }

  // Every agent in the scene, sorted by id.
  void read_agents(Frame& frame, const std::vector<std::string>& teleported) {
    frame.agents.reserve(known_.size());
    teleported_now_ = &teleported;
    add_agents<api::Vehicle>(frame);
    teleported_now_ = nullptr;
    const auto vehicles_end = static_cast<std::ptrdiff_t>(frame.agents.size());
    add_agents<api::Person>(frame);
    // Both come sorted by id: merged, not sorted afresh.
    std::inplace_merge(frame.agents.begin(), frame.agents.begin() + vehicles_end, frame.agents.end(),
                       [](const AgentState& a, const AgentState& b) { return a.id < b.id; });
  }

  // The agents of one domain (api::Vehicle or api::Person) that are on the
  // map, appended in id order.
  template <class Domain>
  void add_agents(Frame& frame) {
    constexpr bool person = std::is_same_v<Domain, api::Person>;
#ifdef USE_LIBSUMO
    // In process a getter is a function call, while a subscription is that
    // call plus a wrapped, allocated copy of every value, made again each
    // step: about a third of the simulation's time on grid_urban.
    for (const std::string& id : sorted(Domain::getIDList())) {
      const TraCIPosition p = Domain::getPosition(id);
      if (on_map(p)) add_agent(frame, id, {{p.x, p.y}, Domain::getAngle(id), Domain::getSpeed(id), Domain::getLaneID(id)}, person);
    }
#else
    // Over TCP one subscription read per step beats four calls per agent.
    for (const auto& [id, r] : Domain::getAllSubscriptionResults()) {
      const auto pos = r.find(libsumo::VAR_POSITION);
      if (pos == r.end()) continue;
      const auto& p = static_cast<const TraCIPosition&>(*pos->second);
      if (!on_map(p)) continue;
      add_agent(frame, id,
                {{p.x, p.y}, as_double(r, libsumo::VAR_ANGLE), as_double(r, libsumo::VAR_SPEED), as_string(r, libsumo::VAR_LANE_ID)},
                person);
    }
#endif
  }

  // Every traffic light's state, sorted by id; read like the agents.
  void read_signals(Frame& frame) {
    frame.signals.reserve(traffic_lights_.size());
#ifdef USE_LIBSUMO
    for (const std::string& tl : traffic_lights_) frame.signals.push_back({tl, api::TrafficLight::getRedYellowGreenState(tl)});
#else
    for (const auto& [id, r] : api::TrafficLight::getAllSubscriptionResults()) {
      frame.signals.push_back({id, as_string(r, libsumo::TL_RED_YELLOW_GREEN_STATE)});
    }
#endif
  }

  // Appends the agent's state, from what TraCI reported this step.
  void add_agent(Frame& frame, const std::string& id, Reported r, bool person) {
    Known& k = known_.at(id);
    AgentState& s = frame.agents.emplace_back();
    s.id = id;
    s.agent_class = k.agent_class;
    s.length_m = k.length_m;
    s.width_m = k.width_m;
    s.vclass = k.vclass;
    const double sumo_heading = heading_from_sumo_angle(r.angle_deg);
    s.speed_mps = r.speed_mps;
    bool placed_by_us = false;
    if (const auto placed = placed_speed_.find(id); placed != placed_speed_.end()) {
      s.speed_mps = placed->second;
      placed_speed_.erase(placed);
      placed_by_us = true;
    }
    place_body(k, s, sumo_heading, r.front_m, person, placed_by_us);
    s.velocity_mps = s.speed_mps * Eigen::Vector2d(std::cos(s.heading_rad), std::sin(s.heading_rad));
    s.accel_mps2 = k.seen ? (s.speed_mps - k.last_speed_mps) / step_length() : 0.0;
    s.lane_id = std::move(r.lane_id);
    k.last_speed_mps = s.speed_mps;
    k.seen = true;
  }

  template <class Ids>
  static Ids sorted(Ids ids) {
    if (!std::is_sorted(ids.begin(), ids.end())) std::sort(ids.begin(), ids.end());
    return ids;
  }

  // The centre of a vehicle SUMO drives is pulled along by its front, and
  // slid sideways with it when slow (bridge/sumo/body_follower.hpp); its heading,
  // towards the front, is followed at a car's yaw rate (bridge/sumo/heading.hpp);
  // standing, it turns to SUMO's angle. A person is where SUMO says, at
  // SUMO's angle. A vehicle we placed has the script's pose (TraCI reports a
  // front bumper: the centre is half a length behind it), and so has one on
  // its first step or after a jump in position (a SUMO teleport).
  void place_body(Known& k, AgentState& s, double sumo_heading, const Eigen::Vector2d& front, bool person, bool placed_by_us) {
    const double dt = step_length();
    const double front_speed = k.seen ? (front - k.front_m).norm() / dt : 0.0;
    // SUMO's teleports, and jumps no lane bookkeeping explains; smaller ones are corrected below.
    s.teleported = teleported_now_ && std::find(teleported_now_->begin(), teleported_now_->end(), s.id) != teleported_now_->end();
    const bool teleported = s.teleported || front_speed * dt > s.speed_mps * dt + kLargestBookkeepingJump_m;
    const Eigen::Vector2d last_front = k.front_m;
    k.front_m = front;
    if (person) {
      s.heading_rad = sumo_heading;
      s.centre_m = front;
      return;
    }
    if (placed_by_us || !k.seen || teleported) {
      s.heading_rad = sumo_heading;
      k.correction.reset();
      k.body.reset(front, s.heading_rad, k.length_m);
    } else if (s.speed_mps < kStandingSpeed_mps && front_speed < kStandingSpeed_mps) {
      // Standing still: the body turns on the spot to SUMO's angle, the
      // footprint SUMO gives it (a lane change ended across the lane leaves it
      // at an angle, and SUMO lets a follower drive up beside the old lane).
      s.heading_rad = follow_heading_rad(k.heading_rad, sumo_heading, 0.0, k.length_m, dt, 0.0, kStandingLimits);
      k.body.hold(front + k.correction.offset_m());
    } else {
      const double travel_m = 0.5 * (s.speed_mps + k.last_speed_mps) * dt;
      const Eigen::Vector2d smooth_front = k.correction.correct(front, last_front, k.heading_rad, travel_m, dt);
      k.body.pull(smooth_front, k.length_m, std::clamp(1.0 - s.speed_mps / kFullPullSpeed_mps, 0.0, 1.0));
      const double speed = std::max({front_speed, s.speed_mps, k.last_speed_mps});
      s.heading_rad = follow_heading_rad(k.heading_rad, k.body.heading_rad(smooth_front), speed, k.length_m, dt, s.speed_mps);
    }
    s.centre_m = k.body.centre_m();
    k.heading_rad = s.heading_rad;
  }

  double step_length() {
    if (step_length_s_ <= 0.0) step_length_s_ = api::Simulation::getDeltaT();
    return step_length_s_;
  }

  // A TraCI command on one vehicle: SUMO rejecting it names the vehicle; a lost
  // connection ends the session like a failed step.
  template <class Call>
  void control(const std::string& id, const char* what, Call&& call) {
    try {
      call();
    } catch (const libsumo::TraCIException& e) {
      throw SumoError(std::string("SUMO refused to ") + what + " '" + id + "' at t = " + std::to_string(time_s_) +
                      " s: " + e.what());
    } catch (const std::exception& e) {
      die("SUMO (pid " + std::to_string(pid_) + ") failed to " + what + " '" + id + "' at t = " + std::to_string(time_s_) + " s",
          e.what());
    }
  }

  // Ends the session and throws, with what SUMO wrote to its error log.
  [[noreturn]] void die(const std::string& what, const std::string& detail) {
    reap_if_dead();
    std::string message = what + died_ + " (" + cfg_.string() + "): " + detail;
    const std::string log = read_text(log_);
    if (!log.empty()) message += "\nSUMO said:\n" + log;
    shutdown();
    throw SumoError(message);
  }

#ifndef USE_LIBSUMO
  // Waits until SUMO listens, or dies, or 60 s pass.
  void wait_for_listener(int port) {
    for (int i = 0; i < 6000; ++i) {
      int status = 0;
      if (::waitpid(static_cast<pid_t>(pid_), &status, WNOHANG) == static_cast<pid_t>(pid_)) {
        pid_ = -1;
        throw SumoError("SUMO exited before accepting connections");
      }
      if (port_listening(port)) return;
      ::usleep(10000);
    }
  }
#endif

  // After a failed TraCI call SUMO is exiting or gone: wait for it (2 s at most,
  // then stop it) so that its exit status and its whole error log are known.
  void reap_if_dead() {
#ifndef USE_LIBSUMO
    if (pid_ <= 0) return;
    int status = 0;
    pid_t done = 0;
    for (int i = 0; i < 200 && (done = ::waitpid(static_cast<pid_t>(pid_), &status, WNOHANG)) == 0; ++i) ::usleep(10000);
    if (done == 0) {
      ::kill(static_cast<pid_t>(pid_), SIGKILL);
      ::waitpid(static_cast<pid_t>(pid_), &status, 0);
      died_ = " (SUMO hung and was stopped)";
    } else if (done == static_cast<pid_t>(pid_)) {
      if (WIFSIGNALED(status)) died_ = " (SUMO was killed by signal " + std::to_string(WTERMSIG(status)) + ")";
      else if (WIFEXITED(status) && WEXITSTATUS(status) != 0) died_ = " (SUMO exited with status " + std::to_string(WEXITSTATUS(status)) + ")";
    }
    pid_ = -1;
#endif
  }

  void reap() {
#ifndef USE_LIBSUMO
    if (pid_ > 0) {
      ::kill(static_cast<pid_t>(pid_), SIGTERM);
      int status = 0;
      ::waitpid(static_cast<pid_t>(pid_), &status, 0);
      pid_ = -1;
    }
#endif
  }

  void shutdown() {
    if (open_) {
      open_ = false;
      try {
        api::Simulation::close();
      } catch (...) {
        // Closing a dead connection fails; the session is over either way.
      }
#ifdef USE_LIBSUMO
      g_libsumo_open = false;
#endif
    }
#ifndef USE_LIBSUMO
    if (pid_ > 0) {
      int status = 0;
      // SUMO exits after close; a killed or hung one is stopped here.
      if (::waitpid(static_cast<pid_t>(pid_), &status, WNOHANG) == 0) {
        for (int i = 0; i < 50 && ::waitpid(static_cast<pid_t>(pid_), &status, WNOHANG) == 0; ++i) ::usleep(20000);
        reap();
      }
      pid_ = -1;
    }
#endif
    std::error_code ignored;
    std::filesystem::remove(log_, ignored);
  }

  std::filesystem::path cfg_, log_;
  std::string died_;
  long pid_ = -1;
  bool open_ = false;
  std::int64_t steps_ = 0;
  double time_s_ = 0.0;
  double step_length_s_ = 0.0;
  std::vector<std::string> traffic_lights_;  // sorted
  std::unordered_map<std::string, Known> known_;
  const std::vector<std::string>* teleported_now_ = nullptr;  // SUMO's teleports of the step being read
  std::unordered_map<std::string, double> placed_speed_;  // vehicles placed for the coming step
};

}  // namespace

std::unique_ptr<SumoSession> SESSION_FACTORY(const std::filesystem::path& sumocfg, const SessionOptions& options) {
  return std::make_unique<Session>(sumocfg, options);
}

}  // namespace intentloop::detail
