#include "server/lfserve/view_priority.h"

#include <algorithm>
#include <cmath>

#include "common/geometry/camera.h"

namespace lf::serve {
namespace {

glm::dvec3 ToVec(const proto::Vec3& v) { return {v.x(), v.y(), v.z()}; }

double AngleBetween(const glm::dvec3& a, const glm::dvec3& b) {
  return std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0));
}

bool Usable(const glm::dvec3& v) {
  double l = glm::length(v);
  return l > 0 && std::isfinite(l);
}

// Angle from u to the great-circle arc a -> b (unit vectors, less than pi apart).
double AngleToArc(const glm::dvec3& u, const glm::dvec3& a, const glm::dvec3& b) {
  glm::dvec3 m = glm::cross(a, b);
  double ml = glm::length(m);
  double ends = std::min(AngleBetween(u, a), AngleBetween(u, b));
  if (!(ml > 0)) return ends;
  m /= ml;
  glm::dvec3 p = u - glm::dot(u, m) * m;
  double pl = glm::length(p);
  if (!(pl > 1e-15)) return ends;  // u is a pole of the circle: every point is pi / 2 away
  p /= pl;
  bool between = glm::dot(glm::cross(a, p), m) >= 0 && glm::dot(glm::cross(p, b), m) >= 0;
  return between ? AngleBetween(u, p) : ends;
}

class SppPriority final : public ViewPriority {
 public:
  SppPriority(std::vector<glm::dvec3> dirs, std::vector<double> radii) : dirs_(std::move(dirs)), radii_(std::move(radii)) {}
  void Score(const proto::View& view, std::span<const uint32_t> indices, std::vector<float>* scores) const override {
    ViewFrustum f = MakeViewFrustum(view);
    scores->resize(indices.size());
    for (size_t i = 0; i < indices.size(); ++i) {
      uint32_t c = indices[i];
      // A view ray v needs the pencil whose direction is nearest -v.
      (*scores)[i] = c < dirs_.size() ? ScoreRayDirection(f, -dirs_[c], radii_[c]) : 0.f;
    }
  }

 private:
  std::vector<glm::dvec3> dirs_;
  std::vector<double> radii_;
};

class TwoSpherePriority final : public ViewPriority {
 public:
  TwoSpherePriority(std::vector<glm::dvec3> centres, double radius, std::vector<uint64_t> keys)
      : centres_(std::move(centres)), radius_(radius), keys_(std::move(keys)) {}

  void Score(const proto::View& view, std::span<const uint32_t> indices, std::vector<float>* scores) const override {
    const int F = static_cast<int>(centres_.size());
    const int P = F * F;
    ViewFrustum fr = MakeViewFrustum(view);
    // Per patch: its direction from the eye, its angular radius seen from
    // there, and whether the pyramid's rays reach it.
    std::vector<glm::dvec3> u(F);
    std::vector<double> tol(F);
    std::vector<char> seen(F);
    for (int f = 0; f < F; ++f) {
      glm::dvec3 d = centres_[f] - fr.eye;
      double len = glm::length(d);
      u[f] = len > 0 ? d / len : fr.forward;
      tol[f] = len > 0 ? std::atan(radius_ / len) : M_PI;
      seen[f] = fr.sees_sphere && AngleToPyramid(fr, u[f]) <= tol[f];
    }
    // A pair is in view when one line of sight of the view passes through both
    // patches: from outside both lie ahead in (nearly) one direction; from
    // inside one lies ahead and the other behind.
    std::vector<uint32_t> visible_prefix(P + 1, 0);
    for (int a = 0; a < F; ++a) {
      for (int b = 0; b < F; ++b) {
        int p = a * F + b;
        bool vis;
        if (fr.eye_inside) {
          vis = (seen[a] || seen[b]) && AngleBetween(u[a], -u[b]) <= tol[a] + tol[b];
        } else {
          vis = seen[a] && seen[b] && AngleBetween(u[a], u[b]) <= tol[a] + tol[b];
        }
        visible_prefix[p + 1] = visible_prefix[p] + (vis ? 1 : 0);
      }
    }
    scores->resize(indices.size());
    for (size_t i = 0; i < indices.size(); ++i) {
      uint32_t c = indices[i];
      (*scores)[i] = 0;
      if (c >= keys_.size()) continue;
      uint64_t first = keys_[c] >> 32, last = keys_[c] & 0xFFFFFFFFu;
      if (first > last || last >= static_cast<uint64_t>(P)) continue;
      uint32_t vis = visible_prefix[last + 1] - visible_prefix[first];
      if (vis > 0) (*scores)[i] = 1.f + static_cast<float>(vis) / static_cast<float>(last - first + 1);
    }
  }

