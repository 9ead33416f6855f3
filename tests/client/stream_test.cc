// The client library against a real lfserve process on 127.0.0.1.
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "client/lib/connection.h"
#include "client/lib/stream_client.h"
#include "server/lfserve/view_priority.h"
#include "tests/server/test_support.h"

#include "common/geometry/sphere.h"

namespace lf::client {
namespace {

using testing::ServerProcess;
using testing::SyntheticModel;

constexpr int kWaitMs = 60000;  // only matters when something is broken

// Every event, in order, thread-safe.
struct EventLog {
  std::mutex mu;
  std::vector<StreamEvent> events;
  std::function<void(const StreamEvent&)> hook;  // runs on the client thread, before recording
  void operator()(const StreamEvent& e) {
    if (hook) hook(e);
    std::lock_guard<std::mutex> l(mu);
    events.push_back(e);
  }
  std::vector<StreamEvent> Snapshot() {
    std::lock_guard<std::mutex> l(mu);
    return events;
  }
};

// Levels strictly in order, level 0 first; each LevelComplete after all
// chunks of its level; every chunk exactly once. After a reconnect the server
// repeats LevelComplete for the levels the client already holds, so those are
// checked per connection; chunk levels never decrease over the whole stream.
void ExpectOrderedAndComplete(const std::vector<StreamEvent>& events, const SyntheticModel& m) {
  std::map<uint32_t, int> seen;
  std::vector<uint32_t> per_level(m.chunks_per_level.size(), 0);
  uint32_t level = 0;
  uint32_t next_complete = 0;
  int connection = 0;
  bool first_chunk = true;
  bool all_levels_done = false;
  for (const StreamEvent& e : events) {
    if (e.connection != connection) {
      connection = e.connection;
      next_complete = 0;
    }
    if (e.kind == StreamEvent::Kind::kChunk) {
      if (first_chunk) { EXPECT_EQ(e.level, 0u) << "the first chunk must be of level 0"; }
      first_chunk = false;
      EXPECT_GE(e.level, level) << "chunk " << e.value << " of level " << e.level << " after level " << level;
      level = std::max(level, e.level);
      EXPECT_EQ(e.level, next_complete) << "chunk of level " << e.level << " before LevelComplete(" << next_complete
                                        << ") on connection " << connection;
      ++seen[e.value];
      ++per_level[e.level];
    } else if (e.kind == StreamEvent::Kind::kLevelComplete) {
      EXPECT_EQ(e.value, next_complete);
      ASSERT_LT(e.value, per_level.size());
      EXPECT_EQ(per_level[e.value], m.chunks_per_level[e.value]) << "LevelComplete(" << e.value << ") too early";
      ++next_complete;
      all_levels_done = next_complete == m.chunks_per_level.size();
    }
  }
  EXPECT_TRUE(all_levels_done);
  uint32_t total = 0;
  for (uint32_t n : m.chunks_per_level) total += n;
  EXPECT_EQ(seen.size(), total);
  for (auto& [idx, n] : seen) EXPECT_EQ(n, 1) << "chunk " << idx << " received " << n << " times";
}

class StreamTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::MakeTempDir("lfserve-models-"));
    spp_ = new SyntheticModel(testing::WriteSppModel(*dir_, "spp3", 3, 2048));
    tsp_ = new SyntheticModel(testing::WriteTwoSphereModel(*dir_, "tsp4", {4, 8, 12, 16}, 6000));
  }
  static void TearDownTestSuite() {
    delete spp_;
    delete tsp_;
    delete dir_;
  }

  std::unique_ptr<ServerProcess> StartServer(std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {"--models", *dir_, "--log-level", "debug"};
    args.insert(args.end(), extra.begin(), extra.end());
    auto s = ServerProcess::Start(args);
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    return s.ok() ? std::move(*s) : nullptr;
  }

  StreamOptions Options(const ServerProcess& s, const std::string& model, EventLog* log) {
    StreamOptions o;
    o.connect.host = "127.0.0.1";
    o.connect.port = s.port();
    o.model = model;
    o.on_event = [log](const StreamEvent& e) { (*log)(e); };
    return o;
  }

  // Streams `m` to the end and checks order, counts and byte identity.
  void StreamAndCheck(StreamOptions o, EventLog& log, const SyntheticModel& m, int min_connections) {
    StreamClient c(o);
    ASSERT_TRUE(c.Start().ok());
    Status s = c.Wait(kWaitMs);
    ASSERT_TRUE(s.ok()) << s.ToString();
    std::vector<StreamEvent> ev = log.Snapshot();
    ExpectOrderedAndComplete(ev, m);
    StreamStats st = c.stats();
    EXPECT_EQ(st.duplicate_chunks, 0u);
    EXPECT_GE(st.connections, min_connections);
    auto pm = c.model();
    ASSERT_NE(pm, nullptr);
    EXPECT_EQ(pm->complete_levels(), m.chunks_per_level.size());
    StatusOr<std::vector<uint8_t>> file = pm->AssembleFile();
    ASSERT_TRUE(file.ok()) << file.status().ToString();
    EXPECT_TRUE(*file == m.bytes) << "assembled " << file->size() << " bytes, file " << m.bytes.size();
    // The decoded payloads agree with the file's chunks.
    auto reader = codec::ModelReader::FromBytes(m.bytes, m.name);
    ASSERT_TRUE(reader.ok());
    for (uint32_t i = 0; i < reader->chunks().size(); i += 7) {
      auto rc = pm->chunk(i);
      ASSERT_NE(rc, nullptr);
      EXPECT_EQ(rc->info.crc32c, reader->chunks()[i].crc32c);
      auto raw = rc->raw();
      EXPECT_TRUE(std::vector<uint8_t>(raw.begin(), raw.end()) == *reader->ReadChunk(i)) << i;
    }
  }

  // A server with the default flags (server_) and a started client (client_)
  // of it streaming `model`, its events in log_; `tweak` may change the
  // client's options first.
  void StartStreaming(const std::string& model, const std::function<void(StreamOptions&)>& tweak = nullptr) {
    server_ = StartServer();
    ASSERT_NE(server_, nullptr);
    StreamOptions o = Options(*server_, model, &log_);
    if (tweak) tweak(o);
    client_ = std::make_unique<StreamClient>(o);
    ASSERT_TRUE(client_->Start().ok());
  }

  // StreamAndCheck of `m` (its catalog name) with the default options; the
  // client cuts each connection after `drop_after_chunks` (0: never).
  void StreamAndCheck(const ServerProcess& s, const SyntheticModel& m, int min_connections,
                      int drop_after_chunks = 0) {
    EventLog log;
    StreamOptions o = Options(s, m.name, &log);
    o.debug_drop_after_chunks = drop_after_chunks;
    StreamAndCheck(o, log, m, min_connections);
  }

  static std::string* dir_;
  static SyntheticModel* spp_;
  static SyntheticModel* tsp_;
  // StartStreaming's (the client goes first, its log last).
  EventLog log_;
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<StreamClient> client_;
};
std::string* StreamTest::dir_ = nullptr;
SyntheticModel* StreamTest::spp_ = nullptr;
SyntheticModel* StreamTest::tsp_ = nullptr;

