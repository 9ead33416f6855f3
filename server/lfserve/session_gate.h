// Level 0 first, server-wide: the count of sessions on their way to level 0
// with work ready (accepted with bytes to read, or subscribed, until the write
// carrying LevelComplete(0) is with the kernel), and the writers of sessions
// past level 0 that wait for that count to reach 0 before they write more.
//
// A session that waits for its peer (no Hello in the socket yet, a level 0
// the kernel cannot take) leaves the count, so an idle or slow client does not
// hold anyone up. A parked writer is woken (its `wake` called once, from the
// thread whose Leave brought the count to 0) or its own timer ends the wait;
// Session bounds that wait (docs/lfserve.md, "Level 0 first").
//
// Thread-safe: Enter/Leave/Park from any thread (a Mark from one strand).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <vector>

namespace lf::serve {

class Level0Gate {
 public:
  // Registers `wake` to be called when the count next reaches 0. Returns
  // false, not keeping `wake`, when the count is 0 already (nothing to wait for).
  bool Park(std::function<void()> wake);
  int64_t count() const { return count_.load(std::memory_order_acquire); }
  size_t parked() const;

  // One session's place in the count. Enter and Leave are idempotent; the
  // destructor leaves. Used on one strand.
  class Mark {
   public:
    explicit Mark(Level0Gate& gate) : gate_(gate) {}
    ~Mark() { Leave(); }
    Mark(const Mark&) = delete;
    Mark& operator=(const Mark&) = delete;
    bool Enter();
    bool Leave();
    bool in() const { return in_; }
    // Sessions in the count other than this one.
    int64_t others() const { return gate_.count() - (in_ ? 1 : 0); }

   private:
    Level0Gate& gate_;
    bool in_ = false;
  };

 private:
  void Opened();  // the count reached 0: wake every parked writer

  std::atomic<int64_t> count_{0};
  mutable std::mutex mu_;
  std::vector<std::function<void()>> parked_;
};

}  // namespace lf::serve
