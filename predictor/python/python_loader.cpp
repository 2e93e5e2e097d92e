// Finds and loads libintentloop_python.so (python_plugin.hpp), and reads
// py:FILE:CLASS names, without libpython.
#include <filesystem>
#include <stdexcept>

#include "predictor/plugin_library.hpp"
#include "predictor/python/python_plugin.hpp"

namespace intentloop {

const PythonPluginApi& python_plugin() {
  // Global: extension modules a Python model imports (numpy, torch) resolve libpython's symbols through it.
  return plugin_table<PythonPluginApi>(kPythonPluginFile, kPythonPluginEntry, "Python library", true);
}

std::optional<PythonPredictorName> python_predictor_name(const std::string& name) {
  if (name.rfind("py:", 0) != 0) return std::nullopt;
  const std::size_t colon = name.rfind(':');
  PythonPredictorName out{name.substr(3, colon - 3), name.substr(colon + 1)};
  if (colon < 3 || out.file.empty() || out.class_name.empty()) {
    throw std::invalid_argument("predictor '" + name + "': a Python predictor is named py:FILE.py:CLASS");
  }
  return out;
}

}  // namespace intentloop
