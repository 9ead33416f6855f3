// Level0Gate (level 0 first): the count of sessions on their way to level 0
// and the writers parked until it reaches 0. No timing: parked writers wait
// on timers that never expire within the test, and the event loop is run by
// hand, so what is asserted is the order of the writes.
#include "server/lfserve/session_gate.h"

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <boost/asio.hpp>
#include <gtest/gtest.h>

namespace lf::serve {
namespace {

namespace asio = boost::asio;

TEST(Level0GateTest, ParkWithNobodyOnTheWayDoesNotWait) {
  Level0Gate gate;
  int woken = 0;
  EXPECT_FALSE(gate.Park([&] { ++woken; }));
  EXPECT_EQ(gate.parked(), 0u);
  Level0Gate::Mark a(gate);
  a.Enter();
  a.Leave();
  EXPECT_EQ(woken, 0);  // not kept
}

TEST(Level0GateTest, WokenOnceWhenTheLastNewcomerLeaves) {
  Level0Gate gate;
  Level0Gate::Mark a(gate), b(gate);
  EXPECT_TRUE(a.Enter());
  EXPECT_FALSE(a.Enter());  // idempotent
  EXPECT_TRUE(b.Enter());
  EXPECT_EQ(gate.count(), 2);
  EXPECT_EQ(a.others(), 1);
  int woken = 0;
  ASSERT_TRUE(gate.Park([&] { ++woken; }));
  EXPECT_TRUE(a.Leave());
  EXPECT_FALSE(a.Leave());
  EXPECT_EQ(woken, 0);  // b is still on its way
  EXPECT_EQ(gate.parked(), 1u);
  EXPECT_TRUE(b.Leave());
  EXPECT_EQ(woken, 1);
  EXPECT_EQ(gate.count(), 0);
  EXPECT_EQ(gate.parked(), 0u);
  b.Enter();
  b.Leave();
  EXPECT_EQ(woken, 1);  // a wake-up is used once
}

TEST(Level0GateTest, DestroyedMarkLeaves) {
  Level0Gate gate;
  int woken = 0;
  {
    Level0Gate::Mark a(gate);
    a.Enter();
    ASSERT_TRUE(gate.Park([&] { ++woken; }));
  }
  EXPECT_EQ(gate.count(), 0);
  EXPECT_EQ(woken, 1);
}

// Two writers past level 0 and one newcomer on an event loop, as lfserve's
// sessions use the gate (session.cc ParkAtGate): a writer parks on its timer
// while anyone is on the way to level 0, the gate's wake-up posts a cancel of
// that timer. The established writers' chunks must all come after the
// newcomer's level 0, however many turns the loop takes meanwhile.
TEST(Level0GateTest, EstablishedWritersWaitForTheNewcomersLevel0) {
  asio::io_context io;
  Level0Gate gate;
  std::vector<std::string> written;
  Level0Gate::Mark newcomer(gate);
  newcomer.Enter();
  struct Writer {
    explicit Writer(asio::io_context& io) : strand(asio::make_strand(io)), timer(strand) {}
    asio::strand<asio::io_context::executor_type> strand;
    asio::steady_timer timer;
  };
  auto run_writer = [&](std::shared_ptr<Writer> w, std::string name) -> asio::awaitable<void> {
    for (int batch = 0; batch < 3; ++batch) {
      Level0Gate::Mark self(gate);  // never in: past level 0
      while (self.others() > 0) {
        bool parked = gate.Park([w] { asio::post(w->strand, [w] { w->timer.cancel(); }); });
        if (!parked) break;
        w->timer.expires_after(std::chrono::hours(1));
        boost::system::error_code ec;
        co_await w->timer.async_wait(asio::redirect_error(asio::use_awaitable, ec));
        EXPECT_EQ(ec, asio::error::operation_aborted);  // woken, not timed out
      }
      written.push_back(name + " chunk " + std::to_string(batch));
      co_await asio::post(w->strand, asio::use_awaitable);  // a turn between batches
    }
  };
  auto w1 = std::make_shared<Writer>(io), w2 = std::make_shared<Writer>(io);
  asio::co_spawn(w1->strand, run_writer(w1, "a"), asio::detached);
  asio::co_spawn(w2->strand, run_writer(w2, "b"), asio::detached);
  for (int i = 0; i < 50; ++i) io.poll();
  EXPECT_TRUE(written.empty());
  EXPECT_EQ(gate.parked(), 2u);
  written.push_back("newcomer level 0");
  newcomer.Leave();
  io.run();
  ASSERT_EQ(written.size(), 7u);
  EXPECT_EQ(written[0], "newcomer level 0");
  // The writers then take turns (one batch per turn each).
  EXPECT_EQ(written[1].substr(2), "chunk 0");
  EXPECT_EQ(written[2].substr(2), "chunk 0");
  EXPECT_EQ(gate.parked(), 0u);
}

}  // namespace
}  // namespace lf::serve
