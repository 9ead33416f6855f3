#include "client/lfload/chunk_peek.h"

#include <string>

#include "protocol/lfproto.pb.h"

namespace lf::load {
namespace {

constexpr uint8_t kChunkTag = (proto::ServerMessage::kChunkFieldNumber << 3) | 2;

// A bounded reader over the frame; every read reports truncation.
class Reader {
 public:
  Reader(const uint8_t* p, const uint8_t* end) : p_(p), end_(end) {}
  bool done() const { return p_ == end_; }
  const uint8_t* pos() const { return p_; }

  bool Varint(uint64_t* v) {
    uint64_t r = 0;
    for (int i = 0; i < 10; ++i) {
      if (p_ == end_) return false;
      uint8_t b = *p_++;
      if (i == 9 && b > 1) return false;  // more than 64 bits
      r |= static_cast<uint64_t>(b & 0x7F) << (7 * i);
      if (!(b & 0x80)) {
        *v = r;
        return true;
      }
    }
    return false;
  }
  bool Skip(uint64_t n) {
    if (n > static_cast<uint64_t>(end_ - p_)) return false;
    p_ += n;
    return true;
  }

 private:
  const uint8_t* p_;
  const uint8_t* end_;
};

Status Bad(const std::string& what) { return Status::Corruption("chunk frame: " + what); }

bool Fits32(uint64_t v) { return v <= UINT32_MAX; }

}  // namespace

bool IsChunkFrame(std::span<const uint8_t> frame) { return !frame.empty() && frame[0] == kChunkTag; }

StatusOr<ChunkView> PeekChunk(std::span<const uint8_t> frame, const proto::ServerLimits& limits) {
  if (!IsChunkFrame(frame)) return Bad("not a chunk message");
  Reader outer(frame.data() + 1, frame.data() + frame.size());
  uint64_t len = 0;
  if (!outer.Varint(&len)) return Bad("truncated length of the chunk message");
  const uint8_t* body = outer.pos();
  if (!outer.Skip(len)) {
    return Bad("chunk message of " + std::to_string(len) + " bytes is longer than the frame");
  }
  if (!outer.done()) return Bad("bytes after the chunk message in the envelope");

  ChunkView v;
  bool have_data = false;
  Reader r(body, body + len);
  while (!r.done()) {
    uint64_t tag = 0;
    if (!r.Varint(&tag)) return Bad("truncated field tag");
    uint64_t field = tag >> 3;
    uint32_t wire = static_cast<uint32_t>(tag & 7);
    if (field == 0) return Bad("field number 0");
    uint64_t x = 0;
    switch (wire) {
      case 0:  // varint
        if (!r.Varint(&x)) return Bad("truncated varint in field " + std::to_string(field));
        break;
      case 1:  // fixed64
        if (!r.Skip(8)) return Bad("truncated fixed64 in field " + std::to_string(field));
        break;
      case 5: {  // fixed32
        const uint8_t* p = r.pos();
        if (!r.Skip(4)) return Bad("truncated fixed32 in field " + std::to_string(field));
        x = uint64_t{p[0]} | (uint64_t{p[1]} << 8) | (uint64_t{p[2]} << 16) | (uint64_t{p[3]} << 24);
        break;
      }
      case 2: {  // length-delimited
        if (!r.Varint(&x)) return Bad("truncated length of field " + std::to_string(field));
        const uint8_t* p = r.pos();
        if (!r.Skip(x)) {
          return Bad("field " + std::to_string(field) + " of " + std::to_string(x) + " bytes runs past the message");
        }
        if (field == proto::Chunk::kDataFieldNumber) {
          if (x > limits.max_chunk_bytes) {
            return Status::InvalidArgument("chunk.data of " + std::to_string(x) + " bytes is over the limit of " +
                                           std::to_string(limits.max_chunk_bytes));
          }
          v.data = std::span<const uint8_t>(p, x);
          have_data = true;
        }
        continue;
      }
      default:
        return Bad("wire type " + std::to_string(wire) + " in field " + std::to_string(field));
    }
    // Scalars; the expected wire type per field (anything else is malformed).
    auto expect = [&](uint32_t want) -> Status {
      if (wire != want) return Bad("field " + std::to_string(field) + " has wire type " + std::to_string(wire));
      return Status::Ok();
    };
    auto u32 = [&](uint32_t* out, const char* name) -> Status {
      LF_RETURN_IF_ERROR(expect(0));
      if (!Fits32(x)) return Bad(std::string(name) + " does not fit 32 bits");
      *out = static_cast<uint32_t>(x);
      return Status::Ok();
    };
    switch (field) {
      case proto::Chunk::kStreamIdFieldNumber: LF_RETURN_IF_ERROR(u32(&v.stream_id, "stream_id")); break;
      case proto::Chunk::kIndexFieldNumber: LF_RETURN_IF_ERROR(u32(&v.index, "index")); break;
      case proto::Chunk::kLevelFieldNumber: LF_RETURN_IF_ERROR(u32(&v.level, "level")); break;
      case proto::Chunk::kKeyFieldNumber: LF_RETURN_IF_ERROR(expect(0)); v.key = x; break;
      case proto::Chunk::kOffsetFieldNumber: LF_RETURN_IF_ERROR(expect(0)); v.offset = x; break;
      case proto::Chunk::kRawSizeFieldNumber: LF_RETURN_IF_ERROR(u32(&v.raw_size, "raw_size")); break;
      case proto::Chunk::kCrc32CFieldNumber:
        LF_RETURN_IF_ERROR(expect(5));
        v.crc32c = static_cast<uint32_t>(x);
        break;
      case proto::Chunk::kCompressionFieldNumber: LF_RETURN_IF_ERROR(u32(&v.compression, "compression")); break;
      default: break;  // unknown scalar: skipped
    }
  }
  if (v.raw_size > limits.max_chunk_bytes) {
    return Status::InvalidArgument("chunk.raw_size " + std::to_string(v.raw_size) + " is over the limit of " +
                                   std::to_string(limits.max_chunk_bytes));
  }
  (void)have_data;  // an empty data field is legal (proto3 omits it)
  LF_RETURN_IF_ERROR(proto::CheckChunkRawSize(v.raw_size, v.data.size(), v.compression, limits));
  return v;
}

}  // namespace lf::load
