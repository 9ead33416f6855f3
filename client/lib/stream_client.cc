#include "client/lib/stream_client.h"

#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>

#include "client/lib/reconnect_backoff.h"

namespace lf::client {
namespace {

using Clock = std::chrono::steady_clock;

// Errors that reconnecting cannot fix.
bool Permanent(proto::ErrorCode c) {
  switch (c) {
    case proto::ERROR_TIMEOUT:
    case proto::ERROR_SHUTTING_DOWN:
    case proto::ERROR_LIMIT:
    case proto::ERROR_INTERNAL:
      return false;
    default:
      return true;
  }
}

}  // namespace

StreamClient::StreamClient(StreamOptions options) : opt_(std::move(options)) {
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  latest_view_ = opt_.view;
}

StreamClient::~StreamClient() {
  Stop();
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

void StreamClient::Emit(StreamEvent e) {
  e.connection = connection_number_;
  if (opt_.on_event) opt_.on_event(e);
}

void StreamClient::Finish(Status s) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (done_) return;
    done_ = true;
    final_ = std::move(s);
  }
  cv_.notify_all();
}

void StreamClient::WakeIo() {
  uint64_t one = 1;
  if (wake_fd_ >= 0) (void)!::write(wake_fd_, &one, sizeof one);
}

Status StreamClient::ConnectAndSubscribe(int number) {
  connection_number_ = number;
  LF_ASSIGN_OR_RETURN(std::unique_ptr<Connection> conn, Connection::Open(opt_.connect));
  LF_RETURN_IF_ERROR(conn->Handshake(opt_.access_token, opt_.client_name, opt_.io_timeout_ms).status());
  proto::ClientMessage m;
  proto::Subscribe* s = m.mutable_subscribe();
  s->set_stream_id(++stream_id_);
  s->set_model(opt_.model);
  s->set_max_level(opt_.max_level);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (model_) {
      s->set_held_chunks(model_->HeldBitmap());
      s->set_fingerprint(model_->fingerprint());
    }
    if (latest_view_) *s->mutable_view() = *latest_view_;
    outbox_.clear();  // view updates are folded into the Subscribe; a Cancel is re-sent below
    ++stats_.connections;
  }
  LF_RETURN_IF_ERROR(conn->Send(m));
  {
    std::lock_guard<std::mutex> lock(conn_mu_);
    conn_ = std::move(conn);
  }
  chunks_this_connection_ = 0;
  Emit({StreamEvent::Kind::kConnected, 0, 0, 0, {}});
  return Status::Ok();
}

Status StreamClient::Start() {
  LF_RETURN_IF_ERROR(ConnectAndSubscribe(1));
  thread_ = std::thread([this] { Run(); });
  return Status::Ok();
}

std::shared_ptr<PartialModel> StreamClient::model() const {
  std::lock_guard<std::mutex> lock(mu_);
  return model_;
}

void StreamClient::SetView(const proto::View& view) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    latest_view_ = view;
    proto::ClientMessage m;
    m.mutable_view_update()->set_stream_id(stream_id_);
    *m.mutable_view_update()->mutable_view() = view;
    outbox_.push_back(std::move(m));
  }
  WakeIo();
}

void StreamClient::Cancel() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    proto::ClientMessage m;
    m.mutable_cancel()->set_stream_id(stream_id_);
    outbox_.push_back(std::move(m));
  }
  WakeIo();
}

void StreamClient::DropConnection() {
  drop_now_ = true;
  WakeIo();
}

void StreamClient::Stop() {
  stop_ = true;
  WakeIo();
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  Finish(Status::Unavailable("stopped"));
}

// Why the connection ends: said in cause_ and a kDisconnected event, then
// Run reconnects.
StreamClient::Outcome StreamClient::Disconnect(Status cause, uint32_t index, uint32_t level) {
  cause_ = std::move(cause);
  Emit({StreamEvent::Kind::kDisconnected, index, level, 0, cause_.ToString()});
  return Outcome::kReconnect;
}

// The queued view updates and cancels, stamped with the current stream id.
std::optional<StreamClient::Outcome> StreamClient::SendOutbox() {
  std::deque<proto::ClientMessage> out;
  {
    std::lock_guard<std::mutex> lock(mu_);
    out.swap(outbox_);
  }
  for (auto& m : out) {
    if (m.has_view_update()) m.mutable_view_update()->set_stream_id(stream_id_);
    if (m.has_cancel()) m.mutable_cancel()->set_stream_id(stream_id_);
    if (Status s = conn_->Send(m); !s.ok()) return Disconnect(s);
  }
  return std::nullopt;
}

