#include "tests/support/nets.hpp"

#include <unistd.h>

#include <fstream>
#include <iterator>
#include <stdexcept>
#include <random>

#include "bridge/sumo/process.hpp"

namespace intentloop::test {

ScratchDir::ScratchDir(const std::string& name) {
  std::random_device rd;
  path_ = std::filesystem::temp_directory_path() /
          ("intentloop-" + name + "-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
  std::filesystem::create_directories(path_);
}

ScratchDir::~ScratchDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

std::filesystem::path netgenerate(const std::filesystem::path& dir, const std::string& name,
                                  const std::vector<std::string>& args) {
  const auto out = dir / (name + ".net.xml");
  std::vector<std::string> argv = {"netgenerate"};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.insert(argv.end(), {"--output-file", out.string()});
  run_process(argv);
  return out;
}

std::filesystem::path netconvert(const std::filesystem::path& dir, const std::string& name,
                                 const std::vector<std::string>& args) {
  const auto out = dir / (name + ".net.xml");
  std::vector<std::string> argv = {"netconvert"};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.insert(argv.end(), {"--output-file", out.string()});
  run_process(argv);
  return out;
}

nlohmann::json net_facts(const std::filesystem::path& net) {
  const auto script = std::filesystem::path(INTENTLOOP_SOURCE_DIR) / "tests/tools/net_facts.py";
  const ProcessResult r = run_process({system_python(), script.string(), net.string()});
  return nlohmann::json::parse(r.stdout_text);
}

std::filesystem::path write_text(const std::filesystem::path& dir, const std::string& name, const std::string& text) {
  const auto path = dir / name;
  std::ofstream(path) << text;
  return path;
}

std::string read_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path.string());  // two missing files must not compare equal
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::filesystem::path plain_road_scenario(const std::filesystem::path& dir, const std::string& nodes_xml,
                                          const std::string& edges_xml, const std::string& routes_xml, int duration_s,
                                          const std::string& network_keys) {
  const auto nodes = write_text(dir, "n.nod.xml", nodes_xml), edges = write_text(dir, "e.edg.xml", edges_xml);
  netconvert(dir, "road", {"--node-files", nodes.string(), "--edge-files", edges.string()});
  write_text(dir, "car.rou.xml", routes_xml);
  return write_text(dir, "s.yaml", "network: {file: road.net.xml" + network_keys + "}\ndemand:\n  vehicle: {routes: [car.rou.xml]}\nduration: " +
                                       std::to_string(duration_s) + "\nwarmup: 0\n");
}

std::filesystem::path shipped_net(const std::string& relative) { return sumo_home() / relative; }

}  // namespace intentloop::test
