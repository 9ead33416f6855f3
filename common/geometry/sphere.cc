#include "common/geometry/sphere.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <vector>

#include "common/geometry/predicates.h"

namespace lf::geometry {

const char* GeneratorName(Generator g) { return g == Generator::k2SP ? "2sp" : "spp"; }

std::optional<Generator> ParseGenerator(std::string_view name) {
  if (name == "2sp" || name == "2SP") return Generator::k2SP;
  if (name == "spp" || name == "SPP") return Generator::kSPP;
  return std::nullopt;
}

glm::dvec3 Midpoint(const glm::dvec3& a, const glm::dvec3& b) {
  glm::dvec3 s(a.x + b.x, a.y + b.y, a.z + b.z);
  double inv = 1.0 / std::sqrt(s.x * s.x + s.y * s.y + s.z * s.z);
  glm::dvec3 m(s.x * inv, s.y * inv, s.z * inv);
  constexpr double kFlush = 0x1p-150;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(m[i]) < kFlush) m[i] = 0.0;
  }
  return m;
}

namespace {

// Top-level tables of one generator (built once; no refined topology).
struct TopLevel {
  int faces = 0;
  std::vector<Corners> corners;
  std::vector<std::array<int, 3>> gv;         // generator-vertex index per corner
  std::vector<std::array<int, 3>> neighbour;  // face across edge k
};

glm::dvec3 Normalized(const glm::dvec3& v) { return Midpoint(v, glm::dvec3(0.0)); }

std::vector<glm::dvec3> IcosahedronVertices() {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<glm::dvec3> v;
  for (double s1 : {-1.0, 1.0})
    for (double s2 : {-phi, phi}) v.push_back({0.0, s1, s2});
  for (double s1 : {-1.0, 1.0})
    for (double s2 : {-phi, phi}) v.push_back({s1, s2, 0.0});
  for (double s1 : {-phi, phi})
    for (double s2 : {-1.0, 1.0}) v.push_back({s1, 0.0, s2});
  for (auto& x : v) x = Normalized(x);
  return v;
}

// Counter-clockwise (from outside) faces of the icosahedron, lexicographic.
std::vector<std::array<int, 3>> IcosahedronFaces(const std::vector<glm::dvec3>& v) {
  std::vector<std::array<int, 3>> f;
  const double edge2 = glm::dot(v[0] - v[1], v[0] - v[1]);  // may not be an edge
  double min2 = 1e9;
  for (int i = 0; i < 12; ++i)
    for (int j = i + 1; j < 12; ++j) min2 = std::min(min2, glm::dot(v[i] - v[j], v[i] - v[j]));
  (void)edge2;
  auto adj = [&](int i, int j) { return glm::dot(v[i] - v[j], v[i] - v[j]) < min2 * 1.01; };
  for (int i = 0; i < 12; ++i)
    for (int j = i + 1; j < 12; ++j)
      for (int k = j + 1; k < 12; ++k) {
        if (!(adj(i, j) && adj(j, k) && adj(i, k))) continue;
        if (glm::dot(v[i], glm::cross(v[j], v[k])) > 0) f.push_back({i, j, k});
        else f.push_back({i, k, j});
      }
  assert(f.size() == 20);
  return f;
}

void FillNeighbours(TopLevel* t) {
  t->neighbour.assign(t->faces, {-1, -1, -1});
  for (int f = 0; f < t->faces; ++f)
    for (int k = 0; k < 3; ++k) {
      int u = t->gv[f][(k + 1) % 3], w = t->gv[f][(k + 2) % 3];
      for (int g = 0; g < t->faces; ++g) {
        if (g == f) continue;
        for (int m = 0; m < 3; ++m)
          if (t->gv[g][(m + 1) % 3] == w && t->gv[g][(m + 2) % 3] == u) t->neighbour[f][k] = g;
      }
      assert(t->neighbour[f][k] >= 0);
    }
}

TopLevel BuildSpp() {
  TopLevel t;
  auto v = IcosahedronVertices();
  auto f = IcosahedronFaces(v);
  t.faces = 20;
  for (auto& tri : f) {
    t.corners.push_back({v[tri[0]], v[tri[1]], v[tri[2]]});
    t.gv.push_back(tri);
  }
  FillNeighbours(&t);
  return t;
}

TopLevel Build2sp() {
  TopLevel t;
  auto v = IcosahedronVertices();
  auto f = IcosahedronFaces(v);
  std::vector<glm::dvec3> centroid;
  for (auto& tri : f) centroid.push_back(Normalized(v[tri[0]] + v[tri[1]] + v[tri[2]]));
  t.faces = 60;
  for (int vi = 0; vi < 12; ++vi) {
    // The 5 faces around vi, counter-clockwise seen from outside.
    std::vector<int> around;
    for (int fi = 0; fi < 20; ++fi)
      if (f[fi][0] == vi || f[fi][1] == vi || f[fi][2] == vi) around.push_back(fi);
    assert(around.size() == 5);
    glm::dvec3 n = v[vi];
    glm::dvec3 e1 = glm::normalize(glm::cross(n, std::abs(n.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0)));
    glm::dvec3 e2 = glm::cross(n, e1);
    auto angle = [&](int fi) { return std::atan2(glm::dot(centroid[fi], e2), glm::dot(centroid[fi], e1)); };
    std::sort(around.begin(), around.end(), [&](int a, int b) { return angle(a) < angle(b); });
    for (int i = 0; i < 5; ++i) {
      int fa = around[i], fb = around[(i + 1) % 5];
      t.corners.push_back({v[vi], centroid[fa], centroid[fb]});
      t.gv.push_back({vi, 12 + fa, 12 + fb});
      assert(glm::dot(v[vi], glm::cross(centroid[fa], centroid[fb])) > 0);
    }
  }
  FillNeighbours(&t);
  return t;
}

const TopLevel& Top(Generator g) {
  static const TopLevel k2sp = Build2sp();
  static const TopLevel kspp = BuildSpp();
  return g == Generator::k2SP ? k2sp : kspp;
}

// ---- Grid coordinates ------------------------------------------------------
// A grid point of a top face at level L: weights (w0, w1, w2) on the face's
// corners, w0 + w1 + w2 = 2^L; (i, j) = (w1, w2).
struct G2 {
  int64_t i, j;
};
inline G2 operator+(G2 a, G2 b) { return {a.i + b.i, a.j + b.j}; }
inline G2 operator-(G2 a, G2 b) { return {a.i - b.i, a.j - b.j}; }
inline G2 Times(G2 a, int64_t s) { return {a.i * s, a.j * s}; }
inline int64_t Orient2(G2 p, G2 q, G2 t) { return (q.i - p.i) * (t.j - p.j) - (q.j - p.j) * (t.i - p.i); }

using GridTri = std::array<G2, 3>;

std::array<GridTri, 4> GridChildren(const GridTri& c) {
  G2 a = Times(c[0], 2), b = Times(c[1], 2), cc = Times(c[2], 2);
  G2 m12 = c[1] + c[2], m20 = c[2] + c[0], m01 = c[0] + c[1];
  return {GridTri{m12, m20, m01}, GridTri{a, m01, m20}, GridTri{m01, b, m12}, GridTri{m20, m12, cc}};
}

GridTri PatchGrid(PatchId id) {
  GridTri c{G2{0, 0}, G2{1, 0}, G2{0, 1}};
  int l = id.level();
  uint64_t r = id.index() - PatchId::FirstIndex(l);
  for (int k = 1; k <= l; ++k) {
    int slot = static_cast<int>((r >> (2 * (l - k))) & 3);
    c = GridChildren(c)[slot];
  }
  return c;
}

// The level-L patch of `face` whose grid corners sum to t3 (three times its
// centroid, in level-L grid units).
PatchId GridPatch(int level, int face, G2 t3) {
  GridTri c{G2{0, 0}, G2{1, 0}, G2{0, 1}};
  uint64_t q = 0;
  for (int k = 0; k < level; ++k) {
    auto ch = GridChildren(c);
    int64_t s = int64_t{3} << (level - k - 1);
    const GridTri& m = ch[0];
    G2 m12 = Times(m[0], s), m20 = Times(m[1], s), m01 = Times(m[2], s);
    int slot = 0;
    if (Orient2(m20, m01, t3) < 0) slot = 1;
    else if (Orient2(m01, m12, t3) < 0) slot = 2;
    else if (Orient2(m12, m20, t3) < 0) slot = 3;
    c = ch[slot];
    q = 4 * q + 1 + static_cast<uint64_t>(slot);
  }
  return PatchId::FromFaceIndex(face, q);
}

std::array<int64_t, 3> Weights(int level, G2 p) {
  return {(int64_t{1} << level) - p.i - p.j, p.i, p.j};
}

// Maps a grid point of face f to face g (same level). False if the point is
// not on g.
bool MapToFace(const TopLevel& t, int level, int f, G2 p, int g, G2* out) {
  if (f == g) {
    *out = p;
    return true;
  }
  auto w = Weights(level, p);
  std::array<int64_t, 3> wg{0, 0, 0};
  for (int k = 0; k < 3; ++k) {
    if (w[k] == 0) continue;
    int m = 0;
    while (m < 3 && t.gv[g][m] != t.gv[f][k]) ++m;
    if (m == 3) return false;
    wg[m] = w[k];
  }
  *out = {wg[1], wg[2]};
  return true;
}

VertexId MakeVertex(int level, int face, G2 p) {
  return VertexId::FromFaceGrid(level, face, static_cast<uint32_t>(p.i), static_cast<uint32_t>(p.j));
}

// A patch having grid point p (level L, face f) as a corner, and which corner.
PatchId PatchAtGridPoint(int level, int face, G2 p, int* corner) {
  int64_t n = int64_t{1} << level;
  GridTri tri;
  if (p.i + p.j < n) {
    tri = {p, G2{p.i + 1, p.j}, G2{p.i, p.j + 1}};
    *corner = 0;
  } else if (p.i > 0) {
    tri = {G2{p.i - 1, p.j}, p, G2{p.i - 1, p.j + 1}};
    *corner = 1;
  } else {
    tri = {G2{0, n - 1}, G2{1, n - 1}, p};
    *corner = 2;
  }
  return GridPatch(level, face, tri[0] + tri[1] + tri[2]);
}

}  // namespace

