#pragma once
// TFRecord framing, as TensorFlow writes it (tensorflow/core/lib/io/record_writer.cc
// documents the layout): each record is
//   uint64 length, uint32 masked CRC-32C of the length, the bytes, uint32 masked CRC-32C of the bytes,
// little-endian; a CRC is masked as ((crc >> 15) | (crc << 17)) + 0xa282ead8.

#include <cstdint>
#include <string>
#include <string_view>

namespace intentloop::womd {

/// CRC-32C (Castagnoli) of `bytes`.
std::uint32_t crc32c(std::string_view bytes);
/// TFRecord's masking of a CRC.
std::uint32_t masked_crc(std::uint32_t crc);

/// Appends one record holding `bytes` to `out`.
void append_record(std::string& out, std::string_view bytes);

}  // namespace intentloop::womd
