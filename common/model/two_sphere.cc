// Two-sphere (2SP) model: codec (encode to chunk payloads, decode from any set
// of chunks). Layout: TWO_SPHERE_FORMAT.md; constants: two_sphere_format.h.
#include "common/model/two_sphere.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <map>

#include <zstd.h>

#include "common/model/two_sphere_rans.h"
#include "common/util/parallel.h"

namespace lf::model {

uint64_t TwoSphereModel::node_count() const {
  uint64_t n = 0;
  for (const auto& l : levels) n += l.size();
  return n;
}

std::vector<uint64_t> TwoSphereModel::NodesPerLevel() const {
  std::vector<uint64_t> v;
  for (const auto& l : levels) v.push_back(l.size());
  return v;
}

namespace {

void PutU16(std::vector<uint8_t>* b, uint16_t v) {
  b->push_back(static_cast<uint8_t>(v));
  b->push_back(static_cast<uint8_t>(v >> 8));
}
void PutU32(std::vector<uint8_t>* b, uint32_t v) {
  for (int i = 0; i < 4; ++i) b->push_back(static_cast<uint8_t>(v >> (8 * i)));
}
uint16_t GetU16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
uint32_t GetU32(const uint8_t* p) {
  return uint32_t{p[0]} | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}

void PutHeader(std::vector<uint8_t>* b, uint32_t level, uint32_t first, uint32_t last, uint32_t nodes,
               uint32_t groups, uint32_t vq) {
  PutU32(b, kChunkMagic);
  b->push_back(static_cast<uint8_t>(kTwoSphereFormatPlain));
  b->push_back(static_cast<uint8_t>(level));
  PutU16(b, 0);
  PutU32(b, first);
  PutU32(b, last);
  PutU32(b, nodes);
  PutU32(b, groups);
  PutU32(b, vq);
}

uint8_t ClampByte(double v) {
  long r = std::lround(v);
  return static_cast<uint8_t>(r < 0 ? 0 : r > 255 ? 255 : r);
}

// The all-leaf groups of one level L >= 1 of a complete model: for each refined
// parent at L-1 (in order), whether its 16 children are all leaves.
struct LevelGroups {
  std::vector<uint32_t> parent;   // node index at L-1 per group
  std::vector<uint8_t> is_vq;     // per group
  std::vector<uint64_t> pair_groups_start;  // kTopPairs + 1
};

LevelGroups ClassifyGroups(const TwoSphereModel& m, int level, bool use_vq) {
  LevelGroups g;
  const auto& up = m.levels[level - 1];
  const auto& cur = m.levels[level];
  g.pair_groups_start.assign(kTopPairs + 1, 0);
  for (uint32_t p = 0; p < kTopPairs; ++p) {
    g.pair_groups_start[p] = g.parent.size();
    for (uint64_t i = up.pair_start[p]; i < up.pair_start[p + 1]; ++i) {
      uint32_t c = up.child[i];
      if (c == kLeaf) continue;
      bool all_leaves = use_vq;
      for (uint32_t k = 0; k < kChildren && all_leaves; ++k) all_leaves = cur.child[c + k] == kLeaf;
      g.parent.push_back(static_cast<uint32_t>(i));
      g.is_vq.push_back(all_leaves ? 1 : 0);
    }
  }
  g.pair_groups_start[kTopPairs] = g.parent.size();
  return g;
}

// Residual vector (child - parent, in 1/255 units) of a group.
void GroupVector(const TwoSphereModel& m, int level, uint32_t parent, float* out) {
  uint32_t prgb = m.levels[level - 1].rgb[parent];
  uint32_t c0 = m.levels[level - 1].child[parent];
  for (uint32_t k = 0; k < kChildren; ++k) {
    uint32_t rgb = m.levels[level].rgb[c0 + k];
    for (int ch = 0; ch < 3; ++ch)
      out[3 * k + ch] = (static_cast<float>(RgbChannel(rgb, ch)) - static_cast<float>(RgbChannel(prgb, ch))) / 255.0f;
  }
}

Status CheckComplete(const TwoSphereModel& m) {
  if (m.levels.empty()) return Status::InvalidArgument("2SP encode: the model has no levels");
  if (m.levels_held() > m.max_level() + 1)
    return Status::InvalidArgument("2SP encode: more levels than params.max_level + 1");
  for (int l = 0; l < m.levels_held(); ++l) {
    const auto& lev = m.levels[l];
    if (lev.pair_start.size() != kTopPairs + 1 || lev.child.size() != lev.rgb.size() ||
        lev.pair_start.back() != lev.rgb.size())
      return Status::InvalidArgument("2SP encode: level " + std::to_string(l) + " is malformed");
    for (uint32_t p = 0; p < kTopPairs; ++p)
      if (!lev.pair_held[p] && l + 1 < m.levels_held())
        return Status::InvalidArgument("2SP encode: level " + std::to_string(l) + " misses pair " + std::to_string(p));
    bool last = l + 1 == m.levels_held();
    for (uint32_t c : lev.child)
      if (c == kAbsent || (last && c != kLeaf))
        return Status::InvalidArgument("2SP encode: level " + std::to_string(l) + " has nodes with absent children");
  }
  if (m.levels[0].size() != kTopPairs) return Status::InvalidArgument("2SP encode: level 0 must hold 3600 roots");
  return Status::Ok();
}

// Splits [0, kTopPairs) into ranges of about `target` bytes (pair sizes in `bytes`).
std::vector<std::pair<uint32_t, uint32_t>> SplitRanges(const std::vector<uint64_t>& bytes, uint64_t target) {
  uint64_t total = 0;
  for (uint64_t b : bytes) total += b;
  target = std::max<uint64_t>({target, 1, (total + kMaxChunksPerLevel - 1) / kMaxChunksPerLevel});
  std::vector<std::pair<uint32_t, uint32_t>> r;
  uint32_t first = 0;
  uint64_t acc = 0;
  for (uint32_t p = 0; p < kTopPairs; ++p) {
    acc += bytes[p];
    if (acc >= target || p + 1 == kTopPairs) {
      r.push_back({first, p});
      first = p + 1;
      acc = 0;
    }
  }
  return r;
}


// ---- Chunk codings 2 and 3: the level >= 1 body as streams ----------------------
//
// From the plain body (coding 1) of G groups, V of them VQ (E = G - V), with
// codewords below `alphabet`: seven streams, each [u32 length][stream]
// (two_sphere_rans.h): group kinds (G bits), codewords (V), refine masks low
// and high bytes (E each), and the explicit children's deltas as three planes
// of 16E bytes: dG, dR - dG, dB - dG (mod 256).
constexpr int kBodyStreams = 7;

// REQUIRES: `plain` is a well-formed plain body for (G, V), codewords < alphabet.
// coding 2: methods 0-2 per stream; coding 3: method 3 (context-coded) as well.
void PlainToStreams(const uint8_t* plain, uint32_t G, uint32_t V, uint32_t alphabet, uint32_t coding,
                    std::vector<uint8_t>* out) {
  const uint64_t E = G - V;
  const uint8_t* bitmap = plain;
  const uint8_t* cw = bitmap + (G + 7) / 8;
  const uint8_t* masks = cw + 2ull * V;
  const uint8_t* deltas = masks + 2 * E;
  const bool cx = coding == kTwoSphereFormatContext;
  auto put = [&](std::span<const uint16_t> sym, uint32_t a, StreamRole role, std::span<const uint16_t> side = {},
                 std::span<const uint16_t> side2 = {}) {
    const StreamContext c{role, side, side2};
    size_t at = out->size();
    PutU32(out, 0);
    EncodeStream(sym, a, out, cx ? &c : nullptr);
    uint32_t len = static_cast<uint32_t>(out->size() - at - 4);
    for (int i = 0; i < 4; ++i) (*out)[at + i] = static_cast<uint8_t>(len >> (8 * i));
  };
  std::vector<uint16_t> sym(G);
  for (uint32_t g = 0; g < G; ++g) sym[g] = (bitmap[g / 8] >> (g % 8)) & 1;
  put(sym, 2, StreamRole::kKinds);
  sym.resize(V);
  for (uint32_t v = 0; v < V; ++v) sym[v] = GetU16(cw + 2ull * v);
  put(sym, std::max<uint32_t>(alphabet, 1), StreamRole::kCodewords);
  std::vector<uint16_t> low(E), high(E);
  for (uint64_t e = 0; e < E; ++e) {
    low[e] = masks[2 * e];
    high[e] = masks[2 * e + 1];
  }
  put(low, 256, StreamRole::kMaskLow);
  put(high, 256, StreamRole::kMaskHigh, low);
  std::vector<uint16_t> dg(16 * E), drg(16 * E), dbg(16 * E);
  for (uint64_t i = 0; i < 16 * E; ++i) {
    const uint8_t* d = deltas + 3 * i;  // R, G, B
    dg[i] = d[1];
    drg[i] = static_cast<uint8_t>(d[0] - d[1]);
    dbg[i] = static_cast<uint8_t>(d[2] - d[1]);
  }
  put(dg, 256, StreamRole::kGDeltas);
  put(drg, 256, StreamRole::kRGDeltas, dg);
  put(dbg, 256, StreamRole::kBGDeltas, dg, drg);
}

// The inverse of PlainToStreams: the plain body of `streams` (chunk coding
// `coding`, 2 or 3) into *plain.
Status StreamsToPlain(std::span<const uint8_t> streams, uint32_t G, uint32_t V, uint32_t alphabet, uint32_t coding,
                      std::vector<uint8_t>* plain, const std::string& where) {
  const uint64_t E = G - V;
  const uint64_t counts[kBodyStreams] = {G, V, E, E, 16 * E, 16 * E, 16 * E};
  const uint32_t alphabets[kBodyStreams] = {2, std::max<uint32_t>(alphabet, 1), 256, 256, 256, 256, 256};
  static const char* const kNames[kBodyStreams] = {"group kinds", "codewords", "mask low bytes", "mask high bytes",
                                                   "G deltas", "R-G deltas", "B-G deltas"};
  static const StreamRole kRoles[kBodyStreams] = {StreamRole::kKinds,   StreamRole::kCodewords, StreamRole::kMaskLow,
                                                  StreamRole::kMaskHigh, StreamRole::kGDeltas,  StreamRole::kRGDeltas,
                                                  StreamRole::kBGDeltas};
  plain->assign((G + 7) / 8 + 2ull * V + uint64_t{kExplicitGroupBytes} * E, 0);
  uint8_t* bitmap = plain->data();
  uint8_t* cw = bitmap + (G + 7) / 8;
  uint8_t* masks = cw + 2ull * V;
  uint8_t* deltas = masks + 2 * E;
  // Every stream's symbols are kept: later streams' contexts read earlier ones.
  std::vector<uint16_t> sym[kBodyStreams];
  size_t at = 0;
  for (int k = 0; k < kBodyStreams; ++k) {
    const std::string what = where + ": " + kNames[k] + " stream";
    if (streams.size() - at < 4) return Status::Corruption(what + ": truncated length");
    const uint32_t len = GetU32(streams.data() + at);
    at += 4;
    if (len > streams.size() - at)
      return Status::Corruption(what + ": length " + std::to_string(len) + " past the payload end");
    sym[k].resize(counts[k]);
    StreamContext c{kRoles[k], {}, {}};
    if (k == 3) c.side = sym[2];
    if (k == 5 || k == 6) c.side = sym[4];
    if (k == 6) c.side2 = sym[5];
    LF_RETURN_IF_ERROR(
        DecodeStream(streams.subspan(at, len), alphabets[k], sym[k], what, coding == kTwoSphereFormatContext ? &c : nullptr));
    at += len;
    const std::vector<uint16_t>& s = sym[k];
    switch (k) {
      case 0:
        for (uint32_t g = 0; g < G; ++g) bitmap[g / 8] |= static_cast<uint8_t>(s[g] << (g % 8));
        break;
      case 1:
        for (uint32_t v = 0; v < V; ++v) {
          cw[2ull * v] = static_cast<uint8_t>(s[v]);
          cw[2ull * v + 1] = static_cast<uint8_t>(s[v] >> 8);
        }
        break;
      case 2:
      case 3:
        for (uint64_t e = 0; e < E; ++e) masks[2 * e + (k - 2)] = static_cast<uint8_t>(s[e]);
        break;
      case 4:
        for (uint64_t i = 0; i < 16 * E; ++i) deltas[3 * i + 1] = static_cast<uint8_t>(s[i]);
        break;
      default:
        for (uint64_t i = 0; i < 16 * E; ++i)
          deltas[3 * i + (k == 5 ? 0 : 2)] = static_cast<uint8_t>(s[i] + deltas[3 * i + 1]);
        break;
    }
  }
  if (at != streams.size())
    return Status::Corruption(where + ": " + std::to_string(streams.size() - at) + " bytes after the last stream");
  return Status::Ok();
}

}  // namespace

namespace {

// The block codebook, trained on a deterministic sample of the VQ groups
// (exactly min(vq_total, max_training_vectors) of them, evenly spread).
Status TrainBlockCodebook(const TwoSphereModel& m, const std::vector<LevelGroups>& groups, uint64_t vq_total,
                          const TwoSphereEncodeOptions& opt, codec::VqCodebook* book, TwoSphereEncoded* out) {
  const int held = m.levels_held();
  uint64_t want = std::min<uint64_t>(vq_total, opt.max_training_vectors);
  std::vector<float> train;
  train.reserve(want * kBlockDimension);
  uint64_t seen = 0;
  for (int l = 1; l < held; ++l) {
    const auto& g = groups[l];
    for (size_t i = 0; i < g.parent.size(); ++i) {
      if (!g.is_vq[i]) continue;
      // Keep exactly `want` of the vq_total vectors, evenly spread.
      bool keep = (seen * want) / vq_total != ((seen + 1) * want) / vq_total;
      ++seen;
      if (!keep) continue;
      size_t at = train.size();
      train.resize(at + kBlockDimension);
      GroupVector(m, l, g.parent[i], train.data() + at);
    }
  }
  codec::VqOptions vo;
  vo.codebook_size = opt.codebook_size;
  vo.seed = opt.seed;
  vo.threads = opt.threads;
  vo.max_training_vectors = opt.max_training_vectors;
  LF_ASSIGN_OR_RETURN(*book, codec::TrainVq(train, kBlockDimension, vo));
  book->ToProto(&out->codebook, /*quantize_8bit=*/true, /*include_tree=*/false, "2sp_block_rgb_residual");
  out->has_codebook = true;
  out->stats.codebook_entries = book->size();
  out->stats.codebook_bytes = out->codebook.ByteSizeLong();
  return Status::Ok();
}

// Each level's VQ groups' codes (in group order); the reconstruction RMSE
// with the stored 8-bit entries, as a reader decodes them.
Status EncodeVqGroups(const TwoSphereModel& m, const std::vector<LevelGroups>& groups, const codec::VqCodebook& book,
                      const lf::model::Codebook& codebook, const TwoSphereEncodeOptions& opt,
                      std::vector<std::vector<uint16_t>>* codes, double* rmse) {
  const int held = m.levels_held();
  // Decode with the stored (8-bit) entries, as a reader will.
  LF_ASSIGN_OR_RETURN(codec::VqCodebook stored, codec::VqCodebook::FromProto(codebook));
  double sse = 0;
  uint64_t n = 0;
  for (int l = 1; l < held; ++l) {
    const auto& g = groups[l];
    std::vector<uint32_t> idx;
    for (size_t i = 0; i < g.parent.size(); ++i)
      if (g.is_vq[i]) idx.push_back(static_cast<uint32_t>(i));
    std::vector<float> vecs(idx.size() * kBlockDimension);
    ParallelFor(static_cast<int64_t>(idx.size()), opt.threads, [&](int64_t k) {
      GroupVector(m, l, g.parent[idx[k]], vecs.data() + k * kBlockDimension);
    }, 1024);
    (*codes)[l].assign(idx.size(), 0);
    LF_RETURN_IF_ERROR(book.EncodeAll(vecs, (*codes)[l], opt.threads));
    std::vector<float> dec(kBlockDimension);
    for (size_t k = 0; k < idx.size(); ++k) {
      stored.Decode((*codes)[l][k], dec.data());
      uint32_t prgb = m.levels[l - 1].rgb[g.parent[idx[k]]];
      for (uint32_t d = 0; d < kBlockDimension; ++d) {
        double p = RgbChannel(prgb, d % 3);
        double v = ClampByte(p + 255.0 * dec[d]);
        double e = v - (p + 255.0 * vecs[k * kBlockDimension + d]);
        sse += e * e;
        ++n;
      }
    }
  }
  *rmse = n ? std::sqrt(sse / n) : 0;
  return Status::Ok();
}

// Level 0: one chunk of the 3600 roots.
EncodedChunk EncodeLevel0(const TwoSphereModel& m) {
  EncodedChunk c;
  c.level = 0;
  c.first_pair = 0;
  c.last_pair = kTopPairs - 1;
  const auto& l0 = m.levels[0];
  PutHeader(&c.payload, 0, 0, kTopPairs - 1, kTopPairs, kTopPairs, 0);
  for (uint32_t p = 0; p < kTopPairs; ++p) c.payload.push_back(l0.child[p] == kLeaf ? 0 : 1);
  for (uint32_t p = 0; p < kTopPairs; ++p)
    for (int ch = 0; ch < 3; ++ch) c.payload.push_back(RgbChannel(l0.rgb[p], ch));
  return c;
}

// Level l >= 1: chunks by ranges of pairs of about target_chunk_raw_bytes.
void EncodeLevelChunks(const TwoSphereModel& m, int l, const LevelGroups& g, const std::vector<uint16_t>& codes,
                       const TwoSphereEncodeOptions& opt, TwoSphereEncoded* out) {
  // Code index of each VQ group, in group order.
  std::vector<uint32_t> vq_rank(g.parent.size(), 0);
  {
    uint32_t r = 0;
    for (size_t i = 0; i < g.parent.size(); ++i) vq_rank[i] = g.is_vq[i] ? r++ : 0;
  }
  std::vector<uint64_t> pair_bytes(kTopPairs);
  for (uint32_t p = 0; p < kTopPairs; ++p) {
    uint64_t b = 0;
    for (uint64_t i = g.pair_groups_start[p]; i < g.pair_groups_start[p + 1]; ++i)
      b += g.is_vq[i] ? 2 : kExplicitGroupBytes;
    pair_bytes[p] = b + (g.pair_groups_start[p + 1] - g.pair_groups_start[p] + 7) / 8;
  }
  const auto& cur = m.levels[l];
  const auto& up = m.levels[l - 1];
  for (auto [first, last] : SplitRanges(pair_bytes, opt.target_chunk_raw_bytes)) {
    uint64_t g0 = g.pair_groups_start[first], g1 = g.pair_groups_start[last + 1];
    uint32_t G = static_cast<uint32_t>(g1 - g0), V = 0;
    for (uint64_t i = g0; i < g1; ++i) V += g.is_vq[i];
    EncodedChunk c;
    c.level = l;
    c.first_pair = first;
    c.last_pair = last;
    c.payload.reserve(kChunkHeaderSize + (G + 7) / 8 + 2 * V + kExplicitGroupBytes * (G - V));
    PutHeader(&c.payload, l, first, last, 16 * G, G, V);
    size_t bm = c.payload.size();
    c.payload.resize(bm + (G + 7) / 8, 0);
    for (uint64_t i = g0; i < g1; ++i)
      if (g.is_vq[i]) c.payload[bm + (i - g0) / 8] |= static_cast<uint8_t>(1u << ((i - g0) % 8));
    for (uint64_t i = g0; i < g1; ++i)
      if (g.is_vq[i]) PutU16(&c.payload, codes[vq_rank[i]]);
    for (uint64_t i = g0; i < g1; ++i) {
      if (g.is_vq[i]) continue;
      uint32_t c0 = up.child[g.parent[i]];
      uint16_t mask = 0;
      for (uint32_t k = 0; k < kChildren; ++k)
        if (cur.child[c0 + k] != kLeaf) mask |= static_cast<uint16_t>(1u << k);
      PutU16(&c.payload, mask);
    }
    for (uint64_t i = g0; i < g1; ++i) {
      if (g.is_vq[i]) continue;
      uint32_t prgb = up.rgb[g.parent[i]];
      uint32_t c0 = up.child[g.parent[i]];
      for (uint32_t k = 0; k < kChildren; ++k)
        for (int ch = 0; ch < 3; ++ch)
          c.payload.push_back(static_cast<uint8_t>(RgbChannel(cur.rgb[c0 + k], ch) - RgbChannel(prgb, ch)));
    }
    out->stats.vq_groups += V;
    out->stats.explicit_groups += G - V;
    out->chunks.push_back(std::move(c));
  }
}

// The chunks in opt.chunk_coding (they are built in coding 1, plain).
Status RecodeChunks(const TwoSphereEncodeOptions& opt, TwoSphereEncoded* out) {
  const uint32_t alphabet = out->has_codebook ? out->stats.codebook_entries : 0;
  std::vector<Status> errors(out->chunks.size());
  ParallelFor(static_cast<int64_t>(out->chunks.size()), opt.threads, [&](int64_t i) {
    auto r = RecodeTwoSphereChunk(out->chunks[i].payload, alphabet, opt.chunk_coding, opt.zstd_level);
    if (r.ok())
      out->chunks[i].payload = std::move(r).value();
    else
      errors[i] = r.status();
  }, 1);
  for (const Status& e : errors) LF_RETURN_IF_ERROR(e);
  return Status::Ok();
}

}  // namespace

StatusOr<TwoSphereEncoded> EncodeTwoSphere(const TwoSphereModel& m, const TwoSphereEncodeOptions& opt) {
  LF_RETURN_IF_ERROR(CheckComplete(m));
  if (opt.codebook_size > codec::kMaxCodebookSize)
    return Status::InvalidArgument("2SP encode: codebook size " + std::to_string(opt.codebook_size) +
                                   " is above 65536");
  TwoSphereEncoded out;
  const int held = m.levels_held();
  const bool use_vq = opt.codebook_size > 0;
  std::vector<LevelGroups> groups(held);
  uint64_t vq_total = 0;
  for (int l = 1; l < held; ++l) {
    groups[l] = ClassifyGroups(m, l, use_vq);
    for (uint8_t v : groups[l].is_vq) vq_total += v;
  }
  codec::VqCodebook book;
  std::vector<std::vector<uint16_t>> codes(held);
  if (vq_total > 0) {
    LF_RETURN_IF_ERROR(TrainBlockCodebook(m, groups, vq_total, opt, &book, &out));
    LF_RETURN_IF_ERROR(EncodeVqGroups(m, groups, book, out.codebook, opt, &codes, &out.stats.vq_rmse));
  }
  out.chunks.push_back(EncodeLevel0(m));
  for (int l = 1; l < held; ++l) EncodeLevelChunks(m, l, groups[l], codes[l], opt, &out);
  for (const auto& c : out.chunks) out.stats.plain_payload_bytes += c.payload.size();
  if (opt.chunk_coding != kTwoSphereFormatPlain) LF_RETURN_IF_ERROR(RecodeChunks(opt, &out));
  for (const auto& c : out.chunks) out.stats.raw_payload_bytes += c.payload.size();
  return out;
}

StatusOr<std::vector<uint8_t>> RecodeTwoSphereChunk(std::span<const uint8_t> b, uint32_t codebook_size,
                                                    uint32_t coding, int zstd_level) {
  auto bad = [](const std::string& what) { return Status::Corruption("2SP chunk: " + what); };
  if (!IsTwoSphereFormat(coding) && coding != kTwoSphereCodingSmaller)
    return Status::InvalidArgument("2SP chunk coding " + std::to_string(coding) + " is not 1, 2, 3 or 0 (smaller)");
  if (coding == kTwoSphereCodingSmaller) {
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> streams, RecodeTwoSphereChunk(b, codebook_size, kTwoSphereFormatVersion));
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> plain, RecodeTwoSphereChunk(b, codebook_size, kTwoSphereFormatPlain));
    if (plain[kOffLevel] == 0) return streams;  // the same body
    // What the container will store for each: zstd when that is smaller.
    auto stored = [zstd_level](const std::vector<uint8_t>& raw) {
      std::vector<uint8_t> z(ZSTD_compressBound(raw.size()));
      const size_t zn = ZSTD_compress(z.data(), z.size(), raw.data(), raw.size(), zstd_level);
      return ZSTD_isError(zn) ? raw.size() : std::min(zn, raw.size());
    };
    return stored(plain) < stored(streams) ? plain : streams;
  }
  if (codebook_size > codec::kMaxCodebookSize)
    return Status::InvalidArgument("2SP codebook size " + std::to_string(codebook_size) + " is above 65536");
  if (b.size() < kChunkHeaderSize) return bad("payload shorter than the 28-byte header");
  if (GetU32(&b[kOffChunkMagic]) != kChunkMagic) return bad("bad payload magic");
  const uint8_t version = b[kOffVersion];
  if (!IsTwoSphereFormat(version)) return bad("unsupported payload version " + std::to_string(version));
  std::vector<uint8_t> out(b.begin(), b.begin() + kChunkHeaderSize);
  out[kOffVersion] = static_cast<uint8_t>(coding);
  const std::span<const uint8_t> body = b.subspan(kChunkHeaderSize);
  if (b[kOffLevel] == 0) {  // the same body in both codings
    out.insert(out.end(), body.begin(), body.end());
    return out;
  }
  const uint32_t G = GetU32(&b[kOffGroupCount]), V = GetU32(&b[kOffVqCount]);
  if (V > G) return bad("VQ group count " + std::to_string(V) + " exceeds the group count");
  const uint64_t E = G - V;
  const uint64_t plain_size = (G + 7) / 8 + 2ull * V + uint64_t{kExplicitGroupBytes} * E;
  if (plain_size > codec::kMaxChunkRawSize)
    return bad("a plain body of " + std::to_string(plain_size) + " bytes is above the chunk size limit");
  std::vector<uint8_t> plain;
  if (version != kTwoSphereFormatPlain) {
    LF_RETURN_IF_ERROR(StreamsToPlain(body, G, V, codebook_size, version, &plain, "2SP chunk"));
  } else {
    if (body.size() != plain_size)
      return bad("payload has " + std::to_string(body.size()) + " body bytes, expected " + std::to_string(plain_size));
    plain.assign(body.begin(), body.end());
  }
  const uint8_t* cw = plain.data() + (G + 7) / 8;
  for (uint32_t v = 0; v < V; ++v)
    if (GetU16(cw + 2ull * v) >= codebook_size)
      return bad("codeword " + std::to_string(GetU16(cw + 2ull * v)) + " is outside the codebook of " +
                 std::to_string(codebook_size));
  if (coding == kTwoSphereFormatPlain)
    out.insert(out.end(), plain.begin(), plain.end());
  else
    PlainToStreams(plain.data(), G, V, codebook_size, coding, &out);
  return out;
}

