#include "server/lfserve/view_priority.h"

#include <algorithm>
#include <cmath>

namespace lf::serve {
namespace {

glm::dvec3 ToVec(const proto::Vec3& v) { return {v.x(), v.y(), v.z()}; }

double AngleBetween(const glm::dvec3& a, const glm::dvec3& b) {
  return std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0));
}

class SppPriority final : public ViewPriority {
 public:
  SppPriority(std::vector<glm::dvec3> dirs, std::vector<double> radii) : dirs_(std::move(dirs)), radii_(std::move(radii)) {}
  void Score(const proto::View& view, std::span<const uint32_t> indices, std::vector<float>* scores) const override {
    ViewCone cone = MakeViewCone(view);
    scores->resize(indices.size());
    for (size_t i = 0; i < indices.size(); ++i) {
      uint32_t c = indices[i];
      if (c >= dirs_.size()) {
        (*scores)[i] = 0;
        continue;
      }
      (*scores)[i] = ScoreRayDirection(cone, -dirs_[c], radii_[c]);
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
    ViewCone cone = MakeViewCone(view);
    // Per pair: in view, and how close to the view axis; prefix sums for ranges.
    std::vector<uint32_t> visible_prefix(P + 1, 0);
    std::vector<float> best(P, 0.f);
    std::vector<glm::dvec3> u(F);
    std::vector<double> tol(F);
    for (int f = 0; f < F; ++f) {
      glm::dvec3 d = centres_[f] - cone.eye;
      double len = glm::length(d);
      u[f] = len > 0 ? d / len : cone.forward;
      tol[f] = len > 0 ? std::atan(radius_ / len) : M_PI;
    }
    for (int a = 0; a < F; ++a) {
      for (int b = 0; b < F; ++b) {
        int p = a * F + b;
        // Collinear with the eye: same direction from an outside eye, opposite from inside.
        double sep = cone.eye_inside ? AngleBetween(u[a], -u[b]) : AngleBetween(u[a], u[b]);
        double t = tol[a] + tol[b];
        bool vis = sep <= t;
        float sa = ScoreRayDirection(cone, u[a], tol[a]);
        float sb = cone.eye_inside ? ScoreRayDirection(cone, u[b], tol[b]) : sa;
        float s = std::max(sa, sb);
        if (!vis && s >= 1.f) s = 0.999f * (s - 1.f);  // in the frustum but not one line: not needed now
        if (vis && s < 1.f) vis = false;
        best[p] = s;
        visible_prefix[p + 1] = visible_prefix[p] + (vis ? 1 : 0);
      }
    }
    scores->resize(indices.size());
    for (size_t i = 0; i < indices.size(); ++i) {
      uint32_t c = indices[i];
      if (c >= keys_.size()) {
        (*scores)[i] = 0;
        continue;
      }
      uint64_t first = keys_[c] >> 32, last = keys_[c] & 0xFFFFFFFFu;
      if (first > last || last >= static_cast<uint64_t>(P)) {
        (*scores)[i] = 0;
        continue;
      }
      uint32_t vis = visible_prefix[last + 1] - visible_prefix[first];
      if (vis > 0) {
        (*scores)[i] = 1.f + static_cast<float>(vis) / static_cast<float>(last - first + 1);
      } else {
        float m = 0;
        for (uint64_t p = first; p <= last; ++p) m = std::max(m, best[p] >= 1.f ? 0.999f : best[p]);
        (*scores)[i] = m;
      }
    }
  }

 private:
  std::vector<glm::dvec3> centres_;
  double radius_;
  std::vector<uint64_t> keys_;
};

}  // namespace

ViewCone MakeViewCone(const proto::View& view) {
  ViewCone c;
  c.eye = ToVec(view.eye());
  glm::dvec3 f = ToVec(view.direction());
  double fl = glm::length(f);
  c.forward = fl > 0 && std::isfinite(fl) ? f / fl : glm::dvec3(0, 0, -1);
  double aspect = view.aspect() > 0 ? view.aspect() : 1.0;
  double ty = std::tan(std::clamp(view.fov_y_deg(), 1e-9, 179.999) * M_PI / 360.0);
  double tx = ty * aspect;
  c.half_angle = std::atan(std::sqrt(tx * tx + ty * ty));
  double r = glm::length(c.eye);
  c.eye_inside = !(r > 1.0);
  if (!c.eye_inside) {
    c.to_centre = -c.eye / r;
    c.sphere_half_angle = std::asin(std::clamp(1.0 / r, 0.0, 1.0));
  } else {
    c.to_centre = c.forward;
    c.sphere_half_angle = M_PI;
  }
  return c;
}

float ScoreRayDirection(const ViewCone& cone, const glm::dvec3& ray_dir, double radius) {
  double to_axis = AngleBetween(ray_dir, cone.forward);
  bool in_frustum = to_axis <= cone.half_angle + radius;
  bool hits_sphere = cone.eye_inside || AngleBetween(ray_dir, cone.to_centre) <= cone.sphere_half_angle + radius;
  float closeness = static_cast<float>(1.0 - to_axis / M_PI);  // [0, 1]
  if (!(closeness >= 0.f)) return 0.f;  // NaN direction
  if (in_frustum && hits_sphere) return 1.f + std::max(closeness, 1e-6f);
  return std::min(closeness, 0.999f);
}

std::unique_ptr<ViewPriority> MakeSppPriority(std::vector<glm::dvec3> dirs, std::vector<double> radii) {
  return std::make_unique<SppPriority>(std::move(dirs), std::move(radii));
}

std::unique_ptr<ViewPriority> MakeTwoSpherePriority(std::vector<glm::dvec3> centres, double radius,
                                                    std::vector<uint64_t> keys) {
  return std::make_unique<TwoSpherePriority>(std::move(centres), radius, std::move(keys));
}

}  // namespace lf::serve
