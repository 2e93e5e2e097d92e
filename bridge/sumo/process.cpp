#include "bridge/sumo/process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <poll.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdlib>
#include <cstring>

extern char** environ;

namespace intentloop {
namespace {

std::string command_line(const std::vector<std::string>& argv) {
  std::string out;
  for (const auto& a : argv) {
    if (!out.empty()) out += ' ';
    out += a.find(' ') == std::string::npos ? a : "'" + a + "'";
  }
  return out;
}

// Closes a pipe end once; safe to call repeatedly.
void close_fd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

}  // namespace

ProcessResult run_process(const std::vector<std::string>& argv, const ProcessOptions& options) {
  if (argv.empty()) throw ProcessError("run_process: empty command");
  int out_pipe[2] = {-1, -1};
  int err_pipe[2] = {-1, -1};
  if (::pipe2(out_pipe, O_CLOEXEC) != 0 || ::pipe2(err_pipe, O_CLOEXEC) != 0) {
    throw ProcessError("cannot create pipes for '" + argv[0] + "': " + std::strerror(errno));
  }

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, err_pipe[1], STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  if (!options.working_directory.empty()) {
    posix_spawn_file_actions_addchdir_np(&actions, options.working_directory.c_str());
  }

  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);

  std::vector<std::string> env_storage;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry(*e);
    const std::string key = entry.substr(0, entry.find('='));
    if (!options.environment.contains(key)) env_storage.push_back(entry);
  }
  for (const auto& [k, v] : options.environment) env_storage.push_back(k + "=" + v);
  std::vector<char*> env;
  for (auto& e : env_storage) env.push_back(e.data());
  env.push_back(nullptr);

  pid_t pid = -1;
  const int spawn_error = ::posix_spawnp(&pid, argv[0].c_str(), &actions, nullptr, args.data(), env.data());
  posix_spawn_file_actions_destroy(&actions);
  close_fd(out_pipe[1]);
  close_fd(err_pipe[1]);
  if (spawn_error != 0) {
    close_fd(out_pipe[0]);
    close_fd(err_pipe[0]);
    throw ProcessError("cannot start '" + argv[0] + "': " + std::strerror(spawn_error));
  }

  ProcessResult result;
  std::array<pollfd, 2> fds = {pollfd{out_pipe[0], POLLIN, 0}, pollfd{err_pipe[0], POLLIN, 0}};
  std::string* sinks[2] = {&result.stdout_text, &result.stderr_text};
  char buffer[65536];
  int open_fds = 2;
  while (open_fds > 0) {
    if (::poll(fds.data(), fds.size(), -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (std::size_t i = 0; i < fds.size(); ++i) {
      if (fds[i].fd < 0 || fds[i].revents == 0) continue;
      const ssize_t n = ::read(fds[i].fd, buffer, sizeof buffer);
      if (n > 0) {
        sinks[i]->append(buffer, static_cast<std::size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[i].fd);
        fds[i].fd = -1;
        --open_fds;
      }
    }
  }
  for (auto& f : fds) close_fd(f.fd);

  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  if (options.check && result.exit_code != 0) {
    std::string err = result.stderr_text;
    if (err.size() > 4000) err = "…" + err.substr(err.size() - 4000);
    throw ProcessError("'" + command_line(argv) + "' failed with exit code " + std::to_string(result.exit_code) +
                       (err.empty() ? std::string() : ":\n" + err));
  }
  return result;
}

BackgroundProcess::BackgroundProcess(const std::vector<std::string>& argv, const std::filesystem::path& stdout_file,
                                     const std::filesystem::path& stderr_file) {
  if (argv.empty()) throw ProcessError("BackgroundProcess: empty command");
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const int out = ::open(stdout_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const int err = ::open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (out < 0 || err < 0) {
    if (out >= 0) ::close(out);
    if (err >= 0) ::close(err);
    throw ProcessError("cannot open the output files of '" + argv[0] + "' in " + stdout_file.parent_path().string());
  }
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid == 0) {
    // In the child: only async-signal-safe calls until exec.
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);  // the parent died before prctl took hold
    ::dup2(out, STDOUT_FILENO);
    ::dup2(err, STDERR_FILENO);
    const int null = ::open("/dev/null", O_RDONLY);
    if (null >= 0) ::dup2(null, STDIN_FILENO);
    ::execvp(args[0], args.data());
    ::_exit(127);
  }
  ::close(out);
  ::close(err);
  if (pid < 0) throw ProcessError("cannot start '" + argv[0] + "': " + std::strerror(errno));
  pid_ = pid;
}