// ---- Decoding ---------------------------------------------------------------

StatusOr<TwoSphereParams> ParseTwoSphereParams(const std::string& bytes) {
  TwoSphereParams p;
  if (!p.ParseFromString(bytes)) return Status::Corruption("2SP params do not parse");
  if (!IsTwoSphereFormat(p.format_version()))
    return Status::Corruption("2SP params: unsupported payload format version " +
                              std::to_string(p.format_version()));
  if (p.max_level() > static_cast<uint32_t>(kMaxTwoSphereLevel))
    return Status::Corruption("2SP params: max_level " + std::to_string(p.max_level()) + " is above " +
                              std::to_string(kMaxTwoSphereLevel));
  return p;
}

namespace {

std::string ChunkName(const codec::ChunkInfo& info) {
  return "chunk " + std::to_string(info.index) + " (level " + std::to_string(info.level) + ", pairs " +
         std::to_string(info.key >> 32) + ".." + std::to_string(info.key & 0xFFFFFFFFu) + ")";
}

// Appends the nodes of one chunk to `lev` (pairs first..last, in order) and
// sets their child fields to kLeaf / kAbsent (refined). `up` is the level above
// (null for level 0).
Status DecodeChunkInto(const RawChunk& rc, int max_level, const TwoSphereModel::Level* up,
                       const codec::VqCodebook* book, TwoSphereModel::Level* lev) {
  const auto& info = rc.info;
  const std::vector<uint8_t>& b = rc.payload;
  auto bad = [&](const std::string& what) { return Status::Corruption(ChunkName(info) + ": " + what); };
  if (b.size() < kChunkHeaderSize)
    return bad("payload of " + std::to_string(b.size()) + " bytes is shorter than the 28-byte header");
  if (GetU32(&b[kOffChunkMagic]) != kChunkMagic) return bad("bad payload magic");
  const uint8_t version = b[kOffVersion];
  if (!IsTwoSphereFormat(version)) return bad("unsupported payload version " + std::to_string(version));
  const uint32_t level = b[kOffLevel];
  if (level != info.level) return bad("payload level " + std::to_string(level) + " differs from the table's");
  if (GetU16(&b[kOffReserved]) != 0) return bad("reserved bytes are not zero");
  const uint32_t first = GetU32(&b[kOffFirstPair]), last = GetU32(&b[kOffLastPair]);
  if (((uint64_t{first} << 32) | last) != info.key) return bad("payload pair range differs from the table key");
  const uint32_t nodes = GetU32(&b[kOffNodeCount]), G = GetU32(&b[kOffGroupCount]), V = GetU32(&b[kOffVqCount]);
  const uint32_t npairs = last - first + 1;
  const uint8_t* p = b.data() + kChunkHeaderSize;
  size_t body = b.size() - kChunkHeaderSize;
  if (level == 0) {
    if (nodes != npairs || G != npairs || V != 0) return bad("level-0 counts do not match the pair range");
    if (body != 4ull * npairs)
      return bad("level-0 payload has " + std::to_string(body) + " body bytes, expected " + std::to_string(4ull * npairs));
    for (uint32_t i = 0; i < npairs; ++i) {
      if (p[i] > 1) return bad("root flag " + std::to_string(p[i]) + " is not 0 or 1");
      if (p[i] == 1 && max_level == 0) return bad("refined node at the deepest level");
      lev->rgb.push_back(PackRgb(p[npairs + 3 * i], p[npairs + 3 * i + 1], p[npairs + 3 * i + 2]));
      lev->child.push_back(p[i] ? kAbsent : kLeaf);
    }
    for (uint32_t q = first; q <= last; ++q) lev->pair_held[q] = 1;
    return Status::Ok();
  }
  // Refined parents of the range, in order.
  std::vector<uint32_t> parents;
  for (uint32_t q = first; q <= last; ++q)
    for (uint64_t i = up->pair_start[q]; i < up->pair_start[q + 1]; ++i)
      if (up->child[i] != kLeaf) parents.push_back(static_cast<uint32_t>(i));
  if (G != parents.size())
    return bad("group count " + std::to_string(G) + " differs from the " + std::to_string(parents.size()) +
               " refined nodes of level " + std::to_string(level - 1));
  if (nodes != 16ull * G) return bad("node count " + std::to_string(nodes) + " is not 16 x the group count");
  if (V > G) return bad("VQ group count " + std::to_string(V) + " exceeds the group count");
  if (V > 0 && (book == nullptr || book->size() == 0)) return bad("VQ groups but the model has no block codebook");
  std::vector<uint8_t> plain;
  if (version != kTwoSphereFormatPlain) {
    LF_RETURN_IF_ERROR(StreamsToPlain({p, body}, G, V, book ? book->size() : 0, version, &plain, ChunkName(info)));
    p = plain.data();
    body = plain.size();
  }
  const uint64_t E = G - V;
  const uint64_t want = (G + 7) / 8 + 2ull * V + uint64_t{kExplicitGroupBytes} * E;
  if (body != want)
    return bad("payload has " + std::to_string(body) + " body bytes, expected " + std::to_string(want));
  const uint8_t* bitmap = p;
  const uint8_t* cw = bitmap + (G + 7) / 8;
  const uint8_t* masks = cw + 2ull * V;
  const uint8_t* deltas = masks + 2 * E;
  uint32_t popcount = 0;
  for (uint32_t i = 0; i < (G + 7) / 8; ++i) popcount += std::popcount(bitmap[i]);
  if (G % 8 && (bitmap[G / 8] >> (G % 8)) != 0) return bad("group bitmap padding bits are not zero");
  if (popcount != V) return bad("group bitmap marks " + std::to_string(popcount) + " VQ groups, header says " + std::to_string(V));
  float vec[kBlockDimension];
  uint32_t vi = 0, ei = 0;
  const size_t base = lev->rgb.size();
  lev->rgb.resize(base + 16ull * G);
  lev->child.resize(base + 16ull * G);
  for (uint32_t gi = 0; gi < G; ++gi) {
    uint32_t prgb = up->rgb[parents[gi]];
    uint32_t* rgb = &lev->rgb[base + 16ull * gi];
    uint32_t* child = &lev->child[base + 16ull * gi];
    if ((bitmap[gi / 8] >> (gi % 8)) & 1) {
      uint16_t code = GetU16(cw + 2ull * vi++);
      if (code >= book->size())
        return bad("codeword " + std::to_string(code) + " is outside the codebook of " + std::to_string(book->size()));
      book->Decode(code, vec);
      for (uint32_t k = 0; k < kChildren; ++k) {
        uint8_t c[3];
        for (int ch = 0; ch < 3; ++ch) c[ch] = ClampByte(RgbChannel(prgb, ch) + 255.0 * vec[3 * k + ch]);
        rgb[k] = PackRgb(c[0], c[1], c[2]);
        child[k] = kLeaf;
      }
    } else {
      uint16_t mask = GetU16(masks + 2ull * ei);
      if (mask != 0 && static_cast<int>(level) >= max_level) return bad("refined node at the deepest level");
      const uint8_t* d = deltas + 48ull * ei;
      ++ei;
      for (uint32_t k = 0; k < kChildren; ++k) {
        rgb[k] = PackRgb(static_cast<uint8_t>(RgbChannel(prgb, 0) + d[3 * k]),
                         static_cast<uint8_t>(RgbChannel(prgb, 1) + d[3 * k + 1]),
                         static_cast<uint8_t>(RgbChannel(prgb, 2) + d[3 * k + 2]));
        child[k] = (mask >> k) & 1 ? kAbsent : kLeaf;
      }
    }
  }
  for (uint32_t q = first; q <= last; ++q) lev->pair_held[q] = 1;
  return Status::Ok();
}

}  // namespace

