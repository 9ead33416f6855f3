// Model container: round trips, determinism, and LevelDB-style corruption tests
// (truncation, flipped bytes, oversized fields) asserting the exact error.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <random>

#include "common/codec/model_file.h"
#include "common/util/checksum.h"

namespace lf::codec {
namespace {

std::vector<uint8_t> HeaderBytes(ModelKind kind, const std::string& name = "test") {
  ModelHeader h;
  h.set_kind(ToProtoKind(kind));
  h.set_name(name);
  h.set_max_level(2);
  h.add_nodes_per_level(3);
  h.add_nodes_per_level(5);
  h.set_build_json(R"({"rays":12})");
  std::string s = h.SerializeAsString();
  return {s.begin(), s.end()};
}

std::vector<uint8_t> Smooth(size_t n, int seed) {
  std::vector<uint8_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<uint8_t>((i / 7 + seed) & 0xff);
  return v;
}
std::vector<uint8_t> Noise(size_t n, int seed) {
  std::mt19937 rng(seed);
  std::vector<uint8_t> v(n);
  for (auto& b : v) b = static_cast<uint8_t>(rng());
  return v;
}

struct Built {
  std::vector<uint8_t> file;
  std::vector<std::vector<uint8_t>> raw;
};

Built Build(ModelKind kind = ModelKind::kTwoSphere) {
  ModelWriter w(kind);
  Built b;
  b.raw = {Smooth(5000, 1), Noise(300, 2), {}, Smooth(20000, 3), Noise(17, 4)};
  const uint32_t levels[] = {0, 0, 1, 1, 2};
  for (size_t i = 0; i < b.raw.size(); ++i)
    EXPECT_TRUE(w.AddChunk(levels[i], (uint64_t{i} << 32) | (i + 1), b.raw[i], 3).ok());
  auto bytes = w.FinishToBytes(HeaderBytes(kind));
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  b.file = std::move(bytes).value();
  return b;
}

std::string Err(const std::vector<uint8_t>& bytes) {
  auto r = ModelReader::FromBytes(bytes, "m.lfm");
  if (r.ok()) return "OK";
  return r.status().ToString();
}

uint32_t Get32(const std::vector<uint8_t>& f, size_t at) {
  uint32_t v;
  std::memcpy(&v, &f[at], 4);
  return v;
}
void Put32(std::vector<uint8_t>& f, size_t at, uint32_t v) { std::memcpy(&f[at], &v, 4); }
void Put64(std::vector<uint8_t>& f, size_t at, uint64_t v) { std::memcpy(&f[at], &v, 8); }
// Recomputes the header CRC so a test reaches the check behind it.
void FixHeaderCrc(std::vector<uint8_t>& f) {
  uint32_t hs = Get32(f, kOffHeaderSize);
  uint32_t c = Crc32c(f.data(), kOffHeaderCrc);
  if (kFixedHeaderSize + hs <= f.size()) c = Crc32c(f.data() + kFixedHeaderSize, hs, c);
  Put32(f, kOffHeaderCrc, c);
}
size_t TableOffset(const std::vector<uint8_t>& f) { return kFixedHeaderSize + Get32(f, kOffHeaderSize); }
void FixTableCrc(std::vector<uint8_t>& f) {
  size_t t = TableOffset(f);
  uint32_t n = Get32(f, kOffChunkCount);
  Put32(f, t + n * kChunkEntrySize, Crc32c(f.data() + t, n * kChunkEntrySize));
}

TEST(ModelFile, RoundTripBothKinds) {
  for (ModelKind kind : {ModelKind::kTwoSphere, ModelKind::kSpherePlane}) {
    Built b = Build(kind);
    auto r = ModelReader::FromBytes(b.file, "m.lfm");
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->kind(), kind);
    EXPECT_EQ(r->header().name(), "test");
    EXPECT_EQ(r->header().nodes_per_level_size(), 2);
    ASSERT_EQ(r->chunks().size(), b.raw.size());
    EXPECT_TRUE(r->VerifyAll().ok());
    for (uint32_t i = 0; i < b.raw.size(); ++i) {
      EXPECT_EQ(r->chunks()[i].index, i);
      EXPECT_EQ(r->chunks()[i].key, (uint64_t{i} << 32) | (i + 1));
      auto raw = r->ReadChunk(i);
      ASSERT_TRUE(raw.ok()) << raw.status().ToString();
      EXPECT_EQ(*raw, b.raw[i]);
      auto dec = DecodeChunk(r->chunks()[i], r->stored_chunk(i));
      ASSERT_TRUE(dec.ok());
      EXPECT_EQ(*dec, b.raw[i]);
    }
    EXPECT_EQ(r->chunks()[0].compression, Compression::kZstd);  // smooth compresses
    EXPECT_EQ(r->chunks()[1].compression, Compression::kNone);  // noise does not
    EXPECT_EQ(r->chunks()[2].raw_size, 0u);
  }
}

TEST(ModelFile, DeterministicAndAssembleReproducesFinish) {
  Built a = Build(), b = Build();
  EXPECT_EQ(a.file, b.file);
  auto r = ModelReader::FromBytes(a.file, "m.lfm");
  ASSERT_TRUE(r.ok());
  std::vector<std::span<const uint8_t>> stored;
  std::vector<ChunkInfo> infos = r->chunks();
  for (uint32_t i = 0; i < infos.size(); ++i) {
    stored.push_back(r->stored_chunk(i));
    infos[i].offset = 0;  // offsets are derived
  }
  auto re = AssembleModelFile(r->kind(), r->header_message(), infos, stored);
  ASSERT_TRUE(re.ok()) << re.status().ToString();
  EXPECT_EQ(*re, a.file);
  // A stored chunk that does not match its info is refused.
  std::vector<uint8_t> wrong(stored[1].begin(), stored[1].end());
  wrong[0] ^= 1;
  stored[1] = wrong;
  auto bad = AssembleModelFile(r->kind(), r->header_message(), infos, stored);
  EXPECT_EQ(bad.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("chunk 1: checksum mismatch"), std::string::npos);
}

TEST(ModelFile, WriterMergesStoredChunks) {
  Built a = Build();
  auto r = ModelReader::FromBytes(a.file, "m.lfm");
  ASSERT_TRUE(r.ok());
  ModelWriter w(ModelKind::kTwoSphere);
  for (uint32_t i = 0; i < r->chunks().size(); ++i)
    ASSERT_TRUE(w.AddStoredChunk(r->chunks()[i], r->stored_chunk(i)).ok());
  auto bytes = w.FinishToBytes(r->header_message());
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(*bytes, a.file);
  EXPECT_EQ(w.chunks(), r->chunks());
}

TEST(ModelFile, ZeroChunkModel) {
  ModelWriter w(ModelKind::kSpherePlane);
  auto bytes = w.FinishToBytes(HeaderBytes(ModelKind::kSpherePlane));
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(bytes->size(), kFixedHeaderSize + HeaderBytes(ModelKind::kSpherePlane).size() + 4);
  auto r = ModelReader::FromBytes(*bytes, "z.lfm");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->chunks().empty());
  EXPECT_TRUE(r->VerifyAll().ok());
  EXPECT_EQ(r->ReadChunk(0).status().code(), Status::Code::kInvalidArgument);
}

