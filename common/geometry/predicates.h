// Exact geometric predicates on directions.
//
// Orient(p, u, v) is the exact sign of det(p, u, v) = p . (u x v) for the given
// doubles, with symbolic perturbation: an exact zero is broken by treating p as
// p + e*(1, e, e^2), i.e. by the signs of (u x v).x, then .y, then .z (exact).
// Hence Orient(p, u, v) == -Orient(p, v, u) always, it is never 0 when u x v
// != 0, and the plane through the origin, u and v splits every direction.
//
// Evaluation: a floating-point filter (see Orient below) decides almost every call; otherwise an exact expansion sum
// (Dekker products, Shewchuk's grow-expansion) decides. Exactness needs no
// underflow: REQUIRES every nonzero component of p to be >= 2^-500 and of u, v
// to be >= 2^-150 in magnitude, |p|, |u|, |v| <= 2 (PrepareDirection() and
// Midpoint() guarantee this).
#pragma once

#include <atomic>
#include <cmath>
#include <cstdint>
#include <optional>

#include <glm/glm.hpp>

namespace lf::geometry {

// Times the exact fallback ran (relaxed; for benchmarks and notes).
extern std::atomic<uint64_t> g_exact_fallbacks;

// Exact sign of det(p, u, v) (-1 or +1; 0 only if u x v == 0 exactly).
int OrientExact(const glm::dvec3& p, const glm::dvec3& u, const glm::dvec3& v);

// A direction prepared for the predicates: scaled by a power of two so that
// its largest component is in [0.5, 1) (exact: the direction is unchanged),
// components below 2^-500 of that flushed to zero (moves the direction by
// < 2^-499 rad), plus its 1-norm for the filter. Empty for NaN, infinite or
// zero input.
struct Direction {
  glm::dvec3 p;
  double norm1;  // |p.x| + |p.y| + |p.z|
};
std::optional<Direction> PrepareDirection(const glm::dvec3& raw);

inline glm::dvec3 Cross(const glm::dvec3& u, const glm::dvec3& v) {
  return glm::dvec3(u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, u.x * v.y - u.y * v.x);
}

// The filter's view of the plane through u and v: n = fl(u x (v - u)) (the
// same plane as u x v, but with an error proportional to |v - u|, so the
// filter stays sharp for tiny patches) and w1 = |v - u|_1.
struct EdgePlane {
  glm::dvec3 n;
  double w1;
};
inline EdgePlane MakeEdgePlane(const glm::dvec3& u, const glm::dvec3& v) {
  glm::dvec3 w = v - u;
  return {Cross(u, w), std::abs(w.x) + std::abs(w.y) + std::abs(w.z)};
}

// Filtered exact orientation. Error bound of the filter: |fl(p.n) - det| <=
// 12 ulp * |p|_1 * |v - u|_1 for |u|, |v| <= 1 + 4 ulp; 4e-15 is used.
inline int Orient(const Direction& d, const EdgePlane& e, const glm::dvec3& u, const glm::dvec3& v) {
  double s = d.p.x * e.n.x + d.p.y * e.n.y + d.p.z * e.n.z;
  double bound = 4e-15 * d.norm1 * e.w1 + 1e-300;
  if (s > bound) return 1;
  if (s < -bound) return -1;
  return OrientExact(d.p, u, v);
}
inline int Orient(const Direction& d, const glm::dvec3& u, const glm::dvec3& v) {
  return Orient(d, MakeEdgePlane(u, v), u, v);
}

}  // namespace lf::geometry
