// The model file container shared by the 2SP and SPP models (format:
// common/codec/FORMAT.md, constants: model_format.h).
//
//   ModelWriter w(ModelKind::kTwoSphere);
//   LF_RETURN_IF_ERROR(w.AddChunk(level, key, raw_bytes));   // transmission order
//   ...
//   LF_RETURN_IF_ERROR(w.Finish("model.lfm", header_bytes)); // atomic
//
//   LF_ASSIGN_OR_RETURN(ModelReader r, ModelReader::Open("model.lfm"));
//   LF_ASSIGN_OR_RETURN(std::vector<uint8_t> raw, r.ReadChunk(0));
//
// Invariants a reader guarantees once Open/FromBytes succeeded: the fixed header
// and model header checksums match, the header parses and its kind equals the
// fixed header's, chunk i has index i, chunks are contiguous and in table order
// from data_offset to the end of the file, levels never decrease, every size is
// within the limits of model_format.h. Chunk CRCs are checked by VerifyChunk /
// ReadChunk / VerifyAll (not at open, so opening a large file is cheap).
//
// Every error is Status::Corruption (stored bytes fail a check) or
// InvalidArgument (the caller's input is wrong), NotFound / IOError for the
// file itself; messages name the file and, where there is one, the chunk:
//   "Corruption: model.lfm: chunk 12: checksum mismatch (stored 0x.., computed 0x..)"
//
// Additions to the contract (CONTAINER-CONTRACT.md): ModelWriter::AddStoredChunk
// (for merging shards without recompressing), DecodeChunk's optional cap,
// ToProtoKind, ModelReader::name().
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/codec/model_format.h"
#include "common/codec/model_header.pb.h"
#include "common/util/file.h"
#include "common/util/status.h"

struct ZSTD_DCtx_s;  // zstd.h's ZSTD_DCtx

namespace lf::codec {

using ModelHeader = lf::model::ModelHeader;

struct ChunkInfo {
  uint32_t index = 0;        // position in the file == transmission order
  uint32_t level = 0;        // 2SP: tree level; SPP: pencil level
  uint64_t key = 0;          // kind-specific (2SP: (first_pair << 32) | last_pair, an inclusive
                             // range of top-level pair indices; SPP: the pencil's id value)
  uint64_t offset = 0;       // of the stored bytes from the start of the file
  uint32_t stored_size = 0;  // bytes on disk (compressed)
  uint32_t raw_size = 0;     // bytes after decompression
  uint32_t crc32c = 0;       // CRC-32C of the stored bytes
  Compression compression = Compression::kNone;

  bool operator==(const ChunkInfo&) const = default;
};

// Buffers chunks and writes everything atomically in Finish().
class ModelWriter {
 public:
  explicit ModelWriter(ModelKind kind);

  // Compresses raw (zstd at `zstd_level`, or stores raw if that is not smaller)
  // and appends it; chunks must be added in transmission order (level ascending).
  // InvalidArgument on a decreasing level, a level above kMaxChunkLevel, a chunk above
  // kMaxChunkRawSize or too many chunks.
  Status AddChunk(uint32_t level, uint64_t key, std::span<const uint8_t> raw,
                  int zstd_level = kDefaultZstdLevel);
  // Appends already-stored bytes (e.g. from another file when merging shards):
  // info's level, key, raw_size, compression and crc32c are kept (the CRC and
  // stored size are checked against `stored`); index and offset are assigned.
  Status AddStoredChunk(const ChunkInfo& info, std::span<const uint8_t> stored);

  const std::vector<ChunkInfo>& chunks() const { return chunks_; }
  uint64_t stored_bytes() const { return stored_bytes_; }  // sum of stored sizes so far

  // Serializes and writes [fixed header][model header][chunk table][chunks] via
  // AtomicFileWriter. The header is given last so build statistics can go in it.
  // The header must parse as a ModelHeader whose kind equals the writer's.
  Status Finish(const std::string& path, std::span<const uint8_t> header_message);
  StatusOr<std::vector<uint8_t>> FinishToBytes(std::span<const uint8_t> header_message);

