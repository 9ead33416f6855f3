// Zero-copy reading of chunk frames for lfload: the envelope
// ServerMessage{chunk = Chunk{...}} walked field by field on the wire, so a
// load test that only counts what arrives never copies chunk data, and one
// that decodes hands the data span straight to codec::DecodeChunk.
//
//   frame   = tag(ServerMessage.chunk = 4, length-delimited) . varint(len) . Chunk
//   Chunk   = fields 1..8 (varints, fixed64 key is a varint here: uint64) and
//             field 15 `data` (length-delimited), in any order; unknown fields
//             are skipped as the wire types say.
//
// Any frame whose first byte is not the chunk tag is "not a chunk" and goes
// through the ordinary parser (protocol/validate.h).
#pragma once

#include <cstdint>
#include <span>

#include "common/util/status.h"
#include "protocol/validate.h"

namespace lf::load {

struct ChunkView {
  uint32_t stream_id = 0;
  uint32_t index = 0;
  uint32_t level = 0;
  uint64_t key = 0;
  uint64_t offset = 0;
  uint32_t raw_size = 0;
  uint32_t crc32c = 0;
  uint32_t compression = 0;
  std::span<const uint8_t> data;  // points into the frame
};

// True when the frame is a ServerMessage whose oneof is `chunk` (first byte).
bool IsChunkFrame(std::span<const uint8_t> frame);

// REQUIRES: IsChunkFrame(frame). Corruption naming the field on truncated or
// malformed bytes; InvalidArgument when data or raw_size exceed
// limits.max_chunk_bytes. Trailing fields of the envelope after the chunk are
// not allowed (an envelope holds one member).
StatusOr<ChunkView> PeekChunk(std::span<const uint8_t> frame, const proto::ServerLimits& limits);

}  // namespace lf::load
