#include "common/codec/model_file.h"

#include <zstd.h>

#include <cstring>
#include <string>
#include <utility>

#include "common/codec/le_bytes.h"
#include "common/util/checksum.h"

namespace lf::codec {
namespace {

std::string Hex(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

std::string ChunkName(uint32_t i) { return "chunk " + std::to_string(i); }

// Position of chunk 0 for a header of `header_size` bytes and `n` chunks.
uint64_t DataOffset(uint64_t header_size, uint64_t n) {
  return kFixedHeaderSize + header_size + n * kChunkEntrySize + kTableCrcSize;
}

Status CheckHeaderMessage(ModelKind kind, std::span<const uint8_t> header_message) {
  if (header_message.size() > kMaxHeaderSize)
    return Status::InvalidArgument("model header of " + std::to_string(header_message.size()) +
                                   " bytes exceeds the limit of " + std::to_string(kMaxHeaderSize));
  ModelHeader h;
  if (!h.ParseFromArray(header_message.data(), static_cast<int>(header_message.size())))
    return Status::InvalidArgument("model header does not parse as lf.model.ModelHeader");
  if (static_cast<uint32_t>(h.kind()) != static_cast<uint32_t>(kind))
    return Status::InvalidArgument("model header kind " + std::to_string(h.kind()) +
                                   " differs from the file's kind " +
                                   std::to_string(static_cast<uint32_t>(kind)));
  return Status::Ok();
}

// Serializes the file; chunks' offsets are computed here. REQUIRES: inputs checked.
std::vector<uint8_t> Serialize(ModelKind kind, std::span<const uint8_t> header_message,
                               const std::vector<ChunkInfo>& chunks,
                               const std::vector<std::span<const uint8_t>>& stored) {
  const uint64_t n = chunks.size();
  const uint64_t data_offset = DataOffset(header_message.size(), n);
  uint64_t stored_total = 0;
  for (const auto& c : chunks) stored_total += c.stored_size;
  const uint64_t file_size = data_offset + stored_total;

  std::vector<uint8_t> out(file_size, 0);
  uint8_t* f = out.data();
  std::memcpy(f + kOffMagic, kMagic, sizeof kMagic);
  Put32(f + kOffVersion, kFormatVersion);
  Put32(f + kOffKind, static_cast<uint32_t>(kind));
  Put32(f + kOffFixedHeaderSize, kFixedHeaderSize);
  Put32(f + kOffHeaderSize, static_cast<uint32_t>(header_message.size()));
  Put32(f + kOffChunkCount, static_cast<uint32_t>(n));
  Put32(f + kOffTableEntrySize, kChunkEntrySize);
  Put64(f + kOffDataOffset, data_offset);
  Put64(f + kOffFileSize, file_size);
  Put64(f + kOffStoredTotal, stored_total);
  Put32(f + kOffReserved, 0);
  if (!header_message.empty())
    std::memcpy(f + kFixedHeaderSize, header_message.data(), header_message.size());
  uint32_t hcrc = Crc32c(f, kOffHeaderCrc);
  hcrc = Crc32c(header_message.data(), header_message.size(), hcrc);
  Put32(f + kOffHeaderCrc, hcrc);

  uint8_t* table = f + kFixedHeaderSize + header_message.size();
  uint64_t offset = data_offset;
  for (uint64_t i = 0; i < n; ++i) {
    const ChunkInfo& c = chunks[i];
    uint8_t* e = table + i * kChunkEntrySize;
    Put64(e + kEntKey, c.key);
    Put64(e + kEntOffset, offset);
    Put32(e + kEntLevel, c.level);
    Put32(e + kEntStoredSize, c.stored_size);
    Put32(e + kEntRawSize, c.raw_size);
    Put32(e + kEntCrc, c.crc32c);
    e[kEntCompression] = static_cast<uint8_t>(c.compression);
    if (c.stored_size) std::memcpy(f + offset, stored[i].data(), c.stored_size);
    offset += c.stored_size;
  }
  Put32(table + n * kChunkEntrySize, Crc32c(table, n * kChunkEntrySize));
  return out;
}

Status CheckChunkInfo(const ChunkInfo& c, const std::string& where) {
  if (c.compression != Compression::kNone && c.compression != Compression::kZstd)
    return Status::Corruption(where + ": unknown compression " +
                              std::to_string(static_cast<int>(c.compression)));
  if (c.stored_size > kMaxChunkStoredSize)
    return Status::Corruption(where + ": stored size " + std::to_string(c.stored_size) +
                              " exceeds the limit of " + std::to_string(kMaxChunkStoredSize));
  if (c.raw_size > kMaxChunkRawSize)
    return Status::Corruption(where + ": raw size " + std::to_string(c.raw_size) +
                              " exceeds the limit of " + std::to_string(kMaxChunkRawSize));
  if (c.compression == Compression::kNone && c.raw_size != c.stored_size)
    return Status::Corruption(where + ": uncompressed chunk with raw size " +
                              std::to_string(c.raw_size) + " != stored size " +
                              std::to_string(c.stored_size));
  if (c.level > kMaxChunkLevel)
    return Status::Corruption(where + ": level " + std::to_string(c.level) + " above " +
                              std::to_string(kMaxChunkLevel));
  return Status::Ok();
}

// Every check DecodeChunk makes before it writes a byte: sizes, CRC, the raw
// size cap, the compression and (zstd) the frame's content size.
Status CheckStored(const ChunkInfo& info, std::span<const uint8_t> stored, uint32_t max_raw_size,
                   const std::string& where) {
  if (stored.size() != info.stored_size)
    return Status::Corruption(where + ": " + std::to_string(stored.size()) +
                              " stored bytes, the chunk table says " +
                              std::to_string(info.stored_size));
  uint32_t crc = Crc32c(stored);
  if (crc != info.crc32c)
    return Status::Corruption(where + ": checksum mismatch (stored " + Hex(info.crc32c) +
                              ", computed " + Hex(crc) + ")");
  if (info.raw_size > max_raw_size)
    return Status::Corruption(where + ": raw size " + std::to_string(info.raw_size) +
                              " exceeds the limit of " + std::to_string(max_raw_size));
  if (info.compression == Compression::kNone) {
    if (info.raw_size != stored.size())
      return Status::Corruption(where + ": uncompressed chunk with raw size " +
                                std::to_string(info.raw_size) + " != stored size " +
                                std::to_string(stored.size()));
    return Status::Ok();
  }
  if (info.compression != Compression::kZstd)
    return Status::Corruption(where + ": unknown compression " +
                              std::to_string(static_cast<int>(info.compression)));
  unsigned long long content = ZSTD_getFrameContentSize(stored.data(), stored.size());
  if (content == ZSTD_CONTENTSIZE_ERROR)
    return Status::Corruption(where + ": not a zstd frame");
  if (content == ZSTD_CONTENTSIZE_UNKNOWN)
    return Status::Corruption(where + ": zstd frame without a content size");
  if (content != info.raw_size)
    return Status::Corruption(where + ": zstd frame holds " + std::to_string(content) +
                              " bytes, the chunk table says " + std::to_string(info.raw_size));
  return Status::Ok();
}

// REQUIRES: CheckStored passed; out has info.raw_size bytes. dctx may be null.
Status Expand(ZSTD_DCtx* dctx, const ChunkInfo& info, std::span<const uint8_t> stored, uint8_t* out,
              const std::string& where) {
  if (info.compression == Compression::kNone) {
    if (!stored.empty()) std::memcpy(out, stored.data(), stored.size());
    return Status::Ok();
  }
  size_t got = dctx ? ZSTD_decompressDCtx(dctx, out, info.raw_size, stored.data(), stored.size())
                    : ZSTD_decompress(out, info.raw_size, stored.data(), stored.size());
  if (ZSTD_isError(got))
    return Status::Corruption(where + ": zstd: " + ZSTD_getErrorName(got));
  if (got != info.raw_size)
    return Status::Corruption(where + ": decompressed " + std::to_string(got) +
                              " bytes, expected " + std::to_string(info.raw_size));
  return Status::Ok();
}

StatusOr<std::vector<uint8_t>> Decode(ZSTD_DCtx* dctx, const ChunkInfo& info,
                                      std::span<const uint8_t> stored, uint32_t max_raw_size,
                                      const std::string& where) {
  LF_RETURN_IF_ERROR(CheckStored(info, stored, max_raw_size, where));
  if (info.compression == Compression::kNone) return std::vector<uint8_t>(stored.begin(), stored.end());
  std::vector<uint8_t> raw(info.raw_size);
  LF_RETURN_IF_ERROR(Expand(dctx, info, stored, raw.data(), where));
  return raw;
}

}  // namespace

// ---- Writer -----------------------------------------------------------------

ModelWriter::ModelWriter(ModelKind kind) : kind_(kind) {}

Status ModelWriter::AddChunk(uint32_t level, uint64_t key, std::span<const uint8_t> raw,
                             int zstd_level) {
  const std::string where = ChunkName(static_cast<uint32_t>(chunks_.size()));
  if (raw.size() > kMaxChunkRawSize)
    return Status::InvalidArgument(where + ": " + std::to_string(raw.size()) +
                                   " bytes exceeds the chunk limit of " +
                                   std::to_string(kMaxChunkRawSize));
  if (zstd_level < ZSTD_minCLevel() || zstd_level > ZSTD_maxCLevel())
    return Status::InvalidArgument("zstd level " + std::to_string(zstd_level) + " outside [" +
                                   std::to_string(ZSTD_minCLevel()) + ", " +
                                   std::to_string(ZSTD_maxCLevel()) + "]");
  std::vector<uint8_t> stored;
  Compression comp = Compression::kNone;
  if (!raw.empty()) {
    std::vector<uint8_t> z(ZSTD_compressBound(raw.size()));
    size_t n = ZSTD_compress(z.data(), z.size(), raw.data(), raw.size(), zstd_level);
    if (ZSTD_isError(n))
      return Status::Internal(where + ": zstd: " + ZSTD_getErrorName(n));
    if (n < raw.size()) {
      z.resize(n);
      z.shrink_to_fit();
      stored = std::move(z);
      comp = Compression::kZstd;
    }
  }
  if (comp == Compression::kNone) stored.assign(raw.begin(), raw.end());
  ChunkInfo info;
  info.level = level;
  info.key = key;
  info.raw_size = static_cast<uint32_t>(raw.size());
  info.stored_size = static_cast<uint32_t>(stored.size());
  info.crc32c = Crc32c(stored);
  info.compression = comp;
  return AddStoredChunk(info, stored);
}

Status ModelWriter::AddStoredChunk(const ChunkInfo& in, std::span<const uint8_t> stored) {
  const uint32_t index = static_cast<uint32_t>(chunks_.size());
  const std::string where = ChunkName(index);
  if (chunks_.size() >= kMaxChunkCount)
    return Status::InvalidArgument(where + ": more than " + std::to_string(kMaxChunkCount) +
                                   " chunks");
  if (in.level > kMaxChunkLevel)
    return Status::InvalidArgument(where + ": level " + std::to_string(in.level) + " above " +
                                   std::to_string(kMaxChunkLevel));
  if (!chunks_.empty() && in.level < chunks_.back().level)
    return Status::InvalidArgument(where + ": level " + std::to_string(in.level) +
                                   " after level " + std::to_string(chunks_.back().level) +
                                   " (chunks must be added level by level)");
  if (stored.size() != in.stored_size)
    return Status::InvalidArgument(where + ": " + std::to_string(stored.size()) +
                                   " stored bytes but stored_size " +
                                   std::to_string(in.stored_size));
  if (Status s = CheckChunkInfo(in, where); !s.ok())
    return Status::InvalidArgument(s.message());
  if (Crc32c(stored) != in.crc32c)
    return Status::InvalidArgument(where + ": stored bytes do not match crc32c " + Hex(in.crc32c));
  ChunkInfo info = in;
  info.index = index;
  info.offset = 0;  // fixed by FinishToBytes
  chunks_.push_back(info);
  stored_.emplace_back(stored.begin(), stored.end());
  stored_bytes_ += info.stored_size;
  return Status::Ok();
}

StatusOr<std::vector<uint8_t>> ModelWriter::FinishToBytes(
    std::span<const uint8_t> header_message) {
  std::vector<std::span<const uint8_t>> spans;
  spans.reserve(stored_.size());
  for (const auto& s : stored_) spans.emplace_back(s);
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes,
                      AssembleModelFile(kind_, header_message, chunks_, spans));
  uint64_t offset = DataOffset(header_message.size(), chunks_.size());
  for (auto& c : chunks_) {
    c.offset = offset;
    offset += c.stored_size;
  }
  return bytes;
}

Status ModelWriter::Finish(const std::string& path, std::span<const uint8_t> header_message) {
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, FinishToBytes(header_message));
  AtomicFileWriter w;
  LF_RETURN_IF_ERROR(w.Open(path));
  LF_RETURN_IF_ERROR(w.Append(bytes));
  return w.Commit();
}

