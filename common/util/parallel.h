// Parallel loops over index ranges. Work is handed out in fixed-size blocks,
// so results written per index are deterministic whatever the thread count;
// only the order in which blocks run varies.
//
// The loops run on a persistent process-wide WorkerPool (started on first use,
// grown to the largest thread count asked for, its threads joined at exit): a
// loop costs a wake-up, not a thread start. One loop uses the pool at a time.
//   - A loop nested inside a pool loop's body runs its blocks serially on the
//     calling thread (the outer loop already occupies every worker).
//   - A loop started by another thread while the pool is busy starts its own
//     threads, as every loop once did (so do loops in a forked child and loops
//     run from static destructors after the pool is gone).
// Exceptions thrown by a loop body never escape a worker thread: the first one
// is rethrown to the loop's caller once every thread has finished.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace lf {

// Threads to use: `requested` if > 0, else the hardware's count (at least 1).
inline int ThreadCount(int requested = 0) {
  if (requested > 0) return requested;
  unsigned h = std::thread::hardware_concurrency();
  return h ? static_cast<int>(h) : 1;
}

// A set of persistent worker threads that run one function on several
// threads at once. Threads start when a Run first needs them and are joined
// by the destructor. Thread-safe; one Run at a time (a concurrent Run returns
// false without running anything).
class WorkerPool {
 public:
  WorkerPool();
  ~WorkerPool();  // REQUIRES: no Run in progress
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Runs fn(ctx) on `threads` threads at once (the caller and threads - 1
  // workers) and returns when all have returned; false (nothing run) if the
  // pool is busy or the process is a fork of the one that started the
  // workers. If fn throws, the first exception is rethrown here after every
  // thread has returned; workers survive it.
  bool Run(int threads, void (*fn)(void*), void* ctx);
  int thread_count() const;  // workers started so far

 private:
  void Loop(int index, uint64_t seen);

  std::atomic<bool> busy_{false};
  mutable std::mutex mu_;
  std::condition_variable work_cv_, done_cv_;
  // Guarded by mu_: the workers, and the current Run's function and state.
  std::unique_ptr<std::vector<std::thread>> workers_;
  uint64_t generation_ = 0;
  bool stop_ = false;
  int wanted_ = 0, pending_ = 0;
  void (*fn_)(void*) = nullptr;
  void* ctx_ = nullptr;
  std::exception_ptr error_;
};

namespace internal {
// RunOnPool on the process-wide pool (false: busy, forked, or gone at exit).
bool RunOnPool(int threads, void (*fn)(void*), void* ctx);
// True on a thread that is running a pool loop's body.
bool InPoolLoop();
}  // namespace internal

// Benchmarks compare the pool with a thread start per loop (the default is
// the pool). Process-wide; not for production code.
void SetParallelUsePool(bool use_pool);
bool ParallelUsesPool();

// Calls fn(begin, end) for blocks [begin, end) covering [0, n). fn must be
// thread-safe; the first exception thrown by fn is rethrown here.
template <class Fn>
void ParallelForBlocks(int64_t n, int64_t block, int threads, Fn&& fn) {
  if (n <= 0) return;
  block = std::max<int64_t>(1, block);
  int64_t blocks = (n + block - 1) / block;
  int t = static_cast<int>(std::min<int64_t>(ThreadCount(threads), blocks));
  if (t <= 1 || internal::InPoolLoop()) {
    for (int64_t b = 0; b < blocks; ++b) fn(b * block, std::min(n, (b + 1) * block));
    return;
  }
  std::atomic<int64_t> next{0};
  std::exception_ptr error;
  std::mutex error_mu;
  auto worker = [&] {
    for (;;) {
      int64_t b = next.fetch_add(1);
      if (b >= blocks) return;
      try {
        fn(b * block, std::min(n, (b + 1) * block));
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mu);
        if (!error) error = std::current_exception();
        next.store(blocks);
      }
    }
  };
  auto run = [](void* w) { (*static_cast<decltype(worker)*>(w))(); };
  if (!ParallelUsesPool() || !internal::RunOnPool(t, run, &worker)) {
    std::vector<std::thread> threads_started;
    threads_started.reserve(t - 1);
    for (int i = 1; i < t; ++i) threads_started.emplace_back(worker);
    worker();
    for (auto& th : threads_started) th.join();
  }
  if (error) std::rethrow_exception(error);
}

// Calls fn(i) for every i in [0, n).
template <class Fn>
void ParallelFor(int64_t n, int threads, Fn&& fn, int64_t block = 64) {
  ParallelForBlocks(n, block, threads, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) fn(i);
  });
}

}  // namespace lf
