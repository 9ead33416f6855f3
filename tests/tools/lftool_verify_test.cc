// `lftool model verify` decodes every payload (issue 14, finding 6): a chunk
// of garbage with recomputed checksums used to pass as "ok". Tiny 2SP and SPP
// models built by lfbuild (about a second each); then one chunk of each
// replaced by garbage of the same raw size, written with fresh CRCs.
#include <sys/wait.h>

#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "common/codec/model_file.h"
#include "common/util/file.h"
#include "tests/util/shell.h"

namespace lf::codec {
namespace {

using ToolRun = lf::testing::ShellRun;
constexpr auto Shell = lf::testing::RunShell;

// The file with chunk `victim`'s payload replaced by `garbage` bytes of the
// same raw size, compressed and checksummed as a good chunk would be.
void WriteWithGarbageChunk(const std::string& in, const std::string& out, uint32_t victim) {
  auto r = ModelReader::Open(in);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ModelWriter w(r->kind());
  for (uint32_t i = 0; i < r->chunks().size(); ++i) {
    const ChunkInfo& c = r->chunks()[i];
    auto raw = r->ReadChunk(i);
    ASSERT_TRUE(raw.ok());
    if (i == victim) {
      for (size_t k = 0; k < raw->size(); ++k) (*raw)[k] = static_cast<uint8_t>(k * 131 + 7);
    }
    ASSERT_TRUE(w.AddChunk(c.level, c.key, *raw, 3).ok());
  }
  ASSERT_TRUE(w.Finish(out, r->header_message()).ok());
}

TEST(LftoolVerify, DecodesEveryPayloadOfBothKinds) {
  const std::string dir = ::testing::TempDir();
  const std::string t2 = dir + "/verify_t2.lfm", tp = dir + "/verify_tp.lfm";
  ASSERT_EQ(Shell(std::string(LFBUILD_BIN) + " 2sp --scene torus --max-level 1 --rays-per-pair 1 --codebook 16 --quiet -o " + t2).rc, 0);
  ASSERT_EQ(Shell(std::string(LFBUILD_BIN) + " spp --scene torus --level 1 --resolution 16 --quiet -o " + tp).rc, 0);
  for (const std::string& good : {t2, tp}) {
    ToolRun v = Shell(std::string(LFTOOL_BIN) + " model verify " + good);
    EXPECT_EQ(v.rc, 0) << v.out;
    EXPECT_NE(v.out.find("payloads decoded"), std::string::npos) << v.out;
    const std::string bad = good + ".garbage.lfm";
    WriteWithGarbageChunk(good, bad, 1);
    // The checksums are right: info (checksums only) passes ...
    ToolRun info = Shell(std::string(LFTOOL_BIN) + " model info " + bad);
    EXPECT_EQ(info.rc, 0) << info.out;
    // ... verify does not, and names the chunk.
    ToolRun b = Shell(std::string(LFTOOL_BIN) + " model verify " + bad);
    EXPECT_EQ(b.rc, 1) << b.out;
    EXPECT_NE(b.out.find("chunk 1"), std::string::npos) << b.out;
    EXPECT_EQ(b.out.find(": ok"), std::string::npos) << b.out;
  }
}

}  // namespace
}  // namespace lf::codec
