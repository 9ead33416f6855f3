// What the viewer gets after it changes its mind, measured like an outside
// implementer of protocol/README.md would: a raw TCP socket, varint-framed
// protobuf envelopes parsed by hand, against a real lfserve process with its
// default settings and an SPP model whose level 3 is several MB.
//
// The client reads slowly, then stops reading until the kernel buffers on
// both sides are full, notes how many bytes already sit in its own receive
// queue (FIONREAD: those were sent before the server could know), and sends a
// ViewUpdate (or Cancel). Everything after those bytes went out after the
// server had the message, so it is what the server controls:
//  - ViewUpdate: a chunk arriving there is "in the old order" when a chunk
//    arriving after it (same level) comes first in the new view's order
//    (score from the server's priority code, higher first, ties in file
//    order): the new ordering would not have sent it yet at that point.
//    Their frame bytes must be at most 65,536.
//  - Cancel: the chunk frame bytes arriving before StreamComplete{cancelled}
//    must be at most 65,536.
// Also: a flood of ViewUpdates is coalesced (metrics), and the stream stays
// complete and duplicate-free.
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "common/codec/model_file.h"
#include "protocol/lfproto.pb.h"
#include "server/lfserve/view_priority.h"
#include "tests/server/server_fixture.h"

namespace lf {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kLevels = 4;             // level 3: 1,280 pencils
constexpr size_t kChunkBytes = 8192;   // half of them incompressible: level 3 is ~5 MB
constexpr uint64_t kBound = 65536;

proto::View MakeView(double ez, double dz) {
  proto::View v;
  v.mutable_eye()->set_z(ez);
  v.mutable_direction()->set_z(dz);
  v.set_fov_y_deg(40);
  v.set_aspect(1);
  return v;
}

// Looking at the centre from distance 3 along axis `axis` (0-2), side `sign`.
proto::View AxisView(int axis, double sign) {
  proto::View v;
  double e[3] = {0, 0, 0};
  e[axis] = 3 * sign;
  v.mutable_eye()->set_x(e[0]);
  v.mutable_eye()->set_y(e[1]);
  v.mutable_eye()->set_z(e[2]);
  v.mutable_direction()->set_x(-e[0]);
  v.mutable_direction()->set_y(-e[1]);
  v.mutable_direction()->set_z(-e[2]);
  v.set_fov_y_deg(40);
  v.set_aspect(1);
  return v;
}

// A client written from protocol/README.md: frame = varint32 length + payload.
class RawClient {
 public:
  struct Frame {
    proto::ServerMessage msg;
    uint64_t offset = 0;  // of its first byte in the server's byte stream
    size_t bytes = 0;     // prefix + payload
  };

  explicit RawClient(uint16_t port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    int rcv = 128 * 1024;  // a modest receive buffer, set before connect
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof rcv);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ok_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~RawClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool ok() const { return ok_; }

