// The only Asio translation unit of lfload (they are slow to compile).
#include "client/lfload/load_runner.h"

#include <netinet/tcp.h>
#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>
#include <random>
#include <thread>
#include <unordered_set>

#include <boost/asio.hpp>

#include "client/lfload/chunk_peek.h"
#include "client/lib/reconnect_backoff.h"
#include "common/codec/model_file.h"
#include "common/util/flags.h"
#include "protocol/framing.h"
#include "protocol/lfproto.pb.h"
#include "protocol/validate.h"

namespace lf::load {

StatusOr<std::vector<ModelWeight>> ParseModelMix(const std::string& text) {
  std::vector<ModelWeight> out;
  size_t at = 0;
  while (at <= text.size()) {
    size_t comma = text.find(',', at);
    std::string item = text.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    at = comma == std::string::npos ? text.size() + 1 : comma + 1;
    ModelWeight m;
    size_t colon = item.rfind(':');
    m.name = item.substr(0, colon);
    if (colon != std::string::npos) {
      std::string w = item.substr(colon + 1);
      if (!ParseDouble(w, &m.weight) || !(m.weight > 0) || !std::isfinite(m.weight)) {
        return Status::InvalidArgument("--model: weight '" + w + "' of '" + m.name + "' must be a positive number");
      }
    }
    if (m.name.empty()) return Status::InvalidArgument("--model: empty model name in '" + text + "'");
    out.push_back(m);
  }
  if (out.empty()) return Status::InvalidArgument("--model: no model given");
  return out;
}

namespace {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;
constexpr uint32_t kStreamId = 1;
constexpr size_t kReadBuffer = 16384;
constexpr int kPreflightReplyMs = 5000;  // Welcome and Catalog, from the Hello sent

double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

struct Shared {
  const LoadOptions* opt = nullptr;
  tcp::endpoint endpoint;
  std::vector<std::shared_ptr<const std::string>> opening;  // Hello + Subscribe per model
  proto::ServerLimits limits;
  std::vector<std::optional<codec::ModelReader>> verify;  // per model of the mix, with verify_dir
  Clock::time_point t0, deadline;
  std::atomic<int> open{0}, peak{0};
};

class Worker;

class Session : public std::enable_shared_from_this<Session> {
 public:
  Session(Worker* w, int client, int model);
  void Start(double planned_s);  // planned_s: the planned start since t0 (< 0: a repeat)
  void Stop();  // the deadline: close now
  int client() const { return rec_.client; }

 private:
  void Connect();  // a new connection (the first, or a reconnect)
  void OnConnect(const boost::system::error_code& ec);
  void DoRead();
  void OnRead(const boost::system::error_code& ec, size_t n);
  // The connection is lost (or the server asked to come back): reconnect
  // after a backoff and resume, or fail once reconnect_attempts is spent.
  void Lost(const std::string& why);
  void CloseSocket();
  void ScheduleIdleCheck();
  std::string Where() const;
  // false when the session has ended
  bool HandleFrame(std::span<const uint8_t> frame);
  bool HandleChunk(const ChunkView& c);
  // Control messages, one function per phase of the stream.
  bool HandleMessage(const proto::ServerMessage& m);
  bool HandleStreamStart(const proto::StreamStart& s);
  bool HandleHeaderRest(const proto::HeaderRest& r);
  bool HandleStreamComplete(const proto::StreamComplete& c);
  bool HandleError(const proto::Error& e);
  void AdvanceLevels();
  void ScheduleView();
  void SendView();
  void Fail(const std::string& why);
  void Done(Outcome outcome);

  Worker* w_;
  Shared* sh_;
  tcp::socket sock_;
  asio::steady_timer timer_;        // connect timeout, view updates
  asio::steady_timer retry_timer_;  // reconnect backoff
  asio::steady_timer idle_timer_;   // io_timeout_ms checks
  std::optional<proto::FrameDecoder> dec_;  // one per connection
  StreamRecord rec_;
  Clock::time_point begin_, last_read_;
  bool connected_ = false, started_ = false, complete_ = false, done_ = false;
  bool writing_ = false;
  std::string view_buf_;
  // Connections: handlers of an older connection (gen != gen_) do nothing.
  uint32_t gen_ = 0;
  int failures_ = 0;               // consecutive connections that brought no new chunk
  uint64_t chunks_at_connect_ = 0;
  bool conn_started_ = false;      // this connection's StreamStart arrived
  uint32_t rest_expected_ = 0;     // protocol 2: this connection's StreamStart.header_rest_bytes
  bool rest_received_ = false;     // ... and its HeaderRest arrived
  size_t header_prefix_ = 0;       // StreamStart.header's size (the HeaderRest continues it)
  uint64_t fingerprint_ = 0;
  std::string resume_buf_;         // Hello + Subscribe(held_chunks, fingerprint)
  // Stream state (after StreamStart).
  uint32_t chunk_count_ = 0, max_level_ = 0;
  std::vector<uint32_t> level_begin_, per_level_, held_per_level_;
  std::vector<bool> held_;
  uint32_t next_level_ = 0;
};

class Worker {
 public:
  Worker(Shared* sh, std::vector<int> clients, std::vector<int> models, std::vector<double> start_at)
      : sh_(sh), clients_(std::move(clients)), models_(std::move(models)), start_at_(std::move(start_at)),
        launch_(io_), deadline_(io_) {}

