#include "tests/support/slurm.hpp"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "bridge/sumo/process.hpp"

namespace intentloop::test {
namespace {

std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string config(const std::filesystem::path& b, int port) {
  const std::string d = b.string();
  std::ostringstream c;
  c << "ClusterName=intentloop-test\nSlurmctldHost=localhost\nSlurmUser=root\nSlurmdUser=root\n"
    << "SlurmctldPort=" << port << "\nSlurmdPort=" << port + 1 << "\n"
    << "AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket=" << d << "/munge/munge.socket.2\n"
    << "StateSaveLocation=" << d << "/state\nSlurmdSpoolDir=" << d << "/spool\n"
    << "SlurmctldPidFile=" << d << "/run/slurmctld.pid\nSlurmdPidFile=" << d << "/run/slurmd.pid\n"
    << "SlurmctldLogFile=" << d << "/log/slurmctld.log\nSlurmdLogFile=" << d << "/log/slurmd.log\n"
    << "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\n"
    << "SchedulerType=sched/backfill\nSchedulerParameters=bf_interval=1,sched_min_interval=0,batch_sched_delay=0\n"
    << "MpiDefault=none\nJobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n"
    << "JobCompType=jobcomp/none\nReturnToService=2\nMailProg=/bin/true\n"
    << "NodeName=localhost CPUs=2 RealMemory=1000 State=UNKNOWN\n"
    << "PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n";
  return c.str();
}

void stop_pid_file(const std::filesystem::path& file) {
  const std::string text = read_all(file);
  if (text.empty()) return;
  const pid_t pid = static_cast<pid_t>(std::atol(text.c_str()));
  if (pid <= 1) return;
  ::kill(pid, SIGTERM);
  for (int i = 0; i < 250 && ::kill(pid, 0) == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  if (::kill(pid, 0) == 0) ::kill(pid, SIGKILL);
}

}  // namespace

bool slurm_installed() {
  for (const char* tool : {"/usr/sbin/slurmctld", "/usr/sbin/slurmd", "/usr/sbin/munged", "/usr/bin/sbatch"}) {
    if (!std::filesystem::exists(tool)) return false;
  }
  return true;
}

SlurmCluster::SlurmCluster(const std::filesystem::path& dir, int port) : dir_(dir) {
  for (const char* sub : {"munge", "state", "spool", "run", "log", "etc"}) std::filesystem::create_directories(dir_ / sub);
  ::chmod((dir_ / "munge").c_str(), 0711);  // munged insists on o+x
  std::ofstream(dir_ / "etc/slurm.conf") << config(dir_, port);
  ::setenv("SLURM_CONF", (dir_ / "etc/slurm.conf").c_str(), 1);
  const std::string m = (dir_ / "munge").string();
  run_process({"mungekey", "-c", "-k", m + "/munge.key"});
  run_process({"munged", "-S", m + "/munge.socket.2", "--key-file=" + m + "/munge.key", "--pid-file=" + m + "/munged.pid",
               "--log-file=" + m + "/munged.log", "--seed-file=" + m + "/munged.seed"});
  run_process({"slurmctld"});
  run_process({"slurmd", "-N", "localhost"});
  for (int i = 0; i < 300; ++i) {
    const ProcessResult r = run_process({"sinfo", "-h", "-o", "%t"}, {.check = false});
    if (r.exit_code == 0 && r.stdout_text.find("idle") != std::string::npos) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const std::string logs = read_all(dir_ / "log/slurmctld.log") + read_all(dir_ / "log/slurmd.log");
  stop();
  throw std::runtime_error("the test's Slurm cluster did not become idle within 15 s:\n" + logs);
}

SlurmCluster::~SlurmCluster() { stop(); }

void SlurmCluster::stop() {
  stop_pid_file(dir_ / "run/slurmd.pid");
  stop_pid_file(dir_ / "run/slurmctld.pid");
  stop_pid_file(dir_ / "munge/munged.pid");
}

}  // namespace intentloop::test
