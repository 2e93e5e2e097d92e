// DDS Security keeps other hosts out (issue 34). Two network namespaces of the
// test's own, joined by a veth pair, stand for two hosts: the predictor node
// runs in one, a probe participant (tests/support/dds_probe.cpp) in the other.
// Needs root (ip netns); skipped, saying so, without it. The "insecure shows
// the opposite" half is the external-interface test: there a node run with
// --dds-insecure answers a probe without certificates. (On the loopback
// configuration Cyclone sends from lo, so an insecure node's replies do not
// reach the other host either; its sockets still take the other host's packets.)

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <fstream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "bridge/dds/security.hpp"
#include "bridge/sumo/process.hpp"
#include "tests/support/dds.hpp"
#include "tests/support/nets.hpp"

namespace intentloop {
namespace {

using namespace std::chrono_literals;

// Two namespaces and a veth pair between them, removed however the test ends.
class TwoHosts {
 public:
  TwoHosts() : tag_(std::to_string(::getpid() % 100000)) {
    subnet_ = "10.77." + std::to_string(::getpid() % 250) + ".";
    try {
      ip({"netns", "add", node_ns()});
      ip({"netns", "add", probe_ns()});
      ip({"link", "add", node_interface(), "netns", node_ns(), "type", "veth", "peer", "name", probe_interface(), "netns", probe_ns()});
      ip({"-n", node_ns(), "addr", "add", node_address() + "/24", "dev", node_interface()});
      ip({"-n", probe_ns(), "addr", "add", probe_address() + "/24", "dev", probe_interface()});
      for (const auto& [ns, dev] : {std::pair{node_ns(), node_interface()}, std::pair{probe_ns(), probe_interface()}}) {
        ip({"-n", ns, "link", "set", dev, "up"});
        ip({"-n", ns, "link", "set", "lo", "up"});
      }
    } catch (...) {
      remove();  // what was made before the failure
      throw;
    }
  }
  ~TwoHosts() { remove(); }
  TwoHosts(const TwoHosts&) = delete;
  TwoHosts& operator=(const TwoHosts&) = delete;

  std::string node_ns() const { return "il-node-" + tag_; }
  std::string probe_ns() const { return "il-probe-" + tag_; }
  std::string node_interface() const { return "ilA" + tag_; }
  std::string probe_interface() const { return "ilB" + tag_; }
  std::string node_address() const { return subnet_ + "1"; }
  std::string probe_address() const { return subnet_ + "2"; }

  void remove() const {
    run_process({"ip", "netns", "del", node_ns()}, {.check = false});  // the veth pair goes with it
    run_process({"ip", "netns", "del", probe_ns()}, {.check = false});
  }

  /// `argv` run in namespace `ns`.
  static std::vector<std::string> in(const std::string& ns, std::vector<std::string> argv) {
    argv.insert(argv.begin(), {"ip", "netns", "exec", ns});
    return argv;
  }

 private:
  static void ip(std::vector<std::string> args) {
    args.insert(args.begin(), "ip");
    run_process(args);
  }
  std::string tag_, subnet_;
};

// Cyclone on `interface` only, unicast to `peer`: how a host reaches another.
std::string external_config(const std::string& interface, const std::string& peer) {
  return "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"" + interface +
         "\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
         "<Peers><Peer Address=\"" + peer + "\"/></Peers></Discovery></Domain></CycloneDDS>";
}

class DdsIsolation : public ::testing::Test {
 protected:
  void SetUp() override {
    if (::geteuid() != 0) GTEST_SKIP() << "needs root for ip netns";
    const ProcessResult probe = run_process({"ip", "netns", "list"}, {.check = false});
    if (probe.exit_code != 0) GTEST_SKIP() << "ip netns does not work here: " << probe.stderr_text;
    try {
      hosts_.emplace();
    } catch (const ProcessError& e) {  // e.g. a container without CAP_NET_ADMIN
      GTEST_SKIP() << "cannot make network namespaces here: " << e.what();
    }
    net_ = test::netgenerate(dir.path(), "g", {"--grid", "--grid.number", "2", "-L", "1"});
    node_config_ = test::write_text(dir.path(), "node.xml", external_config(hosts_->node_interface(), hosts_->probe_address()));
    probe_config_ = test::write_text(dir.path(), "probe.xml", external_config(hosts_->probe_interface(), hosts_->node_address()));
    security_ = dds::ensure_security_files(dds::default_security_dir()).dir;
  }

