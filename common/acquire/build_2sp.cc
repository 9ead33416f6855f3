// 2SP builder: adaptive trees of patch pairs by ray tracing (see build_2sp.h).
#include "common/acquire/build_2sp.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "common/render/image.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"

namespace lf {

using geometry::Corners;
using model::kLeaf;
using model::kTopPairs;

namespace {

uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// SplitMix64 stream: small, fast, and seeded per node.
struct Rng {
  uint64_t s;
  uint64_t Next() { return Mix64(s += 0x9e3779b97f4a7c15ull); }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  uint32_t Below(uint32_t n) { return static_cast<uint32_t>((Next() >> 32) * n >> 32); }
};

double AngleBetween(const glm::dvec3& a, const glm::dvec3& b) {
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b));
}

double SegmentPointDistance(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& p) {
  glm::dvec3 ab = b - a;
  double len2 = glm::dot(ab, ab);
  double t = len2 > 0 ? std::clamp(glm::dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return glm::length(a + t * ab - p);
}

void PatchBall(const Corners& c, glm::dvec3* centre, double* radius) {
  *centre = geometry::Centre(c);
  double r = 0;
  for (const auto& v : c) r = std::max(r, glm::length(v - *centre));
  *radius = r * (1 + 1e-9) + 1e-12;
}

// Weighted YUV variance of 16 linear colours, on their sRGB-encoded values.
double WeightedYuvVariance(const glm::vec3* lin, const TwoSphereBuildOptions& o) {
  double y[16], u[16], v[16], my = 0, mu = 0, mv = 0;
  for (int k = 0; k < 16; ++k) {
    double r = LinearToSrgb(lin[k].r), g = LinearToSrgb(lin[k].g), b = LinearToSrgb(lin[k].b);
    y[k] = 0.299 * r + 0.587 * g + 0.114 * b;
    u[k] = 0.492 * (b - y[k]);
    v[k] = 0.877 * (r - y[k]);
    my += y[k];
    mu += u[k];
    mv += v[k];
  }
  my /= 16;
  mu /= 16;
  mv /= 16;
  double vy = 0, vu = 0, vv = 0;
  for (int k = 0; k < 16; ++k) {
    vy += (y[k] - my) * (y[k] - my);
    vu += (u[k] - mu) * (u[k] - mu);
    vv += (v[k] - mv) * (v[k] - mv);
  }
  return (o.weight_y * vy + o.weight_u * vu + o.weight_v * vv) / 16;
}

uint32_t ToSrgb8(const glm::vec3& c) {
  return model::PackRgb(LinearToSrgb8(c.r), LinearToSrgb8(c.g), LinearToSrgb8(c.b));
}

// Per-thread scratch for one node's rays.
struct Scratch {
  std::vector<Ray> rays;
  std::vector<Radiance> out;
  std::vector<uint32_t> perm[3];
};

// Mean radiance of K stratified lines between patches a and b.
glm::vec3 TracePair(const Tracer& tracer, const Corners& a, const Corners& b, uint32_t K, uint64_t seed,
                    Scratch* s) {
  Rng rng{seed};
  s->rays.resize(K);
  s->out.resize(K);
  for (auto& p : s->perm) {
    p.resize(K);
    for (uint32_t i = 0; i < K; ++i) p[i] = i;
    for (uint32_t i = K; i > 1; --i) std::swap(p[i - 1], p[rng.Below(i)]);
  }
  const double inv = 1.0 / K;
  for (uint32_t k = 0; k < K; ++k) {
    double u1 = (k + rng.Uniform()) * inv;
    double u2 = (s->perm[0][k] + rng.Uniform()) * inv;
    double u3 = (s->perm[1][k] + rng.Uniform()) * inv;
    double u4 = (s->perm[2][k] + rng.Uniform()) * inv;
    glm::dvec3 p = SampleSphericalTriangle(a, u1, u2);
    glm::dvec3 q = SampleSphericalTriangle(b, u3, u4);
    s->rays[k] = Ray{p, q - p, 0.0, std::numeric_limits<double>::infinity()};
  }
  tracer.TraceRays(s->rays.data(), static_cast<int>(K), s->out.data(), nullptr);
  glm::dvec3 sum(0.0);
  for (uint32_t k = 0; k < K; ++k) sum += glm::dvec3(s->out[k]);
  return glm::vec3(sum * inv);
}

uint64_t NodeSeed(uint64_t seed, int level, uint64_t src, uint64_t dst) {
  return Mix64(Mix64(Mix64(seed ^ 0x2b5f1d3c9e7a4b61ull) + static_cast<uint64_t>(level)) + src * 0x100000001b3ull +
               Mix64(dst));
}

// One tree, breadth first. Per level: nodes in order, with patch dense ids and
// corners for the next level's evaluation.
struct TreeLevel {
  std::vector<uint32_t> src, dst;  // dense ids at this level
  std::vector<Corners> sc, dc;
  std::vector<glm::vec3> lin;
  std::vector<uint32_t> child;
  std::vector<uint8_t> culled;
};

TwoSphereTree BuildTree(const Tracer& tracer, const TwoSphereBuildOptions& o, const std::vector<BoundSphere>& bounds,
                     glm::vec3 background, uint32_t pair, Scratch* scratch) {
  const int L = o.max_level;
  const uint32_t K = o.rays_per_pair;
  std::vector<TreeLevel> lv(L + 1);
  TwoSphereTree r;
  {
    auto& t = lv[0];
    uint32_t s = pair / 60, d = pair % 60;
    t.src = {s};
    t.dst = {d};
    t.sc = {geometry::TopCorners(geometry::Generator::k2SP, static_cast<int>(s))};
    t.dc = {geometry::TopCorners(geometry::Generator::k2SP, static_cast<int>(d))};
    t.child = {kLeaf};
    bool cull = o.cull && PairMissesBounds(t.sc[0], t.dc[0], bounds);
    t.culled = {static_cast<uint8_t>(cull)};
    if (cull) {
      t.lin = {background};
      ++r.culled;
    } else if (L == 0) {
      t.lin = {TracePair(tracer, t.sc[0], t.dc[0], K, NodeSeed(o.seed, 0, s, d), scratch)};
      r.rays += K;
    } else {
      t.lin = {glm::vec3(0)};
    }
  }
  glm::vec3 kid[16];
  Corners ksc[16], kdc[16];
  uint8_t kcull[16];
  for (int l = 0; l < L; ++l) {
    auto& t = lv[l];
    auto& n = lv[l + 1];
    for (size_t i = 0; i < t.src.size(); ++i) {
      if (t.culled[i]) continue;
      std::array<Corners, 4> sch = geometry::ChildCorners(t.sc[i]), dch = geometry::ChildCorners(t.dc[i]);
      glm::dvec3 sum(0.0);
      for (int c = 0; c < 16; ++c) {
        int ss = c / 4, ds = c % 4;
        ksc[c] = sch[ss];
        kdc[c] = dch[ds];
        kcull[c] = o.cull && PairMissesBounds(ksc[c], kdc[c], bounds);
        if (kcull[c]) {
          kid[c] = background;
        } else {
          kid[c] = TracePair(tracer, ksc[c], kdc[c], K,
                             NodeSeed(o.seed, l + 1, 4ull * t.src[i] + ss, 4ull * t.dst[i] + ds), scratch);
          r.rays += K;
        }
        sum += glm::dvec3(kid[c]);
      }
      ++r.evaluated;
      t.lin[i] = glm::vec3(sum / 16.0);
      if (WeightedYuvVariance(kid, o) > o.threshold) {
        t.child[i] = static_cast<uint32_t>(n.src.size());
        for (int c = 0; c < 16; ++c) {
          n.src.push_back(4 * t.src[i] + c / 4);
          n.dst.push_back(4 * t.dst[i] + c % 4);
          n.sc.push_back(ksc[c]);
          n.dc.push_back(kdc[c]);
          n.lin.push_back(kid[c]);
          n.child.push_back(kLeaf);
          n.culled.push_back(kcull[c]);
          r.culled += kcull[c];
        }
      }
    }
    t.sc.clear();
    t.sc.shrink_to_fit();
    t.dc.clear();
    t.dc.shrink_to_fit();
  }
  // Bottom-up: refined nodes are the mean of their children.
  for (int l = L - 1; l >= 0; --l) {
    auto& t = lv[l];
    for (size_t i = 0; i < t.child.size(); ++i) {
      if (t.child[i] == kLeaf) continue;
      glm::dvec3 sum(0.0);
      for (int c = 0; c < 16; ++c) sum += glm::dvec3(lv[l + 1].lin[t.child[i] + c]);
      t.lin[i] = glm::vec3(sum / 16.0);
    }
  }
  r.rgb.resize(L + 1);
  r.child.resize(L + 1);
  for (int l = 0; l <= L; ++l) {
    for (const auto& c : lv[l].lin) r.rgb[l].push_back(ToSrgb8(c));
    r.child[l] = std::move(lv[l].child);
  }
  return r;
}

}  // namespace

