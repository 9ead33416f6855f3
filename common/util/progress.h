// Progress on long work: a redrawn bar with rate and time left when stderr is
// a terminal, plain lines (at most one every few seconds) otherwise.
// Thread-safe: Add() may be called from many threads.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace lf {

class Progress {
 public:
  // `total` units of work called `unit` ("pairs", "pencils"); quiet = no output.
  Progress(std::string label, uint64_t total, std::string unit, bool quiet = false);
  ~Progress();  // calls Finish()
  void Add(uint64_t n = 1);
  void Finish();
  uint64_t done() const { return done_.load(); }

 private:
  void Draw(bool final);
  std::string label_, unit_;
  uint64_t total_;
  bool quiet_, tty_, finished_ = false;
  std::atomic<uint64_t> done_{0};
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mu_;
};

}  // namespace lf
