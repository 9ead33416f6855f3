// CPU SPP renderer: see render_spp.h.
#include "common/render/render_spp.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <mutex>
#include <type_traits>

#include "common/geometry/sphere.h"
#include "common/util/parallel.h"

namespace lf {

using geometry::Generator;
using geometry::PatchId;
using model::SppModel;

const char* SppKernelName(SppKernel k) {
  switch (k) {
    case SppKernel::kConstant: return "constant";
    case SppKernel::kLinearSmall: return "linear-small";
    case SppKernel::kLinearLarge: return "linear-large";
  }
  return "unknown";
}

std::optional<SppKernel> ParseSppKernel(std::string_view n) {
  if (n == "constant") return SppKernel::kConstant;
  if (n == "linear-small") return SppKernel::kLinearSmall;
  if (n == "linear-large") return SppKernel::kLinearLarge;
  return std::nullopt;
}

namespace {

constexpr int kMaxNeighbours = 14;
// Depth-correction splits stop at this depth (4^8 sub-triangles per pencil) or
// below this screen area, whatever tmax / tmin ask for.
constexpr int kMaxSplitDepth = 8;
constexpr double kMinSplitArea = 0.05;

const float* SrgbLut() {
  static const std::array<float, 256> lut = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = SrgbToLinear(i / 255.0f);
    return t;
  }();
  return lut.data();
}

struct Frustum {
  Camera::Frame f;
  double half_angle;  // half-diagonal angle
  double cos_half, sin_half;
};

Frustum MakeFrustum(const Camera& cam) {
  Frustum fr;
  fr.f = cam.MakeFrame();
  fr.half_angle = std::atan(std::sqrt(fr.f.tan_half_x * fr.f.tan_half_x + fr.f.tan_half_y * fr.f.tan_half_y));
  fr.cos_half = std::cos(fr.half_angle);
  fr.sin_half = std::sin(fr.half_angle);
  return fr;
}

// Can some direction of the node's cone (its centre, radius = the largest
// angle to a corner) be an eye ray -w in the frustum? The test is
// angle(-centre, forward) <= half_angle + radius, done with dot products (no
// inverse trigonometry on the walk's hot path) and a small conservative
// margin: a node kept by mistake is clipped by the rasteriser, a node dropped
// by mistake would be a hole.
bool ConeVisible(const Frustum& fr, const geometry::Corners& c) {
  glm::dvec3 centre = geometry::Centre(c);
  int far = 0;
  double cos_r = glm::dot(centre, c[0]);
  for (int k = 1; k < 3; ++k) {
    double d = glm::dot(centre, c[k]);
    if (d < cos_r) {
      cos_r = d;
      far = k;
    }
  }
  double sin_r = glm::length(glm::cross(centre, c[far]));  // accurate for small radii
  // Once half + radius reaches pi (radius >= pi - half) every direction is in.
  if (cos_r <= -fr.cos_half) return true;
  double cos_sum = cos_r * fr.cos_half - sin_r * fr.sin_half;  // cos(half + radius)
  return -glm::dot(centre, fr.f.forward) >= cos_sum - 1e-7;
}

int ChooseLayer(const model::SppPencil& p, const glm::dvec3& eye) {
  double ze = glm::dot(eye, p.frame.dir);
  int best = -1;
  for (size_t k = 0; k < p.layers.size(); ++k)
    if (p.layers[k].z_start <= ze && (best < 0 || p.layers[k].z_start > p.layers[best].z_start)) best = static_cast<int>(k);
  if (best < 0) {  // eye below every start plane: the lowest layer
    best = 0;
    for (size_t k = 1; k < p.layers.size(); ++k)
      if (p.layers[k].z_start < p.layers[best].z_start) best = static_cast<int>(k);
  }
  return best;
}

// Where the line E + lambda r meets the proxy plane X . n = c0 (falls back to
// the plane z = 0 for grazing rays).
inline glm::dvec3 ProxyPoint(const SppRenderer::PencilView& v, const SppRenderer::LayerView& l, const glm::dvec3& e,
                             const glm::dvec3& r) {
  double den = glm::dot(r, l.n);
  if (std::abs(den) > 1e-6) return e + ((l.c0 - glm::dot(e, l.n)) / den) * r;
  double dz = glm::dot(r, v.d);
  if (std::abs(dz) > 1e-12) return e + (-glm::dot(e, v.d) / dz) * r;
  return e;
}

// The four texels of a bilinear stencil at lower-left texel (i0, j0) of a
// w x h image, with their weights for fractions (ai, aj): fn(weight, k,
// inside) for q = 0..3 (i0 + (q & 1), j0 + (q >> 1)) in that order, k the
// texel index; `inside` is std::true_type for a texel in the image (k valid)
// and std::false_type for one outside (k = 0). Stencils wholly inside take no
// bounds tests. One piece of code for the colour sample, the heightfield
// lookup and the neighbour samples.
template <typename T, typename Fn>
inline void BilinearTexels(int w, int h, int i0, int j0, T ai, T aj, Fn&& fn) {
  const T wts[4] = {(1 - ai) * (1 - aj), ai * (1 - aj), (1 - ai) * aj, ai * aj};
  if (i0 >= 0 && j0 >= 0 && i0 + 1 < w && j0 + 1 < h) {  // all 4 inside: no bounds tests
    const size_t k0 = static_cast<size_t>(j0) * w + i0;
    const size_t k4[4] = {k0, k0 + 1, k0 + w, k0 + w + 1};
    for (int q = 0; q < 4; ++q) fn(wts[q], k4[q], std::true_type{});
    return;
  }
  for (int q = 0; q < 4; ++q) {
    int i = i0 + (q & 1), j = j0 + (q >> 1);
    if (i >= 0 && j >= 0 && i < w && j < h)
      fn(wts[q], static_cast<size_t>(j) * w + i, std::true_type{});
    else
      fn(wts[q], size_t{0}, std::false_type{});
  }
}

// Colour of a layer's texel k in linear RGB (the background where uncovered).
inline glm::vec3 TexelColour(const SppRenderer::LayerView& l, size_t k, const glm::vec3& bg, const float* lut) {
  const uint8_t* p = l.rgb + 3 * k;
  return l.stencil[k] ? glm::vec3(lut[p[0]], lut[p[1]], lut[p[2]]) : bg;
}

// Bilinear sample at continuous texel coordinates (u, v) (texel centres at
// i + 0.5); uncovered and outside texels are the background.
inline glm::vec3 Sample(const SppRenderer::PencilView& v, const SppRenderer::LayerView& l, double u, double t,
                        const glm::vec3& bg, const float* lut) {
  double fi = u - 0.5, fj = t - 0.5;
  if (!(fi > -1.0 && fj > -1.0 && fi < v.w && fj < v.h)) return bg;
  int i0 = static_cast<int>(std::floor(fi)), j0 = static_cast<int>(std::floor(fj));
  glm::vec3 acc(0.0f);
  BilinearTexels(v.w, v.h, i0, j0, static_cast<float>(fi - i0), static_cast<float>(fj - j0),
                 [&](float wt, size_t k, auto inside) {
                   if constexpr (decltype(inside)::value)
                     acc += wt * TexelColour(l, k, bg, lut);
                   else
                     acc += wt * bg;
                 });
  return acc;
}

inline glm::dvec2 TexCoord(const SppRenderer::PencilView& v, const glm::dvec3& x) {
  return {(glm::dot(x, v.a) - v.s0) * v.inv_texel, (glm::dot(x, v.b) - v.t0) * v.inv_texel};
}

// Nearest-texel depth at X's position; -inf where nothing is stored.
inline double DepthAt(const SppRenderer::PencilView& v, const SppRenderer::LayerView& l, double s, double t) {
  int i = static_cast<int>(std::floor((s - v.s0) * v.inv_texel));
  int j = static_cast<int>(std::floor((t - v.t0) * v.inv_texel));
  if (i < 0 || j < 0 || i >= v.w || j >= v.h) return -std::numeric_limits<double>::infinity();
  size_t k = static_cast<size_t>(j) * v.w + i;
  return l.stencil[k] ? static_cast<double>(l.depth[k]) : -std::numeric_limits<double>::infinity();
}

// Depth for the marcher: a continuous heightfield. Bilinear over the covered
// texels of the 2x2 neighbourhood (weights renormalised), and -inf where the
// bilinear stencil coverage is below one half, so the silhouette follows the
// coverage's 0.5 contour between texel centres instead of texel squares.
inline double DepthSmooth(const SppRenderer::PencilView& v, const SppRenderer::LayerView& l, double s, double t) {
  double fi = (s - v.s0) * v.inv_texel - 0.5, fj = (t - v.t0) * v.inv_texel - 0.5;
  if (!(fi > -1.0 && fj > -1.0 && fi < v.w && fj < v.h)) return -std::numeric_limits<double>::infinity();
  int i0 = static_cast<int>(std::floor(fi)), j0 = static_cast<int>(std::floor(fj));
  double cov = 0, acc = 0;
  BilinearTexels(v.w, v.h, i0, j0, fi - i0, fj - j0, [&](double wt, size_t k, auto inside) {
    if constexpr (decltype(inside)::value) {
      if (!l.stencil[k]) return;
      cov += wt;
      acc += wt * l.depth[k];
    }
  });
  if (!(cov >= 0.5)) return -std::numeric_limits<double>::infinity();
  return acc / cov;
}

struct MarchResult {
  bool hit = false;
  glm::dvec3 x{0.0};
  double z = 0;  // depth along the pencil's direction
  int steps = 0;
};

// Marches the eye ray E + lambda r (r unit, into the scene) through the depth map.
MarchResult March(const SppRenderer::PencilView& v, const SppRenderer::LayerView& l, const glm::dvec3& e,
                  const glm::dvec3& r) {
  MarchResult m;
  double rz = glm::dot(r, v.d);
  if (!(rz < -1e-9) || !(l.zmax >= l.zmin)) return m;
  double ze = glm::dot(e, v.d), se = glm::dot(e, v.a), te = glm::dot(e, v.b);
  double rs = glm::dot(r, v.a), rt = glm::dot(r, v.b);
  double lt = std::max(0.0, (l.zmax - ze) / rz), lb = (l.zmin - ze) / rz;
  if (!(lb >= lt)) return m;
  double lateral = std::sqrt(rs * rs + rt * rt) * v.inv_texel;  // texels per unit lambda
  int n = static_cast<int>(std::clamp(std::ceil((lb - lt) * lateral) + 1.0, 1.0, 512.0));
  double dl = (lb - lt) / n;
  // Heightfield walls: the depth map is a heightfield seen along -d, so a ray
  // passing behind an object (a region the pencil cannot see) would "hit" the
  // object's silhouette. A crossing where the stored depth jumps by more than
  // kWall texels (plus the ray's own step) between two samples is a wall: the
  // ray passes it and may hit what lies beyond once it is above the surface
  // again.
  const double wall = 4.0 * v.texel + std::abs(rz * dl);
  double prev_l = lt;
  double prev_d = DepthSmooth(v, l, se + lt * rs, te + lt * rt);
  double prev_f = ze + lt * rz - prev_d;
  bool armed = true;
  for (int k = 1; k <= n + 1; ++k) {
    double lam = k <= n ? lt + k * dl : lb + 1e-9;
    double z = ze + lam * rz;
    double d = DepthSmooth(v, l, se + lam * rs, te + lam * rt);
    double f = z - d;
    ++m.steps;
    if (f <= 0 && armed) {
      bool is_wall = std::isfinite(prev_d) ? std::abs(d - prev_d) > wall : f < -wall;
      if (!is_wall) {
        double hit_l = lam;
        if (std::isfinite(prev_f) && prev_f > 0) hit_l = prev_l + (lam - prev_l) * prev_f / (prev_f - f);
        m.hit = true;
        m.x = e + hit_l * r;
        m.z = glm::dot(m.x, v.d);
        return m;
      }
      armed = false;
    } else if (f > 0) {
      armed = true;
    }
    prev_f = f;
    prev_d = d;
    prev_l = lam;
  }
  return m;
}

// A screen triangle ready for rasterisation.
struct ScreenTri {
  int pencil, layer, nbr;  // nbr: index into the frame's neighbour table (-1 none)
  int tri;                 // the pencil triangle (FrameContext::node_corners: linear-small)
  glm::dvec2 scr[3];
  double inv_z[3];
  glm::dvec2 uv[3];   // pencil texel coordinates at the corners
  glm::dvec3 x[3];    // corner points
  double hit[3];      // depth correction: 1 where the corner ray met the surface
};

using Neighbours = SppNeighbours;
static_assert(SppNeighbours::kMax == kMaxNeighbours);

// Depth-corrected linear-large: one neighbour table's pencils in float lanes
// (lane 0 the node's own pencil, lanes 1..count-1 its neighbours), so the
// per-pixel weights, texel coordinates and depths of all of them are one
// loop over 16 lanes the compiler vectorises. Float is enough: a texel
// coordinate is x . (a / texel) - s0 / texel with |x| <= ~1 and at most a few
// hundred texels, about 1e-5 texels of rounding; a depth x . d about 1e-7
// against a tolerance of 4 texels.
struct LaneTable {
  static constexpr int kLanes = 16;
  static_assert(kLanes >= kMaxNeighbours + 1);
  int count = 0;
  float inv_r2 = 0;
  alignas(64) float dx[kLanes], dy[kLanes], dz[kLanes];  // pencil direction
  alignas(64) float ax[kLanes], ay[kLanes], az[kLanes], s_off[kLanes];  // axis_s / texel, -s0 / texel
  alignas(64) float bx[kLanes], by[kLanes], bz[kLanes], t_off[kLanes];  // axis_t / texel, -t0 / texel
  float tol[kLanes];                              // visibility tolerance along d
  const SppRenderer::LayerView* layer[kLanes];    // null beyond count
  int w[kLanes], h[kLanes];
};

// Lane l of *t: pencil view v, layer l (null: a padding lane, which no pixel
// weights).
void SetLane(LaneTable* t, int i, const SppRenderer::PencilView* v, const SppRenderer::LayerView* l, double tol_texels) {
  if (!v) {
    t->dx[i] = t->dy[i] = t->dz[i] = 4.0f;  // |w - d|^2 > 27 > any r2: weight < 0
    t->ax[i] = t->ay[i] = t->az[i] = t->s_off[i] = 0;
    t->bx[i] = t->by[i] = t->bz[i] = t->t_off[i] = 0;
    t->tol[i] = 0;
    t->layer[i] = nullptr;
    t->w[i] = t->h[i] = 0;
    return;
  }
  t->dx[i] = static_cast<float>(v->d.x);
  t->dy[i] = static_cast<float>(v->d.y);
  t->dz[i] = static_cast<float>(v->d.z);
  t->ax[i] = static_cast<float>(v->a.x * v->inv_texel);
  t->ay[i] = static_cast<float>(v->a.y * v->inv_texel);
  t->az[i] = static_cast<float>(v->a.z * v->inv_texel);
  t->s_off[i] = static_cast<float>(-v->s0 * v->inv_texel);
  t->bx[i] = static_cast<float>(v->b.x * v->inv_texel);
  t->by[i] = static_cast<float>(v->b.y * v->inv_texel);
  t->bz[i] = static_cast<float>(v->b.z * v->inv_texel);
  t->t_off[i] = static_cast<float>(-v->t0 * v->inv_texel);
  t->tol[i] = static_cast<float>(tol_texels * v->texel * 2.0);
  t->layer[i] = l;
  t->w[i] = v->w;
  t->h[i] = v->h;
}

// One lane table per neighbour table (same index), for the tables the
// triangles use.
void BuildLaneTables(const std::vector<SppRenderer::PencilView>& views, const std::vector<SppTriangle>& tris,
                     const std::vector<int>& tri_nbr, const std::vector<SppNeighbours>& nbrs, double tol_texels,
                     std::vector<LaneTable>* out) {
  out->resize(nbrs.size());
  for (LaneTable& t : *out) t.count = 0;
  for (size_t i = 0; i < tris.size(); ++i) {
    const int n = tri_nbr[i];
    if (n < 0 || (*out)[n].count > 0) continue;
    LaneTable& t = (*out)[n];
    const SppNeighbours& nb = nbrs[n];
    const auto& vp = views[tris[i].pencil];
    t.count = 1 + nb.count;
    t.inv_r2 = static_cast<float>(1.0 / nb.r2);
    SetLane(&t, 0, &vp, &vp.layers[tris[i].layer], tol_texels);
    for (int k = 0; k < nb.count; ++k) {
      const auto& vq = views[nb.pencil[k]];
      SetLane(&t, 1 + k, &vq, &vq.layers[nb.layer[k]], tol_texels);
    }
    for (int k = t.count; k < LaneTable::kLanes; ++k) SetLane(&t, k, nullptr, nullptr, 0);
  }
}

// x clamped to [-8, 2^24] (NaN to -8): a range an int holds.
inline float ClampTexel(float x) {
  const float c = x >= -8.0f ? x : -8.0f;
  return c <= 16777216.0f ? c : 16777216.0f;
}
// floor(x), exact, vectorisable (truncation, then one down where it rounded
// up). REQUIRES: x in an int's range.
inline int FloorToInt(float x) {
  const int t = static_cast<int>(x);
  return t - static_cast<int>(x < static_cast<float>(t));
}


}  // namespace