StreamClient::Outcome StreamClient::Pump() {
  auto last_receive = Clock::now();
  for (;;) {
    if (stop_) return Outcome::kFail;
    if (drop_now_.exchange(false)) conn_->Abort();
    if (std::optional<Outcome> o = SendOutbox()) return *o;
    std::span<const uint8_t> chunk_data;  // a chunk's data, in the connection's receive buffer
    StatusOr<std::optional<proto::ServerMessage>> r = conn_->Receive(opt_.io_timeout_ms, wake_fd_, &chunk_data);
    if (!r.ok()) {
      // A frame or message the protocol does not allow is the server's fault:
      // said so, not taken for a network drop.
      const bool violation =
          r.status().code() == Status::Code::kInvalidArgument || r.status().code() == Status::Code::kCorruption;
      return Disconnect(violation ? r.status().WithContext("protocol violation by the server") : r.status());
    }
    if (!*r) {  // woken (or the receive timed out)
      uint64_t v;
      (void)!::read(wake_fd_, &v, sizeof v);
      if (Clock::now() - last_receive > std::chrono::milliseconds(opt_.io_timeout_ms)) {
        return Disconnect(
            Status::Unavailable("no message from the server for " + std::to_string(opt_.io_timeout_ms) + " ms"));
      }
      continue;
    }
    last_receive = Clock::now();
    if (std::optional<Outcome> o = Handle(**r, chunk_data)) return *o;
  }
}

// One message from the server (messages of an earlier stream id are ignored).
std::optional<StreamClient::Outcome> StreamClient::Handle(proto::ServerMessage& m,
                                                          std::span<const uint8_t> chunk_data) {
  switch (m.msg_case()) {
    case proto::ServerMessage::kStreamStart:
      if (m.stream_start().stream_id() != stream_id_) return std::nullopt;
      return OnStreamStart(m.stream_start());
    case proto::ServerMessage::kChunk:
      if (m.chunk().stream_id() != stream_id_) return std::nullopt;
      return OnChunk(*m.mutable_chunk(), chunk_data);
    case proto::ServerMessage::kLevelComplete:
      if (m.level_complete().stream_id() != stream_id_) return std::nullopt;
      Emit({StreamEvent::Kind::kLevelComplete, m.level_complete().level(), 0, 0, {}});
      cv_.notify_all();
      return std::nullopt;
    case proto::ServerMessage::kStreamComplete:
      if (m.stream_complete().stream_id() != stream_id_) return std::nullopt;
      return OnStreamComplete(m.stream_complete());
    case proto::ServerMessage::kError:
      return OnError(m.error());
    default:
      return std::nullopt;
  }
}

// The first StreamStart creates the model; one after a reconnect must be of
// the same model (fingerprint) with the same chunks.
std::optional<StreamClient::Outcome> StreamClient::OnStreamStart(const proto::StreamStart& st) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!model_) {
    StatusOr<std::shared_ptr<PartialModel>> pm = PartialModel::Create(st);
    if (!pm.ok()) {
      final_ = pm.status();
      done_ = true;
      cv_.notify_all();
      return Outcome::kFail;
    }
    model_ = *pm;
  } else if (model_->fingerprint() != st.fingerprint()) {
    final_ = Status::Corruption("model '" + opt_.model + "' changed while resuming");
    done_ = true;
    cv_.notify_all();
    return Outcome::kFail;
  } else if (st.chunk_count() != model_->chunk_count() ||
             static_cast<uint32_t>(st.chunks_per_level_size()) != model_->levels()) {
    return Disconnect(Status::Corruption("protocol violation by the server: stream_start of model '" + opt_.model +
                                         "' has the same fingerprint but other chunk counts"));
  }
  stream_max_level_ = st.max_level();
  cv_.notify_all();
  return std::nullopt;
}

std::optional<StreamClient::Outcome> StreamClient::OnChunk(proto::Chunk& c, std::span<const uint8_t> chunk_data) {
  std::shared_ptr<PartialModel> pm = model();
  if (!pm) {
    Finish(Status::Corruption("chunk before stream_start"));
    return Outcome::kFail;
  }
  const uint32_t index = c.index(), level = c.level();
  if (chunk_data.empty()) chunk_data = {reinterpret_cast<const uint8_t*>(c.data().data()), c.data().size()};
  const uint64_t size = chunk_data.size();
  if (pm->has_chunk(index)) {
    // The server never sends a chunk twice (held ones are listed in the
    // Subscribe): a duplicate is a violation, and a stream of them must
    // not end in "complete".
    {
      std::lock_guard<std::mutex> lock(mu_);
      ++stats_.duplicate_chunks;
    }
    return Disconnect(
        Status::Corruption("protocol violation by the server: chunk " + std::to_string(index) + " received twice"),
        index, level);
  }
  if (Status s = pm->Insert(c, chunk_data); !s.ok()) {
    Emit({StreamEvent::Kind::kError, index, level, 0, s.ToString()});
    Finish(s);
    return Outcome::kFail;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.chunks_received;
    stats_.bytes_received += size;
  }
  // Waiters wait for whole levels: wake them only when one completes, not per chunk.
  if (pm->held_in_level(level) == pm->chunks_in_level(level)) cv_.notify_all();
  Emit({StreamEvent::Kind::kChunk, index, level, 0, {}});
  if (opt_.debug_drop_after_chunks > 0 && ++chunks_this_connection_ == opt_.debug_drop_after_chunks) {
    conn_->Abort();
  }
  return std::nullopt;
}

