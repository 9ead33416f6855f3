#include "server/lfserve/view_priority.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <gtest/gtest.h>

#include "common/geometry/sphere.h"
#include "server/lfserve/scheduler.h"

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

TEST(ViewFrustum, Extremes) {
  ViewFrustum far = MakeViewFrustum(View({0, 0, 1e6}, {0, 0, -1}, 40));
  EXPECT_FALSE(far.eye_inside);
  EXPECT_TRUE(far.sees_sphere);
  EXPECT_NEAR(far.sphere_half_angle, 1e-6, 1e-12);
  ViewFrustum on = MakeViewFrustum(View({0, 0, 1}, {0, 0, -1}, 40));
  EXPECT_TRUE(on.eye_inside);  // on the sphere counts as inside: every direction may meet it
  ViewFrustum tiny = MakeViewFrustum(View({0, 0, 3}, {0, 0, -1}, 1e-9));
  EXPECT_GT(tiny.tan_y, 0);
  EXPECT_LT(std::atan(tiny.tan_y), 1e-9);
  EXPECT_TRUE(tiny.sees_sphere);
  ViewFrustum wide = MakeViewFrustum(View({0, 0, 3}, {0, 0, -1}, 179.9));
  EXPECT_GT(wide.tan_y, 100);
  // The view axis itself is in view; the opposite direction is not.
  EXPECT_GE(ScoreRayDirection(far, {0, 0, -1}, 0), 1.f);
  EXPECT_LT(ScoreRayDirection(far, {0, 0, 1}, 0.1), 1.f);
  // A NaN direction never counts as in view.
  double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_LT(ScoreRayDirection(far, {nan, 0, 0}, 0.1), 1.f);
}

TEST(ViewFrustum, RealRectangleNotACone) {
  // fov 20 high, aspect 3: 10 degrees up, atan(3 tan 10) = 27.9 degrees sideways.
  proto::View v = View({0, 0, 30}, {0, 0, -1}, 20);
  v.set_aspect(3);
  ViewFrustum f = MakeViewFrustum(v);
  auto dir = [](double ax_deg, double ay_deg) {  // right (+x) and up (+y) of a camera looking along -z
    return glm::normalize(glm::dvec3(std::tan(ax_deg * M_PI / 180), std::tan(ay_deg * M_PI / 180), -1));
  };
  EXPECT_EQ(AngleToPyramid(f, dir(25, 0)), 0);
  EXPECT_EQ(AngleToPyramid(f, dir(-25, 9)), 0);
  EXPECT_NEAR(AngleToPyramid(f, dir(0, 15)), 5 * M_PI / 180, 1e-9);  // above the top face
  EXPECT_GT(AngleToPyramid(f, dir(31, 0)), 2.9 * M_PI / 180);
  // up turns the rectangle: with up = x, the long side is vertical (y).
  v.mutable_up()->set_x(1);
  ViewFrustum g2 = MakeViewFrustum(v);
  EXPECT_EQ(AngleToPyramid(g2, dir(0, 25)), 0);
  EXPECT_GT(AngleToPyramid(g2, dir(15, 0)), 4.9 * M_PI / 180);
  // A zero up is the default (0, 1, 0).
  v.mutable_up()->set_x(0);
  EXPECT_NEAR(glm::length(MakeViewFrustum(v).up - glm::dvec3(0, 1, 0)), 0, 1e-12);
}

