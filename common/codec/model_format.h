// Constants of the light-field model file format (".lfm"). The byte layout is
// specified in common/codec/FORMAT.md; every number a reader or writer of the
// format needs lives here.
//
//   file = [fixed header: 64 bytes]
//          [model header: serialized lf.model.ModelHeader, header_size bytes]
//          [chunk table: chunk_count entries of 40 bytes][table CRC-32C: 4 bytes]
//          [chunk 0][chunk 1]...[chunk n-1]        (contiguous, in table order)
//
// All integers are little-endian. Chunks are stored in transmission order
// (level ascending), each compressed on its own and checksummed (CRC-32C of the
// stored bytes).
#pragma once

#include <cstddef>
#include <cstdint>

namespace lf::codec {

enum class ModelKind : uint32_t { kTwoSphere = 1, kSpherePlane = 2 };
enum class Compression : uint8_t { kNone = 0, kZstd = 1 };

inline const char* ModelKindName(ModelKind k) {
  switch (k) {
    case ModelKind::kTwoSphere: return "2sp";
    case ModelKind::kSpherePlane: return "spp";
  }
  return "unknown";
}
inline bool IsValidKind(uint32_t k) { return k == 1 || k == 2; }
inline const char* CompressionName(Compression c) {
  switch (c) {
    case Compression::kNone: return "none";
    case Compression::kZstd: return "zstd";
  }
  return "unknown";
}

// "\x89LFM\r\n\x1a\n": PNG-style, catches text-mode and 7-bit transfers.
inline constexpr uint8_t kMagic[8] = {0x89, 'L', 'F', 'M', '\r', '\n', 0x1a, '\n'};
inline constexpr uint32_t kFormatVersion = 1;

// ---- Fixed header (kFixedHeaderSize bytes at offset 0) ----------------------
inline constexpr size_t kFixedHeaderSize = 64;
inline constexpr size_t kOffMagic = 0;             // 8 bytes
inline constexpr size_t kOffVersion = 8;           // u32 format version
inline constexpr size_t kOffKind = 12;             // u32 ModelKind
inline constexpr size_t kOffFixedHeaderSize = 16;  // u32 == kFixedHeaderSize
inline constexpr size_t kOffHeaderSize = 20;       // u32 bytes of the model header
inline constexpr size_t kOffChunkCount = 24;       // u32 entries in the chunk table
inline constexpr size_t kOffTableEntrySize = 28;   // u32 == kChunkEntrySize
inline constexpr size_t kOffDataOffset = 32;       // u64 offset of chunk 0
inline constexpr size_t kOffFileSize = 40;         // u64 total file size
inline constexpr size_t kOffStoredTotal = 48;      // u64 sum of stored chunk sizes
inline constexpr size_t kOffReserved = 56;         // u32, zero
inline constexpr size_t kOffHeaderCrc = 60;        // u32 CRC-32C of bytes [0,60) then the model header

// ---- Chunk table entry (kChunkEntrySize bytes each) ------------------------
inline constexpr size_t kChunkEntrySize = 40;
inline constexpr size_t kEntKey = 0;          // u64 kind-specific key
inline constexpr size_t kEntOffset = 8;       // u64 file offset of the stored bytes
inline constexpr size_t kEntLevel = 16;       // u32 level
inline constexpr size_t kEntStoredSize = 20;  // u32
inline constexpr size_t kEntRawSize = 24;     // u32
inline constexpr size_t kEntCrc = 28;         // u32 CRC-32C of the stored bytes
inline constexpr size_t kEntCompression = 32; // u8 Compression
inline constexpr size_t kEntReserved = 33;    // 7 bytes, zero
inline constexpr size_t kTableCrcSize = 4;

// ---- Limits (checked before anything is allocated) --------------------------
inline constexpr uint32_t kMaxHeaderSize = 64u << 20;        // model header (codebooks)
inline constexpr uint32_t kMaxChunkCount = 1u << 24;
inline constexpr uint32_t kMaxChunkRawSize = 1u << 30;       // 1 GiB after decompression
inline constexpr uint32_t kMaxChunkStoredSize = 1u << 30;
inline constexpr uint32_t kMaxChunkLevel = 31;                    // a chunk's level field
inline constexpr uint64_t kMaxFileSize = uint64_t{1} << 42;  // 4 TiB

// zstd level used when the caller does not give one.
inline constexpr int kDefaultZstdLevel = 19;

}  // namespace lf::codec
