// Fuzz target: common/model/two_sphere.h DecodeTwoSphereChunks, the 2SP chunk
// decoder and partial (progressive) model builder, fed a streaming client's
// holdings: a model header and any set of decoded chunk payloads.
// Input: [u8 header choice][header blob if chosen]{[u32 index][u32 level]
// [u64 key][payload blob]}... Choice 0/1: the seed files' headers (no VQ /
// VQ, chunk coding 3), else the header comes from the input.
// Invariants of a decoded model: levels within params; every level's pair
// ranges cover its nodes in order; child indices point at 16 nodes of the next
// level (or kLeaf / kAbsent); Lookup answers for any pair of patches.
#include <algorithm>

#include "common/codec/model_file.h"
#include "common/model/two_sphere.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

using namespace lf::model;

void CheckModel(const TwoSphereModel& m) {
  LF_FUZZ_CHECK(m.levels_held() <= m.max_level() + 1 && m.max_level() <= kMaxTwoSphereLevel);
  for (int l = 0; l < m.levels_held(); ++l) {
    const auto& L = m.levels[l];
    LF_FUZZ_CHECK(L.pair_start.size() == kTopPairs + 1 && L.pair_held.size() == kTopPairs);
    LF_FUZZ_CHECK(L.child.size() == L.rgb.size());
    LF_FUZZ_CHECK(L.pair_start[0] == 0 && L.pair_start[kTopPairs] == L.rgb.size());
    for (uint32_t p = 0; p < kTopPairs; ++p) {
      LF_FUZZ_CHECK(L.pair_start[p] <= L.pair_start[p + 1]);
      if (l == 0 && L.pair_held[p]) LF_FUZZ_CHECK(L.pair_start[p + 1] - L.pair_start[p] == 1);
    }
    const size_t next = l + 1 < m.levels_held() ? m.levels[l + 1].size() : 0;
    for (uint32_t c : L.child)
      if (c < kAbsent) LF_FUZZ_CHECK(uint64_t{c} + kChildren <= next);
  }
  // The renderer's inner loop on the decoded (possibly partial) model.
  using lf::geometry::PatchId;
  for (int k = 0; k < 64; ++k) {
    const int level = k % 4;
    PatchId src = PatchId::FromFaceIndex(k % 60, PatchId::FirstIndex(level) + (k * 7) % (1u << (2 * level)));
    PatchId dst = PatchId::FromFaceIndex((k * 13) % 60, PatchId::FirstIndex(level) + (k * 5) % (1u << (2 * level)));
    (void)m.Lookup(src, dst, 10);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<uint8_t> headers[2] = {lf::fuzz::HeaderOf(lf::fuzz::TwoSphereFile(0)),
                                                  lf::fuzz::HeaderOf(lf::fuzz::TwoSphereFile(16))};
  lf::fuzz::Input in(data, size);
  const uint8_t choice = in.U8();
  std::vector<uint8_t> header;
  if (choice < 2) {
    header = headers[choice];
  } else {
    auto h = in.Blob();
    header.assign(h.begin(), h.end());
  }
  std::vector<RawChunk> chunks;
  while (!in.empty() && chunks.size() < 256) {
    RawChunk c;
    c.info.index = in.U32();
    c.info.level = in.U32();
    c.info.key = in.U64();
    auto p = in.Blob();
    c.payload.assign(p.begin(), p.end());
    c.info.raw_size = static_cast<uint32_t>(c.payload.size());
    chunks.push_back(std::move(c));
  }
  int pending = -1;
  auto m = DecodeTwoSphereChunks(header, std::move(chunks), &pending);
  if (m.ok()) {
    LF_FUZZ_CHECK(pending >= 0);
    CheckModel(*m);
  } else {
    LF_FUZZ_CHECK(!m.status().message().empty());
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  // Chunk coding 3 (streams, context-coded where smaller) under the seed
  // headers; coding 2 (rANS streams), coding 1 (plain bytes, as older files
  // hold) and coding 3 with the context method forced on every stream under
  // headers from the input.
  for (uint8_t choice : {0, 1, 2, 3, 4}) {
    const uint32_t coding = choice == 2 ? kTwoSphereFormatStreams
                            : choice == 3 ? kTwoSphereFormatPlain
                                          : kTwoSphereFormatContext;
    const Bytes& file = choice == 4 ? lf::fuzz::TwoSphereContextFile() : TwoSphereFile(choice == 0 ? 0 : 16, coding);
    auto r = codec::ModelReader::FromBytes(file, "seed.lfm");
    // The whole model, a prefix of levels, and the chunks in reverse order.
    for (int variant = 0; variant < 3; ++variant) {
      Bytes b;
      PutU8(&b, std::min<uint8_t>(choice, 2));
      if (choice >= 2) PutBlob(&b, r->header_message());
      std::vector<uint32_t> order;
      for (const auto& c : r->chunks())
        if (variant != 1 || c.level < 2) order.push_back(c.index);
      if (variant == 2) std::reverse(order.begin(), order.end());
      for (uint32_t i : order) {
        const auto& c = r->chunks()[i];
        auto raw = r->ReadChunk(i);
        PutU32(&b, c.index);
        PutU32(&b, c.level);
        PutU64(&b, c.key);
        PutBlob(&b, *raw);
      }
      seeds.push_back(b);
    }
  }
  return seeds;
}
