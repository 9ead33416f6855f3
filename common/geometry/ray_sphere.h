// Rays and the unit sphere (centred at the origin; a model is scaled into it).
//
// IntersectUnitSphere: the two points where the LINE o + t d meets the sphere,
// t_entry <= t_exit, from a numerically stable quadratic: with b = o.d,
// a = d.d, the discriminant is evaluated as a * (1 - |o - (b/a) d|^2) (no
// cancellation for far eyes) and the roots as q / a and c / q with
// q = -(b + sign(b) sqrt(disc)) (no cancellation for near-tangent rays).
// A tangent ray (disc == 0) is a hit with t_entry == t_exit. An eye inside or
// on the sphere always hits; then t_entry <= 0 (the entry point lies behind or
// at the eye: a light-field line is the whole line). Empty for a miss, for
// d == 0 and for NaN/infinite input.
//
// RasterUnitSphere: for a perspective Camera, calls fn(x, y, hit) for every
// pixel whose ray meets the sphere, skipping whole rows and, per row, whole
// column ranges (the paper's culling): the discriminant's sign is a quadratic
// in the pixel coordinates (for an eye outside, the well-conditioned cone form
// (d.c)^2 - cos^2(alpha) d.d with c = -o/|o|, sin(alpha) = 1/|o|); each row's
// quadratic in x is solved for its column range, and along the row the
// coefficients are updated by forward differencing (second differences are
// constant). Pixels exactly on the silhouette count as hits when the stable
// per-pixel test says so; every reported pixel's points come from the same
// stable formula as IntersectUnitSphere (so raster and single rays agree).
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>

#include <glm/glm.hpp>

#include "common/geometry/camera.h"

namespace lf::geometry {

struct SphereHit {
  double t_entry, t_exit;
  glm::dvec3 entry, exit;  // o + t d
};

inline std::optional<SphereHit> IntersectUnitSphere(const glm::dvec3& o, const glm::dvec3& d) {
  double a = glm::dot(d, d);
  if (!(a > 0) || !std::isfinite(a) || !std::isfinite(o.x + o.y + o.z)) return std::nullopt;
  double b = glm::dot(o, d);
  double c = glm::dot(o, o) - 1.0;
  glm::dvec3 perp = o - (b / a) * d;
  double disc = a * (1.0 - glm::dot(perp, perp));
  if (c <= 0 && disc < 0) disc = 0;  // eye inside/on: always a hit (rounding guard)
  if (!(disc >= 0)) return std::nullopt;
  double q = -(b + std::copysign(std::sqrt(disc), b));
  double t0, t1;
  if (q != 0) {
    t0 = q / a;
    t1 = c / q;
  } else {  // b == 0 and disc == 0: tangent through the closest point
    t0 = t1 = 0;
  }
  if (t0 > t1) std::swap(t0, t1);
  return SphereHit{t0, t1, o + t0 * d, o + t1 * d};
}

struct RasterStats {
  int64_t rows_visited = 0;    // rows with at least one candidate column
  int64_t pixels_tested = 0;   // pixels inside the culled column ranges
  int64_t pixels_hit = 0;
};

// Per-row column range [x0, x1) (x1 <= x0: empty) of pixels that may hit the
// sphere, from the row quadratic; exact-ish, widened by one pixel each side.
// Up to two ranges (an eye inside sees the sphere everywhere: one full range).
struct RowSpans {
  int x0[2], x1[2];
  int count;
};

// Precomputed culling for one camera.
class SphereRaster {
 public:
  explicit SphereRaster(const Camera& cam);
  const Camera::Frame& frame() const { return f_; }
  // Rows [y0, y1) that may contain hits.
  int first_row() const { return y0_; }
  int last_row() const { return y1_; }
  RowSpans Spans(int y) const;

  // Calls fn(x, y, const SphereHit&) for every hit pixel of rows [y_begin,
  // y_end) (clamped to the culled rows). Returns what it did.
  template <class Fn>
  RasterStats Run(Fn&& fn, int y_begin = 0, int y_end = 1 << 30) const;
  // Same pixels, but only the entry point: calls fn(x, y, const glm::dvec3&
  // entry) with entry bit-identical to Run's hit.entry (no exit point).
  // Computed a row chunk at a time (RunEntryChunks).
  template <class Fn>
  RasterStats RunEntry(Fn&& fn, int y_begin = 0, int y_end = 1 << 30) const;

  // The hit pixels of up to kChunk consecutive pixels of one row, in order of
  // x, with entry points bit-identical to Run's hit.entry.
  static constexpr int kChunk = 512;
  struct EntryChunk {
    int y = 0;
    int count = 0;
    int x[kChunk];
    glm::dvec3 entry[kChunk];
  };
  // Calls fn(const EntryChunk&) for each chunk with at least one hit, in
  // raster order (a row span of more than kChunk pixels gives several
  // chunks); the same pixels and entries as RunEntry. The per-pixel
  // quadratic runs in vectors (AVX-512 where the CPU has it, else the
  // compiler's SSE2 code): the same operations in the same order, no fused
  // multiply-add, so the bits are Run's.
  template <class Fn>
  RasterStats RunEntryChunks(Fn&& fn, int y_begin = 0, int y_end = 1 << 30) const;
  // RunEntryChunks' kernel: AVX-512 where the CPU has it (true, the default)
  // or the scalar loop (false). For tests and benchmarks; process-wide.
  static void UseAvx512Entries(bool on);

