// Finds and loads libintentloop_python.so (python_plugin.hpp), and reads
// py:FILE:CLASS names, without libpython.
#include <filesystem>
#include <mutex>
#include <stdexcept>

#include "predictor/plugin_library.hpp"
#include "predictor/python/python_plugin.hpp"

namespace intentloop {
namespace {

const PythonPluginApi* load_plugin() {
  using Entry = const PythonPluginApi* (*)();
  // Global: extension modules a Python model imports (numpy, torch) resolve libpython's symbols through it.
  const auto entry = reinterpret_cast<Entry>(open_plugin_library(kPythonPluginFile, kPythonPluginEntry, "Python library", true));
  const PythonPluginApi* api = entry();
  check_plugin_abi(kPythonPluginFile, "Python library", api ? api->abi : -1, kPythonPluginAbi);
  return api;
}

}  // namespace

const PythonPluginApi& python_plugin() {
  static std::mutex mutex;
  static const PythonPluginApi* api = nullptr;
  const std::lock_guard<std::mutex> lock(mutex);
  if (api == nullptr) api = load_plugin();
  return *api;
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