// ---- triangle collection ------------------------------------------------------

std::vector<SppTriangle> CollectSppTriangles(const SppModel& m, const Camera& cam, int level, SppRenderStats* stats) {
  std::vector<SppTriangle> out;
  CollectSppTrianglesInto(m, cam, level, &out, stats);
  return out;
}

void CollectSppTrianglesInto(const SppModel& m, const Camera& cam, int level, std::vector<SppTriangle>* out_tris,
                             SppRenderStats* stats) {
  std::vector<SppTriangle>& out = *out_tris;
  out.clear();
  SppRenderStats local;
  SppRenderStats& st = stats ? *stats : local;
  Frustum fr = MakeFrustum(cam);
  const int max_level = level < 0 ? std::max(m.max_level(), 0) : std::min(level, std::max(m.max_level(), 0));
  st.level_drawn = 0;
  // Emits (sub-)triangle `c` of node `id`, splitting triangles that reach
  // behind the eye.
  // Recursive lambdas take themselves as the first argument (no std::function:
  // no allocation per frame).
  auto emit = [&](auto& self, PatchId id, int pencil, int layer, const geometry::Corners& c, int depth) -> void {
    if (!ConeVisible(fr, c)) return;
    bool front = true;
    for (int k = 0; k < 3; ++k)
      if (glm::dot(-c[k], fr.f.forward) < 0.05) front = false;
    if (!front) {
      if (depth < 8)
        for (const auto& ch : geometry::ChildCorners(c)) self(self, id, pencil, layer, ch, depth + 1);
      return;
    }
    const auto& p = m.pencil(pencil);
    const auto& l = p.layers[layer];
    SppTriangle t;
    t.pencil = pencil;
    t.layer = layer;
    t.node = id;
    // Proxy plane: z = f0 + f1 s + f2 t  <=>  X . (d - f1 a - f2 b) = f0.
    glm::dvec3 n = p.frame.dir - l.fit[1] * p.frame.axis_s - l.fit[2] * p.frame.axis_t;
    SppRenderer::PencilView v{p.frame.dir, p.frame.axis_s, p.frame.axis_t, p.frame.s0, p.frame.t0,
                              1.0 / p.frame.texel, p.frame.texel, static_cast<int>(p.frame.width),
                              static_cast<int>(p.frame.height), {}};
    // The proxy plane; if a corner's ray meets it behind the eye (a steep fit
    // plane seen edge-on), the whole triangle uses the untilted plane
    // z = fit[0], then z = 0.
    for (int attempt = 0; attempt < 3; ++attempt) {
      SppRenderer::LayerView lv;
      lv.n = attempt == 0 ? n : p.frame.dir;
      lv.c0 = attempt == 2 ? 0.0 : l.fit[0];
      bool ok = true;
      for (int k = 0; k < 3 && ok; ++k) {
        glm::dvec3 r = -c[k];
        t.dirs[k] = c[k];
        double px = 0, py = 0;
        Camera::Project(fr.f, cam.width, cam.height, r, &px, &py);
        t.screen[k] = {px, py};
        glm::dvec3 x = ProxyPoint(v, lv, cam.eye, r);
        double vz = glm::dot(x - cam.eye, fr.f.forward);
        if (!(vz > 1e-9) || !std::isfinite(vz)) ok = false;
        t.view_z[k] = vz;
        t.points[k] = x;
        t.tex[k] = TexCoord(v, x);
      }
      if (ok) {
        out.push_back(t);
        return;
      }
    }
    ++st.dropped;  // eye inside the sphere: the line meets no plane in front of it
  };
  auto walk = [&](auto& self, PatchId id, const geometry::Corners& c) -> void {
    ++st.nodes_visited;
    if (!ConeVisible(fr, c)) return;
    if (id.level() < max_level && m.IsSplit(id)) {
      auto ch = geometry::ChildCorners(c);
      for (int s = 0; s < 4; ++s) self(self, id.Child(s), ch[s]);
      return;
    }
    int pencil = m.ImageOf(id);
    if (pencil < 0) return;
    st.level_drawn = std::max(st.level_drawn, id.level());
    ++st.pencils_drawn;
    emit(emit, id, pencil, ChooseLayer(m.pencil(pencil), cam.eye), c, 0);
  };
  for (int f = 0; f < 20; ++f) {
    PatchId root = PatchId::FromFace(f);
    if (m.ImageOf(root) < 0) continue;
    walk(walk, root, geometry::TopCorners(Generator::kSPP, f));
  }
}

