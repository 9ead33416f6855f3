#include "server/lfserve/scheduler.h"

#include <random>
#include <set>

#include <gtest/gtest.h>

namespace lf::serve {
namespace {

// Scores = chunk index modulo 5, so the order within a level is checkable.
class ModPriority : public ViewPriority {
 public:
  void Score(const proto::View& view, std::span<const uint32_t> idx, std::vector<float>* s) const override {
    s->resize(idx.size());
    int m = static_cast<int>(view.fov_y_deg());
    for (size_t i = 0; i < idx.size(); ++i) (*s)[i] = static_cast<float>((idx[i] + m) % 5);
  }
};

std::vector<uint32_t> Begins(const std::vector<uint32_t>& per_level) {
  std::vector<uint32_t> b{0};
  for (uint32_t n : per_level) b.push_back(b.back() + n);
  return b;
}

// Drains a scheduler, checking the invariants of scheduler.h.
std::vector<uint32_t> Drain(Scheduler& s, const std::vector<uint32_t>& begins, uint32_t max_level,
                            const std::vector<bool>& held) {
  std::vector<uint32_t> chunks;
  uint32_t next_level = 0;
  std::set<uint32_t> seen;
  bool complete = false;
  while (auto item = s.Next()) {
    EXPECT_FALSE(complete) << "item after StreamComplete";
    switch (item->kind) {
      case Scheduler::Item::Kind::kChunk: {
        uint32_t c = item->value;
        EXPECT_GE(c, begins[next_level]);
        EXPECT_LT(c, begins[next_level + 1]) << "chunk " << c << " outside level " << next_level;
        EXPECT_FALSE(held[c]) << "held chunk " << c << " sent";
        EXPECT_TRUE(seen.insert(c).second) << "chunk " << c << " twice";
        chunks.push_back(c);
        break;
      }
      case Scheduler::Item::Kind::kLevelComplete:
        EXPECT_EQ(item->value, next_level);
        for (uint32_t c = begins[next_level]; c < begins[next_level + 1]; ++c) {
          EXPECT_TRUE(held[c] || seen.count(c)) << "level " << next_level << " complete without chunk " << c;
        }
        ++next_level;
        break;
      case Scheduler::Item::Kind::kStreamComplete:
        complete = true;
        break;
    }
  }
  EXPECT_TRUE(complete);
  EXPECT_EQ(next_level, max_level + 1);
  EXPECT_EQ(s.chunks_sent(), s.chunks_to_send());
  EXPECT_EQ(chunks.size(), s.chunks_to_send());
  EXPECT_FALSE(s.Next().has_value());
  return chunks;
}

TEST(Scheduler, FileOrderWithoutPriority) {
  std::vector<uint32_t> per = {3, 0, 5, 2};
  auto b = Begins(per);
  Scheduler s(b, 3, {}, nullptr, nullptr);
  auto order = Drain(s, b, 3, std::vector<bool>(10, false));
  EXPECT_EQ(order, (std::vector<uint32_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
}

TEST(Scheduler, RandomHeldSetsAndViews) {
  std::mt19937 rng(7);
  ModPriority prio;
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<uint32_t> per(1 + rng() % 5);
    for (auto& n : per) n = rng() % 40;
    auto b = Begins(per);
    uint32_t n = b.back();
    std::vector<bool> held(n);
    std::string bitmap((n + 7) / 8 + (rng() % 2), '\0');  // sometimes one byte too many: ignored
    for (uint32_t i = 0; i < n; ++i) {
      held[i] = rng() % 3 == 0;
      if (held[i]) bitmap[i / 8] |= static_cast<char>(1 << (i % 8));
    }
    if (!bitmap.empty() && n % 8) bitmap[n / 8] |= static_cast<char>(0x80);  // stray bit past the end
    uint32_t max_level = static_cast<uint32_t>(rng() % per.size());
    proto::View v;
    v.set_fov_y_deg(rng() % 5);
    Scheduler s(b, max_level, {reinterpret_cast<const uint8_t*>(bitmap.data()), bitmap.size()}, &prio, &v);
    uint32_t expect = 0;
    for (uint32_t i = 0; i < b[max_level + 1]; ++i) expect += !held[i];
    EXPECT_EQ(s.chunks_to_send(), expect);
    Drain(s, b, max_level, held);
  }
}

TEST(Scheduler, ViewOrdersWithinLevelAndUpdatesReorderTheRest) {
  ModPriority prio;
  std::vector<uint32_t> per = {10, 10};
  auto b = Begins(per);
  proto::View v0;
  v0.set_fov_y_deg(0);
  Scheduler s(b, 1, {}, &prio, &v0);
  // Level 0 by (i % 5) descending, ties in index order.
  std::vector<uint32_t> got;
  for (int i = 0; i < 4; ++i) got.push_back(s.Next()->value);
  EXPECT_EQ(got, (std::vector<uint32_t>{4, 9, 3, 8}));
  proto::View v1;
  v1.set_fov_y_deg(1);  // scores (i + 1) % 5: 3 and 8 are now best, then 2, 7
  s.SetView(v1);
  got.clear();
  for (int i = 0; i < 6; ++i) got.push_back(s.Next()->value);
  EXPECT_EQ(got, (std::vector<uint32_t>{2, 7, 1, 6, 0, 5}));
  EXPECT_EQ(s.Next()->kind, Scheduler::Item::Kind::kLevelComplete);
  // Level 1 starts with the latest view.
  EXPECT_EQ(s.Next()->value, 13u);
}

TEST(Scheduler, PeekShowsWhatNextReturns) {
  ModPriority prio;
  std::vector<uint32_t> per = {3, 2};
  auto b = Begins(per);
  proto::View v;
  Scheduler s(b, 1, {}, &prio, &v);
  for (;;) {
    auto p = s.Peek();
    auto p2 = s.Peek();
    auto n = s.Next();
    ASSERT_EQ(p.has_value(), n.has_value());
    if (!n) break;
    EXPECT_EQ(p->kind, n->kind);
    EXPECT_EQ(p->value, n->value);
    EXPECT_EQ(p2->value, n->value);
  }
}

TEST(Scheduler, EverythingHeldStillCompletesEveryLevel) {
  std::vector<uint32_t> per = {2, 3};
  auto b = Begins(per);
  std::string all(1, static_cast<char>(0x1F));
  Scheduler s(b, 1, {reinterpret_cast<const uint8_t*>(all.data()), 1}, nullptr, nullptr);
  EXPECT_EQ(s.chunks_to_send(), 0u);
  EXPECT_EQ(s.Next()->kind, Scheduler::Item::Kind::kLevelComplete);
  EXPECT_EQ(s.Next()->kind, Scheduler::Item::Kind::kLevelComplete);
  EXPECT_EQ(s.Next()->kind, Scheduler::Item::Kind::kStreamComplete);
  EXPECT_FALSE(s.Next());
}

}  // namespace
}  // namespace lf::serve
