// libFuzzer harness: the scenario YAML loader (sim/scenario/scenario.cpp) on
// arbitrary bytes, written to a file as a user's scenario would be. A bad
// scenario must be rejected with an exception naming the file, never crash.
// Seed corpus: scenarios/**/*.yaml.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "sim/scenario/scenario.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("intentloop-fuzz-scenario-" + std::to_string(::getpid()) + ".yaml");
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const intentloop::Scenario s = intentloop::load_scenario(file);
    (void)s.name;
  } catch (const std::exception&) {
    // Rejected, with a message.
  }
  return 0;
}