void BuildSppNeighbours(const SppModel& model, const std::vector<SppTriangle>& tris, SppKernel kernel,
                        const glm::dvec3& eye, std::vector<SppNeighbours>* tables, std::vector<int>* tri_table,
                        SppNodeIndex* index) {
  std::vector<Neighbours>& nbrs = *tables;
  std::vector<int>& tri_nbr = *tri_table;
  nbrs.clear();
  tri_nbr.assign(tris.size(), -1);
  if (kernel != SppKernel::kConstant) {
    // node id -> table entry: open addressing in the caller's index, which
    // keeps its capacity from call to call (no allocation once warm).
    SppNodeIndex local;
    std::vector<SppNodeIndex::Slot>& by_node = (index ? *index : local).slots;
    size_t cap = 16;
    while (cap < 2 * tris.size()) cap *= 2;
    by_node.assign(cap, SppNodeIndex::Slot{~uint64_t{0}, -1});  // ~0 is PatchId::None, never a drawn node
    const size_t mask = cap - 1;
    for (size_t i = 0; i < tris.size(); ++i) {
      PatchId id = tris[i].node;
      uint64_t h = id.id() * 0x9E3779B97F4A7C15ull;
      size_t pos = static_cast<size_t>(h >> 20) & mask;
      while (by_node[pos].key != id.id() && by_node[pos].value >= 0) pos = (pos + 1) & mask;
      if (by_node[pos].value >= 0) {
        tri_nbr[i] = by_node[pos].value;
        continue;
      }
      Neighbours nb;
      auto resolve = [&](PatchId q) -> int {
        PatchId r = model.Resolve(q);
        return r.is_none() ? -1 : model.ImageOf(r);
      };
      if (kernel == SppKernel::kLinearSmall) {
        nb.count = 3;
        for (int k = 0; k < 3; ++k) {
          int q = resolve(geometry::Neighbour(Generator::kSPP, id, k));
          nb.pencil[k] = q;
          nb.layer[k] = q >= 0 ? ChooseLayer(model.pencil(q), eye) : 0;
        }
      } else {
        auto verts = geometry::PatchVertices(Generator::kSPP, id);
        std::array<PatchId, geometry::kMaxValence> ring;
        for (const auto& v : verts) {
          int cnt = geometry::PatchesAroundVertex(Generator::kSPP, v, &ring);
          for (int k = 0; k < cnt; ++k) {
            int q = resolve(ring[k]);
            if (q < 0 || q == tris[i].pencil) continue;
            bool dup = false;
            for (int j = 0; j < nb.count; ++j) dup |= nb.pencil[j] == q;
            if (dup || nb.count >= kMaxNeighbours) continue;
            nb.pencil[nb.count] = q;
            nb.layer[nb.count] = ChooseLayer(model.pencil(q), eye);
            ++nb.count;
          }
        }
        auto c = geometry::PatchCorners(Generator::kSPP, id);
        double chord = (glm::length(c[0] - c[1]) + glm::length(c[1] - c[2]) + glm::length(c[2] - c[0])) / 3.0;
        nb.r2 = (0.9 * chord) * (0.9 * chord);
      }
      by_node[pos] = SppNodeIndex::Slot{id.id(), static_cast<int>(nbrs.size())};
      tri_nbr[i] = static_cast<int>(nbrs.size());
      nbrs.push_back(nb);
    }
  }
}

