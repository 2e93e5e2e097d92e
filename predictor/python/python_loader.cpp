// Finds and loads libintentloop_python.so (python_plugin.hpp), and reads
// py:FILE:CLASS names, without libpython.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <stdexcept>

#include "predictor/plugin_library.hpp"
#include "predictor/python/python_plugin.hpp"

namespace intentloop {

const PythonPluginApi& python_plugin() {
  // Global: extension modules a Python model imports (numpy, torch) resolve libpython's symbols through it.
  return plugin_table<PythonPluginApi>(kPythonPluginFile, kPythonPluginEntry, "Python library", true);
}

namespace {

// KEY=VALUE,KEY=VALUE... (a key a Python identifier, a value anything but a comma).
PythonOptions parse_options(const std::string& text, const std::string& name) {
  PythonOptions out;
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t end = std::min(text.find(',', at), text.size());
    const std::string item = text.substr(at, end - at);
    const std::size_t eq = item.find('=');
    const std::string key = item.substr(0, eq);
    const bool identifier = !key.empty() && !std::isdigit(static_cast<unsigned char>(key[0])) &&
                            std::all_of(key.begin(), key.end(), [](unsigned char c) { return std::isalnum(c) || c == '_'; });
    if (eq == std::string::npos || !identifier) {
      throw std::invalid_argument("predictor '" + name + "': option '" + item + "' is not KEY=VALUE (py:FILE.py:CLASS:KEY=VALUE,...)");
    }
    out.emplace_back(key, item.substr(eq + 1));
    at = end + 1;
  }
  return out;
}

}  // namespace

std::optional<PythonPredictorName> python_predictor_name(const std::string& name) {
  if (name.rfind("py:", 0) != 0) return std::nullopt;
  const std::string usage = "predictor '" + name + "': a Python predictor is named py:FILE.py:CLASS or py:FILE.py:CLASS:KEY=VALUE,...";
  const std::size_t file_end = name.find(".py:", 3);
  if (file_end == std::string::npos) throw std::invalid_argument(usage);
  PythonPredictorName out;
  out.file = name.substr(3, file_end + 3 - 3);
  const std::string rest = name.substr(file_end + 4);
  const std::size_t colon = rest.find(':');
  out.class_name = rest.substr(0, colon);
  if (out.file == ".py" || out.class_name.empty()) throw std::invalid_argument(usage);
  if (colon != std::string::npos) out.options = parse_options(rest.substr(colon + 1), name);
  return out;
}

std::string PythonPredictorName::spec() const {
  std::string s = "py:" + file + ":" + class_name;
  for (std::size_t i = 0; i < options.size(); ++i) s += (i == 0 ? ":" : ",") + options[i].first + "=" + options[i].second;
  return s;
}

}  // namespace intentloop
