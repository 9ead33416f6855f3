// The order of one stream: level by level (the paper's breadth-first
// progressive scheme), and within a level by view priority. Pure logic, no
// I/O: the session pulls one item at a time, only when its send queue has room.
//
// Invariants (tests/server/scheduler_test.cc):
//  - every chunk of levels <= max_level that the client does not hold is
//    returned exactly once; held chunks never;
//  - all chunks of level L come before LevelComplete(L), which comes before any
//    chunk of level L + 1; LevelComplete comes for every level 0..max_level,
//    even one the client held completely; StreamComplete comes last, once;
//  - SetView reorders only what has not been returned yet; a view that sees
//    none of the unit sphere changes nothing (the previous order stays).
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "protocol/lfproto.pb.h"
#include "server/lfserve/view_priority.h"

namespace lf::serve {

class Scheduler {
 public:
  struct Item {
    enum class Kind { kChunk, kLevelComplete, kStreamComplete };
    Kind kind;
    uint32_t value;  // chunk index, or level
  };

  // level_begin: first chunk index of each level, levels + 1 entries (chunks
  // are in level order). held: resume bitmap (bit i = chunk i), may be shorter
  // than the chunk count. REQUIRES: max_level < levels. `priority` may be null
  // and must outlive the scheduler.
  Scheduler(std::vector<uint32_t> level_begin, uint32_t max_level, std::span<const uint8_t> held,
            const ViewPriority* priority, const proto::View* view);

  std::optional<Item> Next();
  // What Next() would return, without taking it.
  std::optional<Item> Peek();
  // Re-sorts the unsent chunks of the current level (later levels are sorted
  // when they begin, with the latest view). Returns false, changing nothing,
  // for a view that sees none of the unit sphere.
  bool SetView(const proto::View& view);

  uint32_t chunks_to_send() const { return to_send_; }
  uint32_t chunks_sent() const { return sent_; }
  uint32_t current_level() const { return level_; }
  bool done() const { return done_; }

 private:
  void BeginLevel();
  void SortPending();

  std::vector<uint32_t> level_begin_;
  uint32_t max_level_;
  std::vector<uint8_t> held_;  // bitmap, one bit per chunk; sent chunks are added
  const ViewPriority* priority_;
  std::optional<proto::View> view_;
  uint32_t level_ = 0;
  bool level_started_ = false;
  std::vector<uint32_t> pending_;  // unsent chunks of level_, from pos_ on
  size_t pos_ = 0;
  uint32_t to_send_ = 0, sent_ = 0;
  bool done_ = false;
  std::vector<float> scores_;  // scratch
};

}  // namespace lf::serve
