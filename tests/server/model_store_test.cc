#include "server/lfserve/model_store.h"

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

}  // namespace
}  // namespace lf::serve