  void Run() {
    deadline_.expires_at(sh_->deadline);
    deadline_.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) OnDeadline();
    });
    ScheduleLaunch();
    io_.run();
  }

  asio::io_context& io() { return io_; }
  Shared* shared() { return sh_; }
  std::vector<StreamRecord>& records() { return records_; }
  double decode_seconds = 0;

  void Finished(Session* s, StreamRecord rec, bool again) {
    live_.erase(s);
    bool ok = rec.outcome == Outcome::kCompleted;
    int client = rec.client, model = rec.model;
    records_.push_back(std::move(rec));
    if (again && ok && !past_deadline_ && sh_->opt->repeat) {
      Launch(client, model);
      return;
    }
    --active_;
    MaybeEnd();
  }

 private:
  void Launch(int client, int model, double planned_s = -1) {
    auto s = std::make_shared<Session>(this, client, model);
    live_.insert(s.get());
    s->Start(planned_s);
  }

  void ScheduleLaunch() {
    auto now = Clock::now();
    while (next_ < clients_.size() &&
           sh_->t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(start_at_[next_])) <= now) {
      ++active_;
      Launch(clients_[next_], models_[next_], start_at_[next_]);
      ++next_;
    }
    if (next_ < clients_.size()) {
      launch_.expires_at(sh_->t0 +
                         std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(start_at_[next_])));
      launch_.async_wait([this](const boost::system::error_code& ec) {
        if (!ec && !past_deadline_) ScheduleLaunch();
      });
    }
    MaybeEnd();
  }

  void OnDeadline() {
    past_deadline_ = true;
    launch_.cancel();
    for (; next_ < clients_.size(); ++next_) {
      StreamRecord r;
      r.client = clients_[next_];
      r.model = models_[next_];
      r.start_s = start_at_[next_];
      r.outcome = Outcome::kUnfinished;
      r.error = "not started before the time bound";
      records_.push_back(std::move(r));
    }
    std::vector<Session*> live(live_.begin(), live_.end());
    for (Session* s : live) s->Stop();
  }

  void MaybeEnd() {
    if (active_ == 0 && next_ == clients_.size()) deadline_.cancel();
  }

  Shared* sh_;
  std::vector<int> clients_, models_;
  std::vector<double> start_at_;
  asio::io_context io_;
  asio::steady_timer launch_, deadline_;
  size_t next_ = 0;
  int active_ = 0;
  bool past_deadline_ = false;
  std::unordered_set<Session*> live_;
  std::vector<StreamRecord> records_;
};

Session::Session(Worker* w, int client, int model)
    : w_(w), sh_(w->shared()), sock_(w->io()), timer_(w->io()), retry_timer_(w->io()), idle_timer_(w->io()) {
  rec_.client = client;
  rec_.model = model;
}

void Session::Start(double planned_s) {
  begin_ = Clock::now();
  rec_.start_s = std::chrono::duration<double>(begin_ - sh_->t0).count();
  if (planned_s >= 0) rec_.launch_lag_ms = std::max(0.0, (rec_.start_s - planned_s) * 1000);
  if (sh_->opt->io_timeout_ms > 0) ScheduleIdleCheck();
  Connect();
}

std::string Session::Where() const {
  return sh_->endpoint.address().to_string() + ":" + std::to_string(sh_->endpoint.port());
}

void Session::Connect() {
  const uint32_t gen = ++gen_;
  connected_ = false;
  conn_started_ = false;
  rest_expected_ = 0;
  rest_received_ = false;
  chunks_at_connect_ = rec_.chunks;
  dec_.emplace((256u << 20) + 4096, kReadBuffer);
  auto self = shared_from_this();
  timer_.expires_after(std::chrono::milliseconds(sh_->opt->connect_timeout_ms));
  timer_.async_wait([this, self, gen](const boost::system::error_code& ec) {
    if (!ec && gen == gen_ && !connected_ && !done_) Lost("connect to " + Where() + " timed out");
  });
  if (sh_->opt->receive_buffer_bytes > 0) {
    // Before the connect, so the window is small from the SYN on.
    boost::system::error_code ec;
    if (!sock_.is_open()) sock_.open(sh_->endpoint.protocol(), ec);
    if (!ec) sock_.set_option(asio::socket_base::receive_buffer_size(sh_->opt->receive_buffer_bytes), ec);
  }
  sock_.async_connect(sh_->endpoint, [this, self, gen](const boost::system::error_code& ec) {
    if (gen == gen_) OnConnect(ec);
  });
}

void Session::ScheduleIdleCheck() {
  auto self = shared_from_this();
  const int every = std::max(10, sh_->opt->io_timeout_ms / 4);
  idle_timer_.expires_after(std::chrono::milliseconds(every));
  idle_timer_.async_wait([this, self](const boost::system::error_code& ec) {
    if (ec || done_) return;
    if (connected_ && !complete_ && Clock::now() - last_read_ > std::chrono::milliseconds(sh_->opt->io_timeout_ms)) {
      Lost("no data from the server for " + std::to_string(sh_->opt->io_timeout_ms) + " ms");
    }
    ScheduleIdleCheck();
  });
}

