// lfbuild --shard I/N and lfbuild merge (docs/sharding.md): the merged file is
// byte for byte the one-process build (2SP and SPP, small built-in scenes, a
// second or so each), and merge refuses parts that do not belong together,
// naming the problem, with a non-zero exit and no output file.
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/util/file.h"
#include "tests/util/shell.h"

namespace {

using ToolRun = lf::testing::ShellRun;
constexpr auto Shell = lf::testing::RunShell;

std::vector<uint8_t> Bytes(const std::string& path) {
  auto b = lf::ReadFileBytes(path);
  EXPECT_TRUE(b.ok()) << path << ": " << b.status().ToString();
  return b.ok() ? *b : std::vector<uint8_t>{};
}

class ShardTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/lfbuild_shard." + std::to_string(::getpid()) + "." +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string P(const std::string& f) const { return dir_ + "/" + f; }

  // Builds `flags` in `n` shards (parts d/<tag>.I.lfp) and returns the part paths.
  std::vector<std::string> Shards(const std::string& cmd, const std::string& flags, int n, const std::string& tag) {
    std::vector<std::string> parts;
    for (int i = 0; i < n; ++i) {
      std::string part = P(tag + "." + std::to_string(i) + ".lfp");
      ToolRun r = Shell(std::string(LFBUILD_BIN) + " " + cmd + " " + flags + " --quiet --shard " + std::to_string(i) +
                        "/" + std::to_string(n) + " -o " + part);
      EXPECT_EQ(r.rc, 0) << r.out;
      parts.push_back(part);
    }
    return parts;
  }
  ToolRun Merge(const std::vector<std::string>& parts, const std::string& out, const std::string& extra = "") {
    std::string cmd = std::string(LFBUILD_BIN) + " merge --quiet " + extra;
    for (const auto& p : parts) cmd += " " + p;
    return Shell(cmd + " -o " + out);
  }
  // One-process build and n-shard merge of the same flags, to the same -o
  // (the 2SP header records the output's path and name).
  void ExpectSameBytes(const std::string& cmd, const std::string& flags, int n, const std::string& merge_extra = "") {
    const std::string out = P("m.lfm");
    ToolRun one = Shell(std::string(LFBUILD_BIN) + " " + cmd + " " + flags + " --quiet -o " + out);
    ASSERT_EQ(one.rc, 0) << one.out;
    std::vector<uint8_t> a = Bytes(out);
    std::filesystem::remove(out);
    std::vector<std::string> parts = Shards(cmd, flags, n, cmd + "n" + std::to_string(n));
    // The order on the command line does not matter.
    std::reverse(parts.begin(), parts.end());
    ToolRun m = Merge(parts, out, merge_extra);
    ASSERT_EQ(m.rc, 0) << m.out;
    std::vector<uint8_t> b = Bytes(out);
    ASSERT_FALSE(a.empty());
    EXPECT_EQ(a.size(), b.size());
    EXPECT_TRUE(a == b) << cmd << " " << flags << ": " << n << " shards merged differ from one build";
  }
  std::string dir_;
};

const char k2sp[] = "--scene spheres --max-level 1 --codebook 64 --threads 2";
const char kSpp[] = "--scene spheres --level 1 --resolution 24";
// The rate target codes children against their decoded parents (and their
// parents' WebP quality): the subtree's whole history must be in one shard.
const char kSppRate[] = "--scene torus --level 2 --resolution 20 --target-psnr 35";

TEST_F(ShardTest, TwoSphereThreeShardsMergeToTheSameBytes) { ExpectSameBytes("2sp", k2sp, 3, "--threads 2"); }
TEST_F(ShardTest, TwoSphereOneShard) { ExpectSameBytes("2sp", k2sp, 1, "--threads 2"); }
TEST_F(ShardTest, SppThreeShardsMergeToTheSameBytes) { ExpectSameBytes("spp", kSpp, 3); }
TEST_F(ShardTest, SppRateTargetThreeShards) { ExpectSameBytes("spp", kSppRate, 3); }
TEST_F(ShardTest, SppOneShard) { ExpectSameBytes("spp", kSpp, 1); }
// More shards than the 20 root pencils: some parts are empty, still merged.
TEST_F(ShardTest, SppMoreShardsThanRoots) { ExpectSameBytes("spp", "--scene cube --level 1 --resolution 16", 23); }

