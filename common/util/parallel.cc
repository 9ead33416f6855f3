#include "common/util/parallel.h"

#include <pthread.h>

#include <condition_variable>

namespace lf {
namespace {

std::atomic<bool> g_use_pool{true};
// A forked child has none of the parent's workers: its loops start threads.
std::atomic<bool> g_forked_child{false};

class Pool {
 public:
  bool Run(int threads, void (*fn)(void*), void* ctx) {
    if (g_forked_child.load(std::memory_order_relaxed)) return false;
    bool expected = false;
    if (!busy_.compare_exchange_strong(expected, true, std::memory_order_acquire)) return false;
    const int extra = threads - 1;
    {
      std::lock_guard<std::mutex> lock(mu_);
      while (static_cast<int>(workers_.size()) < extra) {
        const int index = static_cast<int>(workers_.size());
        const uint64_t seen = generation_;
        workers_.emplace_back([this, index, seen] { Loop(index, seen); });
      }
      fn_ = fn;
      ctx_ = ctx;
      wanted_ = extra;
      pending_ = extra;
      ++generation_;
    }
    work_cv_.notify_all();
    fn(ctx);
    {
      std::unique_lock<std::mutex> lock(mu_);
      done_cv_.wait(lock, [&] { return pending_ == 0; });
    }
    busy_.store(false, std::memory_order_release);
    return true;
  }

 private:
  void Loop(int index, uint64_t seen) {
    std::unique_lock<std::mutex> lock(mu_);
    for (;;) {
      work_cv_.wait(lock, [&] { return generation_ != seen; });
      seen = generation_;
      if (index >= wanted_) continue;
      void (*fn)(void*) = fn_;
      void* ctx = ctx_;
      lock.unlock();
      fn(ctx);
      lock.lock();
      if (--pending_ == 0) done_cv_.notify_one();
    }
  }

  std::atomic<bool> busy_{false};
  std::mutex mu_;
  std::condition_variable work_cv_, done_cv_;
  std::vector<std::thread> workers_;  // blocked in Loop for the process's life
  uint64_t generation_ = 0;
  int wanted_ = 0, pending_ = 0;
  void (*fn_)(void*) = nullptr;
  void* ctx_ = nullptr;
};

Pool& GlobalPool() {
  static Pool* pool = [] {
    pthread_atfork(nullptr, nullptr, [] { g_forked_child.store(true); });
    return new Pool;  // never destroyed: workers outlive static destructors
  }();
  return *pool;
}

}  // namespace

namespace internal {
bool RunOnPool(int threads, void (*fn)(void*), void* ctx) {
  if (threads <= 1) {
    fn(ctx);
    return true;
  }
  return GlobalPool().Run(threads, fn, ctx);
}
}  // namespace internal

void SetParallelUsePool(bool use_pool) { g_use_pool.store(use_pool); }
bool ParallelUsesPool() { return g_use_pool.load(std::memory_order_relaxed); }

}  // namespace lf
