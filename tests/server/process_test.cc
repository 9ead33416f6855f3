// lfserve as a process: bad input, limits, timeouts, metrics, reload, TLS and
// shutdown. Each bad client runs while a well-behaved one streams correctly.
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <thread>

#include <gtest/gtest.h>

#include "client/lib/connection.h"
#include "client/lib/stream_client.h"
#include "protocol/framing.h"
#include "tests/server/server_fixture.h"

namespace lf::client {
namespace {

using testing::ServerProcess;
using testing::SyntheticModel;

constexpr int kWaitMs = 30000;

class ProcessTest : public testing::LfserveModelsTest<ProcessTest> {
 public:
  static constexpr char kModelsDirPrefix[] = "lfserve-proc-";
  static void AddModels(testing::SuiteModels& m) { model_ = &m.AddSpp("spp", 3, 4096); }

 protected:
  void Start(std::vector<std::string> extra = {}) { StartServing(models_->dir, extra); }
  // The next Error: "CODE: text" (+ " [fatal]").
  static std::string ExpectError(Connection& c) { return NextError(c, kWaitMs); }
  // Sends a CatalogRequest on `c`; the Catalog of the reply (empty, and the
  // test failed, when the reply is not one).
  static proto::Catalog RequestCatalog(Connection& c) {
    proto::ClientMessage m;
    m.mutable_catalog_request();
    EXPECT_TRUE(c.Send(m).ok());
    auto r = c.Receive(kWaitMs);
    if (!(r.ok() && r->has_value() && (*r)->has_catalog())) {
      ADD_FAILURE() << "no Catalog in reply to a CatalogRequest";
      return {};
    }
    return (*r)->catalog();
  }
  // After a fatal error the server closes: the next receive reports it.
  void ExpectClosed(Connection& c) {
    auto m = c.Receive(kWaitMs);
    ASSERT_FALSE(m.ok());
    EXPECT_EQ(m.status().code(), Status::Code::kUnavailable) << m.status().ToString();
  }
  // A full, verified stream of the model.
  void ExpectGoodStream(int* out_connections = nullptr) {
    StreamStats st;
    ASSERT_NO_FATAL_FAILURE(ExpectWholeStream("spp", model_->bytes, kWaitMs, &st));
    EXPECT_EQ(st.duplicate_chunks, 0u);
    if (out_connections) *out_connections = st.connections;
  }
  void SendBytes(Connection& c, const std::string& bytes) {
    ASSERT_TRUE(c.SendRaw({reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()}).ok());
  }
  std::string HelloFrame(uint32_t version = proto::kProtocolVersion, const std::string& token = "") {
    proto::ClientMessage m;
    m.mutable_hello()->set_protocol_version(version);
    m.mutable_hello()->set_access_token(token);
    std::string f;
    EXPECT_TRUE(proto::AppendFrame(m, 1 << 20, &f).ok());
    return f;
  }