TEST_F(StreamTest, SppLevelsInOrderAndByteIdentical) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  StreamAndCheck(*server, *spp_, 1);
}

TEST_F(StreamTest, TwoSphereLevelsInOrderAndByteIdentical) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  StreamAndCheck(*server, *tsp_, 1);
}

TEST_F(StreamTest, MaxLevelStopsEarly) {
  ASSERT_NO_FATAL_FAILURE(StartStreaming("spp3", [](StreamOptions& o) { o.max_level = 1; }));
  ASSERT_TRUE(client_->Wait(kWaitMs).ok());
  EXPECT_EQ(client_->model()->complete_levels(), 2u);
  EXPECT_EQ(client_->model()->held_chunks(), 100u);
  EXPECT_FALSE(client_->model()->AssembleFile().ok());
}

TEST_F(StreamTest, ServerSideCutMidLevelResumes) {
  // The server drops every connection after 37 chunks: the first cut is in
  // the middle of level 1 (20 + 17 of 80).
  auto server = StartServer({"--debug-drop-after-chunks", "37"});
  ASSERT_NE(server, nullptr);
  StreamAndCheck(*server, *spp_, 420 / 37);
  StreamAndCheck(*server, *tsp_, 2);
}

TEST_F(StreamTest, ClientSideCutMidLevelResumes) {
  auto server = StartServer();
  ASSERT_NE(server, nullptr);
  StreamAndCheck(*server, *spp_, 420 / 45, 45);
  StreamAndCheck(*server, *tsp_, 40 / 9, 9);
}

