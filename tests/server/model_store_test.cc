#include "server/lfserve/model_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <thread>

#include <gtest/gtest.h>

#include "common/util/file.h"
#include "tests/server/test_support.h"

namespace lf::serve {
namespace {

TEST(ModelStore, LoadsBothKindsAndSkipsDamagedFiles) {
  std::string dir = testing::MakeTempDir("lf-store-");
  auto spp = testing::WriteSppModel(dir, "a", 2, 100);
  auto tsp = testing::WriteTwoSphereModel(dir, "b", {3, 0, 2}, 100);
  std::vector<uint8_t> bad = spp.bytes;
  bad[bad.size() - 1] ^= 1;  // last chunk's CRC fails
  ASSERT_TRUE(WriteFileAtomic(dir + "/bad.lfm", bad).ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/short.lfm", std::vector<uint8_t>(bad.begin(), bad.begin() + 30)).ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/ignored.txt", bad).ok());
  ModelStore store(dir);
  ASSERT_TRUE(store.Reload().ok());
  auto cat = store.snapshot();
  ASSERT_EQ(cat->models.size(), 2u);
  ASSERT_EQ(cat->skipped.size(), 2u);
  EXPECT_NE(cat->skipped[0].find(dir + "/bad.lfm"), std::string::npos);
  EXPECT_NE(cat->skipped[0].find("checksum mismatch"), std::string::npos) << cat->skipped[0];
  EXPECT_NE(cat->skipped[1].find(dir + "/short.lfm"), std::string::npos);
  const Model& b = *cat->models.at("b");
  EXPECT_EQ(b.chunks_per_level, (std::vector<uint32_t>{3, 0, 2}));
  EXPECT_EQ(b.level_begin, (std::vector<uint32_t>{0, 3, 3, 5}));
  EXPECT_EQ(b.entry.kind(), proto::MODEL_KIND_TWO_SPHERE);
  EXPECT_NE(b.priority, nullptr);
  EXPECT_EQ(cat->message.models_size(), 2);
  EXPECT_NE(cat->models.at("a")->fingerprint, b.fingerprint);
  // Reload keeps unchanged models (the same object) and drops removed ones.
  auto a_before = cat->models.at("a");
  ASSERT_EQ(::unlink((dir + "/b.lfm").c_str()), 0);
  ASSERT_TRUE(store.Reload().ok());
  auto cat2 = store.snapshot();
  EXPECT_EQ(cat2->models.size(), 1u);
  EXPECT_EQ(cat2->models.at("a"), a_before);
  // The old snapshot (a session's) still works.
  EXPECT_EQ(cat->models.at("b")->reader.chunks().size(), 5u);
  EXPECT_EQ(ModelStore("/nonexistent/dir").Reload().code(), Status::Code::kIOError);
}

TEST(ModelFingerprint, ChangesWithContent) {
  std::string dir = testing::MakeTempDir("lf-fp-");
  auto m1 = testing::WriteSppModel(dir, "x", 1, 100, 1);
  auto r1 = codec::ModelReader::FromBytes(m1.bytes, "x");
  auto m2 = testing::WriteSppModel(dir, "y", 1, 100, 2);
  auto r2 = codec::ModelReader::FromBytes(m2.bytes, "y");
  ASSERT_TRUE(r1.ok() && r2.ok());
  EXPECT_EQ(ModelFingerprint(*r1), ModelFingerprint(*codec::ModelReader::FromBytes(m1.bytes, "z")));
  EXPECT_NE(ModelFingerprint(*r1), ModelFingerprint(*r2));
}

// The read lease: held from load; a writer's open blocks until the lease is
// broken and no mapped write is in flight; afterwards the model serves the
// checked way (BeginMapped false) and its chunks still read back verified.
TEST(FileLease, WriterWaitsForMappedWritesThenModelServesChecked) {
  std::signal(SIGIO, SIG_IGN);  // the lease break's signal (the server handles it; here BreakLeases is called)
  EnableModelLeases(true);
  std::string dir = testing::MakeTempDir("lf-lease-");
  auto spp = testing::WriteSppModel(dir, "a", 2, 100);
  auto loaded = LoadModel(dir + "/a.lfm", "a");
  EnableModelLeases(false);
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  const Model& m = **loaded;
  ASSERT_NE(m.lease, nullptr);
  if (!m.lease->held()) {
    // A file system without leases (or another owner): served the checked way from the start.
    std::printf("F_SETLEASE refused on %s: the model is served with pread + CRC\n", dir.c_str());
    EXPECT_FALSE(m.lease->BeginMapped());
    return;
  }
  EXPECT_FALSE(m.lease->BreakPending());
  ASSERT_TRUE(m.lease->BeginMapped());  // a write from the map in flight
  std::atomic<bool> opened{false};
  std::thread writer([&] {
    int fd = ::open((dir + "/a.lfm").c_str(), O_WRONLY);  // blocks while the lease holds
    opened = true;
    if (fd >= 0) ::close(fd);
  });
  auto t0 = std::chrono::steady_clock::now();
  while (!m.lease->BreakPending() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(m.lease->BreakPending());
  BreakLeases();  // what SIGIO does in the server
  EXPECT_TRUE(m.lease->broken());
  EXPECT_FALSE(m.lease->BeginMapped()) << "no new write from the map after the break";
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_FALSE(opened.load()) << "the writer got in while a write from the map was in flight";
  m.lease->EndMapped();  // the last mapped write ends: the lease is released
  writer.join();
  EXPECT_TRUE(opened.load());
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  std::string buf;
  EXPECT_TRUE(ReadStoredChunk(m, 0, &buf).ok());
  // Without leases enabled, models take none.
  auto plain = LoadModel(dir + "/a.lfm", "a");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ((*plain)->lease, nullptr);
}

}  // namespace
}  // namespace lf::serve
