// Constants of the 2SP chunk payloads (layout: TWO_SPHERE_FORMAT.md beside this
// file). A chunk holds one level of the trees of an inclusive range of
// top-level pairs; pair = src_face * 60 + dst_face; its container key is
// (first_pair << 32) | last_pair (common/codec/model_file.h).
#pragma once

#include <cstdint>

namespace lf::model {

// Payload format (TwoSphereParams.format_version and the chunk header's
// version byte): 1 = the plain chunk coding (codewords and explicit groups as
// bytes); 2 = the entropy-coded chunk coding (rANS streams, two_sphere_rans.h);
// 3 = coding 2's streams, each may also be context-coded (adaptive binary
// range coder with contexts from neighbouring symbols, method 3).
// Encoders write kTwoSphereFormatVersion; decoders read 1, 2 and 3.
inline constexpr uint32_t kTwoSphereFormatPlain = 1;
inline constexpr uint32_t kTwoSphereFormatStreams = 2;
inline constexpr uint32_t kTwoSphereFormatContext = 3;
inline constexpr uint32_t kTwoSphereFormatVersion = kTwoSphereFormatContext;
inline constexpr bool IsTwoSphereFormat(uint32_t v) {
  return v == kTwoSphereFormatPlain || v == kTwoSphereFormatStreams || v == kTwoSphereFormatContext;
}
// Encoder choice (never stored): per chunk, coding 3 unless coding 1 is smaller
// after zstd.
inline constexpr uint32_t kTwoSphereCodingSmaller = 0;
inline constexpr int kTopFaces2sp = 60;
inline constexpr uint32_t kTopPairs = 60 * 60;  // trees
// Deepest level a 2SP build or decoder accepts (dense patch indices of a level
// fit in 32 bits up to level 13; memory is the practical limit long before).
inline constexpr int kMaxTwoSphereLevel = 10;

// Payload header: "2SPC" magic, version, level, reserved, pairs, counts.
inline constexpr uint32_t kChunkMagic = 0x43505332;  // bytes '2' 'S' 'P' 'C'
inline constexpr uint32_t kChunkHeaderSize = 28;
inline constexpr uint32_t kOffChunkMagic = 0;       // u32
inline constexpr uint32_t kOffVersion = 4;     // u8
inline constexpr uint32_t kOffLevel = 5;       // u8
inline constexpr uint32_t kOffReserved = 6;    // u16 zero
inline constexpr uint32_t kOffFirstPair = 8;   // u32
inline constexpr uint32_t kOffLastPair = 12;   // u32 (inclusive)
inline constexpr uint32_t kOffNodeCount = 16;  // u32 nodes of this level in the range
inline constexpr uint32_t kOffGroupCount = 20; // u32 level 0: pairs; else: refined parents
inline constexpr uint32_t kOffVqCount = 24;    // u32 groups coded as one VQ codeword

inline constexpr uint32_t kChildren = 16;          // 4 src x 4 dst children per node
inline constexpr uint32_t kBlockDimension = 48;    // VQ vector: 16 children x RGB
inline constexpr uint32_t kExplicitGroupBytes = 2 + 48;  // refine mask + 16 RGB deltas

// Chunking: a level is split into chunks of about this many raw bytes (by
// ranges of whole pairs), at most kMaxChunksPerLevel.
inline constexpr uint32_t kTargetChunkRawBytes = 1u << 20;
inline constexpr uint32_t kMaxChunksPerLevel = 64;

// In-memory child index sentinels (TwoSphereModel::Level::child).
inline constexpr uint32_t kLeaf = 0xFFFFFFFFu;    // no children
inline constexpr uint32_t kAbsent = 0xFFFFFFFEu;  // refined, children not (yet) held

}  // namespace lf::model
