#include "server/lfserve/session_registry.h"

#include <algorithm>
#include <vector>

namespace lf::serve {

SessionRegistry::Admission SessionRegistry::TryAdmit(const std::string& address) {
  std::shared_ptr<SessionHandle> victim;  // shut down (and released) outside the lock
  Admission a = Admission::kOk;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (shutting_down_) {
      a = Admission::kShuttingDown;
    } else if (static_cast<int64_t>(admitted_) >= limits_.max_clients) {
      a = Admission::kMaxClients;
    } else {
      auto pa = per_address_.find(address);
      const int64_t here = pa == per_address_.end() ? 0 : pa->second;
      auto ev = evicted_.find(address);
      const int64_t leaving = ev == evicted_.end() ? 0 : ev->second;
      if (here - leaving >= limits_.max_connections_per_address) {
        // Oldest first (ids grow): a session of this address still without Hello.
        a = Admission::kPerAddress;
        for (auto& [id, e] : sessions_) {
          if (e.hello || e.evicted || e.address != address) continue;
          std::shared_ptr<SessionHandle> s = e.session.lock();
          if (!s) continue;
          e.evicted = true;
          ++evicted_[address];
          victim = std::move(s);
          a = Admission::kOk;
          break;
        }
      }
    }
    if (a != Admission::kOk) {
      RejectReason r = a == Admission::kShuttingDown ? RejectReason::kShuttingDown
                       : a == Admission::kMaxClients ? RejectReason::kMaxClients
                                                     : RejectReason::kPerAddress;
      metrics_.rejected[static_cast<size_t>(r)].fetch_add(1, std::memory_order_relaxed);
    } else {
      ++admitted_;
      ++per_address_[address];
    }
  }
  if (victim) {
    victim->Shutdown(proto::ERROR_LIMIT, "too many connections from " + address + " (limit " +
                                             std::to_string(limits_.max_connections_per_address) +
                                             "): a newer connection took the place of this one, which sent no hello");
  }
  return a;
}

uint64_t SessionRegistry::Register(const std::string& address, std::weak_ptr<SessionHandle> session) {
  std::lock_guard<std::mutex> lock(mu_);
  uint64_t id = next_id_++;
  sessions_[id] = Entry{std::move(session), address};
  return id;
}

void SessionRegistry::MarkHello(uint64_t id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it != sessions_.end()) it->second.hello = true;
}

void SessionRegistry::Remove(uint64_t id, const std::string& address) {
  std::lock_guard<std::mutex> lock(mu_);
  auto s = sessions_.find(id);
  if (s != sessions_.end()) {
    if (s->second.evicted) {
      auto ev = evicted_.find(address);
      if (ev != evicted_.end() && --ev->second <= 0) evicted_.erase(ev);
    }
    sessions_.erase(s);
  }
  if (admitted_ > 0) --admitted_;
  auto it = per_address_.find(address);
  if (it != per_address_.end() && --it->second <= 0) per_address_.erase(it);
}

int64_t SessionRegistry::AuthBlockedMs(const std::string& address, Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = auth_.find(address);
  if (it == auth_.end() || it->second.blocked_until <= now) return 0;
  return std::chrono::ceil<std::chrono::milliseconds>(it->second.blocked_until - now).count();
}

void SessionRegistry::NoteAuthFailure(const std::string& address, Clock::time_point now) {
  std::lock_guard<std::mutex> lock(mu_);
  if (auth_.size() > 65536) {  // forget addresses that stopped failing a while ago
    for (auto it = auth_.begin(); it != auth_.end();) {
      it = (now - it->second.last > std::chrono::minutes(1) && it->second.blocked_until <= now) ? auth_.erase(it)
                                                                                                 : std::next(it);
    }
  }
  AuthFailures& f = auth_[address];
  if (now - f.last > std::chrono::minutes(10)) f.count = 0;
  f.last = now;
  ++f.count;
  if (f.count >= kFreeAuthFailures) {
    int64_t ms = std::min<int64_t>(10000, int64_t{100} << std::min(f.count - kFreeAuthFailures, 7));
    f.blocked_until = now + std::chrono::milliseconds(ms);
  }
}

void SessionRegistry::NoteAuthSuccess(const std::string& address) {
  std::lock_guard<std::mutex> lock(mu_);
  auth_.erase(address);
}

void SessionRegistry::ShutdownAll(proto::ErrorCode code, const std::string& message) {
  std::vector<std::shared_ptr<SessionHandle>> live;
  {
    std::lock_guard<std::mutex> lock(mu_);
    shutting_down_ = true;
    for (auto& [id, e] : sessions_) {
      if (auto s = e.session.lock()) live.push_back(std::move(s));
    }
  }
  for (auto& s : live) s->Shutdown(code, message);
}

size_t SessionRegistry::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return admitted_;
}

bool SessionRegistry::shutting_down() const {
  std::lock_guard<std::mutex> lock(mu_);
  return shutting_down_;
}

}  // namespace lf::serve
