// Parsing and validation of wire messages. Every count and length a peer sends
// is checked against a limit here, after the frame limit (framing.h) has bounded
// what the parser may allocate. A message that passes may be used without
// further range checks, except against per-model facts (chunk counts) that only
// the session knows.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "common/util/status.h"
#include "protocol/lfproto.pb.h"

namespace lf::proto {

struct ClientLimits {  // what a server accepts from clients
  size_t max_name_bytes = 256;         // Subscribe.model, Hello.client_name
  size_t max_token_bytes = 1024;       // Hello.access_token
  size_t max_held_bitmap_bytes = 65536;  // Subscribe.held_chunks: 524,288 chunks
  double max_eye_distance = 1e6;       // |View.eye| in unit-sphere radii
};

struct ServerLimits {  // what a client accepts from servers
  size_t max_chunk_bytes = 256u << 20;   // Chunk.data and Chunk.raw_size
  // A compressed chunk's declared raw size, checked before anything is
  // allocated for it (CheckChunkRawSize): at most max_chunk_raw_bytes, and
  // above expansion_free_bytes at most max_chunk_expansion times its stored
  // size, so a few kilobytes on the wire cannot claim hundreds of megabytes.
  size_t max_chunk_raw_bytes = 64u << 20;
  size_t max_chunk_expansion = 1024;
  size_t expansion_free_bytes = 16u << 20;
  size_t max_header_bytes = 64u << 20;   // StreamStart.header
  size_t max_levels = 32;                // StreamStart.chunks_per_level entries
  size_t max_chunk_count = 1u << 26;     // StreamStart.chunk_count
  size_t max_catalog_entries = 100000;
  size_t max_text_bytes = 4096;          // error messages, names
};

// Parses one frame's payload; Corruption if it is not a valid envelope,
// InvalidArgument (naming the field) if a field breaks a limit.
StatusOr<ClientMessage> ParseClientMessage(std::span<const uint8_t> frame, const ClientLimits& limits);
StatusOr<ServerMessage> ParseServerMessage(std::span<const uint8_t> frame, const ServerLimits& limits);

// The raw size a chunk declares against the limits above (compression 1 =
// zstd; an uncompressed chunk's raw size must equal its stored size).
Status CheckChunkRawSize(uint64_t raw_size, uint64_t stored_size, uint32_t compression, const ServerLimits& limits);

Status ValidateClientMessage(const ClientMessage& m, const ClientLimits& limits);
Status ValidateServerMessage(const ServerMessage& m, const ServerLimits& limits);
Status ValidateView(const View& v, const ClientLimits& limits);

// "hello", "subscribe", ... ; "empty" when no member of the oneof is set.
const char* MessageName(const ClientMessage& m);
const char* MessageName(const ServerMessage& m);

// The server's Error message (protocol/README.md, "Errors"); stream_id 0 = the
// connection.
ServerMessage MakeError(ErrorCode code, const std::string& message, bool fatal, uint32_t stream_id = 0);

}  // namespace lf::proto
