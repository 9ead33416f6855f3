// The two-sphere (2SP) light-field model in memory: one tree per ordered pair
// of top-level patches of the 60-face generator (common/geometry/sphere.h),
// 3,600 trees. A node at level L is a pair (src patch, dst patch) of level-L
// patches and holds the mean colour of the lines entering the sphere through
// src and leaving through dst; its 16 children are the pairs of their children,
// child c = 4 * src_slot + dst_slot (slots of common/geometry/patch_id.h).
//
// Storage (the same for a fresh build and a decoded, possibly partial, model):
// level by level, breadth first across all trees. levels[L].rgb lists the
// level's nodes pair by pair (pair = src_face * 60 + dst_face), within a pair
// in the order of their refined parents, each parent's 16 children in child
// order. levels[L].child[i] is the index in levels[L+1] of node i's first child
// (its children are child[i] .. child[i] + 15), kLeaf for a leaf, kAbsent for a
// refined node whose children are not held (a progressive prefix, or a chunk
// not yet received). pair_start[p] .. pair_start[p+1] are pair p's nodes; a
// pair not held at a level has an empty range and pair_held[p] == 0.
//
// Colours are 8-bit sRGB-encoded RGB packed as r | g << 8 | b << 16.
//
// Lookup (the renderer's inner loop, no allocation): Lookup() descends from the
// root of a pair towards (src, dst) and stops at a leaf, at a node whose
// children are absent, or at `max_level`.
//
// Codec (TWO_SPHERE_FORMAT.md): EncodeTwoSphere turns a model into chunk
// payloads (hierarchical 4x4 VQ + explicit groups), DecodeTwoSphere* builds a
// model from a file or from any set of decoded chunks. Every decoder error is a
// Status::Corruption naming the chunk (index, level, pairs) and the problem.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/codec/model_file.h"
#include "common/codec/vq.h"
#include "common/geometry/patch_id.h"
#include "common/model/two_sphere.pb.h"
#include "common/model/two_sphere_format.h"
#include "common/util/status.h"

namespace lf::model {

inline uint32_t PackRgb(uint8_t r, uint8_t g, uint8_t b) {
  return uint32_t{r} | (uint32_t{g} << 8) | (uint32_t{b} << 16);
}
inline uint8_t RgbChannel(uint32_t rgb, int c) { return static_cast<uint8_t>(rgb >> (8 * c)); }

struct TwoSphereModel {
  struct Level {
    std::vector<uint32_t> rgb;         // packed sRGB8 per node
    std::vector<uint32_t> child;       // first child in the next level, kLeaf or kAbsent
    std::vector<uint64_t> pair_start;  // kTopPairs + 1 offsets into rgb/child
    std::vector<uint8_t> pair_held;    // kTopPairs flags
    size_t size() const { return rgb.size(); }
  };

  TwoSphereParams params;
  std::vector<Level> levels;  // levels.size() - 1 = deepest level held (may be < max_level)
  uint32_t background_rgb = 0;

  int max_level() const { return static_cast<int>(params.max_level()); }
  int levels_held() const { return static_cast<int>(levels.size()); }
  uint64_t node_count() const;
  std::vector<uint64_t> NodesPerLevel() const;

