#include "predictor/python/scene_arrays.hpp"

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>

namespace py = pybind11;

namespace intentloop {
namespace {

/// What a Python predictor sees: one row per agent, every array a copy
/// (AgentHistory keeps each agent's fields together, numpy one field's).
struct PyScene {
  double time_s = 0.0;
  std::vector<std::string> ids, vclass;
  py::array_t<std::int8_t> agent_class;
  py::array_t<double> xy, heading_rad, speed_mps, length_m, width_m;
  py::array_t<bool> valid;
  py::array_t<std::int64_t> targets;
  std::optional<std::int64_t> ego;
  py::array_t<std::int64_t> signal_from_lane, signal_to_lane;
  std::string signal_states;
};

constexpr int kTwoHzSteps = kFutureSteps / 5;  // 0.5 s … 8 s, WOMD's submission layout

PyScene to_arrays(const Scene& scene) {
  const auto A = static_cast<py::ssize_t>(scene.agents.size());
  const py::ssize_t H = kHistorySteps;
  PyScene s;
  s.time_s = scene.time_s;
  s.agent_class = py::array_t<std::int8_t>({A});
  s.xy = py::array_t<double>({A, H, py::ssize_t{2}});
  s.heading_rad = py::array_t<double>({A, H});
  s.speed_mps = py::array_t<double>({A, H});
  s.valid = py::array_t<bool>({A, H});
  s.length_m = py::array_t<double>({A});
  s.width_m = py::array_t<double>({A});
  auto cls = s.agent_class.mutable_unchecked<1>();
  auto xy = s.xy.mutable_unchecked<3>();
  auto heading = s.heading_rad.mutable_unchecked<2>();
  auto speed = s.speed_mps.mutable_unchecked<2>();
  auto valid = s.valid.mutable_unchecked<2>();
  auto length = s.length_m.mutable_unchecked<1>();
  auto width = s.width_m.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < A; ++i) {
    const AgentHistory& a = scene.agents[static_cast<std::size_t>(i)];
    s.ids.push_back(a.id);
    s.vclass.emplace_back(to_string(a.vclass));
    cls(i) = static_cast<std::int8_t>(a.agent_class);
    length(i) = a.length_m;
    width(i) = a.width_m;
    for (py::ssize_t k = 0; k < H; ++k) {
      const auto j = static_cast<std::size_t>(k);
      xy(i, k, 0) = a.xy[j].x();
      xy(i, k, 1) = a.xy[j].y();
      heading(i, k) = a.heading_rad[j];
      speed(i, k) = a.speed_mps[j];
      valid(i, k) = a.valid[j];
    }
  }
  s.targets = py::array_t<std::int64_t>({static_cast<py::ssize_t>(scene.targets.size())});
  for (std::size_t t = 0; t < scene.targets.size(); ++t) s.targets.mutable_at(t) = static_cast<std::int64_t>(scene.targets[t]);
  if (scene.ego) s.ego = static_cast<std::int64_t>(*scene.ego);
  const auto S = static_cast<py::ssize_t>(scene.signals.size());
  s.signal_from_lane = py::array_t<std::int64_t>({S});
  s.signal_to_lane = py::array_t<std::int64_t>({S});
  for (py::ssize_t k = 0; k < S; ++k) {
    const SignalLinkState& l = scene.signals[static_cast<std::size_t>(k)];
    s.signal_from_lane.mutable_at(k) = l.from;
    s.signal_to_lane.mutable_at(k) = l.to;
    s.signal_states.push_back(l.state);
  }
  return s;
}

std::string shape_of(const py::array& a) {
  std::ostringstream s;
  s << '(';
  for (py::ssize_t d = 0; d < a.ndim(); ++d) s << (d ? ", " : "") << a.shape(d);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

// The answer's two arrays, float64, with their shapes checked.
std::pair<py::array_t<double>, py::array_t<double>> answer_arrays(const py::object& answer, std::size_t targets, const std::string& context) {
  if (!py::isinstance<py::tuple>(answer) && !py::isinstance<py::list>(answer)) {
    throw std::runtime_error(context + ": predict() must return (xy, scores), got " + py::str(py::type::of(answer)).cast<std::string>());
  }
  const py::sequence pair = answer.cast<py::sequence>();
  if (pair.size() != 2) throw std::runtime_error(context + ": predict() must return (xy, scores), got " + std::to_string(pair.size()) + " items");
  auto xy = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(pair[0]);
  auto scores = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(pair[1]);
  if (!xy || !scores) throw std::runtime_error(context + ": 'xy' and 'scores' must be numeric arrays");
  const auto T = static_cast<py::ssize_t>(targets);
  const std::string wanted = "(" + std::to_string(T) + ", modes 1 to 6, 80 or 16 steps, 2)";
  if (xy.ndim() != 4 || xy.shape(0) != T || xy.shape(1) < 1 || xy.shape(1) > 6 || (xy.shape(2) != kFutureSteps && xy.shape(2) != kTwoHzSteps) ||
      xy.shape(3) != 2) {
    throw std::runtime_error(context + ": 'xy' has shape " + shape_of(xy) + ", not " + wanted);
  }
  if (scores.ndim() != 2 || scores.shape(0) != T || scores.shape(1) != xy.shape(1)) {
    throw std::runtime_error(context + ": 'scores' has shape " + shape_of(scores) + ", not (" + std::to_string(T) + ", " +
                             std::to_string(xy.shape(1)) + ") as 'xy' has");
  }
  return {xy, scores};
}

// One mode at 10 Hz: as given, or the 2 Hz points joined by straight lines from where the agent is now.
Trajectory mode_at_10hz(const py::detail::unchecked_reference<double, 4>& xy, py::ssize_t t, py::ssize_t k, const Eigen::Vector2d& now) {
  Trajectory m;
  const py::ssize_t steps = xy.shape(2);
  for (int s = 0; s < kFutureSteps; ++s) {
    if (steps == kFutureSteps) {
      m.xy[static_cast<std::size_t>(s)] = {xy(t, k, s, 0), xy(t, k, s, 1)};
      continue;
    }
    const int hi = s / 5, phase = s % 5;  // step s is 0.1 (s + 1) s: between 2 Hz points hi - 1 and hi
    const Eigen::Vector2d b(xy(t, k, hi, 0), xy(t, k, hi, 1));
    const Eigen::Vector2d a = hi == 0 ? now : Eigen::Vector2d(xy(t, k, hi - 1, 0), xy(t, k, hi - 1, 1));
    m.xy[static_cast<std::size_t>(s)] = a + (b - a) * ((phase + 1) / 5.0);
  }
  return m;
}

}  // namespace

void define_scene_types(py::module_& m) {
  m.attr("HISTORY_STEPS") = kHistorySteps;
  m.attr("FUTURE_STEPS") = kFutureSteps;
  m.attr("STEP_LENGTH_S") = kStepLength_s;
  m.attr("CLASSES") = py::make_tuple("vehicle", "cyclist", "pedestrian");
  py::class_<PyScene>(m, "Scene", "One scene at time t: every agent's 1 s history in the map frame (PYTHON.md).")
      .def_readonly("time_s", &PyScene::time_s)
      .def_readonly("ids", &PyScene::ids)
      .def_readonly("agent_class", &PyScene::agent_class, "(A,) int8: 0 vehicle, 1 cyclist, 2 pedestrian")
      .def_readonly("vclass", &PyScene::vclass, "SUMO's vehicle class of each agent")
      .def_readonly("xy", &PyScene::xy, "(A, 11, 2) metres; index 10 is t")
      .def_readonly("heading_rad", &PyScene::heading_rad, "(A, 11), math convention")
      .def_readonly("speed_mps", &PyScene::speed_mps, "(A, 11)")
      .def_readonly("valid", &PyScene::valid, "(A, 11) bool")
      .def_readonly("length_m", &PyScene::length_m)
      .def_readonly("width_m", &PyScene::width_m)
      .def_readonly("targets", &PyScene::targets, "(T,) indices of the agents to predict")
      .def_readonly("ego", &PyScene::ego, "index of the ego, or None")
      .def_readonly("signal_from_lane", &PyScene::signal_from_lane)
      .def_readonly("signal_to_lane", &PyScene::signal_to_lane)
      .def_readonly("signal_states", &PyScene::signal_states, "SUMO's letter per signalled connection");
}

py::object scene_to_python(const Scene& scene) {
  py::module_::import("intentloop");  // registers Scene (the embedded module)
  return py::cast(to_arrays(scene));
}

std::vector<TargetPrediction> predictions_from_python(const py::object& answer, const Scene& scene, const std::string& context) {
  const auto [xy_array, scores_array] = answer_arrays(answer, scene.targets.size(), context);
  const auto xy = xy_array.unchecked<4>();
  const auto scores = scores_array.unchecked<2>();
  std::vector<TargetPrediction> out(scene.targets.size());
  for (py::ssize_t t = 0; t < xy.shape(0); ++t) {
    const AgentHistory& target = scene.agents.at(scene.targets[static_cast<std::size_t>(t)]);
    const std::string who = "target " + std::to_string(t) + " (" + target.id + ")";
    double total = 0.0;
    for (py::ssize_t k = 0; k < xy.shape(1); ++k) {
      const double p = scores(t, k);
      if (!std::isfinite(p) || p < 0.0) throw std::runtime_error(context + ": 'scores'[" + std::to_string(t) + ", " + std::to_string(k) + "] of " + who + " is " + std::to_string(p) + ", not a probability");
      total += p;
      for (py::ssize_t s = 0; s < xy.shape(2); ++s) {
        if (!std::isfinite(xy(t, k, s, 0)) || !std::isfinite(xy(t, k, s, 1))) {
          throw std::runtime_error(context + ": 'xy'[" + std::to_string(t) + ", " + std::to_string(k) + ", " + std::to_string(s) + "] of " + who + " is not finite");
        }
      }
    }
    if (std::abs(total - 1.0) > 1e-6) throw std::runtime_error(context + ": 'scores'[" + std::to_string(t) + "] of " + who + " sum to " + std::to_string(total) + ", not 1");
    TargetPrediction& p = out[static_cast<std::size_t>(t)];
    p.agent = scene.targets[static_cast<std::size_t>(t)];
    for (py::ssize_t k = 0; k < xy.shape(1); ++k) {
      p.modes.push_back(mode_at_10hz(xy, t, k, target.xy[kHistorySteps - 1]));
      p.modes.back().score = scores(t, k);
    }
  }
  return out;
}

}  // namespace intentloop
