// geometry::SharedLocator from several threads: a locator built on another
// thread (as lfview's 2SP view builds it, beside its decoding) answers every
// lookup as one built on the calling thread, and concurrent callers for one
// (generator, max_level) share a single build.
#include <future>
#include <memory>
#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "common/geometry/locator.h"

namespace lf::geometry {
namespace {

TEST(SharedLocator, BuiltOnAnotherThreadGivesIdenticalLookups) {
  constexpr int kLevel = 3;  // the eval-session 2SP model's max_level
  auto future = std::async(std::launch::async, [] { return SharedLocator(Generator::k2SP, kLevel); });
  const Locator here(Generator::k2SP, kLevel);  // meanwhile, on this thread
  std::shared_ptr<const Locator> there = future.get();
  ASSERT_NE(there, nullptr);
  EXPECT_EQ(there->max_level(), kLevel);
  EXPECT_EQ(there->generator(), Generator::k2SP);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  int64_t compared = 0;
  for (int i = 0; i < 200'000; ++i) {
    glm::dvec3 p(n(rng), n(rng), n(rng));
    for (int level = 0; level <= kLevel; ++level) {
      PatchId a = here.Locate(p, level), b = there->Locate(p, level);
      ASSERT_EQ(a, b) << "point " << i << " level " << level;
      ASSERT_FALSE(a.is_none());
      Locator::Hint ha, hb;
      ASSERT_EQ(here.LocateWithHint(p, level, &ha), there->LocateWithHint(p, level, &hb));
      ++compared;
    }
  }
  EXPECT_EQ(compared, 800'000);
}

TEST(SharedLocator, ConcurrentCallersShareOneBuild) {
  constexpr int kLevel = 2;
  constexpr int kThreads = 4;
  std::vector<std::shared_ptr<const Locator>> got(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&got, t] { got[t] = SharedLocator(Generator::k2SP, kLevel); });
  for (auto& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) {
    ASSERT_NE(got[t], nullptr);
    EXPECT_EQ(got[t].get(), got[0].get()) << "thread " << t << " built its own";
  }
  // While held, later callers get the same object; other keys do not.
  EXPECT_EQ(SharedLocator(Generator::k2SP, kLevel).get(), got[0].get());
  auto other = SharedLocator(Generator::k2SP, kLevel - 1);
  EXPECT_NE(other.get(), got[0].get());
  EXPECT_EQ(other->max_level(), kLevel - 1);
  // Released by every holder: the next call builds afresh, with the same answers.
  const PatchId before = got[0]->Locate(glm::dvec3(0.3, -0.5, 0.8), kLevel);
  got.clear();
  auto again = SharedLocator(Generator::k2SP, kLevel);
  EXPECT_EQ(again->Locate(glm::dvec3(0.3, -0.5, 0.8), kLevel), before);
}

}  // namespace
}  // namespace lf::geometry
