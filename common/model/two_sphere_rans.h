// The streams of the 2SP chunk coding 2 (TWO_SPHERE_FORMAT.md): a sequence of
// symbols below an alphabet size (<= 65536), coded with static rANS (one
// frequency table per stream), with zstd, or stored raw, whichever is smallest.
//
//   stream = [method u8][table + rANS bytes | raw symbols]
//   method 0 (raw): count symbols, 1 byte each (alphabet <= 256) or 2 (u16 LE)
//   method 1 (rANS): the normalized frequency table (kRansScaleBits), then the
//     final 32-bit state (LE), then the renormalization bytes in decode order.
//   method 2 (zstd): one zstd frame (with its content size) of the raw symbols.
// The encoder writes the smallest of the three.
//
// The decoder knows the count and the alphabet from the chunk header; it
// checks that the table sums to 2^kRansScaleBits, that every decoded symbol
// is below the alphabet, that the stream ends exactly where its bytes do and
// that the final state is the initial one. Errors are Corruption naming the
// stream ("codewords: ...").
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/util/status.h"

namespace lf::model {

inline constexpr uint32_t kRansScaleBits = 16;
inline constexpr uint32_t kRansMaxAlphabet = 1u << 16;
inline constexpr uint8_t kStreamRaw = 0;
inline constexpr uint8_t kStreamRans = 1;
inline constexpr uint8_t kStreamZstd = 2;
inline constexpr int kStreamZstdLevel = 19;

// Appends one stream of `symbols` (each < alphabet) to *out. REQUIRES:
// 1 <= alphabet <= kRansMaxAlphabet, every symbol < alphabet.
void EncodeStream(std::span<const uint16_t> symbols, uint32_t alphabet, std::vector<uint8_t>* out);

// Decodes a stream of exactly out.size() symbols from all of `bytes`.
Status DecodeStream(std::span<const uint8_t> bytes, uint32_t alphabet, std::span<uint16_t> out,
                    const std::string& what);

}  // namespace lf::model
