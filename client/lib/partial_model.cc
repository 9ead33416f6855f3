#include "client/lib/partial_model.h"

#include <sys/mman.h>

#include <chrono>
#include <cstdio>
#include <cstring>

#include "common/util/checksum.h"
#include "protocol/validate.h"

namespace lf::client {

StatusOr<std::shared_ptr<PartialModel>> PartialModel::Create(const proto::StreamStart& s) {
  std::shared_ptr<PartialModel> m(new PartialModel());
  if (s.kind() != proto::MODEL_KIND_TWO_SPHERE && s.kind() != proto::MODEL_KIND_SPHERE_PLANE) {
    return Status::Corruption("stream_start: unknown model kind " + std::to_string(s.kind()));
  }
  m->name_ = s.model();
  m->kind_ = static_cast<codec::ModelKind>(s.kind());
  m->fingerprint_ = s.fingerprint();
  m->header_bytes_.assign(s.header().begin(), s.header().end());
  if (!m->header_.ParseFromArray(s.header().data(), static_cast<int>(s.header().size()))) {
    return Status::Corruption("stream_start: the model header does not parse");
  }
  if (static_cast<uint32_t>(m->header_.kind()) != static_cast<uint32_t>(s.kind())) {
    return Status::Corruption("stream_start: the model header's kind differs from the stream's");
  }
  uint64_t total = 0;
  for (uint32_t n : s.chunks_per_level()) total += n;
  if (total != s.chunk_count() || s.chunks_per_level_size() == 0 || s.chunks_per_level_size() > 256) {
    return Status::Corruption("stream_start: chunks_per_level does not add up to chunk_count");
  }
  m->chunks_per_level_.assign(s.chunks_per_level().begin(), s.chunks_per_level().end());
  m->level_begin_.assign(m->chunks_per_level_.size() + 1, 0);
  m->level_of_.reserve(s.chunk_count());
  for (size_t l = 0; l < m->chunks_per_level_.size(); ++l) {
    m->level_begin_[l + 1] = m->level_begin_[l] + m->chunks_per_level_[l];
    m->level_of_.insert(m->level_of_.end(), m->chunks_per_level_[l], static_cast<uint8_t>(l));
  }
  m->chunks_.resize(s.chunk_count());
  m->held_per_level_.assign(m->chunks_per_level_.size(), 0);
  return m;
}

namespace {

constexpr size_t kHugePage = 2u << 20;
constexpr size_t kBlockBytes = 4u << 20;

// An anonymous mapping aligned to 2 MiB (so transparent huge pages can back
// it), unmapped when the last chunk in it goes.
std::shared_ptr<void> MapBlock(size_t bytes) {
  size_t span = bytes + kHugePage;
  void* p = ::mmap(nullptr, span, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (p == MAP_FAILED) return nullptr;
  auto base = reinterpret_cast<uintptr_t>(p);
  uintptr_t aligned = (base + kHugePage - 1) & ~(kHugePage - 1);
  if (aligned > base) ::munmap(p, aligned - base);
  size_t tail = (base + span) - (aligned + bytes);
  if (tail > 0) ::munmap(reinterpret_cast<void*>(aligned + bytes), tail);
#ifdef MADV_HUGEPAGE
  ::madvise(reinterpret_cast<void*>(aligned), bytes, MADV_HUGEPAGE);
#endif
  return std::shared_ptr<void>(reinterpret_cast<void*>(aligned), [bytes](void* q) { ::munmap(q, bytes); });
}

}  // namespace

std::span<uint8_t> PartialModel::Allocate(size_t n, std::shared_ptr<const void>* block) {
  n = std::max<size_t>(64, (n + 63) & ~size_t{63});  // cache-line aligned slices, never empty
  if (n > block_left_) {
    size_t size = std::max(kBlockBytes, (n + kHugePage - 1) & ~(kHugePage - 1));
    std::shared_ptr<void> b = MapBlock(size);
    if (!b) return {};
    if (n > kBlockBytes / 2) {  // a big one gets its own block; the current one stays open
      *block = b;
      return {static_cast<uint8_t*>(b.get()), n};
    }
    block_ = std::move(b);
    block_next_ = static_cast<uint8_t*>(block_.get());
    block_left_ = size;
  }
  std::span<uint8_t> out(block_next_, n);
  block_next_ += n;
  block_left_ -= n;
  *block = block_;
  return out;
}

Status PartialModel::Insert(const proto::Chunk& c) {
  return Insert(c, {reinterpret_cast<const uint8_t*>(c.data().data()), c.data().size()});
}

Status PartialModel::Insert(const proto::Chunk& c, std::span<const uint8_t> data) {
  if (c.index() >= chunk_count()) {
    return Status::Corruption("chunk " + std::to_string(c.index()) + " is beyond the model's " +
                              std::to_string(chunk_count()) + " chunks");
  }
  if (c.level() != level_of_[c.index()]) {
    return Status::Corruption("chunk " + std::to_string(c.index()) + " says level " + std::to_string(c.level()) +
                              " but its index is in level " + std::to_string(level_of_[c.index()]));
  }
  if (has_chunk(c.index())) return Status::InvalidArgument("chunk " + std::to_string(c.index()) + " received twice");
  auto rc = std::make_shared<ReceivedChunk>();
  codec::ChunkInfo& info = rc->info;
  info.index = c.index();
  info.level = c.level();
  info.key = c.key();
  info.offset = c.offset();
  info.stored_size = static_cast<uint32_t>(data.size());
  info.raw_size = c.raw_size();
  info.crc32c = c.crc32c();
  info.compression = static_cast<codec::Compression>(c.compression());
  {
    std::lock_guard<std::mutex> lock(insert_mu_);
    const bool compressed = info.compression != codec::Compression::kNone;
    if (compressed && info.raw_size > codec::kMaxChunkRawSize) {
      return decoder_.Decode(info, data).status();  // the exact error, before any allocation
    }
    // The declared raw size is capped before the arena gives it room.
    if (Status cap = proto::CheckChunkRawSize(info.raw_size, data.size(), c.compression(), proto::ServerLimits{});
        compressed && !cap.ok()) {
      return Status::Corruption("chunk " + std::to_string(info.index) + ": " + cap.message());
    }
    const size_t stored_room = (data.size() + 63) & ~size_t{63};
    std::span<uint8_t> mem = Allocate(stored_room + (compressed ? info.raw_size : 0), &rc->memory);
    if (mem.data() == nullptr) return Status::ResourceExhausted("chunk " + std::to_string(info.index) + ": out of memory");
    if (!data.empty()) std::memcpy(mem.data(), data.data(), data.size());
    rc->stored = mem.first(data.size());
    if (!compressed) {
      // The same checks (and words) as codec::DecodeChunk, without its copy.
      uint32_t crc = Crc32c(rc->stored);
      if (crc != info.crc32c) {
        char buf[96];
        std::snprintf(buf, sizeof buf, ": checksum mismatch (stored 0x%08x, computed 0x%08x)", info.crc32c, crc);
        return Status::Corruption("chunk " + std::to_string(info.index) + buf);
      }
      if (info.raw_size != info.stored_size) {
        return Status::Corruption("chunk " + std::to_string(info.index) + ": uncompressed chunk with raw size " +
                                  std::to_string(info.raw_size) + " != stored size " +
                                  std::to_string(info.stored_size));
      }
    } else {
      std::span<uint8_t> raw = mem.subspan(stored_room, info.raw_size);
      LF_RETURN_IF_ERROR(decoder_.DecodeInto(info, rc->stored, raw));
      rc->decoded = raw;
    }
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (chunks_[c.index()]) return Status::InvalidArgument("chunk " + std::to_string(c.index()) + " received twice");
    chunks_[c.index()] = std::move(rc);
    ++held_per_level_[c.level()];
    ++held_;
    ++version_;
  }
  changed_.notify_all();
  return Status::Ok();
}

uint32_t PartialModel::held_in_level(uint32_t level) const {
  std::lock_guard<std::mutex> lock(mu_);
  return level < levels() ? held_per_level_[level] : 0;
}

bool PartialModel::level_complete(uint32_t level) const {
  std::lock_guard<std::mutex> lock(mu_);
  return level < levels() && held_per_level_[level] == chunks_per_level_[level];
}

uint32_t PartialModel::complete_levels() const {
  std::lock_guard<std::mutex> lock(mu_);
  uint32_t l = 0;
  while (l < levels() && held_per_level_[l] == chunks_per_level_[l]) ++l;
  return l;
}

uint32_t PartialModel::held_chunks() const {
  std::lock_guard<std::mutex> lock(mu_);
  return held_;
}

bool PartialModel::has_chunk(uint32_t index) const {
  std::lock_guard<std::mutex> lock(mu_);
  return index < chunks_.size() && chunks_[index] != nullptr;
}

std::shared_ptr<const ReceivedChunk> PartialModel::chunk(uint32_t index) const {
  std::lock_guard<std::mutex> lock(mu_);
  return index < chunks_.size() ? chunks_[index] : nullptr;
}

std::vector<std::shared_ptr<const ReceivedChunk>> PartialModel::level_chunks(uint32_t level) const {
  std::vector<std::shared_ptr<const ReceivedChunk>> out;
  if (level >= levels()) return out;
  std::lock_guard<std::mutex> lock(mu_);
  for (uint32_t i = level_begin_[level]; i < level_begin_[level + 1]; ++i) {
    if (chunks_[i]) out.push_back(chunks_[i]);
  }
  return out;
}

std::string PartialModel::HeldBitmap() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::string bits((chunks_.size() + 7) / 8, '\0');
  for (size_t i = 0; i < chunks_.size(); ++i) {
    if (chunks_[i]) bits[i >> 3] = static_cast<char>(bits[i >> 3] | (1 << (i & 7)));
  }
  return bits;
}

uint64_t PartialModel::version() const {
  std::lock_guard<std::mutex> lock(mu_);
  return version_;
}

uint64_t PartialModel::WaitForChange(uint64_t seen, int timeout_ms) const {
  std::unique_lock<std::mutex> lock(mu_);
  changed_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return version_ > seen; });
  return version_;
}

StatusOr<std::vector<uint8_t>> PartialModel::AssembleFile() const {
  std::vector<std::shared_ptr<const ReceivedChunk>> all;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (held_ != chunks_.size()) {
      return Status::InvalidArgument("model '" + name_ + "' is incomplete: " + std::to_string(held_) + " of " +
                                     std::to_string(chunks_.size()) + " chunks");
    }
    all = chunks_;
  }
  std::vector<codec::ChunkInfo> infos;
  std::vector<std::span<const uint8_t>> stored;
  infos.reserve(all.size());
  stored.reserve(all.size());
  for (const auto& c : all) {
    infos.push_back(c->info);
    stored.push_back(c->stored_bytes());
  }
  return codec::AssembleModelFile(kind_, header_bytes_, infos, stored);
}

}  // namespace lf::client