StatusOr<std::vector<uint8_t>> AssembleModelFile(
    ModelKind kind, std::span<const uint8_t> header_message, const std::vector<ChunkInfo>& chunks,
    const std::vector<std::span<const uint8_t>>& stored_chunks) {
  if (!IsValidKind(static_cast<uint32_t>(kind)))
    return Status::InvalidArgument("unknown model kind " +
                                   std::to_string(static_cast<uint32_t>(kind)));
  LF_RETURN_IF_ERROR(CheckHeaderMessage(kind, header_message));
  if (chunks.size() != stored_chunks.size())
    return Status::InvalidArgument(std::to_string(chunks.size()) + " chunk infos but " +
                                   std::to_string(stored_chunks.size()) + " stored chunks");
  if (chunks.size() > kMaxChunkCount)
    return Status::InvalidArgument(std::to_string(chunks.size()) + " chunks exceed the limit of " +
                                   std::to_string(kMaxChunkCount));
  uint64_t total = DataOffset(header_message.size(), chunks.size());
  for (size_t i = 0; i < chunks.size(); ++i) {
    const ChunkInfo& c = chunks[i];
    const std::string where = ChunkName(static_cast<uint32_t>(i));
    if (c.index != i)
      return Status::InvalidArgument(where + ": has index " + std::to_string(c.index));
    if (i > 0 && c.level < chunks[i - 1].level)
      return Status::InvalidArgument(where + ": level " + std::to_string(c.level) +
                                     " after level " + std::to_string(chunks[i - 1].level));
    if (Status s = CheckChunkInfo(c, where); !s.ok()) return Status::InvalidArgument(s.message());
    if (stored_chunks[i].size() != c.stored_size)
      return Status::InvalidArgument(where + ": " + std::to_string(stored_chunks[i].size()) +
                                     " stored bytes but stored_size " +
                                     std::to_string(c.stored_size));
    uint32_t crc = Crc32c(stored_chunks[i]);
    if (crc != c.crc32c)
      return Status::InvalidArgument(where + ": checksum mismatch (info " + Hex(c.crc32c) +
                                     ", bytes " + Hex(crc) + ")");
    total += c.stored_size;
  }
  if (total > kMaxFileSize)
    return Status::InvalidArgument("file of " + std::to_string(total) +
                                   " bytes exceeds the limit of " + std::to_string(kMaxFileSize));
  return Serialize(kind, header_message, chunks, stored_chunks);
}