namespace {

// The model header's params and block codebook (book set when the params name one).
Status ParseChunkHeader(std::span<const uint8_t> header_message, TwoSphereParams* params, codec::VqCodebook* book,
                        bool* has_book) {
  codec::ModelHeader header;
  if (!header.ParseFromArray(header_message.data(), static_cast<int>(header_message.size())))
    return Status::Corruption("2SP model header does not parse");
  if (header.kind() != lf::model::MODEL_KIND_TWO_SPHERE)
    return Status::Corruption("model header kind is not 2SP");
  LF_ASSIGN_OR_RETURN(*params, ParseTwoSphereParams(header.params()));
  *has_book = false;
  if (params->block_codebook() >= 0) {
    if (params->block_codebook() >= header.codebooks_size())
      return Status::Corruption("2SP params name block codebook " + std::to_string(params->block_codebook()) +
                                " but the header has " + std::to_string(header.codebooks_size()));
    auto b = codec::VqCodebook::FromProto(header.codebooks(params->block_codebook()));
    if (!b.ok()) return b.status().WithContext("2SP block codebook");
    *book = std::move(b).value();
    if (book->dimension() != kBlockDimension)
      return Status::Corruption("2SP block codebook has dimension " + std::to_string(book->dimension()) + ", not 48");
    *has_book = true;
  }
  return Status::Ok();
}

// Points the refined nodes of `upm` at their children in `lev` (the next
// level), kAbsent for pairs `lev` does not hold.
void LinkLevel(TwoSphereModel::Level* upm, const TwoSphereModel::Level& lev) {
  for (uint32_t q = 0; q < kTopPairs; ++q) {
    if (!upm->pair_held[q]) continue;
    uint64_t next = lev.pair_start[q];
    for (uint64_t i = upm->pair_start[q]; i < upm->pair_start[q + 1]; ++i) {
      if (upm->child[i] == kLeaf) continue;
      if (lev.pair_held[q]) {
        upm->child[i] = static_cast<uint32_t>(next);
        next += 16;
      } else {
        upm->child[i] = kAbsent;
      }
    }
  }
}

// Nodes of pair q at a level whose level above is `up` (null: level 0): 1 at
// level 0, 16 per refined node of q above.
uint64_t PairNodes(const TwoSphereModel::Level* up, uint32_t q) {
  if (!up) return 1;
  uint64_t n = 0;
  for (uint64_t i = up->pair_start[q]; i < up->pair_start[q + 1]; ++i) n += up->child[i] != kLeaf ? 16 : 0;
  return n;
}

// Adds the chunks of `chunks` at base's last level L (partial: some pairs not
// held) to it, in pair order, and relinks level L - 1; the other chunks are
// left in *chunks. REQUIRES: levels 0 .. L-1 complete, L >= 1.
Status MergeIntoLastLevel(const codec::VqCodebook* bookp, std::vector<RawChunk>* chunks, TwoSphereModel* mp) {
  TwoSphereModel& m = *mp;
  const uint32_t L = static_cast<uint32_t>(m.levels_held() - 1);
  std::vector<RawChunk> same, rest;
  for (auto& c : *chunks) (c.info.level == L ? same : rest).push_back(std::move(c));
  *chunks = std::move(rest);
  if (same.empty()) return Status::Ok();
  std::sort(same.begin(), same.end(), [](const RawChunk& a, const RawChunk& b) { return a.info.key < b.info.key; });
  const TwoSphereModel::Level& old = m.levels[L];
  const TwoSphereModel::Level* up = &m.levels[L - 1];
  // Each new chunk decoded on its own; where its pairs begin in it.
  std::vector<TwoSphereModel::Level> fresh(same.size());
  std::vector<uint32_t> owner(kTopPairs, UINT32_MAX);  // pair -> index in `same`
  std::vector<uint64_t> at(kTopPairs, 0);              // pair -> first node in its chunk's level
  for (size_t k = 0; k < same.size(); ++k) {
    const RawChunk& rc = same[k];
    uint32_t first = static_cast<uint32_t>(rc.info.key >> 32), last = static_cast<uint32_t>(rc.info.key);
    if (first > last || last >= kTopPairs) return Status::Corruption(ChunkName(rc.info) + ": pair range outside 0..3599");
    for (uint32_t q = first; q <= last; ++q) {
      if (old.pair_held[q] || owner[q] != UINT32_MAX)
        return Status::Corruption(ChunkName(rc.info) + ": overlaps pairs level " + std::to_string(L) + " already holds");
      owner[q] = static_cast<uint32_t>(k);
    }
    fresh[k].pair_held.assign(kTopPairs, 0);
    LF_RETURN_IF_ERROR(DecodeChunkInto(rc, m.max_level(), up, bookp, &fresh[k]));
    uint64_t off = 0;
    for (uint32_t q = first; q <= last; ++q) {
      at[q] = off;
      off += PairNodes(up, q);
    }
  }
  TwoSphereModel::Level merged;
  merged.pair_held = old.pair_held;
  merged.pair_start.assign(kTopPairs + 1, 0);
  uint64_t total = old.rgb.size();
  for (const auto& f : fresh) total += f.rgb.size();
  if (total >= kAbsent) return Status::ResourceExhausted("level " + std::to_string(L) + ": more than 2^32 - 2 nodes");
  merged.rgb.reserve(total);
  merged.child.reserve(total);
  for (uint32_t q = 0; q < kTopPairs; ++q) {
    merged.pair_start[q] = merged.rgb.size();
    if (old.pair_held[q]) {
      merged.rgb.insert(merged.rgb.end(), old.rgb.begin() + old.pair_start[q], old.rgb.begin() + old.pair_start[q + 1]);
      merged.child.insert(merged.child.end(), old.child.begin() + old.pair_start[q],
                          old.child.begin() + old.pair_start[q + 1]);
    } else if (owner[q] != UINT32_MAX) {
      const auto& f = fresh[owner[q]];
      const uint64_t n = PairNodes(up, q);
      merged.rgb.insert(merged.rgb.end(), f.rgb.begin() + at[q], f.rgb.begin() + at[q] + n);
      merged.child.insert(merged.child.end(), f.child.begin() + at[q], f.child.begin() + at[q] + n);
      merged.pair_held[q] = 1;
    }
  }
  merged.pair_start[kTopPairs] = merged.rgb.size();
  m.levels[L] = std::move(merged);
  LinkLevel(&m.levels[L - 1], m.levels[L]);
  return Status::Ok();
}

// Decodes `chunks` into `m` from level m->levels_held() on (the levels before
// are complete: every pair held); level levels_held() - 1's child links are
// redone. The body of DecodeTwoSphereChunks.
Status DecodeLevelsInto(const codec::VqCodebook* bookp, std::vector<RawChunk> chunks, TwoSphereModel* mp,
                        int* pending) {
  TwoSphereModel& m = *mp;
  const int max_level = m.max_level();
  // Check table entries and order by (level, first pair).
  for (const auto& c : chunks) {
    uint32_t first = static_cast<uint32_t>(c.info.key >> 32), last = static_cast<uint32_t>(c.info.key);
    if (first > last || last >= kTopPairs)
      return Status::Corruption(ChunkName(c.info) + ": pair range outside 0..3599");
    if (c.info.level > static_cast<uint32_t>(max_level))
      return Status::Corruption(ChunkName(c.info) + ": level above the model's max_level " + std::to_string(max_level));
  }
  std::sort(chunks.begin(), chunks.end(), [](const RawChunk& a, const RawChunk& b) {
    return a.info.level != b.info.level ? a.info.level < b.info.level : a.info.key < b.info.key;
  });
  for (size_t i = 1; i < chunks.size(); ++i)
    if (chunks[i].info.level == chunks[i - 1].info.level &&
        (chunks[i].info.key >> 32) <= (chunks[i - 1].info.key & 0xFFFFFFFFu))
      return Status::Corruption(ChunkName(chunks[i].info) + ": overlaps " + ChunkName(chunks[i - 1].info));
  const int from = m.levels_held();
  if (!chunks.empty() && chunks.front().info.level < static_cast<uint32_t>(from))
    return Status::Corruption(ChunkName(chunks.front().info) + ": overlaps level " +
                              std::to_string(chunks.front().info.level) + ", already complete");
  // The deepest level held may have been linked to a level that is not in
  // the model: its refined nodes' children are absent until linked below.
  if (from > 0)
    for (uint32_t& c : m.levels[from - 1].child)
      if (c != kLeaf) c = kAbsent;
  size_t ci = 0;
  for (int l = from; l <= max_level; ++l) {
    TwoSphereModel::Level lev;
    lev.pair_held.assign(kTopPairs, 0);
    lev.pair_start.assign(kTopPairs + 1, 0);
    const TwoSphereModel::Level* up = l > 0 ? &m.levels[l - 1] : nullptr;
    bool any = false;
    uint32_t next_pair = 0;
    for (; ci < chunks.size() && chunks[ci].info.level == static_cast<uint32_t>(l); ++ci) {
      const RawChunk& rc = chunks[ci];
      uint32_t first = static_cast<uint32_t>(rc.info.key >> 32), last = static_cast<uint32_t>(rc.info.key);
      bool ready = true;
      if (up)
        for (uint32_t q = first; q <= last && ready; ++q) ready = up->pair_held[q] != 0;
      if (!ready) {
        if (pending) ++*pending;
        continue;
      }
      for (; next_pair <= first; ++next_pair) lev.pair_start[next_pair] = lev.rgb.size();
      LF_RETURN_IF_ERROR(DecodeChunkInto(rc, max_level, up, bookp, &lev));
      if (lev.rgb.size() >= kAbsent)
        return Status::ResourceExhausted(ChunkName(rc.info) + ": more than 2^32 - 2 nodes in a level");
      for (uint32_t q = first + 1; q <= last; ++q) {
        // Nodes per pair inside the chunk: 1 at level 0, 16 per refined parent.
        uint64_t n = 1;
        if (up) {
          n = 0;
          for (uint64_t i = up->pair_start[q - 1]; i < up->pair_start[q]; ++i) n += up->child[i] != kLeaf ? 16 : 0;
        }
        lev.pair_start[q] = lev.pair_start[q - 1] + n;
      }
      next_pair = last + 1;
      any = true;
    }
    for (; next_pair <= kTopPairs; ++next_pair) lev.pair_start[next_pair] = lev.rgb.size();
    if (l == 0) {
      bool complete = any;
      for (uint32_t q = 0; q < kTopPairs && complete; ++q) complete = lev.pair_held[q] != 0;
      if (!complete) {  // the roots are needed as a whole
        for (; ci < chunks.size(); ++ci) if (pending) ++*pending;
        if (pending && any) ++*pending;
        return Status::Ok();
      }
    }
    if (!any) {
      for (; ci < chunks.size(); ++ci) if (pending) ++*pending;
      break;
    }
    // Link the level above to this one.
    if (up) LinkLevel(&m.levels[l - 1], lev);
    m.levels.push_back(std::move(lev));
  }
  return Status::Ok();
}

}  // namespace