TEST_F(StreamTest, ServerKilledAndRestartedResumes) {
  auto server = StartServer({"--send-queue-bytes", "4096", "--socket-send-buffer-bytes", "8192"});
  ASSERT_NE(server, nullptr);
  uint16_t port = server->port();
  EventLog log;
  std::atomic<int> chunks{0};
  ServerProcess* victim = server.get();
  // On the 50th chunk (level 1), kill the server from the client thread, so
  // nothing more is read until it is gone.
  log.hook = [&](const StreamEvent& e) {
    if (e.kind == StreamEvent::Kind::kChunk && ++chunks == 50) victim->Stop(SIGKILL, 10000);
  };
  StreamOptions o = Options(*server, "spp3", &log);
  o.connect.receive_buffer_bytes = 8192;
  o.reconnect_attempts = 200;
  o.reconnect_backoff_ms = 20;
  StreamClient c(o);
  ASSERT_TRUE(c.Start().ok());
  // Wait for the kill, then restart on the same port and models directory.
  for (int i = 0; i < 6000 && victim->running(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_FALSE(victim->running());
  auto again = StartServer({"--listen", "127.0.0.1:" + std::to_string(port)});
  ASSERT_NE(again, nullptr);
  Status s = c.Wait(kWaitMs);
  ASSERT_TRUE(s.ok()) << s.ToString();
  ExpectOrderedAndComplete(log.Snapshot(), *spp_);
  EXPECT_GE(c.stats().connections, 2);
  EXPECT_EQ(c.stats().duplicate_chunks, 0u);
  EXPECT_TRUE(*c.model()->AssembleFile() == spp_->bytes);
}

TEST_F(StreamTest, UnknownModelIsAnError) {
  ASSERT_NO_FATAL_FAILURE(StartStreaming("no-such-model"));
  EXPECT_EQ(client_->Wait(kWaitMs).ToString(), "NotFound: ERROR_UNKNOWN_MODEL: unknown model 'no-such-model'");
}

TEST_F(StreamTest, PartialModelIsReadableWhileStreaming) {
  ASSERT_NO_FATAL_FAILURE(StartStreaming("tsp4"));
  ASSERT_TRUE(client_->WaitForLevel(0, kWaitMs));
  auto pm = client_->model();
  EXPECT_EQ(pm->kind(), codec::ModelKind::kTwoSphere);
  EXPECT_EQ(pm->header().name(), "tsp4");
  EXPECT_EQ(pm->level_chunks(0).size(), 4u);
  uint64_t v = 0;
  while (!client_->done()) v = pm->WaitForChange(v, 100);
  EXPECT_TRUE(client_->Wait(kWaitMs).ok());
  EXPECT_EQ(pm->complete_levels(), 4u);
}

// A view update moves the visible pencils of the current level ahead of the
// others. Small buffers bound what is already on its way when the update
// arrives; once the update takes effect, B's pencils come first, in one run.
TEST_F(StreamTest, ViewUpdateMovesVisiblePencilsAhead) {
  const std::string dir = testing::MakeTempDir("lfserve-view-");
  SyntheticModel big = testing::WriteSppModel(dir, "spp-view", 3, 8192, 9);
  auto s = ServerProcess::Start({"--models", dir, "--send-queue-bytes", "1024", "--socket-send-buffer-bytes", "16384"});
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ConnectOptions co;
  co.port = (*s)->port();
  co.receive_buffer_bytes = 16384;
  auto conn = Connection::Open(co);
  ASSERT_TRUE(conn.ok());
  ASSERT_TRUE((*conn)->Handshake("", "view-test", kWaitMs).ok());
  // View A: from inside the sphere looking along +x; view B: along -x.
  auto make_view = [](double dx) {
    proto::View v;
    v.mutable_eye();
    v.mutable_direction()->set_x(dx);
    v.set_fov_y_deg(90);
    v.set_aspect(1);
    return v;
  };
  proto::View a = make_view(1), b = make_view(-1);
  proto::ClientMessage sub;
  sub.mutable_subscribe()->set_stream_id(1);
  sub.mutable_subscribe()->set_model("spp-view");
  sub.mutable_subscribe()->set_max_level(2);
  *sub.mutable_subscribe()->mutable_view() = a;
  ASSERT_TRUE((*conn)->Send(sub).ok());

  auto visible = [&](const proto::View& v, uint64_t key) {
    namespace g = lf::geometry;
    g::Corners c = g::PatchCorners(g::Generator::kSPP, g::PatchId(key));
    return serve::ScoreRayDirection(serve::MakeViewFrustum(v), -g::Centre(c), g::AngularRadius(c)) >= 1.f;
  };
  std::vector<uint64_t> level2_before, level2_after;
  bool updated = false;
  for (;;) {
    auto m = (*conn)->Receive(kWaitMs);
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    ASSERT_TRUE(m->has_value());
    const proto::ServerMessage& msg = **m;
    if (msg.has_stream_complete()) break;
    if (!msg.has_chunk()) continue;
    const proto::Chunk& ch = msg.chunk();
    if (ch.level() == 1 && !updated) {
      // Level 0 and 1 were sorted with view A: the first level-1 chunk is in A's view.
      static bool first = true;
      if (first) { EXPECT_TRUE(visible(a, ch.key())) << "first level-1 pencil not in view A"; }
      first = false;
    }
    if (ch.level() != 2) continue;
    if (!updated) {
      level2_before.push_back(ch.key());
      EXPECT_TRUE(visible(a, ch.key()));
      proto::ClientMessage up;
      up.mutable_view_update()->set_stream_id(1);
      *up.mutable_view_update()->mutable_view() = b;
      ASSERT_TRUE((*conn)->Send(up).ok());
      // Stop reading for a moment: the server's writes then stall on the full
      // socket buffers, and what it sends next is chosen with view B (without
      // the pause a fast server may send most of the level before it reads B).
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      updated = true;
      continue;
    }
    level2_after.push_back(ch.key());
  }
  ASSERT_EQ(level2_before.size() + level2_after.size(), 320u);
  size_t n_visible_b = 0;
  for (uint64_t k : level2_after) n_visible_b += visible(b, k);
  ASSERT_GT(n_visible_b, 40u) << "view B should see a good share of the pencils";
  // The chunks already queued or in flight when the server acted on B still
  // come in A's order (how many depends on when the session read the update);
  // from the first B-visible pencil on, every B-visible pencil must come
  // before every other one. View A and B's cones do not overlap, so no pencil
  // in flight is B-visible.
  size_t first_b = 0;
  while (first_b < level2_after.size() && !visible(b, level2_after[first_b])) ++first_b;
  ASSERT_LT(first_b, level2_after.size() / 2) << "the update took effect only after half the level";
  size_t end_b = first_b;
  while (end_b < level2_after.size() && visible(b, level2_after[end_b])) ++end_b;
  for (size_t i = end_b; i < level2_after.size(); ++i) {
    EXPECT_FALSE(visible(b, level2_after[i])) << "pencil in view B at position " << i << " after one that is not";
  }
  EXPECT_EQ(end_b - first_b, n_visible_b) << "B's pencils arrive as one run";
  // Without the update, B's pencils (the far side of A) would have come last.
  EXPECT_LT(end_b, level2_after.size()) << "B's pencils came last: the update reordered nothing";
}

}  // namespace
}  // namespace lf::client
