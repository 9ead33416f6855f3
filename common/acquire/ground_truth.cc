#include "common/acquire/ground_truth.h"

#include <cmath>

#include "common/util/parallel.h"

namespace lf {

Image RenderGroundTruth(const Tracer& tracer, const Camera& camera, int threads, int supersample) {
  const int w = camera.width, h = camera.height;
  Image img(w, h);
  if (w <= 0 || h <= 0) return img;
  const int s = std::max(1, supersample);
  const Camera::Frame f = camera.MakeFrame();
  const float inv = 1.0f / static_cast<float>(s * s);
  ParallelForBlocks(h, 1, threads, [&](int64_t y0, int64_t y1) {
    for (int64_t y = y0; y < y1; ++y) {
      for (int x = 0; x < w; ++x) {
        Radiance sum(0.0f);
        for (int j = 0; j < s; ++j) {
          for (int i = 0; i < s; ++i) {
            double px = x + (i + 0.5) / s, py = static_cast<double>(y) + (j + 0.5) / s;
            Ray r{camera.eye, Camera::Direction(f, w, h, px, py), 0.0, std::numeric_limits<double>::infinity()};
            sum += tracer.Trace(r);
          }
        }
        sum *= inv;
        img.set(x, static_cast<int>(y), sum.r, sum.g, sum.b);
      }
    }
  });
  return img;
}

std::vector<float> RenderDepth(const Tracer& tracer, const Camera& camera, int threads) {
  const int w = camera.width, h = camera.height;
  std::vector<float> depth(static_cast<size_t>(std::max(0, w)) * std::max(0, h));
  if (w <= 0 || h <= 0) return depth;
  const Camera::Frame f = camera.MakeFrame();
  ParallelForBlocks(h, 1, threads, [&](int64_t y0, int64_t y1) {
    for (int64_t y = y0; y < y1; ++y)
      for (int x = 0; x < w; ++x) {
        Ray r{camera.eye, camera.PixelDirection(f, x, static_cast<int>(y)), 0.0,
              std::numeric_limits<double>::infinity()};
        depth[static_cast<size_t>(y) * w + x] = static_cast<float>(tracer.HitDistance(r));
      }
  });
  return depth;
}

std::vector<Camera> StandardViewpoints(int width, int height) {
  const double ay = 20.0 * M_PI / 180.0, ax = 10.0 * M_PI / 180.0;
  std::vector<Camera> cams;
  for (int i = 0; i < kStandardViewpointCount; ++i) {
    glm::dvec3 d((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1);
    d = glm::normalize(d);
    d = glm::dvec3(std::cos(ay) * d.x + std::sin(ay) * d.z, d.y, -std::sin(ay) * d.x + std::cos(ay) * d.z);
    d = glm::dvec3(d.x, std::cos(ax) * d.y - std::sin(ax) * d.z, std::sin(ax) * d.y + std::cos(ax) * d.z);
    Camera c;
    c.eye = kStandardViewDistance * d;
    c.target = glm::dvec3(0.0);
    c.up = glm::dvec3(0, 1, 0);
    c.fov_y_deg = kStandardViewFovDeg;
    c.width = width;
    c.height = height;
    cams.push_back(c);
  }
  return cams;
}

}  // namespace lf