BackgroundProcess::~BackgroundProcess() {
  if (!exit_code_) stop(0.0);
}

std::optional<int> BackgroundProcess::poll() {
  if (exit_code_) return exit_code_;
  int status = 0;
  const pid_t r = ::waitpid(static_cast<pid_t>(pid_), &status, WNOHANG);
  if (r == static_cast<pid_t>(pid_)) exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return exit_code_;
}

int BackgroundProcess::wait() {
  if (exit_code_) return *exit_code_;
  int status = 0;
  while (::waitpid(static_cast<pid_t>(pid_), &status, 0) < 0 && errno == EINTR) {
  }
  exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return *exit_code_;
}

int BackgroundProcess::stop(double grace_s) {
  if (poll()) return *exit_code_;
  ::kill(static_cast<pid_t>(pid_), SIGTERM);
  for (double waited_s = 0.0; waited_s < grace_s; waited_s += 0.02) {
    if (poll()) return *exit_code_;
    ::usleep(20000);
  }
  ::kill(static_cast<pid_t>(pid_), SIGKILL);
  return wait();
}

std::filesystem::path sumo_home() {
  const char* env = std::getenv("SUMO_HOME");
  return env != nullptr && *env != '\0' ? std::filesystem::path(env) : std::filesystem::path("/usr/share/sumo");
}

std::string system_python() {
  // Debian's python3-* packages install for /usr/bin/python3; a python3 earlier on
  // PATH (pyenv and the like) would not see them.
  return std::filesystem::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3";
}

namespace {

// Writes all of `bytes`, retrying short writes; false once the pipe is gone.
bool write_all(int fd, const std::string& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

std::string read_all(int fd) {
  std::string out;
  std::array<char, 1 << 16> buffer{};
  for (;;) {
    const ssize_t n = ::read(fd, buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    out.append(buffer.data(), static_cast<std::size_t>(n));
  }
  return out;
}

}  // namespace

std::string run_in_fork(const std::function<std::string()>& work, const std::string& what) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw ProcessError(what + ": cannot make a pipe: " + std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) {
    const int err = errno;
    ::close(fds[0]);
    ::close(fds[1]);
    throw ProcessError(what + ": cannot fork: " + std::strerror(err));
  }
  if (pid == 0) {
    ::close(fds[0]);
    // One status byte, then the result or the error's message.
    int code = 0;
    std::string reply;
    try {
      reply = "r" + work();
    } catch (const std::exception& e) {
      reply = std::string("e") + e.what();
      code = 1;
    } catch (...) {
      reply = "eunknown exception";
      code = 1;
    }
    ::_exit(write_all(fds[1], reply) ? code : 2);
  }
  ::close(fds[1]);
  const std::string reply = read_all(fds[0]);
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(status)) throw ProcessError(what + ": the forked process died of signal " + std::to_string(WTERMSIG(status)));
  if (!reply.empty() && reply[0] == 'e') throw ProcessError(what + ": " + reply.substr(1));
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || reply.empty()) {
    throw ProcessError(what + ": the forked process exited with status " + std::to_string(WEXITSTATUS(status)));
  }
  return reply.substr(1);
}

}  // namespace intentloop