const Corners& TopCorners(Generator g, int face) { return Top(g).corners[face]; }

std::array<Corners, 4> ChildCorners(const Corners& c) {
  glm::dvec3 m12 = Midpoint(c[1], c[2]), m20 = Midpoint(c[2], c[0]), m01 = Midpoint(c[0], c[1]);
  return {Corners{m12, m20, m01}, Corners{c[0], m01, m20}, Corners{m01, c[1], m12}, Corners{m20, m12, c[2]}};
}

Corners PatchCorners(Generator g, PatchId id) {
  assert(id.IsValid(TopFaces(g)));
  Corners c = TopCorners(g, id.face());
  int l = id.level();
  uint64_t r = id.index() - PatchId::FirstIndex(l);
  for (int k = 1; k <= l; ++k) {
    int slot = static_cast<int>((r >> (2 * (l - k))) & 3);
    const glm::dvec3 &a = c[0], &b = c[1], &cc = c[2];
    switch (slot) {
      case 0: c = Corners{Midpoint(b, cc), Midpoint(cc, a), Midpoint(a, b)}; break;
      case 1: c = Corners{a, Midpoint(a, b), Midpoint(cc, a)}; break;
      case 2: c = Corners{Midpoint(a, b), b, Midpoint(b, cc)}; break;
      default: c = Corners{Midpoint(cc, a), Midpoint(b, cc), cc}; break;
    }
  }
  return c;
}

