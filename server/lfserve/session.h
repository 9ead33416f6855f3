// One client connection. Three coroutines on the session's strand:
//   do_read   frames in -> handle (handshake, catalog, subscribe, view, cancel)
//   do_write  one write in flight: queued replies, then chunks pulled from the
//             scheduler only while the batch plus what the kernel has not sent
//             yet (SIOCOUTQNSD) stays within send_queue_bytes; when the kernel
//             holds unsent_bytes_low_water or more (TCP_NOTSENT_LOWAT) it waits
//             for writability first. Each chunk is read from the model's file
//             (pread) and checked against its CRC-32C before it is queued (a
//             file changed in place ends the stream with ERROR_MODEL_CHANGED).
//             So a ViewUpdate or Cancel finds at
//             most max(send_queue_bytes, low water + one chunk) committed in
//             the old order. A batch ends after LevelComplete(0). Protocol
//             2: a 2SP header's codebooks (held back from StreamStart) go
//             in a HeaderRest just before the first chunk of level 1. ViewUpdates
//             only store the latest view; it takes effect before the next
//             chunk is pulled, at most once per view_update_interval_ms. Newcomers first: from
//             Subscribe until the write carrying LevelComplete(0) is done (or
//             newcomer_timeout_ms) the session counts in Metrics::newcomers;
//             while others count there, a session that does not writes its
//             batch in slices of newcomer_yield_bytes and yields the executor
//             between slices, so the newcomers' level 0 gets the event loop.
//             Level 0 first (session_gate.h): a session is in the server's
//             Level0Gate from accept (plain TCP, when its Hello is already in
//             the socket) or Subscribe until its level-0 write is with the
//             kernel; while others are in it, a session past level 0 writes
//             no chunks: its writer parks until the count is 0, at most
//             kGateHoldMs, then writes one batch (in slices) and checks again.
//             Before do_read waits for its peer, WriteNowIfIdle writes what
//             the frames just read queued (Welcome, StreamStart, level 0) in
//             one non-blocking write if the writer is idle (no wake-up turn).
//   watchdog  handshake, frame, idle and write timeouts
// Lifetime through shared_from_this: the session ends when all three have
// returned. A fatal error is queued as an Error message, flushed, the socket
// half-closed, and the remaining input drained (so the peer sees the error,
// not a reset).
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>

#include "protocol/framing.h"
#include "protocol/lfproto.pb.h"
#include "protocol/validate.h"
#include "server/lfserve/config.h"
#include "server/lfserve/frame_reader.h"
#include "server/lfserve/metrics.h"
#include "server/lfserve/model_store.h"
#include "server/lfserve/scheduler.h"
#include "server/lfserve/session_gate.h"
#include "server/lfserve/session_registry.h"
#include "server/lfserve/transport.h"

namespace lf::serve {

// Shared by every session of a server.
struct ServerContext {
  const ServerConfig& config;
  ModelStore& store;
  Metrics& metrics;
  SessionRegistry& registry;
  proto::ClientLimits client_limits;
  Level0Gate& gate;
};

class Session final : public SessionHandle, public std::enable_shared_from_this<Session> {
 public:
  using Clock = std::chrono::steady_clock;

  // The socket's executor must be a strand (accept into make_strand(ioc)); the
  // caller has admitted `address` in the registry.
  Session(ServerContext& ctx, boost::asio::ip::tcp::socket socket, boost::asio::ssl::context* tls,
          std::string address, std::string peer);
  ~Session() override;

  void Start();
  void Shutdown(proto::ErrorCode code, std::string message) override;

 private:
  struct Stream {
    uint32_t id;
    std::shared_ptr<const Model> model;
    Scheduler scheduler;
    uint64_t bytes_sent = 0;
    bool header_rest_pending = false;  // protocol 2: a HeaderRest goes before the first chunk of level >= 1
  };

  boost::asio::awaitable<void> do_read();
  boost::asio::awaitable<void> do_write();
  boost::asio::awaitable<void> watchdog();

  void Handle(proto::ClientMessage& m);
  void HandleHello(const proto::Hello& h);
  void HandleSubscribe(const proto::Subscribe& s);
  void Queue(const proto::ServerMessage& m);
  void Error(proto::ErrorCode code, const std::string& message, uint32_t stream_id = 0);
  void Fail(proto::ErrorCode code, const std::string& message);  // fatal
  void Wake();
  void Close(const char* reason);
  // Applies the latest ViewUpdate if one is waiting and its time has come.
  void ApplyPendingView(Clock::time_point now);

  ServerContext& ctx_;
  Transport transport_;
  std::string address_, peer_;
  uint64_t id_ = 0;
  FrameReader reader_;
  boost::asio::steady_timer wake_, watchdog_timer_;
  boost::asio::steady_timer flushed_;  // cancelled when the writer has half-closed
  boost::asio::steady_timer read_pause_;  // max_client_messages_per_second
  Clock::time_point window_end_{};
  int64_t window_messages_ = 0;