glm::dvec3 SampleSphericalTriangle(const Corners& c, double u1, double u2) {
  const glm::dvec3 &A = c[0], &B = c[1], &C = c[2];
  double area = geometry::SphericalArea(c);
  if (!(area >= 1e-12)) {
    double s = std::sqrt(u1);
    return glm::normalize((1 - s) * A + s * (1 - u2) * B + s * u2 * C);
  }
  // Angles at the corners.
  auto corner_angle = [](const glm::dvec3& P, const glm::dvec3& Q, const glm::dvec3& R) {
    return AngleBetween(Q - glm::dot(P, Q) * P, R - glm::dot(P, R) * P);
  };
  double alpha = corner_angle(A, B, C);
  double cos_c = glm::dot(A, B);
  double ah = u1 * area;
  double s = std::sin(ah - alpha), t = std::cos(ah - alpha);
  double u = t - std::cos(alpha);
  double v = s + std::sin(alpha) * cos_c;
  double q = ((v * t - u * s) * std::cos(alpha) - v) / ((v * s + u * t) * std::sin(alpha));
  q = std::clamp(q, -1.0, 1.0);
  glm::dvec3 ca = C - glm::dot(C, A) * A;
  glm::dvec3 Ch = q * A + std::sqrt(std::max(0.0, 1 - q * q)) * glm::normalize(ca);
  double z = 1 - u2 * (1 - glm::dot(Ch, B));
  z = std::clamp(z, -1.0, 1.0);
  glm::dvec3 cb = Ch - glm::dot(Ch, B) * B;
  double cbl = glm::length(cb);
  if (!(cbl > 0)) return B;
  return glm::normalize(z * B + std::sqrt(std::max(0.0, 1 - z * z)) * (cb / cbl));
}