// ---- Reader -----------------------------------------------------------------

StatusOr<ModelReader> ModelReader::Open(const std::string& path) {
  ModelReader r;
  r.name_ = path;
  LF_ASSIGN_OR_RETURN(r.map_, MappedFile::Open(path));
  r.bytes_ = r.map_.bytes();
  return Parse(std::move(r));
}

StatusOr<ModelReader> ModelReader::FromBytes(std::vector<uint8_t> bytes, std::string name) {
  ModelReader r;
  r.name_ = std::move(name);
  r.owned_ = std::move(bytes);
  r.bytes_ = r.owned_;
  return Parse(std::move(r));
}

StatusOr<ModelReader> ModelReader::Parse(ModelReader r) {
  const std::string& nm = r.name_;
  auto bad = [&](const std::string& m) { return Status::Corruption(nm + ": " + m); };
  const std::span<const uint8_t> b = r.bytes_;
  const uint64_t size = b.size();
  if (size < kFixedHeaderSize)
    return bad("file of " + std::to_string(size) + " bytes is shorter than the " +
               std::to_string(kFixedHeaderSize) + "-byte fixed header");
  const uint8_t* f = b.data();
  if (std::memcmp(f + kOffMagic, kMagic, sizeof kMagic) != 0)
    return bad("bad magic (not a light-field model file)");
  const uint32_t version = Get32(f + kOffVersion);
  if (version != kFormatVersion)
    return bad("unsupported format version " + std::to_string(version) + " (this build reads " +
               std::to_string(kFormatVersion) + ")");
  const uint32_t kind = Get32(f + kOffKind);
  if (!IsValidKind(kind)) return bad("unknown model kind " + std::to_string(kind));
  if (Get32(f + kOffFixedHeaderSize) != kFixedHeaderSize)
    return bad("fixed header size " + std::to_string(Get32(f + kOffFixedHeaderSize)) + " != " +
               std::to_string(kFixedHeaderSize));
  if (Get32(f + kOffTableEntrySize) != kChunkEntrySize)
    return bad("chunk table entry size " + std::to_string(Get32(f + kOffTableEntrySize)) +
               " != " + std::to_string(kChunkEntrySize));
  if (Get32(f + kOffReserved) != 0) return bad("reserved fixed-header field is not zero");
  const uint32_t header_size = Get32(f + kOffHeaderSize);
  const uint32_t n = Get32(f + kOffChunkCount);
  const uint64_t data_offset = Get64(f + kOffDataOffset);
  const uint64_t file_size = Get64(f + kOffFileSize);
  const uint64_t stored_total = Get64(f + kOffStoredTotal);
  if (header_size > kMaxHeaderSize)
    return bad("model header size " + std::to_string(header_size) + " exceeds the limit of " +
               std::to_string(kMaxHeaderSize));
  if (n > kMaxChunkCount)
    return bad("chunk count " + std::to_string(n) + " exceeds the limit of " +
               std::to_string(kMaxChunkCount));
  if (file_size != size)
    return bad("header says " + std::to_string(file_size) + " bytes but the file has " +
               std::to_string(size) + " (truncated or extended)");
  if (data_offset != DataOffset(header_size, n))
    return bad("data offset " + std::to_string(data_offset) + " != " +
               std::to_string(DataOffset(header_size, n)) + " implied by the header and table sizes");
  if (data_offset > size)
    return bad("header and chunk table (" + std::to_string(data_offset) +
               " bytes) extend past the end of the file (" + std::to_string(size) + " bytes)");
  if (stored_total != size - data_offset)
    return bad("stored chunk total " + std::to_string(stored_total) + " != " +
               std::to_string(size - data_offset) + " bytes after the chunk table");
  uint32_t hcrc = Crc32c(f, kOffHeaderCrc);
  hcrc = Crc32c(f + kFixedHeaderSize, header_size, hcrc);
  if (hcrc != Get32(f + kOffHeaderCrc))
    return bad("header checksum mismatch (stored " + Hex(Get32(f + kOffHeaderCrc)) +
               ", computed " + Hex(hcrc) + ")");
  const uint8_t* table = f + kFixedHeaderSize + header_size;
  const uint64_t table_bytes = uint64_t{n} * kChunkEntrySize;
  const uint32_t tcrc = Crc32c(table, table_bytes);
  if (tcrc != Get32(table + table_bytes))
    return bad("chunk table checksum mismatch (stored " + Hex(Get32(table + table_bytes)) +
               ", computed " + Hex(tcrc) + ")");

  auto header = std::make_unique<ModelHeader>();
  if (!header->ParseFromArray(f + kFixedHeaderSize, static_cast<int>(header_size)))
    return bad("model header does not parse as lf.model.ModelHeader");
  if (static_cast<uint32_t>(header->kind()) != kind)
    return bad("model header kind " + std::to_string(header->kind()) +
               " differs from the fixed header's kind " + std::to_string(kind));

  std::vector<ChunkInfo> chunks;
  chunks.reserve(n);  // n <= kMaxChunkCount and n entries fit in the file (checked above)
  uint64_t offset = data_offset;
  for (uint32_t i = 0; i < n; ++i) {
    const uint8_t* e = table + uint64_t{i} * kChunkEntrySize;
    const std::string where = ChunkName(i);
    ChunkInfo c;
    c.index = i;
    c.key = Get64(e + kEntKey);
    c.offset = Get64(e + kEntOffset);
    c.level = Get32(e + kEntLevel);
    c.stored_size = Get32(e + kEntStoredSize);
    c.raw_size = Get32(e + kEntRawSize);
    c.crc32c = Get32(e + kEntCrc);
    c.compression = static_cast<Compression>(e[kEntCompression]);
    for (size_t k = kEntReserved; k < kChunkEntrySize; ++k)
      if (e[k] != 0) return bad(where + ": reserved table bytes are not zero");
    LF_RETURN_IF_ERROR(CheckChunkInfo(c, where).WithContext(nm));
    if (c.offset != offset)
      return bad(where + ": offset " + std::to_string(c.offset) + " != " +
                 std::to_string(offset) + " (chunks must be contiguous and in order)");
    if (c.stored_size > size - offset)
      return bad(where + ": " + std::to_string(c.stored_size) + " bytes at offset " +
                 std::to_string(offset) + " extend past the end of the file (" +
                 std::to_string(size) + " bytes)");
    if (i > 0 && c.level < chunks.back().level)
      return bad(where + ": level " + std::to_string(c.level) + " after level " +
                 std::to_string(chunks.back().level));
    offset += c.stored_size;
    chunks.push_back(c);
  }
  if (offset != size)
    return bad("chunks end at " + std::to_string(offset) + " but the file has " +
               std::to_string(size) + " bytes");
  r.kind_ = static_cast<ModelKind>(kind);
  r.header_size_ = header_size;
  r.header_ = std::move(header);
  r.chunks_ = std::move(chunks);
  return r;
}

