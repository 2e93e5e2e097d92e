#include "common/atomic_file.hpp"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>

namespace intentloop {

std::filesystem::path temporary_sibling(const std::filesystem::path& destination) {
  static std::atomic<unsigned> counter{0};
  const std::string suffix = ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  std::filesystem::path tmp = destination;
  tmp += suffix;
  return tmp;
}

void write_atomically(const std::filesystem::path& destination,
                      const std::function<void(const std::filesystem::path&)>& write) {
  if (destination.has_parent_path()) std::filesystem::create_directories(destination.parent_path());
  const std::filesystem::path tmp = temporary_sibling(destination);
  try {
    write(tmp);
    std::filesystem::rename(tmp, destination);
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw;
  }
}

void write_file_atomically(const std::filesystem::path& destination, std::string_view contents) {
  write_atomically(destination, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(destination.string() + ": cannot write: " + std::strerror(errno));
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) throw std::runtime_error(destination.string() + ": write failed: " + std::strerror(errno));
  });
}

}  // namespace intentloop
