// CPU renderer of 2SP light fields (common/model/two_sphere.h), all cores.
//
// For each pixel whose ray meets the unit sphere (geometry::SphereRaster: rows
// and column ranges outside the sphere's image are skipped), the entry and exit
// points name the line; the Locator finds their patches at the lookup level and
// the model's tree of that top-level pair is descended (TwoSphereModel::Lookup).
//
// Lookup level (pre-filtering, like mip-mapping): the level whose patch edge
// (about 0.65 rad / 2^L on the unit sphere) best matches the pixel footprint at
// the entry point (distance x pixel angle; for an eye inside the sphere, at the
// exit point), capped by the deepest level held and by `levels` (use only the
// first K levels: a progressive prefix). Because interior nodes are the means
// of their subtrees, stopping early is a box pre-filter. prefilter = false
// always goes to the deepest level held.
//
// Kernels:
//   constant: 1 sample, the node of (entry patch, exit patch).
//   linear:   3 x 3 = 9 samples, barycentric at both ends: a node is taken
//             as the sample at its patches' centres; at each end the samples
//             are the patch holding the point and its neighbours across the
//             two edges nearest the point (found by mirroring the patch centre
//             across those edges: no topology is stored), weighted by the
//             point's gnomonic barycentric coordinates in the triangle of the
//             three centres (clamped to >= 0, normalised). The result equals the
//             node at the patch centre and the mean of both nodes on an edge's
//             midpoint, so it is continuous across edges away from vertices;
//             colours are blended in linear light.
//
// Partial models (a streaming client's): a pixel whose top-level pair is not
// held at its lookup level (the chunk of that level not received yet) is drawn
// at the deepest level held for that pair, with that level's geometry: exactly
// the frame of the levels held there (tested). Complete models are unaffected.
//
// Pixels that miss the sphere get the model's background. The inner loop has
// no allocation, virtual calls or exceptions.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "common/geometry/camera.h"
#include "common/geometry/locator.h"
#include "common/model/two_sphere.h"
#include "common/render/image.h"

namespace lf {

enum class TwoSphereKernel { kConstant, kLinear };
const char* TwoSphereKernelName(TwoSphereKernel k);

struct TwoSphereRenderOptions {
  TwoSphereKernel kernel = TwoSphereKernel::kConstant;
  int levels = -1;                // use only the first `levels` levels (< 0: all held)
  bool prefilter = true;
  double footprint_scale = 1.0;   // > 1: coarser lookups
  int threads = 0;                // 0: all cores
};

struct TwoSphereRenderStats {
  int64_t pixels_hit = 0;
  int64_t lookups = 0;            // tree descents
  double mean_level = 0;          // mean lookup level over hit pixels
  int deepest_level = -1;         // deepest lookup level used
};

class TwoSphereRenderer {
 public:
  // Keeps a reference to `model`, which must outlive the renderer. The
  // locator is geometry::SharedLocator's for the model's params.max_level
  // (any partial model of the same params shares it: a viewer's renderers,
  // rebuilt as levels arrive, build its tables once).
  explicit TwoSphereRenderer(const model::TwoSphereModel& model);

  // Renders into `out` (resized to the camera's size).
  void Render(const Camera& camera, const TwoSphereRenderOptions& options, Image* out,
              TwoSphereRenderStats* stats = nullptr) const;
  Image Render(const Camera& camera, const TwoSphereRenderOptions& options,
               TwoSphereRenderStats* stats = nullptr) const {
    Image img;
    Render(camera, options, &img, stats);
    return img;
  }
  const model::TwoSphereModel& model() const { return model_; }

 private:
  const model::TwoSphereModel& model_;
  std::shared_ptr<const geometry::Locator> locator_;
  std::array<float, 256> lut_;  // sRGB8 -> linear
  double edge0_;                // mean top-level edge angle
  // Per top-level pair (src_face * 60 + dst_face): the deepest level held for
  // it (levels 0 .. that all held; -1: none). A pixel whose pair is not held
  // at its lookup level is drawn at this level (a partial model).
  std::vector<int8_t> pair_depth_;
};

}  // namespace lf
