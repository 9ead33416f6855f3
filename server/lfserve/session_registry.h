// Who is connected: admission against the client limits (total and per remote
// address), and a way to reach every live session (SIGTERM). Thread-safe.
#pragma once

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

class SessionRegistry {
 public:
  enum class Admission { kOk, kMaxClients, kPerAddress, kShuttingDown };

  SessionRegistry(const Limits& limits, Metrics& metrics) : limits_(limits), metrics_(metrics) {}

  // Reserves a slot for a connection from `address`; on kOk the caller must
  // later call Remove(address) exactly once (a session does so when it ends).
  Admission TryAdmit(const std::string& address);
  uint64_t Register(const std::string& address, std::weak_ptr<SessionHandle> session);
  void Remove(uint64_t id, const std::string& address);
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
  std::map<uint64_t, std::weak_ptr<SessionHandle>> sessions_;  // guarded by mu_
  uint64_t next_id_ = 1;                               // guarded by mu_
};

}  // namespace lf::serve
