#include "client/lib/partial_model.h"

#include <chrono>
#include <cstdio>

#include "common/util/checksum.h"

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

Status PartialModel::Insert(proto::Chunk c) {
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
  info.stored_size = static_cast<uint32_t>(c.data().size());
  info.raw_size = c.raw_size();
  info.crc32c = c.crc32c();
  info.compression = static_cast<codec::Compression>(c.compression());
  rc->stored = std::move(*c.mutable_data());
  if (info.compression == codec::Compression::kNone) {
    // The same checks (and words) as codec::DecodeChunk, without its copy.
    uint32_t crc = Crc32c(rc->stored_bytes());
    if (crc != info.crc32c) {
      char buf[96];
      std::snprintf(buf, sizeof buf, ": checksum mismatch (stored 0x%08x, computed 0x%08x)", info.crc32c, crc);
      return Status::Corruption("chunk " + std::to_string(info.index) + buf);
    }
    if (info.raw_size != info.stored_size) {
      return Status::Corruption("chunk " + std::to_string(info.index) + ": uncompressed chunk with raw size " +
                                std::to_string(info.raw_size) + " != stored size " + std::to_string(info.stored_size));
    }
  } else {
    LF_ASSIGN_OR_RETURN(rc->decoded, codec::DecodeChunk(info, rc->stored_bytes()));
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
