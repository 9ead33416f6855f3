// The StreamStart frame built around the model header's bytes (no copy) is
// byte for byte the frame Protobuf makes of the whole message.
#include "server/lfserve/stream_start_frame.h"

#include <random>

#include <gtest/gtest.h>

#include "common/codec/model_header.pb.h"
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


// Protocol 2's HeaderRest frame around the header's bytes equals Protobuf's.
TEST(HeaderRestFrame, ByteIdenticalToProtobuf) {
  for (uint32_t id : {0u, 1u, 300u, UINT32_MAX}) {
    for (size_t n : {0, 1, 127, 128, 16383, 16384, 49219, 200000}) {
      std::string rest(n, '\0');
      for (size_t i = 0; i < n; ++i) rest[i] = static_cast<char>(i * 13 + 5);
      std::string head;
      AppendHeaderRestFrame(id, n, &head);
      proto::ServerMessage m;
      m.mutable_header_rest()->set_stream_id(id);
      m.mutable_header_rest()->set_data(rest);
      std::string whole;
      ASSERT_TRUE(proto::AppendFrame(m, UINT32_MAX, &whole).ok());
      EXPECT_EQ(head + rest, whole) << id << " " << n;
    }
  }
}

std::string HeaderWithCodebooks(int codebooks, bool field_after) {
  model::ModelHeader h;
  h.set_kind(model::MODEL_KIND_TWO_SPHERE);
  h.set_name("m");
  h.set_max_level(2);
  for (uint64_t n : {3600u, 35792u, 517904u}) h.add_nodes_per_level(n);
  h.set_build_json("{}");
  h.set_params(std::string(40, 'p'));
  for (int i = 0; i < codebooks; ++i) {
    model::Codebook* c = h.add_codebooks();
    c->set_name("2sp_block_rgb_residual");
    c->set_dimension(48);
    c->set_count(100);
    c->set_data(std::string(4800, static_cast<char>(i + 1)));
  }
  std::string s = h.SerializeAsString();
  if (field_after) {
    model::ModelHeader tail;
    tail.set_scene("after the codebooks");  // field 3 written after field 10
    s += tail.SerializeAsString();
  }
  return s;
}

size_t Offset(uint32_t kind, const std::string& h) {
  return DeferredHeaderOffset(kind, {reinterpret_cast<const uint8_t*>(h.data()), h.size()});
}

TEST(DeferredHeaderOffset, CutsBeforeTrailingCodebooksOf2spOnly) {
  const uint32_t tsp = proto::MODEL_KIND_TWO_SPHERE, spp = proto::MODEL_KIND_SPHERE_PLANE;
  for (int n : {1, 2}) {
    std::string h = HeaderWithCodebooks(n, false);
    size_t cut = Offset(tsp, h);
    ASSERT_LT(cut, h.size());
    // The part before the cut is the header without its codebooks; the two
    // parts parse back to the whole header.
    model::ModelHeader head, whole;
    ASSERT_TRUE(head.ParseFromString(h.substr(0, cut)));
    EXPECT_EQ(head.codebooks_size(), 0);
    EXPECT_EQ(head.name(), "m");
    ASSERT_TRUE(whole.ParseFromString(h.substr(0, cut) + h.substr(cut)));
    EXPECT_EQ(whole.codebooks_size(), n);
    model::ModelHeader only;
    *only.mutable_codebooks() = whole.codebooks();
    EXPECT_EQ(h.substr(cut), only.SerializeAsString()) << "the cut is at the first codebook";
    EXPECT_EQ(Offset(spp, h), h.size());  // SPP: nothing deferred
  }
  std::string none = HeaderWithCodebooks(0, false);
  EXPECT_EQ(Offset(tsp, none), none.size());
  std::string after = HeaderWithCodebooks(1, true);
  EXPECT_EQ(Offset(tsp, after), after.size());  // not a suffix
  EXPECT_EQ(Offset(tsp, ""), 0u);
}

// Truncated, oversized and corrupted headers: never a cut outside the header,
// never a cut that is not at a codebooks record of a well-formed message.
TEST(DeferredHeaderOffset, TruncatedOversizedAndCorruptedBytes) {
  const uint32_t tsp = proto::MODEL_KIND_TWO_SPHERE;
  const std::string h = HeaderWithCodebooks(2, false);
  const size_t cut = Offset(tsp, h);
  for (size_t n = 0; n < h.size(); ++n) {
    std::string t = h.substr(0, n);
    size_t c = Offset(tsp, t);
    ASSERT_LE(c, t.size()) << n;
    if (c < t.size()) {
      EXPECT_EQ(c, cut) << "a truncation ending on a record boundary after the cut: " << n;
    }
  }
  // A length that runs past the end, a 10-byte varint, a group wire type.
  for (std::string bad : {std::string("\x52\xff\xff\x03", 4), std::string("\x08") + std::string(10, '\xff'),
                          std::string("\x53\x54"), std::string("\x52\x05" "ab", 4)}) {
    EXPECT_EQ(Offset(tsp, bad), bad.size());
    EXPECT_EQ(Offset(tsp, h.substr(0, cut) + bad), cut + bad.size()) << "garbage after the codebooks";
  }
  std::mt19937 rng(7);
  for (int i = 0; i < 2000; ++i) {
    std::string c = h;
    for (int k = 0; k < 4; ++k) c[rng() % c.size()] = static_cast<char>(rng());
    size_t o = Offset(tsp, c);
    ASSERT_LE(o, c.size());
  }
}

}  // namespace
}  // namespace lf::serve