 private:
  ModelKind kind_;
  std::vector<ChunkInfo> chunks_;
  std::vector<std::vector<uint8_t>> stored_;
  uint64_t stored_bytes_ = 0;
};

// Deterministic: the same kind, header bytes and stored chunks always give the same
// file bytes. A client that received the header bytes and every chunk's stored
// bytes + info over the wire rebuilds the exact file with this. chunks[i].index
// must be i, stored_chunks[i] must match chunks[i]'s size and CRC; offsets are
// recomputed from the sizes (the layout fixes them), so the given ones are ignored.
StatusOr<std::vector<uint8_t>> AssembleModelFile(
    ModelKind kind, std::span<const uint8_t> header_message, const std::vector<ChunkInfo>& chunks,
    const std::vector<std::span<const uint8_t>>& stored_chunks);

// Validates everything it exposes; every error names the file and chunk.
class ModelReader {
 public:
  static StatusOr<ModelReader> Open(const std::string& path);  // memory-mapped
  static StatusOr<ModelReader> FromBytes(std::vector<uint8_t> bytes, std::string name);

  ModelReader(ModelReader&&) noexcept = default;
  ModelReader& operator=(ModelReader&&) noexcept = default;

  ModelKind kind() const { return kind_; }
  const std::string& name() const { return name_; }  // the path or the given name
  std::span<const uint8_t> header_message() const;   // the serialized ModelHeader
  const ModelHeader& header() const { return *header_; }  // parsed
  const std::vector<ChunkInfo>& chunks() const { return chunks_; }
  // REQUIRES: i < chunks().size()
  std::span<const uint8_t> stored_chunk(uint32_t i) const;   // bounds already validated
  Status VerifyChunk(uint32_t i) const;                       // CRC
  StatusOr<std::vector<uint8_t>> ReadChunk(uint32_t i) const; // CRC + decompress + size check
  Status VerifyAll() const;                                   // every chunk; first error
  std::span<const uint8_t> file_bytes() const { return bytes_; }

 private:
  ModelReader() = default;
  static StatusOr<ModelReader> Parse(ModelReader r);

  std::string name_;
  MappedFile map_;
  std::vector<uint8_t> owned_;
  std::span<const uint8_t> bytes_;
  ModelKind kind_ = ModelKind::kTwoSphere;
  uint32_t header_size_ = 0;
  std::unique_ptr<ModelHeader> header_;
  std::vector<ChunkInfo> chunks_;
};

// Decompresses stored bytes whose ChunkInfo came from the wire (CRC checked,
// raw_size capped by `max_raw_size` before allocating). Errors name "chunk <index>".
StatusOr<std::vector<uint8_t>> DecodeChunk(const ChunkInfo& info, std::span<const uint8_t> stored,
                                           uint32_t max_raw_size = kMaxChunkRawSize);

// DecodeChunk with a reusable zstd context (a receiver decoding chunk after
// chunk should keep one per thread: a context costs ~100 KiB to set up), and
// with the option of decoding into memory the caller owns. Same checks and
// error messages as DecodeChunk. Not thread-safe; one per thread.
//
//   ChunkDecoder d;
//   LF_ASSIGN_OR_RETURN(std::vector<uint8_t> raw, d.Decode(info, stored));
class ChunkDecoder {
 public:
  ChunkDecoder();
  ~ChunkDecoder();
  ChunkDecoder(ChunkDecoder&&) noexcept;
  ChunkDecoder& operator=(ChunkDecoder&&) noexcept;
  ChunkDecoder(const ChunkDecoder&) = delete;
  ChunkDecoder& operator=(const ChunkDecoder&) = delete;

  StatusOr<std::vector<uint8_t>> Decode(const ChunkInfo& info, std::span<const uint8_t> stored,
                                        uint32_t max_raw_size = kMaxChunkRawSize);
  // Writes the raw_size payload bytes into `out`; InvalidArgument when
  // out.size() != info.raw_size (checked after the stored-bytes checks, so
  // the caller caps info.raw_size before it allocates `out`).
  Status DecodeInto(const ChunkInfo& info, std::span<const uint8_t> stored, std::span<uint8_t> out,
                    uint32_t max_raw_size = kMaxChunkRawSize);

 private:
  ::ZSTD_DCtx_s* dctx_ = nullptr;
};

// Conversions between the fixed header's kind and the proto enum.
inline lf::model::ModelKind ToProtoKind(ModelKind k) {
  return static_cast<lf::model::ModelKind>(static_cast<uint32_t>(k));
}

}  // namespace lf::codec