  test::ChildProcess start_node(const std::vector<std::string>& node_options) {
    std::vector<std::string> node = {INTENTLOOP_CLI, "predictor", "serve", "--predictor", "cv", "--domain", domain()};
    node.insert(node.end(), node_options.begin(), node_options.end());
    return test::ChildProcess(TwoHosts::in(hosts_->node_ns(), node), (dir / "node.log").string());
  }
  // The probe in the other namespace: "discovered=0|1 answered=0|1".
  std::string run_probe(const std::vector<std::string>& probe_options) {
    std::vector<std::string> argv = {DDS_PROBE, "--domain", domain(), "--config", probe_config_.string(), "--net", net_.string(),
                                     "--seconds", "6"};
    argv.insert(argv.end(), probe_options.begin(), probe_options.end());
    const ProcessResult r = run_process(TwoHosts::in(hosts_->probe_ns(), argv), {.check = false});
    EXPECT_EQ(r.exit_code, 0) << r.stderr_text;
    return r.stdout_text.substr(0, r.stdout_text.find('\n'));
  }
  // The node with `node_options`, then the probe with `probe_options`.
  std::string probe(const std::vector<std::string>& node_options, const std::vector<std::string>& probe_options) {
    test::ChildProcess served = start_node(node_options);
    const std::string seen = run_probe(probe_options);
    served.signal(SIGTERM);
    served.wait(10.0);
    return seen;
  }
  std::string domain() const { return std::to_string(test::dds_test_domain()); }

  test::ScratchDir dir{"dds-isolation"};
  std::optional<TwoHosts> hosts_;
  std::filesystem::path net_, node_config_, probe_config_, security_;
};

TEST_F(DdsIsolation, TheDefaultNodeListensOnEveryAddressAndStillAHostWithoutTheCertificatesGetsNothing) {
  // The node as a user starts it: loopback configuration, DDS Security on.
  test::ChildProcess served = start_node({});
  std::this_thread::sleep_for(2s);  // its sockets are open
  // Interface selection is not isolation: Cyclone binds its receive sockets to
  // 0.0.0.0, so datagrams from the other host reach the node.
  bool wildcard = false;
  for (const test::SocketAddress& a : test::own_inet_sockets(served.pid())) wildcard |= a.wildcard();
  EXPECT_TRUE(wildcard) << "a receive socket on 0.0.0.0";
  EXPECT_EQ(run_probe({"--insecure"}), "discovered=0 answered=0") << "default node, probe without certificates";
  served.signal(SIGTERM);
  EXPECT_EQ(served.wait(10.0), 0) << test::read_bytes(dir / "node.log");
}

TEST_F(DdsIsolation, OnAnExternalInterfaceTheCertificatesLetTheOtherHostInAndNothingElseDoes) {
  const std::vector<std::string> external = {"--dds-config", node_config_.string()};
  EXPECT_EQ(probe(external, {"--security", security_.string()}), "discovered=1 answered=1") << "probe with the bridge's certificate";
  EXPECT_EQ(probe(external, {"--insecure"}), "discovered=0 answered=0") << "probe without certificates";
  std::vector<std::string> open = external;
  open.push_back("--dds-insecure");
  EXPECT_EQ(probe(open, {"--insecure"}), "discovered=1 answered=1") << "node with --dds-insecure, probe without certificates";
}

}  // namespace
}  // namespace intentloop
