// Ray / unit sphere and the culled perspective raster.
#include "common/geometry/ray_sphere.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace lf::geometry {
namespace {

TEST(RaySphere, Basic) {
  auto h = IntersectUnitSphere({0, 0, 3}, {0, 0, -1});
  ASSERT_TRUE(h);
  EXPECT_DOUBLE_EQ(h->t_entry, 2);
  EXPECT_DOUBLE_EQ(h->t_exit, 4);
  EXPECT_EQ(h->entry, glm::dvec3(0, 0, 1));
}

TEST(RaySphere, TangentAndNearTangent) {
  auto h = IntersectUnitSphere({1, 0, 5}, {0, 0, -1});
  ASSERT_TRUE(h);
  EXPECT_EQ(h->t_entry, h->t_exit);
  EXPECT_DOUBLE_EQ(h->t_entry, 5);
  EXPECT_FALSE(IntersectUnitSphere({1 + 1e-12, 0, 5}, {0, 0, -1}));
  auto in = IntersectUnitSphere({1 - 1e-12, 0, 5}, {0, 0, -1});
  ASSERT_TRUE(in);
  EXPECT_LT(in->t_entry, in->t_exit);
  EXPECT_NEAR(glm::length(in->entry), 1, 1e-15);
}

TEST(RaySphere, EyeInsideAndOn) {
  auto h = IntersectUnitSphere({0, 0, 0}, {0, 2, 0});
  ASSERT_TRUE(h);
  EXPECT_DOUBLE_EQ(h->t_entry, -0.5);
  EXPECT_DOUBLE_EQ(h->t_exit, 0.5);
  auto on = IntersectUnitSphere({0, 0, 1}, {0, 0, -1});
  ASSERT_TRUE(on);
  EXPECT_DOUBLE_EQ(on->t_entry, 0);
  EXPECT_DOUBLE_EQ(on->t_exit, 2);
  auto tangent_on = IntersectUnitSphere({0, 0, 1}, {1, 0, 0});
  ASSERT_TRUE(tangent_on);
  EXPECT_EQ(tangent_on->t_entry, 0);
  EXPECT_EQ(tangent_on->t_exit, 0);
}

TEST(RaySphere, FarEye) {
  auto h = IntersectUnitSphere({0, 0, 1e6}, {0, 0, -1});
  ASSERT_TRUE(h);
  EXPECT_DOUBLE_EQ(h->t_entry, 1e6 - 1);
  EXPECT_DOUBLE_EQ(h->t_exit, 1e6 + 1);
  // Grazing from 1e6 radii: hits at perpendicular distance 0.999999.
  glm::dvec3 o(0, 0, 1e6), target(0.999999, 0, 0);
  auto g = IntersectUnitSphere(o, target - o);
  ASSERT_TRUE(g);
  EXPECT_NEAR(glm::length(g->entry), 1, 1e-9);
  EXPECT_NEAR(glm::length(g->exit), 1, 1e-9);
  EXPECT_FALSE(IntersectUnitSphere(o, glm::dvec3(1.000001, 0, 0) - o));
}

TEST(RaySphere, BadInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(IntersectUnitSphere({0, 0, 3}, {0, 0, 0}));
  EXPECT_FALSE(IntersectUnitSphere({0, 0, 3}, {nan, 0, -1}));
  EXPECT_FALSE(IntersectUnitSphere({0, inf, 3}, {0, 0, -1}));
  EXPECT_FALSE(IntersectUnitSphere({0, 0, 3}, {0, 0, inf}));
}

TEST(RaySphere, RandomPointsOnSphere) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> nd;
  for (int i = 0; i < 100000; ++i) {
    glm::dvec3 o(nd(rng) * 3, nd(rng) * 3, nd(rng) * 3), d(nd(rng), nd(rng), nd(rng));
    auto h = IntersectUnitSphere(o, d);
    if (!h) continue;
    ASSERT_NEAR(glm::length(h->entry), 1, 1e-12);
    ASSERT_NEAR(glm::length(h->exit), 1, 1e-12);
    ASSERT_LE(h->t_entry, h->t_exit);
  }
}

// The culled raster reports exactly the pixels a per-pixel test reports
// (up to pixels whose ray is tangent within rounding), with the same points.
void CompareRaster(const Camera& cam) {
  SphereRaster r(cam);
  std::vector<int> hit(cam.width * cam.height, 0);
  std::vector<glm::dvec3> entry(cam.width * cam.height);
  r.Run([&](int x, int y, const SphereHit& h) {
    hit[y * cam.width + x]++;
    entry[y * cam.width + x] = h.entry;
  });
  Camera::Frame f = cam.MakeFrame();
  int mismatches = 0, hits = 0;
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x) {
      auto h = IntersectUnitSphere(cam.eye, cam.PixelDirection(f, x, y));
      bool want = h && h->t_exit >= 0;
      int got = hit[y * cam.width + x];
      ASSERT_LE(got, 1);
      hits += want;
      if (want != (got == 1)) {
        // Only acceptable for rays tangent within rounding.
        glm::dvec3 d = glm::normalize(cam.PixelDirection(f, x, y));
        glm::dvec3 perp = cam.eye - glm::dot(cam.eye, d) * d;
        EXPECT_NEAR(glm::length(perp), 1.0, 1e-9) << x << "," << y;
        ++mismatches;
      } else if (want) {
        ASSERT_NEAR(glm::distance(h->entry, entry[y * cam.width + x]), 0, 1e-9 * (1 + glm::length(cam.eye)));
      }
    }
  EXPECT_LE(mismatches, 2);
  if (glm::length(cam.eye) <= 1) { EXPECT_EQ(hits, cam.width * cam.height); }
}

TEST(SphereRaster, MatchesPerPixel) {
  Camera c;
  c.width = 120, c.height = 90;
  for (glm::dvec3 eye : {glm::dvec3(0, 0.4, 2.6), glm::dvec3(0, 0, 1.2), glm::dvec3(3, -2, 1)}) {
    for (double fov : {50.0, 120.0, 170.0, 10.0}) {
      c.eye = eye;
      c.fov_y_deg = fov;
      CompareRaster(c);
    }
  }
  // Sphere off to the side, partly in view.
  c.eye = {0, 0, 2.0};
  c.target = {1.5, 0, 2.0};
  c.fov_y_deg = 90;
  CompareRaster(c);
}

TEST(SphereRaster, EyeInsideOnAndFar) {
  Camera c;
  c.width = 64, c.height = 48;
  c.eye = {0.1, 0.2, 0.3};
  c.target = {0, 0, -1};
  CompareRaster(c);
  c.eye = {0, 0, 1};
  c.target = {0, 0, 0};
  CompareRaster(c);
  c.eye = {0, 0, 1e6};
  c.fov_y_deg = 1e-4;  // the sphere fills about half the view
  CompareRaster(c);
  c.fov_y_deg = 40;  // the sphere is below one pixel
  CompareRaster(c);
}

TEST(SphereRaster, CullsRows) {
  Camera c;
  c.eye = {0, 0, 10};
  c.fov_y_deg = 60;
  SphereRaster r(c);
  EXPECT_GT(r.first_row(), 100);
  EXPECT_LT(r.last_row(), 200);
  RasterStats st = r.Run([](int, int, const SphereHit&) {});
  EXPECT_LT(st.pixels_tested, 2 * st.pixels_hit + 4 * c.height);
}

}  // namespace
}  // namespace lf::geometry