TEST(ModelFile, WriterRejectsBadInput) {
  ModelWriter w(ModelKind::kTwoSphere);
  std::vector<uint8_t> x(10, 1);
  ASSERT_TRUE(w.AddChunk(2, 0, x).ok());
  Status s = w.AddChunk(1, 0, x);
  EXPECT_EQ(s.ToString(),
            "InvalidArgument: chunk 1: level 1 after level 2 (chunks must be added level by level)");
  EXPECT_EQ(w.AddChunk(kMaxChunkLevel + 1, 0, x).code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(w.AddChunk(3, 0, x, 1000).code(), Status::Code::kInvalidArgument);
  // Header of the wrong kind, or not a header at all.
  auto h = HeaderBytes(ModelKind::kSpherePlane);
  EXPECT_EQ(w.FinishToBytes(h).status().ToString(),
            "InvalidArgument: model header kind 2 differs from the file's kind 1");
  std::vector<uint8_t> junk = {0xff, 0xff, 0xff};
  EXPECT_EQ(w.FinishToBytes(junk).status().code(), Status::Code::kInvalidArgument);
  // Unwritable path: error, nothing left behind.
  Status f = w.Finish("/nonexistent-dir/x.lfm", HeaderBytes(ModelKind::kTwoSphere));
  EXPECT_FALSE(f.ok());
}

TEST(ModelFile, FinishWritesAtomicallyAndOpenMaps) {
  Built a = Build();
  std::string dir = ::testing::TempDir();
  std::string path = dir + "/codec_test_model.lfm";
  ModelWriter w(ModelKind::kTwoSphere);
  auto r0 = ModelReader::FromBytes(a.file, "m");
  ASSERT_TRUE(r0.ok());
  for (uint32_t i = 0; i < r0->chunks().size(); ++i)
    ASSERT_TRUE(w.AddStoredChunk(r0->chunks()[i], r0->stored_chunk(i)).ok());
  ASSERT_TRUE(w.Finish(path, r0->header_message()).ok());
  auto r = ModelReader::Open(path);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(std::vector<uint8_t>(r->file_bytes().begin(), r->file_bytes().end()), a.file);
  EXPECT_EQ(r->name(), path);
  auto moved = std::move(r).value();  // spans survive a move
  EXPECT_TRUE(moved.VerifyAll().ok());
  EXPECT_EQ(*moved.ReadChunk(3), a.raw[3]);
  ::unlink(path.c_str());
}

TEST(ModelFile, MissingFileAndDirectory) {
  auto r = ModelReader::Open("/nonexistent/model.lfm");
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("/nonexistent/model.lfm"), std::string::npos);
  auto d = ModelReader::Open(::testing::TempDir());
  EXPECT_FALSE(d.ok());
}