// Complete (not cancelled) only with every chunk of levels 0..max_level held.
std::optional<StreamClient::Outcome> StreamClient::OnStreamComplete(const proto::StreamComplete& sc) {
  std::shared_ptr<PartialModel> pm = model();
  if (!sc.cancelled() && (!pm || pm->complete_levels() <= stream_max_level_)) {
    uint32_t want = pm ? pm->level_begin(stream_max_level_ + 1) : 0, held = 0;
    for (uint32_t l = 0; pm && l <= stream_max_level_; ++l) held += pm->held_in_level(l);
    return Disconnect(Status::Corruption("protocol violation by the server: stream complete with " +
                                         std::to_string(want - held) + " of the " + std::to_string(want) +
                                         " chunks of levels 0-" + std::to_string(stream_max_level_) + " missing"));
  }
  Emit({StreamEvent::Kind::kStreamComplete, sc.cancelled() ? 1u : 0u, 0, 0, {}});
  Finish(Status::Ok());
  return Outcome::kDone;
}

// A permanent error ends the stream; a fatal one the connection.
std::optional<StreamClient::Outcome> StreamClient::OnError(const proto::Error& e) {
  Emit({StreamEvent::Kind::kError, static_cast<uint32_t>(e.code()), 0, 0, e.message()});
  if (Permanent(e.code())) {
    Finish(StatusFromError(e));
    return Outcome::kFail;
  }
  if (e.fatal()) {
    cause_ = StatusFromError(e);
    return Outcome::kReconnect;
  }
  return std::nullopt;
}

void StreamClient::Run() {
  int failures = 0;
  auto held = [this] {
    std::lock_guard<std::mutex> lock(mu_);
    return model_ ? model_->held_chunks() : 0u;
  };
  auto give_up = [&](const Status& why) {
    Finish(why.WithContext("gave up after " + std::to_string(failures) + " failed connection" +
                           (failures == 1 ? "" : "s") + " to " + opt_.connect.host + ":" +
                           std::to_string(opt_.connect.port) + ", the last one"));
  };
  for (;;) {
    const uint32_t before = held();
    cause_ = Status::Ok();
    Outcome o = Pump();
    {
      std::lock_guard<std::mutex> lock(conn_mu_);
      conn_.reset();
    }
    if (o != Outcome::kReconnect || stop_) return;
    // Only a connection that brought new chunks resets the count: one that
    // ends at once (a violation, an immediate close) is a failure like a
    // refused connect, so the backoff grows and the limit holds.
    if (held() > before) {
      failures = 0;
    } else if (++failures > opt_.reconnect_attempts) {
      give_up(cause_.ok() ? Status::Unavailable("the connection ended") : cause_);
      return;
    }
    for (;;) {
      if (stop_) return;
      const int backoff = ReconnectBackoffMs(opt_.reconnect_backoff_ms, failures);
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait_for(lock, std::chrono::milliseconds(backoff), [&] { return stop_.load(); });
      }
      if (stop_) return;
      Status s = ConnectAndSubscribe(connection_number_ + 1);
      if (s.ok()) break;
      Emit({StreamEvent::Kind::kDisconnected, 0, 0, 0, s.ToString()});
      ++failures;
      bool permanent = s.code() == Status::Code::kNotFound || s.code() == Status::Code::kInvalidArgument;
      if (permanent) {
        Finish(s);
        return;
      }
      if (failures > opt_.reconnect_attempts) {
        give_up(s);
        return;
      }
    }
  }
}

Status StreamClient::Wait(int timeout_ms) {
  std::unique_lock<std::mutex> lock(mu_);
  if (!cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return done_; })) {
    return Status::Unavailable("timed out after " + std::to_string(timeout_ms) + " ms waiting for the stream");
  }
  return final_;
}

bool StreamClient::WaitForLevel(uint32_t level, int timeout_ms) {
  std::unique_lock<std::mutex> lock(mu_);
  return cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                      [&] { return done_ || (model_ && model_->complete_levels() > level); }) &&
         model_ && model_->complete_levels() > level;
}

StreamStats StreamClient::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

bool StreamClient::done() const {
  std::lock_guard<std::mutex> lock(mu_);
  return done_;
}

}  // namespace lf::client
