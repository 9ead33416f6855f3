// Fuzz target: common/model/spp_model.h SppModel::FromHeader + AddChunk, which
// runs DecodeSppChunk (every image coding, with the parent pencil for the warp
// codings; the children's stencils of the seeds with a decoded parent are
// predicted from its warped coverage, blob type 13) on a streaming client's
// chunks in arrival order.
// Input: [u8 header choice][header blob if chosen]{[u64 key][u32 level]
// [payload blob]}... Choice < kSppVariants: a seed file's header, else from
// the input.
// Invariants of every accepted pencil: its layer count, image sizes within
// the params' resolution, buffer sizes, 0/1 stencils; depth finite exactly
// where the stencil is set; the model's Resolve / ImageOf answer for the pencil.
#include <cmath>

#include "common/codec/model_file.h"
#include "common/model/spp_model.h"
#include "tests/fuzz/fuzz_seeds.h"

using namespace lf::model;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<std::vector<uint8_t>> headers = [] {
    std::vector<std::vector<uint8_t>> v;
    for (int i = 0; i < lf::fuzz::kSppVariants; ++i) v.push_back(lf::fuzz::HeaderOf(lf::fuzz::SppFile(i)));
    return v;
  }();
  lf::fuzz::Input in(data, size);
  const uint8_t choice = in.U8();
  std::vector<uint8_t> header;
  if (choice < headers.size()) {
    header = headers[choice];
  } else {
    auto h = in.Blob();
    header.assign(h.begin(), h.end());
  }
  auto m = SppModel::FromHeader(header);
  if (!m.ok()) return 0;
  const uint32_t max_side = m->params().resolution() + 2;
  for (uint32_t index = 0; !in.empty() && index < 64; ++index) {
    lf::codec::ChunkInfo info;
    info.index = index;
    info.key = in.U64();
    info.level = in.U32();
    auto payload = in.Blob();
    info.raw_size = static_cast<uint32_t>(payload.size());
    const size_t before = m->pencil_count();
    lf::Status s = m->AddChunk(info, payload);
    if (!s.ok()) {
      LF_FUZZ_CHECK(m->pencil_count() == before);
      LF_FUZZ_CHECK(s.message().find("chunk " + std::to_string(index)) != std::string::npos);
      continue;
    }
    LF_FUZZ_CHECK(m->pencil_count() == before + 1);
    const SppPencil& p = m->pencil(before);
    LF_FUZZ_CHECK(p.id.id() == info.key);
    LF_FUZZ_CHECK(p.layers.size() == m->params().layers());
    LF_FUZZ_CHECK(p.frame.width >= 1 && p.frame.width <= max_side);
    LF_FUZZ_CHECK(p.frame.height >= 1 && p.frame.height <= max_side);
    const size_t n = p.frame.texels();
    for (const SppLayer& l : p.layers) {
      LF_FUZZ_CHECK(l.rgb.size() == 3 * n && l.stencil.size() == n);
      LF_FUZZ_CHECK(l.depth.size() == (m->has_depth() ? n : 0));
      for (size_t k = 0; k < n; ++k) {
        LF_FUZZ_CHECK(l.stencil[k] <= 1);
        if (!l.depth.empty()) LF_FUZZ_CHECK(std::isfinite(l.depth[k]) == (l.stencil[k] != 0));
      }
    }
    LF_FUZZ_CHECK(m->ImageOf(p.id) == static_cast<int>(before));
    LF_FUZZ_CHECK(!m->Resolve(p.id).is_none());
  }
  (void)m->LeafCount();
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  for (int v = 0; v <= kSppVariants; ++v) {
    const int file = v < kSppVariants ? v : 0;
    auto r = codec::ModelReader::FromBytes(SppFile(file), "seed.lfm");
    Bytes b;
    PutU8(&b, static_cast<uint8_t>(v));  // v == kSppVariants: the header from the input
    if (v == kSppVariants) PutBlob(&b, r->header_message());
    for (const auto& c : r->chunks()) {
      auto raw = r->ReadChunk(c.index);
      PutU64(&b, c.key);
      PutU32(&b, c.level);
      PutBlob(&b, *raw);
    }
    seeds.push_back(b);
  }
  return seeds;
}
