#pragma once
// Runs external tools (netgenerate, netconvert, randomTrips, sumo) without a shell.

#include <filesystem>
#include <functional>
#include <map>
#include <optional>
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

/// A child process that runs while its owner does something else: its stdout
/// and stderr go to files, and it dies with its owner (PR_SET_PDEATHSIG), so a
/// killed parent leaves no orphans behind. The destructor kills and reaps it.
class BackgroundProcess {
 public:
  /// Starts argv[0] (looked up in PATH). Throws ProcessError if it cannot start.
  BackgroundProcess(const std::vector<std::string>& argv, const std::filesystem::path& stdout_file,
                    const std::filesystem::path& stderr_file);
  ~BackgroundProcess();
  BackgroundProcess(const BackgroundProcess&) = delete;
  BackgroundProcess& operator=(const BackgroundProcess&) = delete;

  long pid() const { return pid_; }
  /// The exit code once it has exited (128 + signal if killed); nullopt while it runs.
  std::optional<int> poll();
  /// Waits for it to exit.
  int wait();
  /// SIGTERM, then SIGKILL after `grace_s`; returns the exit code.
  int stop(double grace_s = 1.0);

 private:
  long pid_ = -1;
  std::optional<int> exit_code_;
};

/// Runs `work` in a fork of this process and returns the bytes it returned:
/// the child sees this process's memory as it is now (an in-process simulation
/// included) and changes none of it. The child runs only `work` and leaves
/// with _exit, so no destructor or atexit handler of the parent's runs twice.
/// Throws ProcessError naming `what` when the child throws (with its
/// message), exits otherwise or dies by a signal.
std::string run_in_fork(const std::function<std::string()>& work, const std::string& what);

/// SUMO_HOME from the environment, or the Debian location.
std::filesystem::path sumo_home();

/// The interpreter that sees Debian's python3 packages (numpy, sumolib's needs).
std::string system_python();

}  // namespace intentloop
