// The client library against a hostile server (issue 14): a StreamStart that
// breaks the protocol, every chunk claiming the same index, a small chunk
// declaring a huge raw size. A scripted fake server on 127.0.0.1 speaks the
// frames; each test failed before its fix (endless reconnects, "complete",
// hundreds of megabytes allocated).
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include <zstd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <thread>

#include <gtest/gtest.h>

#include "client/lib/partial_model.h"
#include "client/lib/stream_client.h"
#include "common/util/checksum.h"
#include "protocol/framing.h"
#include "protocol/validate.h"
#include "tests/server/test_support.h"
#include "tests/util/loopback.h"

namespace lf::client {
namespace {

using Clock = std::chrono::steady_clock;

// Accepts connections one after another; for each, answers Hello with
// Welcome, reads the Subscribe, then runs `script` (which writes frames with
// Send) and closes unless the script returns true (hold: wait for the client
// to close).
class FakeServer {
 public:
  using Script = std::function<bool(FakeServer&, int fd, const proto::Subscribe&)>;
  explicit FakeServer(Script script) : script_(std::move(script)) {
    fd_ = lf::testing::ListenOnLoopback(64, &port_);
    thread_ = std::thread([this] { Loop(); });
  }
  ~FakeServer() {
    stop_ = true;
    ::shutdown(fd_, SHUT_RDWR);
    thread_.join();
    ::close(fd_);
  }
  uint16_t port() const { return port_; }
  int connections() const { return connections_; }