void Session::Stop() {
  if (done_) return;
  Done(complete_ ? Outcome::kCompleted : Outcome::kUnfinished);
}

void Session::CloseSocket() {
  boost::system::error_code ignored;
  if (connected_) --sh_->open;
  connected_ = false;
  sock_.shutdown(tcp::socket::shutdown_both, ignored);
  sock_.close(ignored);
}

void Session::Lost(const std::string& why) {
  if (done_) return;
  CloseSocket();
  ++gen_;  // whatever the old connection still has in flight is ignored
  writing_ = false;
  timer_.cancel();
  if (rec_.chunks > chunks_at_connect_) {
    failures_ = 0;  // this connection brought new chunks
  }
  if (++failures_ > sh_->opt->reconnect_attempts) {
    Fail(sh_->opt->reconnect_attempts == 0
             ? why
             : "gave up after " + std::to_string(failures_) + " failed connections to " + Where() +
                   " (--reconnect-attempts " + std::to_string(sh_->opt->reconnect_attempts) + "), the last: " + why);
    return;
  }
  ++rec_.reconnects;
  if (rec_.reconnect_cause.empty()) rec_.reconnect_cause = why;
  // failures_ counts the drop that brought us here.
  const int backoff = client::ReconnectBackoffMs(sh_->opt->reconnect_backoff_ms, failures_ - 1);
  const uint32_t gen = gen_;
  auto self = shared_from_this();
  retry_timer_.expires_after(std::chrono::milliseconds(backoff));
  retry_timer_.async_wait([this, self, gen](const boost::system::error_code& ec) {
    if (!ec && gen == gen_ && !done_) Connect();
  });
}

void Session::OnConnect(const boost::system::error_code& ec) {
  if (done_) return;
  if (ec) {
    const std::string why = "connect to " + Where() + ": " + ec.message();
    // Reconnects resume a stream that got going; a server that was never
    // reached is an error at once.
    if (rec_.connect_ms < 0) {
      Fail(why);
    } else {
      Lost(why);
    }
    return;
  }
  connected_ = true;
  last_read_ = Clock::now();
  timer_.cancel();
  if (rec_.connect_ms < 0) rec_.connect_ms = Ms(begin_, Clock::now());
  int open = ++sh_->open;
  int peak = sh_->peak.load();
  while (open > peak && !sh_->peak.compare_exchange_weak(peak, open)) {
  }
  boost::system::error_code ignored;
  sock_.set_option(tcp::no_delay(true), ignored);
  auto self = shared_from_this();
  std::shared_ptr<const std::string> buf = sh_->opening[rec_.model];
  if (started_) {
    // Resuming: the same opening, but the Subscribe lists what is held.
    resume_buf_.clear();
    proto::ClientMessage hello;
    hello.mutable_hello()->set_protocol_version(sh_->opt->protocol_version);
    hello.mutable_hello()->set_client_name("lfload");
    hello.mutable_hello()->set_access_token(sh_->opt->access_token);
    proto::ClientMessage sub;
    proto::Subscribe* s = sub.mutable_subscribe();
    s->set_stream_id(kStreamId);
    s->set_model(sh_->opt->models[static_cast<size_t>(rec_.model)].name);
    s->set_max_level(sh_->opt->max_level < 0 ? UINT32_MAX : static_cast<uint32_t>(sh_->opt->max_level));
    std::string bits((held_.size() + 7) / 8, '\0');
    for (size_t i = 0; i < held_.size(); ++i)
      if (held_[i]) bits[i >> 3] = static_cast<char>(bits[i >> 3] | (1 << (i & 7)));
    s->set_held_chunks(std::move(bits));
    s->set_fingerprint(fingerprint_);
    if (!proto::AppendFrame(hello, 65536, &resume_buf_).ok() ||
        !proto::AppendFrame(sub, size_t{1} << 20, &resume_buf_).ok()) {
      Fail("cannot frame the resuming subscribe");
      return;
    }
    buf = std::make_shared<const std::string>(resume_buf_);
  }
  const uint32_t gen = gen_;
  writing_ = true;
  asio::async_write(sock_, asio::buffer(*buf), [this, self, buf, gen](const boost::system::error_code& ec, size_t) {
    if (gen != gen_ || done_) return;
    writing_ = false;
    if (ec) {
      Lost("sending hello/subscribe: " + ec.message());
      return;
    }
    if (rec_.hello_sent_ms < 0) rec_.hello_sent_ms = Ms(begin_, Clock::now());
  });
  DoRead();
}

void Session::DoRead() {
  std::span<uint8_t> room = dec_->Prepare(1);
  auto self = shared_from_this();
  const uint32_t gen = gen_;
  sock_.async_read_some(asio::buffer(room.data(), std::min(room.size(), kReadBuffer)),
                        [this, self, gen](const boost::system::error_code& ec, size_t n) {
                          if (gen == gen_) OnRead(ec, n);
                        });
}