  // The node reached by descending from the root of (src, dst)'s top-level
  // pair towards (src, dst): it stops at a leaf, at a node whose children are
  // not held, at min(src.level(), dst.level()) or at `max_level`, whichever
  // comes first. Returns the node's packed colour (background_rgb when no level
  // is held). REQUIRES: src, dst valid 2SP patch ids.
  uint32_t Lookup(geometry::PatchId src, geometry::PatchId dst, int max_level) const {
    if (levels.empty()) return background_rgb;
    const int sl = src.level(), dl = dst.level();
    int depth = sl < dl ? sl : dl;
    if (max_level < depth) depth = max_level;
    const int held = static_cast<int>(levels.size()) - 1;
    if (held < depth) depth = held;
    uint32_t idx = static_cast<uint32_t>(src.face() * kTopFaces2sp + dst.face());
    const uint64_t so = src.index() - geometry::PatchId::FirstIndex(sl);
    const uint64_t dof = dst.index() - geometry::PatchId::FirstIndex(dl);
    int l = 0;
    for (; l < depth; ++l) {
      uint32_t c = levels[l].child[idx];
      if (c >= kAbsent) break;
      // Slot at depth l+1: base-4 digit l+1 (most significant first) of the
      // Fekete offset (patch_id.h: children of q are 4q+1+slot).
      uint32_t ss = static_cast<uint32_t>((so >> (2 * (sl - l - 1))) & 3);
      uint32_t ds = static_cast<uint32_t>((dof >> (2 * (dl - l - 1))) & 3);
      idx = c + 4 * ss + ds;
    }
    return levels[l].rgb[idx];
  }
};

}  // namespace lf::model