std::span<const uint8_t> ModelReader::header_message() const {
  return bytes_.subspan(kFixedHeaderSize, header_size_);
}

std::span<const uint8_t> ModelReader::stored_chunk(uint32_t i) const {
  const ChunkInfo& c = chunks_[i];
  return bytes_.subspan(c.offset, c.stored_size);
}

Status ModelReader::VerifyChunk(uint32_t i) const {
  if (i >= chunks_.size())
    return Status::InvalidArgument(name_ + ": chunk " + std::to_string(i) + " of " +
                                   std::to_string(chunks_.size()));
  uint32_t crc = Crc32c(stored_chunk(i));
  if (crc != chunks_[i].crc32c)
    return Status::Corruption(name_ + ": " + ChunkName(i) + ": checksum mismatch (stored " +
                              Hex(chunks_[i].crc32c) + ", computed " + Hex(crc) + ")");
  return Status::Ok();
}

StatusOr<std::vector<uint8_t>> ModelReader::ReadChunk(uint32_t i) const {
  if (i >= chunks_.size())
    return Status::InvalidArgument(name_ + ": chunk " + std::to_string(i) + " of " +
                                   std::to_string(chunks_.size()));
  return Decode(nullptr, chunks_[i], stored_chunk(i), kMaxChunkRawSize, name_ + ": " + ChunkName(i));
}