StatusOr<TwoSphereModel> DecodeTwoSphereChunks(std::span<const uint8_t> header_message, std::vector<RawChunk> chunks,
                                               int* pending) {
  if (pending) *pending = 0;
  TwoSphereModel m;
  codec::VqCodebook book;
  bool has_book = false;
  LF_RETURN_IF_ERROR(ParseChunkHeader(header_message, &m.params, &book, &has_book));
  m.background_rgb = m.params.background_rgb() & 0xFFFFFFu;
  LF_RETURN_IF_ERROR(DecodeLevelsInto(has_book ? &book : nullptr, std::move(chunks), &m, pending));
  return m;
}

int CompleteLevelCount(const TwoSphereModel& m) {
  int k = 0;
  for (const auto& lev : m.levels) {
    if (lev.pair_held.size() != kTopPairs) break;
    bool whole = true;
    for (uint32_t q = 0; q < kTopPairs && whole; ++q) whole = lev.pair_held[q] != 0;
    if (!whole) break;
    ++k;
  }
  return k;
}

TwoSphereModel ExtendableLevels(const TwoSphereModel& m) {
  TwoSphereModel out;
  out.params = m.params;
  out.background_rgb = m.background_rgb;
  const int k = std::min(CompleteLevelCount(m) + 1, m.levels_held());
  out.levels.assign(m.levels.begin(), m.levels.begin() + k);
  if (k > 0)
    for (uint32_t& c : out.levels.back().child)
      if (c != kLeaf) c = kAbsent;
  return out;
}

