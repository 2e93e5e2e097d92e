#include "tests/support/dds.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <stdexcept>
#include <thread>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

extern char** environ;  // POSIX: the process environment, for posix_spawn

namespace intentloop::test {

// Every participant and CLI this test process starts keeps DDS Security's
// files in the build folder (unless the caller chose a folder already).
const bool kSecurityDirSet = [] { return ::setenv("INTENTLOOP_DDS_SECURITY_DIR", INTENTLOOP_TEST_SECURITY_DIR, 0) == 0; }();

// Four ids per test process (tests add 0 to 3), 50 groups: two processes
// running at once collide only when their pids differ by a multiple of 50.
std::uint32_t dds_test_domain() { return 1 + 4 * (static_cast<std::uint32_t>(::getpid()) % 50); }

namespace {

std::set<std::string> socket_inodes(pid_t pid) {
  std::set<std::string> inodes;
  std::error_code ec;
  for (const auto& fd : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/fd", ec)) {
    const std::string target = std::filesystem::read_symlink(fd.path(), ec).string();
    if (target.rfind("socket:[", 0) == 0) inodes.insert(target.substr(8, target.size() - 9));
  }
  return inodes;
}

// "0100007F:1CF2" (IPv4, little-endian hex) or 32 hex digits (IPv6).
SocketAddress decode(const std::string& protocol, const std::string& local) {
  const std::string host = local.substr(0, local.find(':'));
  const int port = std::stoi(local.substr(local.find(':') + 1), nullptr, 16);
  SocketAddress a;
  if (host.size() == 8) {
    const unsigned long v = std::stoul(host, nullptr, 16);
    std::ostringstream s;
    s << (v & 0xff) << '.' << ((v >> 8) & 0xff) << '.' << ((v >> 16) & 0xff) << '.' << ((v >> 24) & 0xff);
    a.is_loopback = (v & 0xff) == 127;
    a.is_wildcard = v == 0;
    a.text = protocol + " " + s.str() + ":" + std::to_string(port);
  } else {
    a.is_loopback = host == "00000000000000000000000001000000";
    a.is_wildcard = host == std::string(32, '0');
    a.text = protocol + " [" + host + "]:" + std::to_string(port);
  }
  return a;
}

}  // namespace

std::vector<SocketAddress> own_inet_sockets(pid_t pid) {
  const std::set<std::string> inodes = socket_inodes(pid);
  std::vector<SocketAddress> out;
  for (const char* protocol : {"udp", "udp6", "tcp", "tcp6"}) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/net/" + protocol);
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) {
      std::istringstream fields(line);
      std::string slot, local, remote, state, queues, timer, retransmits, uid, timeout, inode;
      fields >> slot >> local >> remote >> state >> queues >> timer >> retransmits >> uid >> timeout >> inode;
      if (inodes.contains(inode)) out.push_back(decode(protocol, local));
    }
  }
  return out;
}

ChildProcess::ChildProcess(const std::vector<std::string>& argv, const std::string& stderr_file) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 2, stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const int rc = posix_spawnp(&pid_, args[0], &actions, nullptr, args.data(), environ);  // looked up in PATH
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("cannot start " + argv[0]);
}

ChildProcess::~ChildProcess() {
  if (running()) {
    ::kill(pid_, SIGKILL);
    wait(5.0);
  }
}

void ChildProcess::signal(int sig) const { ::kill(pid_, sig); }

bool ChildProcess::running() { return wait(0.0) < 0; }

int ChildProcess::wait(double timeout_s) {
  if (status_ >= 0) return status_;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  for (;;) {
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return status_;
    }
    if (std::chrono::steady_clock::now() >= deadline) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace intentloop::test