  static void Send(int fd, const proto::ServerMessage& m) {
    std::string f;
    ASSERT_TRUE(proto::AppendFrame(m, UINT32_MAX, &f).ok());
    for (size_t off = 0; off < f.size();) {
      ssize_t n = ::send(fd, f.data() + off, f.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;
      off += static_cast<size_t>(n);
    }
  }

 private:
  // The next client message, or nullopt when the client went away.
  static std::optional<proto::ClientMessage> Read(int fd, proto::FrameDecoder& dec) {
    for (;;) {
      std::span<const uint8_t> f;
      auto r = dec.Next(&f);
      if (r == proto::FrameDecoder::Result::kFrame) {
        auto m = proto::ParseClientMessage(f, proto::ClientLimits{});
        if (!m.ok()) return std::nullopt;
        return *m;
      }
      if (r == proto::FrameDecoder::Result::kError) return std::nullopt;
      std::span<uint8_t> room = dec.Prepare(4096);
      ssize_t n = ::recv(fd, room.data(), room.size(), 0);
      if (n <= 0) return std::nullopt;
      dec.Commit(static_cast<size_t>(n));
    }
  }
  void Loop() {
    while (!stop_) {
      int c = ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (c < 0) return;
      ++connections_;
      proto::FrameDecoder dec(1 << 20);
      bool hold = false;
      if (auto hello = Read(c, dec); hello && hello->has_hello()) {
        proto::ServerMessage w;
        w.mutable_welcome()->set_protocol_version(proto::kProtocolVersion);
        w.mutable_welcome()->set_max_client_frame_bytes(1 << 20);
        w.mutable_welcome()->set_max_server_frame_bytes(1u << 30);
        Send(c, w);
        if (auto sub = Read(c, dec); sub && sub->has_subscribe()) hold = script_(*this, c, sub->subscribe());
      }
      if (hold) {
        while (Read(c, dec)) {
        }
      }
      ::close(c);
    }
  }

  Script script_;
  int fd_ = -1;
  uint16_t port_ = 0;
  std::atomic<int> connections_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// A real model's StreamStart and chunks, to script from.
struct Material {
  Material() {
    const std::string dir = testing::MakeTempDir("lf-hostile-");
    model = testing::WriteTwoSphereModel(dir, "m", {2, 3}, 3000);
    auto r = codec::ModelReader::FromBytes(model.bytes, "m");
    EXPECT_TRUE(r.ok());
    reader.emplace(std::move(*r));
  }
  proto::ServerMessage Start(uint32_t stream_id) const {
    proto::ServerMessage m;
    proto::StreamStart* s = m.mutable_stream_start();
    s->set_stream_id(stream_id);
    s->set_model("m");
    s->set_kind(proto::MODEL_KIND_TWO_SPHERE);
    s->set_fingerprint(42);
    auto h = reader->header_message();
    s->set_header(h.data(), h.size());
    s->set_chunk_count(5);
    s->add_chunks_per_level(2);
    s->add_chunks_per_level(3);
    s->set_max_level(1);
    s->set_chunks_to_send(5);
    return m;
  }
  proto::ServerMessage Chunk(uint32_t stream_id, uint32_t i) const {
    const codec::ChunkInfo& c = reader->chunks()[i];
    proto::ServerMessage m;
    proto::Chunk* w = m.mutable_chunk();
    w->set_stream_id(stream_id);
    w->set_index(c.index);
    w->set_level(c.level);
    w->set_key(c.key);
    w->set_offset(c.offset);
    w->set_raw_size(c.raw_size);
    w->set_crc32c(c.crc32c);
    w->set_compression(static_cast<uint32_t>(c.compression));
    auto d = reader->stored_chunk(i);
    w->set_data(d.data(), d.size());
    return m;
  }
  testing::SyntheticModel model;
  std::optional<codec::ModelReader> reader;
};

StreamOptions Options(uint16_t port, int attempts) {
  StreamOptions o;
  o.connect.port = port;
  o.model = "m";
  o.reconnect_attempts = attempts;
  o.reconnect_backoff_ms = 20;
  o.io_timeout_ms = 5000;
  return o;
}

// Finding 3: chunks_per_level that does not add up to chunk_count. The
// client reconnects with backoff, at most reconnect_attempts times, and
// reports the violation (it used to reconnect ~18 times a second forever and
// end in a timeout).
TEST(HostileServerTest, BadStreamStartIsReportedAndRetriesAreBounded) {
  Material mat;
  FakeServer server([&](FakeServer&, int fd, const proto::Subscribe& sub) {
    proto::ServerMessage m = mat.Start(sub.stream_id());
    m.mutable_stream_start()->set_chunk_count(6);  // 2 + 3 != 6
    FakeServer::Send(fd, m);
    return true;
  });
  StreamClient c(Options(server.port(), 3));
  ASSERT_TRUE(c.Start().ok());
  auto t0 = Clock::now();
  Status s = c.Wait(20000);
  double took = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("gave up after 4 failed connections"), std::string::npos) << s.ToString();
  EXPECT_NE(s.message().find("protocol violation by the server"), std::string::npos) << s.ToString();
  EXPECT_NE(s.message().find("chunks_per_level sums to 5, not chunk_count 6"), std::string::npos) << s.ToString();
  EXPECT_EQ(server.connections(), 4);  // the first and 3 reconnects
  std::printf("bad StreamStart: %d connections in %.2f s, then: %s\n", server.connections(), took,
              s.ToString().c_str());
}

// Finding 3: every chunk claiming index 0, then StreamComplete, is not a
// complete stream.
TEST(HostileServerTest, DuplicateChunksAreAViolationNotCompletion) {
  Material mat;
  FakeServer server([&](FakeServer&, int fd, const proto::Subscribe& sub) {
    FakeServer::Send(fd, mat.Start(sub.stream_id()));
    for (int i = 0; i < 5; ++i) FakeServer::Send(fd, mat.Chunk(sub.stream_id(), 0));
    proto::ServerMessage done;
    done.mutable_stream_complete()->set_stream_id(sub.stream_id());
    done.mutable_stream_complete()->set_chunks_sent(5);
    FakeServer::Send(fd, done);
    return true;
  });
  StreamClient c(Options(server.port(), 2));
  ASSERT_TRUE(c.Start().ok());
  Status s = c.Wait(20000);
  EXPECT_FALSE(s.ok()) << "a stream of one chunk sent five times ended in 'complete'";
  EXPECT_NE(s.message().find("chunk 0 received twice"), std::string::npos) << s.ToString();
  EXPECT_EQ(c.model()->held_chunks(), 1u);
}

// Finding 3: StreamComplete while chunks are missing.
TEST(HostileServerTest, EarlyStreamCompleteIsAViolation) {
  Material mat;
  FakeServer server([&](FakeServer&, int fd, const proto::Subscribe& sub) {
    FakeServer::Send(fd, mat.Start(sub.stream_id()));
    if (sub.held_chunks().empty()) FakeServer::Send(fd, mat.Chunk(sub.stream_id(), 0));
    proto::ServerMessage done;
    done.mutable_stream_complete()->set_stream_id(sub.stream_id());
    FakeServer::Send(fd, done);
    return true;
  });
  StreamClient c(Options(server.port(), 1));
  ASSERT_TRUE(c.Start().ok());
  Status s = c.Wait(20000);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("stream complete with 4 of the 5 chunks of levels 0-1 missing"), std::string::npos)
      << s.ToString();
}

int64_t PeakRssKiB() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stoll(line.substr(6));
  }
  return -1;
}

