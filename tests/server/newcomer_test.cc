// Newcomers first (limits.newcomer_yield_bytes): lfserve counts the sessions
// whose stream has not yet sent level 0 (lfserve_newcomers) and, while any
// does, makes every other session write in small slices. These tests check
// what the server reports, never how long anything took: the count returns to
// exactly 0 whichever way a stream ends (a double decrement would show -1),
// and an established fast reader keeps streaming in bounded writes while a
// newcomer's level 0 is pending.
#include <sys/socket.h>

#include <thread>

#include <gtest/gtest.h>

#include "client/lib/connection.h"
#include "client/lib/stream_client.h"
#include "protocol/framing.h"
#include "tests/server/server_fixture.h"

namespace lf::client {
namespace {

using testing::SyntheticModel;

constexpr int kNewcomerWaitMs = 30000;

class NewcomerTest : public testing::LfserveModelsTest<NewcomerTest> {
 public:
  static constexpr char kModelsDirPrefix[] = "lfserve-newcomer-";
  static void AddModels(testing::SuiteModels& m) {
    m.AddSpp("spp", 3, 4096);
    // One level of 20 chunks of 64 KiB: more than the socket buffers hold, so a
    // client that does not read keeps its level 0 pending.
    m.AddSpp("stuck", 1, 65536);
    large_ = &m.AddSpp("large", 3, 16384);
  }

