// Ground truth: the scene ray-traced directly from a perspective camera. It is
// the reference every light-field render is compared with (lftool compare, eval).
//
// Pixel rays come from common/geometry/camera.h (Camera::MakeFrame and
// Camera::Direction), exactly as every renderer computes them. With
// supersample = s, each pixel averages an s x s regular grid of rays at
// ((x + (i + 0.5) / s), (y + (j + 0.5) / s)); s = 1 is the pixel-centre ray.
// Deterministic: the same image whatever the thread count.
#pragma once

#include <vector>

#include "common/acquire/tracer.h"
#include "common/geometry/camera.h"
#include "common/render/image.h"

namespace lf {

// REQUIRES: camera.width, camera.height > 0; supersample >= 1; threads <= 0
// means all cores.
Image RenderGroundTruth(const Tracer& tracer, const Camera& camera, int threads = 0, int supersample = 2);

// Per-pixel first-hit distance along each pixel-centre ray (+inf on a miss),
// row-major, top row first.
std::vector<float> RenderDepth(const Tracer& tracer, const Camera& camera, int threads = 0);

// The 8 fixed viewpoints of every accuracy measurement in the product: eyes at
// distance 3 from the origin in the 8 cube-corner directions, rotated 20 deg
// about y and then 10 deg about x so no view is axis-aligned, looking at the
// origin with up = +y, vertical field of view 40 deg.
inline constexpr int kStandardViewpointCount = 8;
inline constexpr double kStandardViewDistance = 3.0;
inline constexpr double kStandardViewFovDeg = 40.0;
std::vector<Camera> StandardViewpoints(int width, int height);

}  // namespace lf
