#include "common/geometry/ray_sphere.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <utility>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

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

SphereRaster::RowWalk SphereRaster::StartSpan(int y, int x) const {
  // The same expressions as Run, so the same bits.
  const double w = cam_.width, h = cam_.height;
  const double sy = (1.0 - 2.0 * (y + 0.5) / h) * f_.tan_half_y;
  RowWalk r;
  r.dsx = 2.0 / w * f_.tan_half_x;
  r.base = f_.forward + sy * f_.up;
  const double ob = glm::dot(o_, r.base), orr = glm::dot(o_, f_.right);
  const double bb = glm::dot(r.base, r.base), br = glm::dot(r.base, f_.right);
  r.sx = (2.0 * (x + 0.5) / w - 1.0) * f_.tan_half_x;
  r.b = ob + r.sx * orr;
  r.a = bb + 2.0 * r.sx * br + r.sx * r.sx;
  r.da = 2.0 * br * r.dsx + (2.0 * r.sx + r.dsx) * r.dsx;
  r.dda = 2.0 * r.dsx * r.dsx;
  r.db = orr * r.dsx;
  return r;
}

namespace {

// Per-pixel inputs and outputs of one chunk, structure of arrays.
struct ChunkLanes {
  alignas(64) double sx[SphereRaster::kChunk], a[SphereRaster::kChunk], b[SphereRaster::kChunk];
  alignas(64) double ex[SphereRaster::kChunk], ey[SphereRaster::kChunk], ez[SphereRaster::kChunk];
  alignas(64) int64_t hit[SphereRaster::kChunk];
};

struct RayConsts {
  double bx, by, bz;  // row base direction
  double rx, ry, rz;  // camera right
  double ox, oy, oz;  // eye
  double c;           // o.o - 1
  bool inside;
};

// Run's per-pixel arithmetic on lane i: every operation of Run in the same
// order (glm's dot is (x + y) + z); this file is compiled without fused
// multiply-add contraction (CMakeLists.txt), so each lane's bits are Run's.
inline void EntryLane(const RayConsts& k, int i, ChunkLanes* l) {
  const double sx = l->sx[i], a = l->a[i], b = l->b[i];
  const double dx = k.bx + sx * k.rx, dy = k.by + sx * k.ry, dz = k.bz + sx * k.rz;
  const double r = b / a;
  const double px = k.ox - r * dx, py = k.oy - r * dy, pz = k.oz - r * dz;
  double disc = a * (1.0 - (px * px + py * py + pz * pz));
  if (k.inside && disc < 0) disc = 0;
  l->hit[i] = 0;
  l->ex[i] = l->ey[i] = l->ez[i] = 0;
  if (!(disc >= 0)) return;
  const double q = -(b + std::copysign(std::sqrt(disc), b));
  double t0 = q != 0 ? q / a : 0.0, t1 = q != 0 ? k.c / q : 0.0;
  if (t0 > t1) std::swap(t0, t1);
  l->hit[i] = t1 >= 0;
  l->ex[i] = k.ox + t0 * dx;
  l->ey[i] = k.oy + t0 * dy;
  l->ez[i] = k.oz + t0 * dz;
}

#if defined(__x86_64__)
// The same on 8 lanes at a time (lanes [0, m) rounded up to 8; the caller
// fills the padding): IEEE operations in the same order give the same bits,
// selects replace the branches.
[[gnu::target("avx512f,avx512dq")]] void EntryLanesAvx512(const RayConsts& k, int m, ChunkLanes* l) {
  const __m512d bx = _mm512_set1_pd(k.bx), by = _mm512_set1_pd(k.by), bz = _mm512_set1_pd(k.bz);
  const __m512d rx = _mm512_set1_pd(k.rx), ry = _mm512_set1_pd(k.ry), rz = _mm512_set1_pd(k.rz);
  const __m512d ox = _mm512_set1_pd(k.ox), oy = _mm512_set1_pd(k.oy), oz = _mm512_set1_pd(k.oz);
  const __m512d c = _mm512_set1_pd(k.c), one = _mm512_set1_pd(1.0), zero = _mm512_setzero_pd();
  const __m512d sign = _mm512_set1_pd(-0.0);
  for (int i = 0; i < m; i += 8) {
    const __m512d sx = _mm512_load_pd(l->sx + i), a = _mm512_load_pd(l->a + i), b = _mm512_load_pd(l->b + i);
    const __m512d dx = _mm512_add_pd(bx, _mm512_mul_pd(sx, rx));
    const __m512d dy = _mm512_add_pd(by, _mm512_mul_pd(sx, ry));
    const __m512d dz = _mm512_add_pd(bz, _mm512_mul_pd(sx, rz));
    const __m512d r = _mm512_div_pd(b, a);
    const __m512d px = _mm512_sub_pd(ox, _mm512_mul_pd(r, dx));
    const __m512d py = _mm512_sub_pd(oy, _mm512_mul_pd(r, dy));
    const __m512d pz = _mm512_sub_pd(oz, _mm512_mul_pd(r, dz));
    const __m512d pp =
        _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(px, px), _mm512_mul_pd(py, py)), _mm512_mul_pd(pz, pz));
    __m512d disc = _mm512_mul_pd(a, _mm512_sub_pd(one, pp));
    if (k.inside) disc = _mm512_mask_mov_pd(disc, _mm512_cmp_pd_mask(disc, zero, _CMP_LT_OQ), zero);
    const __mmask8 ok = _mm512_cmp_pd_mask(disc, zero, _CMP_GE_OQ);
    const __m512d root = _mm512_maskz_sqrt_pd(ok, disc);
    const __m512d signed_root = _mm512_or_pd(_mm512_andnot_pd(sign, root), _mm512_and_pd(sign, b));
    const __m512d q = _mm512_xor_pd(_mm512_add_pd(b, signed_root), sign);  // -(b + copysign(root, b))
    const __mmask8 qnz = _mm512_cmp_pd_mask(q, zero, _CMP_NEQ_UQ);
    const __m512d t0r = _mm512_maskz_mov_pd(qnz, _mm512_div_pd(q, a));
    const __m512d t1r = _mm512_maskz_mov_pd(qnz, _mm512_div_pd(c, q));
    const __mmask8 swap = _mm512_cmp_pd_mask(t0r, t1r, _CMP_GT_OQ);
    const __m512d t0 = _mm512_mask_mov_pd(t0r, swap, t1r), t1 = _mm512_mask_mov_pd(t1r, swap, t0r);
    const __mmask8 hit = ok & _mm512_cmp_pd_mask(t1, zero, _CMP_GE_OQ);
    _mm512_store_epi64(l->hit + i, _mm512_maskz_set1_epi64(hit, 1));
    _mm512_store_pd(l->ex + i, _mm512_add_pd(ox, _mm512_mul_pd(t0, dx)));
    _mm512_store_pd(l->ey + i, _mm512_add_pd(oy, _mm512_mul_pd(t0, dy)));
    _mm512_store_pd(l->ez + i, _mm512_add_pd(oz, _mm512_mul_pd(t0, dz)));
  }
}
std::atomic<bool> g_avx512_entries{true};
bool CpuHasAvx512() {
  static const bool k = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
  return k;
}
#endif
void EntryLanesBase(const RayConsts& k, int m, ChunkLanes* l) {
  for (int i = 0; i < m; ++i) EntryLane(k, i, l);
}

}  // namespace

