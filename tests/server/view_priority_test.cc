#include "server/lfserve/view_priority.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "common/geometry/sphere.h"

namespace lf::serve {
namespace {

namespace g = lf::geometry;

proto::View View(glm::dvec3 eye, glm::dvec3 dir, double fov) {
  proto::View v;
  v.mutable_eye()->set_x(eye.x);
  v.mutable_eye()->set_y(eye.y);
  v.mutable_eye()->set_z(eye.z);
  v.mutable_direction()->set_x(dir.x);
  v.mutable_direction()->set_y(dir.y);
  v.mutable_direction()->set_z(dir.z);
  v.set_fov_y_deg(fov);
  return v;
}

std::unique_ptr<ViewPriority> SppLevel(int level, std::vector<uint64_t>* keys) {
  std::vector<glm::dvec3> dirs;
  std::vector<double> radii;
  for (uint64_t d = 0; d < g::PatchCount(g::Generator::kSPP, level); ++d) {
    g::PatchId id = g::PatchId::FromDense(level, d);
    g::Corners c = g::PatchCorners(g::Generator::kSPP, id);
    dirs.push_back(g::Centre(c));
    radii.push_back(g::AngularRadius(c));
    keys->push_back(id.id());
  }
  return MakeSppPriority(dirs, radii);
}

TEST(ViewCone, Extremes) {
  ViewCone far = MakeViewCone(View({0, 0, 1e6}, {0, 0, -1}, 40));
  EXPECT_FALSE(far.eye_inside);
  EXPECT_NEAR(far.sphere_half_angle, 1e-6, 1e-12);
  ViewCone on = MakeViewCone(View({0, 0, 1}, {0, 0, -1}, 40));
  EXPECT_TRUE(on.eye_inside);  // on the sphere counts as inside: every direction may meet it
  ViewCone tiny = MakeViewCone(View({0, 0, 3}, {0, 0, -1}, 1e-9));
  EXPECT_GT(tiny.half_angle, 0);
  EXPECT_LT(tiny.half_angle, 1e-9);
  ViewCone wide = MakeViewCone(View({0, 0, 3}, {0, 0, -1}, 179.9));
  EXPECT_LT(wide.half_angle, M_PI / 2 + 1e-9);
  // The view axis itself is in view; the opposite direction is not.
  EXPECT_GE(ScoreRayDirection(far, {0, 0, -1}, 0), 1.f);
  EXPECT_LT(ScoreRayDirection(far, {0, 0, 1}, 0.1), 1.f);
  // A NaN direction never counts as in view.
  double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_LT(ScoreRayDirection(far, {nan, 0, 0}, 0.1), 1.f);
}

TEST(SppPriority, PencilsFacingTheViewerComeFirst) {
  std::vector<uint64_t> keys;
  auto p = SppLevel(2, &keys);
  std::vector<uint32_t> idx(keys.size());
  for (uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::vector<float> s;
  // Eye on +z looking at the centre: the rays travel along -z, so the pencils
  // with direction near +z (the object seen from +z) are needed.
  p->Score(View({0, 0, 3}, {0, 0, -1}, 40), idx, &s);
  ASSERT_EQ(s.size(), 320u);
  int in_view = 0;
  for (uint32_t i = 0; i < idx.size(); ++i) {
    glm::dvec3 d = g::Centre(g::PatchCorners(g::Generator::kSPP, g::PatchId(keys[i])));
    if (s[i] >= 1.f) {
      ++in_view;
      EXPECT_GT(d.z, 0.5) << i;
    }
    if (d.z < 0) { EXPECT_LT(s[i], 1.f) << i; }
  }
  EXPECT_GT(in_view, 3);
  EXPECT_LT(in_view, 80);
}

TEST(TwoSpherePriority, PairsOnOneLineOfSight) {
  std::vector<glm::dvec3> centres;
  double radius = 0;
  for (int f = 0; f < 60; ++f) {
    centres.push_back(g::Centre(g::TopCorners(g::Generator::k2SP, f)));
    radius = std::max(radius, g::AngularRadius(g::TopCorners(g::Generator::k2SP, f)));
  }
  // One chunk per pair, plus a bad key.
  std::vector<uint64_t> keys;
  for (uint64_t p = 0; p < 3600; ++p) keys.push_back((p << 32) | p);
  keys.push_back((uint64_t{5} << 32) | 3);  // first > last
  auto prio = MakeTwoSpherePriority(centres, 2 * std::sin(radius / 2), keys);
  std::vector<uint32_t> idx(keys.size());
  for (uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::vector<float> s;
  prio->Score(View({0, 0, 4}, {0, 0, -1}, 30), idx, &s);
  EXPECT_EQ(s[3600], 0.f);
  auto extreme = [&](int axis, double sign) {
    int best = 0;
    for (int f = 1; f < 60; ++f) {
      if (sign * centres[f][axis] > sign * centres[best][axis]) best = f;
    }
    return best;
  };
  int top = extreme(2, 1), bottom = extreme(2, -1), px = extreme(0, 1), nx = extreme(0, -1);
  // The line of sight through the centre crosses the nearest and the farthest face.
  EXPECT_GE(s[top * 60 + bottom], 1.f);
  EXPECT_GE(s[bottom * 60 + top], 1.f);
  // A line across the sphere, perpendicular to the view, is not seen from the eye.
  EXPECT_LT(s[px * 60 + nx], 1.f);
  EXPECT_LT(s[nx * 60 + px], 1.f);
  int in_view = 0;
  for (int p = 0; p < 3600; ++p) in_view += s[p] >= 1.f;
  EXPECT_GT(in_view, 36);
  EXPECT_LT(in_view, 1800);
}

}  // namespace
}  // namespace lf::serve