std::vector<BoundSphere> SceneBoundSpheres(const Scene& scene, int clusters) {
  std::vector<BoundSphere> out;
  for (const auto& s : scene.spheres) out.push_back({s.center, s.radius * (1 + 1e-9) + 1e-9});
  if (scene.triangles.empty()) return out;
  std::vector<uint32_t> tris(scene.triangles.size());
  for (uint32_t i = 0; i < tris.size(); ++i) tris[i] = i;
  auto centroid = [&](uint32_t t) {
    const auto& tr = scene.triangles[t];
    return (scene.positions[tr.x] + scene.positions[tr.y] + scene.positions[tr.z]) / 3.0;
  };
  // Median splits until `clusters` leaves (or single triangles).
  struct Range { size_t b, e; };
  std::vector<Range> work{{0, tris.size()}};
  while (static_cast<int>(work.size()) < clusters) {
    // Split the largest range.
    size_t best = 0;
    for (size_t i = 1; i < work.size(); ++i)
      if (work[i].e - work[i].b > work[best].e - work[best].b) best = i;
    Range r = work[best];
    if (r.e - r.b < 2) break;
    glm::dvec3 lo(1e300), hi(-1e300);
    for (size_t i = r.b; i < r.e; ++i) {
      glm::dvec3 c = centroid(tris[i]);
      lo = glm::min(lo, c);
      hi = glm::max(hi, c);
    }
    glm::dvec3 ext = hi - lo;
    int axis = ext.x >= ext.y && ext.x >= ext.z ? 0 : ext.y >= ext.z ? 1 : 2;
    size_t mid = (r.b + r.e) / 2;
    std::nth_element(tris.begin() + r.b, tris.begin() + mid, tris.begin() + r.e,
                     [&](uint32_t a, uint32_t b) {
                       double ca = centroid(a)[axis], cb = centroid(b)[axis];
                       return ca != cb ? ca < cb : a < b;
                     });
    work[best] = {r.b, mid};
    work.push_back({mid, r.e});
  }
  std::vector<glm::dvec3> pts;
  for (const auto& r : work) {
    pts.clear();
    for (size_t i = r.b; i < r.e; ++i) {
      const auto& tr = scene.triangles[tris[i]];
      pts.push_back(scene.positions[tr.x]);
      pts.push_back(scene.positions[tr.y]);
      pts.push_back(scene.positions[tr.z]);
    }
    BoundingSphere b = MinimumBoundingSphere(pts);
    out.push_back({b.center, b.radius * (1 + 1e-9) + 1e-9});
  }
  return out;
}

