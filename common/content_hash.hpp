#pragma once
// FNV-1a, 64 bit: a stable content hash with no dependency, for cache keys and
// for checking that an embedded file is the one that was recorded. Not
// cryptographic: it guards against mix-ups and corruption, not against forgery.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace intentloop {

class ContentHasher {
 public:
  /// Adds bytes followed by a separator, so ("ab", "c") and ("a", "bc") differ.
  void add(std::string_view bytes) {
    for (unsigned char c : bytes) mix(c);
    mix(0xff);
  }
  /// Adds a whole file; throws std::runtime_error naming it when unreadable.
  void add_file(const std::filesystem::path& path);
  /// 16 lowercase hex digits.
  std::string hex() const;

 private:
  void mix(unsigned char c) {
    state_ ^= c;
    state_ *= 0x100000001b3ULL;
  }
  std::uint64_t state_ = 0xcbf29ce484222325ULL;
};

/// The hash of one blob, as ContentHasher::add of it alone gives.
inline std::string content_hash(std::string_view bytes) {
  ContentHasher h;
  h.add(bytes);
  return h.hex();
}


}  // namespace intentloop
