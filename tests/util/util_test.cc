#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "common/util/checksum.h"
#include "common/util/file.h"
#include "common/util/flags.h"
#include "common/util/parallel.h"
#include "common/util/version.h"

namespace lf {
namespace {

TEST(Crc32c, KnownVectors) {
  // RFC 3720 B.4 test vectors.
  std::vector<uint8_t> zeros(32, 0), ones(32, 0xFF), inc(32);
  for (int i = 0; i < 32; ++i) inc[i] = static_cast<uint8_t>(i);
  EXPECT_EQ(Crc32c(zeros), 0x8A9136AAu);
  EXPECT_EQ(Crc32c(ones), 0x62A8AB43u);
  EXPECT_EQ(Crc32c(inc), 0x46DD794Eu);
  EXPECT_EQ(Crc32c("123456789", 9), 0xE3069283u);
}

TEST(Crc32c, IncrementalEqualsWhole) {
  std::string s = "the quick brown fox jumps over the lazy dog, twice over";
  uint32_t whole = Crc32c(s.data(), s.size());
  for (size_t cut = 0; cut <= s.size(); ++cut)
    EXPECT_EQ(Crc32c(s.data() + cut, s.size() - cut, Crc32c(s.data(), cut)), whole) << cut;
}

// Issue 14, finding 7: a writer killed mid-write (a killed lfbuild) left
// `out.lfm.tmp.<pid>` for good; the next writer of that path removes it.
TEST(File, StaleTemporaryOfAKilledWriterIsRemovedByTheNextWrite) {
  auto dir = std::filesystem::temp_directory_path() / ("lf_util_stale_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "out.lfm").string();
  pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    AtomicFileWriter w;
    if (!w.Open(path).ok() || !w.Append("partial", 7).ok()) ::_exit(1);
    ::kill(::getpid(), SIGKILL);  // no destructor, no cleanup
    ::_exit(2);
  }
  int st = 0;
  ASSERT_EQ(::waitpid(child, &st, 0), child);
  ASSERT_TRUE(WIFSIGNALED(st));
  const std::string stale = path + ".tmp." + std::to_string(child);
  ASSERT_TRUE(std::filesystem::exists(stale));
  // Not ours to remove: a live process's temporary, and names that only look alike.
  const std::string live = path + ".tmp." + std::to_string(::getppid());
  const std::string other = path + ".tmp.notapid";
  ASSERT_TRUE(WriteFileAtomic(live, std::vector<uint8_t>{1}).ok());
  ASSERT_TRUE(WriteFileAtomic(other, std::vector<uint8_t>{1}).ok());
  ASSERT_TRUE(WriteFileAtomic(path, std::vector<uint8_t>{1, 2, 3}).ok());
  EXPECT_FALSE(std::filesystem::exists(stale));
  EXPECT_TRUE(std::filesystem::exists(live));
  EXPECT_TRUE(std::filesystem::exists(other));
  std::filesystem::remove_all(dir);
}

TEST(File, AtomicWriteReplacesAndLeavesNoTemporary) {
  auto dir = std::filesystem::temp_directory_path() / ("lf_util_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::string path = (dir / "a.bin").string();
  std::vector<uint8_t> a = {1, 2, 3}, b = {4, 5, 6, 7};
  ASSERT_TRUE(WriteFileAtomic(path, a).ok());
  ASSERT_TRUE(WriteFileAtomic(path, b).ok());
  auto got = ReadFileBytes(path);
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(*got, b);
  int files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir)) (void)e, ++files;
  EXPECT_EQ(files, 1);
  auto m = MappedFile::Open(path);
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(m->size(), 4u);
  EXPECT_EQ(m->data()[3], 7);
  {
    AtomicFileWriter w;
    ASSERT_TRUE(w.Open(path).ok());
    ASSERT_TRUE(w.Append(a).ok());
    // Destroyed without Commit: the old content stays.
  }
  EXPECT_EQ(*ReadFileBytes(path), b);
  auto missing = ReadFileBytes((dir / "nope").string());
  EXPECT_EQ(missing.status().code(), Status::Code::kNotFound);
  EXPECT_NE(missing.status().message().find("nope"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Flags, ParsesTypesAndReportsErrors) {
  std::string gen = "2sp";
  int level = 5;
  double t = 0.5;
  bool json = false;
  std::array<double, 3> eye{0, 0, 3};
  Flags f("t", "test");
  f.AddChoice("--generator", &gen, {"2sp", "spp"}, "g");
  f.Add("--level", &level, "l");
  f.Add("--threshold", &t, "t");
  f.Add("--json", &json, "j");
  f.Add("--eye", &eye, "e");
  const char* argv[] = {"t", "--generator", "spp", "--level=7", "--threshold", "-0.25", "--json", "--eye", "1,2,-3"};
  ASSERT_TRUE(f.Parse(9, const_cast<char**>(argv)).ok());
  EXPECT_EQ(gen, "spp");
  EXPECT_EQ(level, 7);
  EXPECT_DOUBLE_EQ(t, -0.25);
  EXPECT_TRUE(json);
  EXPECT_EQ(eye[2], -3);
  EXPECT_TRUE(f.WasSet("--level"));

  Flags g("t", "test");
  g.AddChoice("--generator", &gen, {"2sp", "spp"}, "g");
  g.Add("--level", &level, "l");
  const char* bad1[] = {"t", "--generator", "cube"};
  Status s = g.Parse(3, const_cast<char**>(bad1));
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("--generator"), std::string::npos);
  const char* bad2[] = {"t", "--level", "x5"};
  EXPECT_NE(g.Parse(3, const_cast<char**>(bad2)).message().find("integer"), std::string::npos);
  const char* bad3[] = {"t", "--nope"};
  EXPECT_NE(g.Parse(2, const_cast<char**>(bad3)).message().find("unknown flag --nope"), std::string::npos);
  const char* bad4[] = {"t", "--level"};
  EXPECT_NE(g.Parse(2, const_cast<char**>(bad4)).message().find("missing value"), std::string::npos);
}

TEST(Flags, IntegerRangesAndPositionalCount) {
  int i = 0;
  int64_t l = 0;
  uint64_t u = 0;
  std::vector<std::string> files;
  Flags f("t", "test");
  f.Add("--i", &i, "i");
  f.Add("--l", &l, "l");
  f.Add("--u", &u, "u");
  f.AllowPositional("FILE", &files);
  f.RequirePositional(1, "one FILE");
  const char* good[] = {"t", "--i", "-7", "--l", "-5000000000", "--u", "5000000000", "a"};
  ASSERT_TRUE(f.Parse(8, const_cast<char**>(good)).ok());
  EXPECT_EQ(i, -7);
  EXPECT_EQ(l, -5000000000LL);
  EXPECT_EQ(u, 5000000000ULL);
  const char* over[] = {"t", "--i", "3000000000", "a"};
  EXPECT_EQ(f.Parse(4, const_cast<char**>(over)).message(), "--i: expected an integer, got '3000000000'");
  const char* neg[] = {"t", "--u", "-1", "a"};
  EXPECT_EQ(f.Parse(4, const_cast<char**>(neg)).message(), "--u: expected a non-negative integer, got '-1'");
  files.clear();
  const char* two[] = {"t", "a", "b"};
  EXPECT_EQ(f.Parse(3, const_cast<char**>(two)).message(), "expected one FILE, got 2");
  files.clear();
  const char* none[] = {"t"};
  EXPECT_EQ(f.Parse(1, const_cast<char**>(none)).message(), "expected one FILE, got 0");
}

TEST(Flags, VersionIsAnsweredBeforeRequiredFlagsAreChecked) {
  std::string out;
  Flags f("lfbuild 2sp", "test");
  f.Add("-o,--out", &out, "o");
  f.Require("--out");
  const char* argv[] = {"lfbuild", "--version"};
  ASSERT_TRUE(f.Parse(2, const_cast<char**>(argv)).ok());
  EXPECT_TRUE(f.version_requested());
  EXPECT_FALSE(f.help_requested());
  EXPECT_NE(f.Usage().find("--version"), std::string::npos);
  EXPECT_FALSE(Version().empty());
  EXPECT_EQ(VersionLine("lfbuild"), "lfbuild (lightfield) " + std::string(Version()));
  const char* none[] = {"lfbuild"};
  EXPECT_FALSE(f.Parse(1, const_cast<char**>(none)).ok());  // --out is still required without --version
}

TEST(Parallel, CoversEveryIndexOnce) {
  std::vector<int> hits(10007, 0);
  ParallelFor(static_cast<int64_t>(hits.size()), 4, [&](int64_t i) { hits[i]++; }, 13);
  for (int h : hits) ASSERT_EQ(h, 1);
}

// The persistent pool: repeated loops, loops nested in a loop's body and
// loops from several threads at once each cover every index once; errors
// reach the caller; a thread start per loop gives the same results.
TEST(Parallel, PoolRepeatedNestedAndConcurrent) {
  ASSERT_TRUE(ParallelUsesPool());
  for (int round = 0; round < 200; ++round) {
    std::vector<int> hits(1000, 0);
    ParallelFor(static_cast<int64_t>(hits.size()), 1 + round % 4, [&](int64_t i) { hits[i]++; }, 7);
    for (int h : hits) ASSERT_EQ(h, 1) << round;
  }
  std::vector<std::atomic<int>> nested(64 * 64);
  ParallelFor(64, 3, [&](int64_t i) { ParallelFor(64, 2, [&](int64_t j) { nested[i * 64 + j]++; }, 5); }, 1);
  for (auto& h : nested) ASSERT_EQ(h.load(), 1);
  std::vector<std::vector<int>> per(4, std::vector<int>(5000, 0));
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c)
    callers.emplace_back([&, c] {
      for (int r = 0; r < 20; ++r) ParallelFor(5000, 2, [&](int64_t i) { per[c][i]++; }, 11);
    });
  for (auto& t : callers) t.join();
  for (auto& v : per)
    for (int h : v) ASSERT_EQ(h, 20);
  EXPECT_THROW(ParallelFor(100, 2, [](int64_t i) { if (i == 57) throw std::runtime_error("x"); }, 3), std::runtime_error);
  // Still usable after an error.
  std::atomic<int64_t> sum{0};
  ParallelFor(1000, 2, [&](int64_t i) { sum += i; });
  EXPECT_EQ(sum.load(), 999 * 1000 / 2);
  SetParallelUsePool(false);
  std::atomic<int64_t> sum2{0};
  ParallelFor(1000, 2, [&](int64_t i) { sum2 += i; });
  SetParallelUsePool(true);
  EXPECT_EQ(sum2.load(), sum.load());
}

// Static destruction runs after the process-wide pool (constructed on first
// use, later than this object) is gone: a loop from here must still run (on
// threads of its own). A failure ends every test process with status 3.
struct LoopAtExit {
  ~LoopAtExit() {
    std::atomic<int64_t> sum{0};
    ParallelFor(1000, 2, [&](int64_t i) { sum += i; }, 7);
    if (sum.load() != 999 * 1000 / 2) ::_exit(3);
  }
} g_loop_at_exit;

int LiveThreads() {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task")) n += e.is_directory();
  return n;
}

// A WorkerPool of its own: threads start on the first Run that needs them,
// are reused by later Runs, and are joined by the destructor; an exception on
// any thread (caller or worker) reaches the caller after all have returned
// and leaves the pool usable; a concurrent Run is refused, not queued.
TEST(Parallel, WorkerPoolLifetimeErrorsAndConcurrency) {
  const int before = LiveThreads();
  {
    WorkerPool pool;
    EXPECT_EQ(pool.thread_count(), 0);
    struct Ctx {
      std::mutex mu;
      std::set<std::thread::id> ids;
      std::atomic<int> calls{0};
      std::atomic<bool> throw_on_worker{false};
      std::thread::id caller;
    } ctx;
    ctx.caller = std::this_thread::get_id();
    auto fn = [](void* p) {
      auto* c = static_cast<Ctx*>(p);
      {
        std::lock_guard<std::mutex> lock(c->mu);
        c->ids.insert(std::this_thread::get_id());
      }
      c->calls++;
      if (c->throw_on_worker && std::this_thread::get_id() != c->caller) throw std::runtime_error("worker");
    };
    ASSERT_TRUE(pool.Run(3, fn, &ctx));
    EXPECT_EQ(ctx.calls.load(), 3);
    EXPECT_EQ(ctx.ids.size(), 3u);
    EXPECT_EQ(pool.thread_count(), 2);
    EXPECT_EQ(LiveThreads(), before + 2);
    for (int r = 0; r < 50; ++r) ASSERT_TRUE(pool.Run(3, fn, &ctx));
    EXPECT_EQ(ctx.ids.size(), 3u);  // the same threads every time
    EXPECT_EQ(LiveThreads(), before + 2);
    ctx.throw_on_worker = true;
    EXPECT_THROW(pool.Run(3, fn, &ctx), std::runtime_error);
    ctx.throw_on_worker = false;
    ctx.calls = 0;
    ASSERT_TRUE(pool.Run(2, fn, &ctx));  // fewer threads than started: the rest stay asleep
    EXPECT_EQ(ctx.calls.load(), 2);
    // A Run from inside a Run (this pool busy) is refused.
    struct Nest {
      WorkerPool* pool;
      std::atomic<int> refused{0};
    } nest{&pool};
    ASSERT_TRUE(pool.Run(2, [](void* p) {
      auto* n = static_cast<Nest*>(p);
      if (!n->pool->Run(2, [](void*) {}, nullptr)) n->refused++;
    }, &nest));
    EXPECT_EQ(nest.refused.load(), 2);
  }
  EXPECT_EQ(LiveThreads(), before);  // the destructor joined its workers
  {
    WorkerPool never_used;  // destroying a pool that started nothing
  }
  EXPECT_EQ(LiveThreads(), before);
}

// ParallelFor nested in a pool loop's body runs serially on the body's thread
// (no threads started: the workers are busy with the outer loop).
TEST(Parallel, NestedLoopRunsOnTheCallingThread) {
  ASSERT_TRUE(ParallelUsesPool());
  ParallelFor(4, 2, [](int64_t) {}, 1);  // the pool has its workers
  const int threads = LiveThreads();
  std::atomic<int> mismatched{0}, inner_calls{0};
  std::atomic<int> max_threads{0};
  ParallelFor(8, 2, [&](int64_t) {
    const auto outer = std::this_thread::get_id();
    ParallelFor(100, 2, [&](int64_t) {
      if (std::this_thread::get_id() != outer) mismatched++;
      inner_calls++;
    }, 1);
    int now = LiveThreads();
    int seen = max_threads.load();
    while (now > seen && !max_threads.compare_exchange_weak(seen, now)) {}
  }, 1);
  EXPECT_EQ(inner_calls.load(), 800);
  EXPECT_EQ(mismatched.load(), 0);
  EXPECT_EQ(max_threads.load(), threads);
  // An exception in a nested loop reaches the outer caller.
  EXPECT_THROW(ParallelFor(8, 2, [](int64_t i) {
    ParallelFor(10, 2, [&](int64_t j) { if (i == 5 && j == 7) throw std::runtime_error("nested"); }, 1);
  }, 1), std::runtime_error);
}

// A child forked after the pool started (no workers there) still runs loops.
TEST(Parallel, LoopsInAForkedChild) {
  std::atomic<int64_t> warm{0};
  ParallelFor(100, 2, [&](int64_t i) { warm += i; });
  pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::atomic<int64_t> sum{0};
    ParallelFor(1000, 2, [&](int64_t i) { sum += i; });
    ::_exit(sum.load() == 999 * 1000 / 2 ? 0 : 1);
  }
  int st = 0;
  ASSERT_EQ(::waitpid(pid, &st, 0), pid);
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 0);
}

}  // namespace
}  // namespace lf
