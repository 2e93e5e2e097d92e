#pragma once
// Runs external tools (netgenerate, netconvert, randomTrips, sumo) without a shell.

#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace intentloop {

struct ProcessResult {
  int exit_code = 0;  ///< Exit status, or 128 + signal number if the child was killed.
  std::string stdout_text;
  std::string stderr_text;
};

/// A tool that could not be started or that failed. The message has the command
/// line and the tool's stderr.
class ProcessError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ProcessOptions {
  std::filesystem::path working_directory;        ///< Empty: inherit.
  std::map<std::string, std::string> environment;  ///< Added to (or overriding) the inherited environment.
  bool check = true;                              ///< Throw ProcessError on a non-zero exit.
};

/// Runs argv[0] (looked up in PATH) with the given arguments and waits for it.
ProcessResult run_process(const std::vector<std::string>& argv, const ProcessOptions& options = {});

/// SUMO_HOME from the environment, or the Debian location.
std::filesystem::path sumo_home();

/// The interpreter that sees Debian's python3 packages (numpy, sumolib's needs).
std::string system_python();

}  // namespace intentloop
