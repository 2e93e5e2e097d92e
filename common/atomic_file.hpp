#pragma once
// Writes that either complete or leave the destination untouched.

#include <filesystem>
#include <functional>
#include <string_view>

namespace intentloop {

/// A temporary path next to `destination` (same filesystem, so rename is atomic).
std::filesystem::path temporary_sibling(const std::filesystem::path& destination);

/// Calls `write(temp_path)`, then renames temp_path onto `destination`. If `write`
/// throws, the temporary file is removed and the exception propagates; the
/// destination keeps whatever it had before.
void write_atomically(const std::filesystem::path& destination,
                      const std::function<void(const std::filesystem::path&)>& write);

/// write_atomically for an in-memory text or byte string.
void write_file_atomically(const std::filesystem::path& destination, std::string_view contents);

}  // namespace intentloop
