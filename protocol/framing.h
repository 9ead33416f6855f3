// Framing of the wire protocol: Protobuf's standard length-delimited form, a
// varint32 byte count followed by that many bytes of one envelope message.
//
//   frame = varint32(n) . n bytes          n <= the receiver's limit
//   varint32: 1..5 bytes, 7 bits each, least significant group first, the high
//             bit of every byte but the last set; the 5th byte may hold only the
//             top 4 bits (values above 2^32 - 1 are malformed)
//
// FrameDecoder is incremental (after the Asio HTTP parser): bytes go in as they
// arrive, and Next() answers a frame, "need more" or an error. The limit is
// checked on the length prefix, before any buffer grows to hold the frame.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "common/util/status.h"

namespace google::protobuf {
class MessageLite;
}

namespace lf::proto {

// Protocol versions (protocol/README.md): 1, StreamStart carries the whole
// model header; 2, a 2SP stream's StreamStart may hold back the header's
// codebooks (StreamStart.header_rest_bytes), sent in a HeaderRest before the
// first chunk of level 1. A server speaks every version from
// kMinProtocolVersion to kProtocolVersion, the one the Hello names.
inline constexpr uint32_t kProtocolVersion1 = 1;
inline constexpr uint32_t kProtocolVersion2 = 2;
inline constexpr uint32_t kMinProtocolVersion = kProtocolVersion1;
inline constexpr uint32_t kProtocolVersion = kProtocolVersion2;
inline constexpr size_t kMaxVarint32Bytes = 5;

// Bytes of varint32(n).
size_t Varint32Size(uint32_t n);
// Writes varint32(n) at p (room for kMaxVarint32Bytes) and returns the end.
uint8_t* WriteVarint32(uint32_t n, uint8_t* p);
void AppendVarint32(uint32_t n, std::string* out);

// Appends the frame of `message` to `out`. InvalidArgument if the serialized
// message is larger than `max_frame_bytes`.
Status AppendFrame(const google::protobuf::MessageLite& message, size_t max_frame_bytes, std::string* out);

class FrameDecoder {
 public:
  enum class Result { kFrame, kNeedMore, kError };

  // REQUIRES: max_frame_bytes < 2^32.
  explicit FrameDecoder(size_t max_frame_bytes, size_t initial_capacity = 2048);

  // Room for at least `min_bytes` (at most what the current frame can still
  // need, so a huge length prefix never grows the buffer); fill it, then Commit.
  std::span<uint8_t> Prepare(size_t min_bytes = 1);
  void Commit(size_t n);
  // Copies `bytes` in (for callers that do not read into Prepare()'s span).
  void Append(std::span<const uint8_t> bytes);

  // kFrame: *frame is the next frame's payload, valid until the next call of
  // any method. kError: status() says why; the decoder stays in error.
  Result Next(std::span<const uint8_t>* frame);

  // Called when the peer closed: OK if no partial frame is buffered, otherwise
  // Corruption naming how much of what was missing.
  Status Finish() const;

  const Status& status() const { return status_; }
  // Bytes of an incomplete frame (or prefix) are buffered.
  bool InPartialFrame() const { return end_ > begin_; }
  size_t buffered_bytes() const { return end_ - begin_; }
  size_t capacity() const { return cap_; }
  size_t max_frame_bytes() const { return max_frame_; }
  // Frees the buffer while nothing is buffered (keeps idle sessions small).
  void ShrinkIfIdle();

 private:
  enum class Prefix { kComplete, kNeedMore, kError };
  // Parses the length prefix at begin_: kComplete sets *n and *prefix_len;
  // kError sets status_.
  Prefix ParsePrefix(uint32_t* n, size_t* prefix_len);
  // Makes the buffer hold at least `total` bytes from begin_ (moving the
  // buffered bytes to the front, or into a larger buffer, only when needed).
  void Reserve(size_t total);

  size_t max_frame_;
  size_t initial_capacity_;
  // Not value-initialised: the bytes past end_ are only ever written (by the
  // caller's read into Prepare()'s span or Append) before they are read.
  std::unique_ptr<uint8_t[]> buf_;
  size_t cap_ = 0;
  size_t begin_ = 0, end_ = 0;
  bool consumed_last_ = false;  // the previous Next() returned a frame at begin_
  size_t last_frame_size_ = 0;
  Status status_;
};

}  // namespace lf::proto

namespace lf::proto {

class Chunk;

// Zero-copy chunk frames: the bytes of a complete frame holding
// ServerMessage{chunk = meta + data} except `data` itself, which the caller
// sends right after (e.g. straight from a memory map). `meta` must not have
// its data field set. The result equals AppendFrame of the full message.
void AppendChunkFrameHeader(const Chunk& meta, size_t data_size, std::string* out);

}  // namespace lf::proto