bool PairMissesBounds(const Corners& a, const Corners& b, const std::vector<BoundSphere>& bounds) {
  glm::dvec3 ca, cb;
  double ra, rb;
  PatchBall(a, &ca, &ra);
  PatchBall(b, &cb, &rb);
  double R = std::max(ra, rb);
  for (const auto& s : bounds)
    if (SegmentPointDistance(ca, cb, s.center) <= s.radius + R) return false;
  return true;
}

int LevelForDisplaySize(int display_size) {
  double pixels = M_PI * 0.25 * static_cast<double>(display_size) * display_size;
  for (int l = 0; l <= model::kMaxTwoSphereLevel; ++l)
    if (pixels / (30.0 * std::ldexp(1.0, 2 * l)) <= 2.5) return l;
  return model::kMaxTwoSphereLevel;
}

namespace {
Status CheckTwoSphereOptions(const TwoSphereBuildOptions& o) {
  if (o.max_level < 0 || o.max_level > model::kMaxTwoSphereLevel)
    return Status::InvalidArgument("--max-level " + std::to_string(o.max_level) + " is outside 0.." +
                                   std::to_string(model::kMaxTwoSphereLevel));
  if (std::isnan(o.threshold) || o.threshold < 0)
    return Status::InvalidArgument("--threshold must be >= 0 (may be inf), got " + std::to_string(o.threshold));
  if (o.rays_per_pair < 1 || o.rays_per_pair > kMaxRaysPerPair)
    return Status::InvalidArgument("--rays-per-pair must be in 1.." + std::to_string(kMaxRaysPerPair));
  return Status::Ok();
}
}  // namespace

StatusOr<std::vector<TwoSphereTree>> BuildTwoSphereTrees(const Tracer& tracer, const TwoSphereBuildOptions& o,
                                                         uint32_t first_pair, uint32_t end_pair,
                                                         TwoSphereSceneInfo* info) {
  LF_RETURN_IF_ERROR(CheckTwoSphereOptions(o));
  if (first_pair > end_pair || end_pair > kTopPairs)
    return Status::InvalidArgument("top-level pairs [" + std::to_string(first_pair) + ", " + std::to_string(end_pair) +
                                   ") are outside 0.." + std::to_string(kTopPairs));
  const std::vector<BoundSphere> bounds = SceneBoundSpheres(tracer.scene());
  const glm::vec3 bg = tracer.background();
  const int64_t n = end_pair - first_pair;
  std::vector<TwoSphereTree> trees(n);
  {
    Progress progress("2sp build", n, "trees", o.quiet);
    ParallelForBlocks(n, 4, o.threads, [&](int64_t b, int64_t e) {
      Scratch scratch;
      for (int64_t p = b; p < e; ++p) {
        trees[p] = BuildTree(tracer, o, bounds, bg, static_cast<uint32_t>(first_pair + p), &scratch);
        progress.Add(1);
      }
    });
  }
  if (info) {
    info->bound_spheres = static_cast<uint32_t>(bounds.size());
    info->background = bg;
  }
  return trees;
}

