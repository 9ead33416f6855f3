// `lftool model info/verify` on a good and a damaged file (runs the binary).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "common/codec/model_file.h"
#include "common/codec/vq.h"
#include "common/util/file.h"
#include "tests/util/shell.h"

namespace lf::codec {
namespace {

using ToolRun = lf::testing::ShellRun;
ToolRun Lftool(const std::string& args) { return lf::testing::RunShell(std::string(LFTOOL_PATH) + " " + args); }

std::string MakeModel(const std::string& path) {
  ModelHeader h;
  h.set_kind(ToProtoKind(ModelKind::kTwoSphere));
  h.set_name("demo");
  h.set_max_level(1);
  h.add_nodes_per_level(400);
  h.add_nodes_per_level(1600);
  h.set_build_json(R"({"rays_traced": 1234})");
  std::vector<float> v(48 * 64);
  for (size_t i = 0; i < v.size(); ++i) v[i] = static_cast<float>((i * 37) % 101) / 100.f;
  VqOptions o;
  o.codebook_size = 16;
  auto cb = TrainVq(v, 48, o);
  EXPECT_TRUE(cb.ok());
  cb->ToProto(h.add_codebooks(), true, false, "blocks");
  std::string hs = h.SerializeAsString();
  ModelWriter w(ModelKind::kTwoSphere);
  for (uint32_t i = 0; i < 4; ++i) {
    std::vector<uint8_t> raw(3000 + i, static_cast<uint8_t>(i));
    EXPECT_TRUE(w.AddChunk(i / 2, i, raw, 3).ok());
  }
  EXPECT_TRUE(w.Finish(path, std::span(reinterpret_cast<const uint8_t*>(hs.data()), hs.size())).ok());
  return path;
}

TEST(LftoolModel, InfoAndVerify) {
  std::string path = MakeModel(::testing::TempDir() + "/lftool_model_good.lfm");
  ToolRun info = Lftool("model info " + path + " --json --chunks");
  ASSERT_EQ(info.rc, 0) << info.out;
  auto j = nlohmann::json::parse(info.out);
  EXPECT_EQ(j["kind"], "2sp");
  EXPECT_EQ(j["chunk_count"], 4);
  EXPECT_EQ(j["levels"].size(), 2u);
  EXPECT_EQ(j["levels"][1]["chunks"], 2);
  EXPECT_EQ(j["build"]["rays_traced"], 1234);
  EXPECT_EQ(j["codebooks"][0]["count"], 16);
  EXPECT_EQ(j["checksums_verified"], true);
  EXPECT_EQ(j["chunks"].size(), 4u);
  ToolRun text = Lftool("model info " + path);
  EXPECT_EQ(text.rc, 0);
  EXPECT_NE(text.out.find("checksums   ok"), std::string::npos) << text.out;
  // This file is no real 2SP model (no params, payloads of one byte value,
  // checksums right): verify decodes it and says so
  // (tests/tools/lftool_verify_test.cc has real models of both kinds).
  ToolRun v = Lftool("model verify " + path);
  EXPECT_EQ(v.rc, 1) << v.out;
  EXPECT_NE(v.out.find("2SP params: unsupported payload format version 0"), std::string::npos) << v.out;
  ::unlink(path.c_str());
}

TEST(LftoolModel, VerifyNamesTheDamagedChunk) {
  std::string path = MakeModel(::testing::TempDir() + "/lftool_model_bad.lfm");
  auto bytes = ReadFileBytes(path);
  ASSERT_TRUE(bytes.ok());
  auto r = ModelReader::FromBytes(*bytes, path);
  ASSERT_TRUE(r.ok());
  (*bytes)[r->chunks()[2].offset + 1] ^= 0xff;
  ASSERT_TRUE(WriteFileAtomic(path, *bytes).ok());
  ToolRun v = Lftool("model verify " + path);
  EXPECT_EQ(v.rc, 1);
  EXPECT_NE(v.out.find(path + ": chunk 2: checksum mismatch"), std::string::npos) << v.out;
  ToolRun info = Lftool("model info " + path + " --json");
  EXPECT_EQ(info.rc, 1);
  EXPECT_NE(info.out.find("chunk 2: checksum mismatch"), std::string::npos) << info.out;
  // Truncated: refused at open.
  bytes->resize(bytes->size() - 10);
  ASSERT_TRUE(WriteFileAtomic(path, *bytes).ok());
  ToolRun t = Lftool("model verify " + path);
  EXPECT_EQ(t.rc, 1);
  EXPECT_NE(t.out.find("truncated or extended"), std::string::npos) << t.out;
  ::unlink(path.c_str());
  ToolRun missing = Lftool("model verify " + path);
  EXPECT_EQ(missing.rc, 1);
  EXPECT_NE(missing.out.find(path), std::string::npos);
  EXPECT_EQ(Lftool("model frobnicate").rc, 2);
  EXPECT_EQ(Lftool("model info").rc, 2);
}

}  // namespace
}  // namespace lf::codec
