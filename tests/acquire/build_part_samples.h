// Small synthetic build parts (common/acquire/build_part.h) for the part
// decoder's tests and its fuzz target's seeds: a 2SP part of one tree (pair 7
// of 3600 shards, levels 0..1, its root refined) and an SPP part of root face
// 3 of 20 with its three corner children (level 1).
#pragma once

#include <vector>

#include "common/acquire/build_part.h"
#include "common/geometry/patch_id.h"

namespace lf::testing {

inline BuildPartInfo SampleInfo(const char* command, uint32_t shard, uint32_t shards) {
  BuildPartInfo i;
  i.command = command;
  i.args = {"--scene", "cube", "--level", "1"};
  i.scene = "cube";
  i.scene_fingerprint = "0123456789abcdef";
  i.shard = shard;
  i.shards = shards;
  std::tie(i.first, i.end) = ShardRange(shard, shards, BuildRoots(command));
  i.max_level = 1;
  i.transform.center = glm::dvec3(0.25, -0.5, 1.0 / 3.0);
  i.transform.scale = 0.7;
  i.background = glm::vec3(0.1f, 0.2f, 0.3f);
  i.bound_spheres = 3;
  i.triangles = 12;
  return i;
}

inline BuildPart SampleTwoSpherePart() {
  BuildPart p;
  p.info = SampleInfo("2sp", 7, 3600);
  TwoSphereTree t;
  t.rgb = {{0x102030}, std::vector<uint32_t>(16)};
  for (uint32_t k = 0; k < 16; ++k) t.rgb[1][k] = 0x010101 * k;
  t.child = {{0}, std::vector<uint32_t>(16, model::kLeaf)};
  t.rays = 64;
  t.evaluated = 1;
  t.culled = 2;
  p.trees = {t};
  return p;
}

inline BuildPart SampleSppPart() {
  BuildPart p;
  p.info = SampleInfo("spp", 3, 20);
  geometry::PatchId root = geometry::PatchId::FromFace(3);
  std::vector<geometry::PatchId> ids = {root, root.Child(1), root.Child(2), root.Child(3)};
  for (size_t k = 0; k < ids.size(); ++k) {
    SppOwnerRecord r;
    r.id = ids[k].id();
    r.depth_rms = 0.01 * k;
    r.parallax_err2 = 0.5 + k;
    r.stats.raw = 1000 + k;
    r.stats.chunk = 40 + k;
    r.stats.coding_layers[1] = 1;
    r.stats.depth_error_layers[0] = 1;
    r.stats.depth_max_error = 0.25;
    r.payload = std::vector<uint8_t>(40 + k, static_cast<uint8_t>(k + 1));
    p.owners.push_back(r);
  }
  return p;
}

}  // namespace lf::testing
