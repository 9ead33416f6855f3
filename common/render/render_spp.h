// CPU renderer of SPP light fields (common/model/spp_model.h): the paper's
// adapted lumigraph. For a camera, the level-0 pencils whose directions the
// view frustum covers are found (a cone test per pencil: angle between the
// pencil's centre and the view direction <= frustum half-diagonal + the
// pencil's angular radius), their subtrees are walked to the chosen level (or
// the deepest received pencil), and each pencil becomes one screen triangle:
// its corners are the pencil's corner directions c_k seen from the eye (the
// eye ray with direction -c_k), its texture coordinates the points where those
// rays meet the pencil's proxy plane, interpolated perspective-correctly (exact
// for a plane: screen and proxy are related by a homography). Great-circle
// edges project to straight screen edges, so neighbouring pencils tile the
// screen without cracks, also across levels.
//
// Kernels (per pixel, w = -(pixel ray) the line's direction, p the pencil
// whose triangle covers the pixel):
//   constant:      p's image.
//   linear-small:  p's triangle is cut into 3 sub-triangles (centre, edge k);
//                  in the one towards edge k the colour is (1 - a) p + a n_k
//                  with n_k the neighbour across edge k and a = 0.5 at the
//                  edge, 0 at p's centre (the paper's alpha-blended
//                  quadrilaterals; seams at the 0.5-alpha corners remain).
//   linear-large:  normalised weights (1 - |w - d_q|^2 / R^2)^2 over p and the
//                  pencils sharing a corner with it (12 at valence 6, the
//                  paper's "9-12 neighbouring directions"), R = 0.9 x the
//                  mean chord of p's edges.
//   Each neighbour is sampled where the pixel's line meets ITS proxy plane (no
//   depth correction) or at the surface point found through p's depth map
//   (depth correction; a neighbour whose own depth says that point is hidden
//   gets weight 0).
// Depth correction (the paper's section 4): each triangle corner's eye ray is
// marched through the pencil's depth map, one texel per step, until it passes
// below the stored surface (secant refinement; the heightfield is bilinear over
// covered texels and ends where the bilinear stencil coverage drops below one
// half, so silhouettes run between texel centres, not along texel squares);
// a screen triangle is split
// into 4 (at its directions' midpoints) while its area exceeds tmax, and
// further while its corners disagree and its area exceeds tmin (splits stop
// at depth 8 below a pencil or below 0.05 pixels^2 whatever the thresholds
// say). Corners disagree when some rays miss, or when their depths differ by
// more than depth_tolerance texels AND the depth map leaves the plane through
// the three surface points by more than depth_tolerance / 8 texels at an
// edge's midpoint or the centroid (a flat triangle is interpolated exactly
// whatever its slope, so sloped flat surfaces are not split). The corner
// surface points are interpolated perspective-correctly inside, and so are the
// corners' hit flags: their interpolation is the pixel's coverage, blending the
// pencil's colour over the background along silhouettes.
// Multi-layer models draw, per pencil, the layer whose start plane is the
// closest one in front of the eye (largest z_start <= eye . d).
//
// Deterministic: every pixel is written by the one triangle that covers it
// (top-left fill rule), whatever the thread count. Eyes should be outside the
// unit sphere (inside, only multi-layer models with depth make sense).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "common/geometry/camera.h"
#include "common/model/spp_model.h"
#include "common/render/image.h"