 private:
  std::vector<glm::dvec3> centres_;
  double radius_;
  std::vector<uint64_t> keys_;
};

}  // namespace

ViewFrustum MakeViewFrustum(const proto::View& view) {
  ViewFrustum f;
  f.eye = ToVec(view.eye());
  glm::dvec3 d = ToVec(view.direction());
  d = Usable(d) ? glm::normalize(d) : glm::dvec3(0, 0, -1);
  glm::dvec3 up = ToVec(view.up());
  Camera cam;
  cam.eye = glm::dvec3(0);  // the frame depends only on the direction
  cam.target = d;
  cam.up = Usable(up) ? glm::normalize(up) : glm::dvec3(0, 1, 0);
  cam.fov_y_deg = std::clamp(std::isfinite(view.fov_y_deg()) ? view.fov_y_deg() : 40.0, 1e-9, 179.999);
  Camera::Frame fr = cam.MakeFrame();
  f.forward = fr.forward;
  f.right = fr.right;
  f.up = fr.up;
  double aspect = view.aspect() > 0 && std::isfinite(view.aspect()) ? view.aspect() : 1.0;
  f.tan_y = fr.tan_half_y;
  f.tan_x = fr.tan_half_y * aspect;
  const glm::dvec3 F = f.forward, R = f.right, U = f.up;
  f.corners[0] = glm::normalize(F + f.tan_x * R + f.tan_y * U);
  f.corners[1] = glm::normalize(F - f.tan_x * R + f.tan_y * U);
  f.corners[2] = glm::normalize(F - f.tan_x * R - f.tan_y * U);
  f.corners[3] = glm::normalize(F + f.tan_x * R - f.tan_y * U);
  // Face i holds the edge corners[i] -> corners[i + 1]: top, left, bottom, right.
  f.sides[0] = glm::normalize(f.tan_y * F - U);
  f.sides[1] = glm::normalize(f.tan_x * F + R);
  f.sides[2] = glm::normalize(f.tan_y * F + U);
  f.sides[3] = glm::normalize(f.tan_x * F - R);
  double r = glm::length(f.eye);
  f.eye_inside = !(r > 1.0);
  if (!f.eye_inside) {
    f.to_centre = -f.eye / r;
    f.sphere_half_angle = std::asin(std::clamp(1.0 / r, 0.0, 1.0));
    f.sees_sphere = AngleToPyramid(f, f.to_centre) <= f.sphere_half_angle;
  } else {
    f.to_centre = f.forward;
    f.sphere_half_angle = M_PI;
    f.sees_sphere = true;
  }
  return f;
}

double AngleToPyramid(const ViewFrustum& f, const glm::dvec3& u) {
  bool inside = true;
  for (const glm::dvec3& s : f.sides) inside &= glm::dot(u, s) >= 0;
  if (inside) return 0;
  double best = M_PI;
  for (int i = 0; i < 4; ++i) best = std::min(best, AngleToArc(u, f.corners[i], f.corners[(i + 1) % 4]));
  return best;
}

float ScoreRayDirection(const ViewFrustum& f, const glm::dvec3& ray_dir, double radius) {
  if (!f.sees_sphere || !(radius >= 0)) return 0.f;
  double to_axis = AngleBetween(ray_dir, f.forward);
  if (!(to_axis >= 0)) return 0.f;  // NaN direction
  // Cheap rejection: farther from the axis than the pyramid's corners.
  double corner = AngleBetween(f.corners[0], f.forward);
  if (to_axis > corner + radius) return 0.f;
  if (!f.eye_inside && AngleBetween(ray_dir, f.to_centre) > f.sphere_half_angle + radius) return 0.f;
  if (AngleToPyramid(f, ray_dir) > radius) return 0.f;
  float closeness = static_cast<float>(1.0 - to_axis / M_PI);  // [0, 1]
  return 1.f + std::max(closeness, 1e-6f);
}

bool SeesSphere(const proto::View& view) { return MakeViewFrustum(view).sees_sphere; }

std::unique_ptr<ViewPriority> MakeSppPriority(std::vector<glm::dvec3> dirs, std::vector<double> radii) {
  return std::make_unique<SppPriority>(std::move(dirs), std::move(radii));
}

std::unique_ptr<ViewPriority> MakeTwoSpherePriority(std::vector<glm::dvec3> centres, double radius,
                                                    std::vector<uint64_t> keys) {
  return std::make_unique<TwoSpherePriority>(std::move(centres), radius, std::move(keys));
}

}  // namespace lf::serve
