#include "bridge/womd/tfrecord.hpp"

#include <array>
#include <cstring>
#include <stdexcept>

namespace intentloop::womd {
namespace {

std::array<std::uint32_t, 256> crc_table() {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1U) ? 0x82F63B78U ^ (c >> 1) : c >> 1;  // the reflected Castagnoli polynomial
    table[i] = c;
  }
  return table;
}

void put_le(std::string& out, std::uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xFFU));
}

std::uint64_t get_le(std::string_view bytes, std::size_t at, int count) {
  std::uint64_t v = 0;
  for (int i = count - 1; i >= 0; --i) v = (v << 8) | static_cast<std::uint8_t>(bytes[at + static_cast<std::size_t>(i)]);
  return v;
}

std::uint32_t crc32c_table(std::string_view bytes, std::uint32_t c) {
  static const std::array<std::uint32_t, 256> table = crc_table();
  for (const char ch : bytes) c = table[(c ^ static_cast<std::uint8_t>(ch)) & 0xFFU] ^ (c >> 8);
  return c;
}

#if defined(__x86_64__)
// SSE 4.2's crc32 instruction computes CRC-32C: 8 bytes a step where the table takes one.
__attribute__((target("sse4.2"))) std::uint32_t crc32c_sse42(std::string_view bytes, std::uint32_t c) {
  const char* p = bytes.data();
  std::size_t n = bytes.size();
  std::uint64_t wide = c;
  for (; n >= 8; p += 8, n -= 8) {
    std::uint64_t word = 0;
    std::memcpy(&word, p, 8);
    wide = __builtin_ia32_crc32di(wide, word);
  }
  return crc32c_table(std::string_view(p, n), static_cast<std::uint32_t>(wide));
}
#endif

}  // namespace

std::uint32_t crc32c(std::string_view bytes) {
#if defined(__x86_64__)
  static const bool sse42 = __builtin_cpu_supports("sse4.2");
  if (sse42) return crc32c_sse42(bytes, 0xFFFFFFFFU) ^ 0xFFFFFFFFU;
#endif
  return crc32c_table(bytes, 0xFFFFFFFFU) ^ 0xFFFFFFFFU;
}

std::uint32_t masked_crc(std::uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xA282EAD8U; }

void append_record(std::string& out, std::string_view bytes) {
  const std::size_t head = out.size();
  put_le(out, bytes.size(), 8);
  put_le(out, masked_crc(crc32c(std::string_view(out).substr(head, 8))), 4);
  out.append(bytes);
  put_le(out, masked_crc(crc32c(bytes)), 4);
}

std::vector<std::string_view> split_records(std::string_view bytes, const std::string& file) {
  constexpr std::size_t kHead = 12, kTail = 4;  // length and its CRC; the data's CRC
  std::vector<std::string_view> records;
  std::size_t at = 0;
  while (at < bytes.size()) {
    const std::string where = file + ": record " + std::to_string(records.size()) + " at byte " + std::to_string(at) + ": ";
    if (bytes.size() - at < kHead) {
      throw std::runtime_error(where + "truncated: " + std::to_string(bytes.size() - at) + " bytes left of its 12-byte header");
    }
    if (masked_crc(crc32c(bytes.substr(at, 8))) != get_le(bytes, at + 8, 4)) throw std::runtime_error(where + "length CRC mismatch");
    const std::uint64_t length = get_le(bytes, at, 8);
    const std::size_t left = bytes.size() - at - kHead;
    if (length > left || left - length < kTail) {
      throw std::runtime_error(where + "truncated: its length says " + std::to_string(length) + " bytes, " +
                               std::to_string(left) + " are left with the 4-byte CRC");
    }
    const std::string_view data = bytes.substr(at + kHead, length);
    if (masked_crc(crc32c(data)) != get_le(bytes, at + kHead + length, 4)) throw std::runtime_error(where + "data CRC mismatch");
    records.push_back(data);
    at += kHead + length + kTail;
  }
  return records;
}

}  // namespace intentloop::womd
