#pragma once
// TFRecord framing, as TensorFlow writes it (tensorflow/core/lib/io/record_writer.cc
// documents the layout): each record is
//   uint64 length, uint32 masked CRC-32C of the length, the bytes, uint32 masked CRC-32C of the bytes,
// little-endian; a CRC is masked as ((crc >> 15) | (crc << 17)) + 0xa282ead8.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace intentloop::womd {

/// CRC-32C (Castagnoli) of `bytes`.
std::uint32_t crc32c(std::string_view bytes);
/// TFRecord's masking of a CRC.
std::uint32_t masked_crc(std::uint32_t crc);

/// Appends one record holding `bytes` to `out`.
void append_record(std::string& out, std::string_view bytes);

/// The records of a TFRecord file's bytes, in order, each checked against
/// both of its CRCs. Throws std::runtime_error naming `file`, the record's
/// number and byte offset for a truncated frame or a CRC mismatch.
std::vector<std::string_view> split_records(std::string_view bytes, const std::string& file);

}  // namespace intentloop::womd
