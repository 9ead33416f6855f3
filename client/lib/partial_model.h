// A model as it arrives: created from a StreamStart, filled chunk by chunk.
// Renderers read it from any thread while the client thread inserts; each
// chunk is checked (CRC-32C) and decompressed by the inserting thread before
// the short lock that publishes it, so readers never wait for a decode.
//
// Reading: complete_levels() says how many levels, from 0, are fully present
// (render with those); chunk(i) / level_chunks(l) give the decoded payloads
// (shared, immutable); version() grows with every insert, WaitForChange()
// blocks until it does.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "common/codec/model_file.h"
#include "common/util/status.h"
#include "protocol/lfproto.pb.h"

namespace lf::client {

struct ReceivedChunk {
  codec::ChunkInfo info;
  std::span<const uint8_t> stored;   // as on the wire (compressed or not)
  std::span<const uint8_t> decoded;  // the decompressed payload when compressed, else empty
  std::shared_ptr<const void> memory;  // keeps `stored` and `decoded` alive (the model's arena)
  // The payload; for an uncompressed chunk, the stored bytes themselves.
  std::span<const uint8_t> raw() const {
    if (info.compression == codec::Compression::kNone) return stored_bytes();
    return decoded;
  }
  std::span<const uint8_t> stored_bytes() const { return stored; }
};

class PartialModel {
 public:
  // Validates the StreamStart (kind, header parses, counts). The header bytes
  // are kept verbatim.
  static StatusOr<std::shared_ptr<PartialModel>> Create(const proto::StreamStart& start);

  // Immutable facts.
  const std::string& name() const { return name_; }
  codec::ModelKind kind() const { return kind_; }
  uint64_t fingerprint() const { return fingerprint_; }
  std::span<const uint8_t> header_message() const { return header_bytes_; }
  const codec::ModelHeader& header() const { return header_; }
  uint32_t chunk_count() const { return static_cast<uint32_t>(level_of_.size()); }
  uint32_t levels() const { return static_cast<uint32_t>(chunks_per_level_.size()); }
  uint32_t chunks_in_level(uint32_t level) const { return level < levels() ? chunks_per_level_[level] : 0; }
  // Chunk indices of a level: [level_begin(l), level_begin(l + 1)).
  uint32_t level_begin(uint32_t level) const { return level_begin_[std::min(level, levels())]; }

  // Thread-safe reads.
  uint32_t held_in_level(uint32_t level) const;
  bool level_complete(uint32_t level) const;
  uint32_t complete_levels() const;   // leading complete levels: 0 .. complete_levels() - 1
  uint32_t held_chunks() const;
  bool has_chunk(uint32_t index) const;
  std::shared_ptr<const ReceivedChunk> chunk(uint32_t index) const;  // null if not (yet) held
  std::vector<std::shared_ptr<const ReceivedChunk>> level_chunks(uint32_t level) const;  // held ones, index order
  std::string HeldBitmap() const;     // Subscribe.held_chunks
  uint64_t version() const;
  // Blocks until version() > seen or the timeout (ms) passes; returns version().
  uint64_t WaitForChange(uint64_t seen, int timeout_ms) const;
  // The exact model file, when every chunk is held (codec::AssembleModelFile).
  StatusOr<std::vector<uint8_t>> AssembleFile() const;

  // Client thread: checks the chunk against the StreamStart (index, level),
  // decodes it and publishes it. AlreadyExists-like InvalidArgument
  // "chunk N received twice" for a duplicate (nothing changes).
  Status Insert(const proto::Chunk& c);
  // The same with the data given apart (c.data() is ignored), e.g. straight
  // from Connection::Receive's receive buffer: copied once, into the arena.
  Status Insert(const proto::Chunk& c, std::span<const uint8_t> data);

 private:
  PartialModel() = default;
  // Bytes from the arena: large blocks (huge pages where the kernel offers
  // them), so a model arriving costs few page faults. Guarded by insert_mu_.
  std::span<uint8_t> Allocate(size_t n, std::shared_ptr<const void>* block);

  std::string name_;
  codec::ModelKind kind_ = codec::ModelKind::kTwoSphere;
  uint64_t fingerprint_ = 0;
  std::vector<uint8_t> header_bytes_;
  codec::ModelHeader header_;
  std::vector<uint32_t> chunks_per_level_, level_begin_;
  std::vector<uint8_t> level_of_;  // per chunk index

  std::mutex insert_mu_;  // one insert at a time: the decoder and the arena
  codec::ChunkDecoder decoder_;             // guarded by insert_mu_
  std::shared_ptr<void> block_;             // guarded by insert_mu_: the arena block being filled
  uint8_t* block_next_ = nullptr;           // guarded by insert_mu_
  size_t block_left_ = 0;                   // guarded by insert_mu_

  mutable std::mutex mu_;
  mutable std::condition_variable changed_;
  std::vector<std::shared_ptr<const ReceivedChunk>> chunks_;  // guarded by mu_
  std::vector<uint32_t> held_per_level_;                      // guarded by mu_
  uint32_t held_ = 0;                                         // guarded by mu_
  uint64_t version_ = 0;                                      // guarded by mu_
};

}  // namespace lf::client