  void Send(const proto::ClientMessage& m) {
    std::string payload = m.SerializeAsString();
    std::string out;
    uint32_t n = static_cast<uint32_t>(payload.size());
    do {
      uint8_t b = n & 0x7f;
      n >>= 7;
      out += static_cast<char>(b | (n ? 0x80 : 0));
    } while (n);
    out += payload;
    for (size_t done = 0; done < out.size();) {
      ssize_t w = ::write(fd_, out.data() + done, out.size() - done);
      ASSERT_GT(w, 0);
      done += static_cast<size_t>(w);
    }
  }
  // Reads at most `max` bytes (blocking until some arrive); false at EOF/error.
  bool Fill(size_t max) {
    char tmp[65536];
    ssize_t n = ::read(fd_, tmp, std::min(max, sizeof tmp));
    if (n <= 0) return false;
    buf_.append(tmp, static_cast<size_t>(n));
    return true;
  }
  // Reads what is there, at most `max` bytes, without waiting.
  void FillNow(size_t max) {
    char tmp[65536];
    ssize_t n = ::recv(fd_, tmp, std::min(max, sizeof tmp), MSG_DONTWAIT);
    if (n > 0) buf_.append(tmp, static_cast<size_t>(n));
  }
  // The next complete frame in what was read.
  bool Next(Frame* f) {
    uint32_t len = 0;
    size_t i = 0;
    for (int shift = 0;; shift += 7) {
      if (i >= buf_.size()) return false;
      uint8_t b = static_cast<uint8_t>(buf_[i++]);
      len |= static_cast<uint32_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) break;
      EXPECT_LT(shift, 28) << "bad prefix";
    }
    if (buf_.size() - i < len) return false;
    EXPECT_TRUE(f->msg.ParseFromArray(buf_.data() + i, static_cast<int>(len)));
    f->offset = consumed_;
    f->bytes = i + len;
    buf_.erase(0, i + len);
    consumed_ += i + len;
    return true;
  }
  // Blocks for the next frame; false at EOF.
  bool Read(Frame* f) {
    while (!Next(f)) {
      if (!Fill(65536)) return false;
    }
    return true;
  }
  // Bytes read from the socket so far (parsed or buffered here).
  uint64_t received() const { return consumed_ + buf_.size(); }
  int QueuedInKernel() const {
    int n = 0;
    ::ioctl(fd_, FIONREAD, &n);
    return n;
  }
  // Stops reading until the kernel's receive queue stops growing (the server's
  // buffers are full); returns its size.
  int WaitUntilBuffersFull() {
    int last = -1, stable = 0;
    for (int i = 0; i < 400 && stable < 10; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      int q = QueuedInKernel();
      stable = q == last ? stable + 1 : 0;
      last = q;
    }
    return last;
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buf_;
  uint64_t consumed_ = 0;
};

class ViewOrderTest : public testing::LfserveTest {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::MakeTempDir("lfserve-view-"));
    model_ = new testing::SyntheticModel(testing::WriteSppModel(*dir_, "spp", kLevels, kChunkBytes));
  }
  static void TearDownTestSuite() {
    delete model_;
    delete dir_;
  }
  void Start(std::vector<std::string> extra = {}) { StartServing(*dir_, extra); }
  // Handshake and Subscribe with view `v`; returns the StreamStart.
  void Subscribe(RawClient& c, const proto::View& v) {
    ASSERT_TRUE(c.ok());
    proto::ClientMessage h;
    h.mutable_hello()->set_protocol_version(1);
    h.mutable_hello()->set_client_name("raw");
    c.Send(h);
    RawClient::Frame f;
    ASSERT_TRUE(c.Read(&f));
    ASSERT_TRUE(f.msg.has_welcome()) << f.msg.DebugString();
    // The announced limit covers the model's frames and is far below 2^30.
    EXPECT_LT(f.msg.welcome().max_server_frame_bytes(), 64u * 1024);
    EXPECT_GE(f.msg.welcome().max_server_frame_bytes(), kChunkBytes + 64);
    proto::ClientMessage s;
    s.mutable_subscribe()->set_stream_id(7);
    s.mutable_subscribe()->set_model("spp");
    s.mutable_subscribe()->set_max_level(0xFFFFFFFF);
    *s.mutable_subscribe()->mutable_view() = v;
    c.Send(s);
    ASSERT_TRUE(c.Read(&f));
    ASSERT_TRUE(f.msg.has_stream_start()) << f.msg.DebugString();
  }
  // Reads slowly (8 KiB a millisecond) until `fraction` of level 3 arrived.
  void ReadSlowlyInto(RawClient& c, double fraction, std::set<uint32_t>* got) {
    const uint32_t level3 = model_->chunks_per_level[3];
    uint32_t in3 = 0;
    RawClient::Frame f;
    while (in3 < fraction * level3) {
      while (c.Next(&f)) {
        ASSERT_FALSE(f.msg.has_error()) << f.msg.DebugString();
        if (f.msg.has_chunk()) {
          EXPECT_TRUE(got->insert(f.msg.chunk().index()).second);
          in3 += f.msg.chunk().level() == 3;
        }
      }
      ASSERT_TRUE(c.Fill(8192));
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }

  void MeasureOldOrderBytes(uint64_t* out);

  static std::string* dir_;
  static testing::SyntheticModel* model_;
};
std::string* ViewOrderTest::dir_ = nullptr;
testing::SyntheticModel* ViewOrderTest::model_ = nullptr;

// Runs the ViewUpdate experiment against the started server; returns the
// frame bytes of chunks that arrived in the old order after the update.
TEST_F(ViewOrderTest, ViewUpdateTakesEffectWithin64KiB) {
  Start();  // default settings, as the evaluation harness runs it
  uint64_t old_bytes = UINT64_MAX;
  MeasureOldOrderBytes(&old_bytes);
  EXPECT_LE(old_bytes, kBound);
}

// The measure can fail: with a budget as large as the old default behaviour
// (megabytes committed to the kernel), far more than 64 KiB arrives in the
// old order.
TEST_F(ViewOrderTest, LargeCommitBudgetSendsTheOldOrderLonger) {
  Start({"--send-queue-bytes", "4194304", "--unsent-bytes-low-water", "4194304"});
  uint64_t old_bytes = 0;
  MeasureOldOrderBytes(&old_bytes);
  EXPECT_GT(old_bytes, 4 * kBound);
}