 private:
  // Forward-difference state of one row span (see Run).
  struct RowWalk {
    glm::dvec3 base;  // forward + sy * up
    double sx, a, b, da, dsx, dda, db;
  };
  RowWalk StartSpan(int y, int x) const;
  // Pixels [x, x + m) of the span (m <= kChunk): the hits into *out
  // (out->count, x, entry); advances w by m pixels.
  void EntryChunkHits(RowWalk* w, int x, int m, EntryChunk* out) const;

  Camera cam_;
  Camera::Frame f_;
  glm::dvec3 o_;
  bool inside_;    // eye inside or on the sphere: every pixel hits
  double cos2_;    // cos^2(alpha) for an eye outside
  glm::dvec3 c_;   // -o/|o|
  int y0_ = 0, y1_ = 0;
  // Cone form E = (d.c)^2 - cos2 * d.d with d = F + sx R + sy U: the frame's
  // components of c.
  double fc_ = 0, rc_ = 0, uc_ = 0;
};

template <class Fn>
RasterStats SphereRaster::Run(Fn&& fn, int y_begin, int y_end) const {
  RasterStats st;
  int yb = y_begin > y0_ ? y_begin : y0_;
  int ye = y_end < y1_ ? y_end : y1_;
  const double w = cam_.width, h = cam_.height;
  const double oo = glm::dot(o_, o_);
  const double c = oo - 1.0;
  for (int y = yb; y < ye; ++y) {
    RowSpans sp = Spans(y);
    if (sp.count == 0) continue;
    ++st.rows_visited;
    const double sy = (1.0 - 2.0 * (y + 0.5) / h) * f_.tan_half_y;
    const double dsx = 2.0 / w * f_.tan_half_x;
    // d(x) = base + sx(x) R: linear in x; b = o.d linear, a = d.d quadratic,
    // updated by forward differences.
    const glm::dvec3 base = f_.forward + sy * f_.up;
    const double ob = glm::dot(o_, base), orr = glm::dot(o_, f_.right);
    const double bb = glm::dot(base, base), br = glm::dot(base, f_.right);
    for (int s = 0; s < sp.count; ++s) {
      int x = sp.x0[s];
      double sx = (2.0 * (x + 0.5) / w - 1.0) * f_.tan_half_x;
      double b = ob + sx * orr;
      double a = bb + 2.0 * sx * br + sx * sx;  // |R| = 1
      double da = 2.0 * br * dsx + (2.0 * sx + dsx) * dsx;
      const double dda = 2.0 * dsx * dsx;
      const double db = orr * dsx;
      for (; x < sp.x1[s]; ++x) {
        ++st.pixels_tested;
        glm::dvec3 d = base + sx * f_.right;
        // Stable discriminant (see IntersectUnitSphere).
        glm::dvec3 perp = o_ - (b / a) * d;
        double disc = a * (1.0 - glm::dot(perp, perp));
        if (inside_ && disc < 0) disc = 0;
        if (disc >= 0) {
          double q = -(b + std::copysign(std::sqrt(disc), b));
          double t0 = q != 0 ? q / a : 0.0, t1 = q != 0 ? c / q : 0.0;
          if (t0 > t1) std::swap(t0, t1);
          if (t1 >= 0) {  // the sphere is (partly) in front of the eye
            SphereHit hit{t0, t1, o_ + t0 * d, o_ + t1 * d};
            ++st.pixels_hit;
            fn(x, y, hit);
          }
        }
        sx += dsx;
        b += db;
        a += da;
        da += dda;
      }
    }
  }
  return st;
}

template <class Fn>
RasterStats SphereRaster::RunEntryChunks(Fn&& fn, int y_begin, int y_end) const {
  RasterStats st;
  int yb = y_begin > y0_ ? y_begin : y0_;
  int ye = y_end < y1_ ? y_end : y1_;
  EntryChunk chunk;
  for (int y = yb; y < ye; ++y) {
    RowSpans sp = Spans(y);
    if (sp.count == 0) continue;
    ++st.rows_visited;
    chunk.y = y;
    for (int s = 0; s < sp.count; ++s) {
      RowWalk w = StartSpan(y, sp.x0[s]);
      for (int x = sp.x0[s]; x < sp.x1[s]; x += kChunk) {
        const int m = sp.x1[s] - x < kChunk ? sp.x1[s] - x : kChunk;
        EntryChunkHits(&w, x, m, &chunk);
        st.pixels_tested += m;
        st.pixels_hit += chunk.count;
        if (chunk.count > 0) fn(static_cast<const EntryChunk&>(chunk));
      }
    }
  }
  return st;
}

template <class Fn>
RasterStats SphereRaster::RunEntry(Fn&& fn, int y_begin, int y_end) const {
  return RunEntryChunks(
      [&](const EntryChunk& c) {
        for (int i = 0; i < c.count; ++i) fn(c.x[i], c.y, c.entry[i]);
      },
      y_begin, y_end);
}

}  // namespace lf::geometry