void SphereRaster::UseAvx512Entries(bool on) {
#if defined(__x86_64__)
  g_avx512_entries.store(on, std::memory_order_relaxed);
#else
  (void)on;
#endif
}

void SphereRaster::EntryChunkHits(RowWalk* w, int x, int m, EntryChunk* out) const {
  ChunkLanes l;
  // The forward differences, in Run's order (sequential).
  double sx = w->sx, a = w->a, b = w->b, da = w->da;
  for (int i = 0; i < m; ++i) {
    l.sx[i] = sx;
    l.a[i] = a;
    l.b[i] = b;
    sx += w->dsx;
    b += w->db;
    a += da;
    da += w->dda;
  }
  w->sx = sx, w->a = a, w->b = b, w->da = da;
  for (int i = m; i < ((m + 7) & ~7); ++i) l.sx[i] = l.a[i] = l.b[i] = 1.0;  // vector padding
  RayConsts k;
  k.bx = w->base.x, k.by = w->base.y, k.bz = w->base.z;
  k.rx = f_.right.x, k.ry = f_.right.y, k.rz = f_.right.z;
  k.ox = o_.x, k.oy = o_.y, k.oz = o_.z;
  k.c = glm::dot(o_, o_) - 1.0;
  k.inside = inside_;
#if defined(__x86_64__)
  if (CpuHasAvx512() && g_avx512_entries.load(std::memory_order_relaxed))
    EntryLanesAvx512(k, m, &l);
  else
#endif
    EntryLanesBase(k, m, &l);
  int n = 0;
  for (int i = 0; i < m; ++i) {
    out->x[n] = x + i;
    out->entry[n] = glm::dvec3(l.ex[i], l.ey[i], l.ez[i]);
    n += static_cast<int>(l.hit[i]);
  }
  out->count = n;
}

}  // namespace lf::geometry
