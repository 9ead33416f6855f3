// lfserve against the hostile probes of issue 14: served files changed under
// it, stalled TLS handshakes, idle sockets holding an address, pings keeping a
// session, guessed access tokens. Each test failed before its fix.
#include <fcntl.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include <gtest/gtest.h>

#include "client/lib/connection.h"
#include "client/lib/stream_client.h"
#include "common/util/checksum.h"
#include "common/util/file.h"
#include "protocol/framing.h"
#include "tests/server/server_fixture.h"

namespace lf::client {
namespace {

using testing::ServerProcess;
using testing::SyntheticModel;
using Clock = std::chrono::steady_clock;

constexpr int kHardeningWaitMs = 30000;

double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

class HardeningTest : public testing::LfserveTest {
 protected:
  void Start(const std::string& dir, std::vector<std::string> extra = {}) { StartServing(dir, extra); }
  static std::string NextError(Connection& c, int timeout_ms = kHardeningWaitMs) {
    return LfserveTest::NextError(c, timeout_ms);
  }
  static proto::ClientMessage Subscribe(const std::string& model, uint32_t id = 1) {
    proto::ClientMessage m;
    m.mutable_subscribe()->set_stream_id(id);
    m.mutable_subscribe()->set_model(model);
    m.mutable_subscribe()->set_max_level(UINT32_MAX);
    return m;
  }

