#pragma once
// Our Scene and predictions as numpy arrays, for Python predictors
// (PYTHON.md): the one place that knows both layouts.
#include <pybind11/pybind11.h>

#include <string>
#include <vector>

#include "predictor/predictor.hpp"

namespace intentloop {

/// Defines the `intentloop` module's types and constants (Scene, the step
/// counts) in `m`: the embedded module and the importable one share it.
void define_scene_types(pybind11::module_& m);

/// The scene as an intentloop.Scene (every array a fresh numpy copy).
pybind11::object scene_to_python(const Scene& scene);

/// A predict() answer, (xy, scores): xy (targets, modes ≤ 6, 80 or 16 steps, 2),
/// scores (targets, modes) summing to 1 per target. Anything else throws
/// std::runtime_error beginning with `context` and naming the field.
std::vector<TargetPrediction> predictions_from_python(const pybind11::object& answer, const Scene& scene, const std::string& context);

}  // namespace intentloop
