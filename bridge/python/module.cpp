// The importable Python module `intentloop` (predictor/python/PYTHON.md): the
// scene types Python predictors get, and a dataset reader for training a
// model in Python on our recordings. Built as build/python/intentloop*.so.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>

#include "bridge/data/dataset.hpp"
#include "bridge/sumo/sumo_net.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "predictor/intents/static_intents.hpp"
#include "predictor/python/scene_arrays.hpp"

namespace py = pybind11;

namespace intentloop {
namespace {

template <class T>
py::array_t<T> zeros(std::vector<py::ssize_t> shape) {
  py::array_t<T> a(shape);
  std::fill(a.mutable_data(), a.mutable_data() + a.size(), T{});
  return a;
}

// A sample's states (past or future) into rows of xy, heading, speed and validity.
template <std::size_t N>
void put_states(const std::array<StateRow, N>& states, const std::array<std::uint8_t, N>& valid, py::ssize_t i, py::array_t<double>& xy,
                py::array_t<double>& heading, py::array_t<double>& speed, py::array_t<bool>& ok) {
  auto x = xy.mutable_unchecked<3>();
  auto h = heading.mutable_unchecked<2>();
  auto v = speed.mutable_unchecked<2>();
  auto o = ok.mutable_unchecked<2>();
  for (std::size_t k = 0; k < N; ++k) {
    const auto j = static_cast<py::ssize_t>(k);
    x(i, j, 0) = states[k].x_m;
    x(i, j, 1) = states[k].y_m;
    h(i, j) = states[k].heading_rad;
    v(i, j) = states[k].speed_mps;
    o(i, j) = valid[k] != 0;
  }
}

// The samples' neighbours, one row per (sample, neighbour), sample i's at
// rows neighbour_offset[i] … neighbour_offset[i + 1] (their pasts only).
void put_neighbours(const Dataset& ds, py::dict& out) {
  std::vector<std::int64_t> offsets{0};
  for (const Sample& s : ds.samples) offsets.push_back(offsets.back() + static_cast<std::int64_t>(s.neighbours.size()));
  const auto m = static_cast<py::ssize_t>(offsets.back());
  const py::ssize_t H = kHistorySteps;
  auto xy = zeros<double>({m, H, 2}), heading = zeros<double>({m, H}), speed = zeros<double>({m, H});
  auto valid = zeros<bool>({m, H});
  auto agent_class = zeros<std::int8_t>({m});
  auto length_m = zeros<double>({m}), width_m = zeros<double>({m});
  py::list ids, vclass;
  py::ssize_t row = 0;
  for (const Sample& s : ds.samples) {
    for (const Neighbour& n : s.neighbours) {
      ids.append(n.id);
      vclass.append(n.vclass);
      agent_class.mutable_at(row) = static_cast<std::int8_t>(n.agent_class);
      length_m.mutable_at(row) = n.past().states.back().length_m;
      width_m.mutable_at(row) = n.past().states.back().width_m;
      put_states(n.past().states, n.past().valid, row, xy, heading, speed, valid);
      ++row;
    }
  }
  out["neighbour_offset"] = py::array_t<std::int64_t>(static_cast<py::ssize_t>(offsets.size()), offsets.data());
  out["neighbour_id"] = ids, out["neighbour_vclass"] = vclass, out["neighbour_class"] = agent_class;
  out["neighbour_length_m"] = length_m, out["neighbour_width_m"] = width_m;
  out["neighbour_past_xy"] = xy, out["neighbour_past_heading_rad"] = heading, out["neighbour_past_speed_mps"] = speed;
  out["neighbour_past_valid"] = valid;
}

// Every sample of a dataset as numpy arrays, one row per sample (DATASET.md).
py::dict read_samples(const std::string& path, bool neighbours) {
  const Dataset ds = read_dataset(path, neighbours);
  const auto n = static_cast<py::ssize_t>(ds.samples.size());
  const py::ssize_t H = kHistorySteps, F = kFutureSteps;
  auto past_xy = zeros<double>({n, H, 2}), past_heading = zeros<double>({n, H}), past_speed = zeros<double>({n, H});
  auto future_xy = zeros<double>({n, F, 2}), future_heading = zeros<double>({n, F}), future_speed = zeros<double>({n, F});
  auto past_valid = zeros<bool>({n, H}), future_valid = zeros<bool>({n, F});
  auto agent_class = zeros<std::int8_t>({n}), violation = zeros<std::int8_t>({n});
  auto contact = zeros<bool>({n});
  auto time_s = zeros<double>({n}), deviation_m = zeros<double>({n}), length_m = zeros<double>({n}), width_m = zeros<double>({n});
  auto seed = zeros<std::uint64_t>({n});
  auto scene = zeros<std::int64_t>({n});
  py::list ids, vclass, lane_id;
  for (py::ssize_t i = 0; i < n; ++i) {
    const Sample& s = ds.samples[static_cast<std::size_t>(i)];
    // Samples come a run and a time at a time (DATASET.md): a new scene where either changes.
    if (i > 0) {
      const Sample& before = ds.samples[static_cast<std::size_t>(i - 1)];
      scene.mutable_at(i) = scene.at(i - 1) + (before.seed != s.seed || before.time_s != s.time_s ? 1 : 0);
    }
    ids.append(s.agent_id);
    vclass.append(s.vclass);
    lane_id.append(s.lane_id);
    agent_class.mutable_at(i) = static_cast<std::int8_t>(s.agent_class);
    violation.mutable_at(i) = static_cast<std::int8_t>(s.violation);
    contact.mutable_at(i) = s.sumo_contact;
    time_s.mutable_at(i) = s.time_s;
    seed.mutable_at(i) = s.seed;
    deviation_m.mutable_at(i) = s.deviation_m;
    length_m.mutable_at(i) = s.past.states.back().length_m;
    width_m.mutable_at(i) = s.past.states.back().width_m;
    put_states(s.past.states, s.past.valid, i, past_xy, past_heading, past_speed, past_valid);
    put_states(s.future, s.future_valid, i, future_xy, future_heading, future_speed, future_valid);
  }
  py::tuple violation_names(kViolationTypeCount);
  for (int v = 0; v < kViolationTypeCount; ++v) violation_names[static_cast<std::size_t>(v)] = std::string(to_string(static_cast<ViolationType>(v)));
  py::dict out;
  out["agent_id"] = ids, out["agent_class"] = agent_class, out["vclass"] = vclass, out["time_s"] = time_s, out["seed"] = seed;
  out["scene"] = scene;
  out["lane_id"] = lane_id, out["length_m"] = length_m, out["width_m"] = width_m;
  out["past_xy"] = past_xy, out["past_heading_rad"] = past_heading, out["past_speed_mps"] = past_speed, out["past_valid"] = past_valid;
  out["future_xy"] = future_xy, out["future_heading_rad"] = future_heading, out["future_speed_mps"] = future_speed;
  out["future_valid"] = future_valid;
  out["violation"] = violation, out["violation_names"] = violation_names, out["deviation_m"] = deviation_m, out["sumo_contact"] = contact;
  if (neighbours) put_neighbours(ds, out);
  return out;
}

/// A SUMO net as our lane graph, and the intention points of a pose on it.
class PyMap {
 public:
  PyMap(const std::string& net, double node_spacing_m, const std::string& static_intents)
      : net_(std::make_shared<SumoNet>(load_sumo_net(net, {.max_node_spacing_m = node_spacing_m}))),
        generator_(std::make_shared<IntentGenerator>(net_->graph, load_static_intents(static_intents))) {}