  // What a raw client reads from a stream of which it reads `before` chunks,
  // then lets `change` touch the file, then reads to the end.
  struct Outcome {
    int chunks = 0, bad_crc = 0;
    bool complete = false;
    std::string error;  // the Error frame, if any
    std::string end;    // how the reading ended
    double change_seconds = 0;  // how long `change` took (a writer waits for the lease's release)
  };
  Outcome StreamWhileChanging(int before, const std::function<void()>& change) {
    ConnectOptions o = Co();
    o.receive_buffer_bytes = 4096;
    auto c = Open(o);
    Outcome out;
    if (!c) return out;
    EXPECT_TRUE(c->Handshake("", "changer", kHardeningWaitMs).ok());
    EXPECT_TRUE(c->Send(Subscribe("big")).ok());
    for (;;) {
      auto m = c->Receive(5000);
      if (!m.ok()) {
        out.end = m.status().ToString();
        break;
      }
      if (!m->has_value()) {
        out.end = "timeout";
        break;
      }
      const proto::ServerMessage& s = **m;
      if (s.has_chunk()) {
        if (Crc32c(s.chunk().data().data(), s.chunk().data().size()) != s.chunk().crc32c()) ++out.bad_crc;
        if (++out.chunks == before) {
          auto t0 = Clock::now();
          change();
          out.change_seconds = Since(t0);
        }
      } else if (s.has_stream_complete()) {
        out.complete = true;
        break;
      } else if (s.has_error()) {
        out.error = proto::ErrorCode_Name(s.error().code()) + ": " + s.error().message();
        break;
      }
    }
    return out;
  }
};

// Finding 1: `cp other.lfm served.lfm` (same inode) mid-stream.
TEST_F(HardeningTest, FileOverwrittenInPlaceEndsStreamWithErrorNotBadChunks) {
  const std::string dir = testing::MakeTempDir("lfserve-inplace-");
  SyntheticModel big = testing::WriteSppModel(dir, "big", 4, 8192, 1);
  SyntheticModel other = big;  // the same size, other bytes in the second half (chunk data)
  for (size_t i = other.bytes.size() / 2; i < other.bytes.size(); ++i) other.bytes[i] ^= 0x5a;
  Start(dir, {"--socket-send-buffer-bytes", "16384", "--send-queue-bytes", "65536"});
  Outcome o = StreamWhileChanging(50, [&] {
    int fd = ::open(big.path.c_str(), O_WRONLY);  // in place: no truncation, same inode
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::pwrite(fd, other.bytes.data(), other.bytes.size(), 0), static_cast<ssize_t>(other.bytes.size()));
    ::close(fd);
  });
  EXPECT_EQ(o.bad_crc, 0) << "chunks sent that fail their CRC";
  EXPECT_FALSE(o.complete) << "StreamComplete after the file changed under the stream";
  EXPECT_EQ(o.error.rfind("ERROR_MODEL_CHANGED: model 'big' chunk ", 0), 0u) << o.error << " / " << o.end;
  EXPECT_NE(o.error.find("changed in place"), std::string::npos) << o.error;
  EXPECT_LT(o.chunks, 1700);
  EXPECT_TRUE(server_->WaitForLog("model_file_changed", kHardeningWaitMs));
  // Served from the map under a read lease until the writer's open broke it;
  // the writer (this thread, which also reads the stream) was not held up.
  EXPECT_NE(server_->Log().find("model_loaded name=big kind=spp levels=4 chunks=1700"), std::string::npos);
  // (Where the file system refuses leases, zero_copy=false and the stream is checked from the start.)
  EXPECT_NE(server_->Log().find("zero_copy="), std::string::npos) << server_->Log();
  if (server_->Log().find("zero_copy=true") != std::string::npos) {
    EXPECT_NE(server_->Log().find("model_lease_broken"), std::string::npos) << server_->Log();
  }
  EXPECT_LT(o.change_seconds, 5.0) << "the lease kept the writer waiting";
}

// Finding 1: the served file truncated in place mid-stream: an Error frame,
// not a session dropped with "write error".
TEST_F(HardeningTest, FileTruncatedInPlaceEndsStreamWithError) {
  const std::string dir = testing::MakeTempDir("lfserve-trunc-");
  SyntheticModel big = testing::WriteSppModel(dir, "big", 4, 8192, 1);
  Start(dir, {"--socket-send-buffer-bytes", "16384", "--send-queue-bytes", "65536"});
  Outcome o = StreamWhileChanging(50, [&] { ASSERT_EQ(::truncate(big.path.c_str(), 4096), 0); });
  std::printf("truncated: %d chunks, complete %d, error '%s', end '%s'\n", o.chunks, o.complete, o.error.c_str(),
              o.end.c_str());
  EXPECT_EQ(o.bad_crc, 0);
  EXPECT_FALSE(o.complete);
  EXPECT_NE(o.error.find("ERROR_MODEL_CHANGED"), std::string::npos) << o.error << " / " << o.end;
  EXPECT_NE(o.error.find("truncated"), std::string::npos) << o.error << "\n" << server_->Log();
  EXPECT_TRUE(server_->running());
  if (server_->Log().find("zero_copy=true") != std::string::npos) {
    EXPECT_NE(server_->Log().find("model_lease_broken"), std::string::npos) << server_->Log();
  }
  EXPECT_LT(o.change_seconds, 5.0) << "the lease kept truncate() waiting";
}

// Finding 1: a damaged replacement (by rename, as an atomic writer does)
// keeps the last good version in the catalog; a damaged file in place does not.
TEST_F(HardeningTest, DamagedReplacementOnSighupKeepsLastGoodVersion) {
  const std::string dir = testing::MakeTempDir("lfserve-keep-");
  SyntheticModel good = testing::WriteSppModel(dir, "m", 2, 1000);
  SyntheticModel other = testing::WriteSppModel(dir, "n", 2, 1000, 5);
  Start(dir);
  std::vector<uint8_t> broken = good.bytes;
  broken[broken.size() - 10] ^= 0x55;
  ASSERT_TRUE(WriteFileAtomic(dir + "/m.lfm", broken).ok());
  // n: damaged in place (its served bytes are gone too).
  {
    int fd = ::open(other.path.c_str(), O_WRONLY);
    ASSERT_GE(fd, 0);
    uint8_t x = other.bytes[other.bytes.size() - 10] ^ 0x55;
    ASSERT_EQ(::pwrite(fd, &x, 1, static_cast<off_t>(other.bytes.size() - 10)), 1);
    ::close(fd);
  }
  server_->Signal(SIGHUP);
  ASSERT_TRUE(server_->WaitForLog("catalog_loaded dir=" + dir + " models=1 skipped=2", kHardeningWaitMs)) << server_->Log();
  EXPECT_NE(server_->Log().find("model_kept file=" + dir + "/m.lfm"), std::string::npos) << server_->Log();
  EXPECT_NE(server_->Log().find("model_skipped file=" + dir + "/n.lfm"), std::string::npos) << server_->Log();
  ASSERT_NO_FATAL_FAILURE(ExpectWholeStream("m", good.bytes, kHardeningWaitMs));
  // A good file put in place later is picked up.
  SyntheticModel fixed = testing::WriteSppModel(dir, "m", 3, 1000, 9);
  server_->Signal(SIGHUP);
  ASSERT_TRUE(server_->WaitForLog("catalog_loaded dir=" + dir + " models=1 skipped=1", kHardeningWaitMs)) << server_->Log();
}

std::string MakeCert() {
  const std::string d = testing::MakeTempDir("lfserve-hard-tls-");
  std::string cmd = "openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=localhost "
                    "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " + d + "/key.pem -out " + d +
                    "/cert.pem >/dev/null 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  return d;
}

// Finding 4: a TCP connect without ClientHello is closed at the handshake
// timeout (not after the write timeout); a TLS client over the per-address
// limit reads ERROR_LIMIT.
TEST_F(HardeningTest, TlsStalledHandshakeAndRefusal) {
  const std::string dir = testing::MakeTempDir("lfserve-hard-tls-m-");
  testing::WriteSppModel(dir, "spp", 2, 1000);
  const std::string cert = MakeCert();
  Start(dir, {"--tls-cert", cert + "/cert.pem", "--tls-key", cert + "/key.pem", "--handshake-timeout-ms", "1000",
              "--max-connections-per-address", "2"});
  {
    auto plain = Open(Co());  // TCP only: never sends a ClientHello
    ASSERT_TRUE(plain);
    auto t0 = Clock::now();
    auto m = plain->Receive(20000);
    double held = Since(t0);
    EXPECT_FALSE(m.ok() && m->has_value());
    EXPECT_LT(held, 4.0) << "a stalled TLS handshake held its slot " << held << " s";
    std::printf("stalled TLS handshake closed after %.2f s (handshake timeout 1 s)\n", held);
  }
  ConnectOptions t = Co();
  t.tls = true;
  t.tls_ca_file = cert + "/cert.pem";
  std::vector<std::unique_ptr<Connection>> held;
  for (int i = 0; i < 2; ++i) {
    held.push_back(Open(t));
    ASSERT_TRUE(held.back());
    ASSERT_TRUE(held.back()->Handshake("", "holder", kHardeningWaitMs).ok());
  }
  auto extra = Open(t);
  ASSERT_TRUE(extra);
  EXPECT_EQ(NextError(*extra), "ERROR_LIMIT: too many connections from 127.0.0.1 (limit 2) [fatal]");
}

// Finding 7: idle sockets (no Hello) do not lock their address out: a newer
// connection takes the oldest idle one's place.
TEST_F(HardeningTest, IdleSocketsDoNotLockAnAddressOut) {
  const std::string dir = testing::MakeTempDir("lfserve-idle-");
  SyntheticModel m = testing::WriteSppModel(dir, "spp", 2, 1000);
  Start(dir, {"--max-connections-per-address", "8", "--handshake-timeout-ms", "20000"});
  std::vector<std::unique_ptr<Connection>> idle;
  for (int i = 0; i < 8; ++i) {
    idle.push_back(Open(Co()));
    ASSERT_TRUE(idle.back());
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  auto t0 = Clock::now();
  auto c = Open(Co());
  ASSERT_TRUE(c);
  auto w = c->Handshake("", "after-idle", kHardeningWaitMs);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_LT(Since(t0), 2.0);
  // The oldest idle one was told why.
  std::string e = NextError(*idle.front(), 5000);
  EXPECT_EQ(e.rfind("ERROR_LIMIT: too many connections from 127.0.0.1 (limit 8): a newer connection", 0), 0u) << e;
  // Sessions past Hello are never pushed out: with 8 of them the next is refused.
  std::vector<std::unique_ptr<Connection>> live;
  for (int i = 0; i < 7; ++i) {
    live.push_back(Open(Co()));
    ASSERT_TRUE(live.back()->Handshake("", "live", kHardeningWaitMs).ok()) << i;
  }
  auto refused = Open(Co());
  EXPECT_EQ(NextError(*refused, 5000), "ERROR_LIMIT: too many connections from 127.0.0.1 (limit 8) [fatal]");
}

// Finding 7: a ping a second does not keep an idle session forever.
TEST_F(HardeningTest, PingsDoNotKeepAnIdleSession) {
  const std::string dir = testing::MakeTempDir("lfserve-ping-");
  testing::WriteSppModel(dir, "spp", 2, 1000);
  Start(dir, {"--idle-timeout-ms", "1500"});
  auto c = Open(Co());
  ASSERT_TRUE(c->Handshake("", "pinger", kHardeningWaitMs).ok());
  auto t0 = Clock::now();
  std::string got;
  for (int i = 0; i < 20 && got.empty(); ++i) {
    proto::ClientMessage p;
    p.mutable_ping()->set_nonce(i);
    if (!c->Send(p).ok()) break;
    for (;;) {
      auto m = c->Receive(300);
      if (!m.ok()) {
        got = "closed: " + m.status().ToString();
        break;
      }
      if (!m->has_value()) break;
      if ((*m)->has_error()) {
        got = proto::ErrorCode_Name((*m)->error().code()) + ": " + (*m)->error().message();
        break;
      }
    }
  }
  EXPECT_EQ(got, "ERROR_TIMEOUT: idle for 1500 ms");
  EXPECT_LT(Since(t0), 4.0);
}

// Finding 7: wrong access tokens back off per address.
TEST_F(HardeningTest, WrongAccessTokensBackOff) {
  const std::string dir = testing::MakeTempDir("lfserve-token-");
  testing::WriteSppModel(dir, "spp", 2, 1000);
  Start(dir, {"--access-token", "s3cret-token"});
  auto t0 = Clock::now();
  int unauthenticated = 0, limited = 0;
  for (int i = 0; i < 40; ++i) {
    auto c = Open(Co());
    ASSERT_TRUE(c);
    auto w = c->Handshake("guess-" + std::to_string(i), "guesser", kHardeningWaitMs);
    ASSERT_FALSE(w.ok());
    const std::string e = w.status().ToString();
    if (e.find("ERROR_UNAUTHENTICATED") != std::string::npos) ++unauthenticated;
    if (e.find("too many wrong access tokens from 127.0.0.1") != std::string::npos) ++limited;
  }
  double s = Since(t0);
  std::printf("40 wrong tokens in %.2f s: %d checked, %d refused unseen\n", s, unauthenticated, limited);
  // Three at once, then one per backoff (100 ms, 200 ms, ...): before the
  // backoff, all 40 were checked.
  EXPECT_GE(unauthenticated, 3);
  EXPECT_LE(unauthenticated, 6);
  EXPECT_EQ(unauthenticated + limited, 40);
  // The right token gets through once the backoff has passed (a refusal
  // during it does not lengthen it).
  Status last;
  for (int i = 0; i < 60; ++i) {
    auto ok = Open(Co());
    auto w = ok->Handshake("s3cret-token", "right", kHardeningWaitMs);
    last = w.status();
    if (w.ok()) break;
    EXPECT_NE(last.ToString().find("too many wrong access tokens"), std::string::npos) << last.ToString();
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_TRUE(last.ok()) << last.ToString();
}

}  // namespace
}  // namespace lf::client