 protected:
  void Start(std::vector<std::string> extra) {
    std::vector<std::string> args = {"--models", models_->dir, "--metrics-listen", "127.0.0.1:0",
                                     "--socket-send-buffer-bytes", "16384"};
    args.insert(args.end(), extra.begin(), extra.end());
    StartServer(args);
  }
  // The value of one unlabelled lfserve_ series; INT64_MIN if absent.
  int64_t Metric(const std::string& name) {
    auto r = testing::HttpGet(server_->metrics_address(), "/metrics");
    if (!r.ok()) return INT64_MIN;
    std::string key = "\nlfserve_" + name + " ";
    size_t p = r->find(key);
    if (p == std::string::npos) return INT64_MIN;
    return std::stoll(r->substr(p + key.size()));
  }
  // Polls until the series equals `want` (or 30 s pass); returns the last value.
  int64_t WaitMetric(const std::string& name, int64_t want) {
    int64_t v = INT64_MIN;
    for (int i = 0; i < kNewcomerWaitMs / 10; ++i) {
      v = Metric(name);
      if (v == want) return v;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return v;
  }
  // A connection with a small receive buffer that subscribes and does not read.
  std::unique_ptr<Connection> Subscribe(const std::string& model, uint32_t stream_id, int receive_buffer = 4096,
                                        const std::string& held = "", uint64_t fingerprint = 0) {
    ConnectOptions o = Co();
    o.receive_buffer_bytes = receive_buffer;
    auto c = Open(o);
    if (!c) return nullptr;
    EXPECT_TRUE(c->Handshake("", "newcomer", kNewcomerWaitMs).ok());
    SubscribeOn(*c, model, stream_id, held, fingerprint);
    return c;
  }
  void SubscribeOn(Connection& c, const std::string& model, uint32_t stream_id, const std::string& held = "",
                   uint64_t fingerprint = 0) {
    proto::ClientMessage m;
    m.mutable_subscribe()->set_stream_id(stream_id);
    m.mutable_subscribe()->set_model(model);
    m.mutable_subscribe()->set_max_level(UINT32_MAX);
    m.mutable_subscribe()->set_held_chunks(held);
    m.mutable_subscribe()->set_fingerprint(fingerprint);
    EXPECT_TRUE(c.Send(m).ok());
  }
  struct Seen {
    uint32_t chunks = 0, level0_chunks = 0;
    bool level0_complete = false, complete = false, cancelled = false;
    uint64_t fingerprint = 0;
    std::string error;
  };
  // Reads stream `id` until StreamComplete (or, with until_level0, LevelComplete(0)).
  Seen Read(Connection& c, uint32_t id, bool until_level0 = false) {
    Seen s;
    for (;;) {
      auto m = c.Receive(kNewcomerWaitMs);
      if (!m.ok() || !m->has_value()) {
        s.error = m.ok() ? "timeout" : m.status().ToString();
        return s;
      }
      const proto::ServerMessage& x = **m;
      if (x.has_error()) {
        s.error = proto::ErrorCode_Name(x.error().code());
        return s;
      }
      if (x.has_stream_start() && x.stream_start().stream_id() == id) s.fingerprint = x.stream_start().fingerprint();
      if (x.has_chunk() && x.chunk().stream_id() == id) {
        ++s.chunks;
        if (x.chunk().level() == 0) ++s.level0_chunks;
      }
      if (x.has_level_complete() && x.level_complete().stream_id() == id && x.level_complete().level() == 0) {
        s.level0_complete = true;
        if (until_level0) return s;
      }
      if (x.has_stream_complete() && x.stream_complete().stream_id() == id) {
        s.complete = true;
        s.cancelled = x.stream_complete().cancelled();
        return s;
      }
    }
  }

  static inline const SyntheticModel* large_ = nullptr;
};

TEST_F(NewcomerTest, EstablishedReaderWritesBoundedSlicesWhileANewcomerWaits) {
  Start({"--newcomer-yield-bytes", "8192", "--newcomer-timeout-ms", "600000"});
  EXPECT_EQ(Metric("newcomers"), 0);
  // The newcomer: subscribed, its level 0 (1.3 MB) stuck behind a full socket.
  auto waiting = Subscribe("stuck", 7);
  ASSERT_TRUE(waiting);
  ASSERT_EQ(WaitMetric("newcomers", 1), 1);
  // The established session: a fast reader of a 6.9 MB model. Past its own
  // level 0 it must yield, in writes of at most 8 KiB, and still finish.
  ASSERT_NO_FATAL_FAILURE(ExpectWholeStream("large", large_->bytes, kNewcomerWaitMs));
  EXPECT_EQ(Metric("newcomers"), 1);  // the waiting one, still
  int64_t yields = Metric("newcomer_yields_total");
  int64_t largest = Metric("newcomer_yield_write_bytes_max");
  // 400 chunks beyond level 0 (half of them ~16 KiB, half compressed small),
  // ~3.3 MB in slices of 8 KiB: hundreds of capped writes (the last slice of
  // each batch of at most send_queue_bytes is not capped).
  EXPECT_GT(yields, 200) << yields;
  EXPECT_GT(largest, 0);
  EXPECT_LE(largest, 8192);
  // The newcomer now reads: its whole level 0 arrives, and it stops counting.
  Seen seen = Read(*waiting, 7, /*until_level0=*/true);
  EXPECT_EQ(seen.error, "");
  EXPECT_TRUE(seen.level0_complete);
  EXPECT_EQ(seen.level0_chunks, 20u);
  EXPECT_EQ(WaitMetric("newcomers", 0), 0);
  EXPECT_EQ(Metric("newcomers_expired_total"), 0);
}

TEST_F(NewcomerTest, OffMeansNoSlices) {
  Start({"--newcomer-yield-bytes", "0", "--newcomer-timeout-ms", "600000"});
  auto waiting = Subscribe("stuck", 7);
  ASSERT_EQ(WaitMetric("newcomers", 1), 1);  // still counted, for the metrics
  StreamOptions o;
  o.connect = Co();
  o.model = "spp";
  StreamClient c(o);
  ASSERT_TRUE(c.Start().ok());
  ASSERT_TRUE(c.Wait(kNewcomerWaitMs).ok());
  EXPECT_EQ(Metric("newcomer_yields_total"), 0);
  EXPECT_EQ(Metric("newcomer_yield_write_bytes_max"), 0);
}

TEST_F(NewcomerTest, CountReturnsToZeroOnEveryPath) {
  Start({"--newcomer-timeout-ms", "600000"});
  // Normal completion of level 0 (and of the stream).
  {
    auto c = Subscribe("spp", 1, 0);
    Seen s = Read(*c, 1);
    EXPECT_TRUE(s.complete);
    EXPECT_EQ(s.chunks, 420u);
    EXPECT_EQ(WaitMetric("newcomers", 0), 0);
  }
  // Unknown model: never counted.
  {
    auto c = Subscribe("nope", 2, 0);
    EXPECT_EQ(Read(*c, 2).error, "ERROR_UNKNOWN_MODEL");
    EXPECT_EQ(Metric("newcomers"), 0);
  }
  // Cancel mid-level-0, then a new stream on the same connection.
  {
    auto c = Subscribe("stuck", 3);
    ASSERT_EQ(WaitMetric("newcomers", 1), 1);
    proto::ClientMessage m;
    m.mutable_cancel()->set_stream_id(3);
    ASSERT_TRUE(c->Send(m).ok());
    EXPECT_EQ(WaitMetric("newcomers", 0), 0);  // before the client read anything
    Seen s = Read(*c, 3);                       // the write that was in flight, then the cancel
    EXPECT_TRUE(s.cancelled);
    EXPECT_EQ(Metric("newcomers"), 0);          // the level-0 write finishing does not decrement again
    SubscribeOn(*c, "spp", 4);
    Seen t = Read(*c, 4);
    EXPECT_TRUE(t.complete);
    EXPECT_EQ(t.chunks, 420u);
    EXPECT_EQ(WaitMetric("newcomers", 0), 0);
    EXPECT_EQ(Metric("streams_cancelled_total"), 1);
  }
  // Disconnect mid-level-0.
  {
    auto c = Subscribe("stuck", 5);
    ASSERT_EQ(WaitMetric("newcomers", 1), 1);
    c.reset();
    EXPECT_EQ(WaitMetric("newcomers", 0), 0);
  }
  // A fatal error mid-level-0 (a malformed frame): the session lingers, the count drops.
  {
    auto c = Subscribe("stuck", 6);
    ASSERT_EQ(WaitMetric("newcomers", 1), 1);
    const uint8_t bad[] = {0xff, 0xff, 0xff, 0xff, 0xff, 0x7f};
    ASSERT_TRUE(c->SendRaw(bad).ok());
    EXPECT_EQ(WaitMetric("newcomers", 0), 0);
    EXPECT_GE(Metric("sessions_active"), 1);
  }
  // Resume holding all of level 0, then holding everything.
  {
    auto first = Subscribe("spp", 8, 0);
    Seen s = Read(*first, 8);
    ASSERT_TRUE(s.complete);
    std::string level0(3, '\0');
    level0[0] = level0[1] = '\xff';
    level0[2] = '\x0f';  // chunks 0..19: the 20 pencils of level 0
    auto c = Subscribe("spp", 9, 0, level0, s.fingerprint);
    Seen r = Read(*c, 9);
    EXPECT_TRUE(r.complete);
    EXPECT_TRUE(r.level0_complete);
    EXPECT_EQ(r.level0_chunks, 0u);
    EXPECT_EQ(r.chunks, 400u);
    EXPECT_EQ(WaitMetric("newcomers", 0), 0);
    std::string all((420 + 7) / 8, '\xff');
    SubscribeOn(*c, "spp", 10, all, s.fingerprint);
    Seen a = Read(*c, 10);
    EXPECT_TRUE(a.complete);
    EXPECT_EQ(a.chunks, 0u);
    EXPECT_EQ(WaitMetric("newcomers", 0), 0);
  }
  EXPECT_EQ(Metric("newcomers_expired_total"), 0);
}

TEST_F(NewcomerTest, ANewcomerThatDoesNotReadExpires) {
  Start({"--newcomer-timeout-ms", "100"});
  auto c = Subscribe("stuck", 1);
  ASSERT_TRUE(c);
  EXPECT_EQ(WaitMetric("newcomers_expired_total", 1), 1);
  EXPECT_EQ(Metric("newcomers"), 0);
  EXPECT_EQ(Metric("sessions_active"), 1);  // still connected, just no longer first
  // Its level 0 still arrives when it reads; the count does not move again.
  Seen s = Read(*c, 1, true);
  EXPECT_TRUE(s.level0_complete);
  EXPECT_EQ(s.level0_chunks, 20u);
  EXPECT_EQ(Metric("newcomers"), 0);
}

}  // namespace
}  // namespace lf::client