TEST(ModelFileCorruption, TruncatedEverywhere) {
  Built b = Build();
  for (size_t len = 0; len < kFixedHeaderSize; ++len) {
    std::vector<uint8_t> t(b.file.begin(), b.file.begin() + len);
    EXPECT_EQ(Err(t), "Corruption: m.lfm: file of " + std::to_string(len) +
                          " bytes is shorter than the 64-byte fixed header");
  }
  // Every length past the fixed header: the size check catches it.
  for (size_t len = kFixedHeaderSize; len < b.file.size(); ++len) {
    std::vector<uint8_t> t(b.file.begin(), b.file.begin() + len);
    EXPECT_EQ(Err(t), "Corruption: m.lfm: header says " + std::to_string(b.file.size()) +
                          " bytes but the file has " + std::to_string(len) +
                          " (truncated or extended)")
        << len;
  }
  std::vector<uint8_t> longer = b.file;
  longer.push_back(0);
  EXPECT_NE(Err(longer).find("truncated or extended"), std::string::npos);
}

TEST(ModelFileCorruption, TruncatedWithConsistentSize) {
  // A truncation whose file_size field was rewritten to match is still caught.
  Built b = Build();
  const size_t table = TableOffset(b.file);
  for (size_t len : {kFixedHeaderSize + 1, table - 1, table + 3, table + 41, b.file.size() - 1}) {
    std::vector<uint8_t> t(b.file.begin(), b.file.begin() + len);
    Put64(t, kOffFileSize, len);
    FixHeaderCrc(t);
    std::string e = Err(t);
    EXPECT_EQ(e.rfind("Corruption: m.lfm: ", 0), 0u) << e;
  }
}

