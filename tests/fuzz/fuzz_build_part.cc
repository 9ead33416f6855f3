// Fuzz target: common/acquire/build_part.h DecodeBuildPart (a sharded build's
// part, read by lfbuild merge from wherever the shards ran).
// Input: [u8 mode][bytes]. Mode bit 0 clear: bytes are a whole part file.
// Set: bytes are one chunk's payload, put into a valid part with good
// checksums (bit 1: into the SPP sample's chunk 1, else the 2SP sample's
// tree), so the fuzzer reaches the tree and record decoders behind the CRCs.
// Invariants of an accepted part: its root range is ShardRange(shard, shards);
// 2SP: one tree per pair, max_level + 1 levels, 1 root, 16 nodes per refined
// node, children in order, the last level all leaves; SPP: pencils of the
// part's faces and levels in (level, index) order, finite statistics, a
// non-empty chunk; re-encoding it decodes to the same info.
#include <cmath>

#include "common/acquire/build_part.h"
#include "common/codec/model_file.h"
#include "tests/acquire/build_part_samples.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

lf::fuzz::Bytes Part(const lf::BuildPart& p) {
  auto b = lf::EncodeBuildPart(p);
  LF_FUZZ_CHECK(b.ok());
  return *b;
}

// The sample part with chunk `victim`'s payload replaced.
lf::fuzz::Bytes WithChunk(const lf::fuzz::Bytes& part, uint32_t victim, std::span<const uint8_t> payload) {
  auto r = lf::codec::ModelReader::FromBytes(lf::fuzz::Bytes(part.begin() + 8, part.end()), "seed");
  LF_FUZZ_CHECK(r.ok());
  lf::codec::ModelWriter w(r->kind());
  for (uint32_t i = 0; i < r->chunks().size(); ++i) {
    auto raw = r->ReadChunk(i);
    LF_FUZZ_CHECK(raw.ok());
    if (!w.AddChunk(r->chunks()[i].level, r->chunks()[i].key, i == victim ? payload : std::span<const uint8_t>(*raw)).ok())
      return {};
  }
  auto f = w.FinishToBytes(r->header_message());
  if (!f.ok()) return {};
  lf::fuzz::Bytes out(lf::kBuildPartMagic, lf::kBuildPartMagic + 8);
  out.insert(out.end(), f->begin(), f->end());
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const lf::fuzz::Bytes tsp = Part(lf::testing::SampleTwoSpherePart());
  static const lf::fuzz::Bytes spp = Part(lf::testing::SampleSppPart());
  if (size == 0) return 0;
  const uint8_t mode = data[0];
  lf::fuzz::Bytes bytes(data + 1, data + size);
  if (mode & 1) {
    bytes = WithChunk(mode & 2 ? spp : tsp, mode & 2 ? 1 : 0, bytes);
    if (bytes.empty()) return 0;
  }
  auto d = lf::DecodeBuildPart(std::move(bytes), "fuzz.lfp");
  if (!d.ok()) {
    LF_FUZZ_CHECK(d.status().message().find("fuzz.lfp") != std::string::npos);
    return 0;
  }
  const lf::BuildPartInfo& in = d->info;
  LF_FUZZ_CHECK(in.command == "2sp" || in.command == "spp");
  LF_FUZZ_CHECK(in.shard < in.shards && in.shards <= lf::kMaxBuildShards);
  LF_FUZZ_CHECK(std::pair(in.first, in.end) == lf::ShardRange(in.shard, in.shards, lf::BuildRoots(in.command)));
  if (in.command == "2sp") {
    LF_FUZZ_CHECK(d->trees.size() == in.end - in.first && d->owners.empty());
    for (const auto& t : d->trees) {
      LF_FUZZ_CHECK(t.rgb.size() == static_cast<size_t>(in.max_level) + 1 && t.child.size() == t.rgb.size());
      size_t expect = 1;
      for (size_t l = 0; l < t.rgb.size(); ++l) {
        LF_FUZZ_CHECK(t.rgb[l].size() == expect && t.child[l].size() == expect);
        size_t refined = 0;
        for (uint32_t c : t.child[l])
          if (c != lf::model::kLeaf) {
            LF_FUZZ_CHECK(l + 1 < t.rgb.size() && c == 16 * refined);
            ++refined;
          }
        expect = 16 * refined;
      }
    }
  } else {
    LF_FUZZ_CHECK(d->trees.empty());
    for (size_t i = 0; i < d->owners.size(); ++i) {
      const auto& o = d->owners[i];
      lf::geometry::PatchId id(o.id);
      LF_FUZZ_CHECK(id.IsValid(lf::kSppRootFaces) && id.level() <= in.max_level);
      LF_FUZZ_CHECK(static_cast<uint32_t>(id.face()) >= in.first && static_cast<uint32_t>(id.face()) < in.end);
      LF_FUZZ_CHECK(std::isfinite(o.depth_rms) && std::isfinite(o.parallax_err2) && !o.payload.empty());
      if (i > 0) {
        lf::geometry::PatchId prev(d->owners[i - 1].id);
        LF_FUZZ_CHECK(prev.level() < id.level() || (prev.level() == id.level() && prev.Dense() < id.Dense()));
      }
    }
  }
  // What was accepted encodes again (a part of at most a few trees here).
  if (d->trees.size() + d->owners.size() <= 64) {
    auto again = lf::EncodeBuildPart(*d);
    LF_FUZZ_CHECK(again.ok());
    auto d2 = lf::DecodeBuildPart(std::move(again).value(), "again");
    LF_FUZZ_CHECK(d2.ok());
    LF_FUZZ_CHECK(d2->info.args == in.args && d2->info.scene_fingerprint == in.scene_fingerprint);
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  const lf::BuildPart parts[] = {lf::testing::SampleTwoSpherePart(), lf::testing::SampleSppPart()};
  for (const auto& p : parts) {
    Bytes b;
    PutU8(&b, 0);
    PutBytes(&b, Part(p));
    seeds.push_back(b);
  }
  // The chunk payloads alone (mode 1: the 2SP tree; mode 3: an SPP record).
  for (uint8_t mode : {1, 3}) {
    const Bytes part = Part(parts[mode >> 1]);
    auto r = lf::codec::ModelReader::FromBytes(Bytes(part.begin() + 8, part.end()), "seed");
    auto raw = r->ReadChunk(mode == 3 ? 1 : 0);
    Bytes b;
    PutU8(&b, mode);
    PutBytes(&b, *raw);
    seeds.push_back(b);
  }
  return seeds;
}
