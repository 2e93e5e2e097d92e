#pragma once
// Python predictors (`--predictor py:FILE.py:CLASS`) run in an embedded
// interpreter that lives in its own shared library, libintentloop_python.so,
// loaded the first time a command names one: as with the model's torch half
// (predictor/model/mtr_plugin.hpp), no other command pays for libpython.

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "predictor/predictor.hpp"

namespace intentloop {

/// Bumped whenever a member changes: a stale library is refused by name.
inline constexpr int kPythonPluginAbi = 2;
inline constexpr const char* kPythonPluginFile = "libintentloop_python.so";
inline constexpr const char* kPythonPluginEntry = "intentloop_python_plugin";

/// Keyword arguments for a Python predictor's constructor, in the order given.
using PythonOptions = std::vector<std::pair<std::string, std::string>>;

struct PythonPluginApi {
  int abi = kPythonPluginAbi;
  /// Imports `file`, constructs `class_name` with `options` as keyword
  /// arguments (strings), and wraps it. Throws std::runtime_error naming the
  /// file and class for any Python error.
  std::unique_ptr<Predictor> (*make)(const std::string& file, const std::string& class_name, const PythonOptions& options) = nullptr;
};

/// The table of the loaded library; loads it on first use. Throws
/// std::runtime_error naming the library's path and the loader's reason.
const PythonPluginApi& python_plugin();

/// A predictor name of the form py:FILE.py:CLASS or
/// py:FILE.py:CLASS:KEY=VALUE,KEY=VALUE..., split; std::nullopt for any other
/// name. Throws std::invalid_argument for a py: name without a file ending in
/// .py and a class, or with an option that is not KEY=VALUE.
struct PythonPredictorName {
  std::string file, class_name;
  PythonOptions options;
  /// The name again, with `file` as given (sweeps make it absolute).
  std::string spec() const;
};
std::optional<PythonPredictorName> python_predictor_name(const std::string& name);

}  // namespace intentloop

extern "C" const intentloop::PythonPluginApi* intentloop_python_plugin();