glm::dvec3 Centre(const Corners& c) { return Normalized(c[0] + c[1] + c[2]); }

double SphericalArea(const Corners& c) {
  // det(a, b, c) = a . ((b - a) x (c - a)): no cancellation for small triangles.
  double det = glm::dot(c[0], glm::cross(c[1] - c[0], c[2] - c[0]));
  double den = 1.0 + glm::dot(c[0], c[1]) + glm::dot(c[1], c[2]) + glm::dot(c[2], c[0]);
  return 2.0 * std::atan2(std::abs(det), den);
}

double Angle(const glm::dvec3& a, const glm::dvec3& b) {
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b));
}

double AngularRadius(const Corners& c) {
  glm::dvec3 m = Centre(c);
  return std::max(Angle(m, c[0]), std::max(Angle(m, c[1]), Angle(m, c[2])));
}

// ---- Topology ----------------------------------------------------------------

VertexId CanonicalVertex(Generator g, VertexId v) {
  const TopLevel& t = Top(g);
  G2 p{v.i(), v.j()};
  for (int f = 0; f < t.faces; ++f) {
    G2 q;
    if (MapToFace(t, v.level(), v.face(), p, f, &q)) return MakeVertex(v.level(), f, q);
  }
  return v;
}

std::array<VertexId, 3> PatchVertices(Generator g, PatchId id) {
  GridTri c = PatchGrid(id);
  std::array<VertexId, 3> out;
  for (int k = 0; k < 3; ++k) out[k] = CanonicalVertex(g, MakeVertex(id.level(), id.face(), c[k]));
  return out;
}