// ---- renderer -----------------------------------------------------------------

SppRenderer::SppRenderer(const SppModel& m) : model_(m), buffers_(std::make_unique<HeldBuffers>()) {
  views_.resize(m.pencil_count());
  for (size_t i = 0; i < m.pencil_count(); ++i) {
    const auto& p = m.pencil(i);
    PencilView& v = views_[i];
    v.d = p.frame.dir;
    v.a = p.frame.axis_s;
    v.b = p.frame.axis_t;
    v.s0 = p.frame.s0;
    v.t0 = p.frame.t0;
    v.texel = p.frame.texel;
    v.inv_texel = 1.0 / p.frame.texel;
    v.w = static_cast<int>(p.frame.width);
    v.h = static_cast<int>(p.frame.height);
    for (const auto& l : p.layers) {
      LayerView lv;
      lv.rgb = l.rgb.data();
      lv.stencil = l.stencil.data();
      lv.depth = l.depth.empty() ? nullptr : l.depth.data();
      lv.n = v.d - l.fit[1] * v.a - l.fit[2] * v.b;
      lv.c0 = l.fit[0];
      lv.z_start = l.z_start;
      lv.zmin = std::numeric_limits<double>::infinity();
      lv.zmax = -lv.zmin;
      if (lv.depth)
        for (size_t k = 0; k < l.depth.size(); ++k)
          if (l.stencil[k]) {
            lv.zmin = std::min(lv.zmin, static_cast<double>(l.depth[k]));
            lv.zmax = std::max(lv.zmax, static_cast<double>(l.depth[k]));
          }
      v.layers.push_back(lv);
    }
  }
}

