// One model kind as the viewer sees it: brings its decoded model up to date
// with what has arrived, describes its detail knob and cost model for the
// frame-rate controller, and draws a frame (GPU into a RenderTarget, or CPU
// into an lf::Image). Two implementations: TwoSphereView (2SP) and SppView.
//
// Per-frame calls, not inner loops: virtual dispatch here is fine.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "client/lib/partial_model.h"
#include "client/lfview/gl_util.h"
#include "common/geometry/camera.h"
#include "common/render/image.h"
#include "common/util/status.h"

namespace lf::view {

struct DrawResult {
  double units = 0;        // cost-model units of what was drawn
  int level = 0;           // deepest level drawn
  std::string path;        // how: "gpu-triangles", "cpu-image", ...
};

class ModelView {
 public:
  virtual ~ModelView() = default;

  virtual const char* kind_name() const = 0;  // "2sp" / "spp"
  // GL resources (call with the context current). Not needed for CPU drawing.
  virtual Status InitGl() = 0;
  // Takes the chunks of `pm` with index < chunk_limit that are held and not yet
  // used and hands them to the view's decode worker (decode_worker.h); swaps
  // in what the worker has decoded (uploading its GL data within the update
  // budget). Returns true when the drawable model changed. Errors are
  // Corruption naming the chunk (a worker's error comes out of a later call).
  // Synchronous views (sync_decode) decode and upload everything here.
  virtual StatusOr<bool> Update(const client::PartialModel& pm, uint32_t chunk_limit, bool force) = 0;
  // True while chunks handed over are not yet all in the drawn model (being
  // decoded, waiting for the worker, or uploading).
  virtual bool decoding() const { return false; }
  // Time Update() may spend uploading decoded data to the GL per call.
  virtual void set_update_budget_ms(double) {}
  // Progressive display (2SP): each decode job takes the chunks of one level
  // only (the shallowest not decoded), so every level is drawn before the
  // next is decoded; off (default, --policy whole-file): one job decodes all
  // chunks handed over.
  virtual void set_level_by_level(bool) {}
  // The eye the frames are drawn from: decoding goes where it looks first
  // (SPP: within a level, pencils facing the eye first).
  virtual void set_decode_eye(const glm::dvec3&) {}
  // Level 0 is drawable.
  virtual bool ready() const = 0;
  // Detail range now available: [0, max_depth()].
  virtual double max_depth() const = 0;
  // The cost model: units of drawing `camera` at `depth` (monotone in depth).
  virtual double Units(double depth, const Camera& camera) const = 0;
  // The cost model if drawn with `kernel` (one of kernels()) and depth
  // correction `dc` (the controller's modes, frame_controller.h); default:
  // Units().
  virtual double UnitsFor(double depth, const Camera& camera, const std::string& kernel, bool dc) const {
    (void)kernel;
    (void)dc;
    return Units(depth, camera);
  }
  // Draws the scene: with gl, into the bound `target` (its size = the camera's);
  // without, into *cpu_out.
  virtual Status Draw(double depth, const Camera& camera, bool gl, RenderTarget* target, Image* cpu_out,
                      DrawResult* result) = 0;

  virtual std::vector<std::string> kernels() const = 0;
  virtual std::string kernel() const = 0;
  // InvalidArgument naming the kernel and the valid ones.
  virtual Status SetKernel(const std::string& name) = 0;
  virtual bool supports_depth_correction() const { return false; }
  virtual void set_depth_correction(bool) {}
  virtual bool depth_correction() const { return false; }
};

// Creates the view for `pm`'s kind. `threads` for the CPU renderers (0 = all).
// sync_decode: decode on the caller's thread inside Update() (tests and
// measurements: the same final model and frame as the worker's).
// locator_level >= 0 (the catalog's max_level): the 2SP view's worker builds
// the renderer's locator tables for that level at once, before any chunk.
std::unique_ptr<ModelView> MakeTwoSphereView(int threads, bool sync_decode = false, int locator_level = -1);
std::unique_ptr<ModelView> MakeSppView(int threads, bool sync_decode = false);

// Threads for a CPU renderer asked for `threads` (0 = all cores): while the
// view's decode worker has work, one core is left to it (at least one thread
// draws), so decoding keeps pace with the frames.
int RenderThreads(int threads, bool decoding);

// Pixels (of a width x height image with the camera's fov) covered by the unit
// sphere's image, estimated from its angular radius; at most width * height.
double SpherePixels(const Camera& camera, int width, int height);
// Bilinear resize of a linear image (CPU fallback's upscaling).
Image ResizeBilinear(const Image& in, int width, int height);

}  // namespace lf::view
