// libFuzzer harness: the SUMO .net.xml reader (bridge/sumo/sumo_net.cpp) on
// arbitrary bytes. A bad net must be rejected with an exception, never crash,
// leak or trip a sanitizer. Seed corpus: the shipped nets (tests/fuzz/README.md).
#include <cstddef>
#include <cstdint>
#include <exception>
#include <string>

#include "bridge/sumo/sumo_net.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const intentloop::SumoNet net = intentloop::parse_sumo_net(std::string(reinterpret_cast<const char*>(data), size), "fuzz.net.xml");
    (void)net.graph.counts();
  } catch (const std::exception&) {
    // Rejected, with a message: what bad input should get.
  }
  return 0;
}
