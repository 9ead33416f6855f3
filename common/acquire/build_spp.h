// SPP builder: the pencil hierarchy of a scene, one orthographic Embree render
// per image-owning pencil, uniform or adaptive, coded into a model file
// (common/model/spp_model.h describes the model and its chunks).
//
//   SppBuildOptions o;  o.level = 3;  o.resolution = 96;  o.plane = SppPlane::kDepth;
//   LF_ASSIGN_OR_RETURN(SppBuildResult r, BuildSpp(tracer, o));
//   LF_RETURN_IF_ERROR(WriteFileAtomic("m.lfm", r.file));
//
// Image plane: for each pencil direction, the scene's points (mesh vertices,
// sphere outlines) are projected onto the plane orthogonal to it and the 2D
// axes are those of the minimum-area rectangle around their convex hull (a
// side of that rectangle lies on a hull edge: every edge is tried). The
// longer side gets `resolution` texels (one texel of margin each side), the
// shorter side as many square texels as it needs.
//
// Adaptive subdivision: the error of a pencil is its longitudinal error
// e = tan(angular radius) * RMS(depth - proxy depth) over its covered texels
// (the largest sideways displacement, in unit-sphere units, that a view
// direction inside the pencil sees between the true surface and the plane the
// pencil is drawn on); it is reported per level and is what `tolerance`
// compares (a leaf with e <= tolerance is not split). The order of splitting
// weighs that displacement by the image: priority = solid angle x tan^2(radius)
// x mean over texels of (|colour gradient| x |depth - proxy| / texel)^2, the
// squared colour error the parallax is expected to cause times the pencil's
// share of a view's pixels (displacement of a flat-coloured region costs
// nothing; silhouettes and texture edges do). Starting from the 20 roots, the
// leaves with the largest priority are split in batches of up to 64 (ties by
// id, so the result is the same for every thread count) until the leaf count
// would exceed max_pencils, no leaf above the tolerance is left, or the
// remaining leaves are at `level` (the depth limit).
//
// Anti-aliasing (texel_samples K > 1): each texel is the mean of K x K rays
// (see AcquireSppLayer); K = 1 is one ray through the texel centre.
//
// Deterministic: the file bytes depend only on the scene and the options (no
// timings or thread counts in the file).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/acquire/tracer.h"
#include "common/model/spp_model.h"
#include "common/util/status.h"

