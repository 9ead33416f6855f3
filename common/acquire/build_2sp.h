// Building a 2SP light field (common/model/two_sphere.h) by ray tracing.
//
// One tree per ordered pair of top-level patches (3,600). A node is a pair of
// patches at the same level; its colour is the mean radiance of the lines
// entering the sphere through its src patch and leaving through its dst patch.
// Evaluating a node traces, for each of its 16 children, K lines between
// uniformly distributed points of the child's two spherical triangles (Arvo's
// area-preserving map, Latin-hypercube stratified over the 4 dimensions; each
// line is traced from its src point towards its dst point, i.e. the colour an
// eye looking along it sees). The node grows the 16 children when their
// weighted-YUV variance (sRGB-encoded values, weights 1, 0.5, 0.5 for Y, U, V)
// exceeds the threshold; either way its colour is the mean of its children's
// (a leaf: of the 16K evaluation rays; a refined node: of its children's final
// colours, so every interior node is the exact average of its subtree, the
// mip-map pre-filter the renderer relies on). Level-max nodes carry K rays.
//
// Culling: the scene's geometry is covered by a few bounding spheres (analytic
// spheres, plus Welzl spheres of up to 32 spatial clusters of triangles). The
// lines of a node lie in the capsule around the chord between its patches'
// centres with radius max(patch radii); a node whose capsule misses every bound
// sphere can only see the background: it becomes a background leaf and no ray
// is traced for it or below it.
//
// Determinism: each node's rays come from a generator seeded by a hash of
// (seed, level, src, dst), and trees are built independently, so the model is
// the same for a seed whatever the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "common/acquire/tracer.h"
#include "common/geometry/sphere.h"
#include "common/model/two_sphere.h"
#include "common/util/status.h"

namespace lf {

struct TwoSphereBuildOptions {
  int max_level = 3;              // 0 .. model::kMaxTwoSphereLevel
  double threshold = 2e-4;        // weighted-YUV variance; >= 0, may be +inf
  uint32_t rays_per_pair = 4;     // K, 1 .. kMaxRaysPerPair
  uint64_t seed = 1;
  int threads = 0;                // 0: all cores
  bool cull = true;               // bounds test (off: every pair is traced)
  bool quiet = false;             // no progress output
  double weight_y = 1.0, weight_u = 0.5, weight_v = 0.5;
};
inline constexpr uint32_t kMaxRaysPerPair = 4096;

struct TwoSphereBuildStats {
  uint64_t rays_traced = 0;
  uint64_t rays_uniform_equivalent = 0;  // K * 3600 * 16^max_level
  uint64_t nodes_evaluated = 0;          // nodes whose 16 children were traced
  uint64_t nodes_culled = 0;             // background leaves from the bounds test
  std::vector<uint64_t> nodes_per_level;
  uint32_t bound_spheres = 0;
  double seconds = 0;
};

// A sphere of the conservative bounds of a scene (unit coordinates).
struct BoundSphere {
  glm::dvec3 center{0.0};
  double radius = 0;
};
// Analytic spheres plus up to `clusters` Welzl spheres of triangle clusters
// (median splits on the longest axis).
std::vector<BoundSphere> SceneBoundSpheres(const Scene& scene, int clusters = 32);
// True if no line between a point of patch `a` and a point of patch `b` can
// meet any of `bounds` (conservative: false when unsure).
bool PairMissesBounds(const geometry::Corners& a, const geometry::Corners& b,
                      const std::vector<BoundSphere>& bounds);

// Arvo's map from [0,1]^2 to the spherical triangle (uniform by solid angle).
// Small triangles (solid angle < 1e-12) use the planar map, normalised.
glm::dvec3 SampleSphericalTriangle(const geometry::Corners& c, double u1, double u2);

// The level the paper's rule gives for a view `display_size` pixels across in
// which the sphere fills the view: the smallest level whose visible hemisphere
// (30 * 4^L patches) gives at most 2.5 pixels per patch (300 -> 5, 600 -> 6).
int LevelForDisplaySize(int display_size);

// Builds the trees. InvalidArgument on options out of range (naming them).
StatusOr<model::TwoSphereModel> BuildTwoSphere(const Tracer& tracer, const TwoSphereBuildOptions& options,
                                               TwoSphereBuildStats* stats);

// Sharded builds (lfbuild 2sp --shard I/N, lfbuild merge; docs/sharding.md):
// the trees of the 3,600 top-level pairs are independent, so a shard builds a
// range of them and the merge assembles the model from all 3,600 (then codes
// it: the VQ codebook is trained over the whole model). BuildTwoSphere ==
// AssembleTwoSphere(BuildTwoSphereTrees(0, 3600)).
struct TwoSphereTree {                              // one top-level pair's tree
  std::vector<std::vector<uint32_t>> rgb, child;  // per level: sRGB colour, first child (tree-local) or kLeaf
  uint64_t rays = 0, evaluated = 0, culled = 0;
};
struct TwoSphereSceneInfo {  // what the model needs of the scene besides the trees
  uint32_t bound_spheres = 0;
  glm::vec3 background{0.0f};  // linear
};
// The trees of pairs [first_pair, end_pair) in order; `info` (optional) gets the scene's part.
StatusOr<std::vector<TwoSphereTree>> BuildTwoSphereTrees(const Tracer& tracer, const TwoSphereBuildOptions& options,
                                                         uint32_t first_pair, uint32_t end_pair,
                                                         TwoSphereSceneInfo* info);
// The model of all 3,600 trees (pair order). InvalidArgument when the count
// or a tree's level count is wrong. stats->seconds is left 0.
StatusOr<model::TwoSphereModel> AssembleTwoSphere(std::vector<TwoSphereTree> trees, const TwoSphereBuildOptions& options,
                                                  const TwoSphereSceneInfo& info, TwoSphereBuildStats* stats);

}  // namespace lf
