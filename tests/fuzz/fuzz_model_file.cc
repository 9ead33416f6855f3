// Fuzz target: common/codec/model_file.h ModelReader::FromBytes (a model file
// from disk or from a peer), then every chunk read, then the whole model
// decoded by its kind's decoder (2SP DecodeTwoSphere, SPP SppModel::FromReader).
// Input: [u8 mode][file bytes]. Mode bit 0 set: the sizes, offsets and
// checksums the mutations broke are recomputed first (so the fuzzer reaches
// the header, table and chunk contents behind the CRCs).
// Invariants of an accepted file: those model_file.h promises (index i, levels
// ascending, contiguous chunks in the file, sizes within model_format.h's
// limits); ReadChunk output has raw_size bytes.
#include <cstring>

#include "common/codec/model_file.h"
#include "common/model/spp_model.h"
#include "common/model/two_sphere.h"
#include "common/util/checksum.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

using namespace lf::codec;

uint32_t Get32(const uint8_t* p) { uint32_t v; std::memcpy(&v, p, 4); return v; }
void Put32(uint8_t* p, uint32_t v) { std::memcpy(p, &v, 4); }
void Put64(uint8_t* p, uint64_t v) { std::memcpy(p, &v, 8); }

void FixUp(std::vector<uint8_t>& b) {
  if (b.size() < kFixedHeaderSize) return;
  uint8_t* f = b.data();
  const uint64_t size = b.size();
  Put64(f + kOffFileSize, size);
  const uint32_t hs = Get32(f + kOffHeaderSize);
  const uint32_t n = Get32(f + kOffChunkCount);
  const uint64_t data_offset = kFixedHeaderSize + uint64_t{hs} + uint64_t{n} * kChunkEntrySize + kTableCrcSize;
  if (data_offset > size) return;
  Put64(f + kOffDataOffset, data_offset);
  Put64(f + kOffStoredTotal, size - data_offset);
  uint32_t hcrc = lf::Crc32c(f, kOffHeaderCrc);
  hcrc = lf::Crc32c(f + kFixedHeaderSize, hs, hcrc);
  Put32(f + kOffHeaderCrc, hcrc);
  uint8_t* table = f + kFixedHeaderSize + hs;
  uint64_t offset = data_offset;
  for (uint32_t i = 0; i < n; ++i) {
    uint8_t* e = table + uint64_t{i} * kChunkEntrySize;
    Put64(e + kEntOffset, offset);
    uint32_t stored = Get32(e + kEntStoredSize);
    if (i + 1 == n && offset <= size) stored = static_cast<uint32_t>(std::min<uint64_t>(size - offset, UINT32_MAX));
    Put32(e + kEntStoredSize, stored);
    if (offset <= size && stored <= size - offset) Put32(e + kEntCrc, lf::Crc32c(f + offset, stored));
    offset += stored;
  }
  Put32(table + uint64_t{n} * kChunkEntrySize, lf::Crc32c(table, uint64_t{n} * kChunkEntrySize));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const uint8_t mode = data[0];
  std::vector<uint8_t> bytes(data + 1, data + size);
  if (mode & 1) FixUp(bytes);
  const size_t file_size = bytes.size();
  lf::StatusOr<ModelReader> r = ModelReader::FromBytes(std::move(bytes), "fuzz.lfm");
  if (!r.ok()) {
    LF_FUZZ_CHECK(r.status().message().find("fuzz.lfm") != std::string::npos);
    return 0;
  }
  const auto& chunks = r->chunks();
  LF_FUZZ_CHECK(chunks.size() <= kMaxChunkCount);
  LF_FUZZ_CHECK(r->header_message().size() <= kMaxHeaderSize);
  LF_FUZZ_CHECK(static_cast<uint32_t>(r->header().kind()) == static_cast<uint32_t>(r->kind()));
  uint64_t offset = kFixedHeaderSize + r->header_message().size() + chunks.size() * kChunkEntrySize + kTableCrcSize;
  for (size_t i = 0; i < chunks.size(); ++i) {
    const ChunkInfo& c = chunks[i];
    LF_FUZZ_CHECK(c.index == i);
    LF_FUZZ_CHECK(c.offset == offset);
    LF_FUZZ_CHECK(c.level <= kMaxChunkLevel);
    LF_FUZZ_CHECK(c.raw_size <= kMaxChunkRawSize && c.stored_size <= kMaxChunkStoredSize);
    LF_FUZZ_CHECK(i == 0 || c.level >= chunks[i - 1].level);
    LF_FUZZ_CHECK(r->stored_chunk(c.index).size() == c.stored_size);
    offset += c.stored_size;
  }
  LF_FUZZ_CHECK(offset == file_size);
  bool all = true;
  for (size_t i = 0; i < chunks.size() && i < 64; ++i) {
    if (chunks[i].raw_size > (16u << 20)) {  // the fuzzer's memory, not a decoder limit
      all = false;
      continue;
    }
    auto raw = r->ReadChunk(static_cast<uint32_t>(i));
    if (raw.ok()) {
      LF_FUZZ_CHECK(raw->size() == chunks[i].raw_size);
      LF_FUZZ_CHECK(r->VerifyChunk(static_cast<uint32_t>(i)).ok());
    } else {
      all = false;
    }
  }
  if (!all || chunks.size() > 64) return 0;
  LF_FUZZ_CHECK(r->VerifyAll().ok());
  if (r->kind() == ModelKind::kTwoSphere) {
    auto m = lf::model::DecodeTwoSphere(*r);
    if (m.ok()) LF_FUZZ_CHECK(m->levels_held() <= m->max_level() + 1);
  } else {
    auto m = lf::model::SppModel::FromReader(*r);
    if (m.ok()) LF_FUZZ_CHECK(m->pencil_count() <= chunks.size());
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  for (const Bytes* f : AllModelFiles())
    for (uint8_t mode : {0, 1}) {
      Bytes b;
      PutU8(&b, mode);
      PutBytes(&b, *f);
      seeds.push_back(b);
    }
  return seeds;
}
