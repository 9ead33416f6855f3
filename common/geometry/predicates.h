// Exact geometric predicates on directions.
//
// Orient(p, u, v) is the exact sign of det(p, u, v) = p . (u x v) for the given
// doubles, with symbolic perturbation: an exact zero is broken by treating p as
// p + e*(1, e, e^2), i.e. by the signs of (u x v).x, then .y, then .z (exact).
// Hence Orient(p, u, v) == -Orient(p, v, u) always, it is never 0 when u x v
// != 0, and the plane through the origin, u and v splits every direction.
//
// Evaluation: a floating-point filter (error bound 2e-15 * |p|_1 for |u|, |v|
// <= 1 + 4 ulp) decides almost every call; otherwise an exact expansion sum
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
// < 2^-499 rad), plus the filter bound. Empty for NaN, infinite or zero input.
struct Direction {
  glm::dvec3 p;
  double bound;  // 2e-15 * |p|_1 + 1e-300
};
std::optional<Direction> PrepareDirection(const glm::dvec3& raw);

// Filtered exact orientation with a precomputed normal n = fl(u x v).
inline int Orient(const Direction& d, const glm::dvec3& n, const glm::dvec3& u, const glm::dvec3& v) {
  double s = d.p.x * n.x + d.p.y * n.y + d.p.z * n.z;
  if (s > d.bound) return 1;
  if (s < -d.bound) return -1;
  return OrientExact(d.p, u, v);
}
inline glm::dvec3 Cross(const glm::dvec3& u, const glm::dvec3& v) {
  return glm::dvec3(u.y * v.z - u.z * v.y, u.z * v.x - u.x * v.z, u.x * v.y - u.y * v.x);
}
inline int Orient(const Direction& d, const glm::dvec3& u, const glm::dvec3& v) {
  return Orient(d, Cross(u, v), u, v);
}

}  // namespace lf::geometry
