#include "server/lfserve/session_registry.h"

#include <vector>

namespace lf::serve {

SessionRegistry::Admission SessionRegistry::TryAdmit(const std::string& address) {
  std::lock_guard<std::mutex> lock(mu_);
  Admission a = Admission::kOk;
  if (shutting_down_) {
    a = Admission::kShuttingDown;
  } else if (static_cast<int64_t>(admitted_) >= limits_.max_clients) {
    a = Admission::kMaxClients;
  } else if (per_address_[address] >= limits_.max_connections_per_address) {
    a = Admission::kPerAddress;
  }
  if (a != Admission::kOk) {
    if (per_address_[address] == 0) per_address_.erase(address);
    RejectReason r = a == Admission::kShuttingDown ? RejectReason::kShuttingDown
                     : a == Admission::kMaxClients ? RejectReason::kMaxClients
                                                   : RejectReason::kPerAddress;
    metrics_.rejected[static_cast<size_t>(r)].fetch_add(1, std::memory_order_relaxed);
    return a;
  }
  ++admitted_;
  ++per_address_[address];
  return a;
}

uint64_t SessionRegistry::Register(const std::string& address, std::weak_ptr<SessionHandle> session) {
  (void)address;
  std::lock_guard<std::mutex> lock(mu_);
  uint64_t id = next_id_++;
  sessions_[id] = std::move(session);
  return id;
}

void SessionRegistry::Remove(uint64_t id, const std::string& address) {
  std::lock_guard<std::mutex> lock(mu_);
  sessions_.erase(id);
  if (admitted_ > 0) --admitted_;
  auto it = per_address_.find(address);
  if (it != per_address_.end() && --it->second <= 0) per_address_.erase(it);
}

void SessionRegistry::ShutdownAll(proto::ErrorCode code, const std::string& message) {
  std::vector<std::shared_ptr<SessionHandle>> live;
  {
    std::lock_guard<std::mutex> lock(mu_);
    shutting_down_ = true;
    for (auto& [id, w] : sessions_) {
      if (auto s = w.lock()) live.push_back(std::move(s));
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
