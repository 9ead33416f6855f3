// Streams one model from lfserve into a PartialModel on a background thread:
// connect, handshake, subscribe; when the connection drops (or the server
// goes away and comes back), reconnect and re-subscribe listing the chunks
// already held (Subscribe.held_chunks + fingerprint), so nothing arrives twice
// and nothing is missing.
//
//   StreamOptions o;  o.connect.port = 7878;  o.model = "bunny";
//   StreamClient c(o);
//   LF_RETURN_IF_ERROR(c.Start());
//   c.WaitForLevel(0, 5000);  auto m = c.model();  ... render m ...
//   c.SetView(view);          // reorders what is not yet sent
//   LF_RETURN_IF_ERROR(c.Wait(60000));
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>

#include "client/lib/connection.h"
#include "client/lib/partial_model.h"
#include "common/util/status.h"

namespace lf::client {

struct StreamEvent {
  enum class Kind { kConnected, kStreamStart, kChunk, kLevelComplete, kStreamComplete, kDisconnected, kError };
  Kind kind;
  uint32_t value = 0;   // chunk index, level
  uint32_t level = 0;   // chunk's level
  int connection = 0;   // 1 for the first connection, +1 per reconnect
  std::string text;     // kDisconnected / kError: why
};

struct StreamOptions {
  ConnectOptions connect;
  std::string access_token;
  std::string client_name = "lf_client";
  std::string model;
  uint32_t max_level = UINT32_MAX;  // clamped by the server
  std::optional<proto::View> view;
  // Consecutive failures before giving up: a connection that fails, or one
  // that ends (dropped, a protocol violation, a retryable server error)
  // without a new chunk, counts as one. The final status names the last cause.
  int reconnect_attempts = 10;
  int reconnect_backoff_ms = 50;    // doubles per failure, up to 2 s
  int io_timeout_ms = 30000;        // silence that counts as a dropped connection
  // Testing: cut the connection (client side) after this many chunks on each connection.
  uint64_t debug_drop_after_chunks = 0;
  // Called on the client thread for every event (keep it short).
  std::function<void(const StreamEvent&)> on_event;
};

struct StreamStats {
  int connections = 0;
  uint64_t chunks_received = 0;
  uint64_t duplicate_chunks = 0;
  uint64_t bytes_received = 0;
};

class StreamClient {
 public:
  explicit StreamClient(StreamOptions options);
  ~StreamClient();  // Stop()

  // Connects, handshakes and subscribes on the calling thread (errors are
  // returned here), then streams on a background thread.
  Status Start();
  // Null until the first StreamStart.
  std::shared_ptr<PartialModel> model() const;
  void SetView(const proto::View& view);
  void Cancel();
  // Testing: cut the current connection now; the client resumes.
  void DropConnection();
  void Stop();

  // Blocks until the stream is complete (OK), cancelled (OK), or failed (the
  // error), or the timeout passes (Unavailable "timed out").
  Status Wait(int timeout_ms);
  // Until level `level` is complete in the model (or the stream ends).
  bool WaitForLevel(uint32_t level, int timeout_ms);
  StreamStats stats() const;
  bool done() const;

 private:
  enum class Outcome { kDone, kReconnect, kFail };
  Status ConnectAndSubscribe(int connection_number);
  Outcome Pump();  // one connection's life
  // Pump's steps: each returns the connection's outcome, or nullopt to go on.
  std::optional<Outcome> SendOutbox();
  std::optional<Outcome> Handle(proto::ServerMessage& m, std::span<const uint8_t> chunk_data);
  std::optional<Outcome> OnStreamStart(const proto::StreamStart& st);
  std::optional<Outcome> OnChunk(proto::Chunk& c, std::span<const uint8_t> chunk_data);
  std::optional<Outcome> OnStreamComplete(const proto::StreamComplete& sc);
  std::optional<Outcome> OnError(const proto::Error& e);
  Outcome Disconnect(Status cause, uint32_t index = 0, uint32_t level = 0);
  void Run();
  void Emit(StreamEvent e);
  void Finish(Status s);
  void WakeIo();

  StreamOptions opt_;
  std::unique_ptr<Connection> conn_;  // owned by the client thread after Start
  std::thread thread_;
  int wake_fd_ = -1;
  uint32_t stream_id_ = 0;
  int connection_number_ = 0;
  uint64_t chunks_this_connection_ = 0;
  uint32_t stream_max_level_ = 0;  // the current stream's StreamStart.max_level
  Status cause_;                   // why the last connection ended (Pump -> kReconnect)

  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  std::shared_ptr<PartialModel> model_;      // guarded by mu_
  std::deque<proto::ClientMessage> outbox_;  // guarded by mu_
  std::optional<proto::View> latest_view_;   // guarded by mu_
  bool done_ = false;                        // guarded by mu_
  Status final_;                             // guarded by mu_
  StreamStats stats_;                        // guarded by mu_
  std::atomic<bool> stop_{false};
  std::atomic<bool> drop_now_{false};
  std::mutex conn_mu_;  // guards conn_ pointer for DropConnection
};

}  // namespace lf::client