TEST(ModelFileCorruption, EveryFixedHeaderByteFlipped) {
  Built b = Build();
  for (size_t i = 0; i < kFixedHeaderSize; ++i) {
    for (uint8_t bit : {0x01, 0x80}) {
      std::vector<uint8_t> f = b.file;
      f[i] ^= bit;
      std::string e = Err(f);
      EXPECT_EQ(e.rfind("Corruption: m.lfm: ", 0), 0u) << "byte " << i << ": " << e;
    }
  }
  std::vector<uint8_t> f = b.file;
  f[0] ^= 1;
  EXPECT_EQ(Err(f), "Corruption: m.lfm: bad magic (not a light-field model file)");
  f = b.file;
  f[kOffVersion] = 2;
  EXPECT_EQ(Err(f), "Corruption: m.lfm: unsupported format version 2 (this build reads 1)");
  f = b.file;
  f[kOffKind] = 7;
  EXPECT_EQ(Err(f), "Corruption: m.lfm: unknown model kind 7");
  f = b.file;
  f[kOffReserved + 2] = 1;
  EXPECT_EQ(Err(f), "Corruption: m.lfm: reserved fixed-header field is not zero");
  f = b.file;
  f[kOffHeaderCrc] ^= 1;
  EXPECT_NE(Err(f).find("header checksum mismatch"), std::string::npos);
  f = b.file;
  f[kFixedHeaderSize + 2] ^= 0x10;  // a model header byte
  EXPECT_NE(Err(f).find("header checksum mismatch"), std::string::npos);
}

TEST(ModelFileCorruption, OversizedCountsRejectedBeforeAllocation) {
  Built b = Build();
  std::vector<uint8_t> f = b.file;
  Put32(f, kOffHeaderSize, 0xffffffffu);
  FixHeaderCrc(f);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: model header size 4294967295 exceeds the limit of 67108864");
  f = b.file;
  Put32(f, kOffChunkCount, 0xffffffffu);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: chunk count 4294967295 exceeds the limit of 16777216");
  f = b.file;
  Put32(f, kOffChunkCount, kMaxChunkCount);  // within the limit but not in the file
  std::string e = Err(f);
  EXPECT_NE(e.find("data offset"), std::string::npos) << e;
  // Consistent data offset but a table far beyond the file.
  Put64(f, kOffDataOffset, kFixedHeaderSize + Get32(f, kOffHeaderSize) +
                               uint64_t{kMaxChunkCount} * kChunkEntrySize + 4);
  EXPECT_NE(Err(f).find("extend past the end of the file"), std::string::npos) << Err(f);
}

TEST(ModelFileCorruption, ChunkTableFields) {
  Built b = Build();
  const size_t t = TableOffset(b.file);
  auto entry = [&](uint32_t i, size_t field) { return t + i * kChunkEntrySize + field; };
  std::vector<uint8_t> f = b.file;
  f[entry(2, kEntLevel)] ^= 1;
  EXPECT_NE(Err(f).find("chunk table checksum mismatch"), std::string::npos);
  // With the table CRC fixed, each field's own check is reached.
  f = b.file;
  Put32(f, entry(3, kEntStoredSize), 0xfffffff0u);
  FixTableCrc(f);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: chunk 3: stored size 4294967280 exceeds the limit of 1073741824");
  f = b.file;
  Put32(f, entry(1, kEntRawSize), 0xfffffff0u);
  FixTableCrc(f);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: chunk 1: raw size 4294967280 exceeds the limit of 1073741824");
  f = b.file;
  Put64(f, entry(4, kEntOffset), 1u << 30);
  FixTableCrc(f);
  EXPECT_NE(Err(f).find("chunk 4: offset 1073741824 != "), std::string::npos) << Err(f);
  f = b.file;
  Put32(f, entry(4, kEntStoredSize), 1000);  // points outside the file
  Put32(f, entry(4, kEntRawSize), 1000);
  FixTableCrc(f);
  EXPECT_NE(Err(f).find("chunk 4: 1000 bytes at offset"), std::string::npos) << Err(f);
  f = b.file;
  f[entry(0, kEntCompression)] = 9;
  FixTableCrc(f);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: chunk 0: unknown compression 9");
  f = b.file;
  f[entry(2, kEntReserved + 3)] = 1;
  FixTableCrc(f);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: chunk 2: reserved table bytes are not zero");
  f = b.file;
  Put32(f, entry(4, kEntLevel), 0);  // level decreases
  FixTableCrc(f);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: chunk 4: level 0 after level 1");
  f = b.file;
  Put32(f, entry(1, kEntRawSize), 5);  // uncompressed chunk with raw != stored
  FixTableCrc(f);
  EXPECT_EQ(Err(f), "Corruption: m.lfm: chunk 1: uncompressed chunk with raw size 5 != stored size 300");
}

