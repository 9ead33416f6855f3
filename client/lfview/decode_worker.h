// A model view's background thread: decodes received chunks off the render
// thread, so frames keep coming while a stream arrives (docs/viewer.md,
// "Decoding off the render thread").
//
// One job at a time. The render thread posts a job with TryRun() when the
// worker is idle and reads what the job wrote only after idle() (or
// WaitIdle()) has returned true: the worker's mutex orders the job's writes
// before those reads, so job results need no lock of their own. Jobs must
// not touch state the render thread uses while they run.
//
// Synchronous mode (tests, lfview --sync-decode) runs each job inside
// TryRun() on the caller's thread: the decoding of the synchronous viewer.
#pragma once

#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

namespace lf::view {

class DecodeWorker {
 public:
  explicit DecodeWorker(bool synchronous) : synchronous_(synchronous) {}
  ~DecodeWorker() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  DecodeWorker(const DecodeWorker&) = delete;
  DecodeWorker& operator=(const DecodeWorker&) = delete;

  bool synchronous() const { return synchronous_; }

  // Starts `job` (on the worker, or here when synchronous) if no job is
  // running; false, and nothing done, otherwise.
  bool TryRun(std::function<void()> job) {
    if (synchronous_) {
      job();
      return true;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (job_ || running_) return false;
      job_ = std::move(job);
      if (!thread_.joinable()) thread_ = std::thread([this] { Loop(); });
    }
    cv_.notify_all();
    return true;
  }

  // No job queued or running.
  bool idle() const {
    std::lock_guard<std::mutex> lock(mu_);
    return !job_ && !running_;
  }
  void WaitIdle() const {
    std::unique_lock<std::mutex> lock(mu_);
    done_.wait(lock, [&] { return !job_ && !running_; });
  }

 private:
  void Loop() {
    std::unique_lock<std::mutex> lock(mu_);
    for (;;) {
      cv_.wait(lock, [&] { return stop_ || job_; });
      if (stop_) return;
      std::function<void()> job = std::move(job_);
      job_ = nullptr;
      running_ = true;
      lock.unlock();
      job();
      lock.lock();
      running_ = false;
      done_.notify_all();
    }
  }

  const bool synchronous_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  mutable std::condition_variable done_;
  std::function<void()> job_;  // guarded by mu_
  bool running_ = false;       // guarded by mu_
  bool stop_ = false;          // guarded by mu_
  std::thread thread_;
};

}  // namespace lf::view