namespace lf::model {

// ---- Codec ------------------------------------------------------------------

struct TwoSphereEncodeOptions {
  uint32_t codebook_size = 4096;   // 0: no VQ (every group explicit)
  uint64_t seed = 1;
  int threads = 0;
  int zstd_level = 19;
  uint32_t target_chunk_raw_bytes = kTargetChunkRawBytes;
  uint64_t max_training_vectors = 1u << 16;
  // Chunk coding (TWO_SPHERE_FORMAT.md): kTwoSphereFormatPlain (1, bytes),
  // kTwoSphereFormatStreams (2, streams) or kTwoSphereCodingSmaller (the
  // default: per chunk, coding 2 unless coding 1 is smaller after zstd).
  uint32_t chunk_coding = kTwoSphereCodingSmaller;
};

struct TwoSphereEncodeStats {
  uint64_t vq_groups = 0, explicit_groups = 0;
  uint64_t raw_payload_bytes = 0;    // sum of chunk payloads before zstd (in the chosen coding)
  uint64_t plain_payload_bytes = 0;  // the same in coding 1 (plain)
  uint64_t codebook_bytes = 0;     // the serialized codebook in the header
  uint32_t codebook_entries = 0;
  double vq_rmse = 0;              // on the VQ-coded children, 8-bit units
};

struct EncodedChunk {
  uint32_t level = 0;
  uint32_t first_pair = 0, last_pair = 0;  // inclusive
  std::vector<uint8_t> payload;            // raw (before zstd)
  uint64_t key() const { return (uint64_t{first_pair} << 32) | last_pair; }
};

struct TwoSphereEncoded {
  std::vector<EncodedChunk> chunks;  // transmission order: level ascending, pairs ascending
  lf::model::Codebook codebook;      // set when VQ was used (block_codebook >= 0)
  bool has_codebook = false;
  TwoSphereEncodeStats stats;
};

// Encodes a complete model (every pair held at every level; colours exact).
// Sets nothing in `model`; the decoded result is what DecodeTwoSphere gives.
StatusOr<TwoSphereEncoded> EncodeTwoSphere(const TwoSphereModel& model,
                                           const TwoSphereEncodeOptions& options);

// Re-codes one raw chunk payload (coding 1 or 2) into `coding` (1 or 2): the
// decoded nodes are the same. `codebook_size`: entries of the model's block
// codebook (0: none). Corruption on a malformed payload (header, counts, body,
// a codeword outside the codebook); the pair range and the counts against the
// level above are checked by the decoder, not here. Deterministic.
// kTwoSphereCodingSmaller: coding 2 unless zstd at `zstd_level` makes the
// coding-1 payload smaller than the coding-2 one (streams lose to zstd on long
// repeats across channels, e.g. flat synthetic colours).
StatusOr<std::vector<uint8_t>> RecodeTwoSphereChunk(std::span<const uint8_t> payload, uint32_t codebook_size,
                                                    uint32_t coding, int zstd_level = 19);

// One raw (decompressed) chunk payload with its table entry.
struct RawChunk {
  codec::ChunkInfo info;
  std::vector<uint8_t> payload;
};

// Builds a (partial) model from the model header bytes and any set of decoded
// chunks: a streaming client's holdings. Chunks may come in any order; a
// level-L chunk whose pairs are not all held at level L-1 is kept out (counted
// in *pending, may be null). Errors (Corruption, naming the chunk): a bad
// header or params, a malformed payload, counts that disagree with the level
// above, overlapping chunks, a codeword outside the codebook.
StatusOr<TwoSphereModel> DecodeTwoSphereChunks(std::span<const uint8_t> header_message,
                                               std::vector<RawChunk> chunks, int* pending = nullptr);

// Levels 0 .. k-1 of `m` with every pair held: the k of its complete prefix.
int CompleteLevelCount(const TwoSphereModel& m);
// `m` cut to its complete prefix (a copy of those levels; params, background).
TwoSphereModel CompleteLevels(const TwoSphereModel& m);

// `m` cut to its complete prefix and the first incomplete level after it
// (a copy; the last level's child links cleared): what ExtendTwoSphereChunks
// extends by the chunks not in it.
TwoSphereModel ExtendableLevels(const TwoSphereModel& m);

// Continues DecodeTwoSphereChunks: `base` holds complete levels (every pair
// held at each) and possibly, as its last level, a partial one
// (ExtendableLevels or CompleteLevels of an earlier result); `chunks` are
// chunks of that partial level's missing pairs and of deeper levels. The
// result is DecodeTwoSphereChunks(header_message, base's chunks + chunks),
// node for node (tested), for the cost of the new chunks only (plus a copy of
// the partial level). InvalidArgument if base's params differ from the
// header's or a level before its last is incomplete; Corruption as
// DecodeTwoSphereChunks, and for a chunk at a level base holds completely or
// at pairs its partial level holds.
StatusOr<TwoSphereModel> ExtendTwoSphereChunks(std::span<const uint8_t> header_message, TwoSphereModel base,
                                               std::vector<RawChunk> chunks, int* pending = nullptr);

// The whole file (every chunk's CRC checked), or only its first `max_levels`
// levels (a progressive prefix; < 0: all).
StatusOr<TwoSphereModel> DecodeTwoSphere(const codec::ModelReader& reader, int max_levels = -1);
StatusOr<TwoSphereModel> LoadTwoSphere(const std::string& path, int max_levels = -1);

// The bytes of `r`'s model with every chunk re-coded into `coding` (1, 2 or
// kTwoSphereCodingSmaller, RecodeTwoSphereChunk; zstd at `zstd_level` where it
// is smaller) and params.format_version = the newest coding used; header, codebook and chunk order unchanged,
// so the decoded model is the same. Chunks are re-coded on `threads` threads;
// the bytes do not depend on the thread count.
StatusOr<std::vector<uint8_t>> RecodeTwoSphereFile(const codec::ModelReader& r, uint32_t coding, int zstd_level,
                                                   int threads = 0);

// Parses ModelHeader.params of a 2SP model.
StatusOr<TwoSphereParams> ParseTwoSphereParams(const std::string& params_bytes);

// 3 * 3600 * 16^L: 24-bit colour for every leaf of the uniform full tree of
// level L (the paper's 11.3 GB at level 5).
inline uint64_t RawFullBytes(int max_level) { return 3ull * kTopPairs << (4 * max_level); }
// Pure VQ of the uniform full tree: one 16-bit codeword per 4x4 block of
// leaves (the 3600 * 16^(L-1) parents of level L) plus the codebook.
inline uint64_t PureVqBytes(int max_level, uint64_t codebook_bytes) {
  if (max_level == 0) return RawFullBytes(0);
  return (2ull * kTopPairs << (4 * (max_level - 1))) + codebook_bytes;
}

}  // namespace lf::model