Status ModelReader::VerifyAll() const {
  for (uint32_t i = 0; i < chunks_.size(); ++i) LF_RETURN_IF_ERROR(VerifyChunk(i));
  return Status::Ok();
}

StatusOr<std::vector<uint8_t>> DecodeChunk(const ChunkInfo& info, std::span<const uint8_t> stored,
                                           uint32_t max_raw_size) {
  return Decode(nullptr, info, stored, max_raw_size, ChunkName(info.index));
}

// ---- ChunkDecoder -------------------------------------------------------------

ChunkDecoder::ChunkDecoder() : dctx_(ZSTD_createDCtx()) {}

ChunkDecoder::~ChunkDecoder() { ZSTD_freeDCtx(dctx_); }

ChunkDecoder::ChunkDecoder(ChunkDecoder&& o) noexcept : dctx_(std::exchange(o.dctx_, nullptr)) {}

ChunkDecoder& ChunkDecoder::operator=(ChunkDecoder&& o) noexcept {
  if (this != &o) {
    ZSTD_freeDCtx(dctx_);
    dctx_ = std::exchange(o.dctx_, nullptr);
  }
  return *this;
}

StatusOr<std::vector<uint8_t>> ChunkDecoder::Decode(const ChunkInfo& info,
                                                    std::span<const uint8_t> stored,
                                                    uint32_t max_raw_size) {
  return codec::Decode(dctx_, info, stored, max_raw_size, ChunkName(info.index));
}

Status ChunkDecoder::DecodeInto(const ChunkInfo& info, std::span<const uint8_t> stored,
                                std::span<uint8_t> out, uint32_t max_raw_size) {
  const std::string where = ChunkName(info.index);
  LF_RETURN_IF_ERROR(CheckStored(info, stored, max_raw_size, where));
  if (out.size() != info.raw_size)
    return Status::InvalidArgument(where + ": output of " + std::to_string(out.size()) +
                                   " bytes for a raw size of " + std::to_string(info.raw_size));
  return Expand(dctx_, info, stored, out.data(), where);
}

}  // namespace lf::codec
