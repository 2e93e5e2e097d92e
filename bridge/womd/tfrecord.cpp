#include "bridge/womd/tfrecord.hpp"

#include <array>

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

}  // namespace

std::uint32_t crc32c(std::string_view bytes) {
  static const std::array<std::uint32_t, 256> table = crc_table();
  std::uint32_t c = 0xFFFFFFFFU;
  for (const char ch : bytes) c = table[(c ^ static_cast<std::uint8_t>(ch)) & 0xFFU] ^ (c >> 8);
  return c ^ 0xFFFFFFFFU;
}

std::uint32_t masked_crc(std::uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xA282EAD8U; }

void append_record(std::string& out, std::string_view bytes) {
  const std::size_t head = out.size();
  put_le(out, bytes.size(), 8);
  put_le(out, masked_crc(crc32c(std::string_view(out).substr(head, 8))), 4);
  out.append(bytes);
  put_le(out, masked_crc(crc32c(bytes)), 4);
}

}  // namespace intentloop::womd
