// The importable Python module `intentloop` (predictor/python/PYTHON.md): the
// scene types Python predictors get, and a dataset reader for training a
// model in Python on our recordings. Built as build/python/intentloop*.so.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <string>

#include "bridge/data/dataset.hpp"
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

// Every sample of a dataset as numpy arrays, one row per sample (DATASET.md).
py::dict read_samples(const std::string& path) {
  const Dataset ds = read_dataset(path, false);
  const auto n = static_cast<py::ssize_t>(ds.samples.size());
  const py::ssize_t H = kHistorySteps, F = kFutureSteps;
  auto past_xy = zeros<double>({n, H, 2}), past_heading = zeros<double>({n, H}), past_speed = zeros<double>({n, H});
  auto future_xy = zeros<double>({n, F, 2}), future_heading = zeros<double>({n, F}), future_speed = zeros<double>({n, F});
  auto past_valid = zeros<bool>({n, H}), future_valid = zeros<bool>({n, F});
  auto agent_class = zeros<std::int8_t>({n}), violation = zeros<std::int8_t>({n});
  auto contact = zeros<bool>({n});
  auto time_s = zeros<double>({n}), deviation_m = zeros<double>({n}), length_m = zeros<double>({n}), width_m = zeros<double>({n});
  auto seed = zeros<std::uint64_t>({n});
  py::list ids, vclass, lane_id;
  for (py::ssize_t i = 0; i < n; ++i) {
    const Sample& s = ds.samples[static_cast<std::size_t>(i)];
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
  out["lane_id"] = lane_id, out["length_m"] = length_m, out["width_m"] = width_m;
  out["past_xy"] = past_xy, out["past_heading_rad"] = past_heading, out["past_speed_mps"] = past_speed, out["past_valid"] = past_valid;
  out["future_xy"] = future_xy, out["future_heading_rad"] = future_heading, out["future_speed_mps"] = future_speed;
  out["future_valid"] = future_valid;
  out["violation"] = violation, out["violation_names"] = violation_names, out["deviation_m"] = deviation_m, out["sumo_contact"] = contact;
  return out;
}

}  // namespace
}  // namespace intentloop

PYBIND11_MODULE(intentloop, m) {
  m.doc() = "intentloop: the scene types of Python predictors and a dataset reader (predictor/python/PYTHON.md)";
  intentloop::define_scene_types(m);
  m.def("read_samples", &intentloop::read_samples, py::arg("path"),
        "Every sample of an intentloop dataset (.h5) as numpy arrays, one row per sample: the target's past "
        "(t - 1 s ... t) and future (t + 0.1 s ... t + 8 s) positions, headings, speeds and validity, its class, "
        "violation label and deviation. Raises RuntimeError naming the file and field for a damaged file.");
}
