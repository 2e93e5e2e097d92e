#pragma once
// Reading a whole file, with errors that name it.

#include <filesystem>
#include <string>

namespace intentloop {

/// Reads a whole file; throws std::runtime_error naming it when unreadable.
std::string read_file_bytes(const std::filesystem::path& path);

}  // namespace intentloop