  py::dict lanes() const {
    const auto& lanes = net_->graph.lanes();
    const auto L = static_cast<py::ssize_t>(lanes.size());
    auto first = zeros<std::int64_t>({L}), count = zeros<std::int64_t>({L});
    auto limit = zeros<double>({L}), width = zeros<double>({L});
    auto left = zeros<std::int64_t>({L}), right = zeros<std::int64_t>({L});
    auto left_vehicle = zeros<bool>({L}), right_vehicle = zeros<bool>({L}), internal = zeros<bool>({L});
    py::list ids, successors, predecessors, opposites;
    auto as_list = [](const std::vector<LaneId>& v) { return py::cast(std::vector<std::int64_t>(v.begin(), v.end())); };
    auto neighbour = [](const LaneChange& c) { return c.lane == kNoId ? std::int64_t{-1} : std::int64_t{c.lane}; };
    for (py::ssize_t i = 0; i < L; ++i) {
      const Lane& l = lanes[static_cast<std::size_t>(i)];
      ids.append(l.id);
      successors.append(as_list(l.successors));
      predecessors.append(as_list(l.predecessors));
      opposites.append(as_list(l.opposites));
      first.mutable_at(i) = l.first_node, count.mutable_at(i) = l.node_count;
      limit.mutable_at(i) = l.speed_limit_mps, width.mutable_at(i) = l.width_m;
      internal.mutable_at(i) = l.function != LaneFunction::normal;
      left.mutable_at(i) = neighbour(l.left), right.mutable_at(i) = neighbour(l.right);
      left_vehicle.mutable_at(i) = l.left.permitted.contains(AgentClass::vehicle);
      right_vehicle.mutable_at(i) = l.right.permitted.contains(AgentClass::vehicle);
    }
    py::dict out;
    out["id"] = ids, out["first_node"] = first, out["node_count"] = count, out["speed_limit_mps"] = limit;
    out["width_m"] = width, out["successors"] = successors, out["predecessors"] = predecessors, out["opposites"] = opposites;
    out["internal"] = internal, out["left"] = left, out["right"] = right;
    out["left_change_vehicle"] = left_vehicle, out["right_change_vehicle"] = right_vehicle;
    return out;
  }