TEST(ViewFrustum, ViewThatMissesTheSphere) {
  EXPECT_FALSE(SeesSphere(View({0, 0, 3}, {0, 0, 1}, 40)));      // sphere behind the camera
  EXPECT_FALSE(SeesSphere(View({0, 0, 3}, {1, 0, -0.2}, 40)));   // looking past it, sideways
  EXPECT_TRUE(SeesSphere(View({0, 0, 3}, {1, 0, -1.5}, 40)));    // its rim near the image's left edge
  EXPECT_FALSE(SeesSphere(View({0, 0, 3}, {1, 0, -1.2}, 40)));   // the edge 19.8 degrees off, the rim at 19.5
  EXPECT_TRUE(SeesSphere(View({0, 0, 0.5}, {0, 0, 1}, 5)));      // inside: always
  std::vector<uint64_t> keys;
  auto p = SppLevel(2, &keys);
  std::vector<uint32_t> idx(keys.size());
  for (uint32_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::vector<float> s;
  p->Score(View({0, 0, 3}, {0, 0, 1}, 40), idx, &s);
  for (float x : s) EXPECT_EQ(x, 0.f);
}

// In view: the pencils the given view needs; and the full order of a level.
std::vector<uint32_t> InView(const ViewPriority& p, const proto::View& v, size_t n) {
  std::vector<uint32_t> idx(n), out;
  for (uint32_t i = 0; i < n; ++i) idx[i] = i;
  std::vector<float> s;
  p.Score(v, idx, &s);
  for (uint32_t i = 0; i < n; ++i) {
    if (s[i] >= 1.f) out.push_back(i);
  }
  return out;
}
std::vector<uint32_t> Order(const ViewPriority* p, const proto::View* v, uint32_t chunks) {
  Scheduler s({0, chunks}, 0, {}, p, v);
  std::vector<uint32_t> out;
  while (auto it = s.Next()) {
    if (it->kind == Scheduler::Item::Kind::kChunk) out.push_back(it->value);
  }
  return out;
}

TEST(SppPriority, FieldOfViewAndAspectChangeTheOrder) {
  std::vector<uint64_t> keys;
  auto p = SppLevel(3, &keys);
  const uint32_t n = static_cast<uint32_t>(keys.size());
  proto::View narrow = View({0, 0, 3}, {0, 0, -1}, 5), wide = View({0, 0, 3}, {0, 0, -1}, 40);
  proto::View flat = narrow;
  flat.set_aspect(4);
  auto a = InView(*p, narrow, n), b = InView(*p, wide, n), c = InView(*p, flat, n);
  std::printf("level 3 pencils in view: fov 5 -> %zu, fov 40 -> %zu, fov 5 aspect 4 -> %zu\n", a.size(), b.size(),
              c.size());
  EXPECT_GT(a.size(), 0u);
  EXPECT_LT(a.size() * 3, b.size());
  EXPECT_GE(c.size(), a.size() * 3 / 2);
  EXPECT_TRUE(std::includes(b.begin(), b.end(), a.begin(), a.end()));  // narrow is inside wide
  EXPECT_TRUE(std::includes(c.begin(), c.end(), a.begin(), a.end()));
  // aspect 0 means 1
  proto::View zero = narrow;
  zero.set_aspect(0);
  EXPECT_EQ(InView(*p, zero, n), a);
  // The scheduler's orders differ accordingly.
  EXPECT_NE(Order(p.get(), &narrow, n), Order(p.get(), &wide, n));
  EXPECT_NE(Order(p.get(), &narrow, n), Order(p.get(), &flat, n));
  // Pencils not in view keep file order, after the ones in view.
  std::vector<uint32_t> o = Order(p.get(), &narrow, n);
  EXPECT_TRUE(std::is_sorted(o.begin() + static_cast<long>(a.size()), o.end()));
}

TEST(SppPriority, ViewMissingTheSphereLeavesTheOrder) {
  std::vector<uint64_t> keys;
  auto p = SppLevel(2, &keys);
  const uint32_t n = static_cast<uint32_t>(keys.size());
  proto::View seen = View({0, 0, 3}, {0, 0, -1}, 40), away = View({0, 0, 3}, {0, 0, 1}, 40);
  // At the start: file order.
  std::vector<uint32_t> file(n);
  for (uint32_t i = 0; i < n; ++i) file[i] = i;
  EXPECT_EQ(Order(p.get(), &away, n), file);
  // Mid-level: the previous view's order goes on.
  Scheduler s({0, n}, 0, {}, p.get(), &seen);
  std::vector<uint32_t> got;
  for (int i = 0; i < 10; ++i) got.push_back(s.Next()->value);
  EXPECT_FALSE(s.SetView(away));
  while (auto it = s.Next()) {
    if (it->kind == Scheduler::Item::Kind::kChunk) got.push_back(it->value);
  }
  EXPECT_EQ(got, Order(p.get(), &seen, n));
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
  // A narrower or squarer view sees fewer pairs; one that misses the sphere, none.
  auto count = [&](const proto::View& v) {
    std::vector<float> t;
    prio->Score(v, idx, &t);
    int k = 0;
    for (int q = 0; q < 3600; ++q) k += t[q] >= 1.f;
    return k;
  };
  proto::View narrow = View({0, 0, 4}, {0, 0, -1}, 4), flat = narrow;
  flat.set_aspect(4);
  int n_narrow = count(narrow), n_flat = count(flat);
  std::printf("2SP pairs in view: fov 30 -> %d, fov 4 -> %d, fov 4 aspect 4 -> %d\n", in_view, n_narrow, n_flat);
  EXPECT_GT(n_narrow, 0);
  EXPECT_LT(n_narrow, in_view);
  EXPECT_GT(n_flat, n_narrow);
  EXPECT_EQ(count(View({0, 0, 4}, {0, 0, 1}, 30)), 0);
  EXPECT_FALSE(SeesSphere(View({0, 0, 4}, {0, 0, 1}, 30)));
}

}  // namespace
}  // namespace lf::serve