void Session::OnRead(const boost::system::error_code& ec, size_t n) {
  if (done_) return;
  if (ec) {
    if (ec == asio::error::eof) {
      if (complete_) {  // held open, then closed by the server (e.g. its idle timeout)
        Done(Outcome::kCompleted);
        return;
      }
      Status s = dec_->Finish();
      Lost("server closed the connection after " + std::to_string(rec_.chunks) + " of " +
           (started_ ? std::to_string(rec_.chunks_expected) : std::string("?")) + " chunks" +
           (s.ok() ? "" : " (" + s.message() + ")"));
    } else {
      Lost("read: " + ec.message());
    }
    return;
  }
  last_read_ = Clock::now();
  dec_->Commit(n);
  rec_.bytes += n;
  const uint32_t gen = gen_;
  for (;;) {
    std::span<const uint8_t> frame;
    proto::FrameDecoder::Result r = dec_->Next(&frame);
    if (r == proto::FrameDecoder::Result::kNeedMore) break;
    if (r == proto::FrameDecoder::Result::kError) {
      Fail("bad frame: " + dec_->status().message());
      return;
    }
    if (!HandleFrame(frame)) return;
    if (gen != gen_) return;  // the frame ended this connection (a retryable error): a reconnect is under way
  }
  if (complete_) dec_->ShrinkIfIdle();
  DoRead();
}

bool Session::HandleFrame(std::span<const uint8_t> frame) {
  if (IsChunkFrame(frame)) {
    auto c = PeekChunk(frame, sh_->limits);
    if (!c.ok()) {
      Fail(c.status().ToString());
      return false;
    }
    return HandleChunk(*c);
  }
  auto m = proto::ParseServerMessage(frame, sh_->limits);
  if (!m.ok()) {
    Fail(m.status().ToString());
    return false;
  }
  return HandleMessage(*m);
}

bool Session::HandleChunk(const ChunkView& c) {
  if (!conn_started_) {
    Fail("chunk before stream_start");
    return false;
  }
  if (c.stream_id != kStreamId) {
    Fail("chunk of stream " + std::to_string(c.stream_id) + ", expected " + std::to_string(kStreamId));
    return false;
  }
  if (c.index >= chunk_count_) {
    Fail("chunk index " + std::to_string(c.index) + " >= chunk_count " + std::to_string(chunk_count_));
    return false;
  }
  uint32_t level = static_cast<uint32_t>(
      std::upper_bound(level_begin_.begin(), level_begin_.end(), c.index) - level_begin_.begin() - 1);
  if (c.level != level) {
    Fail("chunk " + std::to_string(c.index) + " says level " + std::to_string(c.level) + ", stream_start says " +
         std::to_string(level));
    return false;
  }
  if (level > max_level_) {
    Fail("chunk " + std::to_string(c.index) + " of level " + std::to_string(level) + " beyond max_level " +
         std::to_string(max_level_));
    return false;
  }
  if (level >= 1 && rest_expected_ > 0 && !rest_received_) {
    Fail("chunk " + std::to_string(c.index) + " of level " + std::to_string(level) +
         " before the header_rest that stream_start announced");
    return false;
  }
  if (held_[c.index]) {
    Fail("chunk " + std::to_string(c.index) + " received twice" +
         (rec_.reconnects > 0 ? " (after " + std::to_string(rec_.reconnects) + " reconnects)" : std::string()));
    return false;
  }
  if (const auto& v = sh_->verify[static_cast<size_t>(rec_.model)]; v) {
    const codec::ChunkInfo& info = v->chunks()[c.index];
    std::span<const uint8_t> want = v->stored_chunk(c.index);
    if (info.level != c.level || info.key != c.key || info.raw_size != c.raw_size || info.crc32c != c.crc32c ||
        static_cast<uint32_t>(info.compression) != c.compression || want.size() != c.data.size() ||
        !std::equal(want.begin(), want.end(), c.data.begin())) {
      Fail("chunk " + std::to_string(c.index) + " differs from " + v->name());
      return false;
    }
    ++rec_.verified_chunks;
  }
  if (sh_->opt->decode) {
    if (c.compression > 1) {
      Fail("chunk " + std::to_string(c.index) + ": unknown compression " + std::to_string(c.compression));
      return false;
    }
    codec::ChunkInfo info;
    info.index = c.index;
    info.level = c.level;
    info.key = c.key;
    info.offset = c.offset;
    info.stored_size = static_cast<uint32_t>(c.data.size());
    info.raw_size = c.raw_size;
    info.crc32c = c.crc32c;
    info.compression = static_cast<codec::Compression>(c.compression);
    auto t = Clock::now();
    auto raw = codec::DecodeChunk(info, c.data, static_cast<uint32_t>(sh_->limits.max_chunk_bytes));
    w_->decode_seconds += std::chrono::duration<double>(Clock::now() - t).count();
    if (!raw.ok()) {
      Fail(raw.status().ToString());
      return false;
    }
    rec_.raw_bytes += raw->size();
  }
  held_[c.index] = true;
  if (rec_.first_chunk_ms < 0) rec_.first_chunk_ms = Ms(begin_, Clock::now());
  ++held_per_level_[level];
  ++rec_.chunks;
  rec_.chunk_data_bytes += c.data.size();
  AdvanceLevels();
  return true;
}

