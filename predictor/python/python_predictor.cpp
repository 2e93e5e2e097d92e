// libintentloop_python.so: a Predictor that hands each scene to a Python
// object (PYTHON.md). The interpreter is started once per process and never
// finalised (extension modules such as numpy and torch do not survive a
// restart); each scene takes the GIL once.
#include <pybind11/embed.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <cmath>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <stdexcept>

#include "predictor/python/python_plugin.hpp"
#include "predictor/python/scene_arrays.hpp"

namespace py = pybind11;

namespace intentloop {
namespace {

// Started on first use, by whichever thread comes first; the GIL is then
// released, and every call takes it for itself.
void ensure_interpreter() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (Py_IsInitialized()) return;
    py::initialize_interpreter(false);  // no signal handlers: Ctrl-C stays ours
    PyEval_SaveThread();
  });
}

class PythonPredictor final : public Predictor {
 public:
  PythonPredictor(std::string file, std::string class_name, const PythonOptions& options)
      : file_(std::move(file)), class_name_(std::move(class_name)) {
    ensure_interpreter();
    py::gil_scoped_acquire gil;
    try {
      const py::module_ util = py::module_::import("importlib.util");
      const std::string module_name = "intentloop_user_" + std::filesystem::path(file_).stem().string();
      const py::object spec = util.attr("spec_from_file_location")(module_name, file_);
      if (spec.is_none()) throw std::runtime_error(where() + ": not a Python file");
      module_ = util.attr("module_from_spec")(spec);
      py::module_::import("sys").attr("modules")[py::str(module_name)] = module_;
      spec.attr("loader").attr("exec_module")(module_);
      if (!py::hasattr(module_, class_name_.c_str())) throw std::runtime_error(where() + ": the file defines no " + class_name_);
      py::dict kwargs;
      for (const auto& [key, value] : options) kwargs[py::str(key)] = value;
      object_ = module_.attr(class_name_.c_str())(**kwargs);
      if (!py::hasattr(object_, "predict")) throw std::runtime_error(where() + ": the class has no predict(scene) method");
      name_ = py::hasattr(object_, "name") ? py::str(object_.attr("name")).cast<std::string>() : "py:" + file_ + ":" + class_name_;
    } catch (const py::error_already_set& e) {
      drop_objects();
      throw std::runtime_error(where() + ": " + e.what());
    } catch (...) {
      drop_objects();  // while the GIL is held: the members would otherwise go after it is released
      throw;
    }
  }
  ~PythonPredictor() override {
    py::gil_scoped_acquire gil;
    drop_objects();
  }

  std::string name() const override { return name_; }

  std::vector<TargetPrediction> predict(const Scene& scene) const override {
    py::gil_scoped_acquire gil;
    try {
      const py::object answer = object_.attr("predict")(scene_to_python(scene));
      return predictions_from_python(answer, scene, where() + ": scene at t = " + format_time(scene.time_s));
    } catch (const py::error_already_set& e) {
      throw std::runtime_error(where() + ": predict() at t = " + format_time(scene.time_s) + " s raised " + e.what());
    }
  }

 private:
  std::string where() const { return file_ + ", class " + class_name_; }
  void drop_objects() {
    object_ = py::object();
    module_ = py::object();
  }
  static std::string format_time(double t) {
    std::ostringstream s;
    s << t;
    return s.str();
  }

  std::string file_, class_name_, name_;
  py::object module_, object_;
};

std::unique_ptr<Predictor> make_python_predictor(const std::string& file, const std::string& class_name, const PythonOptions& options) {
  if (!std::filesystem::is_regular_file(file)) throw std::runtime_error(file + ": no such Python file (predictor py:" + file + ":" + class_name + ")");
  return std::make_unique<PythonPredictor>(file, class_name, options);
}

const PythonPluginApi kApi{kPythonPluginAbi, &make_python_predictor};

}  // namespace
}  // namespace intentloop

extern "C" const intentloop::PythonPluginApi* intentloop_python_plugin() { return &intentloop::kApi; }

// `import intentloop` inside a Python predictor: the scene's types.
PYBIND11_EMBEDDED_MODULE(intentloop, m) { intentloop::define_scene_types(m); }