namespace {

struct FrameContext {
  const SppModel* model;
  const std::vector<SppRenderer::PencilView>* views;
  Camera cam;
  Camera::Frame f;
  SppRenderOptions opt;
  glm::vec3 bg;
  const float* lut;
  bool dc;
  const geometry::Corners* node_corners;  // per pencil triangle, linear-small only
  const LaneTable* lanes;                 // per neighbour table, depth-corrected linear-large only
};

// Depth-corrected linear-large over lane table L: p's colour cp (sampled at
// its interpolated texel coordinates), the pixel's line direction w and
// surface point x. The same weights, visibility test and samples as Shade's
// double loop, in float.
inline glm::vec3 ShadeLanes(const FrameContext& fc, const LaneTable& L, const glm::dvec3& w, const glm::vec3& cp,
                            const glm::dvec3& x) {
  constexpr int kL = LaneTable::kLanes;
  const float wx = static_cast<float>(w.x), wy = static_cast<float>(w.y), wz = static_cast<float>(w.z);
  const float X = static_cast<float>(x.x), Y = static_cast<float>(x.y), Z = static_cast<float>(x.z);
  alignas(64) float u[kL], dz[kL], f[4][kL];
  for (int l = 0; l < kL; ++l) {
    const float ex = wx - L.dx[l], ey = wy - L.dy[l], ez = wz - L.dz[l];
    u[l] = 1.0f - (ex * ex + ey * ey + ez * ez) * L.inv_r2;
    const float fi = X * L.ax[l] + Y * L.ay[l] + Z * L.az[l] + L.s_off[l];
    const float fj = X * L.bx[l] + Y * L.by[l] + Z * L.bz[l] + L.t_off[l];
    dz[l] = X * L.dx[l] + Y * L.dy[l] + Z * L.dz[l];  // x's depth along the lane's direction
    f[0][l] = ClampTexel(fi);  // nearest texel
    f[1][l] = ClampTexel(fj);
    f[2][l] = ClampTexel(fi - 0.5f);  // bilinear: texel centres at i + 0.5
    f[3][l] = ClampTexel(fj - 0.5f);
  }
  // A second loop: with the clamps in the first, the compiler sees control
  // flow and vectorises neither.
  alignas(64) int ni[kL], nj[kL], bi[kL], bj[kL];
  alignas(64) float ai[kL], aj[kL];
  for (int l = 0; l < kL; ++l) {
    ni[l] = FloorToInt(f[0][l]);
    nj[l] = FloorToInt(f[1][l]);
    bi[l] = FloorToInt(f[2][l]);
    bj[l] = FloorToInt(f[3][l]);
    ai[l] = f[2][l] - static_cast<float>(bi[l]);
    aj[l] = f[3][l] - static_cast<float>(bj[l]);
  }
  const float wp = u[0] > 0 ? u[0] * u[0] : 1e-6f;
  glm::vec3 acc = wp * cp;
  float wsum = wp;
  const glm::vec3 bg = fc.bg;
  for (int l = 1; l < L.count; ++l) {
    if (!(u[l] > 0)) continue;
    const SppRenderer::LayerView& lq = *L.layer[l];
    const int W = L.w[l], H = L.h[l];
    if (lq.depth) {  // visibility of the surface point in q (nearest texel)
      const int i = ni[l], j = nj[l];
      if (i < 0 || j < 0 || i >= W || j >= H) continue;
      const size_t k = static_cast<size_t>(j) * W + i;
      if (!lq.stencil[k] || !(std::abs(lq.depth[k] - dz[l]) <= L.tol[l])) continue;
    }
    const float wq = u[l] * u[l];
    glm::vec3 c = bg;
    if (bi[l] >= -1 && bj[l] >= -1 && bi[l] < W && bj[l] < H) {
      c = glm::vec3(0.0f);
      BilinearTexels(W, H, bi[l], bj[l], ai[l], aj[l], [&](float wt, size_t k, auto inside) {
        if constexpr (decltype(inside)::value)
          c += wt * TexelColour(lq, k, bg, fc.lut);
        else
          c += wt * bg;
      });
    }
    acc += wq * c;
    wsum += wq;
  }
  return acc / wsum;
}

// Shades one pixel: line direction w (unit, towards the eye), eye ray r = -w,
// p's interpolated texel coordinates uv and surface/proxy point x.
template <SppKernel K>
inline glm::vec3 Shade(const FrameContext& fc, const ScreenTri& t, const Neighbours* nb, const glm::dvec3& w,
                       const glm::dvec2& uv, const glm::dvec3& x) {
  const auto& views = *fc.views;
  const auto& vp = views[t.pencil];
  glm::vec3 cp = Sample(vp, vp.layers[t.layer], uv.x, uv.y, fc.bg, fc.lut);
  if constexpr (K == SppKernel::kConstant) {
    return cp;
  } else {
    const glm::dvec3 r = -w;
    auto sample_q = [&](int q, int layer, float* weight) -> glm::vec3 {
      const auto& vq = views[q];
      const auto& lq = vq.layers[layer];
      glm::dvec3 xq;
      if (fc.dc) {
        xq = x;
        if (lq.depth) {  // visibility of the surface point in q
          double zs = DepthAt(vq, lq, glm::dot(x, vq.a), glm::dot(x, vq.b));
          double tol = fc.opt.depth_tolerance * vq.texel * 2.0;
          if (!(std::abs(zs - glm::dot(x, vq.d)) <= tol)) *weight = 0;
        }
      } else {
        xq = ProxyPoint(vq, lq, fc.cam.eye, r);
      }
      if (*weight == 0) return glm::vec3(0.0f);
      glm::dvec2 u = TexCoord(vq, xq);
      return Sample(vq, lq, u.x, u.y, fc.bg, fc.lut);
    };
    if constexpr (K == SppKernel::kLinearSmall) {
      // Gnomonic barycentrics of w in the node's triangle.
      double beta[3];
      const geometry::Corners& c = fc.node_corners[t.tri];
      for (int k = 0; k < 3; ++k) beta[k] = glm::dot(w, glm::cross(c[(k + 1) % 3], c[(k + 2) % 3]));
      double sum = beta[0] + beta[1] + beta[2];
      if (!(std::abs(sum) > 1e-300)) return cp;
      int k = 0;
      for (int q = 1; q < 3; ++q)
        if (beta[q] < beta[k]) k = q;
      double a = std::clamp(0.5 * (1.0 - 3.0 * beta[k] / sum), 0.0, 0.5);
      int q = nb->pencil[k];
      if (q < 0 || q == t.pencil || a <= 0) return cp;
      float wq = 1.0f;
      glm::vec3 cq = sample_q(q, nb->layer[k], &wq);
      if (wq == 0) return cp;
      return static_cast<float>(1.0 - a) * cp + static_cast<float>(a) * cq;
    } else if (fc.lanes) {
      return ShadeLanes(fc, fc.lanes[t.nbr], w, cp, x);
    } else {
      double wp_d = 1.0 - glm::dot(w - vp.d, w - vp.d) / nb->r2;
      float wp = static_cast<float>(wp_d > 0 ? wp_d * wp_d : 1e-6);
      glm::vec3 acc = wp * cp;
      float wsum = wp;
      for (int i = 0; i < nb->count; ++i) {
        int q = nb->pencil[i];
        const auto& vq = views[q];
        double u = 1.0 - glm::dot(w - vq.d, w - vq.d) / nb->r2;
        if (u <= 0) continue;
        float wq = static_cast<float>(u * u);
        glm::vec3 cq = sample_q(q, nb->layer[i], &wq);
        acc += wq * cq;
        wsum += wq;
      }
      return acc / wsum;
    }
  }
}

// A screen triangle's rasterisation set-up: its pixel box within the band,
// edge functions and perspective-divided attributes in counter-clockwise
// corner order.
struct RasterSetup {
  int xmin, xmax, ymin, ymax;
  double A[3], B[3], C[3];
  bool incl[3], narrow[3];
  double span_slope[3], span_offset[3];  // narrowing: the pixel index on edge k is slope * py + offset
  bool any_narrow;
  double inv_ar;
  double iz[3], u_iz[3], v_iz[3], h_iz[3];
  glm::dvec3 x_iz[3];
  bool all_hit;
};

// Edge function of edge (u -> v) at point p: (v - u) x (p - u); inside when
// all are >= 0 with the top-left rule for zeros. Computed from the edge's
// endpoints in a canonical (lexicographic) order and negated when the
// triangle runs the other way, so two triangles sharing an edge get exactly
// opposite values; with the top-left rule for zeros every pixel centre on a
// shared edge belongs to exactly one of them.
inline void EdgeSetup(const glm::dvec2& u, const glm::dvec2& v, double* A, double* B, double* C, bool* incl) {
  bool flip = (v.x < u.x) || (v.x == u.x && v.y < u.y);
  const glm::dvec2& p = flip ? v : u;
  const glm::dvec2& q = flip ? u : v;
  double a = -(q.y - p.y), b = q.x - p.x;
  double c = -(a * p.x + b * p.y);
  if (flip) {
    a = -a;
    b = -b;
    c = -c;
  }
  *A = a;
  *B = b;
  *C = c;
  *incl = (a > 0) || (a == 0 && b < 0);
}

// False if the triangle is degenerate or covers no pixel of rows [y0, y1).
bool SetUpRaster(const ScreenTri& t, int W, int y0, int y1, RasterSetup* rs) {
  const glm::dvec2 &p0 = t.scr[0], &p1 = t.scr[1], &p2 = t.scr[2];
  double area2 = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
  if (!(std::abs(area2) > 0)) return false;
  // Orient counter-clockwise in (x, y-down) terms: area2 > 0.
  int i0 = 0, i1 = 1, i2 = 2;
  if (area2 < 0) std::swap(i1, i2);
  const glm::dvec2 &a = t.scr[i0], &b = t.scr[i1], &c = t.scr[i2];
  rs->inv_ar = 1.0 / std::abs(area2);
  rs->xmin = std::max(0, static_cast<int>(std::floor(std::min({a.x, b.x, c.x}) - 0.5)));
  rs->xmax = std::min(W - 1, static_cast<int>(std::ceil(std::max({a.x, b.x, c.x}) - 0.5)));
  rs->ymin = std::max(y0, static_cast<int>(std::floor(std::min({a.y, b.y, c.y}) - 0.5)));
  rs->ymax = std::min(y1 - 1, static_cast<int>(std::ceil(std::max({a.y, b.y, c.y}) - 0.5)));
  if (rs->xmin > rs->xmax || rs->ymin > rs->ymax) return false;
  EdgeSetup(b, c, &rs->A[0], &rs->B[0], &rs->C[0], &rs->incl[0]);  // weight of a
  EdgeSetup(c, a, &rs->A[1], &rs->B[1], &rs->C[1], &rs->incl[1]);  // weight of b
  EdgeSetup(a, b, &rs->A[2], &rs->B[2], &rs->C[2], &rs->incl[2]);  // weight of c
  const int idx[3] = {i0, i1, i2};
  for (int k = 0; k < 3; ++k) {
    rs->iz[k] = t.inv_z[idx[k]];
    rs->u_iz[k] = t.uv[idx[k]].x * rs->iz[k];
    rs->v_iz[k] = t.uv[idx[k]].y * rs->iz[k];
    rs->x_iz[k] = t.x[idx[k]] * rs->iz[k];
    rs->h_iz[k] = t.hit[idx[k]] * rs->iz[k];
  }
  rs->all_hit = t.hit[0] == 1.0 && t.hit[1] == 1.0 && t.hit[2] == 1.0;
  // Per row, the span of pixel centres inside is narrowed from the edge lines
  // (widened by a pixel; edges too close to horizontal for an accurate bound
  // are left out); the exact edge test still decides every pixel, so the
  // narrowing changes no pixel, only how many are tested.
  // Boxes a few pixels wide are tested whole.
  rs->any_narrow = false;
  for (int k = 0; k < 3; ++k) {
    rs->narrow[k] = rs->xmax - rs->xmin > 2 &&
                    std::abs(rs->A[k]) > 1e-9 * (std::abs(rs->B[k]) * (rs->ymax + 1) + std::abs(rs->C[k]));
    if (!rs->narrow[k]) continue;
    rs->any_narrow = true;
    rs->span_slope[k] = -rs->B[k] / rs->A[k];
    rs->span_offset[k] = -rs->C[k] / rs->A[k] - 0.5;
  }
  return true;
}

// Rasterises one set-up triangle: every pixel centre inside is shaded.
template <SppKernel K>
void RasterTriangle(const FrameContext& fc, const ScreenTri& t, const Neighbours* nb, const RasterSetup& rs,
                    Image* img, double* md, int64_t* px_count) {
  for (int y = rs.ymin; y <= rs.ymax; ++y) {
    double py = y + 0.5;
    int xa = rs.xmin, xb = rs.xmax;
    for (int k = 0; k < 3 && rs.any_narrow; ++k) {
      if (!rs.narrow[k]) continue;
      double xe = rs.span_slope[k] * py + rs.span_offset[k];  // pixel index whose centre is on edge k
      if (rs.A[k] > 0) {
        if (xe - 1.0 > xa) xa = xe - 1.0 > rs.xmax ? rs.xmax + 1 : static_cast<int>(std::floor(xe - 1.0));
      } else if (xe + 1.0 < xb) {
        xb = xe + 1.0 < rs.xmin ? rs.xmin - 1 : static_cast<int>(std::ceil(xe + 1.0));
      }
    }
    for (int x = xa; x <= xb; ++x) {
      double pxx = x + 0.5;
      double e[3];
      bool in = true;
      for (int k = 0; k < 3; ++k) {
        e[k] = rs.A[k] * pxx + rs.B[k] * py + rs.C[k];
        if (e[k] < 0 || (e[k] == 0 && !rs.incl[k])) {
          in = false;
          break;
        }
      }
      if (!in) continue;
      double l0 = e[0] * rs.inv_ar, l1 = e[1] * rs.inv_ar, l2 = e[2] * rs.inv_ar;
      double wz = l0 * rs.iz[0] + l1 * rs.iz[1] + l2 * rs.iz[2];
      double inv = 1.0 / wz;
      glm::dvec2 uv((l0 * rs.u_iz[0] + l1 * rs.u_iz[1] + l2 * rs.u_iz[2]) * inv,
                    (l0 * rs.v_iz[0] + l1 * rs.v_iz[1] + l2 * rs.v_iz[2]) * inv);
      // Depth correction at a silhouette: the corners' hit flags,
      // interpolated, are the pixel's coverage; the pencil's colour is
      // blended over the background by it (a hard cut at one half drew the
      // depth map's texel staircase and lost PSNR to the constant kernel's
      // blurred edges at small pencil images).
      float cover = 1.0f;
      if (!rs.all_hit) {
        double h = (l0 * rs.h_iz[0] + l1 * rs.h_iz[1] + l2 * rs.h_iz[2]) * inv;
        cover = static_cast<float>(std::clamp(h, 0.0, 1.0));
        if (cover <= 0.0f) {
          img->set(x, y, fc.bg.r, fc.bg.g, fc.bg.b);
          ++*px_count;
          continue;
        }
      }
      glm::dvec3 xp(0.0), w(0.0);
      if constexpr (K != SppKernel::kConstant) xp = (l0 * rs.x_iz[0] + l1 * rs.x_iz[1] + l2 * rs.x_iz[2]) * inv;
      if (K != SppKernel::kConstant || fc.opt.measure_angles) {
        glm::dvec3 ray = Camera::Direction(fc.f, fc.cam.width, fc.cam.height, pxx, py);
        w = -ray / std::sqrt(glm::dot(ray, ray));
        *md = std::min(*md, glm::dot(w, (*fc.views)[t.pencil].d));
      }
      glm::vec3 col = Shade<K>(fc, t, nb, w, uv, xp);
      if (cover < 1.0f) col = cover * col + (1.0f - cover) * fc.bg;
      img->set(x, y, col.r, col.g, col.b);
      ++*px_count;
    }
  }
}

template <SppKernel K>
void RasterRows(const FrameContext& fc, const std::vector<Neighbours>& nbrs, const std::vector<const ScreenTri*>& list,
                int y0, int y1, Image* img, double* min_dot, int64_t* pixels) {
  double md = 1.0;
  int64_t px_count = 0;
  RasterSetup rs;
  for (const ScreenTri* tp : list) {
    const ScreenTri& t = *tp;
    if (!SetUpRaster(t, fc.cam.width, y0, y1, &rs)) continue;
    RasterTriangle<K>(fc, t, t.nbr >= 0 ? &nbrs[t.nbr] : nullptr, rs, img, &md, &px_count);
  }
  *min_dot = std::min(*min_dot, md);
  *pixels += px_count;
}

// ---- depth correction ---------------------------------------------------------

// A depth-corrected corner: its line direction, screen position and the
// surface point its eye ray hit (or the proxy point on a miss).
struct Corner {
  glm::dvec3 dir;
  glm::dvec2 scr;
  glm::dvec3 x;
  double vz;
  double z;
  bool hit;
};

// The corners marched for one pencil triangle, by their position in the
// triangle's subdivision lattice (corner k of the pencil triangle at
// (0,0), (256,0), (0,256); a midpoint at its endpoints' mean). A corner on an
// edge shared by two sub-triangles is marched once; Midpoint is symmetric and
// a fixed function of the edge's endpoints, so the corner is the one either
// side would march. The corners are stored densely; the index is open
// addressing over a table sized to the current triangle (small triangles stay
// in L1), slots current when they carry this triangle's stamp (no clearing).
class CornerCache {
 public:
  void NextTriangle() {
    dense_.clear();
    size_ = kStartSize;
    if (index_.size() < size_) index_.assign(size_, 0);
    ++stamp_;
  }
  // The corner of lattice point `key`, or null (then Add it).
  const Corner* Find(uint32_t key) const {
    const size_t mask = size_ - 1;
    for (size_t pos = Hash(key) & mask;; pos = (pos + 1) & mask) {
      uint64_t slot = index_[pos];
      if (static_cast<uint32_t>(slot >> 32) != stamp_) return nullptr;
      const Entry& e = dense_[static_cast<uint32_t>(slot)];
      if (e.key == key) return &e.corner;
    }
  }
  // REQUIRES: Find(key) is null.
  void Add(uint32_t key, const Corner& c) {
    dense_.push_back(Entry{key, c});
    if (2 * dense_.size() > size_) {
      size_ *= 2;
      if (index_.size() < size_) index_.assign(size_, 0);
      ++stamp_;  // re-index every corner of this triangle at the new size
      for (size_t i = 0; i < dense_.size(); ++i) Insert(dense_[i].key, static_cast<uint32_t>(i));
    } else {
      Insert(key, static_cast<uint32_t>(dense_.size() - 1));
    }
  }
  size_t capacity_bytes() const { return index_.capacity() * sizeof(uint64_t) + dense_.capacity() * sizeof(Entry); }