void Session::AdvanceLevels() {
  auto now = Clock::now();
  while (next_level_ <= max_level_ && next_level_ < per_level_.size() &&
         held_per_level_[next_level_] >= per_level_[next_level_]) {
    rec_.level_ms[next_level_] = Ms(begin_, now);
    if (next_level_ == 0) rec_.first_level_ms = rec_.level_ms[0];
    ++next_level_;
  }
}

bool Session::HandleMessage(const proto::ServerMessage& m) {
  switch (m.msg_case()) {
    case proto::ServerMessage::kWelcome:
      if (rec_.welcome_ms < 0) rec_.welcome_ms = Ms(begin_, Clock::now());  // the first connection's
      return true;
    case proto::ServerMessage::kStreamStart:
      return HandleStreamStart(m.stream_start());
    case proto::ServerMessage::kLevelComplete:
      return true;  // the client's own count decides (AdvanceLevels)
    case proto::ServerMessage::kHeaderRest:
      return HandleHeaderRest(m.header_rest());
    case proto::ServerMessage::kStreamComplete:
      return HandleStreamComplete(m.stream_complete());
    case proto::ServerMessage::kError:
      return HandleError(m.error());
    case proto::ServerMessage::kPong:
    case proto::ServerMessage::kCatalog:
      return true;
    case proto::ServerMessage::kChunk:  // parsed by the fast path; cannot get here
    case proto::ServerMessage::MSG_NOT_SET:
      break;
  }
  Fail(std::string("unexpected message ") + proto::MessageName(m));
  return false;
}

bool Session::HandleStreamStart(const proto::StreamStart& s) {
  if (conn_started_) {
    Fail("second stream_start");
    return false;
  }
  conn_started_ = true;
  rest_expected_ = s.header_rest_bytes();
  header_prefix_ = s.header().size();
  if (started_) {
    // A resumed stream (possibly another server behind a balancer): the
    // same model, and exactly the chunks not yet held to come.
    const uint32_t left = rec_.chunks_expected - static_cast<uint32_t>(rec_.chunks);
    if (s.fingerprint() != fingerprint_) {
      Fail("model '" + s.model() + "' changed while resuming (fingerprint differs)");
      return false;
    }
    if (s.chunk_count() != chunk_count_ || s.max_level() != max_level_ ||
        !std::equal(per_level_.begin(), per_level_.end(), s.chunks_per_level().begin(), s.chunks_per_level().end()) ||
        s.chunks_to_send() != left) {
      Fail("resumed stream_start announces " + std::to_string(s.chunks_to_send()) + " chunks to send, " +
           std::to_string(left) + " are missing (or other counts)");
      return false;
    }
    if (sh_->opt->view_updates_hz > 0) ScheduleView();
    return true;
  }
  started_ = true;
  fingerprint_ = s.fingerprint();
  if (const auto& v = sh_->verify[static_cast<size_t>(rec_.model)]; v) {
    std::span<const uint8_t> h = v->header_message();
    // Protocol 2: the header may end in a HeaderRest (checked when it comes).
    if (s.chunk_count() != v->chunks().size() || s.header().size() + s.header_rest_bytes() != h.size() ||
        !std::equal(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(s.header().size()),
                    reinterpret_cast<const uint8_t*>(s.header().data()))) {
      Fail("stream_start of '" + s.model() + "' differs from " + v->name() + " (header or chunk count)");
      return false;
    }
  }
  rec_.stream_start_ms = Ms(begin_, Clock::now());
  chunk_count_ = s.chunk_count();
  max_level_ = s.max_level();
  rec_.chunks_expected = s.chunks_to_send();
  size_t levels = s.chunks_per_level_size();
  if (levels == 0 || max_level_ >= levels) {
    Fail("stream_start: max_level " + std::to_string(max_level_) + " with " + std::to_string(levels) + " levels");
    return false;
  }
  per_level_.assign(s.chunks_per_level().begin(), s.chunks_per_level().end());
  level_begin_.assign(levels, 0);
  for (size_t l = 1; l < levels; ++l) level_begin_[l] = level_begin_[l - 1] + per_level_[l - 1];
  held_per_level_.assign(levels, 0);
  held_.assign(chunk_count_, false);
  rec_.level_ms.assign(max_level_ + 1, -1);
  AdvanceLevels();  // empty levels
  if (sh_->opt->view_updates_hz > 0) ScheduleView();
  return true;
}