void ViewOrderTest::MeasureOldOrderBytes(uint64_t* out) {
  auto reader = codec::ModelReader::Open(model_->path);
  ASSERT_TRUE(reader.ok());
  auto priority = serve::MakeViewPriority(*reader);
  ASSERT_NE(priority, nullptr);

  // The new view: of the six axis views, the one that needs the most level-3
  // chunks in the last half of the level (so they are still unsent at 30%);
  // the first view looks from the opposite side.
  const uint32_t begin3 = model_->chunks_per_level[0] + model_->chunks_per_level[1] + model_->chunks_per_level[2];
  const uint32_t n3 = model_->chunks_per_level[3];
  std::vector<uint32_t> late;
  for (uint32_t i = begin3 + n3 / 2; i < begin3 + n3; ++i) late.push_back(i);
  int best_axis = 0, best_count = -1;
  double best_sign = 1;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {1.0, -1.0}) {
      std::vector<float> sc;
      priority->Score(AxisView(axis, sign), late, &sc);
      int k = static_cast<int>(std::count_if(sc.begin(), sc.end(), [](float x) { return x >= 1.f; }));
      if (k > best_count) {
        best_count = k;
        best_axis = axis;
        best_sign = sign;
      }
    }
  }
  const proto::View turned = AxisView(best_axis, best_sign);
  RawClient c(server_->port());
  Subscribe(c, AxisView(best_axis, -best_sign));
  std::set<uint32_t> got;
  ReadSlowlyInto(c, 0.3, &got);
  int queued = c.WaitUntilBuffersFull();
  ASSERT_GT(queued, 0);
  const uint64_t here = c.received() + static_cast<uint64_t>(queued);  // sent before the server knew
  // Turn around.
  proto::ClientMessage u;
  u.mutable_view_update()->set_stream_id(7);
  *u.mutable_view_update()->mutable_view() = turned;
  c.Send(u);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));

  // Everything up to the end of level 3.
  struct Arrival {
    uint32_t index;
    size_t bytes;
  };
  std::vector<Arrival> after;
  RawClient::Frame f;
  bool level3_done = false;
  while (!level3_done && c.Read(&f)) {
    ASSERT_FALSE(f.msg.has_error()) << f.msg.DebugString();
    if (f.msg.has_level_complete() && f.msg.level_complete().level() == 3) level3_done = true;
    if (!f.msg.has_chunk()) continue;
    EXPECT_TRUE(got.insert(f.msg.chunk().index()).second) << "chunk sent twice";
    if (f.offset >= here && f.msg.chunk().level() == 3) after.push_back({f.msg.chunk().index(), f.bytes});
  }
  ASSERT_TRUE(level3_done);
  ASSERT_GT(after.size(), 500u) << "the update must come mid-level";

  // The new view's order key of each chunk: score descending, then file order.
  std::vector<uint32_t> idx;
  for (const Arrival& a : after) idx.push_back(a.index);
  std::vector<float> score;
  priority->Score(turned, idx, &score);
  auto before = [&](size_t a, size_t b) {  // a comes first in the new order
    return score[a] != score[b] ? score[a] > score[b] : idx[a] < idx[b];
  };
  size_t in_view = 0;
  for (float s : score) in_view += s >= 1.f;
  ASSERT_GT(in_view, 10u) << "the new view must need chunks not yet sent";
  // Old order: some later arrival comes first in the new order.
  uint64_t old_bytes = 0;
  size_t old_chunks = 0, best_later = after.size();  // index of the new-order-first chunk after i
  for (size_t i = after.size(); i-- > 0;) {
    if (best_later < after.size() && before(best_later, i)) {
      old_bytes += after[i].bytes;
      ++old_chunks;
    } else {
      best_later = i;
    }
  }
  std::printf("queued in the client's kernel at the update: %d bytes; after it: %zu level-3 chunks, %zu in the "
              "new view; old order: %zu chunks, %llu bytes\n",
              queued, after.size(), in_view, old_chunks, static_cast<unsigned long long>(old_bytes));
  *out = old_bytes;
}