std::array<EdgeId, 3> PatchEdges(Generator g, PatchId id) {
  GridTri c = PatchGrid(id);
  std::array<EdgeId, 3> out;
  for (int k = 0; k < 3; ++k) {
    G2 m = c[(k + 1) % 3] + c[(k + 2) % 3];  // level + 1 grid
    out[k] = EdgeId(CanonicalVertex(g, MakeVertex(id.level() + 1, id.face(), m)));
  }
  return out;
}

std::array<VertexId, 2> EdgeVertices(Generator g, EdgeId e) {
  VertexId m = e.midpoint();
  int64_t i = m.i(), j = m.j();
  G2 a, b;
  if ((i & 1) && !(j & 1)) {
    a = {(i - 1) / 2, j / 2}, b = {(i + 1) / 2, j / 2};
  } else if (!(i & 1) && (j & 1)) {
    a = {i / 2, (j - 1) / 2}, b = {i / 2, (j + 1) / 2};
  } else {
    a = {(i - 1) / 2, (j + 1) / 2}, b = {(i + 1) / 2, (j - 1) / 2};
  }
  return {CanonicalVertex(g, MakeVertex(e.level(), m.face(), a)),
          CanonicalVertex(g, MakeVertex(e.level(), m.face(), b))};
}

PatchId Neighbour(Generator g, PatchId id, int edge) {
  const TopLevel& t = Top(g);
  int level = id.level(), face = id.face();
  int64_t n = int64_t{1} << level;
  GridTri c = PatchGrid(id);
  G2 u = c[(edge + 1) % 3], v = c[(edge + 2) % 3], w = c[edge];
  G2 r = u + v - w;
  if (r.i >= 0 && r.j >= 0 && r.i + r.j <= n) return GridPatch(level, face, u + v + r);
  // Crossing a top-level edge: the corner of `face` with zero weight at u and v.
  auto wu = Weights(level, u), wv = Weights(level, v);
  int e = 0;
  while (e < 3 && !(wu[e] == 0 && wv[e] == 0)) ++e;
  assert(e < 3);
  int gface = t.neighbour[face][e];
  G2 u2, v2;
  bool ok = MapToFace(t, level, face, u, gface, &u2) && MapToFace(t, level, face, v, gface, &v2);
  assert(ok);
  (void)ok;
  auto a = Weights(level, u2), b = Weights(level, v2);
  std::array<int64_t, 3> third;
  for (int k = 0; k < 3; ++k) third[k] = (a[k] == 0 && b[k] == 0) ? 1 : std::min(a[k], b[k]);
  G2 r2{third[1], third[2]};
  return GridPatch(level, gface, u2 + v2 + r2);
}

int PatchesAroundVertex(Generator g, VertexId v, std::array<PatchId, kMaxValence>* out) {
  VertexId cv = CanonicalVertex(g, v);
  int corner;
  PatchId start = PatchAtGridPoint(cv.level(), cv.face(), G2{cv.i(), cv.j()}, &corner);
  PatchId p = start;
  int count = 0;
  do {
    if (count == kMaxValence) return -1;  // not reached for valid ids
    (*out)[count++] = p;
    auto vs = PatchVertices(g, p);
    int k = 0;
    while (k < 3 && vs[k] != cv) ++k;
    assert(k < 3);
    p = Neighbour(g, p, (k + 1) % 3);  // across edge (v, corner k+2): counter-clockwise
  } while (p != start);
  std::rotate(out->begin(), std::min_element(out->begin(), out->begin() + count), out->begin() + count);
  return count;
}

glm::dvec3 VertexPosition(Generator g, VertexId v) {
  int corner;
  PatchId p = PatchAtGridPoint(v.level(), v.face(), G2{v.i(), v.j()}, &corner);
  return PatchCorners(g, p)[corner];
}

}  // namespace lf::geometry
