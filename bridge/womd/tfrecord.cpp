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

void put_le(std::ostream& out, std::uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out.put(static_cast<char>((value >> (8 * i)) & 0xFFU));
}

}  // namespace

std::uint32_t crc32c(std::string_view bytes) {
  static const std::array<std::uint32_t, 256> table = crc_table();
  std::uint32_t c = 0xFFFFFFFFU;
  for (const char ch : bytes) c = table[(c ^ static_cast<std::uint8_t>(ch)) & 0xFFU] ^ (c >> 8);
  return c ^ 0xFFFFFFFFU;
}

std::uint32_t masked_crc(std::uint32_t crc) { return ((crc >> 15) | (crc << 17)) + 0xA282EAD8U; }

void write_record(std::ostream& out, std::string_view bytes) {
  std::string length(8, '\0');
  for (int i = 0; i < 8; ++i) length[static_cast<std::size_t>(i)] = static_cast<char>((bytes.size() >> (8 * i)) & 0xFFU);
  out.write(length.data(), 8);
  put_le(out, masked_crc(crc32c(length)), 4);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  put_le(out, masked_crc(crc32c(bytes)), 4);
}

}  // namespace intentloop::womd
