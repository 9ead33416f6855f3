// Parallel loops over index ranges on std::threads. Work is handed out in
// fixed-size blocks, so results written per index are deterministic whatever
// the thread count; only the order in which blocks run varies.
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
  std::vector<std::thread> pool;
  pool.reserve(t - 1);
  for (int i = 1; i < t; ++i) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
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