TwoSphereModel CompleteLevels(const TwoSphereModel& m) {
  TwoSphereModel out;
  out.params = m.params;
  out.background_rgb = m.background_rgb;
  const int k = CompleteLevelCount(m);
  out.levels.assign(m.levels.begin(), m.levels.begin() + k);
  return out;
}

StatusOr<TwoSphereModel> ExtendTwoSphereChunks(std::span<const uint8_t> header_message, TwoSphereModel base,
                                               std::vector<RawChunk> chunks, int* pending) {
  if (pending) *pending = 0;
  TwoSphereParams params;
  codec::VqCodebook book;
  bool has_book = false;
  LF_RETURN_IF_ERROR(ParseChunkHeader(header_message, &params, &book, &has_book));
  if (params.SerializeAsString() != base.params.SerializeAsString())
    return Status::InvalidArgument("2SP extend: the base model's params differ from the header's");
  if (base.levels_held() > base.max_level() + 1)
    return Status::InvalidArgument("2SP extend: the base model has more levels than params.max_level + 1");
  const int whole = CompleteLevelCount(base);
  if (whole < base.levels_held() - 1)
    return Status::InvalidArgument("2SP extend: level " + std::to_string(whole) +
                                   " of the base model is not complete and not its last");
  for (const auto& lev : base.levels)
    if (lev.pair_start.size() != kTopPairs + 1 || lev.child.size() != lev.rgb.size() ||
        lev.pair_held.size() != kTopPairs || lev.pair_start[kTopPairs] != lev.rgb.size())
      return Status::InvalidArgument("2SP extend: the base model's levels are malformed");
  if (whole == 0 && base.levels_held() > 0)
    return Status::InvalidArgument("2SP extend: level 0 of the base model is not complete");
  if (whole == base.levels_held() - 1 && whole > 0)
    LF_RETURN_IF_ERROR(MergeIntoLastLevel(has_book ? &book : nullptr, &chunks, &base));
  LF_RETURN_IF_ERROR(DecodeLevelsInto(has_book ? &book : nullptr, std::move(chunks), &base, pending));
  return base;
}

