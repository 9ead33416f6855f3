#include "common/util/parallel.h"

#include <pthread.h>

namespace lf {
namespace {

std::atomic<bool> g_use_pool{true};
// A forked child has none of the parent's workers: its loops start threads,
// and its copy of the pool neither wakes nor joins them.
std::atomic<bool> g_forked_child{false};
// Set once the process-wide pool is destroyed (static destruction at exit):
// loops run after that start their own threads.
std::atomic<bool> g_global_pool_gone{false};
// Depth of pool loops the calling thread is inside (as the caller or a worker).
thread_local int t_pool_depth = 0;

struct DepthGuard {
  DepthGuard() { ++t_pool_depth; }
  ~DepthGuard() { --t_pool_depth; }
};

// Runs fn(ctx) and returns the exception it threw, if any (never propagates).
std::exception_ptr CallCaught(void (*fn)(void*), void* ctx) {
  DepthGuard depth;
  try {
    fn(ctx);
  } catch (...) {
    return std::current_exception();
  }
  return nullptr;
}

WorkerPool& GlobalPool() {
  // Destroyed at exit (its workers joined); g_global_pool_gone tells loops
  // run from later static destructors not to touch it.
  static struct Holder {
    Holder() { pthread_atfork(nullptr, nullptr, [] { g_forked_child.store(true); }); }
    ~Holder() { g_global_pool_gone.store(true); }
    WorkerPool pool;
  } holder;
  return holder.pool;
}

}  // namespace

WorkerPool::WorkerPool() : workers_(std::make_unique<std::vector<std::thread>>()) {}

WorkerPool::~WorkerPool() {
  if (g_forked_child.load()) {
    // The threads exist only in the parent: nothing to wake or join here.
    (void)workers_.release();  // std::thread objects of a parent's threads: leak, never join
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
    ++generation_;
  }
  work_cv_.notify_all();
  for (auto& t : *workers_) t.join();
}

int WorkerPool::thread_count() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(workers_->size());
}

bool WorkerPool::Run(int threads, void (*fn)(void*), void* ctx) {
  if (threads <= 1) {
    if (std::exception_ptr e = CallCaught(fn, ctx)) std::rethrow_exception(e);
    return true;
  }
  if (g_forked_child.load(std::memory_order_relaxed)) return false;
  bool expected = false;
  if (!busy_.compare_exchange_strong(expected, true, std::memory_order_acquire)) return false;
  const int extra = threads - 1;
  {
    std::lock_guard<std::mutex> lock(mu_);
    while (static_cast<int>(workers_->size()) < extra) {
      const int index = static_cast<int>(workers_->size());
      const uint64_t seen = generation_;
      workers_->emplace_back([this, index, seen] { Loop(index, seen); });
    }
    fn_ = fn;
    ctx_ = ctx;
    wanted_ = extra;
    pending_ = extra;
    error_ = nullptr;
    ++generation_;
  }
  work_cv_.notify_all();
  std::exception_ptr error = CallCaught(fn, ctx);
  {
    std::unique_lock<std::mutex> lock(mu_);
    done_cv_.wait(lock, [&] { return pending_ == 0; });
    if (!error) error = error_;
    error_ = nullptr;
  }
  busy_.store(false, std::memory_order_release);
  if (error) std::rethrow_exception(error);
  return true;
}

void WorkerPool::Loop(int index, uint64_t seen) {
  std::unique_lock<std::mutex> lock(mu_);
  for (;;) {
    work_cv_.wait(lock, [&] { return generation_ != seen; });
    seen = generation_;
    if (stop_) return;
    if (index >= wanted_) continue;
    void (*fn)(void*) = fn_;
    void* ctx = ctx_;
    lock.unlock();
    std::exception_ptr e = CallCaught(fn, ctx);
    lock.lock();
    if (e && !error_) error_ = e;
    if (--pending_ == 0) done_cv_.notify_one();
  }
}

namespace internal {
bool InPoolLoop() { return t_pool_depth > 0; }

bool RunOnPool(int threads, void (*fn)(void*), void* ctx) {
  if (threads > 1 && g_global_pool_gone.load()) return false;
  return GlobalPool().Run(threads, fn, ctx);
}
}  // namespace internal

void SetParallelUsePool(bool use_pool) { g_use_pool.store(use_pool); }
bool ParallelUsesPool() { return g_use_pool.load(std::memory_order_relaxed); }

}  // namespace lf
