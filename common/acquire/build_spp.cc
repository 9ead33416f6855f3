// SPP builder: see build_spp.h.
#include "common/acquire/build_spp.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <unordered_map>

#include "common/codec/model_file.h"
#include "common/geometry/sphere.h"
#include "common/render/image.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"

namespace lf {

using geometry::Generator;
using geometry::PatchId;
using model::SppFrame;
using model::SppLayer;
using model::SppPencil;
using model::SppPlane;

namespace {

// Points whose projections bound the scene's projection on any plane.
struct ScenePoints {
  std::vector<glm::dvec3> hull;     // at most kMaxHullPoints (stride subset + sphere outlines later)
  std::vector<glm::dvec3> all;      // every vertex
  std::vector<SphereObject> spheres;
};
constexpr size_t kMaxHullPoints = 20000;

ScenePoints CollectPoints(const Scene& s) {
  ScenePoints p;
  p.all = s.positions;
  size_t stride = std::max<size_t>(1, (s.positions.size() + kMaxHullPoints - 1) / kMaxHullPoints);
  for (size_t i = 0; i < s.positions.size(); i += stride) p.hull.push_back(s.positions[i]);
  p.spheres = s.spheres;
  return p;
}

using P2 = glm::dvec2;
double Cross2(const P2& o, const P2& a, const P2& b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

// Andrew's monotone chain; returns the hull counter-clockwise.
std::vector<P2> ConvexHull(std::vector<P2> pts) {
  std::sort(pts.begin(), pts.end(), [](const P2& a, const P2& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  if (pts.size() < 3) return pts;
  std::vector<P2> h(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && Cross2(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && Cross2(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
    h[k++] = pts[i - 1];
  }
  h.resize(k - 1);
  return h;
}

SppFrame FrameFor(const ScenePoints& sp, const glm::dvec3& dir, int resolution) {
  SppFrame f;
  f.dir = dir;
  glm::dvec3 helper = std::abs(dir.x) < 0.6 ? glm::dvec3(1, 0, 0) : (std::abs(dir.y) < 0.6 ? glm::dvec3(0, 1, 0) : glm::dvec3(0, 0, 1));
  glm::dvec3 e1 = glm::normalize(glm::cross(dir, helper));
  glm::dvec3 e2 = glm::cross(dir, e1);
  std::vector<P2> pts;
  pts.reserve(sp.hull.size() + 32 * sp.spheres.size());
  for (const auto& p : sp.hull) pts.emplace_back(glm::dot(p, e1), glm::dot(p, e2));
  for (const auto& s : sp.spheres)
    for (int k = 0; k < 32; ++k) {
      double a = 2 * M_PI * k / 32;
      P2 c(glm::dot(s.center, e1), glm::dot(s.center, e2));
      pts.push_back(c + s.radius / std::cos(M_PI / 32) * P2(std::cos(a), std::sin(a)));
    }
  // Minimum-area rectangle: one side on a hull edge.
  std::vector<P2> hull = ConvexHull(std::move(pts));
  double best_area = std::numeric_limits<double>::infinity(), best_angle = 0;
  for (size_t i = 0; i < hull.size(); ++i) {
    P2 e = hull[(i + 1) % hull.size()] - hull[i];
    double len = glm::length(e);
    if (!(len > 1e-12)) continue;
    e /= len;
    P2 n(-e.y, e.x);
    double a0 = 1e300, a1 = -1e300, b0 = 1e300, b1 = -1e300;
    for (const auto& q : hull) {
      double a = glm::dot(q, e), b = glm::dot(q, n);
      a0 = std::min(a0, a); a1 = std::max(a1, a);
      b0 = std::min(b0, b); b1 = std::max(b1, b);
    }
    double area = (a1 - a0) * (b1 - b0);
    if (area < best_area * (1 - 1e-12)) {
      best_area = area;
      best_angle = std::atan2(e.y, e.x);
    }
  }
  glm::dvec3 ax = std::cos(best_angle) * e1 + std::sin(best_angle) * e2;
  glm::dvec3 ay = glm::cross(dir, ax);
  // Exact extents from every point and the analytic spheres.
  auto extent = [&](const glm::dvec3& axis, double* lo, double* hi) {
    *lo = 1e300;
    *hi = -1e300;
    for (const auto& p : sp.all) {
      double v = glm::dot(p, axis);
      *lo = std::min(*lo, v);
      *hi = std::max(*hi, v);
    }
    for (const auto& s : sp.spheres) {
      double v = glm::dot(s.center, axis);
      *lo = std::min(*lo, v - s.radius);
      *hi = std::max(*hi, v + s.radius);
    }
    *lo = std::max(*lo, -1.0);
    *hi = std::min(*hi, 1.0);
    if (*hi < *lo) *lo = *hi = 0;
  };
  double s_lo, s_hi, t_lo, t_hi;
  extent(ax, &s_lo, &s_hi);
  extent(ay, &t_lo, &t_hi);
  if (t_hi - t_lo > s_hi - s_lo) {  // make s the longer side (rotate by 90 degrees)
    ax = ay;
    ay = glm::cross(dir, ax);
    extent(ax, &s_lo, &s_hi);
    extent(ay, &t_lo, &t_hi);
  }
  f.axis_s = ax;
  f.axis_t = glm::cross(dir, ax);
  double ls = std::max(s_hi - s_lo, 1e-6), lt = t_hi - t_lo;
  int r = std::max(resolution, 3);
  f.texel = ls / (r - 2);
  f.width = static_cast<uint32_t>(r);
  f.height = static_cast<uint32_t>(std::clamp<double>(std::ceil(lt / f.texel - 1e-9) + 2, 1, r));
  f.s0 = s_lo - f.texel;
  f.t0 = 0.5 * (t_lo + t_hi) - 0.5 * f.height * f.texel;
  return f;
}

std::vector<double> LayerStarts(SppPlane plane, int layers) {
  constexpr double kTop = 1.001;  // just outside the unit sphere
  if (plane != SppPlane::kMulti) return {kTop};
  std::vector<double> z;
  for (int k = 0; k < layers; ++k) z.push_back(kTop - 2.0 * k / layers);
  return z;
}

// Least-squares plane z = c0 + c1 s + c2 t over covered texels (a constant
// when the texels are too few or collinear).
std::array<double, 3> FitPlane(const SppFrame& f, const SppLayer& l, const std::vector<float>& z) {
  double m[3][3] = {}, rhs[3] = {};
  size_t count = 0;
  double zsum = 0;
  for (uint32_t j = 0; j < f.height; ++j) {
    double t = f.t0 + (j + 0.5) * f.texel;
    for (uint32_t i = 0; i < f.width; ++i) {
      size_t k = static_cast<size_t>(j) * f.width + i;
      if (!l.stencil[k]) continue;
      double s = f.s0 + (i + 0.5) * f.texel;
      double row[3] = {1, s, t};
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) m[a][b] += row[a] * row[b];
        rhs[a] += row[a] * z[k];
      }
      ++count;
      zsum += z[k];
    }
  }
  if (count == 0) return {0, 0, 0};
  // Cramer's rule on the 3x3 normal equations.
  auto det3 = [](double a[3][3]) {
    return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
           a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  };
  double d = det3(m);
  double scale = m[0][0] * m[1][1] * m[2][2];
  if (count >= 3 && std::abs(d) > 1e-9 * std::max(scale, 1e-300)) {
    std::array<double, 3> c;
    for (int col = 0; col < 3; ++col) {
      double mm[3][3];
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) mm[a][b] = b == col ? rhs[a] : m[a][b];
      c[col] = det3(mm) / d;
    }
    // A proxy steeper than 60 degrees is useless for reprojection: fall back.
    if (std::isfinite(c[0] + c[1] + c[2]) && c[1] * c[1] + c[2] * c[2] < 3.0) return c;
  }
  return {zsum / count, 0, 0};
}

struct RenderedPencil {
  SppPencil pencil;
  double depth_rms = 0;  // layer 0, against its proxy
  // Layer 0's expected squared colour error per unit tan^2(angular offset):
  // the mean over texels of (|colour gradient| x |depth - proxy| / texel)^2,
  // a line seen at angle theta from the pencil's direction being displaced by
  // tan(theta) x (depth - proxy) on the plane. Uncovered texels next to
  // covered ones take their neighbours' largest deviation (silhouettes move
  // too), with the background's colour in the gradient.
  double parallax_err2 = 0;
};

// See RenderedPencil::parallax_err2.
double ParallaxError2(const SppFrame& f, const SppLayer& l, const std::vector<float>& z, const glm::vec3& background) {
  const int w = static_cast<int>(f.width), h = static_cast<int>(f.height);
  if (w < 1 || h < 1) return 0.0;
  const float bg[3] = {LinearToSrgb(background.r), LinearToSrgb(background.g), LinearToSrgb(background.b)};
  auto colour = [&](int i, int j, int c) -> double {
    i = std::clamp(i, 0, w - 1);
    j = std::clamp(j, 0, h - 1);
    size_t k = static_cast<size_t>(j) * w + i;
    return l.stencil[k] ? l.rgb[3 * k + c] / 255.0 : bg[c];
  };
  auto dev = [&](int i, int j) -> double {  // |depth - proxy| at a covered texel, else -1
    if (i < 0 || j < 0 || i >= w || j >= h) return -1.0;
    size_t k = static_cast<size_t>(j) * w + i;
    if (!l.stencil[k]) return -1.0;
    return std::abs(z[k] - l.ProxyZ(f.s0 + (i + 0.5) * f.texel, f.t0 + (j + 0.5) * f.texel));
  };
  double sum = 0;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      double d = dev(i, j);
      if (d < 0) d = std::max({dev(i - 1, j), dev(i + 1, j), dev(i, j - 1), dev(i, j + 1), 0.0});
      if (d == 0) continue;
      double g2 = 0;
      for (int c = 0; c < 3; ++c) {
        double gx = 0.5 * (colour(i + 1, j, c) - colour(i - 1, j, c));
        double gy = 0.5 * (colour(i, j + 1, c) - colour(i, j - 1, c));
        g2 += (gx * gx + gy * gy) / 3.0;
      }
      double disp = d / f.texel;
      sum += g2 * disp * disp;
    }
  return sum / (static_cast<double>(w) * h);
}

RenderedPencil RenderPencil(const Tracer& tracer, const ScenePoints& sp, PatchId id, const SppBuildOptions& o) {
  RenderedPencil out;
  SppPencil& p = out.pencil;
  p.id = id;
  glm::dvec3 dir = model::SppDirection(id);
  p.frame = FrameFor(sp, dir, o.resolution);
  const SppFrame& f = p.frame;
  std::vector<double> starts = LayerStarts(o.plane, o.layers);
  for (size_t li = 0; li < starts.size(); ++li) {
    SppAcquiredLayer a = AcquireSppLayer(tracer, f, starts[li], o.texel_samples);
    SppLayer l;
    l.z_start = starts[li];
    l.rgb = std::move(a.rgb);
    l.stencil = std::move(a.stencil);
    std::vector<float> z = std::move(a.z);
    if (o.plane != SppPlane::kCenter) l.fit = FitPlane(f, l, z);
    if (li == 0) {
      double sum = 0;
      size_t c = 0;
      for (uint32_t j = 0; j < f.height; ++j)
        for (uint32_t i = 0; i < f.width; ++i) {
          size_t k = static_cast<size_t>(j) * f.width + i;
          if (!l.stencil[k]) continue;
          double d = z[k] - l.ProxyZ(f.s0 + (i + 0.5) * f.texel, f.t0 + (j + 0.5) * f.texel);
          sum += d * d;
          ++c;
        }
      out.depth_rms = c ? std::sqrt(sum / c) : 0.0;
      out.parallax_err2 = ParallaxError2(f, l, z, tracer.background());
    }
    if (model::SppPlaneHasDepth(o.plane)) l.depth = std::move(z);
    p.layers.push_back(std::move(l));
  }
  return out;
}

// The node of the hierarchy: which image it shows and its error.
struct Node {
  int image = -1;      // index into the owners list
  double radius = 0;   // angular radius, radians
  double error = 0;    // tan(radius) * depth_rms of its image
  double priority = 0; // adaptive order: solid angle * tan^2(radius) * parallax_err2
  bool split = false;
};

}  // namespace

SppAcquiredLayer AcquireSppLayer(const Tracer& tracer, const SppFrame& f, double z_start, int texel_samples) {
  const int k = std::clamp(texel_samples, 1, kSppMaxTexelSamples);
  const int kk = k * k;
  const size_t n = f.texels();
  SppAcquiredLayer a;
  a.rgb.assign(3 * n, 0);
  a.stencil.assign(n, 0);
  a.z.assign(n, std::numeric_limits<float>::infinity());
  a.coverage.assign(n, 0.0f);
  // One row of texels per TraceRays call; ray (i * k + b) * k + c is the
  // sub-square (c, b) of texel i. The sub-square centre is written so that
  // K = 1 computes exactly s0 + (i + 0.5) texel (the one-ray render's bytes).
  const size_t row = static_cast<size_t>(f.width) * kk;
  std::vector<Ray> rays(row);
  std::vector<Radiance> rad(row);
  std::vector<float> hit(row);
  const double wall = 4.0 * f.texel;  // depth gap that separates two surfaces (the renderer's wall)
  for (uint32_t j = 0; j < f.height; ++j) {
    for (uint32_t i = 0; i < f.width; ++i)
      for (int b = 0; b < k; ++b) {
        double t = f.t0 + (j + (b + 0.5) / k) * f.texel;
        for (int c = 0; c < k; ++c) {
          double s = f.s0 + (i + (c + 0.5) / k) * f.texel;
          Ray& r = rays[(static_cast<size_t>(i) * k + b) * k + c];
          r.origin = s * f.axis_s + t * f.axis_t + z_start * f.dir;
          r.direction = -f.dir;
          r.tnear = 0;
          r.tfar = z_start + 1.001;
        }
      }
    tracer.TraceRays(rays.data(), static_cast<int>(row), rad.data(), hit.data());
    for (uint32_t i = 0; i < f.width; ++i) {
      const size_t k0 = static_cast<size_t>(i) * kk;
      int hits = 0;
      double nearest = -std::numeric_limits<double>::infinity();
      glm::dvec3 all(0.0);
      for (int q = 0; q < kk; ++q) {
        all += glm::dvec3(rad[k0 + q]);
        if (!std::isfinite(hit[k0 + q])) continue;
        ++hits;
        nearest = std::max(nearest, z_start - hit[k0 + q]);
      }
      const size_t t = static_cast<size_t>(j) * f.width + i;
      a.coverage[t] = static_cast<float>(hits) / static_cast<float>(kk);
      if (2 * hits < kk) continue;
      double zsum = 0;
      int zn = 0;
      for (int q = 0; q < kk; ++q) {
        if (!std::isfinite(hit[k0 + q])) continue;
        double z = z_start - hit[k0 + q];
        if (z < nearest - wall) continue;
        zsum += z;
        ++zn;
      }
      const glm::dvec3 mean = all / static_cast<double>(kk);  // misses are the background: see build_spp.h
      a.stencil[t] = 1;
      a.z[t] = static_cast<float>(zsum / zn);
      a.rgb[3 * t] = LinearToSrgb8(static_cast<float>(mean.r));
      a.rgb[3 * t + 1] = LinearToSrgb8(static_cast<float>(mean.g));
      a.rgb[3 * t + 2] = LinearToSrgb8(static_cast<float>(mean.b));
      // A covered texel must be distinguishable from background only by the
      // stencil; colour 0 is allowed.
    }
  }
  return a;
}

SppFrame SppFrameFor(const Scene& scene, const glm::dvec3& dir, int resolution) {
  return FrameFor(CollectPoints(scene), dir, resolution);
}

Status ValidateSppOptions(const SppBuildOptions& o) {
  if (o.level < 0 || o.level > model::kSppMaxLevel)
    return Status::InvalidArgument("--level must be in 0.." + std::to_string(model::kSppMaxLevel));
  if (o.resolution < 4 || o.resolution > static_cast<int>(model::kSppMaxResolution))
    return Status::InvalidArgument("--resolution must be in 4.." + std::to_string(model::kSppMaxResolution));
  if (o.plane == SppPlane::kMulti && (o.layers < 2 || o.layers > static_cast<int>(model::kSppMaxLayers)))
    return Status::InvalidArgument("--layers must be in 2.." + std::to_string(model::kSppMaxLayers) + " for --plane multi");
  if (o.zstd_level < 1 || o.zstd_level > 22) return Status::InvalidArgument("--zstd-level must be in 1..22");
  if (o.quality < 0 || o.quality > 100)
    return Status::InvalidArgument("--quality must be in 0..100 (0 = lossless)");
  if (o.max_error < 0 || o.max_error > 32) return Status::InvalidArgument("--max-error must be in 0..32 (0 = lossless)");
  if (o.quality > 0 && o.max_error > 0) return Status::InvalidArgument("--quality and --max-error are exclusive");
  if (o.target_psnr != 0 && !(o.target_psnr >= model::kSppMinTargetPsnr && o.target_psnr <= model::kSppMaxTargetPsnr))
    return Status::InvalidArgument("--target-psnr must be in 20..60 dB (0 = off)");
  if (o.target_psnr != 0 && (o.quality > 0 || o.max_error > 0))
    return Status::InvalidArgument("--target-psnr excludes --quality and --max-error");
  if (o.depth_max_error != -1 && !(o.depth_max_error >= 0 && o.depth_max_error <= model::kSppMaxDepthError))
    return Status::InvalidArgument("--depth-max-error must be in 0..8 texels (0 = lossless)");
  if (o.depth_max_error > 0 && !model::SppPlaneHasDepth(o.plane))
    return Status::InvalidArgument("--depth-max-error needs --plane depth or multi");
  if (!(o.tolerance >= 0) || std::isnan(o.tolerance)) return Status::InvalidArgument("--tolerance must be >= 0");
  if (o.texel_samples < 1 || o.texel_samples > kSppMaxTexelSamples)
    return Status::InvalidArgument("--texel-samples must be in 1.." + std::to_string(kSppMaxTexelSamples));
  if (o.adaptive && o.max_pencils != 0 && o.max_pencils < 20)
    return Status::InvalidArgument("--max-pencils must be at least 20 (the level-0 pencils)");
  // Texel budget: uniform images * texels must stay sane (about 4 GiB of rays).
  double images = o.adaptive && o.max_pencils ? static_cast<double>(o.max_pencils)
                                              : static_cast<double>(geometry::PatchCount(Generator::kSPP, o.level));
  double texels = images * o.resolution * o.resolution * (o.plane == SppPlane::kMulti ? o.layers : 1);
  if (texels > 4e9)
    return Status::InvalidArgument("--level/--resolution too large: " + std::to_string(texels) + " texels to trace");
  return Status::Ok();
}

namespace {

double DepthErrorOf(const SppBuildOptions& o) {
  return o.depth_max_error >= 0 ? o.depth_max_error : (o.target_psnr > 0 ? model::kSppDepthAuto : 0.0);
}

// A node of the hierarchy showing image `image` (of depth_rms / parallax_err2).
Node MakeNode(PatchId id, int image, double depth_rms, double parallax_err2) {
  Node nd;
  nd.image = image;
  nd.radius = geometry::AngularRadius(geometry::PatchCorners(Generator::kSPP, id));
  nd.error = std::tan(nd.radius) * depth_rms;
  // Adaptive order: the squared colour error the pencil's parallax is
  // expected to cause, times its solid angle (its share of a view's
  // pixels). A centre child keeps its parent's image and halves the radius.
  double t = std::tan(nd.radius);
  double omega = geometry::SphericalArea(geometry::PatchCorners(Generator::kSPP, id));
  nd.priority = omega * t * t * parallax_err2;
  return nd;
}

// The pencil whose image `id` shows in a uniform hierarchy (centre children
// keep their parent's image).
PatchId UniformOwner(PatchId id) {
  while (id.level() > 0 && id.ChildSlot() == 0) id = id.Parent();
  return id;
}

// The image owners of the uniform hierarchy to `level` under the root faces
// [first_face, end_face), in render order (level, then dense index).
std::vector<PatchId> UniformOwners(int level, int first_face, int end_face) {
  std::vector<PatchId> ids;
  for (int l = 0; l <= level; ++l) {
    uint64_t count = geometry::PatchCount(Generator::kSPP, l);
    for (uint64_t d = 0; d < count; ++d) {
      PatchId id = PatchId::FromDense(l, d);
      if (id.face() < first_face || id.face() >= end_face) continue;
      if (l == 0 || id.ChildSlot() != 0) ids.push_back(id);
    }
  }
  return ids;
}

// The nodes of the uniform hierarchy to o.level over its image owners (render
// order; inserted in level, dense order, so the map iterates the same way for
// the same owners).
std::unordered_map<uint64_t, Node> UniformNodes(const SppBuildOptions& o, const std::vector<SppOwnerRecord>& owners) {
  std::unordered_map<uint64_t, int> owner_of;
  for (size_t i = 0; i < owners.size(); ++i) owner_of[owners[i].id] = static_cast<int>(i);
  std::unordered_map<uint64_t, Node> nodes;
  for (int l = 0; l <= o.level; ++l) {
    uint64_t count = geometry::PatchCount(Generator::kSPP, l);
    for (uint64_t d = 0; d < count; ++d) {
      PatchId id = PatchId::FromDense(l, d);
      int image = owner_of.at(UniformOwner(id).id());
      nodes[id.id()] = MakeNode(id, image, owners[image].depth_rms, owners[image].parallax_err2);
      if (l < o.level) nodes[id.id()].split = true;
    }
  }
  return nodes;
}

// Codes every owner's chunk (parallel; each against its parent's image owner,
// parent_image[i], -1 at level 0). Near-lossless with warp: children are
// predicted from their parent as the decoder reconstructs it, so levels are
// coded in order and each coded pencil is decoded for the next level. Bounded
// depth changes the depth the warp of the children uses: it needs the decoded
// parent too. A chunk depends only on its ancestors' images.
StatusOr<std::vector<SppOwnerRecord>> EncodeOwners(const std::vector<RenderedPencil>& owners,
                                                   const std::vector<int>& parent_image, const SppBuildOptions& o) {
  const bool has_depth = model::SppPlaneHasDepth(o.plane);
  std::vector<SppOwnerRecord> rec(owners.size());
  std::vector<Status> errors(owners.size());
  const double depth_error = DepthErrorOf(o);
  const bool recon = (o.max_error > 0 || o.target_psnr > 0 || (has_depth && depth_error != 0)) && o.warp;
  std::vector<SppPencil> decoded(recon ? owners.size() : 0);
  int top_level = 0;
  for (const auto& ow : owners) top_level = std::max(top_level, ow.pencil.id.level());
  // Images other images are predicted from get the parents' colour allowance.
  std::vector<char> is_parent(owners.size(), 0);
  for (int pi : parent_image)
    if (pi >= 0) is_parent[pi] = 1;
  for (int lv = 0; lv <= top_level; ++lv) {
    if (!recon && lv > 0) break;
    ParallelFor(static_cast<int64_t>(owners.size()), o.threads, [&](int64_t i) {
      const SppPencil& p = owners[i].pencil;
      if (recon && p.id.level() != lv) return;
      const SppPencil* parent = nullptr;
      int hint = 0;  // the parent's WebP quality (rate target), from the previous level's pass
      if (p.id.level() > 0) {
        int pi = parent_image[i];
        parent = recon ? &decoded[pi] : &owners[pi].pencil;
        if (recon) hint = rec[pi].stats.webp_quality;  // only level by level is it there (and the same) for any thread count
      }
      auto c = model::EncodeSppChunk(p, parent, has_depth, o.warp, o.zstd_level, &rec[i].stats, o.quality,
                                    o.max_error, o.target_psnr, depth_error, hint, recon ? &decoded[i] : nullptr,
                                    is_parent[i] ? model::kSppParentColourBlendDb : model::kSppColourBlendDb);
      if (!c.ok()) {
        errors[i] = c.status();
        return;
      }
      rec[i].payload = std::move(c).value();
    }, 4);
    for (const Status& s : errors) LF_RETURN_IF_ERROR(s);
  }
  for (size_t i = 0; i < owners.size(); ++i) {
    rec[i].id = owners[i].pencil.id.id();
    rec[i].depth_rms = owners[i].depth_rms;
    rec[i].parallax_err2 = owners[i].parallax_err2;
  }
  return rec;
}

// Renders the given owners in parallel (index order is fixed).
std::vector<RenderedPencil> RenderOwners(const Tracer& tracer, const ScenePoints& sp, const std::vector<PatchId>& ids,
                                         const SppBuildOptions& o, Progress* prog) {
  std::vector<RenderedPencil> out(ids.size());
  ParallelFor(static_cast<int64_t>(ids.size()), o.threads, [&](int64_t i) {
    out[i] = RenderPencil(tracer, sp, ids[i], o);
    if (prog) prog->Add(1);
  }, 1);
  return out;
}

Status CheckBuildable(const Scene& scene) {
  if (scene.triangles.empty() && scene.spheres.empty())
    return Status::InvalidArgument("scene '" + scene.name + "' is empty: nothing to build an SPP model of");
  return Status::Ok();
}

// The uniform owners under [first_face, end_face), rendered and coded.
StatusOr<std::vector<SppOwnerRecord>> BuildUniformOwners(const Tracer& tracer, const SppBuildOptions& o,
                                                         int first_face, int end_face) {
  ScenePoints sp = CollectPoints(tracer.scene());
  std::vector<PatchId> ids = UniformOwners(o.level, first_face, end_face);
  std::vector<RenderedPencil> owners;
  {
    Progress prog("spp", ids.size(), "images", !o.progress);
    owners = RenderOwners(tracer, sp, ids, o, &prog);
    prog.Finish();
  }
  std::unordered_map<uint64_t, int> owner_of;
  for (size_t i = 0; i < ids.size(); ++i) owner_of[ids[i].id()] = static_cast<int>(i);
  std::vector<int> parent_image(ids.size(), -1);
  for (size_t i = 0; i < ids.size(); ++i)
    if (ids[i].level() > 0) parent_image[i] = owner_of.at(UniformOwner(ids[i].Parent()).id());
  return EncodeOwners(owners, parent_image, o);
}

// Adds one chunk's statistics to the build's total (depth_max_error and
// webp_quality are not sums: left alone).
void AddStats(const model::SppChunkStats& s, model::SppChunkStats* total) {
  total->raw += s.raw;
  total->stencil += s.stencil;
  total->depth += s.depth;
  total->image_predictive += s.image_predictive;
  total->image_residual += s.image_residual;
  total->image_chosen += s.image_chosen;
  total->image_lossy += s.image_lossy;
  total->image_av1 += s.image_av1;
  total->residual_layers += s.residual_layers;
  for (size_t c = 0; c < s.coding_layers.size(); ++c) total->coding_layers[c] += s.coding_layers[c];
  for (size_t c = 0; c < s.depth_coding_bytes.size(); ++c) {
    total->depth_coding_bytes[c] += s.depth_coding_bytes[c];
    total->depth_coding_layers[c] += s.depth_coding_layers[c];
  }
  for (size_t c = 0; c < s.depth_error_layers.size(); ++c) total->depth_error_layers[c] += s.depth_error_layers[c];
  total->chunk += s.chunk;
}

// Writes the owners' chunks in transmission order (level, then dense index)
// and sums their statistics.
StatusOr<model::SppChunkStats> WriteChunks(const std::vector<SppOwnerRecord>& owners, codec::ModelWriter* writer) {
  std::vector<int> order(owners.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    PatchId x(owners[a].id), y(owners[b].id);
    if (x.level() != y.level()) return x.level() < y.level();
    return x.Dense() < y.Dense();
  });
  model::SppChunkStats total;
  for (int i : order) {
    PatchId pid(owners[i].id);
    LF_RETURN_IF_ERROR(writer->AddChunk(static_cast<uint32_t>(pid.level()), pid.id(), owners[i].payload, 3));
    AddStats(owners[i].stats, &total);
  }
  return total;
}

// The hierarchy's statistics per level: nodes, leaves, longitudinal errors.
struct LevelStats {
  int max_level = 0;
  std::vector<uint64_t> nodes, leaves;
  std::vector<double> err_sum, err_max, rms_sum;
  uint64_t leaf_total = 0;
  double err_total = 0, err_worst = 0, depth_max_error = 0;
};
LevelStats LevelStatsOf(const std::vector<SppOwnerRecord>& owners, const std::unordered_map<uint64_t, Node>& nodes) {
  LevelStats ls;
  for (const auto& [id, nd] : nodes) ls.max_level = std::max(ls.max_level, PatchId(id).level());
  const size_t levels = static_cast<size_t>(ls.max_level) + 1;
  ls.nodes.assign(levels, 0);
  ls.leaves.assign(levels, 0);
  ls.err_sum.assign(levels, 0);
  ls.err_max.assign(levels, 0);
  ls.rms_sum.assign(levels, 0);
  for (const auto& [idv, nd] : nodes) {
    int l = PatchId(idv).level();
    ++ls.nodes[l];
    if (nd.split) continue;
    ++ls.leaves[l];
    ++ls.leaf_total;
    ls.err_sum[l] += nd.error;
    ls.err_max[l] = std::max(ls.err_max[l], nd.error);
    ls.rms_sum[l] += owners[nd.image].depth_rms;
    ls.err_total += nd.error;
    ls.err_worst = std::max(ls.err_worst, nd.error);
  }
  for (const auto& ow : owners) ls.depth_max_error = std::max(ls.depth_max_error, ow.stats.depth_max_error);
  return ls;
}

// The model's SppParams (the renderer's and client's settings).
model::SppParams MakeParams(const SppBuildOptions& o, const SppSceneInfo& info, const LevelStats& ls,
                            const std::vector<double>& starts, const std::vector<double>& bounds_deg,
                            uint64_t budget, size_t images) {
  model::SppParams params;
  params.set_format_version(model::kSppChunkVersion);
  params.set_resolution(static_cast<uint32_t>(o.resolution));
  params.set_plane(static_cast<model::SppPlaneMode>(static_cast<int>(o.plane)));
  params.set_layers(static_cast<uint32_t>(starts.size()));
  for (double z : starts) params.add_layer_z(z);
  params.set_adaptive(o.adaptive);
  params.set_max_pencils(static_cast<uint32_t>(o.adaptive ? budget : 0));
  params.set_tolerance(o.tolerance);
  params.set_max_level(static_cast<uint32_t>(ls.max_level));
  for (int l = 0; l <= ls.max_level; ++l) {
    params.add_angular_bound_deg(bounds_deg[l]);
    auto* le = params.add_level_errors();
    le->set_level(static_cast<uint32_t>(l));
    le->set_pencils(ls.leaves[l]);
    le->set_angular_bound_deg(bounds_deg[l]);
    if (ls.leaves[l]) {
      le->set_longitudinal_mean(ls.err_sum[l] / ls.leaves[l]);
      le->set_longitudinal_max(ls.err_max[l]);
      le->set_depth_rms_mean(ls.rms_sum[l] / ls.leaves[l]);
    }
  }
  params.set_depth_max_error(ls.depth_max_error);
  glm::vec3 bg = info.background;
  params.set_background_r(bg.r);
  params.set_background_g(bg.g);
  params.set_background_b(bg.b);
  params.set_warp_residual(o.warp && o.quality == 0);
  params.set_quality(static_cast<uint32_t>(o.quality));
  params.set_max_error(static_cast<uint32_t>(o.max_error));
  params.set_target_psnr(o.target_psnr);
  params.set_depth_error_texels(DepthErrorOf(o));
  params.set_leaf_pencils(ls.leaf_total);
  params.set_images(images);
  return params;
}

// The build JSON (the header's build_json; the file's own sizes are added later).
nlohmann::json MakeReport(const SppBuildOptions& o, const std::vector<SppOwnerRecord>& owners, const LevelStats& ls,
                          const model::SppChunkStats& total, uint64_t chunks_stored, size_t layers,
                          const std::vector<double>& bounds_deg, uint64_t budget) {
  // Predictive-only bytes of the pencils that had a parent (the warp's baseline).
  uint64_t child_predictive = 0, child_chosen = 0;
  for (const auto& ow : owners)
    if (PatchId(ow.id).level() > 0) {
      child_predictive += ow.stats.image_predictive;
      child_chosen += ow.stats.image_chosen;
    }
  const auto& dcb = total.depth_coding_bytes;
  const auto& dcl = total.depth_coding_layers;
  nlohmann::json bytes = {
      {"raw", total.raw},
      {"stencil", total.stencil},
      {"depth", total.depth},
      {"image_predictive", total.image_predictive},
      {"image_warp_residual_tried", total.image_residual},
      {"image_stored", total.image_chosen},
      {"image_lossy", total.image_lossy},
      {"image_av1", total.image_av1},
      {"chunks_payload", total.chunk},
      {"chunks_stored", chunks_stored},
      {"warp", {{"child_images_predictive_only", child_predictive},
                {"child_images_with_warp", child_chosen},
                {"saved", static_cast<int64_t>(child_predictive) - static_cast<int64_t>(child_chosen)},
                {"saved_fraction", child_predictive ? 1.0 - double(child_chosen) / child_predictive : 0.0},
                {"residual_layers", total.residual_layers}}},
      {"layers_per_image_coding", total.coding_layers},
      {"depth_per_coding",
       {{"lossless16", dcb[0]}, {"bounded", dcb[1]}, {"bounded_range", dcb[2]}, {"bounded_warp", dcb[3]}}},
      {"layers_per_depth_coding",
       {{"lossless16", dcl[0]}, {"bounded", dcl[1]}, {"bounded_range", dcl[2]}, {"bounded_warp", dcl[3]}}}};
  nlohmann::json report = {
      {"kind", "spp"},
      {"scene", o.scene},
      {"plane", model::SppPlaneName(o.plane)},
      {"layers", layers},
      {"resolution", o.resolution},
      {"quality", o.quality},
      {"max_error", o.max_error},
      {"target_psnr", o.target_psnr},
      {"depth_error_texels", DepthErrorOf(o)},
      {"layers_per_depth_error", {{"ladder_texels", model::kSppDepthLadder}, {"layers", total.depth_error_layers}}},
      {"adaptive", o.adaptive},
      {"level", o.level},
      {"max_level", ls.max_level},
      {"pencils_per_level", ls.nodes},
      {"leaf_pencils_per_level", ls.leaves},
      {"leaf_pencils", ls.leaf_total},
      {"images", owners.size()},
      {"angular_bound_deg", bounds_deg},
      {"longitudinal_error", {{"mean", ls.leaf_total ? ls.err_total / ls.leaf_total : 0.0}, {"max", ls.err_worst}}},
      {"depth_max_error", ls.depth_max_error},
      {"bytes", std::move(bytes)}};
  // Only when anti-aliased: a K = 1 build's header (and file) stays byte for byte what it was.
  if (o.texel_samples != 1) report["texel_samples"] = o.texel_samples;
  if (o.adaptive) {
    report["max_pencils"] = budget;
    report["tolerance"] = o.tolerance;
  }
  return report;
}

// The model file of coded owners (render order) and their hierarchy.
StatusOr<SppBuildResult> Assemble(const SppBuildOptions& o, const SppSceneInfo& info,
                                  const std::vector<SppOwnerRecord>& owners,
                                  const std::unordered_map<uint64_t, Node>& nodes) {
  const uint64_t budget = o.max_pencils ? o.max_pencils : geometry::PatchCount(Generator::kSPP, o.level);
  codec::ModelWriter writer(codec::ModelKind::kSpherePlane);
  LF_ASSIGN_OR_RETURN(model::SppChunkStats total, WriteChunks(owners, &writer));
  const LevelStats ls = LevelStatsOf(owners, nodes);
  const std::vector<double> starts = LayerStarts(o.plane, o.layers);
  std::vector<double> bounds_deg;
  for (int l = 0; l <= ls.max_level; ++l) bounds_deg.push_back(model::SppAngularBoundDeg(l));
  const model::SppParams params = MakeParams(o, info, ls, starts, bounds_deg, budget, owners.size());
  nlohmann::json report =
      MakeReport(o, owners, ls, total, writer.stored_bytes(), starts.size(), bounds_deg, budget);

  model::ModelHeader header;
  header.set_kind(model::MODEL_KIND_SPHERE_PLANE);
  header.set_name(o.name);
  header.set_scene(o.scene);
  SetModelTransform(info.transform, &header);
  header.set_max_level(static_cast<uint32_t>(ls.max_level));
  for (uint64_t c : ls.nodes) header.add_nodes_per_level(c);
  header.set_build_json(report.dump());
  header.set_params(params.SerializeAsString());
  std::string hb = header.SerializeAsString();
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> file,
                      writer.FinishToBytes(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(hb.data()), hb.size())));
  report["bytes"]["file"] = file.size();
  report["bytes"]["header"] = hb.size();
  report["compression_ratio"] = file.empty() ? 0.0 : double(total.raw) / file.size();
  SppBuildResult res;
  res.file = std::move(file);
  res.report = std::move(report);
  return res;
}

}  // namespace