bool Session::HandleHeaderRest(const proto::HeaderRest& r) {
  if (!conn_started_) {
    Fail("header_rest before stream_start");
    return false;
  }
  if (r.stream_id() != kStreamId) {
    Fail("header_rest of stream " + std::to_string(r.stream_id()) + ", expected " + std::to_string(kStreamId));
    return false;
  }
  if (rest_expected_ == 0 || rest_received_) {
    Fail(rest_received_ ? "second header_rest" : "header_rest that stream_start did not announce");
    return false;
  }
  if (r.data().size() != rest_expected_) {
    Fail("header_rest of " + std::to_string(r.data().size()) + " bytes, stream_start announced " +
         std::to_string(rest_expected_));
    return false;
  }
  rest_received_ = true;
  if (const auto& v = sh_->verify[static_cast<size_t>(rec_.model)]; v) {
    if (header_prefix_ + r.data().size() != v->header_message().size()) {
      Fail("stream_start header and header_rest of '" + v->name() + "' make " +
           std::to_string(header_prefix_ + r.data().size()) + " bytes, the model file's header " +
           std::to_string(v->header_message().size()));
      return false;
    }
    std::span<const uint8_t> h = v->header_message().subspan(header_prefix_);
    if (!std::equal(h.begin(), h.end(), reinterpret_cast<const uint8_t*>(r.data().data()), 
                    reinterpret_cast<const uint8_t*>(r.data().data()) + r.data().size())) {
      Fail("header_rest of '" + v->name() + "' differs from the model file's header");
      return false;
    }
  }
  return true;
}

bool Session::HandleStreamComplete(const proto::StreamComplete& c) {
  if (!started_) {
    Fail("stream_complete before stream_start");
    return false;
  }
  if (c.cancelled()) {
    Fail("stream cancelled by the server");
    return false;
  }
  if (rec_.chunks != rec_.chunks_expected) {
    Fail("stream_complete after " + std::to_string(rec_.chunks) + " of " + std::to_string(rec_.chunks_expected) +
         " chunks");
    return false;
  }
  rec_.server_bytes_reported = c.bytes_sent();
  rec_.complete_ms = Ms(begin_, Clock::now());
  complete_ = true;
  timer_.cancel();
  if (sh_->opt->hold) return true;  // keep reading until the server or the deadline closes it
  Done(Outcome::kCompleted);
  return false;
}

bool Session::HandleError(const proto::Error& e) {
  std::string why = "server error " + proto::ErrorCode_Name(e.code()) + ": " + e.message();
  switch (e.code()) {
    case proto::ERROR_TIMEOUT:
    case proto::ERROR_SHUTTING_DOWN:
    case proto::ERROR_LIMIT:
    case proto::ERROR_INTERNAL:
      Lost(why);  // another connection (another server) may do
      return true;
    default:
      Fail(why);
      return false;
  }
}

void Session::ScheduleView() {
  auto self = shared_from_this();
  timer_.expires_after(std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / sh_->opt->view_updates_hz)));
  timer_.async_wait([this, self](const boost::system::error_code& ec) {
    if (ec || done_ || complete_) return;
    SendView();
    ScheduleView();
  });
}

void Session::SendView() {
  if (writing_) return;  // one write in flight; this update is skipped
  // An orbit at distance 3, a different phase per client.
  double t = std::chrono::duration<double>(Clock::now() - begin_).count();
  double a = 0.7 * rec_.client + 0.8 * t;
  proto::ClientMessage m;
  proto::ViewUpdate* u = m.mutable_view_update();
  u->set_stream_id(kStreamId);
  proto::View* v = u->mutable_view();
  v->mutable_eye()->set_x(3 * std::cos(a));
  v->mutable_eye()->set_y(0.6);
  v->mutable_eye()->set_z(3 * std::sin(a));
  v->mutable_direction()->set_x(-std::cos(a));
  v->mutable_direction()->set_y(-0.2);
  v->mutable_direction()->set_z(-std::sin(a));
  v->set_fov_y_deg(40);
  v->set_aspect(1);
  view_buf_.clear();
  if (!proto::AppendFrame(m, 65536, &view_buf_).ok()) return;
  ++rec_.view_updates;
  writing_ = true;
  auto self = shared_from_this();
  const uint32_t gen = gen_;
  asio::async_write(sock_, asio::buffer(view_buf_), [this, self, gen](const boost::system::error_code& ec, size_t) {
    if (gen != gen_) return;
    writing_ = false;
    if (!done_ && ec) Lost("sending view update: " + ec.message());
  });
}

void Session::Fail(const std::string& why) {
  if (done_) return;
  if (rec_.error.empty()) rec_.error = why;
  Done(Outcome::kError);
}

void Session::Done(Outcome outcome) {
  if (done_) return;
  done_ = true;
  rec_.outcome = outcome;
  rec_.end_ms = Ms(begin_, Clock::now());
  timer_.cancel();
  retry_timer_.cancel();
  idle_timer_.cancel();
  CloseSocket();
  bool again = outcome == Outcome::kCompleted && !sh_->opt->hold;
  w_->Finished(this, std::move(rec_), again);
}

StatusOr<tcp::endpoint> Resolve(const LoadOptions& o) {
  asio::io_context io;
  tcp::resolver resolver(io);
  boost::system::error_code ec;
  auto results = resolver.resolve(o.host, std::to_string(o.port), ec);
  if (ec || results.empty()) {
    return Status::Unavailable("cannot resolve '" + o.host + "': " + (ec ? ec.message() : "no address"));
  }
  tcp::endpoint ep = results.begin()->endpoint();
  if (!ep.address().is_loopback() && !o.allow_remote) {
    return Status::InvalidArgument("'" + o.host + "' (" + ep.address().to_string() +
                                   ") is not a loopback address; pass --allow-remote to load a remote server");
  }
  return ep;
}

}  // namespace

