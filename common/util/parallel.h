// Parallel loops over index ranges. Work is handed out in fixed-size blocks,
// so results written per index are deterministic whatever the thread count;
// only the order in which blocks run varies.
//
// The loops run on a persistent process-wide pool of worker threads (started
// on first use, grown to the largest thread count asked for, never stopped):
// a loop costs a wake-up, not a thread start. One loop uses the pool at a
// time; a loop started while the pool is busy (another thread's loop, or a
// loop nested inside a loop's body) starts its own threads as before, so
// nesting and concurrent callers stay correct (so do loops in a forked child).
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <exception>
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

namespace internal {
// Runs fn(ctx) on `threads` threads at once (the caller and threads - 1
// pool workers) and returns when all have returned; false (nothing run) if
// the pool is busy. fn must not throw.
bool RunOnPool(int threads, void (*fn)(void*), void* ctx);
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
  if (t <= 1) {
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