StatusOr<SppBuildResult> BuildSpp(const Tracer& tracer, const SppBuildOptions& o) {
  LF_RETURN_IF_ERROR(ValidateSppOptions(o));
  const Scene& scene = tracer.scene();
  LF_RETURN_IF_ERROR(CheckBuildable(scene));
  const SppSceneInfo info{scene.transform, tracer.background()};
  if (!o.adaptive) {
    LF_ASSIGN_OR_RETURN(std::vector<SppOwnerRecord> rec, BuildUniformOwners(tracer, o, 0, kSppRootFaces));
    return Assemble(o, info, rec, UniformNodes(o, rec));
  }
  ScenePoints sp = CollectPoints(scene);
  std::vector<RenderedPencil> owners;          // image-owning pencils, render order
  std::unordered_map<uint64_t, Node> nodes;    // every node of the hierarchy
  std::unordered_map<uint64_t, int> owner_of;  // pencil id -> owners index
  auto render_batch = [&](const std::vector<PatchId>& ids, Progress* prog) {
    size_t base = owners.size();
    std::vector<RenderedPencil> batch = RenderOwners(tracer, sp, ids, o, prog);
    for (auto& b : batch) owners.push_back(std::move(b));
    for (size_t i = 0; i < ids.size(); ++i) owner_of[ids[i].id()] = static_cast<int>(base + i);
  };
  auto make_node = [&](PatchId id, int image) {
    nodes[id.id()] = MakeNode(id, image, owners[image].depth_rms, owners[image].parallax_err2);
  };
  uint64_t budget = o.max_pencils ? o.max_pencils : geometry::PatchCount(Generator::kSPP, o.level);
  {
    Progress prog("spp adaptive", budget, "pencils", !o.progress);
    std::vector<PatchId> roots;
    for (int f = 0; f < 20; ++f) roots.push_back(PatchId::FromFace(f));
    render_batch(roots, &prog);
    // Leaves ordered by error (largest first), ties by id.
    auto cmp = [](const std::pair<double, uint64_t>& a, const std::pair<double, uint64_t>& b) {
      return a.first > b.first || (a.first == b.first && a.second < b.second);
    };
    std::set<std::pair<double, uint64_t>, decltype(cmp)> leaves(cmp);
    for (PatchId r : roots) {
      make_node(r, owner_of.at(r.id()));
      leaves.insert({nodes[r.id()].priority, r.id()});
    }
    uint64_t leaf_count = 20;
    for (;;) {
      uint64_t room = budget > leaf_count ? (budget - leaf_count) / 3 : 0;
      size_t batch = static_cast<size_t>(std::min<uint64_t>(64, room));
      std::vector<PatchId> split;
      for (auto it = leaves.begin(); it != leaves.end() && split.size() < batch; ++it) {
        PatchId id(it->second);
        if (!(nodes[id.id()].error > o.tolerance)) continue;  // already good enough: not split
        if (id.level() >= o.level) continue;
        split.push_back(id);
      }
      if (split.empty()) break;
      std::sort(split.begin(), split.end());
      std::vector<PatchId> children;
      for (PatchId id : split)
        for (int s = 1; s < 4; ++s) children.push_back(id.Child(s));
      render_batch(children, &prog);
      for (PatchId id : split) {
        Node& nd = nodes[id.id()];
        leaves.erase({nd.priority, id.id()});
        nd.split = true;
        make_node(id.Child(0), nd.image);
        for (int s = 1; s < 4; ++s) make_node(id.Child(s), owner_of.at(id.Child(s).id()));
        for (int s = 0; s < 4; ++s) leaves.insert({nodes[id.Child(s).id()].priority, id.Child(s).id()});
      }
      leaf_count += 3 * split.size();
    }
    prog.Finish();
  }
  std::vector<int> parent_image(owners.size(), -1);
  for (size_t i = 0; i < owners.size(); ++i)
    if (owners[i].pencil.id.level() > 0) parent_image[i] = nodes.at(owners[i].pencil.id.Parent().id()).image;
  LF_ASSIGN_OR_RETURN(std::vector<SppOwnerRecord> rec, EncodeOwners(owners, parent_image, o));
  return Assemble(o, info, rec, nodes);
}

