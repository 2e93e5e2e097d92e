#include "sim/cli/command_table.hpp"

#include <cstdio>
#include <exception>
#include <stdexcept>
#include <string>

namespace intentloop::cli {

std::string describe(std::string_view name) {
  for (const CommandInfo& c : kCommands) {
    if (c.name == name) return std::string(c.description);
  }
  throw std::logic_error("command '" + std::string(name) + "' is missing from sim/cli/command_table.hpp");
}

int run_app(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "intentloop: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace intentloop::cli