 private:
  static constexpr size_t kStartSize = 1024;
  struct Entry {
    uint32_t key;
    Corner corner;
  };
  static size_t Hash(uint32_t key) { return (key * 0x9E3779B1u) >> 8; }
  void Insert(uint32_t key, uint32_t value) {
    const size_t mask = size_ - 1;
    size_t pos = Hash(key) & mask;
    while (static_cast<uint32_t>(index_[pos] >> 32) == stamp_) pos = (pos + 1) & mask;
    index_[pos] = uint64_t{stamp_} << 32 | value;
  }
  std::vector<uint64_t> index_;  // stamp << 32 | index into dense_
  std::vector<Entry> dense_;
  size_t size_ = kStartSize;
  uint32_t stamp_ = 0;
};

constexpr uint32_t kLattice = 1u << kMaxSplitDepth;  // lattice steps along a pencil triangle's edge

struct LatticeCorner {
  Corner c;
  uint32_t i, j;  // lattice position
};

// One pencil triangle's depth-corrected screen triangles (appended to *out).
class DepthCorrector {
 public:
  DepthCorrector(const FrameContext& fc, const SppRenderer::PencilView& v, const SppTriangle& t, int nbr,
                 int tri, CornerCache* cache, std::vector<ScreenTri>* out)
      : fc_(fc), v_(v), l_(v.layers[t.layer]), t_(t), nbr_(nbr), tri_(tri), cache_(cache),
        out_(out), ztol_(fc.opt.depth_tolerance * v.texel), ftol_(fc.opt.depth_tolerance * v.texel / 8.0) {}