StatusOr<std::vector<SppOwnerRecord>> BuildSppShard(const Tracer& tracer, const SppBuildOptions& o, int first_face,
                                                    int end_face) {
  LF_RETURN_IF_ERROR(ValidateSppOptions(o));
  if (o.adaptive)
    return Status::InvalidArgument("--shard needs a uniform build: --adaptive chooses its splits over all pencils at once");
  if (first_face < 0 || end_face > kSppRootFaces || first_face > end_face)
    return Status::InvalidArgument("root faces [" + std::to_string(first_face) + ", " + std::to_string(end_face) +
                                   ") are outside 0.." + std::to_string(kSppRootFaces));
  LF_RETURN_IF_ERROR(CheckBuildable(tracer.scene()));
  return BuildUniformOwners(tracer, o, first_face, end_face);
}

StatusOr<SppBuildResult> MergeSppShards(const SppBuildOptions& o, const SppSceneInfo& info,
                                        std::vector<SppOwnerRecord> records) {
  LF_RETURN_IF_ERROR(ValidateSppOptions(o));
  if (o.adaptive) return Status::InvalidArgument("SPP shards are uniform builds (no --adaptive)");
  std::vector<PatchId> want = UniformOwners(o.level, 0, kSppRootFaces);
  std::unordered_map<uint64_t, size_t> at;
  for (size_t i = 0; i < records.size(); ++i) {
    PatchId id(records[i].id);
    if (!id.IsValid(kSppRootFaces) || UniformOwner(id) != id || id.level() > o.level)
      return Status::InvalidArgument("pencil id " + std::to_string(records[i].id) +
                                     " is not an image of a uniform level-" + std::to_string(o.level) + " hierarchy");
    if (!at.emplace(records[i].id, i).second)
      return Status::InvalidArgument("pencil " + std::to_string(records[i].id) + " (level " +
                                     std::to_string(id.level()) + ") is in more than one part");
  }
  std::vector<SppOwnerRecord> ordered;
  ordered.reserve(want.size());
  for (PatchId id : want) {
    auto it = at.find(id.id());
    if (it == at.end())
      return Status::InvalidArgument("pencil " + std::to_string(id.id()) + " (level " + std::to_string(id.level()) +
                                     ", root face " + std::to_string(id.face()) + ") is in no part");
    ordered.push_back(std::move(records[it->second]));
  }
  return Assemble(o, info, ordered, UniformNodes(o, ordered));
}

}  // namespace lf
