// NewcomerMark: the server-wide count of sessions whose level 0 is not out
// moves exactly once per entry, whichever way (and however often) a stream ends.
#include <gtest/gtest.h>

#include "server/lfserve/metrics.h"
#include "server/lfserve/session_registry.h"

namespace lf::serve {
namespace {

TEST(NewcomerMark, EnterAndLeaveAreIdempotent) {
  std::atomic<int64_t> count{0};
  NewcomerMark a(count), b(count);
  EXPECT_TRUE(a.Enter());
  EXPECT_FALSE(a.Enter());  // a second Subscribe path cannot count twice
  EXPECT_EQ(count.load(), 1);
  EXPECT_TRUE(b.Enter());
  EXPECT_EQ(count.load(), 2);
  EXPECT_EQ(a.others(), 1);
  // Level 0 written, then the stream cancelled, then the session closed: one decrement.
  EXPECT_TRUE(a.Leave());
  EXPECT_FALSE(a.Leave());
  EXPECT_FALSE(a.Leave());
  EXPECT_EQ(count.load(), 1);
  EXPECT_FALSE(a.in());
  EXPECT_EQ(a.others(), 1);
  EXPECT_EQ(b.others(), 0);
}

TEST(NewcomerMark, DestructorLeavesOnlyIfIn) {
  std::atomic<int64_t> count{0};
  {
    NewcomerMark a(count);
    a.Enter();
    EXPECT_EQ(count.load(), 1);
  }  // the session ended mid-level-0 (disconnect, shutdown)
  EXPECT_EQ(count.load(), 0);
  {
    NewcomerMark a(count);
    a.Enter();
    a.Leave();
  }  // already left: the destructor must not decrement again
  EXPECT_EQ(count.load(), 0);
  { NewcomerMark never(count); }
  EXPECT_EQ(count.load(), 0);
}

TEST(NewcomerMark, ReentersForTheNextStream) {
  // Cancel (leave) then a new Subscribe on the same connection (enter again).
  std::atomic<int64_t> count{0};
  NewcomerMark a(count);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(a.Enter());
    EXPECT_EQ(count.load(), 1);
    EXPECT_TRUE(a.Leave());
    EXPECT_EQ(count.load(), 0);
  }
}

TEST(NewcomerMark, MetricsRenderTheNewcomerSeries) {
  Metrics m;
  m.newcomers.store(3);
  m.newcomer_yields.store(7);
  Metrics::NoteMax(m.newcomer_yield_write_bytes_max, 100);
  Metrics::NoteMax(m.newcomer_yield_write_bytes_max, 50);
  std::string t = m.RenderPrometheus();
  EXPECT_NE(t.find("# TYPE lfserve_newcomers gauge\nlfserve_newcomers 3\n"), std::string::npos) << t;
  EXPECT_NE(t.find("lfserve_newcomer_yields_total 7\n"), std::string::npos);
  EXPECT_NE(t.find("lfserve_newcomer_yield_write_bytes_max 100\n"), std::string::npos);
  EXPECT_NE(t.find("lfserve_newcomers_expired_total 0\n"), std::string::npos);
}

}  // namespace
}  // namespace lf::serve