StatusOr<std::vector<CatalogModel>> Preflight(const LoadOptions& o) {
  LF_ASSIGN_OR_RETURN(tcp::endpoint ep, Resolve(o));
  const std::string where = ep.address().to_string() + ":" + std::to_string(ep.port());
  asio::io_context io;
  tcp::socket sock(io);
  boost::system::error_code ec;
  // Blocking connect with a timeout: async on a private io_context.
  bool connected = false, timed_out = false;
  asio::steady_timer timer(io);
  timer.expires_after(std::chrono::milliseconds(o.connect_timeout_ms));
  timer.async_wait([&](const boost::system::error_code& e) {
    if (!e && !connected) {
      timed_out = true;
      boost::system::error_code ig;
      sock.close(ig);
    }
  });
  sock.async_connect(ep, [&](const boost::system::error_code& e) {
    ec = e;
    connected = !e;
    timer.cancel();
  });
  io.run();
  if (timed_out) return Status::Unavailable("cannot connect to " + where + ": timed out");
  if (ec) return Status::Unavailable("cannot connect to " + where + ": " + ec.message());
  std::string out;
  proto::ClientMessage hello;
  hello.mutable_hello()->set_protocol_version(o.protocol_version);
  hello.mutable_hello()->set_client_name("lfload-preflight");
  hello.mutable_hello()->set_access_token(o.access_token);
  LF_RETURN_IF_ERROR(proto::AppendFrame(hello, 65536, &out));
  proto::ClientMessage cat;
  cat.mutable_catalog_request();
  LF_RETURN_IF_ERROR(proto::AppendFrame(cat, 65536, &out));
  asio::write(sock, asio::buffer(out), ec);
  if (ec) return Status::Unavailable(where + ": sending hello: " + ec.message());
  proto::FrameDecoder dec(64u << 20);
  proto::ServerLimits limits;
  // One deadline for the whole reply (Welcome, then Catalog), whatever the
  // server sends meanwhile: poll() before every read. (SO_RCVTIMEO does not
  // bound Asio's blocking reads, which wait again after EAGAIN.)
  // At most 5 s, and no longer than the run itself (--duration).
  const int reply_ms = static_cast<int>(std::clamp(o.duration_s * 1000.0, 1000.0, double{kPreflightReplyMs}));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(reply_ms);
  bool welcomed = false;
  uint64_t received = 0;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    pollfd pfd{sock.native_handle(), POLLIN, 0};
    int ready = left.count() > 0 ? ::poll(&pfd, 1, static_cast<int>(left.count())) : 0;
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) {
      return Status::Unavailable(where + ": no catalog within " + std::to_string(reply_ms) + " ms (" +
                                 (welcomed ? std::string("the server sent Welcome, then nothing more")
                                           : received > 0 ? "the server sent " + std::to_string(received) +
                                                                " bytes but no complete Welcome"
                                                          : std::string("the server accepted and sent nothing")) +
                                 "); is it an lfserve?");
    }
    std::span<uint8_t> room = dec.Prepare(1);
    size_t n = sock.read_some(asio::buffer(room.data(), room.size()), ec);
    received += n;
    if (ec) {
      return Status::Unavailable(where + ": " +
                                 (ec == asio::error::eof ? std::string("closed the connection before the catalog")
                                                         : "reading the catalog: " + ec.message()));
    }
    dec.Commit(n);
    std::span<const uint8_t> frame;
    for (;;) {
      auto r = dec.Next(&frame);
      if (r == proto::FrameDecoder::Result::kNeedMore) break;
      if (r == proto::FrameDecoder::Result::kError) return dec.status().WithContext(where);
      LF_ASSIGN_OR_RETURN(proto::ServerMessage m, proto::ParseServerMessage(frame, limits));
      if (m.has_error()) {
        return Status::Unavailable(where + ": server error " + proto::ErrorCode_Name(m.error().code()) + ": " +
                                   m.error().message());
      }
      if (m.has_welcome()) welcomed = true;
      if (!m.has_catalog()) continue;
      std::vector<CatalogModel> models;
      std::string names;
      for (const proto::CatalogEntry& e : m.catalog().models()) {
        CatalogModel c;
        c.name = e.name();
        c.kind = e.kind() == proto::MODEL_KIND_TWO_SPHERE ? "2sp" : e.kind() == proto::MODEL_KIND_SPHERE_PLANE ? "spp" : "?";
        c.max_level = e.max_level();
        c.chunk_count = e.chunk_count();
        c.file_bytes = e.file_bytes();
        models.push_back(c);
        names += (names.empty() ? "" : ", ") + c.name;
      }
      for (const ModelWeight& w : o.models) {
        bool found = std::any_of(models.begin(), models.end(), [&](const CatalogModel& c) { return c.name == w.name; });
        if (!found) {
          return Status::NotFound("unknown model '" + w.name + "' on " + where + " (catalog: " +
                                  (names.empty() ? std::string("empty") : names) + ")");
        }
      }
      boost::system::error_code ig;
      sock.shutdown(tcp::socket::shutdown_both, ig);
      return models;
    }
  }
}

