// The StreamStart frame built around the model header's bytes (no copy) is
// byte for byte the frame Protobuf makes of the whole message.
#include "server/lfserve/stream_start_frame.h"

#include <gtest/gtest.h>

#include "protocol/framing.h"

namespace lf::serve {
namespace {

std::string Split(const proto::StreamStart& start, const std::string& header) {
  std::string head, tail;
  AppendStreamStartFrame(start, {reinterpret_cast<const uint8_t*>(header.data()), header.size()}, &head, &tail);
  return head + header + tail;
}

std::string Whole(proto::StreamStart start, const std::string& header) {
  proto::ServerMessage m;
  start.set_header(header);
  *m.mutable_stream_start() = start;
  std::string f;
  EXPECT_TRUE(proto::AppendFrame(m, UINT32_MAX, &f).ok());
  return f;
}

TEST(StreamStartFrame, ByteIdenticalToProtobuf) {
  proto::StreamStart s;
  s.set_stream_id(300);
  s.set_model("spheres-L2");
  s.set_kind(proto::MODEL_KIND_TWO_SPHERE);
  s.set_fingerprint(0x0123456789abcdefull);
  s.set_chunk_count(421);
  for (uint32_t n : {1u, 20u, 400u}) s.add_chunks_per_level(n);
  s.set_max_level(2);
  s.set_chunks_to_send(401);
  // Header sizes around the varint steps (1, 2 and 3 bytes of length), and none.
  for (size_t n : {0, 1, 127, 128, 16383, 16384, 49934, 200000}) {
    std::string header(n, '\0');
    for (size_t i = 0; i < n; ++i) header[i] = static_cast<char>(i * 31 + 7);
    EXPECT_EQ(Split(s, header), Whole(s, header)) << n;
  }
  // A stream that sends nothing: zero fields after the header are omitted too.
  proto::StreamStart empty;
  empty.set_stream_id(1);
  EXPECT_EQ(Split(empty, "hdr"), Whole(empty, "hdr"));
  EXPECT_EQ(Split(empty, ""), Whole(empty, ""));
  // And the result parses back to the same message.
  std::string f = Split(s, "abc");
  proto::FrameDecoder d(1 << 20, 64);
  std::span<uint8_t> room = d.Prepare(f.size());
  std::copy(f.begin(), f.end(), room.begin());
  d.Commit(f.size());
  std::span<const uint8_t> frame;
  ASSERT_EQ(d.Next(&frame), proto::FrameDecoder::Result::kFrame);
  proto::ServerMessage m;
  ASSERT_TRUE(m.ParseFromArray(frame.data(), static_cast<int>(frame.size())));
  EXPECT_EQ(m.stream_start().header(), "abc");
  EXPECT_EQ(m.stream_start().chunks_per_level_size(), 3);
  EXPECT_EQ(m.stream_start().chunks_to_send(), 401u);
}

}  // namespace
}  // namespace lf::serve
