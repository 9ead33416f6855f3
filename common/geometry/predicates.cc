#include "common/geometry/predicates.h"

#include <cmath>
#include <cstring>

namespace lf::geometry {

std::atomic<uint64_t> g_exact_fallbacks{0};

namespace {

// Dekker/Knuth error-free transformations (round-to-nearest doubles, no
// overflow/underflow: see the REQUIRES in predicates.h).
inline void TwoSum(double a, double b, double* s, double* e) {
  double x = a + b;
  double bv = x - a;
  double av = x - bv;
  *s = x;
  *e = (a - av) + (b - bv);
}
inline void Split(double a, double* hi, double* lo) {
  constexpr double kSplitter = 134217729.0;  // 2^27 + 1
  double c = kSplitter * a;
  double big = c - a;
  *hi = c - big;
  *lo = a - *hi;
}
inline void TwoProduct(double a, double b, double* p, double* e) {
  double x = a * b;
  double ah, al, bh, bl;
  Split(a, &ah, &al);
  Split(b, &bh, &bl);
  double err1 = x - ah * bh;
  double err2 = err1 - al * bh;
  double err3 = err2 - ah * bl;
  *p = x;
  *e = al * bl - err3;
}

// A nonoverlapping expansion, increasing magnitude (Shewchuk's
// grow-expansion with zero elimination).
struct Expansion {
  double c[64];
  int n = 0;
  void Add(double b) {
    if (b == 0) return;
    int m = 0;
    double q = b;
    for (int i = 0; i < n; ++i) {
      double s, e;
      TwoSum(q, c[i], &s, &e);
      if (e != 0) c[m++] = e;
      q = s;
    }
    if (q != 0) c[m++] = q;
    n = m;
  }
  int Sign() const {
    for (int i = n - 1; i >= 0; --i) {
      if (c[i] > 0) return 1;
      if (c[i] < 0) return -1;
    }
    return 0;
  }
};

// Adds s * p * u * v exactly (s = +-1).
void AddTriple(Expansion* x, double s, double p, double u, double v) {
  double h, l;
  TwoProduct(u, v, &h, &l);
  double h1, l1, h2, l2;
  TwoProduct(p, h, &h1, &l1);
  TwoProduct(p, l, &h2, &l2);
  x->Add(s * h1);
  x->Add(s * l1);
  x->Add(s * h2);
  x->Add(s * l2);
}

// Exact sign of a*b - c*d.
int SignDiffProducts(double a, double b, double c, double d) {
  double h1, l1, h2, l2;
  TwoProduct(a, b, &h1, &l1);
  TwoProduct(c, d, &h2, &l2);
  Expansion x;
  x.Add(h1);
  x.Add(l1);
  x.Add(-h2);
  x.Add(-l2);
  return x.Sign();
}

}  // namespace

int OrientExact(const glm::dvec3& p, const glm::dvec3& u, const glm::dvec3& v) {
  g_exact_fallbacks.fetch_add(1, std::memory_order_relaxed);
  Expansion x;
  AddTriple(&x, 1, p.x, u.y, v.z);
  AddTriple(&x, -1, p.x, u.z, v.y);
  AddTriple(&x, 1, p.y, u.z, v.x);
  AddTriple(&x, -1, p.y, u.x, v.z);
  AddTriple(&x, 1, p.z, u.x, v.y);
  AddTriple(&x, -1, p.z, u.y, v.x);
  int s = x.Sign();
  if (s != 0) return s;
  // Symbolic perturbation p + e (1, e, e^2): signs of (u x v).x, .y, .z.
  if ((s = SignDiffProducts(u.y, v.z, u.z, v.y)) != 0) return s;
  if ((s = SignDiffProducts(u.z, v.x, u.x, v.z)) != 0) return s;
  return SignDiffProducts(u.x, v.y, u.y, v.x);
}

std::optional<Direction> PrepareDirection(const glm::dvec3& raw) {
  double m = std::max(std::abs(raw.x), std::max(std::abs(raw.y), std::abs(raw.z)));
  if (!(m > 0) || std::isnan(raw.x + raw.y + raw.z)) return std::nullopt;
  uint64_t bits;
  std::memcpy(&bits, &m, 8);
  const int biased = static_cast<int>(bits >> 52);  // m is positive
  if (biased == 0x7FF) return std::nullopt;          // infinite
  Direction d;
  const int scale_biased = 2046 - biased;  // 2^(-e-1) for m in [2^e, 2^(e+1))
  if (biased > 0 && scale_biased > 0 && scale_biased < 0x7FF) {
    uint64_t sb = static_cast<uint64_t>(scale_biased) << 52;
    double s;
    std::memcpy(&s, &sb, 8);
    d.p = raw * s;  // exact unless a product falls below 2^-1022 (flushed below)
  } else {
    int e = std::ilogb(m);
    d.p = glm::dvec3(std::ldexp(raw.x, -e - 1), std::ldexp(raw.y, -e - 1), std::ldexp(raw.z, -e - 1));
  }
  constexpr double kFlush = 0x1p-500;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d.p[i]) < kFlush) d.p[i] = 0.0;  // also turns -0 into +0
  }
  d.norm1 = std::abs(d.p.x) + std::abs(d.p.y) + std::abs(d.p.z);
  return d;
}

}  // namespace lf::geometry
