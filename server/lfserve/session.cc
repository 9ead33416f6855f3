#include "server/lfserve/session.h"

#include <openssl/crypto.h>

#include <algorithm>

#include <boost/asio.hpp>

#include "common/util/log.h"
#include "protocol/framing.h"
#include "protocol/validate.h"
#include "server/lfserve/stream_start_frame.h"

namespace lf::serve {

namespace asio = boost::asio;
using boost::system::error_code;

namespace {

// Model names and other client text in messages and logs: printable ASCII only.
std::string Printable(const std::string& s) {
  std::string out;
  for (char c : s.substr(0, 256)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
  return out;
}

std::chrono::milliseconds Ms(int64_t ms) { return std::chrono::milliseconds(ms); }

// Level 0 first: the longest a writer past level 0 waits for the gate before
// it writes one batch anyway (newcomers that keep coming never starve it).
constexpr int64_t kGateHoldMs = 200;

}  // namespace

Session::Session(ServerContext& ctx, asio::ip::tcp::socket socket, asio::ssl::context* tls, std::string address,
                 std::string peer)
    : ctx_(ctx),
      transport_(std::move(socket), tls),
      address_(std::move(address)),
      peer_(std::move(peer)),
      reader_(static_cast<size_t>(ctx.config.limits.max_frame_bytes), ctx_.client_limits),
      wake_(transport_.socket().get_executor()),
      watchdog_timer_(transport_.socket().get_executor()),
      flushed_(transport_.socket().get_executor()),
      read_pause_(transport_.socket().get_executor()),
      newcomer_(ctx.metrics.newcomers),
      gate_mark_(ctx.gate) {
  ctx_.metrics.sessions_active.fetch_add(1, std::memory_order_relaxed);
  ctx_.metrics.sessions_total.fetch_add(1, std::memory_order_relaxed);
}

Session::~Session() {
  ctx_.metrics.send_queue_bytes.fetch_sub(queued_reported_, std::memory_order_relaxed);
  ctx_.metrics.sessions_active.fetch_sub(1, std::memory_order_relaxed);
  ctx_.registry.Remove(id_, address_);
  log::Info("session_close", {{"id", id_}, {"peer", peer_}, {"reason", close_reason_},
                              {"bytes_in", bytes_in_}, {"bytes_out", bytes_out_},
                              {"chunks", chunks_this_connection_}});
}

void Session::Start() {
  id_ = ctx_.registry.Register(address_, weak_from_this());
  auto now = Clock::now();
  accepted_at_ = now;
  last_activity_ = now;
  handshake_deadline_ = now + Ms(ctx_.config.limits.handshake_timeout_ms);
  log::Debug("session_open", {{"id", id_}, {"peer", peer_}, {"tls", transport_.tls()}});
  // On the way to level 0 with work ready: its Hello is in the socket already.
  if (!transport_.tls() && transport_.Available() > 0) gate_mark_.Enter();
  auto ex = transport_.socket().get_executor();
  asio::co_spawn(ex, [self = shared_from_this()] { return self->do_read(); }, asio::detached);
  asio::co_spawn(ex, [self = shared_from_this()] { return self->watchdog(); }, asio::detached);
}

void Session::Shutdown(proto::ErrorCode code, std::string message) {
  asio::post(transport_.socket().get_executor(), [self = shared_from_this(), code, m = std::move(message)] {
    if (!self->closed_ && !self->closing_) self->Fail(code, m);
  });
}

void Session::Wake() { wake_.cancel(); }

void Session::Close(const char* reason) {
  if (closed_) return;
  closed_ = true;
  if (!*close_reason_) close_reason_ = reason;
  stream_.reset();
  newcomer_.Leave();
  gate_mark_.Leave();
  transport_.Close();
  wake_.cancel();
  watchdog_timer_.cancel();
  flushed_.cancel();
  read_pause_.cancel();
}

void Session::ApplyPendingView(Clock::time_point now) {
  if (!view_pending_ || !stream_ || now < next_view_at_) return;
  view_pending_ = false;
  next_view_at_ = now + Ms(ctx_.config.limits.view_update_interval_ms);
  if (stream_->scheduler.SetView(pending_view_)) {
    ctx_.metrics.view_updates_applied.fetch_add(1, std::memory_order_relaxed);
  } else {
    ctx_.metrics.view_updates_unseen.fetch_add(1, std::memory_order_relaxed);
  }
}

void Session::Queue(const proto::ServerMessage& m) {
  std::string frame;
  Status s = proto::AppendFrame(m, UINT32_MAX, &frame);
  if (!s.ok()) {
    log::Error("encode_failed", {{"id", id_}, {"error", s.ToString()}});
    return;
  }
  QueueFrame({std::move(frame), {}, {}, nullptr, false, false, {}, false, 0});
}

void Session::QueueFrame(ControlFrame f) {
  control_bytes_ += f.head.size() + f.data.size() + f.tail.size();
  control_.push_back(std::move(f));
  if (control_bytes_ > static_cast<size_t>(ctx_.config.limits.control_queue_bytes)) {
    // The client sends requests but does not read the replies.
    log::Warn("session_dropped", {{"id", id_}, {"peer", peer_}, {"reason", "control queue over limit"},
                                  {"bytes", control_bytes_}});
    ctx_.metrics.CountError(proto::ERROR_LIMIT);
    close_reason_ = "control queue over limit";
    Close("control queue over limit");
    return;
  }
  Wake();
}

void Session::Error(proto::ErrorCode code, const std::string& message, uint32_t stream_id) {
  ctx_.metrics.CountError(code);
  log::Info("client_error", {{"id", id_}, {"peer", peer_}, {"code", proto::ErrorCode_Name(code)}, {"message", message}});
  Queue(proto::MakeError(code, message, /*fatal=*/false, stream_id));
}

void Session::Fail(proto::ErrorCode code, const std::string& message) {
  if (closing_ || closed_) return;
  ctx_.metrics.CountError(code);
  log::Info("session_fail", {{"id", id_}, {"peer", peer_}, {"code", proto::ErrorCode_Name(code)}, {"message", message}});
  if (!transport_ready_) {
    // The TLS handshake is not done: no frame can reach the peer, so close now
    // (not after the write timeout a flush would be given).
    close_reason_ = proto::ErrorCode_Name(code).c_str();
    Close(close_reason_);
    return;
  }
  proto::ServerMessage m = proto::MakeError(code, message, /*fatal=*/true, stream_ ? stream_->id : 0);
  stream_.reset();
  newcomer_.Leave();
  gate_mark_.Leave();
  close_reason_ = proto::ErrorCode_Name(code).c_str();
  Queue(m);
  closing_ = true;
  // Upper bound for flushing the error; the writer shortens it after flushing.
  linger_deadline_ = Clock::now() + Ms(ctx_.config.limits.write_timeout_ms + 2000);
  Wake();
}

// ---- Reading -----------------------------------------------------------------

asio::awaitable<void> Session::do_read() {
  auto self = shared_from_this();
  error_code ec;
  co_await transport_.Handshake(ec);
  if (ec || closed_) {
    Close("tls handshake failed");
    co_return;
  }
  transport_ready_ = true;
  asio::co_spawn(transport_.socket().get_executor(), [self] { return self->do_write(); }, asio::detached);
  // Before the reader waits for its peer: the replies to what it read go out
  // at once; without a stream, the session leaves the gate.
  const std::function<void()> before_wait = [this] {
    WriteNowIfIdle();
    if (!stream_ && gate_mark_.in() && transport_.Available() == 0) gate_mark_.Leave();
  };
  while (!closed_ && !closing_) {
    uint64_t before = bytes_in_;
    FrameReader::Result r = co_await reader_.Read(transport_, &bytes_in_, before_wait);
    ctx_.metrics.bytes_received.fetch_add(bytes_in_ - before, std::memory_order_relaxed);
    if (closed_) break;
    switch (r.kind) {
      case FrameReader::Result::Kind::kMessage: {
        // A Ping is not activity: pings alone do not keep an idle session.
        const auto received_at = Clock::now();
        if (r.message.msg_case() != proto::ClientMessage::kPing) last_activity_ = received_at;
        if (!closing_) Handle(r.message);
        // At most max_client_messages_per_second, counted in 50 ms windows:
        // past that, stop reading until the window ends (TCP pushes back).
        const int64_t rate = ctx_.config.limits.max_client_messages_per_second;
        if (rate > 0 && ++window_messages_ > std::max<int64_t>(1, rate / 20)) {
          if (received_at < window_end_ && !closed_ && !closing_) {
            ctx_.metrics.read_pauses.fetch_add(1, std::memory_order_relaxed);
            read_pause_.expires_at(window_end_);
            co_await read_pause_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
          }
          window_messages_ = 0;
          window_end_ = Clock::now() + Ms(50);
        }
        continue;
      }
      case FrameReader::Result::Kind::kClosed:
        if (!r.status.ok() && !closing_) {
          // A truncated frame, then the client half-closed: it may still
          // read, so it gets the error before the connection closes.
          log::Info("client_truncated", {{"id", id_}, {"peer", peer_}, {"error", r.status.ToString()}});
          Fail(proto::ERROR_BAD_FRAME, r.status.message());
          while (!closed_ && !send_done_) {
            flushed_.expires_at(Clock::time_point::max());
            co_await flushed_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
          }
        }
        Close("client closed");
        co_return;
      case FrameReader::Result::Kind::kIOError:
        Close("read error");
        co_return;
      case FrameReader::Result::Kind::kBadFrame:
        Fail(proto::ERROR_BAD_FRAME, r.status.message());
        break;
      case FrameReader::Result::Kind::kBadMessage:
        Fail(proto::ERROR_BAD_MESSAGE, r.status.message());
        break;
    }
  }
  if (closing_ && !closed_) {
    co_await reader_.Drain(transport_);
    Close(close_reason_);
  }
}

void Session::Handle(proto::ClientMessage& m) {
  if (!handshake_done_ && m.msg_case() != proto::ClientMessage::kHello) {
    Fail(proto::ERROR_UNEXPECTED_MESSAGE, std::string("expected hello first, got ") + proto::MessageName(m));
    return;
  }
  switch (m.msg_case()) {
    case proto::ClientMessage::kHello:
      HandleHello(m.hello());
      return;
    case proto::ClientMessage::kCatalogRequest: {
      std::shared_ptr<const Catalog> cat = ctx_.store.snapshot();
      if (cat->catalog_frame_bytes > announced_frame_bytes_) {
        Error(proto::ERROR_LIMIT, "the catalog has grown to a frame of " + std::to_string(cat->catalog_frame_bytes) +
                                      " bytes, more than the " + std::to_string(announced_frame_bytes_) +
                                      " this connection was promised; reconnect");
        return;
      }
      proto::ServerMessage r;
      *r.mutable_catalog() = cat->message;
      Queue(r);
      return;
    }
    case proto::ClientMessage::kSubscribe:
      HandleSubscribe(m.subscribe());
      return;
    case proto::ClientMessage::kViewUpdate:
      // A stale id (the stream just ended) is not an error: the messages crossed.
      if (stream_ && stream_->id == m.view_update().stream_id()) {
        // Coalesced: only the latest view is kept; it takes effect now, or
        // when view_update_interval_ms has passed since the last one did.
        ctx_.metrics.view_updates.fetch_add(1, std::memory_order_relaxed);
        if (view_pending_) ctx_.metrics.view_updates_coalesced.fetch_add(1, std::memory_order_relaxed);
        pending_view_.CopyFrom(m.view_update().view());
        view_pending_ = true;
        ApplyPendingView(Clock::now());
      }
      return;
    case proto::ClientMessage::kCancel:
      if (stream_ && stream_->id == m.cancel().stream_id()) {
        proto::ServerMessage r;
        proto::StreamComplete* c = r.mutable_stream_complete();
        c->set_stream_id(stream_->id);
        c->set_cancelled(true);
        c->set_chunks_sent(stream_->scheduler.chunks_sent());
        c->set_bytes_sent(stream_->bytes_sent);
        ctx_.metrics.streams_cancelled.fetch_add(1, std::memory_order_relaxed);
        stream_.reset();
        view_pending_ = false;
        newcomer_.Leave();
        gate_mark_.Leave();
        Queue(r);
      }
      return;
    case proto::ClientMessage::kPing: {
      proto::ServerMessage r;
      r.mutable_pong()->set_nonce(m.ping().nonce());
      std::string frame;
      (void)proto::AppendFrame(r, UINT32_MAX, &frame);
      QueueFrame({std::move(frame), {}, {}, nullptr, /*pong=*/true, false, {}, false, 0});
      return;
    }
    case proto::ClientMessage::MSG_NOT_SET:
      break;
  }
  Fail(proto::ERROR_BAD_MESSAGE, "empty or unknown message");
}

void Session::HandleHello(const proto::Hello& h) {
  if (handshake_done_) {
    Fail(proto::ERROR_UNEXPECTED_MESSAGE, "hello sent twice");
    return;
  }
  if (h.protocol_version() < proto::kMinProtocolVersion || h.protocol_version() > proto::kProtocolVersion) {
    Fail(proto::ERROR_VERSION_MISMATCH, "protocol version " + std::to_string(h.protocol_version()) +
                                            " is not supported; this server speaks versions " +
                                            std::to_string(proto::kMinProtocolVersion) + " to " +
                                            std::to_string(proto::kProtocolVersion));
    return;
  }
  const std::string& want = ctx_.config.access_token;
  if (!want.empty()) {
    const auto now = Clock::now();
    if (int64_t wait = ctx_.registry.AuthBlockedMs(address_, now); wait > 0) {
      // Guessing tokens: refused unseen until the backoff has passed.
      Fail(proto::ERROR_LIMIT, "too many wrong access tokens from " + address_ + "; try again in " +
                                   std::to_string(wait) + " ms");
      return;
    }
    const std::string& got = h.access_token();
    bool ok = got.size() == want.size() && CRYPTO_memcmp(got.data(), want.data(), want.size()) == 0;
    if (!ok) {
      ctx_.registry.NoteAuthFailure(address_, now);
      Fail(proto::ERROR_UNAUTHENTICATED, got.empty() ? "this server requires an access token"
                                                     : "the access token is wrong");
      return;
    }
    ctx_.registry.NoteAuthSuccess(address_);
  }
  handshake_done_ = true;
  protocol_ = h.protocol_version();
  hello_at_ = Clock::now();
  ctx_.metrics.accept_to_hello_ms.Observe(std::chrono::duration<double, std::milli>(hello_at_ - accepted_at_).count());
  ctx_.registry.MarkHello(id_);
  log::Info("session_hello", {{"id", id_}, {"peer", peer_}, {"client", Printable(h.client_name())}});
  proto::ServerMessage r;
  proto::Welcome* w = r.mutable_welcome();
  w->set_protocol_version(protocol_);  // the client's: this server speaks it
  w->set_server_name(ctx_.config.server_name);
  w->set_max_client_frame_bytes(static_cast<uint32_t>(ctx_.config.limits.max_frame_bytes));
  // The largest frame this connection will carry, for the catalog of now; a
  // model a later reload adds with larger frames is refused on this connection.
  announced_frame_bytes_ = std::min<uint64_t>(ctx_.store.snapshot()->max_frame_bytes, UINT32_MAX);
  w->set_max_server_frame_bytes(static_cast<uint32_t>(announced_frame_bytes_));
  ControlFrame f;
  if (Status st = proto::AppendFrame(r, UINT32_MAX, &f.head); !st.ok()) {
    log::Error("encode_failed", {{"id", id_}, {"error", st.ToString()}});
    return;
  }
  f.welcome = true;
  QueueFrame(std::move(f));
}

void Session::HandleSubscribe(const proto::Subscribe& s) {
  if (stream_) {
    Error(proto::ERROR_ALREADY_SUBSCRIBED,
          "stream " + std::to_string(stream_->id) + " is still active; cancel it first", s.stream_id());
    return;
  }
  std::shared_ptr<const Catalog> cat = ctx_.store.snapshot();
  auto it = cat->models.find(s.model());
  if (it == cat->models.end()) {
    Error(proto::ERROR_UNKNOWN_MODEL, "unknown model '" + Printable(s.model()) + "'", s.stream_id());
    return;
  }
  std::shared_ptr<const Model> model = it->second;
  if (model->max_frame_bytes > announced_frame_bytes_) {
    Error(proto::ERROR_LIMIT, "model '" + model->name + "' sends frames of up to " +
                                  std::to_string(model->max_frame_bytes) + " bytes, more than the " +
                                  std::to_string(announced_frame_bytes_) + " this connection was promised; reconnect",
          s.stream_id());
    return;
  }
  if (s.fingerprint() != 0 && s.fingerprint() != model->fingerprint) {
    Error(proto::ERROR_MODEL_CHANGED, "model '" + model->name + "' changed since the held chunks were received",
          s.stream_id());
    return;
  }
  size_t chunks = model->reader.chunks().size();
  if (s.held_chunks().size() > (chunks + 7) / 8) {
    Fail(proto::ERROR_BAD_MESSAGE, "subscribe.held_chunks has " + std::to_string(s.held_chunks().size()) +
                                       " bytes but model '" + model->name + "' has only " + std::to_string(chunks) +
                                       " chunks");
    return;
  }
  uint32_t max_level = std::min(s.max_level(), model->levels() - 1);
  std::span<const uint8_t> held(reinterpret_cast<const uint8_t*>(s.held_chunks().data()), s.held_chunks().size());
  stream_.emplace(Stream{s.stream_id(), model,
                         Scheduler(model->level_begin, max_level, held, model->priority.get(),
                                   s.has_view() ? &s.view() : nullptr)});
  ctx_.metrics.streams_started.fetch_add(1, std::memory_order_relaxed);
  view_pending_ = false;
  next_view_at_ = {};
  ++stream_serial_;
  newcomer_.Enter();
  gate_mark_.Enter();
  newcomer_since_ = Clock::now();
  subscribe_at_ = newcomer_since_;
  proto::StreamStart start;
  proto::StreamStart* st = &start;
  st->set_stream_id(s.stream_id());
  st->set_model(model->name);
  st->set_kind(model->entry.kind());
  st->set_fingerprint(model->fingerprint);
  st->set_chunk_count(static_cast<uint32_t>(chunks));
  for (uint32_t n : model->chunks_per_level) st->add_chunks_per_level(n);
  st->set_max_level(max_level);
  st->set_chunks_to_send(stream_->scheduler.chunks_to_send());
  log::Info("stream_start", {{"id", id_}, {"stream", s.stream_id()}, {"model", model->name},
                             {"max_level", max_level}, {"chunks_to_send", stream_->scheduler.chunks_to_send()}});
  // Protocol 2: the header's codebooks wait for the first chunk of level 1
  // (level 0 does not use them), so a burst of newcomers gets its level 0
  // without them; a stream of level 0 only never gets them.
  const size_t cut = protocol_ >= proto::kProtocolVersion2 ? model->header_deferred_at : model->header.size();
  if (cut < model->header.size()) {
    st->set_header_rest_bytes(static_cast<uint32_t>(model->header.size() - cut));
    stream_->header_rest_pending = max_level >= 1;
  }
  ControlFrame f;
  f.data = std::span<const uint8_t>(model->header).first(cut);
  AppendStreamStartFrame(start, f.data, &f.head, &f.tail);
  f.keep = model;
  QueueFrame(std::move(f));
}

// ---- Writing -----------------------------------------------------------------

void Session::WriteBatch::Reset() {
  EndLease();
  model.reset();
  segments.clear();
  bytes = 0;
  chunks = 0;
  only_pongs = true;
  welcome = level0_out = drop = false;
}

void Session::TakeControl(WriteBatch& b) {
  while (!control_.empty()) {
    ControlFrame& f = control_.front();
    b.only_pongs = b.only_pongs && f.pong;
    b.welcome = b.welcome || f.welcome;
    if (f.level0_serial != 0) {  // the rest of a write begun by WriteNowIfIdle
      b.level0_out = true;
      b.serial = f.level0_serial;
    }
    b.bytes += f.head.size() + f.data.size() + f.tail.size();
    b.segments.push_back(std::move(f));
    control_.pop_front();
  }
  control_bytes_ = 0;
}

void Session::FillFromScheduler(WriteBatch& b, size_t unsent) {
  const size_t budget = static_cast<size_t>(ctx_.config.limits.send_queue_bytes);
  const size_t low_water = static_cast<size_t>(ctx_.config.unsent_low_water());
  const uint64_t drop_after = static_cast<uint64_t>(ctx_.config.debug_drop_after_chunks);
  const Model& model = *b.model;
  ApplyPendingView(Clock::now());
  // Zero copy while the model's read lease holds: no one can write or
  // truncate the file until this batch's write is done (EndLease).
  if (model.lease && model.lease->BeginMapped()) b.lease = model.lease.get();
  while (stream_) {
    std::optional<Scheduler::Item> item = stream_->scheduler.Peek();
    if (!item) break;
    if (item->kind == Scheduler::Item::Kind::kChunk) {
      const codec::ChunkInfo& c = model.reader.chunks()[item->value];
      if (stream_->header_rest_pending && c.level >= 1) {
        // Protocol 2: the rest of the header, from the model's own memory.
        ControlFrame rest;
        rest.data = std::span<const uint8_t>(model.header).subspan(model.header_deferred_at);
        AppendHeaderRestFrame(stream_->id, rest.data.size(), &rest.head);
        rest.keep = b.model;
        b.bytes += rest.head.size() + rest.data.size();
        b.segments.push_back(std::move(rest));
        stream_->header_rest_pending = false;
      }
      const proto::Chunk meta = ChunkFrameMeta(c, stream_->id);
      ControlFrame seg;
      proto::AppendChunkFrameHeader(meta, c.stored_size, &seg.head);
      const size_t frame = seg.head.size() + c.stored_size;
      const bool fits = unsent + b.bytes + frame <= budget;
      if (!fits && !(b.chunks == 0 && unsent < low_water)) break;
      // The bytes as verified, or the stream ends: never a chunk that
      // fails its CRC, never a StreamComplete after one.
      Status read = Status::Ok();
      if (b.lease) {
        seg.data = model.reader.file_bytes().subspan(c.offset, c.stored_size);
        seg.from_map = true;
      } else {
        read = ReadStoredChunk(model, item->value, &seg.head);
      }
      if (!read.ok()) {
        log::Error("model_file_changed", {{"id", id_}, {"model", model.name}, {"error", read.ToString()}});
        const uint32_t sid = stream_->id;
        stream_.reset();
        newcomer_.Leave();
        gate_mark_.Leave();
        Error(proto::ERROR_MODEL_CHANGED, read.message() + "; the stream is ended (the server reloads on SIGHUP)", sid);
        break;
      }
      stream_->scheduler.Next();
      b.bytes += frame;
      stream_->bytes_sent += c.stored_size;
      b.segments.push_back(std::move(seg));
      ++chunks_this_connection_;
      ++b.chunks;
      if (drop_after > 0 && chunks_this_connection_ >= drop_after) {
        b.drop = true;
        break;
      }
      continue;
    }
    stream_->scheduler.Next();
    proto::ServerMessage m;
    if (item->kind == Scheduler::Item::Kind::kLevelComplete) {
      proto::LevelComplete* lc = m.mutable_level_complete();
      lc->set_stream_id(stream_->id);
      lc->set_level(item->value);
      lc->set_chunks_in_level(model.chunks_per_level[item->value]);
      b.level0_out = item->value == 0;
    } else {
      proto::StreamComplete* sc = m.mutable_stream_complete();
      sc->set_stream_id(stream_->id);
      sc->set_chunks_sent(stream_->scheduler.chunks_sent());
      sc->set_bytes_sent(stream_->bytes_sent);
      ctx_.metrics.streams_completed.fetch_add(1, std::memory_order_relaxed);
      log::Info("stream_complete", {{"id", id_}, {"stream", stream_->id}, {"chunks", stream_->scheduler.chunks_sent()},
                                    {"bytes", stream_->bytes_sent}});
      stream_.reset();
    }
    ControlFrame seg;
    (void)proto::AppendFrame(m, UINT32_MAX, &seg.head);
    b.bytes += seg.head.size();
    b.segments.push_back(std::move(seg));
    b.only_pongs = false;
    // Level 0 goes out alone: this stream's deeper levels then wait like
    // every other established stream's while newcomers remain.
    if (b.level0_out) break;
  }
  if (b.chunks == 0) b.EndLease();  // nothing from the map: no lease held while waiting
}

// While other sessions' level 0 is waiting, a batch of chunks goes out in
// slices of newcomer_yield_bytes with a turn of the executor between.
bool Session::CappedNow(const WriteBatch& b, size_t left) const {
  const size_t yield_bytes = static_cast<size_t>(ctx_.config.limits.newcomer_yield_bytes);
  return yield_bytes > 0 && b.chunks > 0 && !newcomer_.in() && newcomer_.others() > 0 && left > yield_bytes;
}

// One write that does not wait, straight from the map (plain TCP); then what
// it left of the chunks from the map is copied while the lease still holds
// (frame heads, StreamStart and the rest are the batch's or the model's own
// memory): the lease is never held across a wait for the peer, so a writer of
// the file waits microseconds. With TLS all of the chunks are copied (the TLS
// layer encrypts later). Leaves in b.buffers what is still to be written.
bool Session::SendFromMap(WriteBatch& b, bool capped, size_t* left) {
  const size_t yield_bytes = static_cast<size_t>(ctx_.config.limits.newcomer_yield_bytes);
  size_t n = 0;
  if (!transport_.tls()) {
    error_code ec;
    write_started_ = Clock::now();
    n = transport_.TrySend(b.buffers, capped ? yield_bytes : *left, ec);
    if (ec) {
      ctx_.metrics.send_queue_bytes.fetch_sub(queued_reported_, std::memory_order_relaxed);
      queued_reported_ = 0;
      Close(closed_ ? close_reason_ : "write error");
      return false;
    }
    if (!b.only_pongs || b.chunks > 0) last_activity_ = Clock::now();  // pongs alone are no activity
    bytes_out_ += n;
    ctx_.metrics.bytes_sent.fetch_add(n, std::memory_order_relaxed);
    ctx_.metrics.send_queue_bytes.fetch_sub(static_cast<int64_t>(n), std::memory_order_relaxed);
    queued_reported_ -= static_cast<int64_t>(n);
    *left -= n;
  }
  b.buffers.clear();
  size_t skip = n;
  auto piece = [&](const void* data, size_t size, std::string* copy) {
    if (skip >= size) {
      skip -= size;
      return;
    }
    const char* p = static_cast<const char*>(data) + skip;
    size -= skip;
    skip = 0;
    if (copy) {
      copy->assign(p, size);
      p = copy->data();
    }
    b.buffers.emplace_back(p, size);
  };
  for (ControlFrame& seg : b.segments) {
    piece(seg.head.data(), seg.head.size(), nullptr);
    if (!seg.data.empty()) piece(seg.data.data(), seg.data.size(), seg.from_map ? &seg.copy : nullptr);
    if (!seg.tail.empty()) piece(seg.tail.data(), seg.tail.size(), nullptr);
  }
  b.EndLease();
  if (capped && n > 0 && *left > 0) {
    ctx_.metrics.newcomer_yields.fetch_add(1, std::memory_order_relaxed);
    Metrics::NoteMax(ctx_.metrics.newcomer_yield_write_bytes_max, static_cast<int64_t>(n));
  }
  return true;
}

void Session::CollectBuffers(WriteBatch& b) {
  b.buffers.clear();
  for (const ControlFrame& s : b.segments) {
    b.buffers.emplace_back(s.head.data(), s.head.size());
    if (!s.data.empty()) b.buffers.emplace_back(s.data.data(), s.data.size());
    if (!s.tail.empty()) b.buffers.emplace_back(s.tail.data(), s.tail.size());
  }
  int64_t q = static_cast<int64_t>(b.bytes);
  ctx_.metrics.send_queue_bytes.fetch_add(q - queued_reported_, std::memory_order_relaxed);
  queued_reported_ = q;
  ctx_.metrics.NoteQueue(q);
}

// The reader is about to wait for its peer and the writer is idle: what the
// frames just handled queued (Welcome, StreamStart, level 0) goes out now in
// one write that does not wait, without a turn of the event loop for the
// writer. What the kernel does not take is copied into one frame at the
// front of the queue for do_write. Plain TCP, sessions before or in level 0.
void Session::WriteNowIfIdle() {
  if (!writer_idle_ || closed_ || closing_ || transport_.tls() || control_.empty()) return;
  if (stream_ && !newcomer_.in()) return;  // past level 0: the writer's own pace (and the gate)
  WriteBatch& b = inline_batch_;
  b.Reset();
  b.serial = stream_serial_;
  TakeControl(b);
  if (stream_) {
    b.model = stream_->model;
    FillFromScheduler(b, transport_.UnsentBytes());
  }
  if (b.segments.empty()) return;
  CollectBuffers(b);
  size_t left = b.bytes;
  if (!SendFromMap(b, /*capped=*/false, &left)) return;
  ctx_.metrics.chunks_sent.fetch_add(b.chunks, std::memory_order_relaxed);
  if (b.drop) {
    log::Info("debug_drop", {{"id", id_}, {"chunks", chunks_this_connection_}});
    close_reason_ = "debug drop";
    Close("debug drop");
    return;
  }
  if (left == 0) {
    NoteWritten(b);
    b.Reset();
    if (stream_ && !control_.empty()) Wake();
    return;
  }
  ControlFrame rest;
  for (const asio::const_buffer& p : b.buffers) rest.head.append(static_cast<const char*>(p.data()), p.size());
  rest.welcome = b.welcome;
  rest.level0_serial = b.level0_out ? b.serial : 0;
  gate_mark_.Leave();  // the kernel could not take it all: it waits for its peer now
  control_bytes_ += rest.head.size();
  control_.push_front(std::move(rest));
  b.Reset();
  Wake();
}

asio::awaitable<bool> Session::WriteSliced(WriteBatch& b) {
  CollectBuffers(b);
  const size_t yield_bytes = static_cast<size_t>(ctx_.config.limits.newcomer_yield_bytes);
  size_t left = b.bytes, first = 0, offset = 0;
  if (b.lease) {
    const bool capped = CappedNow(b, left);
    const size_t before = left;
    if (!SendFromMap(b, capped, &left)) co_return false;
    // The kernel could not take this session's level 0: it waits for its peer now.
    if (left > 0) gate_mark_.Leave();
    if (capped && left < before && left > 0) co_await asio::post(transport_.socket().get_executor(), asio::use_awaitable);
  }
  std::vector<asio::const_buffer>& buffers = b.buffers;
  while (left > 0) {
    const bool capped = CappedNow(b, left);
    const size_t limit = capped ? yield_bytes : left;
    b.slice.clear();
    size_t take = 0;
    for (size_t i = first; i < buffers.size() && take < limit; ++i) {
      size_t skip = i == first ? offset : 0;
      size_t n = std::min(buffers[i].size() - skip, limit - take);
      b.slice.emplace_back(static_cast<const uint8_t*>(buffers[i].data()) + skip, n);
      take += n;
    }
    write_in_flight_ = true;
    write_started_ = Clock::now();
    error_code ec;
    size_t n = co_await transport_.Write(b.slice, ec);
    write_in_flight_ = false;
    if (!b.only_pongs || b.chunks > 0) last_activity_ = Clock::now();
    bytes_out_ += n;
    ctx_.metrics.bytes_sent.fetch_add(n, std::memory_order_relaxed);
    if (ec) {
      ctx_.metrics.send_queue_bytes.fetch_sub(queued_reported_, std::memory_order_relaxed);
      queued_reported_ = 0;
      Close(closed_ ? close_reason_ : "write error");
      co_return false;
    }
    left -= n;
    int64_t sent = static_cast<int64_t>(n);
    ctx_.metrics.send_queue_bytes.fetch_sub(sent, std::memory_order_relaxed);
    queued_reported_ -= sent;
    for (size_t adv = n; adv > 0;) {
      size_t avail = buffers[first].size() - offset;
      if (adv < avail) {
        offset += adv;
        adv = 0;
      } else {
        adv -= avail;
        ++first;
        offset = 0;
      }
    }
    if (capped) {
      ctx_.metrics.newcomer_yields.fetch_add(1, std::memory_order_relaxed);
      Metrics::NoteMax(ctx_.metrics.newcomer_yield_write_bytes_max, sent);
      co_await asio::post(transport_.socket().get_executor(), asio::use_awaitable);
    }
  }
  co_return true;
}

// A batch is on its way (written to the kernel): the way-to-level-0 figures.
void Session::NoteWritten(const WriteBatch& b) {
  const auto now = Clock::now();
  auto ms = [&](Clock::time_point since) { return std::chrono::duration<double, std::milli>(now - since).count(); };
  if (b.welcome) ctx_.metrics.hello_to_welcome_ms.Observe(ms(hello_at_));
  if (b.level0_out && b.serial == stream_serial_) {
    ctx_.metrics.subscribe_to_level0_ms.Observe(ms(subscribe_at_));
    ctx_.metrics.accept_to_level0_ms.Observe(ms(accepted_at_));
    newcomer_.Leave();
    gate_mark_.Leave();
  }
}

bool Session::GateHolds() const {
  return ctx_.config.limits.newcomer_yield_bytes > 0 && stream_ && !newcomer_.in() && !gate_mark_.in() &&
         !gate_pass_ && gate_mark_.others() > 0;
}

asio::awaitable<void> Session::ParkAtGate() {
  if (!gate_registered_) {
    // Woken on this strand when the count reaches 0 (at most one wake-up registered per session).
    auto ex = transport_.socket().get_executor();
    std::weak_ptr<Session> weak = weak_from_this();
    gate_registered_ = ctx_.gate.Park([weak, ex] {
      asio::post(ex, [weak] {
        if (auto s = weak.lock()) {
          s->gate_registered_ = false;
          s->wake_.cancel();
        }
      });
    });
    if (!gate_registered_) co_return;  // the count is 0 already
  }
  wake_.expires_after(Ms(kGateHoldMs));
  error_code ec;
  co_await wake_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
  if (!ec) gate_pass_ = true;  // kGateHoldMs passed: one batch goes out
}

asio::awaitable<void> Session::do_write() {
  auto self = shared_from_this();
  const size_t low_water = static_cast<size_t>(ctx_.config.unsent_low_water());
  WriteBatch b;
  while (!closed_) {
    b.Reset();
    b.serial = stream_serial_;
    TakeControl(b);
    const bool gated = !closing_ && GateHolds();
    if (gated && b.segments.empty()) {
      co_await ParkAtGate();
      continue;
    }
    if (stream_ && !closing_ && !gated) {
      b.model = stream_->model;
      // Committed but not on the wire: what the kernel has not sent yet. The
      // next chunk is taken only if it still fits in the budget with it, or,
      // when no chunk is in this batch, if the kernel is below the low-water
      // mark; otherwise wait until it is (TCP_NOTSENT_LOWAT makes the socket
      // writable exactly then).
      const size_t unsent = transport_.UnsentBytes();
      if (b.segments.empty() && unsent >= low_water) {
        gate_mark_.Leave();  // waits for its peer to read
        write_in_flight_ = true;  // the write timeout covers a client that does not read
        write_started_ = Clock::now();
        error_code ec;
        co_await transport_.WaitWritable(ec);
        write_in_flight_ = false;
        ctx_.metrics.writable_waits.fetch_add(1, std::memory_order_relaxed);
        if (ec || closed_) {
          Close(closed_ ? close_reason_ : "write error");
          co_return;
        }
        continue;
      }
      gate_pass_ = false;
      FillFromScheduler(b, unsent);
    }
    if (b.segments.empty()) {
      if (closing_) {
        transport_.ShutdownSend();
        linger_deadline_ = Clock::now() + Ms(std::min<int64_t>(2000, ctx_.config.limits.handshake_timeout_ms));
        send_done_ = true;
        flushed_.cancel();
        co_return;
      }
      if (!control_.empty()) continue;  // queued while the batch was built (a stream that failed)
      wake_.expires_at(Clock::time_point::max());
      error_code ec;
      writer_idle_ = true;
      co_await wake_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      writer_idle_ = false;
      continue;
    }
    if (!co_await WriteSliced(b)) co_return;
    ctx_.metrics.chunks_sent.fetch_add(b.chunks, std::memory_order_relaxed);
    NoteWritten(b);
    if (b.drop) {
      log::Info("debug_drop", {{"id", id_}, {"chunks", chunks_this_connection_}});
      close_reason_ = "debug drop";
      Close("debug drop");
      co_return;
    }
  }
}

// ---- Timeouts ----------------------------------------------------------------

asio::awaitable<void> Session::watchdog() {
  auto self = shared_from_this();
  const Limits& l = ctx_.config.limits;
  // newcomer_timeout_ms is checked on this tick too, but does not shorten it
  // (idle sessions would wake more often for a limit that rarely matters).
  int64_t tick = std::min({l.handshake_timeout_ms, l.frame_timeout_ms, l.idle_timeout_ms, l.write_timeout_ms}) / 4;
  tick = std::clamp<int64_t>(tick, 20, 1000);
  while (!closed_) {
    watchdog_timer_.expires_after(Ms(tick));
    error_code ec;
    co_await watchdog_timer_.async_wait(asio::redirect_error(asio::use_awaitable, ec));
    if (closed_) break;
    auto now = Clock::now();
    if (write_in_flight_ && now - write_started_ > Ms(l.write_timeout_ms)) {
      log::Info("session_timeout", {{"id", id_}, {"peer", peer_}, {"what", "write"}});
      ctx_.metrics.CountError(proto::ERROR_TIMEOUT);
      close_reason_ = "write timeout";
      Close("write timeout");
      break;
    }
    if (newcomer_.in() && now - newcomer_since_ > Ms(l.newcomer_timeout_ms)) {
      newcomer_.Leave();
      gate_mark_.Leave();
      ctx_.metrics.newcomers_expired.fetch_add(1, std::memory_order_relaxed);
      log::Info("newcomer_expired", {{"id", id_}, {"peer", peer_}});
    }
    if (linger_deadline_ && now > *linger_deadline_) {
      Close(close_reason_);
      break;
    }
    if (closing_) continue;
    if (!handshake_done_ && now > handshake_deadline_) {
      Fail(proto::ERROR_TIMEOUT, "no hello within " + std::to_string(l.handshake_timeout_ms) + " ms");
      continue;
    }
    if (auto since = reader_.partial_since(); since && now - *since > Ms(l.frame_timeout_ms)) {
      Fail(proto::ERROR_TIMEOUT, "a frame took longer than " + std::to_string(l.frame_timeout_ms) + " ms to arrive");
      continue;
    }
    if (!stream_ && !write_in_flight_ && now - last_activity_ > Ms(l.idle_timeout_ms)) {
      Fail(proto::ERROR_TIMEOUT, "idle for " + std::to_string(l.idle_timeout_ms) + " ms");
      continue;
    }
  }
}

}  // namespace lf::serve
