// libFuzzer harness: the dataset reader (bridge/data/dataset.cpp) on arbitrary
// bytes written to a file, as a damaged or foreign .h5 would come. It must be
// refused with an exception naming the file, never crash. Seed corpus: small
// recordings (tests/fuzz/README.md).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "bridge/data/dataset.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("intentloop-fuzz-dataset-" + std::to_string(::getpid()) + ".h5");
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const intentloop::Dataset d = intentloop::read_dataset(file);
    (void)d.samples.size();
  } catch (const std::exception&) {
    // Refused, with a message.
  }
  return 0;
}
