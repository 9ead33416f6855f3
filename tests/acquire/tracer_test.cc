#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "common/acquire/ground_truth.h"
#include "common/acquire/scene.h"
#include "common/acquire/tracer.h"
#include "common/render/metrics.h"

namespace lf {
namespace {

std::unique_ptr<Tracer> Make(const std::string& name, TracerOptions opt = {}) {
  auto s = LoadScene(name);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  auto t = Tracer::Create(std::move(s).value(), opt);
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  return std::move(t).value();
}

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(Tracer, HitsBuiltinSphereAtAnalyticDistance) {
  auto t = Make("spheres");
  for (const SphereObject& s : t->scene().spheres) {
    for (glm::dvec3 dir : {glm::dvec3(0, 0, -1), glm::normalize(glm::dvec3(1, -2, 0.5))}) {
      glm::dvec3 origin = s.center - 3.0 * dir;  // 3 units before the centre
      Ray r{origin, dir * 7.0};                 // unnormalised direction on purpose
      double want = 3.0 - s.radius;
      double got = t->HitDistance(r);
      // Other objects may be in front; the sphere's own hit is the bound.
      EXPECT_LE(got, want + 1e-5);
      if (std::abs(got - want) < 1e-3) { EXPECT_NEAR(got, want, 2e-6); }
    }
    // From inside the sphere: the far side.
    Ray inside{s.center, glm::dvec3(0, 1, 0)};
    EXPECT_NEAR(t->HitDistance(inside), s.radius, 2e-6);
  }
  // The mirror sphere from straight above is unobstructed.
  const SphereObject& m = t->scene().spheres[0];
  Ray down{m.center + glm::dvec3(0, 2, 0), glm::dvec3(0, -1, 0)};
  EXPECT_NEAR(t->HitDistance(down), 2.0 - m.radius, 2e-6);
}

TEST(Tracer, CubeHitsAndMisses) {
  auto t = Make("cube");
  const double h = 1.0 / std::sqrt(3.0);  // half-size after normalisation
  Ray r{glm::dvec3(0.1, 0.2, 5), glm::dvec3(0, 0, -1)};
  float ht;
  Radiance c = t->Trace(r, &ht);
  EXPECT_NEAR(ht, 5 - h, 2e-6);
  // +z face is blue-ish.
  EXPECT_GT(c.b, c.r);
  // Miss: background and +inf.
  Ray miss{glm::dvec3(0, 2, 5), glm::dvec3(0, 0, -1)};
  c = t->Trace(miss, &ht);
  EXPECT_TRUE(std::isinf(ht));
  EXPECT_EQ(c, t->background());
  EXPECT_TRUE(std::isinf(t->HitDistance(miss)));
  // tfar before the surface: miss; tnear past it: the far face.
  Ray shortr{glm::dvec3(0, 0, 5), glm::dvec3(0, 0, -1), 0.0, 1.0};
  EXPECT_TRUE(std::isinf(t->HitDistance(shortr)));
  Ray past{glm::dvec3(0, 0, 5), glm::dvec3(0, 0, -1), 5.0, kInf};
  EXPECT_NEAR(t->HitDistance(past), 5 + h, 2e-6);
  EXPECT_TRUE(t->Occluded(r));
  EXPECT_FALSE(t->Occluded(miss));
}

TEST(Tracer, DegenerateRaysMiss) {
  auto t = Make("cube");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Ray rays[] = {
      {glm::dvec3(0, 0, 5), glm::dvec3(0, 0, 0)},
      {glm::dvec3(0, 0, 5), glm::dvec3(nan, 0, -1)},
      {glm::dvec3(nan, 0, 5), glm::dvec3(0, 0, -1)},
      {glm::dvec3(0, 0, 5), glm::dvec3(0, 0, kInf)},
      {glm::dvec3(0, 0, 5), glm::dvec3(0, 0, -1), 2.0, 1.0},  // tnear > tfar
  };
  Radiance out[5];
  float ht[5];
  t->TraceRays(rays, 5, out, ht);
  for (int i = 0; i < 5; ++i) {
    EXPECT_TRUE(std::isinf(ht[i])) << i;
    EXPECT_EQ(out[i], t->background()) << i;
  }
  // Grazing ray exactly along a face plane (tangent): finite result, no crash.
  const double h = 1.0 / std::sqrt(3.0);
  Ray graze{glm::dvec3(-5, h, 0), glm::dvec3(1, 0, 0)};
  Radiance g = t->Trace(graze, ht);
  EXPECT_TRUE(std::isfinite(g.r) && std::isfinite(g.g) && std::isfinite(g.b));
}

TEST(Tracer, ShadowsAndReflection) {
  auto t = Make("spheres");
  TracerOptions no_shadows;
  no_shadows.shadows = false;
  auto u = Make("spheres", no_shadows);
  // A floor point just beside the mirror sphere's contact point, on the side
  // away from the key light, is in its shadow: darker with shadows than without.
  const SphereObject& m = t->scene().spheres[0];
  const glm::dvec3 l = t->scene().lights[0].vector;
  glm::dvec3 away = glm::normalize(glm::dvec3(-l.x, 0, -l.z));
  glm::dvec3 below = m.center + glm::dvec3(0, -m.radius, 0) + 0.3 * m.radius * away;
  // The floor is two-sided: find it from underneath.
  Ray up{below - glm::dvec3(0, 0.5, 0), glm::dvec3(0, 1, 0)};
  double fd = t->HitDistance(up);
  ASSERT_TRUE(std::isfinite(fd));
  glm::dvec3 hit = up.origin + fd * up.direction;
  glm::dvec3 eye = hit + 0.4 * away + glm::dvec3(0, 0.1, 0);
  Ray view{eye, hit - eye};
  EXPECT_NEAR(t->HitDistance(view), glm::length(hit - eye), 1e-4);  // sees that floor point
  Radiance with = t->Trace(view), without = u->Trace(view);
  EXPECT_LT(with.r + with.g + with.b, 0.8f * (without.r + without.g + without.b));
  // Mirror: reflectivity changes the colour versus max_bounces = 0.
  TracerOptions no_bounce;
  no_bounce.max_bounces = 0;
  auto v = Make("spheres", no_bounce);
  Ray at_mirror{m.center + glm::dvec3(0.3, 0.1, 2.0), m.center - (m.center + glm::dvec3(0.3, 0.1, 2.0))};
  Radiance a = t->Trace(at_mirror), b = v->Trace(at_mirror);
  EXPECT_NE(a, b);
}

TEST(Tracer, EmptySceneRefused) {
  Scene s;
  s.name = "empty";
  auto t = Tracer::Create(s);
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(t.status().message().find("empty"), std::string::npos);
}

TEST(GroundTruth, DeterministicAcrossRunsAndThreads) {
  auto t = Make("spheres");
  Camera cam = StandardViewpoints(96, 72)[3];
  Image a = RenderGroundTruth(*t, cam, 1, 2);
  Image b = RenderGroundTruth(*t, cam, 1, 2);
  Image c = RenderGroundTruth(*t, cam, 4, 2);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_EQ(a.rgb, c.rgb);
  // Not trivially background: the object fills part of the view.
  int object = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      if (glm::vec3(a.at(x, y)[0], a.at(x, y)[1], a.at(x, y)[2]) != t->background()) ++object;
  EXPECT_GT(object, a.width * a.height / 10);
  // Supersampling 1 vs 2: close but not identical (antialiased edges).
  Image d = RenderGroundTruth(*t, cam, 2, 1);
  double psnr = PsnrDb(a, d);
  EXPECT_GT(psnr, 20.0);
  EXPECT_LT(psnr, 80.0);
}

TEST(GroundTruth, PixelRaysMatchCamera) {
  auto t = Make("cube");
  Camera cam;
  cam.eye = glm::dvec3(0, 0, 3);
  cam.width = 33;
  cam.height = 17;
  std::vector<float> depth = RenderDepth(*t, cam, 2);
  ASSERT_EQ(depth.size(), 33u * 17u);
  // The centre pixel looks straight down -z at the +z face.
  EXPECT_NEAR(depth[8 * 33 + 16], 3 - 1 / std::sqrt(3.0), 1e-5);
  EXPECT_TRUE(std::isinf(depth[0]));  // corner misses
}

TEST(GroundTruth, StandardViewpoints) {
  auto cams = StandardViewpoints(64, 48);
  ASSERT_EQ(cams.size(), 8u);
  for (size_t i = 0; i < cams.size(); ++i) {
    EXPECT_NEAR(glm::length(cams[i].eye), 3.0, 1e-12);
    EXPECT_EQ(cams[i].width, 64);
    EXPECT_EQ(cams[i].fov_y_deg, 40.0);
    for (size_t j = 0; j < i; ++j) EXPECT_GT(glm::length(cams[i].eye - cams[j].eye), 2.0);  // well spread
    for (int axis = 0; axis < 3; ++axis) EXPECT_GT(std::abs(cams[i].eye[axis]), 0.5);          // no axis views
  }
}

}  // namespace
}  // namespace lf
