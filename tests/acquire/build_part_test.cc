// The build part format (common/acquire/build_part.h): round trips, and the
// decoder's answers to truncated, oversized and corrupted parts (every one a
// Corruption naming the part), structurally wrong chunks behind good
// checksums, and the checks that parts belong together.
#include "common/acquire/build_part.h"

#include <gtest/gtest.h>

#include "common/codec/model_file.h"
#include "tests/acquire/build_part_samples.h"

namespace lf {
namespace {

using testing::SampleSppPart;
using testing::SampleTwoSpherePart;

std::vector<uint8_t> Encode(const BuildPart& p) {
  auto b = EncodeBuildPart(p);
  EXPECT_TRUE(b.ok()) << b.status().ToString();
  return b.ok() ? *b : std::vector<uint8_t>{};
}

void ExpectSameInfo(const BuildPartInfo& a, const BuildPartInfo& b) {
  EXPECT_EQ(a.command, b.command);
  EXPECT_EQ(a.args, b.args);
  EXPECT_EQ(a.scene, b.scene);
  EXPECT_EQ(a.scene_fingerprint, b.scene_fingerprint);
  EXPECT_EQ(a.shard, b.shard);
  EXPECT_EQ(a.shards, b.shards);
  EXPECT_EQ(a.first, b.first);
  EXPECT_EQ(a.end, b.end);
  EXPECT_EQ(a.max_level, b.max_level);
  EXPECT_EQ(a.transform.center, b.transform.center);  // exact doubles
  EXPECT_EQ(a.transform.scale, b.transform.scale);
  EXPECT_EQ(a.background, b.background);  // exact floats
  EXPECT_EQ(a.bound_spheres, b.bound_spheres);
  EXPECT_EQ(a.triangles, b.triangles);
}

TEST(BuildPart, TwoSphereRoundTrip) {
  BuildPart p = SampleTwoSpherePart();
  auto d = DecodeBuildPart(Encode(p), "a.lfp");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ExpectSameInfo(p.info, d->info);
  ASSERT_EQ(d->trees.size(), 1u);
  EXPECT_EQ(d->trees[0].rgb, p.trees[0].rgb);
  EXPECT_EQ(d->trees[0].child, p.trees[0].child);
  EXPECT_EQ(d->trees[0].rays, 64u);
  EXPECT_EQ(d->trees[0].evaluated, 1u);
  EXPECT_EQ(d->trees[0].culled, 2u);
}

TEST(BuildPart, SppRoundTrip) {
  BuildPart p = SampleSppPart();
  auto d = DecodeBuildPart(Encode(p), "a.lfp");
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ExpectSameInfo(p.info, d->info);
  ASSERT_EQ(d->owners.size(), p.owners.size());
  for (size_t k = 0; k < p.owners.size(); ++k) {
    const auto &a = p.owners[k], &b = d->owners[k];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.depth_rms, b.depth_rms);
    EXPECT_EQ(a.parallax_err2, b.parallax_err2);
    EXPECT_EQ(a.payload, b.payload);
    EXPECT_EQ(a.stats.raw, b.stats.raw);
    EXPECT_EQ(a.stats.chunk, b.stats.chunk);
    EXPECT_EQ(a.stats.coding_layers, b.stats.coding_layers);
    EXPECT_EQ(a.stats.depth_error_layers, b.stats.depth_error_layers);
    EXPECT_EQ(a.stats.depth_max_error, b.stats.depth_max_error);
  }
}

TEST(BuildPart, TruncatedOversizedAndCorruptedAreRefused) {
  for (const BuildPart& p : {SampleTwoSpherePart(), SampleSppPart()}) {
    const std::vector<uint8_t> good = Encode(p);
    for (size_t n = 0; n < good.size(); ++n) {
      auto d = DecodeBuildPart(std::vector<uint8_t>(good.begin(), good.begin() + n), "t.lfp");
      ASSERT_FALSE(d.ok()) << "prefix of " << n << " bytes accepted";
      EXPECT_EQ(d.status().code(), Status::Code::kCorruption) << d.status().ToString();
      EXPECT_NE(d.status().message().find("t.lfp"), std::string::npos) << d.status().ToString();
    }
    for (size_t extra : {1, 8, 4096}) {
      std::vector<uint8_t> big = good;
      big.resize(big.size() + extra, 0x5a);
      auto d = DecodeBuildPart(big, "o.lfp");
      EXPECT_FALSE(d.ok()) << extra << " bytes appended accepted";
    }
    for (size_t i = 0; i < good.size(); ++i) {
      std::vector<uint8_t> bad = good;
      bad[i] ^= 0x41;
      auto d = DecodeBuildPart(bad, "c.lfp");
      ASSERT_FALSE(d.ok()) << "byte " << i << " flipped accepted";
      EXPECT_NE(d.status().message().find("c.lfp"), std::string::npos) << d.status().ToString();
    }
  }
}

// A part whose chunk `victim` is replaced by `payload`, with good checksums.
// (Empty `payload`: the chunk's own; key >= 0: the chunk's key replaced.)
std::vector<uint8_t> WithChunk(const BuildPart& p, uint32_t victim, const std::vector<uint8_t>& payload,
                               int64_t key = -1) {
  std::vector<uint8_t> good = Encode(p);
  auto r = codec::ModelReader::FromBytes(std::vector<uint8_t>(good.begin() + 8, good.end()), "x");
  EXPECT_TRUE(r.ok());
  codec::ModelWriter w(r->kind());
  for (uint32_t i = 0; i < r->chunks().size(); ++i) {
    auto raw = r->ReadChunk(i);
    const bool v = i == victim;
    uint64_t k = v && key >= 0 ? static_cast<uint64_t>(key) : r->chunks()[i].key;
    EXPECT_TRUE(w.AddChunk(r->chunks()[i].level, k, v && !payload.empty() ? payload : *raw).ok());
  }
  auto f = w.FinishToBytes(r->header_message());
  std::vector<uint8_t> out(kBuildPartMagic, kBuildPartMagic + 8);
  out.insert(out.end(), f->begin(), f->end());
  return out;
}

TEST(BuildPart, StructurallyWrongChunksBehindGoodChecksums) {
  BuildPart p = SampleTwoSpherePart();
  auto expect = [](const std::vector<uint8_t>& bytes, const std::string& what) {
    auto d = DecodeBuildPart(bytes, "s.lfp");
    ASSERT_FALSE(d.ok());
    EXPECT_NE(d.status().message().find(what), std::string::npos) << d.status().ToString();
  };
  BuildPart q = p;
  q.trees[0].child[0][0] = 16;  // the first refined node's children must start at 0
  expect(Encode(q), "bad first child");
  q = p;
  q.trees[0].rgb[1].pop_back();
  q.trees[0].child[1].pop_back();
  expect(Encode(q), "level 1 has 15 nodes");
  q = p;
  q.trees[0].child[1][3] = 0;  // refined at the last level
  expect(Encode(q), "bad first child");
  q = p;
  q.trees[0].rgb.pop_back();
  q.trees[0].child.pop_back();
  expect(Encode(q), "1 tree levels");
  expect(WithChunk(p, 0, {1, 2, 3}), "truncated tree header");
  BuildPart s = SampleSppPart();
  expect(WithChunk(s, 1, std::vector<uint8_t>(100, 0)), "shorter than the 264-byte record");
  std::vector<uint8_t> nan_rec(300, 0xff);  // every f64 a NaN
  expect(WithChunk(s, 2, nan_rec), "not finite");
  BuildPart out_of_face = s;
  out_of_face.owners[1].id = geometry::PatchId::FromFace(4).Child(1).id();
  expect(Encode(out_of_face), "not a pencil of this part's root faces");
  BuildPart unordered = s;
  std::swap(unordered.owners[1], unordered.owners[2]);
  expect(Encode(unordered), "out of (level, index) order");
  BuildPart bad_range = p;
  bad_range.info.shard = 8;  // metadata: pairs [8, 9); chunk key: 7
  std::tie(bad_range.info.first, bad_range.info.end) = ShardRange(8, 3600, 3600);
  expect(WithChunk(bad_range, 0, {}, 7), "is not pair 8");
  bad_range = p;
  bad_range.info.end = 9;
  bad_range.trees.push_back(p.trees[0]);
  expect(Encode(bad_range), "is not shard 7 of 3600");
}

TEST(BuildPart, ShardRangesCoverEveryRootOnce) {
  for (uint32_t roots : {20u, 3600u})
    for (uint32_t n : {1u, 2u, 3u, 7u, 19u, 20u, 21u, 3600u, 3601u, 10000u}) {
      uint32_t next = 0;
      for (uint32_t i = 0; i < n; ++i) {
        auto [a, b] = ShardRange(i, n, roots);
        EXPECT_EQ(a, next);
        EXPECT_LE(a, b);
        EXPECT_LE(b - a, roots / n + 1);
        next = b;
      }
      EXPECT_EQ(next, roots) << roots << " roots in " << n;
    }
}

TEST(BuildPart, PartsBelongTogether) {
  auto part = [](uint32_t shard, uint32_t shards) {
    BuildPart p;
    p.info = testing::SampleInfo("spp", shard, shards);
    return p;
  };
  std::vector<std::string> names = {"p0", "p1", "p2"};
  EXPECT_TRUE(CheckPartsBelongTogether({part(0, 3), part(2, 3), part(1, 3)}, names).ok());
  auto refused = [&](std::vector<BuildPart> parts, const std::string& what) {
    std::vector<std::string> nm(names.begin(), names.begin() + parts.size());
    while (nm.size() < parts.size()) nm.push_back("p" + std::to_string(nm.size()));
    Status s = CheckPartsBelongTogether(parts, nm);
    ASSERT_FALSE(s.ok()) << what;
    EXPECT_NE(s.message().find(what), std::string::npos) << s.ToString();
  };
  refused({}, "no parts");
  refused({part(0, 3), part(1, 3)}, "1 of 3 shards missing (shard 2)");
  refused({part(0, 3), part(1, 3), part(1, 3)}, "shard 1/3 is given twice (p1, p2)");
  refused({part(0, 3), part(1, 2)}, "different shard counts (3, 2)");
  BuildPart f = part(1, 3);
  f.info.scene_fingerprint = "fedcba9876543210";
  refused({part(0, 3), f, part(2, 3)}, "p0 and p1 are of different scenes");
  BuildPart a = part(2, 3);
  a.info.args.push_back("--no-warp");
  refused({part(0, 3), part(1, 3), a}, "p0 and p2 were built with different flags");
  BuildPart c = part(1, 3);
  c.info.command = "2sp";
  refused({part(0, 3), c, part(2, 3)}, "different commands (spp, 2sp)");
}

}  // namespace
}  // namespace lf