namespace lf {

enum class SppKernel { kConstant, kLinearSmall, kLinearLarge };
const char* SppKernelName(SppKernel k);  // "constant", "linear-small", "linear-large"
std::optional<SppKernel> ParseSppKernel(std::string_view name);

struct SppRenderOptions {
  SppKernel kernel = SppKernel::kConstant;
  bool depth_correct = false;  // needs a model with depth (plane depth or multi)
  double tmax = 64.0;          // px^2, see above
  double tmin = 0.5;           // px^2
  double depth_tolerance = 2.0;  // texels (corner depths; the flatness test takes 1/8 of it)
  int level = -1;              // deepest level drawn; -1 = everything received
  int threads = 0;             // 0 = all cores
  // Fill SppRenderStats::max_angle_deg for the constant kernel too (a square
  // root per pixel, ~25% of a constant frame; the linear kernels always do).
  bool measure_angles = false;
};

// One pencil triangle of a frame: what a GPU renderer draws.
struct SppTriangle {
  int pencil = -1;                 // index into SppModel::pencils() (the image)
  int layer = 0;                   // layer of that image
  geometry::PatchId node;          // hierarchy node (may be a centre child)
  std::array<glm::dvec3, 3> dirs;  // corner line directions (unit; towards the eye)
  std::array<glm::dvec2, 3> screen;  // pixel coordinates (x right, y down; centres at +0.5)
  std::array<double, 3> view_z;      // camera-space depth of the proxy points (> 0)
  std::array<glm::dvec2, 3> tex;     // texel coordinates (s - s0) / texel, (t - t0) / texel
  std::array<glm::dvec3, 3> points;  // the proxy points (unit-sphere coordinates)
};

struct SppRenderStats {
  int64_t nodes_visited = 0;
  int64_t pencils_drawn = 0;      // pencil triangles before depth-correction splits
  int64_t dropped = 0;            // (sub-)triangles whose lines meet no proxy in front of the eye
  int64_t triangles = 0;          // screen triangles rasterised
  int64_t marches = 0;            // depth-correction corner rays
  int64_t march_steps = 0;
  int64_t pixels = 0;             // pixels shaded
  double max_angle_deg = 0;       // largest angle between a pixel's line and its pencil's direction
                                  // (constant kernel: only with measure_angles)
  int level_drawn = 0;            // deepest level drawn
  bool depth_corrected = false;   // false if asked but the model has no depth
};

// The frame's pencil triangles (frustum walk, clipping splits for triangles
// reaching behind the eye). level < 0: deepest received.
std::vector<SppTriangle> CollectSppTriangles(const model::SppModel& model, const Camera& camera, int level,
                                             SppRenderStats* stats = nullptr);
// The same into *out (overwritten; its capacity is reused, so a caller that
// keeps the vector allocates nothing from frame to frame).
void CollectSppTrianglesInto(const model::SppModel& model, const Camera& camera, int level, std::vector<SppTriangle>* out,
                             SppRenderStats* stats = nullptr);

// Per-node neighbour table of the linear kernels (one per node drawn).
//   linear-small: count = 3, entry k = the pencil across the node's edge k
//                 (opposite corner k; -1 where none is received).
//   linear-large: the distinct pencils sharing a corner with the node, other
//                 than the node's own pencil; r2 = (0.9 x mean chord)^2.
// Layers are the ones drawn from `eye` (the closest start plane in front).
struct SppNeighbours {
  static constexpr int kMax = 14;
  int count = 0;
  int pencil[kMax];
  int layer[kMax];
  double r2 = 0;  // linear-large radius^2 (chord)
};

// BuildSppNeighbours' node -> table entry hash, kept by a caller that wants
// no allocation from call to call.
struct SppNodeIndex {
  struct Slot {
    uint64_t key;
    int value;
  };
  std::vector<Slot> slots;
};

// The neighbour tables of `tris`' nodes for `kernel` (nothing for constant):
// *tables gets one entry per distinct node, (*tri_table)[i] the entry of
// tris[i] (-1 for constant). Both are overwritten (capacity is reused; so is
// *index's, if given).
void BuildSppNeighbours(const model::SppModel& model, const std::vector<SppTriangle>& tris, SppKernel kernel,
                        const glm::dvec3& eye, std::vector<SppNeighbours>* tables, std::vector<int>* tri_table,
                        SppNodeIndex* index = nullptr);

struct SppFrameBuffers;  // render_spp.cc: one frame's working buffers

// Holds per-pencil lookups for a model; the model must outlive it. Render is
// const and may run from several threads. The renderer holds the frame's
// working buffers (triangles, neighbour tables, screen triangles, bins,
// march caches) and reuses them from frame to frame: once they have grown to
// a view's size, a frame allocates nothing but the returned Image (nothing
// with the Image* overload). A Render that finds them in use by another
// thread's Render uses buffers of its own for that frame. The
// depth-correction marches and the rasterisation run on the worker pool
// (common/util/parallel.h), in fixed blocks: the image does not depend on the
// thread count.
class SppRenderer {
 public:
  explicit SppRenderer(const model::SppModel& model);
  ~SppRenderer();
  SppRenderer(SppRenderer&&) noexcept;
  Image Render(const Camera& camera, const SppRenderOptions& options, SppRenderStats* stats = nullptr) const;
  // The same into *out, reusing its storage (a frame loop that keeps its
  // Image allocates nothing per frame).
  void Render(const Camera& camera, const SppRenderOptions& options, Image* out, SppRenderStats* stats = nullptr) const;
  // Bytes reserved by the held frame buffers (sum of capacities): stays the
  // same over repeated frames of views it has already drawn.
  size_t BufferCapacityBytes() const;

  // Internal per-pencil data (public for the implementation's helpers).
  struct LayerView {
    const uint8_t* rgb = nullptr;
    const uint8_t* stencil = nullptr;
    const float* depth = nullptr;  // null without depth
    glm::dvec3 n{0.0};             // proxy plane: X . n = c0
    double c0 = 0;
    double zmin = 0, zmax = 0;     // depth range of covered texels
    double z_start = 0;
  };
  struct PencilView {
    glm::dvec3 d, a, b;
    double s0, t0, inv_texel, texel;
    int w, h;
    std::vector<LayerView> layers;
  };

 private:
  struct HeldBuffers;
  const model::SppModel& model_;
  std::vector<PencilView> views_;
  std::unique_ptr<HeldBuffers> buffers_;
};

// Convenience: SppRenderer(model).Render(...).
Image RenderSpp(const model::SppModel& model, const Camera& camera, const SppRenderOptions& options,
                SppRenderStats* stats = nullptr);

}  // namespace lf
