// Parts of a sharded model build (lfbuild 2sp|spp --shard I/N -o PART, then
// lfbuild merge PART... -o OUT; docs/sharding.md).
//
//   BuildPart p;  p.info = ...;  p.trees = BuildTwoSphereTrees(...);
//   LF_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, EncodeBuildPart(p));
//   LF_ASSIGN_OR_RETURN(BuildPart q, DecodeBuildPart(std::move(bytes), "a.part"));
//   LF_RETURN_IF_ERROR(CheckPartsBelongTogether(parts, names));
//
// File: the 8 bytes "LFBPART1", then a model file container (common/codec/
// FORMAT.md: checksummed header, chunk table, CRC-32C per chunk). The magic
// keeps a part from being taken for a model. The container's ModelHeader has
// the model's kind, name "lfbuild part", the scene's bounds centre and
// transform scale (the exact doubles), max_level, and build_json = the part's
// metadata: {"lfbuild_part": 1, "command", "args", "scene_fingerprint",
// "shard", "shards", "first", "end", "background": [r, g, b], "bound_spheres",
// "triangles"}. Chunks (level, key, payload), little-endian:
//   2sp: one per top-level pair p in [first, end): level 0, key p; payload
//        u64 rays, u64 evaluated, u64 culled, u32 levels (= max_level + 1),
//        then per level u32 count, count x u32 sRGB, count x u32 first child
//        (tree-local; the k-th refined node's is 16 k) or kLeaf.
//   spp: one per image owner of the uniform hierarchy under root faces
//        [first, end), in (level, dense index) order: level, key = PatchId;
//        payload 248 bytes of f64 depth_rms, f64 parallax_err2, the chunk
//        statistics (u64 and f64 fields, SppChunkStats order), then the model
//        chunk's raw bytes.
// Every decoding error is Corruption naming the part and what is wrong.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/acquire/build_2sp.h"
#include "common/acquire/build_spp.h"
#include "common/acquire/scene.h"
#include "common/util/status.h"

namespace lf {

inline constexpr char kBuildPartMagic[8] = {'L', 'F', 'B', 'P', 'A', 'R', 'T', '1'};
inline constexpr uint32_t kMaxBuildShards = 1u << 20;
inline constexpr size_t kMaxBuildPartArgs = 256;

struct BuildPartInfo {
  std::string command;            // "2sp" or "spp"
  std::vector<std::string> args;  // the build's flags (see CanonicalBuildArgs in server/lfbuild/shard.h)
  std::string scene;              // the --scene value
  std::string scene_fingerprint;  // SceneFingerprint of the loaded scene
  uint32_t shard = 0, shards = 1;
  uint32_t first = 0, end = 0;    // ShardRange(shard, shards, roots): 2sp pairs, spp root faces
  int max_level = 0;              // 2sp: tree levels - 1; spp: the uniform level
  SceneTransform transform;
  glm::vec3 background{0.0f};     // linear
  uint32_t bound_spheres = 0;     // 2sp
  uint64_t triangles = 0;
};

struct BuildPart {
  BuildPartInfo info;
  std::vector<TwoSphereTree> trees;    // 2sp: end - first trees, pair order
  std::vector<SppOwnerRecord> owners;  // spp: (level, dense) order
};

// The number of roots a command shards over: 3600 top-level pairs (2sp), 20 faces (spp).
uint32_t BuildRoots(const std::string& command);
// Shard I of N of `roots` roots: [roots * I / N, roots * (I + 1) / N) (empty when N > roots for some I).
std::pair<uint32_t, uint32_t> ShardRange(uint32_t shard, uint32_t shards, uint32_t roots);

// 16 hex digits: a 64-bit FNV-1a hash of everything of the loaded scene that
// the build reads (geometry, materials, textures, lights, background, transform).
std::string SceneFingerprint(const Scene& scene);

StatusOr<std::vector<uint8_t>> EncodeBuildPart(const BuildPart& part);
// Checks everything (magic, container, metadata, every chunk's structure).
StatusOr<BuildPart> DecodeBuildPart(std::vector<uint8_t> bytes, const std::string& name);

// InvalidArgument naming the parts and the problem: different commands,
// flags, scenes (fingerprints) or shard counts; a shard missing or given twice.
// names[i] is parts[i]'s file name. REQUIRES: names.size() == parts.size().
Status CheckPartsBelongTogether(const std::vector<BuildPart>& parts, const std::vector<std::string>& names);

}  // namespace lf
