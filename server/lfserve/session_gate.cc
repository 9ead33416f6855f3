#include "server/lfserve/session_gate.h"

namespace lf::serve {

bool Level0Gate::Park(std::function<void()> wake) {
  std::lock_guard<std::mutex> lock(mu_);
  // Under the lock: a Leave that brings the count to 0 wakes under it too,
  // after its decrement, so a writer either sees 0 here or is woken.
  if (count_.load(std::memory_order_acquire) <= 0) return false;
  parked_.push_back(std::move(wake));
  return true;
}

size_t Level0Gate::parked() const {
  std::lock_guard<std::mutex> lock(mu_);
  return parked_.size();
}

void Level0Gate::Opened() {
  std::vector<std::function<void()>> wake;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (count_.load(std::memory_order_acquire) > 0) return;  // entered again meanwhile: the next 0 wakes
    wake.swap(parked_);
  }
  for (auto& w : wake) w();
}

bool Level0Gate::Mark::Enter() {
  if (in_) return false;
  in_ = true;
  gate_.count_.fetch_add(1, std::memory_order_acq_rel);
  return true;
}

bool Level0Gate::Mark::Leave() {
  if (!in_) return false;
  in_ = false;
  if (gate_.count_.fetch_sub(1, std::memory_order_acq_rel) == 1) gate_.Opened();
  return true;
}

}  // namespace lf::serve
