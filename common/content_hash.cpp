#include "common/content_hash.hpp"
#include "common/read_file.hpp"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>

namespace intentloop {

void ContentHasher::add_file(const std::filesystem::path& path) { add(read_file_bytes(path)); }

std::string ContentHasher::hex() const {
  std::ostringstream out;
  out << std::hex << std::setw(16) << std::setfill('0') << state_;
  return out.str();
}

}  // namespace intentloop