  static inline const SyntheticModel* model_ = nullptr;
};

TEST_F(ProcessTest, HelpAndBadFlags) {
  std::string cmd = std::string(LFSERVE_PATH) + " --help";
  FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  EXPECT_EQ(::pclose(p), 0);
  EXPECT_NE(out.find("--listen"), std::string::npos);
  EXPECT_NE(out.find("--metrics-listen"), std::string::npos);
  EXPECT_NE(std::system((std::string(LFSERVE_PATH) + " --models /nonexistent-dir --listen 127.0.0.1:0 2>/dev/null").c_str()), 0);
  EXPECT_NE(std::system((std::string(LFSERVE_PATH) + " --listen 127.0.0.1:0 2>/dev/null").c_str()), 0);
}

TEST_F(ProcessTest, WrongProtocolVersion) {
  Start();
  auto c = Open();
  SendBytes(*c, HelloFrame(7));
  EXPECT_EQ(ExpectError(*c),
            "ERROR_VERSION_MISMATCH: protocol version 7 is not supported; this server speaks versions 1 to 2 [fatal]");
  ExpectClosed(*c);
  auto z = Open();
  SendBytes(*z, HelloFrame(0));
  EXPECT_EQ(ExpectError(*z),
            "ERROR_VERSION_MISMATCH: protocol version 0 is not supported; this server speaks versions 1 to 2 [fatal]");
  // Both versions are spoken, each answered in its own.
  for (uint32_t v : {1u, 2u}) {
    auto k = Open();
    SendBytes(*k, HelloFrame(v));
    auto w = k->Receive(kWaitMs);
    ASSERT_TRUE(w.ok() && w->has_value() && (*w)->has_welcome()) << v;
    EXPECT_EQ((*w)->welcome().protocol_version(), v);
  }
  ExpectGoodStream();
}

TEST_F(ProcessTest, AccessToken) {
  Start({"--access-token", "s3cret"});
  {
    auto c = Open();
    SendBytes(*c, HelloFrame(1, "wrong"));
    EXPECT_EQ(ExpectError(*c), "ERROR_UNAUTHENTICATED: the access token is wrong [fatal]");
  }
  {
    auto c = Open();
    SendBytes(*c, HelloFrame(1, ""));
    EXPECT_EQ(ExpectError(*c), "ERROR_UNAUTHENTICATED: this server requires an access token [fatal]");
  }
  auto c = Open();
  auto w = c->Handshake("s3cret", "t", kWaitMs);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_EQ(w->protocol_version(), 1u);
  // The stream client reports a wrong token as a permanent error.
  StreamOptions o;
  o.connect = Co();
  o.model = "spp";
  o.access_token = "nope";
  StreamClient sc(o);
  EXPECT_EQ(sc.Start().ToString(), "InvalidArgument: ERROR_UNAUTHENTICATED: the access token is wrong");
}

// Protocol 2 holds a 2SP header's codebooks back until level 0 is out;
// protocol 1 gets the header whole in StreamStart. Either way the header is
// the file's, byte for byte, and the order is StreamStart, level 0,
// LevelComplete(0), [HeaderRest], level 1...
TEST_F(ProcessTest, CodebooksFollowLevelZeroInProtocolTwo) {
  const std::string dir = testing::MakeTempDir("lfserve-cb-");
  SyntheticModel m = testing::WriteTwoSphereModel(dir, "cb", {1, 2, 2}, 600, 2, 30000);
  auto reader = codec::ModelReader::FromBytes(m.bytes, "cb.lfm");
  ASSERT_TRUE(reader.ok());
  const auto hm = reader->header_message();
  const std::string header(hm.begin(), hm.end());
  auto s = ServerProcess::Start({"--models", dir});
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ConnectOptions co;
  co.port = (*s)->port();
  for (uint32_t version : {1u, 2u}) {
    for (uint32_t max_level : {0u, 2u}) {
      auto c = Connection::Open(co);
      ASSERT_TRUE(c.ok());
      SendBytes(**c, HelloFrame(version));
      proto::ClientMessage sub;
      sub.mutable_subscribe()->set_stream_id(5);
      sub.mutable_subscribe()->set_model("cb");
      sub.mutable_subscribe()->set_max_level(max_level);
      ASSERT_TRUE((*c)->Send(sub).ok());
      std::string got, order;
      uint32_t rest = 0;
      for (bool done = false; !done;) {
        auto r = (*c)->Receive(kWaitMs);
        ASSERT_TRUE(r.ok() && r->has_value()) << version << " " << max_level;
        const proto::ServerMessage& msg = **r;
        if (msg.has_stream_start()) {
          got = msg.stream_start().header();
          rest = msg.stream_start().header_rest_bytes();
          order += "S";
        } else if (msg.has_header_rest()) {
          EXPECT_EQ(msg.header_rest().stream_id(), 5u);
          EXPECT_EQ(msg.header_rest().data().size(), rest);
          got += msg.header_rest().data();
          order += "R";
        } else if (msg.has_chunk()) {
          order += std::to_string(msg.chunk().level());
        } else if (msg.has_level_complete()) {
          order += "L";
        } else if (msg.has_stream_complete()) {
          done = true;
        }
      }
      if (version == 1) {
        EXPECT_EQ(rest, 0u);
        EXPECT_EQ(got, header);
        EXPECT_EQ(order, max_level == 0 ? "S0L" : "S0L11L22L");
      } else {
        EXPECT_GT(rest, 30000u);
        EXPECT_LT(header.size() - rest, 200u);  // the rest of the header is small
        EXPECT_EQ(got, max_level == 0 ? header.substr(0, header.size() - rest) : header);
        EXPECT_EQ(order, max_level == 0 ? "S0L" : "S0LR11L22L");
      }
    }
  }
}

TEST_F(ProcessTest, UnknownModelAndCatalog) {
  Start();
  auto c = Open();
  ASSERT_TRUE(c->Handshake("", "t", kWaitMs).ok());
  proto::ClientMessage m;
  m.mutable_subscribe()->set_stream_id(3);
  m.mutable_subscribe()->set_model("../../etc/passwd");
  ASSERT_TRUE(c->Send(m).ok());
  EXPECT_EQ(ExpectError(*c), "ERROR_UNKNOWN_MODEL: unknown model '../../etc/passwd'");
  // Not fatal: the session goes on.
  const proto::Catalog cat = RequestCatalog(*c);
  ASSERT_EQ(cat.models_size(), 1);
  const proto::CatalogEntry& e = cat.models(0);
  EXPECT_EQ(e.name(), "spp");
  EXPECT_EQ(e.kind(), proto::MODEL_KIND_SPHERE_PLANE);
  EXPECT_EQ(e.chunk_count(), 420u);
  EXPECT_EQ(e.max_level(), 2u);
  EXPECT_EQ(e.file_bytes(), model_->bytes.size());
}

TEST_F(ProcessTest, OutOfOrderAndEmptyMessages) {
  Start();
  {
    auto c = Open();
    proto::ClientMessage m;
    m.mutable_subscribe()->set_model("spp");
    ASSERT_TRUE(c->Send(m).ok());
    EXPECT_EQ(ExpectError(*c), "ERROR_UNEXPECTED_MESSAGE: expected hello first, got subscribe [fatal]");
    ExpectClosed(*c);
  }
  {
    auto c = Open();
    ASSERT_TRUE(c->Handshake("", "t", kWaitMs).ok());
    SendBytes(*c, HelloFrame());
    EXPECT_EQ(ExpectError(*c), "ERROR_UNEXPECTED_MESSAGE: hello sent twice [fatal]");
  }
  {
    auto c = Open();
    ASSERT_TRUE(c->Handshake("", "t", kWaitMs).ok());
    SendBytes(*c, std::string(1, '\0'));  // an empty envelope
    EXPECT_EQ(ExpectError(*c), "ERROR_BAD_MESSAGE: empty or unknown message [fatal]");
  }
  ExpectGoodStream();
}

TEST_F(ProcessTest, BadFrames) {
  Start();
  std::thread good([&] { ExpectGoodStream(); });
  {
    auto c = Open();
    SendBytes(*c, std::string("\x80\x80\x80\x80\x08", 5));  // 2^31
    EXPECT_EQ(ExpectError(*c),
              "ERROR_BAD_FRAME: frame of 2147483648 bytes exceeds the limit of 65536 bytes [fatal]");
    ExpectClosed(*c);
  }
  {
    auto c = Open();
    SendBytes(*c, std::string(9, '\xff') + "\x01");  // 2^64 - 1
    EXPECT_EQ(ExpectError(*c), "ERROR_BAD_FRAME: frame length prefix is longer than 5 bytes [fatal]");
  }
  {
    auto c = Open();
    SendBytes(*c, std::string("\x04\xff\xff\xff\xff", 5));  // a frame that is not a ClientMessage
    EXPECT_EQ(ExpectError(*c), "ERROR_BAD_MESSAGE: frame of 4 bytes is not a ClientMessage [fatal]");
  }
  {
    // Random bytes.
    auto c = Open();
    std::string junk;
    uint32_t x = 12345;
    for (int i = 0; i < 4096; ++i) junk += static_cast<char>((x = x * 1103515245 + 12345) >> 24);
    SendBytes(*c, junk);
    std::string e = ExpectError(*c);
    EXPECT_TRUE(e.rfind("ERROR_BAD_FRAME", 0) == 0 || e.rfind("ERROR_BAD_MESSAGE", 0) == 0) << e;
  }
  {
    // Truncated: half a frame, then the client half-closes. It still reads,
    // so it is told why before the server closes.
    auto c = Open();
    std::string h = HelloFrame(1, std::string(100, 't'));
    SendBytes(*c, h.substr(0, h.size() / 2));
    ::shutdown(c->fd(), SHUT_WR);
    EXPECT_EQ(ExpectError(*c), "ERROR_BAD_FRAME: truncated frame: connection closed after " +
                                   std::to_string(h.size() / 2 - 1) + " of " + std::to_string(h.size() - 1) +
                                   " bytes [fatal]");
    ExpectClosed(*c);
    EXPECT_TRUE(server_->WaitForLog("truncated frame: connection closed after", kWaitMs)) << server_->Log();
  }
  {
    // Oversized client frame just over the limit.
    auto c = Open();
    proto::ClientMessage m;
    m.mutable_hello()->set_client_name(std::string(70000, 'n'));
    std::string f;
    ASSERT_TRUE(proto::AppendFrame(m, 1 << 20, &f).ok());
    SendBytes(*c, f.substr(0, 8));
    EXPECT_EQ(ExpectError(*c), "ERROR_BAD_FRAME: frame of " + std::to_string(m.ByteSizeLong()) +
                                   " bytes exceeds the limit of 65536 bytes [fatal]");
  }
  good.join();
  EXPECT_TRUE(server_->running());
}

TEST_F(ProcessTest, SlowClientsTimeOut) {
  Start({"--handshake-timeout-ms", "800", "--frame-timeout-ms", "800", "--idle-timeout-ms", "1500"});
  std::thread good([&] { ExpectGoodStream(); });
  {
    // One byte a second never completes a Hello in time.
    auto c = Open();
    std::string h = HelloFrame();
    std::string got;
    for (size_t i = 0; i < h.size() && got.empty(); ++i) {
      SendBytes(*c, h.substr(i, 1));
      auto m = c->Receive(1000);
      if (m.ok() && m->has_value() && (*m)->has_error()) got = (*m)->error().message();
    }
    EXPECT_EQ(got, "no hello within 800 ms");
  }
  {
    // After the handshake, a frame trickling in hits the frame timeout.
    auto c = Open();
    ASSERT_TRUE(c->Handshake("", "slow", kWaitMs).ok());
    SendBytes(*c, "\x10");
    EXPECT_EQ(ExpectError(*c), "ERROR_TIMEOUT: a frame took longer than 800 ms to arrive [fatal]");
  }
  {
    auto c = Open();
    ASSERT_TRUE(c->Handshake("", "idle", kWaitMs).ok());
    EXPECT_EQ(ExpectError(*c), "ERROR_TIMEOUT: idle for 1500 ms [fatal]");
  }
  good.join();
}

TEST_F(ProcessTest, ConnectionLimits) {
  Start({"--max-connections-per-address", "3"});
  std::vector<std::unique_ptr<Connection>> held;
  for (int i = 0; i < 3; ++i) {
    held.push_back(Open());
    ASSERT_TRUE(held.back()->Handshake("", "holder", kWaitMs).ok());
  }
  auto extra = Open();
  EXPECT_EQ(ExpectError(*extra), "ERROR_LIMIT: too many connections from 127.0.0.1 (limit 3) [fatal]");
  // The stream client retries a limit: freeing a slot lets it through.
  held.pop_back();
  ASSERT_TRUE(server_->WaitForLog("session_close", kWaitMs));
  ExpectGoodStream();
}

TEST_F(ProcessTest, ManyIdleConnectionsAndReaderThatNeverReads) {
  // 5,000 sockets here and 5,000 in the server (which inherits the limit).
  rlimit rl{};
  ::getrlimit(RLIMIT_NOFILE, &rl);
  rl.rlim_cur = rl.rlim_max;
  ::setrlimit(RLIMIT_NOFILE, &rl);
  if (rl.rlim_cur < 5200) GTEST_SKIP() << "needs 5,200 file descriptors, the hard limit is " << rl.rlim_max;
  Start({"--max-clients", "6000", "--max-connections-per-address", "6000", "--write-timeout-ms", "1500",
         "--socket-send-buffer-bytes", "16384"});
  auto t0 = std::chrono::steady_clock::now();
  int64_t rss0 = server_->RssKiB();
  // 5,000 idle sessions that completed the handshake.
  const int kIdle = 5000;
  std::vector<std::unique_ptr<Connection>> idle;
  for (int i = 0; i < kIdle; ++i) {
    auto c = Connection::Open(Co());
    ASSERT_TRUE(c.ok()) << i << ": " << c.status().ToString();
    ASSERT_TRUE((*c)->Handshake("", "idle", kWaitMs).ok()) << i;
    idle.push_back(std::move(*c));
  }
  int64_t rss1 = server_->RssKiB();
  std::printf("%d connections with handshake in %.2f s\n", kIdle,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  double per_session = static_cast<double>(rss1 - rss0) * 1024.0 / kIdle;
  std::printf("memory per idle session: %.0f bytes (RSS %lld KiB -> %lld KiB for %d sessions)\n", per_session,
              static_cast<long long>(rss0), static_cast<long long>(rss1), kIdle);
  EXPECT_LT(per_session, 64 * 1024);
  // A reader that subscribes and never reads: its queue stays bounded and it
  // is dropped after the write timeout.
  ConnectOptions small = Co();
  small.receive_buffer_bytes = 4096;
  auto stuck_or = Connection::Open(small);
  ASSERT_TRUE(stuck_or.ok());
  auto stuck = std::move(*stuck_or);
  ASSERT_TRUE(stuck->Handshake("", "stuck", kWaitMs).ok());
  proto::ClientMessage sub;
  sub.mutable_subscribe()->set_stream_id(1);
  sub.mutable_subscribe()->set_model("spp");
  ASSERT_TRUE(stuck->Send(sub).ok());
  // Meanwhile a good client streams everything.
  ExpectGoodStream();
  EXPECT_TRUE(server_->WaitForLog("what=write", kWaitMs)) << "the stuck reader was not dropped";
  int64_t rss2 = server_->RssKiB();
  std::printf("RSS with %d idle sessions after the stuck reader: %lld KiB\n", kIdle, static_cast<long long>(rss2));
  EXPECT_TRUE(server_->running());
}

TEST_F(ProcessTest, MetricsEndpoint) {
  Start({"--metrics-listen", "127.0.0.1:0"});
  ASSERT_FALSE(server_->metrics_address().empty());
  ExpectGoodStream();
  auto r = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(r.ok());
  const std::string& t = *r;
  EXPECT_NE(t.find("HTTP/1.1 200 OK"), std::string::npos) << t;
  EXPECT_NE(t.find("text/plain; version=0.0.4"), std::string::npos);
  EXPECT_NE(t.find("# TYPE lfserve_sessions_active gauge"), std::string::npos);
  EXPECT_NE(t.find("lfserve_streams_completed_total 1"), std::string::npos) << t;
  EXPECT_NE(t.find("lfserve_chunks_sent_total 420"), std::string::npos) << t;
  EXPECT_NE(t.find("lfserve_models 1"), std::string::npos);
  EXPECT_NE(t.find("lfserve_errors_total{code=\"ERROR_UNKNOWN_MODEL\"} 0"), std::string::npos);
  EXPECT_NE(t.find("lfserve_send_queue_bytes "), std::string::npos);
  auto nf = testing::HttpGet(server_->metrics_address(), "/other");
  ASSERT_TRUE(nf.ok());
  EXPECT_NE(nf->find("404"), std::string::npos);
}

// Issue 13 (a serving fleet): GET /ready is what a balancer's health check
// asks. 200 once the catalog is loaded; after SIGTERM with --drain-ms, 503
// "draining" while the server still serves (new sessions included), then the
// usual shutdown.
TEST_F(ProcessTest, ReadyEndpointAndDrainOnSigterm) {
  Start({"--metrics-listen", "127.0.0.1:0", "--drain-ms", "1500"});
  auto r = testing::HttpGet(server_->metrics_address(), "/ready");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_NE(r->find("HTTP/1.1 200 OK"), std::string::npos) << *r;
  EXPECT_NE(r->find("\r\n\r\nready\n"), std::string::npos) << *r;
  auto m = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(m.ok());
  EXPECT_NE(m->find("lfserve_ready 1"), std::string::npos) << *m;
  auto c = Open();
  ASSERT_TRUE(c->Handshake("", "t", kWaitMs).ok());
  auto t0 = std::chrono::steady_clock::now();
  server_->Signal(SIGTERM);
  ASSERT_TRUE(server_->WaitForLog("drain", kWaitMs)) << server_->Log();
  auto d = testing::HttpGet(server_->metrics_address(), "/ready");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_NE(d->find("HTTP/1.1 503 Service Unavailable"), std::string::npos) << *d;
  EXPECT_NE(d->find("draining"), std::string::npos) << *d;
  // Draining still serves: a whole new stream completes.
  ExpectGoodStream();
  // Then the shutdown tells the open session, after the drain time.
  EXPECT_EQ(ExpectError(*c), "ERROR_SHUTTING_DOWN: the server is shutting down [fatal]");
  EXPECT_GE(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.4);
  c.reset();
  EXPECT_EQ(server_->Stop(SIGTERM, kWaitMs), 0);
}

TEST_F(ProcessTest, DrainMsIsChecked) {
  auto s = ServerProcess::Start({"--models", models_->dir, "--drain-ms", "-1"});
  EXPECT_FALSE(s.ok());
}

TEST_F(ProcessTest, ReloadOnSighupKeepsSessionsAndSkipsDamagedFiles) {
  const std::string dir = testing::MakeTempDir("lfserve-reload-");
  testing::SyntheticModel first = testing::WriteSppModel(dir, "first", 2, 1000);
  auto s = ServerProcess::Start({"--models", dir});
  ASSERT_TRUE(s.ok());
  server_ = std::move(*s);
  auto c = Open();
  auto welcome = c->Handshake("", "reload", kWaitMs);
  ASSERT_TRUE(welcome.ok());
  // Exact: the largest frame of the one model (chunks of 1,000-1,063 bytes), not 2^30.
  EXPECT_GT(welcome->max_server_frame_bytes(), 1000u);
  EXPECT_LT(welcome->max_server_frame_bytes(), 4097u);
  // A new good model, one whose chunks are larger than anything this
  // connection's Welcome announced, and a damaged one.
  testing::WriteTwoSphereModel(dir, "second", {2, 2}, 500);
  testing::WriteSppModel(dir, "third", 1, 20000);
  std::vector<uint8_t> broken = first.bytes;
  broken[broken.size() - 10] ^= 0x55;
  ASSERT_TRUE(WriteFileAtomic(dir + "/broken.lfm", broken).ok());
  server_->Signal(SIGHUP);
  ASSERT_TRUE(server_->WaitForLog("catalog_loaded dir=" + dir + " models=3 skipped=1", kWaitMs)) << server_->Log();
  EXPECT_NE(server_->Log().find("model_skipped file=" + dir + "/broken.lfm"), std::string::npos) << server_->Log();
  // The session opened before the reload still works and sees the new catalog.
  const proto::Catalog cat = RequestCatalog(*c);
  ASSERT_EQ(cat.models_size(), 3);
  EXPECT_EQ(cat.models(0).name(), "first");
  EXPECT_EQ(cat.models(1).name(), "second");
  // The larger model is refused on this connection (non-fatal), served on a new one.
  proto::ClientMessage sub;
  sub.mutable_subscribe()->set_stream_id(4);
  sub.mutable_subscribe()->set_model("third");
  ASSERT_TRUE(c->Send(sub).ok());
  std::string e = ExpectError(*c);
  EXPECT_EQ(e.rfind("ERROR_LIMIT: model 'third' sends frames of up to ", 0), 0u) << e;
  EXPECT_EQ(e.find("[fatal]"), std::string::npos) << e;
  auto fresh = Open();
  auto w2 = fresh->Handshake("", "reload-3", kWaitMs);
  ASSERT_TRUE(w2.ok());
  EXPECT_GT(w2->max_server_frame_bytes(), 20000u);
  EXPECT_LT(w2->max_server_frame_bytes(), 20200u);
}

TEST_F(ProcessTest, TlsStream) {
  const std::string d = testing::MakeTempDir("lfserve-tls-");
  std::string cmd = "openssl req -x509 -newkey rsa:2048 -nodes -days 2 -subj /CN=localhost "
                    "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " + d + "/key.pem -out " + d +
                    "/cert.pem >/dev/null 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  Start({"--tls-cert", d + "/cert.pem", "--tls-key", d + "/key.pem"});
  StreamOptions o;
  o.connect = Co();
  o.connect.tls = true;
  o.connect.tls_ca_file = d + "/cert.pem";
  o.model = "spp";
  StreamClient c(o);
  ASSERT_TRUE(c.Start().ok());
  ASSERT_TRUE(c.Wait(kWaitMs).ok());
  EXPECT_TRUE(*c.model()->AssembleFile() == model_->bytes);
  // A client that does not trust the certificate is refused.
  ConnectOptions untrusted = Co();
  untrusted.tls = true;
  untrusted.tls_ca_file = "";
  auto bad = Connection::Open(untrusted);
  EXPECT_FALSE(bad.ok());
  // A plain client gets nothing it can read.
  auto plain = Open();
  auto w = plain->Handshake("", "plain", 3000);
  EXPECT_FALSE(w.ok());
}

TEST_F(ProcessTest, SigtermShutsDownGracefully) {
  Start();
  auto c = Open();
  ASSERT_TRUE(c->Handshake("", "t", kWaitMs).ok());
  server_->Signal(SIGTERM);
  EXPECT_EQ(ExpectError(*c), "ERROR_SHUTTING_DOWN: the server is shutting down [fatal]");
  ExpectClosed(*c);
  c.reset();
  // Wait for the exit the first SIGTERM started (signal 0 sends nothing): a second
  // SIGTERM while the shutdown is still running (a slow TSan build) kills lfserve (143).
  EXPECT_EQ(server_->Stop(0, kWaitMs), 0);
  EXPECT_TRUE(server_->Log().find("shutdown_done sessions_left=0") != std::string::npos) << server_->Log();
}

}  // namespace
}  // namespace lf::client