// Finding 7: a 6 KB zstd chunk declaring 200 MiB raw is refused before
// anything is allocated for it (it used to take the client to 503 MB).
TEST(HostileServerTest, HugeDeclaredRawSizeIsRefusedBeforeAllocation) {
  Material mat;
  const size_t kRaw = 200u << 20;
  // Streamed from 1 MiB of zeros, so this test never holds 200 MiB itself.
  std::string packed;
  {
    ZSTD_CCtx* z = ZSTD_createCCtx();
    ASSERT_EQ(ZSTD_isError(ZSTD_CCtx_setPledgedSrcSize(z, kRaw)), 0u);
    std::string zeros(1u << 20, '\0'), out(ZSTD_CStreamOutSize(), '\0');
    for (size_t fed = 0; fed < kRaw; fed += zeros.size()) {
      ZSTD_inBuffer in{zeros.data(), zeros.size(), 0};
      const ZSTD_EndDirective end = fed + zeros.size() == kRaw ? ZSTD_e_end : ZSTD_e_continue;
      for (;;) {
        ZSTD_outBuffer o{out.data(), out.size(), 0};
        size_t left = ZSTD_compressStream2(z, &o, &in, end);
        ASSERT_FALSE(ZSTD_isError(left));
        packed.append(out.data(), o.pos);
        if (end == ZSTD_e_end ? left == 0 : in.pos == in.size) break;
      }
    }
    ZSTD_freeCCtx(z);
  }
  ASSERT_EQ(ZSTD_getFrameContentSize(packed.data(), packed.size()), kRaw);
  std::printf("zstd frame of %zu bytes declaring %zu raw bytes\n", packed.size(), kRaw);
  FakeServer server([&](FakeServer&, int fd, const proto::Subscribe& sub) {
    FakeServer::Send(fd, mat.Start(sub.stream_id()));
    proto::ServerMessage m = mat.Chunk(sub.stream_id(), 0);
    m.mutable_chunk()->set_compression(1);
    m.mutable_chunk()->set_raw_size(kRaw);
    m.mutable_chunk()->set_data(packed);
    m.mutable_chunk()->set_crc32c(Crc32c(packed.data(), packed.size()));
    FakeServer::Send(fd, m);
    return true;
  });
  const int64_t before = PeakRssKiB();
  StreamClient c(Options(server.port(), 1));
  ASSERT_TRUE(c.Start().ok());
  Status s = c.Wait(20000);
  const int64_t after = PeakRssKiB();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("chunk.raw_size 209715200 is over the limit of 67108864"), std::string::npos)
      << s.ToString();
  std::printf("peak RSS %lld KiB -> %lld KiB\n", static_cast<long long>(before), static_cast<long long>(after));
  EXPECT_LT(after, before + 32 * 1024) << "the client allocated for the declared size";
  // The same chunk given to a PartialModel directly (another way in) is refused too.
  auto pm = PartialModel::Create(mat.Start(1).stream_start());
  ASSERT_TRUE(pm.ok());
  proto::Chunk wire = mat.Chunk(1, 0).chunk();
  wire.set_compression(1);
  wire.set_raw_size(kRaw);
  wire.set_data(packed);
  wire.set_crc32c(Crc32c(packed.data(), packed.size()));
  Status ins = (*pm)->Insert(wire);
  EXPECT_NE(ins.message().find("over the limit of 67108864"), std::string::npos) << ins.ToString();
  EXPECT_LT(PeakRssKiB(), before + 32 * 1024);
}

TEST(HostileServerTest, CheckChunkRawSizeLimits) {
  proto::ServerLimits l;
  EXPECT_TRUE(proto::CheckChunkRawSize(1000, 1000, 0, l).ok());
  EXPECT_FALSE(proto::CheckChunkRawSize(1001, 1000, 0, l).ok());
  EXPECT_TRUE(proto::CheckChunkRawSize(16u << 20, 1, 1, l).ok());            // up to 16 MiB: any ratio
  EXPECT_FALSE(proto::CheckChunkRawSize((16u << 20) + 1, 1000, 1, l).ok());  // past it: at most 1024x
  EXPECT_TRUE(proto::CheckChunkRawSize(32u << 20, 64u << 10, 1, l).ok());    // 512x
  EXPECT_TRUE(proto::CheckChunkRawSize(64u << 20, 1u << 20, 1, l).ok());
  EXPECT_FALSE(proto::CheckChunkRawSize((64u << 20) + 1, 32u << 20, 1, l).ok());
}

}  // namespace
}  // namespace lf::client
