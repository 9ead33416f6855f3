#include "server/lfserve/scheduler.h"

#include <algorithm>
#include <numeric>

namespace lf::serve {

Scheduler::Scheduler(std::vector<uint32_t> level_begin, uint32_t max_level, std::span<const uint8_t> held,
                     const ViewPriority* priority, const proto::View* view)
    : level_begin_(std::move(level_begin)), max_level_(max_level), priority_(priority) {
  uint32_t n = level_begin_.back();
  held_.assign((n + 7) / 8, 0);
  std::copy_n(held.begin(), std::min(held.size(), held_.size()), held_.begin());
  if (n % 8 != 0 && !held_.empty()) held_.back() &= static_cast<uint8_t>((1u << (n % 8)) - 1);
  if (view && (!priority_ || SeesSphere(*view))) view_ = *view;
  uint32_t end = level_begin_[max_level_ + 1];
  for (uint32_t i = 0; i < end; ++i) {
    if (!((held_[i >> 3] >> (i & 7)) & 1)) ++to_send_;
  }
}

void Scheduler::BeginLevel() {
  pending_.clear();
  pos_ = 0;
  for (uint32_t i = level_begin_[level_]; i < level_begin_[level_ + 1]; ++i) {
    if (!((held_[i >> 3] >> (i & 7)) & 1)) pending_.push_back(i);
  }
  SortPending();
  level_started_ = true;
}

void Scheduler::SortPending() {
  if (!priority_ || !view_ || pos_ >= pending_.size()) return;
  std::span<uint32_t> rest(pending_.data() + pos_, pending_.size() - pos_);
  std::sort(rest.begin(), rest.end());  // ties in file order
  priority_->Score(*view_, rest, &scores_);
  std::vector<uint32_t> order(rest.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return scores_[a] > scores_[b]; });
  std::vector<uint32_t> sorted(rest.size());
  for (size_t i = 0; i < order.size(); ++i) sorted[i] = rest[order[i]];
  std::copy(sorted.begin(), sorted.end(), rest.begin());
}

bool Scheduler::SetView(const proto::View& view) {
  if (priority_ && !SeesSphere(view)) return false;
  view_ = view;
  if (level_started_) SortPending();
  return true;
}

std::optional<Scheduler::Item> Scheduler::Peek() {
  if (done_) return std::nullopt;
  if (level_ > max_level_) return Item{Item::Kind::kStreamComplete, 0};
  if (!level_started_) BeginLevel();
  if (pos_ < pending_.size()) return Item{Item::Kind::kChunk, pending_[pos_]};
  return Item{Item::Kind::kLevelComplete, level_};
}

std::optional<Scheduler::Item> Scheduler::Next() {
  if (done_) return std::nullopt;
  if (level_ > max_level_) {
    done_ = true;
    return Item{Item::Kind::kStreamComplete, 0};
  }
  if (!level_started_) BeginLevel();
  if (pos_ < pending_.size()) {
    uint32_t c = pending_[pos_++];
    held_[c >> 3] |= static_cast<uint8_t>(1u << (c & 7));
    ++sent_;
    return Item{Item::Kind::kChunk, c};
  }
  uint32_t l = level_++;
  level_started_ = false;
  return Item{Item::Kind::kLevelComplete, l};
}

}  // namespace lf::serve