TEST_F(ShardTest, MergeRefusesPartsThatDoNotBelongTogether) {
  std::vector<std::string> a = Shards("spp", kSpp, 3, "a");
  const std::string out = P("out.lfm");
  auto expect_refused = [&](const std::vector<std::string>& parts, const std::string& what) {
    ToolRun r = Merge(parts, out);
    EXPECT_NE(r.rc, 0) << r.out;
    EXPECT_NE(r.out.find(what), std::string::npos) << "want '" << what << "' in: " << r.out;
    EXPECT_FALSE(std::filesystem::exists(out)) << "merge wrote " << out << " despite: " << r.out;
  };
  expect_refused({a[0], a[2]}, "shards missing (shard 1)");
  expect_refused({a[0], a[1], a[1], a[2]}, "shard 1/3 is given twice");
  std::vector<std::string> other = Shards("spp", "--scene spheres --level 1 --resolution 20", 3, "b");
  expect_refused({a[0], other[1], a[2]}, "different flags");
  std::vector<std::string> four = Shards("spp", kSpp, 4, "c");
  expect_refused({a[0], four[1], a[2]}, "different shard counts (3, 4)");
  std::vector<std::string> tsp = Shards("2sp", "--scene cube --max-level 0 --codebook 0", 3, "d");
  expect_refused({a[0], tsp[1], a[2]}, "different commands");
  // The same flags, but the mesh file changed between shards.
  const std::string obj = P("tri.obj");
  {
    std::ofstream f(obj);
    f << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n";
  }
  std::vector<std::string> m1 = Shards("spp", "--scene " + obj + " --level 0 --resolution 8", 2, "e");
  {
    std::ofstream f(obj);
    f << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 2\nf 1 2 3\nf 1 3 4\n";
  }
  std::vector<std::string> m2 = Shards("spp", "--scene " + obj + " --level 0 --resolution 8", 2, "f");
  expect_refused({m1[0], m2[1]}, "different scenes (fingerprints");
  // Not a part: a model file, and a truncated part.
  ToolRun one = Shell(std::string(LFBUILD_BIN) + " spp " + kSpp + " --quiet -o " + P("model.lfm"));
  ASSERT_EQ(one.rc, 0) << one.out;
  expect_refused({P("model.lfm")}, "not an lfbuild part");
  std::vector<uint8_t> b = Bytes(a[1]);
  b.resize(b.size() / 2);
  ASSERT_TRUE(lf::WriteFileAtomic(P("half.lfp"), b).ok());
  expect_refused({a[0], P("half.lfp"), a[2]}, "half.lfp");
  // And the parts that do belong together still merge.
  ToolRun ok = Merge(a, out);
  EXPECT_EQ(ok.rc, 0) << ok.out;
}

TEST_F(ShardTest, BadShardFlags) {
  for (const char* bad : {"3/3", "1", "a/b", "0/0", "-1/2", "1/2/3"}) {
    ToolRun r = Shell(std::string(LFBUILD_BIN) + " spp " + kSpp + " --shard " + bad + " -o " + P("x.lfp"));
    EXPECT_NE(r.rc, 0) << bad;
    EXPECT_NE(r.out.find("--shard"), std::string::npos) << r.out;
  }
  ToolRun a = Shell(std::string(LFBUILD_BIN) + " spp --scene cube --adaptive --level 2 --shard 0/2 -o " + P("x.lfp"));
  EXPECT_NE(a.rc, 0);
  EXPECT_NE(a.out.find("--adaptive"), std::string::npos) << a.out;
  EXPECT_FALSE(std::filesystem::exists(P("x.lfp")));
}

TEST_F(ShardTest, HelpDocumentsShardsAndMerge) {
  ToolRun top = Shell(std::string(LFBUILD_BIN) + " --help");
  EXPECT_NE(top.out.find("merge"), std::string::npos) << top.out;
  for (const char* cmd : {"2sp", "spp"}) {
    ToolRun r = Shell(std::string(LFBUILD_BIN) + " " + cmd + " --help");
    EXPECT_EQ(r.rc, 0);
    EXPECT_NE(r.out.find("--shard"), std::string::npos) << r.out;
  }
  ToolRun m = Shell(std::string(LFBUILD_BIN) + " merge --help");
  EXPECT_EQ(m.rc, 0);
  EXPECT_NE(m.out.find("byte for byte"), std::string::npos) << m.out;
}

}  // namespace
