#include "protocol/framing.h"

#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "protocol/lfproto.pb.h"

namespace lf::proto {
namespace {

std::vector<uint8_t> Bytes(const std::string& s) { return {s.begin(), s.end()}; }

std::string HelloFrame(const std::string& name) {
  ClientMessage m;
  m.mutable_hello()->set_protocol_version(kProtocolVersion);
  m.mutable_hello()->set_client_name(name);
  std::string out;
  EXPECT_TRUE(AppendFrame(m, 1 << 20, &out).ok());
  return out;
}

TEST(Varint32, SizesAndRoundTrip) {
  const uint32_t values[] = {0, 1, 127, 128, 16383, 16384, (1u << 21) - 1, 1u << 21, (1u << 28) - 1, 1u << 28, UINT32_MAX};
  const size_t sizes[] = {1, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5};
  for (size_t i = 0; i < std::size(values); ++i) {
    EXPECT_EQ(Varint32Size(values[i]), sizes[i]) << values[i];
    uint8_t buf[kMaxVarint32Bytes + 8];
    uint8_t* e = WriteVarint32(values[i], buf);
    ASSERT_EQ(static_cast<size_t>(e - buf), sizes[i]);
    // A frame prefix alone: decoder waits for the payload, never errors.
    FrameDecoder d(UINT32_MAX);
    d.Append({buf, static_cast<size_t>(e - buf)});
    std::span<const uint8_t> f;
    if (values[i] == 0) {
      EXPECT_EQ(d.Next(&f), FrameDecoder::Result::kFrame);
      EXPECT_EQ(f.size(), 0u);
    } else {
      EXPECT_EQ(d.Next(&f), FrameDecoder::Result::kNeedMore);
      // The buffer does not grow beyond what has arrived plus the initial capacity.
      EXPECT_LE(d.capacity(), 4096u);
    }
  }
}

TEST(FrameDecoder, DecodesFramesSplitAtEveryByte) {
  std::string stream = HelloFrame("a") + HelloFrame(std::string(300, 'b')) + HelloFrame("");
  for (size_t cut = 0; cut <= stream.size(); ++cut) {
    FrameDecoder d(4096, 8);
    std::vector<std::string> names;
    auto drain = [&] {
      std::span<const uint8_t> f;
      while (d.Next(&f) == FrameDecoder::Result::kFrame) {
        ClientMessage m;
        ASSERT_TRUE(m.ParseFromArray(f.data(), f.size()));
        names.push_back(m.hello().client_name());
      }
    };
    std::vector<uint8_t> all = Bytes(stream);
    d.Append({all.data(), cut});
    drain();
    d.Append({all.data() + cut, all.size() - cut});
    drain();
    ASSERT_EQ(names.size(), 3u) << cut;
    EXPECT_EQ(names[0], "a");
    EXPECT_EQ(names[1], std::string(300, 'b'));
    EXPECT_EQ(names[2], "");
    EXPECT_TRUE(d.Finish().ok());
  }
}

TEST(FrameDecoder, ReadsThroughPrepareOneByteAtATime) {
  std::string stream = HelloFrame(std::string(5000, 'x'));
  FrameDecoder d(8192, 16);
  int frames = 0;
  for (char c : stream) {
    std::span<uint8_t> room = d.Prepare(1);
    ASSERT_GE(room.size(), 1u);
    room[0] = static_cast<uint8_t>(c);
    d.Commit(1);
    std::span<const uint8_t> f;
    if (d.Next(&f) == FrameDecoder::Result::kFrame) ++frames;
  }
  EXPECT_EQ(frames, 1);
  EXPECT_LE(d.capacity(), 5003u + 16u);
}

TEST(FrameDecoder, OversizedLengthPrefixIsRejectedBeforeAllocation) {
  FrameDecoder d(65536);
  // 2^31 as a varint32.
  const uint8_t p31[] = {0x80, 0x80, 0x80, 0x80, 0x08};
  d.Append(p31);
  std::span<const uint8_t> f;
  EXPECT_EQ(d.Next(&f), FrameDecoder::Result::kError);
  EXPECT_EQ(d.status().ToString(), "ResourceExhausted: frame of 2147483648 bytes exceeds the limit of 65536 bytes");
  EXPECT_LE(d.capacity(), 4096u);
  // Stays in error.
  EXPECT_EQ(d.Next(&f), FrameDecoder::Result::kError);
}

TEST(FrameDecoder, LimitIsInclusive) {
  ClientMessage m;
  m.mutable_hello()->set_client_name(std::string(100, 'n'));
  std::string frame;
  ASSERT_TRUE(AppendFrame(m, 1000, &frame).ok());
  size_t n = m.ByteSizeLong();
  FrameDecoder ok(n), bad(n - 1);
  ok.Append(Bytes(frame));
  bad.Append(Bytes(frame));
  std::span<const uint8_t> f;
  EXPECT_EQ(ok.Next(&f), FrameDecoder::Result::kFrame);
  EXPECT_EQ(bad.Next(&f), FrameDecoder::Result::kError);
  EXPECT_EQ(bad.status().ToString(), "ResourceExhausted: frame of " + std::to_string(n) +
                                         " bytes exceeds the limit of " + std::to_string(n - 1) + " bytes");
  std::string small;
  EXPECT_EQ(AppendFrame(m, n - 1, &small).ToString(),
            "InvalidArgument: message of " + std::to_string(n) + " bytes exceeds the frame limit of " +
                std::to_string(n - 1) + " bytes");
}

TEST(FrameDecoder, Varint64IsMalformed) {
  // 2^64 - 1 as a 10-byte varint.
  std::vector<uint8_t> p(9, 0xFF);
  p.push_back(0x01);
  FrameDecoder d(65536);
  d.Append(p);
  std::span<const uint8_t> f;
  EXPECT_EQ(d.Next(&f), FrameDecoder::Result::kError);
  EXPECT_EQ(d.status().ToString(), "Corruption: frame length prefix is longer than 5 bytes");
}

TEST(FrameDecoder, FifthByteOver32BitsIsMalformed) {
  const uint8_t p[] = {0xFF, 0xFF, 0xFF, 0xFF, 0x10};
  FrameDecoder d(UINT32_MAX);
  d.Append(p);
  std::span<const uint8_t> f;
  EXPECT_EQ(d.Next(&f), FrameDecoder::Result::kError);
  EXPECT_EQ(d.status().ToString(), "Corruption: frame length prefix exceeds 32 bits");
  // UINT32_MAX itself is well-formed.
  const uint8_t q[] = {0xFF, 0xFF, 0xFF, 0xFF, 0x0F};
  FrameDecoder e(UINT32_MAX);
  e.Append(q);
  EXPECT_EQ(e.Next(&f), FrameDecoder::Result::kNeedMore);
}

TEST(FrameDecoder, TruncatedFramesAreReportedAtFinish) {
  std::vector<uint8_t> frame = Bytes(HelloFrame("truncated"));
  for (size_t len = 1; len < frame.size(); ++len) {
    FrameDecoder d(4096);
    d.Append({frame.data(), len});
    std::span<const uint8_t> f;
    ASSERT_EQ(d.Next(&f), FrameDecoder::Result::kNeedMore);
    EXPECT_TRUE(d.InPartialFrame());
    EXPECT_EQ(d.Finish().ToString(), "Corruption: truncated frame: connection closed after " +
                                         std::to_string(len - 1) + " of " + std::to_string(frame.size() - 1) +
                                         " bytes");
  }
  // Inside a multi-byte prefix.
  FrameDecoder d(UINT32_MAX);
  const uint8_t p[] = {0x80, 0x80};
  d.Append(p);
  EXPECT_EQ(d.Finish().ToString(), "Corruption: truncated frame: connection closed inside the length prefix (2 bytes)");
  // After complete frames, nothing is missing.
  FrameDecoder e(4096);
  e.Append(frame);
  std::span<const uint8_t> f;
  EXPECT_EQ(e.Next(&f), FrameDecoder::Result::kFrame);
  EXPECT_TRUE(e.Finish().ok());
}

TEST(FrameDecoder, RandomBytesNeverCrashOrOverAllocate) {
  std::mt19937 rng(12345);
  for (int trial = 0; trial < 2000; ++trial) {
    FrameDecoder d(1024, 64);
    std::vector<uint8_t> junk(rng() % 200);
    for (auto& b : junk) b = static_cast<uint8_t>(rng());
    d.Append(junk);
    std::span<const uint8_t> f;
    FrameDecoder::Result r;
    while ((r = d.Next(&f)) == FrameDecoder::Result::kFrame) {
      EXPECT_LE(f.size(), 1024u);
    }
    EXPECT_LE(d.capacity(), 1024u + kMaxVarint32Bytes + 200u);
  }
}

TEST(FrameDecoder, ShrinkIfIdleFreesLargeBuffers) {
  FrameDecoder d(1 << 20, 256);
  std::vector<uint8_t> frame = Bytes(HelloFrame(std::string(100000, 'z')));
  d.Append(frame);
  std::span<const uint8_t> f;
  ASSERT_EQ(d.Next(&f), FrameDecoder::Result::kFrame);
  EXPECT_GT(d.capacity(), 100000u);
  d.ShrinkIfIdle();
  EXPECT_EQ(d.capacity(), 0u);
  d.Append(Bytes(HelloFrame("again")));
  ASSERT_EQ(d.Next(&f), FrameDecoder::Result::kFrame);
}

}  // namespace
}  // namespace lf::proto

namespace lf::proto {
namespace {

TEST(ChunkFrameHeader, EqualsFullSerialization) {
  for (size_t size : {size_t{0}, size_t{1}, size_t{127}, size_t{128}, size_t{70000}}) {
    Chunk meta;
    meta.set_stream_id(7);
    meta.set_index(123456);
    meta.set_level(3);
    meta.set_key(0xFFFFFFFF00000001ull);
    meta.set_offset(1ull << 40);
    meta.set_raw_size(99);
    meta.set_crc32c(0xDEADBEEF);
    meta.set_compression(1);
    std::string data(size, '\0');
    for (size_t i = 0; i < size; ++i) data[i] = static_cast<char>(i * 31);
    std::string zero_copy;
    AppendChunkFrameHeader(meta, data.size(), &zero_copy);
    zero_copy += data;
    ServerMessage full;
    *full.mutable_chunk() = meta;
    full.mutable_chunk()->set_data(data);
    std::string expected;
    ASSERT_TRUE(AppendFrame(full, 1 << 20, &expected).ok());
    EXPECT_EQ(zero_copy, expected) << size;
  }
}

}  // namespace
}  // namespace lf::proto
