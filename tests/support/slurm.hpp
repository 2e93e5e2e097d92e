#pragma once
// A real one-node Slurm cluster on localhost for the length of a test
// (shared/reference/slurm-single-node.md): munged, slurmctld and slurmd with
// all their state in one scratch folder, stopped by the destructor.

#include <filesystem>
#include <string>

namespace intentloop::test {

class SlurmCluster {
 public:
  /// Starts the daemons with ports `port` and `port + 1`; waits until the node
  /// is idle. Sets SLURM_CONF in this process's environment (children inherit
  /// it). Throws std::runtime_error with the daemons' logs when it cannot start.
  SlurmCluster(const std::filesystem::path& dir, int port);
  ~SlurmCluster();
  SlurmCluster(const SlurmCluster&) = delete;
  SlurmCluster& operator=(const SlurmCluster&) = delete;

 private:
  void stop();
  std::filesystem::path dir_;
};

/// Whether the Slurm and munge daemons are installed (scripts/install-deps.sh installs them).
bool slurm_installed();

}  // namespace intentloop::test
