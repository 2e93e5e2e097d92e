#pragma once
// Test helpers for DDS: a domain id of this test process's own, and the
// internet sockets a process holds, with their local addresses.

#include <sys/types.h>

#include <cstdint>
#include <string>
#include <vector>

namespace intentloop::test {

/// A DDS domain id no other test process running at the same time uses
/// (derived from the pid), so parallel ctest runs do not see each other; the
/// three ids after it are the process's too.
std::uint32_t dds_test_domain();

struct SocketAddress {
  std::string text;       ///< "udp 127.0.0.1:7410", for messages.
  bool is_loopback = false;  ///< 127.0.0.0/8 or ::1.
  bool is_wildcard = false;  ///< 0.0.0.0 or ::, bound to no address.
  bool loopback() const { return is_loopback; }
  bool wildcard() const { return is_wildcard; }
};

/// The local addresses of the TCP and UDP sockets `pid` holds (/proc/PID/fd
/// and /proc/PID/net).
std::vector<SocketAddress> own_inet_sockets(pid_t pid);

/// A child process running in the background, its stderr in a file; killed
/// with SIGKILL if still running when the object dies.
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, const std::string& stderr_file);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  pid_t pid() const { return pid_; }
  void signal(int sig) const;
  /// The exit code (128 + signal if killed), or -1 if still running after `timeout_s`.
  int wait(double timeout_s);
  bool running();

 private:
  pid_t pid_ = -1;
  int status_ = -1;
};

}  // namespace intentloop::test