  // All below: touched only on the strand.
  bool transport_ready_ = false;  // TLS handshake done (plain: at once)
  bool handshake_done_ = false;
  uint32_t protocol_ = proto::kProtocolVersion1;  // the Hello's version
  bool closing_ = false;  // fatal error queued: flush, half-close, drain
  bool closed_ = false;
  const char* close_reason_ = "";
  // Replies not yet written: serialized frames, or (StreamStart) head + bytes
  // of the model's memory map + tail, the model kept alive by `keep`.
  struct ControlFrame {
    std::string head;
    std::span<const uint8_t> data;
    std::string tail;
    std::shared_ptr<const Model> keep;
    bool pong = false;  // a Pong: not activity for the idle timeout
    // A chunk whose data points into the model's map (under its lease); what
    // the first write leaves of it is copied into `copy` before the lease ends.
    bool from_map = false;
    std::string copy;
    bool welcome = false;  // the Welcome (for the hello_to_welcome_ms histogram)
    uint64_t level0_serial = 0;  // carries the end of stream `level0_serial`'s level 0
  };
  void QueueFrame(ControlFrame f);
  // One write of do_write: the queued replies, then what the scheduler adds.
  // Reused from write to write (its vectors keep their capacity).
  struct WriteBatch {
    std::vector<ControlFrame> segments;
    size_t bytes = 0;
    size_t chunks = 0;
    bool only_pongs = true;  // a batch of pongs alone is no activity (idle timeout)
    bool welcome = false;    // carries the Welcome
    bool level0_out = false; // ends with LevelComplete(0) of stream `serial`
    bool drop = false;       // debug_drop_after_chunks reached
    uint64_t serial = 0;
    std::shared_ptr<const Model> model;  // keeps the mapping alive during the write
    FileLease* lease = nullptr;          // a mapped write is open on it (BeginMapped)
    std::vector<boost::asio::const_buffer> buffers, slice;
    void EndLease() {
      if (lease) lease->EndMapped();
      lease = nullptr;
    }
    void Reset();
    ~WriteBatch() { EndLease(); }
  };
  // The phases of do_write: take the control queue; fill from the scheduler
  // (chunks while they fit the budget, LevelComplete, StreamComplete); write
  // it, from the map first, then in slices. WriteSliced returns false when the
  // session was closed (a write error).
  void TakeControl(WriteBatch& b);
  void FillFromScheduler(WriteBatch& b, size_t unsent);
  boost::asio::awaitable<bool> WriteSliced(WriteBatch& b);
  // The write from the map that does not wait, and the copy of what it left.
  bool SendFromMap(WriteBatch& b, bool capped, size_t* left);
  bool CappedNow(const WriteBatch& b, size_t left) const;
  void CollectBuffers(WriteBatch& b);  // b.buffers from the segments; the queue gauge
  void WriteNowIfIdle();
  WriteBatch inline_batch_;
  bool writer_idle_ = false;  // do_write waits for work (nothing in flight)
  void NoteWritten(const WriteBatch& b);
  std::deque<ControlFrame> control_;
  size_t control_bytes_ = 0;
  std::optional<Stream> stream_;
  bool write_in_flight_ = false;
  bool send_done_ = false;  // the writer flushed everything and half-closed
  // Coalesced ViewUpdates: the latest view not yet applied (no allocation per update).
  proto::View pending_view_;
  bool view_pending_ = false;
  Clock::time_point next_view_at_{};
  uint64_t announced_frame_bytes_ = 0;  // Welcome.max_server_frame_bytes
  Clock::time_point write_started_, last_activity_, handshake_deadline_;
  std::optional<Clock::time_point> linger_deadline_;
  int64_t queued_reported_ = 0;  // this session's share of metrics.send_queue_bytes
  NewcomerMark newcomer_;        // in while the current stream's level 0 is not out
  Level0Gate::Mark gate_mark_;   // in while on the way to level 0 with work ready
  bool gate_registered_ = false; // a wake-up is registered with the gate and not yet run
  bool gate_pass_ = false;       // the wait timed out: one batch goes out whatever the count
  // True when this session's writer must not take chunks now (level 0 first).
  bool GateHolds() const;
  // Parks the writer until the gate opens or kGateHoldMs pass.
  boost::asio::awaitable<void> ParkAtGate();
  Clock::time_point newcomer_since_;
  Clock::time_point accepted_at_, hello_at_, subscribe_at_;  // the way to level 0 (Metrics histograms)
  uint64_t stream_serial_ = 0;   // subscriptions started on this connection
  uint64_t chunks_this_connection_ = 0;
  uint64_t bytes_in_ = 0, bytes_out_ = 0;
};

}  // namespace lf::serve