StatusOr<model::TwoSphereModel> BuildTwoSphere(const Tracer& tracer, const TwoSphereBuildOptions& o,
                                               TwoSphereBuildStats* stats) {
  auto t0 = std::chrono::steady_clock::now();
  TwoSphereSceneInfo info;
  LF_ASSIGN_OR_RETURN(std::vector<TwoSphereTree> trees, BuildTwoSphereTrees(tracer, o, 0, kTopPairs, &info));
  LF_ASSIGN_OR_RETURN(model::TwoSphereModel m, AssembleTwoSphere(std::move(trees), o, info, stats));
  if (stats) stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

StatusOr<model::TwoSphereModel> AssembleTwoSphere(std::vector<TwoSphereTree> trees, const TwoSphereBuildOptions& o,
                                                  const TwoSphereSceneInfo& info, TwoSphereBuildStats* stats) {
  LF_RETURN_IF_ERROR(CheckTwoSphereOptions(o));
  if (trees.size() != kTopPairs)
    return Status::InvalidArgument("2SP assembly needs " + std::to_string(kTopPairs) + " trees, got " +
                                   std::to_string(trees.size()));
  for (uint32_t p = 0; p < kTopPairs; ++p)
    if (trees[p].rgb.size() != static_cast<size_t>(o.max_level) + 1 || trees[p].child.size() != trees[p].rgb.size())
      return Status::InvalidArgument("tree of pair " + std::to_string(p) + " does not have " +
                                     std::to_string(o.max_level + 1) + " levels");
  const glm::vec3 bg = info.background;
  model::TwoSphereModel m;
  m.params.set_format_version(model::kTwoSphereFormatVersion);
  m.params.set_max_level(o.max_level);
  m.params.set_rays_per_pair(o.rays_per_pair);
  m.params.set_threshold(o.threshold);
  m.params.set_seed(o.seed);
  m.background_rgb = ToSrgb8(bg);
  m.params.set_background_rgb(m.background_rgb);
  m.params.set_weight_y(o.weight_y);
  m.params.set_weight_u(o.weight_u);
  m.params.set_weight_v(o.weight_v);
  m.params.set_block_codebook(-1);
  TwoSphereBuildStats st;
  st.bound_spheres = info.bound_spheres;
  for (const auto& t : trees) {
    st.rays_traced += t.rays;
    st.nodes_evaluated += t.evaluated;
    st.nodes_culled += t.culled;
  }
  // Concatenate the trees level by level; child indices become level-global.
  m.levels.resize(o.max_level + 1);
  for (int l = 0; l <= o.max_level; ++l) {
    auto& lev = m.levels[l];
    uint64_t total = 0;
    for (const auto& t : trees) total += t.rgb[l].size();
    if (total >= model::kAbsent) return Status::ResourceExhausted("2SP build: more than 2^32 - 2 nodes at a level");
    lev.rgb.reserve(total);
    lev.child.reserve(total);
    lev.pair_start.assign(kTopPairs + 1, 0);
    lev.pair_held.assign(kTopPairs, 1);
    uint64_t next_base = 0;  // start of this pair's nodes at level l + 1
    for (uint32_t p = 0; p < kTopPairs; ++p) {
      lev.pair_start[p] = lev.rgb.size();
      auto& t = trees[p];
      lev.rgb.insert(lev.rgb.end(), t.rgb[l].begin(), t.rgb[l].end());
      for (uint32_t c : t.child[l]) lev.child.push_back(c == kLeaf ? kLeaf : static_cast<uint32_t>(next_base + c));
      if (l < o.max_level) next_base += t.rgb[l + 1].size();
      std::vector<uint32_t>().swap(t.rgb[l]);
      std::vector<uint32_t>().swap(t.child[l]);
    }
    lev.pair_start[kTopPairs] = lev.rgb.size();
    st.nodes_per_level.push_back(lev.rgb.size());
  }
  st.rays_uniform_equivalent = uint64_t{o.rays_per_pair} * kTopPairs << (4 * o.max_level);
  m.params.set_rays_traced(st.rays_traced);
  m.params.set_rays_uniform_equivalent(st.rays_uniform_equivalent);
  m.params.set_nodes_culled(st.nodes_culled);
  m.params.set_bound_spheres(st.bound_spheres);
  if (stats) *stats = st;
  return m;
}

}  // namespace lf