  void Run(int64_t* marches, int64_t* steps) {
    cache_->NextTriangle();
    LatticeCorner a{Make(t_.dirs[0]), 0, 0}, b{Make(t_.dirs[1]), kLattice, 0}, c{Make(t_.dirs[2]), 0, kLattice};
    Split(a, b, c, 0);
    *marches += marches_;
    *steps += steps_;
  }

 private:
  Corner Make(const glm::dvec3& dir) {
    Corner c;
    c.dir = dir;
    glm::dvec3 r = -dir;
    Camera::Project(fc_.f, fc_.cam.width, fc_.cam.height, r, &c.scr.x, &c.scr.y);
    MarchResult mr = March(v_, l_, fc_.cam.eye, r);
    ++marches_;
    steps_ += mr.steps;
    c.hit = mr.hit;
    c.x = mr.hit ? mr.x : ProxyPoint(v_, l_, fc_.cam.eye, r);
    c.z = glm::dot(c.x, v_.d);
    c.vz = glm::dot(c.x - fc_.cam.eye, fc_.f.forward);
    return c;
  }
  LatticeCorner Mid(const LatticeCorner& p, const LatticeCorner& q) {
    LatticeCorner m;
    m.i = (p.i + q.i) / 2;
    m.j = (p.j + q.j) / 2;
    const uint32_t key = m.i * (kLattice + 1) + m.j;
    if (const Corner* c = cache_->Find(key)) {
      m.c = *c;
    } else {
      m.c = Make(geometry::Midpoint(p.c.dir, q.c.dir));
      cache_->Add(key, m.c);
    }
    return m;
  }
  bool WantsSplit(const Corner& a, const Corner& b, const Corner& c, int depth) const {
    double area = 0.5 * std::abs((b.scr.x - a.scr.x) * (c.scr.y - a.scr.y) - (b.scr.y - a.scr.y) * (c.scr.x - a.scr.x));
    if (!(depth < kMaxSplitDepth && area > kMinSplitArea)) return false;
    if (area > fc_.opt.tmax) return true;
    if (!(area > fc_.opt.tmin)) return false;
    int hits = a.hit + b.hit + c.hit;
    if (hits != 0 && hits != 3) return true;
    if (!(hits == 3 && std::max({a.z, b.z, c.z}) - std::min({a.z, b.z, c.z}) > ztol_)) return false;
    return !Flat(a, b, c);
  }
  // Does the depth map follow the plane through the three hit points? The
  // interpolated surface point of a pixel lies on that plane, so a flat
  // triangle is exact whatever its slope. Tested at the edges' midpoints and
  // the centroid: a step or a fold between the corners departs from the plane
  // by half its height at one of them.
  bool Flat(const Corner& a, const Corner& b, const Corner& c) const {
    const glm::dvec3 pts[4] = {0.5 * (a.x + b.x), 0.5 * (b.x + c.x), 0.5 * (c.x + a.x), (a.x + b.x + c.x) / 3.0};
    for (const glm::dvec3& m : pts) {
      double d = DepthSmooth(v_, l_, glm::dot(m, v_.a), glm::dot(m, v_.b));
      if (!(std::abs(d - glm::dot(m, v_.d)) <= ftol_)) return false;
    }
    return true;
  }
  void Split(const LatticeCorner& a, const LatticeCorner& b, const LatticeCorner& c, int depth) {
    if (WantsSplit(a.c, b.c, c.c, depth)) {
      LatticeCorner ab = Mid(a, b), bc = Mid(b, c), ca = Mid(c, a);
      Split(bc, ca, ab, depth + 1);
      Split(a, ab, ca, depth + 1);
      Split(ab, b, bc, depth + 1);
      Split(ca, bc, c, depth + 1);
      return;
    }
    if (!(a.c.vz > 0 && b.c.vz > 0 && c.c.vz > 0)) return;
    ScreenTri s;
    s.pencil = t_.pencil;
    s.layer = t_.layer;
    s.nbr = nbr_;
    s.tri = tri_;
    const Corner* cs[3] = {&a.c, &b.c, &c.c};
    for (int k = 0; k < 3; ++k) {
      s.scr[k] = cs[k]->scr;
      s.inv_z[k] = 1.0 / cs[k]->vz;
      s.uv[k] = TexCoord(v_, cs[k]->x);
      s.x[k] = cs[k]->x;
      s.hit[k] = cs[k]->hit ? 1.0 : 0.0;
    }
    out_->push_back(s);
  }

  const FrameContext& fc_;
  const SppRenderer::PencilView& v_;
  const SppRenderer::LayerView& l_;
  const SppTriangle& t_;
  const int nbr_;
  const int tri_;
  CornerCache* cache_;
  std::vector<ScreenTri>* out_;
  const double ztol_;
  const double ftol_;
  int64_t marches_ = 0, steps_ = 0;
};

// The screen triangle of a pencil triangle without depth correction.
ScreenTri ProxyScreenTri(const SppTriangle& t, int nbr, int tri) {
  ScreenTri s;
  s.pencil = t.pencil;
  s.layer = t.layer;
  s.nbr = nbr;
  s.tri = tri;
  for (int k = 0; k < 3; ++k) {
    s.scr[k] = t.screen[k];
    s.inv_z[k] = 1.0 / t.view_z[k];
    s.uv[k] = t.tex[k];
    s.x[k] = t.points[k];
    s.hit[k] = 1.0;
  }
  return s;
}

}  // namespace

// The frame's working buffers, held by the renderer and reused.
struct SppFrameBuffers {
  std::vector<SppTriangle> tris;
  std::vector<Neighbours> nbrs;
  std::vector<int> tri_nbr;
  std::vector<LaneTable> lanes;  // depth-corrected linear-large: per neighbour table
  std::vector<geometry::Corners> node_corners;  // linear-small: the pencil triangles' node corners
  SppNodeIndex node_index;
  // Screen triangles per block of pencil triangles (one block without depth
  // correction), in order: the frame's list is their concatenation.
  std::vector<std::vector<ScreenTri>> block_screen;
  std::vector<int64_t> block_marches, block_steps;
  std::vector<CornerCache> caches;  // depth correction: one per worker slot
  std::vector<std::vector<const ScreenTri*>> lists;  // per band of rows
  std::vector<double> min_dot;
  std::vector<int64_t> pixels;

  size_t CapacityBytes() const {
    size_t n = tris.capacity() * sizeof(SppTriangle) + nbrs.capacity() * sizeof(Neighbours) +
               tri_nbr.capacity() * sizeof(int) + lanes.capacity() * sizeof(LaneTable) +
               node_corners.capacity() * sizeof(geometry::Corners) +
               node_index.slots.capacity() * sizeof(SppNodeIndex::Slot) +
               block_screen.capacity() * sizeof(block_screen[0]) + lists.capacity() * sizeof(lists[0]) +
               (block_marches.capacity() + block_steps.capacity() + pixels.capacity()) * sizeof(int64_t) +
               min_dot.capacity() * sizeof(double) + caches.capacity() * sizeof(CornerCache);
    for (const auto& b : block_screen) n += b.capacity() * sizeof(ScreenTri);
    for (const auto& c : caches) n += c.capacity_bytes();
    for (const auto& l : lists) n += l.capacity() * sizeof(const ScreenTri*);
    return n;
  }
};

struct SppRenderer::HeldBuffers {
  std::mutex mu;  // held by the Render using `buffers`
  SppFrameBuffers buffers;
};

SppRenderer::~SppRenderer() = default;
SppRenderer::SppRenderer(SppRenderer&&) noexcept = default;

size_t SppRenderer::BufferCapacityBytes() const {
  std::lock_guard<std::mutex> lock(buffers_->mu);
  return buffers_->buffers.CapacityBytes();
}

