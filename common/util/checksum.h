// CRC-32C (Castagnoli), the checksum of model chunks and wire chunks.
// The SSE4.2 crc32 instruction where the CPU has it (chosen once, at start-up),
// else software slicing-by-8; both give identical results. The polynomial and
// test vectors are those of RFC 3720.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace lf {

// Extends `crc` (0 for a fresh checksum) over `data`.
uint32_t Crc32c(const void* data, size_t size, uint32_t crc = 0);
inline uint32_t Crc32c(std::span<const uint8_t> bytes, uint32_t crc = 0) {
  return Crc32c(bytes.data(), bytes.size(), crc);
}

}  // namespace lf
