// Who is connected: admission against the client limits (total and per remote
// address), and a way to reach every live session (SIGTERM). Thread-safe.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "protocol/lfproto.pb.h"
#include "server/lfserve/config.h"
#include "server/lfserve/metrics.h"

namespace lf::serve {

// What the registry needs from a session.
class SessionHandle {
 public:
  virtual ~SessionHandle() = default;
  // Sends a fatal error after the frames in flight and closes. Any thread.
  virtual void Shutdown(proto::ErrorCode code, std::string message) = 0;
};

// One session's place in the server-wide count of newcomers (sessions whose
// stream has not yet sent level 0; Metrics::newcomers). Enter and Leave are
// idempotent, so every way a stream ends may call Leave and the count moves
// exactly once each way; the destructor leaves. Used on the session's strand
// only; the count itself is atomic.
class NewcomerMark {
 public:
  explicit NewcomerMark(std::atomic<int64_t>& count) : count_(count) {}
  ~NewcomerMark() { Leave(); }
  NewcomerMark(const NewcomerMark&) = delete;
  NewcomerMark& operator=(const NewcomerMark&) = delete;

  // Returns true if this call entered (false: already in).
  bool Enter() {
    if (in_) return false;
    in_ = true;
    count_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }
  // Returns true if this call left (false: was not in).
  bool Leave() {
    if (!in_) return false;
    in_ = false;
    count_.fetch_sub(1, std::memory_order_relaxed);
    return true;
  }
  bool in() const { return in_; }
  // Newcomers other than this session.
  int64_t others() const { return count_.load(std::memory_order_relaxed) - (in_ ? 1 : 0); }

 private:
  std::atomic<int64_t>& count_;
  bool in_ = false;
};

class SessionRegistry {
 public:
  enum class Admission { kOk, kMaxClients, kPerAddress, kShuttingDown };
  using Clock = std::chrono::steady_clock;

  SessionRegistry(const Limits& limits, Metrics& metrics) : limits_(limits), metrics_(metrics) {}

  // Reserves a slot for a connection from `address`; on kOk the caller must
  // later call Remove(address) exactly once (a session does so when it ends).
  // When the address is at max_connections_per_address, its oldest session
  // that has not said Hello yet is shut down (ERROR_LIMIT) to make room, so
  // idle sockets cannot lock an address out; only when every session of the
  // address is past Hello is the newcomer refused (kPerAddress).
  Admission TryAdmit(const std::string& address);
  uint64_t Register(const std::string& address, std::weak_ptr<SessionHandle> session);
  void MarkHello(uint64_t id);  // the session completed its Hello
  void Remove(uint64_t id, const std::string& address);

  // Wrong access tokens, per address: after kFreeAuthFailures failures in a
  // row, every further Hello from the address is refused for a backoff that
  // doubles per failure from 100 ms up to 10 s, without looking at its token;
  // a right token resets the count. AuthBlockedMs: what is left of the block.
  static constexpr int kFreeAuthFailures = 3;
  int64_t AuthBlockedMs(const std::string& address, Clock::time_point now);
  void NoteAuthFailure(const std::string& address, Clock::time_point now);
  void NoteAuthSuccess(const std::string& address);
  // Refuses new sessions and shuts every live one down.
  void ShutdownAll(proto::ErrorCode code, const std::string& message);
  size_t size() const;
  bool shutting_down() const;

 private:
  const Limits& limits_;
  Metrics& metrics_;
  mutable std::mutex mu_;
  bool shutting_down_ = false;                         // guarded by mu_
  size_t admitted_ = 0;                                // guarded by mu_
  std::map<std::string, int64_t> per_address_;         // guarded by mu_
  struct Entry {
    std::weak_ptr<SessionHandle> session;
    std::string address;
    bool hello = false;    // past Hello: never evicted
    bool evicted = false;  // shut down to make room, not yet removed
  };
  std::map<uint64_t, Entry> sessions_;                 // guarded by mu_
  std::map<std::string, int64_t> evicted_;             // guarded by mu_: per address
  struct AuthFailures {
    int count = 0;
    Clock::time_point last{}, blocked_until{};
  };
  std::map<std::string, AuthFailures> auth_;           // guarded by mu_
  uint64_t next_id_ = 1;                               // guarded by mu_
};

}  // namespace lf::serve