TEST(ModelFileCorruption, ChunkBytesFlippedNameTheChunk) {
  Built b = Build();
  auto r0 = ModelReader::FromBytes(b.file, "m.lfm");
  ASSERT_TRUE(r0.ok());
  const auto chunks = r0->chunks();
  for (const ChunkInfo& c : chunks) {
    for (uint32_t k = 0; k < c.stored_size; k += std::max<uint32_t>(1, c.stored_size / 13)) {
      std::vector<uint8_t> f = b.file;
      f[c.offset + k] ^= 0x20;
      auto r = ModelReader::FromBytes(f, "m.lfm");
      ASSERT_TRUE(r.ok());  // chunk CRCs are checked on verify/read
      std::string want = "Corruption: m.lfm: chunk " + std::to_string(c.index) + ": checksum mismatch";
      EXPECT_EQ(r->VerifyChunk(c.index).ToString().rfind(want, 0), 0u);
      EXPECT_EQ(r->VerifyAll().ToString().rfind(want, 0), 0u);
      EXPECT_EQ(r->ReadChunk(c.index).status().ToString().rfind(want, 0), 0u);
      for (const ChunkInfo& o : chunks)
        if (o.index != c.index) { EXPECT_TRUE(r->VerifyChunk(o.index).ok()); }
    }
  }
}

TEST(DecodeChunk, WireChecks) {
  Built b = Build();
  auto r = ModelReader::FromBytes(b.file, "m.lfm");
  ASSERT_TRUE(r.ok());
  ChunkInfo c = r->chunks()[3];
  ASSERT_EQ(c.compression, Compression::kZstd);
  std::vector<uint8_t> s(r->stored_chunk(3).begin(), r->stored_chunk(3).end());
  EXPECT_TRUE(DecodeChunk(c, s).ok());
  EXPECT_EQ(DecodeChunk(c, s, c.raw_size - 1).status().ToString(),
            "Corruption: chunk 3: raw size 20000 exceeds the limit of 19999");
  std::vector<uint8_t> shorter(s.begin(), s.end() - 1);
  EXPECT_EQ(DecodeChunk(c, shorter).status().ToString(),
            "Corruption: chunk 3: " + std::to_string(s.size() - 1) +
                " stored bytes, the chunk table says " + std::to_string(s.size()));
  // A valid CRC over a lying raw_size: the frame's content size disagrees.
  ChunkInfo lie = c;
  lie.raw_size = 19000;
  EXPECT_EQ(DecodeChunk(lie, s).status().ToString(),
            "Corruption: chunk 3: zstd frame holds 20000 bytes, the chunk table says 19000");
  // Garbage with a matching CRC.
  std::vector<uint8_t> junk(50, 0x55);
  ChunkInfo j = c;
  j.stored_size = 50;
  j.crc32c = Crc32c(junk);
  EXPECT_EQ(DecodeChunk(j, junk).status().ToString(), "Corruption: chunk 3: not a zstd frame");
  // Corrupted frame body with a matching CRC.
  std::vector<uint8_t> body = s;
  for (size_t k = 12; k < body.size(); k += 3) body[k] ^= 0x5a;
  ChunkInfo bb = c;
  bb.crc32c = Crc32c(body);
  auto d = DecodeChunk(bb, body);
  EXPECT_FALSE(d.ok());
  EXPECT_EQ(d.status().code(), Status::Code::kCorruption);
}

}  // namespace
}  // namespace lf::codec