  py::dict nodes() const {
    const auto& nodes = net_->graph.nodes();
    const auto N = static_cast<py::ssize_t>(nodes.size());
    auto xy = zeros<double>({N, 2}), heading = zeros<double>({N});
    auto lane = zeros<std::int64_t>({N});
    for (py::ssize_t i = 0; i < N; ++i) {
      const LaneNode& n = nodes[static_cast<std::size_t>(i)];
      xy.mutable_at(i, 0) = n.position.x(), xy.mutable_at(i, 1) = n.position.y();
      heading.mutable_at(i) = n.heading_rad, lane.mutable_at(i) = n.lane;
    }
    py::dict out;
    out["xy"] = xy, out["heading_rad"] = heading, out["lane"] = lane;
    return out;
  }

  // (points (k, 2) in the agent frame, the mode used, why it fell back).
  py::tuple intention_points(double x_m, double y_m, double heading_rad, double speed_mps, int agent_class, const std::string& vclass,
                             const std::string& mode) const {
    const std::optional<IntentMode> m = parse_intent_mode(mode);
    if (!m || *m == IntentMode::adaptive) throw std::invalid_argument("mode '" + mode + "': static, dynamic or mixed");
    if (agent_class < 0 || agent_class > 2) throw std::invalid_argument("agent_class " + std::to_string(agent_class) + ": 0, 1 or 2");
    const std::optional<VClass> v = parse_vclass(vclass);
    if (!v) throw std::invalid_argument("vclass '" + vclass + "' is not one of SUMO's vehicle classes");
    const AgentPose pose{{x_m, y_m}, heading_rad, speed_mps, static_cast<AgentClass>(agent_class), *v};
    const Intents in = generator_->generate(pose, *m);
    auto points = zeros<double>({in.points.cols(), 2});
    for (Eigen::Index k = 0; k < in.points.cols(); ++k) points.mutable_at(k, 0) = in.points(0, k), points.mutable_at(k, 1) = in.points(1, k);
    return py::make_tuple(points, std::string(to_string(in.mode_used)), std::string(to_string(in.fallback)));
  }

 private:
  std::shared_ptr<SumoNet> net_;
  std::shared_ptr<IntentGenerator> generator_;
};

}  // namespace
}  // namespace intentloop

PYBIND11_MODULE(intentloop, m) {
  m.doc() = "intentloop: the scene types of Python predictors and a dataset reader (predictor/python/PYTHON.md)";
  intentloop::define_scene_types(m);
  m.def("read_samples", &intentloop::read_samples, py::arg("path"), py::arg("neighbours") = false,
        "Every sample of an intentloop dataset (.h5) as numpy arrays, one row per sample: the target's past "
        "(t - 1 s ... t) and future (t + 0.1 s ... t + 8 s) positions, headings, speeds and validity, its class, "
        "violation label and deviation. With neighbours=True also the other agents' pasts, sample i's at rows "
        "neighbour_offset[i]:neighbour_offset[i + 1] of the neighbour_* arrays. Raises RuntimeError naming the file "
        "and field for a damaged file.");
  py::class_<intentloop::PyMap>(m, "Map", "A SUMO net as intentloop's lane graph, and intention points on it (INTENTS.md).")
      .def(py::init<const std::string&, double, const std::string&>(), py::arg("net"), py::arg("node_spacing_m") = 1.0,
           py::arg("static_intents") = std::string(INTENTLOOP_SOURCE_DIR) + "/results/intents/static_64.json")
      .def("lanes", &intentloop::PyMap::lanes,
           "Per lane: id, first_node, node_count, speed_limit_mps, width_m, internal (a junction's lane), the links: "
           "successors, predecessors, opposites (lists of lane rows), left and right neighbours (-1: none) and whether "
           "a vehicle may change to them (left_change_vehicle, right_change_vehicle)")
      .def("nodes", &intentloop::PyMap::nodes, "Per lane node: xy (N, 2), heading_rad, lane")
      .def("intention_points", &intentloop::PyMap::intention_points, py::arg("x_m"), py::arg("y_m"), py::arg("heading_rad"),
           py::arg("speed_mps"), py::arg("agent_class") = 0, py::arg("vclass") = "passenger", py::arg("mode") = "dynamic",
           "(points (64, 2) in the agent frame, the mode used, the fallback reason): the paper's static, dynamic or mixed queries");
}