namespace lf {

struct SppBuildOptions {
  int level = 3;                 // uniform level, or the adaptive depth limit
  bool adaptive = false;
  uint64_t max_pencils = 0;      // adaptive leaf budget; 0 = 20 * 4^level
  double tolerance = 0.0;        // adaptive: leaves with error <= tolerance are not split
  int resolution = 96;           // texels along the image's longer axis
  int texel_samples = 1;         // K: K x K rays per texel (1..kSppMaxTexelSamples), see AcquireSppLayer
  model::SppPlane plane = model::SppPlane::kDepth;
  int layers = 3;                // multi only
  bool warp = true;              // code corner children against their warped parent
  int zstd_level = 9;            // image blobs (1..22)
  int quality = 0;               // 0 lossless; 1..100 lossy WebP colour (stencil, depth lossless)
  int max_error = 0;             // 0, or 1..32: near-lossless colour (exclusive with quality)
  double target_psnr = 0;        // 0, or 20..60 dB: rate target, per image the cheapest colour coding
                                 // whose covered PSNR reaches it (exclusive with quality, max_error)
  double depth_max_error = -1;   // texels along the pencil's direction: 0 lossless 16-bit depth,
                                 // (0, 8] bounded-error depth; -1 (default): lossless, or with
                                 // target_psnr chosen per image (model::kSppDepthAuto)
  int threads = 0;               // 0 = all cores
  bool progress = false;         // progress bar on stderr
  std::string name;              // model name in the header
  std::string scene;             // scene name or path in the header
};

struct SppBuildResult {
  std::vector<uint8_t> file;     // the whole model file
  nlohmann::json report;         // kind, pencils_per_level, images, bytes, errors...
};

inline constexpr int kSppMaxTexelSamples = 8;

// One layer of one pencil's orthographic render, as acquired (before coding).
struct SppAcquiredLayer {
  std::vector<uint8_t> rgb;       // width*height*3, sRGB 8-bit; 0 where not covered
  std::vector<uint8_t> stencil;   // width*height, 1 where coverage >= 1/2
  std::vector<float> z;           // width*height, depth along dir where covered, else +inf
  std::vector<float> coverage;    // width*height, fraction of the K*K rays that hit
};

// Renders one layer of a pencil's image: rays along -frame.dir starting at
// depth z_start (z = z_start - hit distance). With K = texel_samples, texel
// (i, j) gets K x K rays at the centres of its K x K sub-squares (a regular
// stratified grid: deterministic, no jitter noise for the lossless coders to
// pay for, the same pattern as the ground truth's supersampling; K = 1 is the
// texel centre, exactly the one-ray render). Per texel:
//   coverage = hits / K^2; stencil = coverage >= 1/2 (the stencil is one bit,
//     and the renderer's silhouette is the 0.5 contour of the bilinear stencil).
//   colour = mean radiance of ALL K^2 rays, misses contributing the background
//     (linear, then sRGB): the anti-aliased orthographic image. The renderer
//     samples uncovered texels as the background, so a covered silhouette texel
//     already holding its (1 - coverage) share of background makes the
//     reprojected edge the box-filtered one; a hit-only mean would draw every
//     covered edge texel at full foreground and lose the texels below 1/2 to
//     the background, i.e. a hard edge again, only moved to the 0.5 contour.
//     Measured (docs/spp-eval.md): duck, level 3, 128 texels, K = 2, the
//     all-ray mean is 0.18-0.34 dB above the hit-only mean for every kernel,
//     with and without depth correction.
//   depth = mean depth of the NEAREST cluster of hits: the hits within 4 texels
//     (the renderer's heightfield wall threshold) of the nearest hit. A mean
//     over two surfaces far apart would be a phantom surface between them that
//     reprojection would draw in mid-air; the nearer one is what occludes the
//     texel's other rays and whose silhouette the neighbouring views see move.
SppAcquiredLayer AcquireSppLayer(const Tracer& tracer, const model::SppFrame& frame, double z_start, int texel_samples);

// Checks the options (InvalidArgument naming the flag) without building.
Status ValidateSppOptions(const SppBuildOptions& o);

StatusOr<SppBuildResult> BuildSpp(const Tracer& tracer, const SppBuildOptions& options);

// Sharded builds (lfbuild spp --shard I/N, lfbuild merge; docs/sharding.md).
// A uniform hierarchy splits into whole subtrees under its 20 root pencils: a
// chunk is coded against its ancestors' images only, so a shard renders and
// codes the image owners under root faces [first_face, end_face) alone, and
// the merge assembles the file from every shard's records, byte for byte the
// file BuildSpp writes with the same options. Adaptive builds choose their
// splits over all pencils at once and are not sharded.
inline constexpr int kSppRootFaces = 20;

struct SppOwnerRecord {        // one image-owning pencil, coded
  uint64_t id = 0;             // its PatchId value
  double depth_rms = 0;        // layer 0 against its proxy (RenderedPencil)
  double parallax_err2 = 0;
  model::SppChunkStats stats;  // of its chunk (webp_quality is not needed after coding)
  std::vector<uint8_t> payload;  // the model chunk's raw bytes
};
struct SppSceneInfo {          // what the file needs of the scene besides the records
  SceneTransform transform;
  glm::vec3 background{0.0f};
};

// The owners under root faces [first_face, end_face) in render order (level,
// then dense index). InvalidArgument for --adaptive or a face range outside 0..20.
StatusOr<std::vector<SppOwnerRecord>> BuildSppShard(const Tracer& tracer, const SppBuildOptions& options,
                                                    int first_face, int end_face);
// The file from every owner of the uniform hierarchy (any order). InvalidArgument
// naming the pencil when one is missing, given twice or not of the hierarchy.
StatusOr<SppBuildResult> MergeSppShards(const SppBuildOptions& options, const SppSceneInfo& info,
                                        std::vector<SppOwnerRecord> records);

// The orthographic frame of one pencil direction for the given scene
// (exposed for tests: the minimum-area rectangle orientation).
model::SppFrame SppFrameFor(const Scene& scene, const glm::dvec3& dir, int resolution);

}  // namespace lf