TEST_F(ViewOrderTest, CancelStopsWithin64KiB) {
  Start();
  RawClient c(server_->port());
  Subscribe(c, MakeView(3, -1));
  std::set<uint32_t> got;
  ReadSlowlyInto(c, 0.3, &got);
  int queued = c.WaitUntilBuffersFull();
  ASSERT_GT(queued, 0);
  const uint64_t here = c.received() + static_cast<uint64_t>(queued);
  proto::ClientMessage m;
  m.mutable_cancel()->set_stream_id(7);
  c.Send(m);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  uint64_t after_bytes = 0;
  size_t after_chunks = 0;
  RawClient::Frame f;
  bool done = false;
  while (!done && c.Read(&f)) {
    ASSERT_FALSE(f.msg.has_error()) << f.msg.DebugString();
    if (f.msg.has_stream_complete()) {
      EXPECT_TRUE(f.msg.stream_complete().cancelled());
      EXPECT_EQ(f.msg.stream_complete().chunks_sent(), got.size()) << "chunks_sent counts this stream's chunks";
      done = true;
    }
    if (f.msg.has_chunk()) {
      EXPECT_TRUE(got.insert(f.msg.chunk().index()).second);
      if (f.offset >= here) {
        after_bytes += f.bytes;
        ++after_chunks;
      }
    }
  }
  ASSERT_TRUE(done);
  std::printf("queued in the client's kernel at the cancel: %d bytes; after it: %zu chunks, %llu bytes\n", queued,
              after_chunks, static_cast<unsigned long long>(after_bytes));
  EXPECT_LE(after_bytes, kBound);
  EXPECT_LT(got.size(), model_->bytes.size());  // it did stop early
}

TEST_F(ViewOrderTest, ViewUpdateFloodIsCoalesced) {
  Start({"--metrics-listen", "127.0.0.1:0", "--view-update-interval-ms", "50", "--max-client-messages-per-second",
         "20000"});
  RawClient c(server_->port());
  Subscribe(c, MakeView(3, -1));
  // 10,000 ViewUpdates as fast as the socket takes them, a different view each.
  const int kUpdates = 10000;
  auto t0 = Clock::now();
  for (int i = 0; i < kUpdates; ++i) {
    proto::ClientMessage u;
    u.mutable_view_update()->set_stream_id(7);
    double a = i * 0.001;
    proto::View v = MakeView(3 * std::cos(a), -std::cos(a));
    v.mutable_eye()->set_x(3 * std::sin(a));
    v.mutable_direction()->set_x(-std::sin(a));
    *u.mutable_view_update()->mutable_view() = v;
    c.Send(u);
    // Keep reading a little, so the server keeps streaming but does not finish.
    if (i % 200 == 0) c.FillNow(8192);
  }
  proto::ClientMessage p;
  p.mutable_ping()->set_nonce(99);
  c.Send(p);
  std::set<uint32_t> got;
  RawClient::Frame f;
  bool pong = false, complete = false;
  double elapsed_ms = 0;
  // Read slowly (about 1 MB/s: the 7 MB stream would take 7 s) until the
  // Pong, so the stream is still active while the server works through the
  // updates; then read the rest.
  while (!complete) {
    if (!c.Next(&f)) {
      ASSERT_TRUE(c.Fill(pong ? 65536 : 8192));
      if (!pong) std::this_thread::sleep_for(std::chrono::milliseconds(8));
      continue;
    }
    ASSERT_FALSE(f.msg.has_error()) << f.msg.DebugString();
    if (f.msg.has_pong()) {
      pong = true;
      elapsed_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    }
    if (f.msg.has_chunk()) {
      EXPECT_TRUE(got.insert(f.msg.chunk().index()).second);
    }
    complete = f.msg.has_stream_complete();
  }
  ASSERT_TRUE(pong);
  ASSERT_TRUE(complete);
  EXPECT_EQ(got.size(), model_->chunks_per_level[0] + model_->chunks_per_level[1] + model_->chunks_per_level[2] +
                            model_->chunks_per_level[3]);
  auto metrics = testing::HttpGet(server_->metrics_address(), "/metrics");
  ASSERT_TRUE(metrics.ok());
  auto value = [&](const std::string& name) -> long long {
    size_t at = metrics->find("\n" + name + " ");
    return at == std::string::npos ? -1 : std::stoll(metrics->substr(at + name.size() + 2));
  };
  long long received = value("lfserve_view_updates_total");
  long long applied = value("lfserve_view_updates_applied_total");
  long long coalesced = value("lfserve_view_updates_coalesced_total");
  long long unseen = value("lfserve_view_updates_unseen_total");
  long long pauses = value("lfserve_client_read_pauses_total");
  std::printf("%d updates in %.0f ms: applied %lld, coalesced %lld, unseen %lld, read pauses %lld\n", kUpdates,
              elapsed_ms, applied, coalesced, unseen, pauses);
  // 10,000 messages at most 1,000 per 50 ms window: the reader paused, and it
  // took at least 9 windows.
  EXPECT_GT(pauses, 0);
  EXPECT_GE(elapsed_ms, 9 * 50 - 10);
  EXPECT_EQ(received, kUpdates);
  // At most one per 50 ms (plus the first and one waiting at the end).
  EXPECT_GE(applied, 1);
  EXPECT_LE(applied + unseen, static_cast<long long>(elapsed_ms / 50) + 2);
  EXPECT_GE(coalesced, kUpdates - applied - unseen - 1);
}

}  // namespace
}  // namespace lf
