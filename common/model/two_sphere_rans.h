// The streams of the 2SP chunk coding 2 (TWO_SPHERE_FORMAT.md): a sequence of
// symbols below an alphabet size (<= 65536), coded with static rANS (one
// frequency table per stream), with zstd, or stored raw, whichever is smallest.
//
//   stream = [method u8][table + rANS bytes | raw symbols]
//   method 0 (raw): count symbols, 1 byte each (alphabet <= 256) or 2 (u16 LE)
//   method 1 (rANS): the normalized frequency table (kRansScaleBits), then the
//     final 32-bit state (LE), then the renormalization bytes in decode order.
//   method 2 (zstd): one zstd frame (with its content size) of the raw symbols.
//   method 3 (context-coded, chunk coding 3 only): the symbols as binary
//     decisions (MSB first down a binary tree; deltas zigzag-mapped first), each
//     coded by an adaptive binary range coder whose probability depends on the
//     decision's tree node and a context from the neighbouring symbols
//     (StreamContext): no table to store, and the dependence between
//     neighbours that an order-0 table cannot see.
// The encoder writes the smallest of the methods allowed.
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
inline constexpr uint8_t kStreamContext = 3;
inline constexpr int kStreamZstdLevel = 19;

// The context model of a method-3 stream: which stream of the chunk body it
// is (TWO_SPHERE_FORMAT.md, coding 3) and the already-decoded streams its
// contexts read (`side`: one symbol per symbol of this stream).
enum class StreamRole : uint8_t {
  kKinds,       // group kinds: context = the previous two kinds
  kCodewords,   // VQ codewords: context = the previous codeword's top bits
  kMaskLow,     // refine masks, low bytes: context = the previous mask byte
  kMaskHigh,    // high bytes: context = this mask's low byte (side)
  kGDeltas,     // dG: contexts = the magnitudes of the previous and the 4th previous dG
  kRGDeltas,    // dR - dG: contexts = this child's |dG| (side) and the previous dR - dG
  kBGDeltas,    // dB - dG: contexts = this child's |dG| (side) and its dR - dG (side2)
};
struct StreamContext {
  StreamRole role = StreamRole::kKinds;
  std::span<const uint16_t> side, side2;  // as the role needs (sized as the stream)
};

// Appends one stream of `symbols` (each < alphabet) to *out. REQUIRES:
// 1 <= alphabet <= kRansMaxAlphabet, every symbol < alphabet.
// With `context` (chunk coding 3) method 3 is tried as well.
void EncodeStream(std::span<const uint16_t> symbols, uint32_t alphabet, std::vector<uint8_t>* out,
                  const StreamContext* context = nullptr);

// Appends one method-3 stream (whatever its size; tests and fuzz seeds).
// REQUIRES: symbols non-empty, each < alphabet; `context`'s side streams sized as `symbols`.
void EncodeContextStream(std::span<const uint16_t> symbols, uint32_t alphabet, const StreamContext& context,
                         std::vector<uint8_t>* out);

// Decodes a stream of exactly out.size() symbols from all of `bytes`. Method 3
// needs `context` (its side streams already decoded); without one it is
// Corruption (coding 2 has no method 3).
Status DecodeStream(std::span<const uint8_t> bytes, uint32_t alphabet, std::span<uint16_t> out,
                    const std::string& what, const StreamContext* context = nullptr);

}  // namespace lf::model
