// intentloop, the front: what a user types first. It prints the overview and
// the version and runs `map info` itself; every other command it hands, with
// the same arguments, to the core (libexec/intentloop-core, main.cpp), which
// links SUMO, DDS, HDF5 and cairo. The front links none of them, so it starts
// in a few milliseconds where the core needs a few hundred.

#include <CLI/CLI.hpp>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <string_view>

#include "sim/cli/command_table.hpp"
#include "sim/cli/commands.hpp"

namespace {

/// Where the core is, relative to this executable (the build tree's layout).
constexpr const char* kCorePath = "libexec/intentloop-core";

bool runs_here(int argc, char** argv) {
  if (argc < 2) return true;
  const std::string_view first = argv[1];
  if (first == "-h" || first == "--help" || first == "--version") return true;
  return argc >= 3 && first == "map" && std::string_view(argv[2]) == "info";
}

int exec_core(char** argv) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::filesystem::path core = (ec ? std::filesystem::path(argv[0]).parent_path() : self.parent_path()) / kCorePath;
  execv(core.c_str(), argv);
  std::fprintf(stderr, "intentloop: error: cannot run %s (%s); build it with scripts/build.sh\n", core.c_str(), std::strerror(errno));
  return 127;
}

}  // namespace

int main(int argc, char** argv) {
  if (!runs_here(argc, argv)) return exec_core(argv);
  CLI::App app{intentloop::cli::kAppDescription};
  app.require_subcommand(1);
  app.set_version_flag("--version", intentloop::cli::kVersion);
  for (const auto& c : intentloop::cli::kCommands) {
    CLI::App* sub = app.add_subcommand(std::string(c.name), std::string(c.description));
    if (c.name == "map") {
      sub->require_subcommand(1);
      intentloop::cli::add_map_info_command(sub);
    }
  }
  return intentloop::cli::run_app(app, argc, argv);
}