StatusOr<LoadResult> RunLoad(const LoadOptions& o) {
  if (o.clients < 1) return Status::InvalidArgument("--clients must be at least 1");
  if (o.threads < 1 || o.threads > 64) return Status::InvalidArgument("--threads must be in 1..64");
  if (!(o.duration_s > 0) || !std::isfinite(o.duration_s)) return Status::InvalidArgument("--duration must be > 0 seconds");
  if (!(o.ramp_up_s >= 0) || !std::isfinite(o.ramp_up_s)) return Status::InvalidArgument("--ramp-up must be >= 0 seconds");
  if (!(o.view_updates_hz >= 0) || o.view_updates_hz > 1000) return Status::InvalidArgument("--view-updates must be in 0..1000 Hz");
  if (o.models.empty()) return Status::InvalidArgument("--model: no model given");
  if (o.reconnect_attempts < 0 || o.reconnect_attempts > 1000) return Status::InvalidArgument("--reconnect-attempts must be in 0..1000");
  if (o.reconnect_backoff_ms < 1 || o.reconnect_backoff_ms > 60000) return Status::InvalidArgument("--reconnect-backoff-ms must be in 1..60000");
  if (o.io_timeout_ms < 0) return Status::InvalidArgument("--io-timeout-ms must be >= 0");
  if (o.receive_buffer_bytes < 0) return Status::InvalidArgument("--receive-buffer-bytes must be >= 0");

  Shared sh;
  sh.opt = &o;
  LF_ASSIGN_OR_RETURN(sh.endpoint, Resolve(o));
  for (const ModelWeight& m : o.models) {
    auto s = std::make_shared<std::string>();
    proto::ClientMessage hello;
    hello.mutable_hello()->set_protocol_version(o.protocol_version);
    hello.mutable_hello()->set_client_name("lfload");
    hello.mutable_hello()->set_access_token(o.access_token);
    LF_RETURN_IF_ERROR(proto::AppendFrame(hello, 65536, s.get()));
    proto::ClientMessage sub;
    sub.mutable_subscribe()->set_stream_id(kStreamId);
    sub.mutable_subscribe()->set_model(m.name);
    sub.mutable_subscribe()->set_max_level(o.max_level < 0 ? UINT32_MAX : static_cast<uint32_t>(o.max_level));
    LF_RETURN_IF_ERROR(proto::AppendFrame(sub, 65536, s.get()));
    sh.opening.push_back(s);
    if (o.verify_dir.empty()) {
      sh.verify.emplace_back();
      continue;
    }
    StatusOr<codec::ModelReader> r = codec::ModelReader::Open(o.verify_dir + "/" + m.name + ".lfm");
    if (!r.ok()) return r.status().WithContext("--verify-dir");
    sh.verify.emplace_back(std::move(r).value());
  }

  // The model of each client: weighted, seeded, the same for a seed.
  std::vector<double> w;
  for (const auto& m : o.models) w.push_back(m.weight);
  std::mt19937_64 rng(o.seed);
  std::discrete_distribution<int> pick(w.begin(), w.end());
  std::vector<std::vector<int>> clients(o.threads), models(o.threads);
  std::vector<std::vector<double>> starts(o.threads);
  for (int i = 0; i < o.clients; ++i) {
    int t = i % o.threads;
    clients[t].push_back(i);
    models[t].push_back(o.models.size() == 1 ? 0 : pick(rng));
    starts[t].push_back(o.clients > 1 ? o.ramp_up_s * i / o.clients : 0.0);
  }

  sh.t0 = Clock::now();
  sh.deadline = sh.t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.duration_s));
  std::vector<std::unique_ptr<Worker>> workers;
  for (int t = 0; t < o.threads; ++t) {
    workers.push_back(std::make_unique<Worker>(&sh, clients[t], models[t], starts[t]));
  }
  std::vector<std::thread> threads;
  for (int t = 1; t < o.threads; ++t) threads.emplace_back([&, t] { workers[t]->Run(); });
  workers[0]->Run();
  for (auto& th : threads) th.join();

  LoadResult r;
  double last_end = 0;
  for (auto& wk : workers) {
    r.decode_seconds += wk->decode_seconds;
    for (StreamRecord& rec : wk->records()) {
      double end_ms = rec.complete_ms >= 0 ? rec.complete_ms : std::max(rec.end_ms, 0.0);
      last_end = std::max(last_end, rec.start_s + end_ms / 1000.0);
      r.streams.push_back(std::move(rec));
    }
  }
  r.elapsed_s = std::chrono::duration<double>(Clock::now() - sh.t0).count();
  r.active_s = std::max(last_end, 1e-6);
  r.peak_open = sh.peak.load();
  std::sort(r.streams.begin(), r.streams.end(), [](const StreamRecord& a, const StreamRecord& b) {
    return a.client != b.client ? a.client < b.client : a.start_s < b.start_s;
  });
  return r;
}

}  // namespace lf::load