StatusOr<TwoSphereModel> DecodeTwoSphere(const codec::ModelReader& reader, int max_levels) {
  if (reader.kind() != codec::ModelKind::kTwoSphere)
    return Status::InvalidArgument(reader.name() + ": not a 2SP model (kind " +
                                   codec::ModelKindName(reader.kind()) + ")");
  std::vector<RawChunk> chunks;
  for (const auto& info : reader.chunks()) {
    if (max_levels >= 0 && static_cast<int>(info.level) >= max_levels) continue;
    auto raw = reader.ReadChunk(info.index);
    if (!raw.ok()) return raw.status();
    chunks.push_back(RawChunk{info, std::move(raw).value()});
  }
  auto m = DecodeTwoSphereChunks(reader.header_message(), std::move(chunks));
  if (!m.ok()) return m.status().WithContext(reader.name());
  return m;
}

StatusOr<std::vector<uint8_t>> RecodeTwoSphereFile(const codec::ModelReader& r, uint32_t coding, int zstd_level,
                                                   int threads) {
  if (r.kind() != codec::ModelKind::kTwoSphere)
    return Status::InvalidArgument(r.name() + ": not a 2SP model (kind " + codec::ModelKindName(r.kind()) + ")");
  codec::ModelHeader header = r.header();
  auto params = ParseTwoSphereParams(header.params());
  if (!params.ok()) return params.status().WithContext(r.name());
  uint32_t codebook_size = 0;
  if (params->block_codebook() >= 0) {
    if (params->block_codebook() >= header.codebooks_size())
      return Status::Corruption(r.name() + ": 2SP params name a block codebook the header does not hold");
    auto book = codec::VqCodebook::FromProto(header.codebooks(params->block_codebook()));
    if (!book.ok()) return book.status().WithContext(r.name() + ": 2SP block codebook");
    codebook_size = book->size();
  }
  params->set_format_version(coding == kTwoSphereCodingSmaller ? kTwoSphereFormatVersion : coding);
  header.set_params(params->SerializeAsString());
  const auto& infos = r.chunks();
  std::vector<std::vector<uint8_t>> coded(infos.size());
  std::vector<Status> errors(infos.size());
  ParallelFor(static_cast<int64_t>(infos.size()), threads, [&](int64_t i) {
    auto raw = r.ReadChunk(infos[i].index);
    if (!raw.ok()) {
      errors[i] = raw.status();
      return;
    }
    auto c = RecodeTwoSphereChunk(*raw, codebook_size, coding, zstd_level);
    if (c.ok())
      coded[i] = std::move(c).value();
    else
      errors[i] = c.status().WithContext(r.name() + ": " + ChunkName(infos[i]));
  }, 1);
  for (const Status& e : errors) LF_RETURN_IF_ERROR(e);
  codec::ModelWriter w(codec::ModelKind::kTwoSphere);
  for (size_t i = 0; i < infos.size(); ++i)
    LF_RETURN_IF_ERROR(w.AddChunk(infos[i].level, infos[i].key, coded[i], zstd_level));
  const std::string hb = header.SerializeAsString();
  return w.FinishToBytes(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(hb.data()), hb.size()));
}

StatusOr<TwoSphereModel> LoadTwoSphere(const std::string& path, int max_levels) {
  LF_ASSIGN_OR_RETURN(codec::ModelReader r, codec::ModelReader::Open(path));
  return DecodeTwoSphere(r, max_levels);
}

}  // namespace lf::model
