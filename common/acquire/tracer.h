// Tracer: an Embree 3 ray tracer over a Scene, built once, then safe to call
// from any number of threads at once (all query methods are const, allocate
// nothing and keep no per-call state outside the stack).
//
// Rays are in unit-sphere coordinates (see scene.h). A ray's direction need not
// be normalised; distances (tnear, tfar, hit_t) are always Euclidean distances
// along the ray. A ray with a zero or non-finite origin/direction misses.
//
// Shading (deterministic, no randomness): per hit, base colour = material
// diffuse x vertex colour x texture (or procedural checker); colour =
// ambient x base + sum over lights of [shadow test] x light x (base x max(0, n.l)
// + specular x max(0, n.h)^shininess); a material with reflectivity k mixes in
// k x the colour seen along the mirror direction (up to max_bounces bounces).
// Surfaces are two-sided. A miss returns the background colour and hit_t = +inf.
// Embree uses single precision: hit distances are accurate to ~1e-6 relative.
#pragma once

#include <limits>
#include <memory>

#include <glm/glm.hpp>

#include "common/acquire/scene.h"
#include "common/util/status.h"

namespace lf {

struct Ray {
  glm::dvec3 origin{0.0};
  glm::dvec3 direction{0, 0, -1};
  double tnear = 0.0;
  double tfar = std::numeric_limits<double>::infinity();
};

using Radiance = glm::vec3;  // linear RGB

struct TracerOptions {
  int max_bounces = 3;        // mirror bounces after the primary hit
  bool shadows = true;        // trace shadow rays for lights that cast shadows
  bool override_background = false;
  glm::vec3 background{0.0f};  // used when override_background (else the scene's)
};

struct TracerStats {
  size_t triangles = 0;
  size_t spheres = 0;
};

class Tracer {
 public:
  // Builds the Embree scene (BVH). Internal if Embree refuses the device or scene.
  static StatusOr<std::unique_ptr<Tracer>> Create(Scene scene, TracerOptions options = {});
  ~Tracer();
  Tracer(const Tracer&) = delete;
  Tracer& operator=(const Tracer&) = delete;

  // Radiance along each ray; hit_t (may be null) gets the first hit's distance
  // or +inf on a miss. REQUIRES: n >= 0; out has n elements.
  void TraceRays(const Ray* rays, int n, Radiance* out, float* hit_t) const;
  Radiance Trace(const Ray& ray, float* hit_t = nullptr) const;

  // First-hit distances only (depth maps): +inf on a miss.
  void HitDistances(const Ray* rays, int n, float* hit_t) const;
  double HitDistance(const Ray& ray) const;
  // True if anything lies on the ray within [tnear, tfar].
  bool Occluded(const Ray& ray) const;

  const Scene& scene() const { return scene_; }
  // The object's bounding sphere in unit coordinates (centre ~0, radius ~1).
  const BoundingSphere& bounds() const { return scene_.bounds; }
  glm::vec3 background() const { return background_; }
  const TracerOptions& options() const { return options_; }
  TracerStats stats() const;

  // Opaque; public so the Embree callbacks can see it.
  struct Impl;

 private:
  Tracer() = default;
  Radiance Shade(const Ray& ray, int depth, float* hit_t) const;

  Scene scene_;
  TracerOptions options_;
  glm::vec3 background_{0.0f};
  std::unique_ptr<Impl> impl_;
};

}  // namespace lf
