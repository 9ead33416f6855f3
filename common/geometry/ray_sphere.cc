#include "common/geometry/ray_sphere.h"

#include <algorithm>
#include <limits>

namespace lf::geometry {

namespace {

struct Interval {
  double lo, hi;
};
constexpr double kInf = std::numeric_limits<double>::infinity();

// {s : a s^2 + b s + c >= 0} as up to two intervals.
int QuadraticNonNegative(double a, double b, double c, Interval out[2]) {
  double disc = b * b - 4 * a * c;
  double scale = std::max({std::abs(a), std::abs(b), std::abs(c)});
  if (std::abs(a) <= 1e-14 * scale) {  // linear
    if (b > 0) out[0] = {-c / b, kInf};
    else if (b < 0) out[0] = {-kInf, -c / b};
    else if (c >= 0) out[0] = {-kInf, kInf};
    else return 0;
    return 1;
  }
  if (disc < 0) {
    if (a < 0) return 0;
    out[0] = {-kInf, kInf};
    return 1;
  }
  double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r1 = q / a, r2 = q != 0 ? c / q : r1;
  if (r1 > r2) std::swap(r1, r2);
  if (a < 0) {
    out[0] = {r1, r2};
    return 1;
  }
  out[0] = {-kInf, r1};
  out[1] = {r2, kInf};
  return 2;
}

}  // namespace

SphereRaster::SphereRaster(const Camera& cam) : cam_(cam), f_(cam.MakeFrame()), o_(cam.eye) {
  double oo = glm::dot(o_, o_);
  inside_ = !(oo > 1.0);
  if (!inside_) {
    c_ = -o_ / std::sqrt(oo);
    cos2_ = (oo - 1.0) / oo;
    fc_ = glm::dot(f_.forward, c_);
    rc_ = glm::dot(f_.right, c_);
    uc_ = glm::dot(f_.up, c_);
  }
  y0_ = cam_.height;
  y1_ = 0;
  for (int y = 0; y < cam_.height; ++y) {
    if (Spans(y).count > 0) {
      y0_ = std::min(y0_, y);
      y1_ = y + 1;
    }
  }
  if (y1_ <= y0_) y0_ = y1_ = 0;
}

RowSpans SphereRaster::Spans(int y) const {
  RowSpans sp;
  sp.count = 0;
  const int w = cam_.width;
  if (inside_) {
    sp.x0[0] = 0, sp.x1[0] = w, sp.count = 1;
    return sp;
  }
  const double sy = (1.0 - 2.0 * (y + 0.5) / cam_.height) * f_.tan_half_y;
  const double l0 = fc_ + sy * uc_;  // d.c = l0 + rc sx
  const double a = rc_ * rc_ - cos2_, b = 2 * rc_ * l0, c = l0 * l0 - cos2_ * (1 + sy * sy);
  Interval iv[2];
  int n = QuadraticNonNegative(a, b, c, iv);
  // Forward half: d.c > 0.
  Interval fwd{-kInf, kInf};
  if (rc_ > 0) fwd.lo = -l0 / rc_;
  else if (rc_ < 0) fwd.hi = -l0 / rc_;
  else if (!(l0 > 0)) return sp;
  for (int i = 0; i < n; ++i) {
    double lo = std::max(iv[i].lo, fwd.lo), hi = std::min(iv[i].hi, fwd.hi);
    if (!(lo <= hi)) continue;
    // sx -> pixel x (pixel centre x + 0.5), widened by 2 pixels.
    auto to_x = [&](double sx) { return (sx / f_.tan_half_x + 1.0) * 0.5 * w - 0.5; };
    double xl = std::max(to_x(lo), -4.0), xh = std::min(to_x(hi), w + 4.0);
    int x0 = std::max(0, static_cast<int>(std::floor(xl)) - 2);
    int x1 = std::min(w, static_cast<int>(std::ceil(xh)) + 3);
    if (x1 <= x0) continue;
    if (sp.count == 1 && x0 <= sp.x1[0]) {
      sp.x1[0] = std::max(sp.x1[0], x1);
      continue;
    }
    sp.x0[sp.count] = x0;
    sp.x1[sp.count] = x1;
    ++sp.count;
  }
  return sp;
}

}  // namespace lf::geometry
