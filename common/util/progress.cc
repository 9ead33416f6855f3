#include "common/util/progress.h"

#include <cstdio>
#include <unistd.h>

namespace lf {

Progress::Progress(std::string label, uint64_t total, std::string unit, bool quiet)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), quiet_(quiet),
      tty_(::isatty(STDERR_FILENO) == 1), start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

Progress::~Progress() { Finish(); }

void Progress::Add(uint64_t n) {
  done_.fetch_add(n, std::memory_order_relaxed);
  if (quiet_) return;
  auto now = std::chrono::steady_clock::now();
  auto interval = tty_ ? std::chrono::milliseconds(100) : std::chrono::milliseconds(5000);
  {
    std::unique_lock<std::mutex> lock(mu_, std::try_to_lock);
    if (!lock.owns_lock() || now - last_draw_ < interval) return;
    last_draw_ = now;
    Draw(false);
  }
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  if (!quiet_) Draw(true);
}

void Progress::Draw(bool final) {
  uint64_t d = done_.load();
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  double rate = secs > 0 ? d / secs : 0.0;
  double frac = total_ ? static_cast<double>(d) / static_cast<double>(total_) : 1.0;
  if (frac > 1) frac = 1;
  double left = (rate > 0 && total_ > d) ? (total_ - d) / rate : 0.0;
  char line[256];
  if (tty_) {
    constexpr int kWidth = 30;
    int filled = static_cast<int>(frac * kWidth);
    std::string bar(filled, '#');
    bar.resize(kWidth, '.');
    std::snprintf(line, sizeof line, "\r%s [%s] %5.1f%% %llu/%llu %s %.0f %s/s, %.0fs left   ", label_.c_str(),
                  bar.c_str(), frac * 100, static_cast<unsigned long long>(d),
                  static_cast<unsigned long long>(total_), unit_.c_str(), rate, unit_.c_str(), left);
    std::fputs(line, stderr);
    if (final) std::fputs("\n", stderr);
  } else {
    std::snprintf(line, sizeof line, "%s: %llu/%llu %s (%.1f%%) %.0f %s/s, %.1fs elapsed%s\n", label_.c_str(),
                  static_cast<unsigned long long>(d), static_cast<unsigned long long>(total_), unit_.c_str(),
                  frac * 100, rate, unit_.c_str(), secs, final ? ", done" : "");
    std::fputs(line, stderr);
  }
  std::fflush(stderr);
}

}  // namespace lf
