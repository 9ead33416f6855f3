#include "protocol/framing.h"

#include <algorithm>
#include <cstring>

#include <google/protobuf/message_lite.h>

#include "protocol/lfproto.pb.h"

namespace lf::proto {

size_t Varint32Size(uint32_t n) {
  size_t s = 1;
  while (n >= 0x80) {
    n >>= 7;
    ++s;
  }
  return s;
}

uint8_t* WriteVarint32(uint32_t n, uint8_t* p) {
  while (n >= 0x80) {
    *p++ = static_cast<uint8_t>(n | 0x80);
    n >>= 7;
  }
  *p++ = static_cast<uint8_t>(n);
  return p;
}

void AppendVarint32(uint32_t n, std::string* out) {
  uint8_t tmp[kMaxVarint32Bytes];
  uint8_t* e = WriteVarint32(n, tmp);
  out->append(reinterpret_cast<const char*>(tmp), e - tmp);
}

Status AppendFrame(const google::protobuf::MessageLite& message, size_t max_frame_bytes, std::string* out) {
  size_t n = message.ByteSizeLong();
  if (n > max_frame_bytes || n > UINT32_MAX) {
    return Status::InvalidArgument("message of " + std::to_string(n) + " bytes exceeds the frame limit of " +
                                   std::to_string(max_frame_bytes) + " bytes");
  }
  AppendVarint32(static_cast<uint32_t>(n), out);
  size_t at = out->size();
  out->resize(at + n);
  if (!message.SerializeWithCachedSizesToArray(reinterpret_cast<uint8_t*>(out->data() + at))) {
    out->resize(at);
    return Status::Internal("message does not serialize");
  }
  return Status::Ok();
}

FrameDecoder::FrameDecoder(size_t max_frame_bytes, size_t initial_capacity)
    : max_frame_(std::min<size_t>(max_frame_bytes, UINT32_MAX)),
      initial_capacity_(std::max<size_t>(initial_capacity, kMaxVarint32Bytes)) {}

FrameDecoder::Prefix FrameDecoder::ParsePrefix(uint32_t* n, size_t* prefix_len) {
  uint32_t v = 0;
  size_t avail = end_ - begin_;
  for (size_t i = 0; i < kMaxVarint32Bytes; ++i) {
    if (i >= avail) return Prefix::kNeedMore;
    uint8_t b = buf_[begin_ + i];
    if (i == kMaxVarint32Bytes - 1) {
      if (b & 0x80) {
        status_ = Status::Corruption("frame length prefix is longer than 5 bytes");
        return Prefix::kError;
      }
      if (b > 0x0F) {
        status_ = Status::Corruption("frame length prefix exceeds 32 bits");
        return Prefix::kError;
      }
    }
    v |= static_cast<uint32_t>(b & 0x7F) << (7 * i);
    if (!(b & 0x80)) {
      *n = v;
      *prefix_len = i + 1;
      return Prefix::kComplete;
    }
  }
  return Prefix::kNeedMore;  // unreachable
}

void FrameDecoder::Reserve(size_t total) {
  size_t buffered = end_ - begin_;
  if (begin_ + total <= cap_) return;  // room after what is buffered already
  if (total <= cap_) {                 // room once the buffered bytes move to the front
    std::memmove(buf_.get(), buf_.get() + begin_, buffered);
  } else {
    auto grown = std::make_unique_for_overwrite<uint8_t[]>(total);
    if (buffered > 0) std::memcpy(grown.get(), buf_.get() + begin_, buffered);
    buf_ = std::move(grown);
    cap_ = total;
  }
  begin_ = 0;
  end_ = buffered;
}

std::span<uint8_t> FrameDecoder::Prepare(size_t min_bytes) {
  if (consumed_last_) {
    begin_ += last_frame_size_;
    consumed_last_ = false;
  }
  if (begin_ == end_) begin_ = end_ = 0;
  // The most this frame can still need, so a prefix never grows the buffer past
  // its own (already limit-checked) size.
  size_t target = initial_capacity_;
  uint32_t n = 0;
  size_t plen = 0;
  if (status_.ok() && end_ > begin_) {
    Status saved = status_;
    Prefix r = ParsePrefix(&n, &plen);
    if (r == Prefix::kComplete && n <= max_frame_) target = std::max(target, plen + n);
    if (r == Prefix::kError) status_ = saved;  // reported by Next()
  }
  size_t buffered = end_ - begin_;
  target = std::max(target, std::min(buffered + min_bytes, kMaxVarint32Bytes + max_frame_));
  Reserve(target);
  return {buf_.get() + end_, cap_ - end_};
}

void FrameDecoder::Commit(size_t n) { end_ = std::min(end_ + n, cap_); }

void FrameDecoder::Append(std::span<const uint8_t> bytes) {
  while (!bytes.empty()) {
    std::span<uint8_t> room = Prepare(bytes.size());
    size_t k = std::min(room.size(), bytes.size());
    if (k == 0) {
      // Prepare caps the buffer at one frame, and what is buffered (Next not yet
      // called) already fills it: the caller holds these bytes anyway, so grow
      // the buffer to keep them (dropping them lost frames).
      Reserve(end_ - begin_ + bytes.size());
      room = {buf_.get() + end_, bytes.size()};
      k = bytes.size();
    }
    std::memcpy(room.data(), bytes.data(), k);
    Commit(k);
    bytes = bytes.subspan(k);
  }
}

FrameDecoder::Result FrameDecoder::Next(std::span<const uint8_t>* frame) {
  if (!status_.ok()) return Result::kError;
  if (consumed_last_) {
    begin_ += last_frame_size_;
    consumed_last_ = false;
  }
  if (begin_ == end_) {
    begin_ = end_ = 0;
    return Result::kNeedMore;
  }
  uint32_t n = 0;
  size_t plen = 0;
  Prefix r = ParsePrefix(&n, &plen);
  if (r == Prefix::kError) return Result::kError;
  if (r == Prefix::kNeedMore) return Result::kNeedMore;
  if (n > max_frame_) {
    status_ = Status::ResourceExhausted("frame of " + std::to_string(n) + " bytes exceeds the limit of " +
                                        std::to_string(max_frame_) + " bytes");
    return Result::kError;
  }
  if (end_ - begin_ < plen + n) return Result::kNeedMore;
  *frame = std::span<const uint8_t>(buf_.get() + begin_ + plen, n);
  consumed_last_ = true;
  last_frame_size_ = plen + n;
  return Result::kFrame;
}

Status FrameDecoder::Finish() const {
  if (!status_.ok()) return status_;
  size_t buffered = end_ - begin_;
  if (consumed_last_) buffered -= last_frame_size_;
  if (buffered == 0) return Status::Ok();
  const uint8_t* p = buf_.get() + begin_ + (consumed_last_ ? last_frame_size_ : 0);
  uint32_t v = 0;
  for (size_t i = 0; i < std::min(buffered, kMaxVarint32Bytes); ++i) {
    v |= static_cast<uint32_t>(p[i] & 0x7F) << (7 * i);
    if (!(p[i] & 0x80)) {
      return Status::Corruption("truncated frame: connection closed after " + std::to_string(buffered - i - 1) +
                                " of " + std::to_string(v) + " bytes");
    }
  }
  return Status::Corruption("truncated frame: connection closed inside the length prefix (" +
                            std::to_string(buffered) + " bytes)");
}

void FrameDecoder::ShrinkIfIdle() {
  if (consumed_last_) {
    begin_ += last_frame_size_;
    consumed_last_ = false;
  }
  if (begin_ == end_ && cap_ > initial_capacity_) {
    buf_.reset();
    cap_ = 0;
    begin_ = end_ = 0;
  }
}

void AppendChunkFrameHeader(const Chunk& meta, size_t data_size, std::string* out) {
  constexpr uint8_t kEnvelopeChunkTag = (ServerMessage::kChunkFieldNumber << 3) | 2;
  constexpr uint8_t kDataTag = (Chunk::kDataFieldNumber << 3) | 2;
  static_assert(ServerMessage::kChunkFieldNumber < 16 && Chunk::kDataFieldNumber < 16, "one-byte tags");
  size_t meta_size = meta.ByteSizeLong();
  size_t data_part = data_size == 0 ? 0 : 1 + Varint32Size(static_cast<uint32_t>(data_size)) + data_size;
  size_t chunk_len = meta_size + data_part;
  size_t envelope_len = 1 + Varint32Size(static_cast<uint32_t>(chunk_len)) + chunk_len;
  AppendVarint32(static_cast<uint32_t>(envelope_len), out);
  out->push_back(static_cast<char>(kEnvelopeChunkTag));
  AppendVarint32(static_cast<uint32_t>(chunk_len), out);
  size_t at = out->size();
  out->resize(at + meta_size);
  meta.SerializeWithCachedSizesToArray(reinterpret_cast<uint8_t*>(out->data() + at));
  if (data_size > 0) {
    out->push_back(static_cast<char>(kDataTag));
    AppendVarint32(static_cast<uint32_t>(data_size), out);
  }
}

}  // namespace lf::proto