namespace {

// Screen triangles of the frame into fb->block_screen: corners from the
// proxy, or depth-corrected and split. Depth correction runs blocks of
// pencil triangles on the pool, each worker slot with its corner cache.
void MakeScreenTriangles(const FrameContext& fc, SppFrameBuffers* fb, SppRenderStats* st) {
  const auto& tris = fb->tris;
  const int64_t n = static_cast<int64_t>(tris.size());
  constexpr int64_t kTriBlock = 4;
  const int64_t blocks = fc.dc ? (n + kTriBlock - 1) / kTriBlock : 1;
  if (static_cast<int64_t>(fb->block_screen.size()) < blocks) fb->block_screen.resize(blocks);
  fb->block_marches.assign(blocks, 0);
  fb->block_steps.assign(blocks, 0);
  auto run_block = [&](int64_t b, CornerCache* cache) {
    std::vector<ScreenTri>& out = fb->block_screen[b];
    out.clear();
    const int64_t i_end = fc.dc ? std::min(n, (b + 1) * kTriBlock) : n;
    for (int64_t i = fc.dc ? b * kTriBlock : 0; i < i_end; ++i) {
      const SppTriangle& t = tris[i];
      const int nbr = fb->tri_nbr[i];
      if (!fc.dc) {
        out.push_back(ProxyScreenTri(t, nbr, static_cast<int>(i)));
        continue;
      }
      DepthCorrector(fc, (*fc.views)[t.pencil], t, nbr, static_cast<int>(i), cache, &out)
          .Run(&fb->block_marches[b], &fb->block_steps[b]);
    }
  };
  if (!fc.dc) {
    run_block(0, nullptr);
  } else {
    // Worker slots take blocks in turn (the blocks' outputs do not depend on
    // which slot ran them).
    const int slots = static_cast<int>(std::min<int64_t>(ThreadCount(fc.opt.threads), blocks));
    if (static_cast<int>(fb->caches.size()) < slots) fb->caches.resize(slots);
    std::atomic<int64_t> next{0};
    ParallelFor(slots, slots, [&](int64_t slot) {
      for (int64_t b = next.fetch_add(1); b < blocks; b = next.fetch_add(1)) run_block(b, &fb->caches[slot]);
    }, 1);
  }
  st->triangles = 0;
  for (int64_t b = 0; b < blocks; ++b) {
    st->triangles += static_cast<int64_t>(fb->block_screen[b].size());
    st->marches += fb->block_marches[b];
    st->march_steps += fb->block_steps[b];
  }
  for (size_t b = blocks; b < fb->block_screen.size(); ++b) fb->block_screen[b].clear();
}

constexpr int kBand = 16;  // rows per rasterisation band

// Bins the screen triangles by bands of rows (in the frame's order).
void BinBands(const Camera& cam, int bands, SppFrameBuffers* fb) {
  auto& lists = fb->lists;
  if (static_cast<int>(lists.size()) < bands) lists.resize(bands);
  for (auto& l : lists) l.clear();
  for (const auto& block : fb->block_screen)
    for (const ScreenTri& s : block) {
      double y_lo = std::min({s.scr[0].y, s.scr[1].y, s.scr[2].y}), y_hi = std::max({s.scr[0].y, s.scr[1].y, s.scr[2].y});
      double x_lo = std::min({s.scr[0].x, s.scr[1].x, s.scr[2].x}), x_hi = std::max({s.scr[0].x, s.scr[1].x, s.scr[2].x});
      if (!(y_hi >= 0 && y_lo <= cam.height && x_hi >= 0 && x_lo <= cam.width)) continue;
      int b0 = std::clamp(static_cast<int>(std::floor((y_lo - 1) / kBand)), 0, bands - 1);
      int b1 = std::clamp(static_cast<int>(std::floor((y_hi + 1) / kBand)), 0, bands - 1);
      for (int b = b0; b <= b1; ++b) lists[b].push_back(&s);
    }
}

// Fills *img with the background and rasterises the bands in parallel.
void RasterBands(const FrameContext& fc, SppFrameBuffers* fb, Image* img, SppRenderStats* st) {
  const Camera& cam = fc.cam;
  img->width = cam.width;
  img->height = cam.height;
  img->rgb.resize(3 * img->pixel_count());  // keeps the capacity of a reused image
  for (size_t k = 0; k < img->pixel_count(); ++k) {
    img->rgb[3 * k] = fc.bg.r;
    img->rgb[3 * k + 1] = fc.bg.g;
    img->rgb[3 * k + 2] = fc.bg.b;
  }
  const int bands = (cam.height + kBand - 1) / kBand;
  BinBands(cam, bands, fb);
  fb->min_dot.assign(bands, 1.0);
  fb->pixels.assign(bands, 0);
  ParallelFor(bands, fc.opt.threads, [&](int64_t b) {
    int y0 = static_cast<int>(b) * kBand, y1 = std::min(cam.height, y0 + kBand);
    double* md = &fb->min_dot[b];
    int64_t* px = &fb->pixels[b];
    switch (fc.opt.kernel) {
      case SppKernel::kConstant: RasterRows<SppKernel::kConstant>(fc, fb->nbrs, fb->lists[b], y0, y1, img, md, px); break;
      case SppKernel::kLinearSmall: RasterRows<SppKernel::kLinearSmall>(fc, fb->nbrs, fb->lists[b], y0, y1, img, md, px); break;
      case SppKernel::kLinearLarge: RasterRows<SppKernel::kLinearLarge>(fc, fb->nbrs, fb->lists[b], y0, y1, img, md, px); break;
    }
  }, 1);
  double md = 1.0;
  for (int b = 0; b < bands; ++b) {
    md = std::min(md, fb->min_dot[b]);
    st->pixels += fb->pixels[b];
  }
  if (fc.opt.kernel != SppKernel::kConstant || fc.opt.measure_angles)
    st->max_angle_deg = std::acos(std::clamp(md, -1.0, 1.0)) * 180.0 / M_PI;
}

}  // namespace

Image SppRenderer::Render(const Camera& cam, const SppRenderOptions& opt, SppRenderStats* stats) const {
  Image img;
  Render(cam, opt, &img, stats);
  return img;
}

void SppRenderer::Render(const Camera& cam, const SppRenderOptions& opt, Image* out, SppRenderStats* stats) const {
  std::unique_lock<std::mutex> lock(buffers_->mu, std::try_to_lock);
  SppFrameBuffers own;  // only for a Render concurrent with another on this renderer
  SppFrameBuffers& fb = lock.owns_lock() ? buffers_->buffers : own;
  SppRenderStats st;
  CollectSppTrianglesInto(model_, cam, opt.level, &fb.tris, &st);
  FrameContext fc;
  fc.model = &model_;
  fc.views = &views_;
  fc.cam = cam;
  fc.f = cam.MakeFrame();
  fc.opt = opt;
  fc.bg = model_.background();
  fc.lut = SrgbLut();
  fc.dc = opt.depth_correct && model_.has_depth();
  st.depth_corrected = fc.dc;
  BuildSppNeighbours(model_, fb.tris, opt.kernel, cam.eye, &fb.nbrs, &fb.tri_nbr, &fb.node_index);
  // The node's corners: only the linear-small kernel's barycentrics need them.
  fb.node_corners.clear();
  if (opt.kernel == SppKernel::kLinearSmall)
    for (const SppTriangle& t : fb.tris) fb.node_corners.push_back(geometry::PatchCorners(Generator::kSPP, t.node));
  fc.node_corners = fb.node_corners.data();
  fc.lanes = nullptr;
  if (fc.dc && opt.kernel == SppKernel::kLinearLarge) {
    BuildLaneTables(views_, fb.tris, fb.tri_nbr, fb.nbrs, opt.depth_tolerance, &fb.lanes);
    fc.lanes = fb.lanes.data();
  }
  MakeScreenTriangles(fc, &fb, &st);
  RasterBands(fc, &fb, out, &st);
  if (stats) *stats = st;
}

Image RenderSpp(const SppModel& m, const Camera& cam, const SppRenderOptions& opt, SppRenderStats* stats) {
  return SppRenderer(m).Render(cam, opt, stats);
}

}  // namespace lf
