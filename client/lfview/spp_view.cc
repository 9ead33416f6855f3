// SPP in the viewer.
//
// GPU path (all three kernels, with and without depth correction): every
// pencil image is uploaded once, when its chunk arrives, into an atlas (a 2D
// texture array of sRGB8+alpha layers, alpha = stencil, uncovered texels
// rgb = 0 so bilinear rgb is premultiplied; every image keeps a one-texel
// transparent border so bilinear sampling reads the background outside it
// exactly as the CPU renderer's Sample() does). Models with depth also get a
// depth atlas beside it (an R16 texture array with the same layout: 0 =
// uncovered, 1..65535 = the layer's depth range [zmin, zmax]). A buffer
// texture holds one record per pencil layer (proxy plane, axes, texel, atlas
// place, depth range). A frame's pencil triangles come from the SPP helper's
// triangle setup (CollectSppTriangles) and are drawn in one call as
// perspective-correct triangles (clip w = the proxy point's camera depth).
// The fragment shader runs the CPU renderer's kernels
// (common/render/render_spp.cc, Shade<K>):
//   constant      the pencil's image at the interpolated texel;
//   linear-small  gnomonic barycentrics beta_k = w . (c_{k+1} x c_{k+2}),
//                 a = clamp(0.5 (1 - 3 beta_min / sum), 0, 0.5), colour
//                 (1 - a) p + a n_k (n_k sampled where the pixel's line meets
//                 its proxy plane);
//   linear-large  weights (1 - |w - d_q|^2 / r2)^2 over the pencil and those
//                 sharing a corner, normalised (triangles cut along a 16 px
//                 grid, each piece listing only the neighbours that can weigh
//                 in it: see EmitLarge);
// with the per-node neighbour tables of BuildSppNeighbours (the CPU
// renderer's own code) in a second buffer texture, rebuilt per frame. GPU and
// CPU frames agree to ~67 dB (float vs double, the GL's filter weights).
//
// Depth correction on the GPU (per pixel, where the CPU renderer marches
// triangle corners and subdivides): the fragment shader marches the pixel's
// own eye ray through its pencil's depth map with the CPU renderer's March()
// (one texel per step between the layer's zmax and zmin planes, the bilinear
// heightfield over covered texels ending on the stencil's 0.5 contour, wall
// crossings skipped, secant refinement; each step's 2x2 depth texels come
// from one textureGather where GLSL 4.00 compiles, else four texelFetch). The pencil is sampled at the hit;
// the linear kernels sample each neighbour at the same surface point and drop
// a neighbour whose own nearest-texel depth says the point is hidden (the
// CPU's test, tolerance 2 x depth_tolerance texels). Silhouettes: the CPU
// renderer blends the pencil's colour over the background by the corner
// hits interpolated over sub-pixel triangles (a ramp about a pixel wide); the
// shader marches four more rays at the pixel's 2x2 sub-sample positions when
// the pixel may be on a silhouette and blends by the share that hit (a
// one-pixel box). GPU and CPU depth-corrected frames: see docs/gpu.md.
//
// Fallback: the CPU renderer's image (all cores), uploaded as a texture, when
// the records exceed the GL's buffer-texture size.
//
// Detail knob: depth q = L + f: pencils to level L everywhere, and the share f
// of the level-L pencils nearest the view direction refined to level L + 1.
// Cost model (the paper's): pencils in view ~ nodes(level) x frustum solid
// angle / 4 pi, times the polygons per pencil of the kernel.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <unordered_set>

#include "client/lfview/decode_worker.h"
#include "client/lfview/model_view.h"
#include "common/model/spp_model.h"
#include "common/geometry/sphere.h"
#include "common/render/frame_cost.h"
#include "common/render/render_spp.h"

namespace lf::view {
namespace {

// Records (RGBA32F buffer textures; floats hold integers exactly below 2^24).
// Pencil layer (kPencilTexels texels):
//   0: proxy plane n.xyz, c0 (X . n = c0)
//   1: axis_s / texel, s0 / texel      (texel coordinate u = X . t1.xyz - t1.w)
//   2: axis_t / texel, t0 / texel
//   3: image origin in the atlas: page * page_size + x, y; width, height
//   4: direction d.xyz (grazing-ray fallback plane, linear-large weights)
//   5: zmin, zmax (depth range of covered texels; zmax < zmin: no depth),
//      texel, (zmax - zmin) / 65534 (one R16 step of the depth atlas)
// Node drawn, linear-small (3 texels): c_{k+1} x c_{k+2}, record of the
//   neighbour across edge k (-1: none, or the node's own pencil).
// Piece drawn, linear-large (variable length, the vertex carries its texel
//   offset): own direction d_p, r2; then per neighbour that can weigh in the
//   piece its direction d_q and record; a record of -1 ends the list.
constexpr int kPencilTexels = 6;
constexpr int kSmallNodeTexels = 3;

// Vertex: clip position, the own pencil's texel coordinates, (record, node
// record: linear-small its index, linear-large its texel offset).
constexpr const char* kSppVs = R"(
layout(location = 0) in vec4 clip;
layout(location = 1) in vec2 uv;     // texel coordinates in the pencil's image
layout(location = 2) in vec2 ids;    // pencil-layer record, node record
uniform samplerBuffer pencils;
out vec2 v_uv;
flat out vec4 v_rect;   // image origin in the atlas (page * size + x, y), width, height
flat out int v_node;
flat out int v_rec;
void main() {
  v_rect = texelFetch(pencils, int(ids.x) * PENCIL_TEXELS + 3);
  v_node = int(ids.y);
  v_rec = int(ids.x);
  v_uv = uv;
  gl_Position = clip;
})";

// KERNEL: 0 constant, 1 linear-small, 2 linear-large; DC: 1 = depth
// correction (prepended #defines).
constexpr const char* kSppFs = R"(
in vec2 v_uv;
flat in vec4 v_rect;
flat in int v_node;
flat in int v_rec;
out vec4 color;
uniform sampler2DArray atlas;
uniform samplerBuffer pencils;
uniform samplerBuffer nodes;
uniform float page_size;
uniform vec3 background;
uniform vec3 eye;
uniform vec3 cam_fwd, cam_right, cam_up;   // right, up scaled by tan(half fov)
uniform vec2 viewport;

// Bilinear at continuous texel coordinates (centres at i + 0.5); outside the
// image and uncovered texels are the background (premultiplied atlas with a
// transparent one-texel border), as the CPU renderer's Sample().
vec3 SampleImage(vec2 uv, vec4 rect) {
  vec2 f = uv - 0.5;
  if (!(f.x > -1.0 && f.y > -1.0 && f.x < rect.z && f.y < rect.w)) return background;
  float page = floor(rect.x / page_size);
  vec2 origin = vec2(rect.x - page * page_size, rect.y);
  vec4 c = texture(atlas, vec3((origin + uv) / page_size, page));
  return c.rgb + (1.0 - c.a) * background;
}

// The eye ray (not normalised) through pixel position (px, py), y down.
vec3 RayAt(float px, float py) {
  return cam_fwd + (2.0 * px / viewport.x - 1.0) * cam_right + (1.0 - 2.0 * py / viewport.y) * cam_up;
}

#if DC == 0
// Pencil layer `rec` sampled where the line E + lambda r meets its proxy
// plane (the plane X . d = 0 for grazing rays): ProxyPoint, TexCoord, Sample.
vec3 SampleRecord(int rec, vec3 r) {
  int b = rec * PENCIL_TEXELS;
  vec4 nc = texelFetch(pencils, b);
  vec3 x = eye;
  float den = dot(r, nc.xyz);
  if (abs(den) > 1e-6) {
    x = eye + ((nc.w - dot(eye, nc.xyz)) / den) * r;
  } else {
    vec3 d = texelFetch(pencils, b + 4).xyz;
    float dz = dot(r, d);
    if (abs(dz) > 1e-12) x = eye + (-dot(eye, d) / dz) * r;
  }
  vec4 as = texelFetch(pencils, b + 1);
  vec4 bt = texelFetch(pencils, b + 2);
  return SampleImage(vec2(dot(x, as.xyz) - as.w, dot(x, bt.xyz) - bt.w), texelFetch(pencils, b + 3));
}
#else
uniform sampler2DArray depths;   // R16: 0 uncovered, k >= 1: zmin + (k - 1) * step
uniform float depth_tolerance;   // texels (SppRenderOptions::depth_tolerance)
const float kNone = -1.0e30;     // "no surface" (the CPU renderer's -inf)

struct Pencil {
  vec4 as, bt;   // axis / texel, origin / texel
  vec4 rect;     // atlas place, width, height
  vec3 d;
  vec4 zr;       // zmin, zmax, texel, R16 step
  ivec3 base;    // texel (0, 0) of the image in the depth atlas
};

Pencil LoadPencil(int rec) {
  int b = rec * PENCIL_TEXELS;
  Pencil P;
  P.as = texelFetch(pencils, b + 1);
  P.bt = texelFetch(pencils, b + 2);
  P.rect = texelFetch(pencils, b + 3);
  P.d = texelFetch(pencils, b + 4).xyz;
  P.zr = texelFetch(pencils, b + 5);
  float page = floor(P.rect.x / page_size);
  P.base = ivec3(int(P.rect.x - page * page_size), int(P.rect.y), int(page));
  return P;
}

vec2 TexCoord(Pencil P, vec3 x) { return vec2(dot(x, P.as.xyz) - P.as.w, dot(x, P.bt.xyz) - P.bt.w); }

// An R16 value (normalised) as depth; kNone where uncovered.
float DecodeDepth(Pencil P, float v) {
  float k = floor(v * 65535.0 + 0.5);
  return k > 0.5 ? P.zr.x + (k - 1.0) * P.zr.w : kNone;
}

// Depth of texel (i, j) (-1 and width / height are the transparent border).
float DepthTexel(Pencil P, int i, int j) { return DecodeDepth(P, texelFetch(depths, P.base + ivec3(i, j, 0), 0).r); }

// The CPU renderer's DepthSmooth at texel coordinates (u, v): bilinear over
// the covered texels of the 2x2 neighbourhood, kNone below half coverage;
// *cov the bilinear coverage.
float DepthSmooth(Pencil P, float u, float v, out float cov) {
  cov = 0.0;
  float fi = u - 0.5, fj = v - 0.5;
  if (!(fi > -1.0 && fj > -1.0 && fi < P.rect.z && fj < P.rect.w)) return kNone;
  float i0 = floor(fi), j0 = floor(fj);
  float ai = fi - i0, aj = fj - j0;
#if GATHER
  // One gather at the 2x2 block's centre (exactly between the texel centres,
  // so the GL picks the same four texels): w (i0, j0), z (i0 + 1, j0),
  // x (i0, j0 + 1), y (i0 + 1, j0 + 1).
  vec4 g = textureGather(depths, vec3((vec2(P.base.xy) + vec2(i0, j0) + 1.0) / page_size, float(P.base.z)));
  float d0 = DecodeDepth(P, g.w), d1 = DecodeDepth(P, g.z), d2 = DecodeDepth(P, g.x), d3 = DecodeDepth(P, g.y);
#else
  int i = int(i0), j = int(j0);
  float d0 = DepthTexel(P, i, j), d1 = DepthTexel(P, i + 1, j);
  float d2 = DepthTexel(P, i, j + 1), d3 = DepthTexel(P, i + 1, j + 1);
#endif
  float w0 = (1.0 - ai) * (1.0 - aj), w1 = ai * (1.0 - aj), w2 = (1.0 - ai) * aj, w3 = ai * aj;
  float acc = 0.0;
  if (d0 > -1e29) { cov += w0; acc += w0 * d0; }
  if (d1 > -1e29) { cov += w1; acc += w1 * d1; }
  if (d2 > -1e29) { cov += w2; acc += w2 * d2; }
  if (d3 > -1e29) { cov += w3; acc += w3 * d3; }
  return cov >= 0.5 ? acc / cov : kNone;
}

// The CPU renderer's March(): the eye ray E + lambda r (r unit) through the
// pencil's heightfield; true and the surface point x on a hit. *near: the
// largest bilinear coverage the ray passed over (> 0: within a texel of the
// covered texels).
bool March(Pencil P, vec3 r, out vec3 x, out float near) {
  x = eye;
  near = 0.0;
  float cov;
  float rz = dot(r, P.d);
  if (!(rz < -1e-9) || !(P.zr.y >= P.zr.x)) return false;
  float ze = dot(eye, P.d);
  float ue = dot(eye, P.as.xyz) - P.as.w, ve = dot(eye, P.bt.xyz) - P.bt.w;
  float ru = dot(r, P.as.xyz), rv = dot(r, P.bt.xyz);
  float lt = max(0.0, (P.zr.y - ze) / rz), lb = (P.zr.x - ze) / rz;
  if (!(lb >= lt)) return false;
  float lateral = length(vec2(ru, rv));   // texels per unit lambda
  int n = int(clamp(ceil((lb - lt) * lateral) + 1.0, 1.0, 512.0));
  float dl = (lb - lt) / float(n);
  float wall = 4.0 * P.zr.z + abs(rz * dl);
  float prev_l = lt;
  float prev_d = DepthSmooth(P, ue + lt * ru, ve + lt * rv, cov);
  near = cov;
  float prev_f = ze + lt * rz - prev_d;
  bool armed = true;
  for (int k = 1; k <= n + 1; ++k) {
    float lam = k <= n ? lt + float(k) * dl : lb;
    float d = DepthSmooth(P, ue + lam * ru, ve + lam * rv, cov);
    near = max(near, cov);
    float f = ze + lam * rz - d;
    if (f <= 0.0 && armed) {
      bool is_wall = prev_d > -1e29 ? abs(d - prev_d) > wall : f < -wall;
      if (!is_wall) {
        float hit_l = lam;
        if (prev_f < 1e29 && prev_f > 0.0) hit_l = prev_l + (lam - prev_l) * prev_f / (prev_f - f);
        x = eye + hit_l * r;
        return true;
      }
      armed = false;
    } else if (f > 0.0) {
      armed = true;
    }
    prev_f = f;
    prev_d = d;
    prev_l = lam;
  }
  return false;
}

// Pencil layer `rec` sampled at the surface point x; *weight = 0 when its own
// depth map (nearest texel) says x is hidden from it (Shade's sample_q).
vec3 SampleRecordAt(int rec, vec3 x, inout float weight) {
  Pencil Q = LoadPencil(rec);
  vec2 uv = TexCoord(Q, x);
  if (Q.zr.y >= Q.zr.x) {
    float i = floor(uv.x), j = floor(uv.y);
    float zs = kNone;
    if (i >= 0.0 && j >= 0.0 && i < Q.rect.z && j < Q.rect.w) zs = DepthTexel(Q, int(i), int(j));
    if (!(abs(zs - dot(x, Q.d)) <= depth_tolerance * Q.zr.z * 2.0)) {
      weight = 0.0;
      return vec3(0.0);
    }
  }
  return SampleImage(uv, Q.rect);
}
#endif

void main() {
  float px = gl_FragCoord.x, py = viewport.y - gl_FragCoord.y;
  vec3 r = normalize(RayAt(px, py));
  vec3 w = -r;
#if DC == 0
  vec3 cp = SampleImage(v_uv, v_rect);
#else
  Pencil P = LoadPencil(v_rec);
  vec3 x;
  float near;
  bool hit = March(P, r, x, near);
  // Silhouettes: a pixel whose 2x2 quad disagrees on the centre hit, or whose
  // hit lies near the edge of the covered texels (within the pixel's
  // footprint in texels, from the proxy coordinates' derivatives, plus one),
  // or whose miss passed within a texel of them, is resolved with four
  // sub-sample rays.
  float cover = hit ? 1.0 : 0.0;
  float foot = length(fwidth(v_uv));
  bool edge = fwidth(cover) > 0.0 || (!hit && near > 0.0);
  if (!edge && hit) {
    vec2 uvh = TexCoord(P, x);
    float reach = foot + 1.0;
    int i0 = int(floor(uvh.x - reach)), i1 = int(floor(uvh.x + reach));
    int j0 = int(floor(uvh.y - reach)), j1 = int(floor(uvh.y + reach));
    if (i1 - i0 > 6 || j1 - j0 > 6) {
      edge = true;
    } else {
      for (int j = j0; j <= j1 && !edge; ++j)
        for (int i = i0; i <= i1; ++i)
          if (!(i >= 0 && j >= 0 && float(i) < P.rect.z && float(j) < P.rect.w && DepthTexel(P, i, j) > -1e29)) edge = true;
    }
  }
  if (edge) {
    int hits = 0;
    for (int s = 0; s < 4; ++s) {
      vec2 o = vec2((s & 1) == 0 ? -0.25 : 0.25, (s & 2) == 0 ? -0.25 : 0.25);
      vec3 xs;
      float ns;
      if (March(P, normalize(RayAt(px + o.x, py + o.y)), xs, ns)) {
        ++hits;
        if (!hit) { x = xs; hit = true; }
      }
    }
    cover = float(hits) * 0.25;
  }
  if (!(cover > 0.0)) {
    color = vec4(background, 1.0);
    return;
  }
  vec3 cp = SampleImage(TexCoord(P, x), v_rect);
#endif
#if KERNEL == 0
  vec3 col = cp;
#elif KERNEL == 1
  vec3 col = cp;
  int nb = v_node * 3;
  vec4 e0 = texelFetch(nodes, nb), e1 = texelFetch(nodes, nb + 1), e2 = texelFetch(nodes, nb + 2);
  float beta0 = dot(w, e0.xyz), beta1 = dot(w, e1.xyz), beta2 = dot(w, e2.xyz);
  float sum = beta0 + beta1 + beta2;
  float bmin = beta0, q = e0.w;
  if (beta1 < bmin) { bmin = beta1; q = e1.w; }
  if (beta2 < bmin) { bmin = beta2; q = e2.w; }
  float a = abs(sum) > 0.0 ? clamp(0.5 * (1.0 - 3.0 * bmin / sum), 0.0, 0.5) : 0.0;
  if (q >= 0.0 && a > 0.0) {
#if DC == 0
    col = (1.0 - a) * cp + a * SampleRecord(int(q), r);
#else
    float wq = 1.0;
    vec3 cq = SampleRecordAt(int(q), x, wq);
    if (wq > 0.0) col = (1.0 - a) * cp + a * cq;
#endif
  }
#else
  int nb = v_node;                     // texel offset of the piece's list
  vec4 head = texelFetch(nodes, nb);   // d_p, r2
  float inv_r2 = 1.0 / head.w;
  float wpd = 1.0 - dot(w - head.xyz, w - head.xyz) * inv_r2;
  float wp = wpd > 0.0 ? wpd * wpd : 1e-6;
  vec3 acc = wp * cp;
  float wsum = wp;
  for (int i = 1; i <= MAX_NEIGHBOURS; ++i) {
    vec4 e = texelFetch(nodes, nb + i);   // d_q, record
    if (e.w < 0.0) break;
    float u = 1.0 - dot(w - e.xyz, w - e.xyz) * inv_r2;
    if (u <= 0.0) continue;
    float wq = u * u;
#if DC == 0
    acc += wq * SampleRecord(int(e.w), r);
#else
    vec3 cq = SampleRecordAt(int(e.w), x, wq);
    acc += wq * cq;
#endif
    wsum += wq;
  }
  vec3 col = acc / wsum;
#endif
#if DC == 0
  color = vec4(col, 1.0);
#else
  color = vec4(cover * col + (1.0 - cover) * background, 1.0);
#endif
})";

// Shelf packer over the square layers of a 2D texture array; the array grows
// by doubling its layer count (the caller re-uploads what was placed).
struct Atlas {
  int page_size = 2048;
  int pages = 0;                 // layers in use
  int capacity = 0;              // layers allocated
  GLuint tex = 0;
  GLuint depth_tex = 0;          // R16 array of the same layout (models with depth)
  bool with_depth = false;
  int shelf_y = 0, shelf_h = 0, x = 0;

  ~Atlas() {
    if (tex) glDeleteTextures(1, &tex);
    if (depth_tex) glDeleteTextures(1, &depth_tex);
  }
  // Places a w x h rectangle; returns the layer and the corner.
  int Place(int w, int h, int* ox, int* oy) {
    if (w > page_size || h > page_size) return -1;
    if (pages > 0) {
      if (x + w > page_size) { shelf_y += shelf_h; shelf_h = 0; x = 0; }
      if (shelf_y + h <= page_size) {
        *ox = x; *oy = shelf_y;
        x += w;
        shelf_h = std::max(shelf_h, h);
        return pages - 1;
      }
    }
    ++pages;
    shelf_y = 0; shelf_h = h; x = w;
    *ox = 0; *oy = 0;
    return pages - 1;
  }
  // (Re)allocates the array with at least `layers` layers; true when the
  // contents were lost (a new texture).
  bool Reserve(int layers) {
    if (tex && layers <= capacity) return false;
    int cap = std::max(layers, std::max(2, 2 * capacity));
    if (tex) glDeleteTextures(1, &tex);
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_2D_ARRAY, tex);
    glTexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_SRGB8_ALPHA8, page_size, page_size, cap, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
    glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    if (with_depth) {
      if (depth_tex) glDeleteTextures(1, &depth_tex);
      glGenTextures(1, &depth_tex);
      glBindTexture(GL_TEXTURE_2D_ARRAY, depth_tex);
      glTexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_R16, page_size, page_size, cap, 0, GL_RED, GL_UNSIGNED_SHORT, nullptr);
      glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
      glTexParameteri(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    }
    capacity = cap;
    return true;
  }
};

// One pencil layer in the atlas: its rectangle holds the image plus a
// one-texel transparent border; the image starts at (x + 1, y + 1).
struct Slot { int page = -1; int x = 0, y = 0, w = 0, h = 0; int record = -1; };

class SppView final : public ModelView {
 public:
  SppView(int threads, bool sync_decode) : threads_(threads), worker_(sync_decode) {}
  ~SppView() override {
    if (vbo_) glDeleteBuffers(1, &vbo_);
    if (vao_) glDeleteVertexArrays(1, &vao_);
    for (auto& p : programs_)
      if (p.id) glDeleteProgram(p.id);
  }

  const char* kind_name() const override { return "spp"; }

  Status InitGl() override {
    for (int k = 0; k < 6; ++k) {
      // Depth correction gathers its 2x2 depth texels in one fetch where GLSL
      // 4.00 is there (textureGather), else four texelFetch.
      Program& p = programs_[k];
      for (int gather = k / 3; gather >= 0; --gather) {
        std::string defs = std::string(gather ? "#version 400 core" : "#version 330 core") + "\n#define KERNEL " +
                           std::to_string(k % 3) + "\n#define DC " + std::to_string(k / 3) + "\n#define GATHER " +
                           std::to_string(gather) + "\n#define PENCIL_TEXELS " + std::to_string(kPencilTexels) +
                           "\n#define MAX_NEIGHBOURS " + std::to_string(SppNeighbours::kMax) + "\n";
        std::string vs = defs + kSppVs, fs = defs + kSppFs;
        auto id = BuildProgram("spp-triangles", vs.c_str(), fs.c_str());
        if (!id.ok() && gather) continue;
        LF_ASSIGN_OR_RETURN(p.id, std::move(id));
        break;
      }
      p.atlas = glGetUniformLocation(p.id, "atlas");
      p.pencils = glGetUniformLocation(p.id, "pencils");
      p.nodes = glGetUniformLocation(p.id, "nodes");
      p.page_size = glGetUniformLocation(p.id, "page_size");
      p.bg = glGetUniformLocation(p.id, "background");
      p.eye = glGetUniformLocation(p.id, "eye");
      p.fwd = glGetUniformLocation(p.id, "cam_fwd");
      p.right = glGetUniformLocation(p.id, "cam_right");
      p.up = glGetUniformLocation(p.id, "cam_up");
      p.viewport = glGetUniformLocation(p.id, "viewport");
      p.depths = glGetUniformLocation(p.id, "depths");
      p.depth_tolerance = glGetUniformLocation(p.id, "depth_tolerance");
    }
    glGenVertexArrays(1, &vao_);
    glGenBuffers(1, &vbo_);
    glBindVertexArray(vao_);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_);
    const GLsizei stride = sizeof(float) * kVertexFloats;
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(0));
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(sizeof(float) * 4));
    glEnableVertexAttribArray(2);
    glVertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(sizeof(float) * 6));
    glBindVertexArray(0);
    LF_RETURN_IF_ERROR(blitter_.Init());
    max_buffer_texels_ = TextureBuffer::MaxTexels();
    gl_ = true;
    return CheckGl("SppView::InitGl");
  }

  StatusOr<bool> Update(const client::PartialModel& pm, uint32_t chunk_limit, bool force) override {
    if (!model_) {
      LF_ASSIGN_OR_RETURN(model::SppModel m, model::SppModel::FromHeader(pm.header_message()));
      work_ = std::make_shared<model::SppModel>(m);
      model_ = std::make_shared<model::SppModel>(std::move(m));  // never const-made: it may be recycled
      atlas_.with_depth = model_->has_depth();
      handed_.assign(pm.chunk_count(), 0);
      if (gl_) {
        // Every page the whole model needs, at once: a growing array would
        // upload every image placed before again at each doubling (a frame's
        // stall). Upper bound: square images of resolution + border.
        const int side = static_cast<int>(model_->params().resolution()) + 2;
        if (side <= atlas_.page_size) {
          const long long per_page = static_cast<long long>(atlas_.page_size / side) * (atlas_.page_size / side);
          const long long images = static_cast<long long>(pm.chunk_count()) * std::max(1u, model_->params().layers());
          const long long pages = (images + per_page - 1) / per_page;
          if (pages <= kMaxReservedPages) atlas_.Reserve(static_cast<int>(pages));
        }
      }
    }
    // 1. A finished job's snapshot becomes the one to upload (a newer one
    //    replaces one still uploading: the same pencils first, more after).
    Collect();
    LF_RETURN_IF_ERROR(job_status_);
    // 2. Newly arrived chunks go to the worker (shared, immutable payloads:
    //    the worker never reads the PartialModel).
    const uint32_t limit = std::min(chunk_limit, pm.chunk_count());
    for (uint32_t i = 0; i < limit; ++i) {
      if (handed_[i]) continue;
      auto c = pm.chunk(i);
      if (!c) continue;
      handed_[i] = 1;
      ++handed_count_;
      queued_.push_back(std::move(c));
    }
    if (!job_posted_ && (!queued_.empty() || more_)) {
      job_posted_ = true;
      std::vector<std::shared_ptr<const client::ReceivedChunk>> in = std::move(queued_);
      queued_.clear();
      // The model last replaced, if nothing else holds it, is the next copy's target.
      std::shared_ptr<model::SppModel> spare;
      if (retired_ && retired_.use_count() == 1) spare = std::const_pointer_cast<model::SppModel>(std::move(retired_));
      retired_.reset();
      const bool last = force && handed_count_ == pm.chunk_count();
      const glm::dvec3 eye = decode_eye_;
      worker_.TryRun([this, in = std::move(in), spare = std::move(spare), last, eye]() mutable {
        Job(std::move(in), std::move(spare), last, eye);
      });
      Collect();  // synchronous: done already
      LF_RETURN_IF_ERROR(job_status_);
    }
    // 3. Upload the snapshot's new pencils within the frame's budget; it is
    //    drawn once all of it is on the GPU.
    if (!next_) return false;
    const model::SppModel& m = *next_->model;
    const double t0 = NowMs();
    const bool unlimited = worker_.synchronous();
    while (uploaded_ < m.pencil_count()) {
      if (gl_) LF_RETURN_IF_ERROR(UploadPencil(m, uploaded_));
      ++uploaded_;
      if (!unlimited && NowMs() - t0 >= upload_budget_ms_) break;
    }
    if (uploaded_ < m.pencil_count()) return false;
    for (; counted_ < m.pencil_count(); ++counted_) {
      int l = m.pencil(counted_).id.level();
      if (static_cast<int>(pencils_at_level_.size()) <= l) pencils_at_level_.resize(l + 1, 0);
      ++pencils_at_level_[l];
    }
    cpu_renderer_ = std::move(next_->cpu);  // (null: made at the first CPU draw)
    if (!worker_.synchronous() && model_ != next_->model) retired_ = std::move(model_);
    model_ = next_->model;
    drawn_chunks_ = next_->chunks;
    next_.reset();
    return true;
  }

  bool decoding() const override {
    return job_posted_ || more_ || next_ || !queued_.empty() || handed_count_ > drawn_chunks_ + orphans_seen_;
  }
  void set_update_budget_ms(double ms) override { upload_budget_ms_ = std::max(1.0, ms); }
  void set_decode_eye(const glm::dvec3& eye) override { decode_eye_ = eye; }

  bool ready() const override { return model_ && model_->pencil_count() > 0 && model_->max_level() >= 0; }
  double max_depth() const override { return ready() ? model_->max_level() : 0.0; }

  // Nodes drawn when cutting the hierarchy at `level`: 20 roots, +3 per split
  // (each non-root image is one corner child; three make a split).
  double NodesAt(int level) const {
    double n = 0;
    for (int l = 0; l <= level && l < static_cast<int>(pencils_at_level_.size()); ++l) n += pencils_at_level_[l];
    return std::max(1.0, n);
  }

  double Units(double q, const Camera& camera) const override {
    return UnitsOf(q, camera, kernel_, depth_correct_);
  }
  double UnitsFor(double q, const Camera& camera, const std::string& kernel, bool dc) const override {
    return UnitsOf(q, camera, ParseSppKernel(kernel).value_or(kernel_), dc && supports_depth_correction());
  }
  double UnitsOf(double q, const Camera& camera, SppKernel kernel, bool dc) const {
    if (!ready()) return 1.0;
    q = std::clamp(q, 0.0, max_depth());
    int l = static_cast<int>(std::floor(q));
    double f = q - l;
    // common/render/frame_cost.h: pencils in view = 20 * 4^level * solid angle / 4 pi,
    // capped here by the nodes actually received (a partial level).
    double omega = lf::FrustumSolidAngle(camera.fov_y_deg, static_cast<double>(camera.width) / camera.height);
    auto in_view = [&](int level) {
      return std::min(PencilsInView(level, omega), std::max(1.0, NodesAt(level) * omega / (4.0 * M_PI)));
    };
    double n = in_view(l) + f * (in_view(l + 1) - in_view(l));
    return std::max(1.0, n) * PolygonsPerPencil(kernel) * (dc ? 10.0 : 1.0);
  }

  Status Draw(double q, const Camera& camera, bool gl, RenderTarget* target, Image* cpu_out,
              DrawResult* result) override {
    if (!ready()) return Status::Internal("SPP view drawn before level 0 arrived");
    q = std::clamp(q, 0.0, max_depth());
    result->units = Units(q, camera);
    bool gpu = gl && records_fit_ && (!depth_correct_ || atlas_.depth_tex);
    if (gpu) {
      CollectTriangles(q, camera, &tris_);
      result->level = 0;
      for (const auto& t : tris_) result->level = std::max(result->level, t.node.level());
      bool fits = kernel_ == SppKernel::kConstant || BuildNodeRecords(camera);
      if (fits) {
        target->Bind();
        if (DrawTriangles(camera)) {
          result->path = "gpu-triangles";
          return CheckGl("SppView::Draw");
        }
      }
    }
    // CPU renderer: levels are whole; the fractional part rounds.
    if (!cpu_renderer_) cpu_renderer_ = std::make_unique<SppRenderer>(*model_);
    SppRenderOptions o;
    o.kernel = kernel_;
    o.depth_correct = depth_correct_;
    o.level = static_cast<int>(std::lround(q));
    o.threads = RenderThreads(threads_, decoding());
    SppRenderStats st;
    image_ = cpu_renderer_->Render(camera, o, &st);
    result->level = st.level_drawn;
    if (gl) {
      texture_.Upload(image_, true);
      target->Bind();
      blitter_.Draw(texture_.id(), false, true, texture_.u_scale(), texture_.v_scale());
      result->path = "cpu-image";
    } else {
      *cpu_out = image_;
      result->path = "cpu";
    }
    return Status::Ok();
  }

  std::vector<std::string> kernels() const override { return {"constant", "linear-small", "linear-large"}; }
  std::string kernel() const override { return SppKernelName(kernel_); }
  Status SetKernel(const std::string& name) override {
    auto k = ParseSppKernel(name);
    if (!k) return Status::InvalidArgument("kernel '" + name + "' is not an SPP kernel (constant, linear-small, linear-large)");
    kernel_ = *k;
    return Status::Ok();
  }
  bool supports_depth_correction() const override { return model_ && model_->has_depth(); }
  void set_depth_correction(bool on) override { depth_correct_ = on && supports_depth_correction(); }
  bool depth_correction() const override { return depth_correct_; }

 private:
  static constexpr int kVertexFloats = 8;
  static constexpr int kLargeTile = 16;  // px
  static constexpr double kFirstSliceMs = 150;      // decoding before the first snapshot
  static constexpr double kSliceMs = 600;           // before each later one (at least)
  static constexpr long long kMaxReservedPages = 64;  // atlas pages reserved up front at most

  struct Program {
    GLuint id = 0;
    GLint atlas = -1, pencils = -1, nodes = -1, page_size = -1, bg = -1, eye = -1, fwd = -1, right = -1, up = -1,
          viewport = -1, depths = -1, depth_tolerance = -1;
  };

  // A decoded model to draw: a copy of the worker's model at the end of a
  // job (the worker's own model, when synchronous), with the CPU renderer's
  // tables when there is no GL.
  struct Snapshot {
    std::shared_ptr<const model::SppModel> model;
    std::unique_ptr<SppRenderer> cpu;  // destroyed before `model` (declared after it)
    uint32_t chunks = 0;               // chunks in `model`
    ~Snapshot() { cpu.reset(); }
  };

  // Render thread: takes a finished job's results.
  void Collect() {
    if (!job_posted_ || !worker_.idle()) return;
    job_posted_ = false;
    if (job_result_) next_ = std::move(job_result_);
    more_ = job_more_;
    orphans_seen_ = static_cast<uint32_t>(orphans_.size());
  }

  // Worker (or, synchronous, the render thread): adds the chunks handed over
  // and those that waited for their parent, in index order (parents come
  // before children, so one pass adds every chunk whose parent is present;
  // an orphan waits). Asynchronous, the drawn model is a snapshot of the
  // worker's: a job stops after a time slice once the model has grown by
  // half since the last snapshot (so copies cost a bounded share: the
  // sizes grow geometrically), and copies into a retired snapshot's model
  // (its buffers are reused: no page faults). When no chunk can come any
  // more (`last`) and none waits, the worker's model itself is handed over.
  // Touches only work_, orphans_, spare and the job_* results.
  void Job(std::vector<std::shared_ptr<const client::ReceivedChunk>> in, std::shared_ptr<model::SppModel> spare,
           bool last, const glm::dvec3& eye) {
    const bool sync = worker_.synchronous();
    const double t0 = NowMs();
    if (!work_) {  // handed over before; more came after all (a later stream's chunks)
      if (!spare) spare = std::make_shared<model::SppModel>(*model_for_worker_);
      else *spare = *model_for_worker_;
      work_ = std::move(spare);
    }
    orphans_.insert(orphans_.end(), std::make_move_iterator(in.begin()), std::make_move_iterator(in.end()));
    // Level by level (parents first); within a level, asynchronous, the
    // pencils facing the eye first (the view sharpens first), else index
    // order (the synchronous path's).
    const double el = glm::length(eye);
    const glm::dvec3 toward = el > 0 ? eye / el : glm::dvec3(0, 0, 1);
    std::vector<std::pair<double, std::shared_ptr<const client::ReceivedChunk>>> order;
    order.reserve(orphans_.size());
    for (auto& c : orphans_) {
      double facing = 0;
      if (!sync && el > 0) {
        geometry::PatchId id(c->info.key);
        if (id.IsValid(20)) facing = glm::dot(model::SppDirection(id), toward);
      }
      order.push_back({facing, std::move(c)});
    }
    std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
      if (a.second->info.level != b.second->info.level) return a.second->info.level < b.second->info.level;
      if (a.first != b.first) return a.first > b.first;
      return a.second->info.index < b.second->info.index;
    });
    orphans_.clear();
    for (auto& o : order) orphans_.push_back(std::move(o.second));
    std::vector<std::shared_ptr<const client::ReceivedChunk>> left;
    bool added = false;
    job_more_ = false;
    const uint32_t grown = std::max<uint32_t>(snap_chunks_ + 1, snap_chunks_ * 3 / 2);
    for (size_t k = 0; k < orphans_.size(); ++k) {
      if (!sync && added && work_chunks_ >= grown && NowMs() - t0 >= slice_ms_) {
        left.insert(left.end(), orphans_.begin() + k, orphans_.end());
        job_more_ = true;
        break;
      }
      const auto& c = orphans_[k];
      Status s = work_->AddChunk(c->info, c->raw());
      if (s.code() == Status::Code::kInvalidArgument) {  // orphan: retry later
        left.push_back(c);
        continue;
      }
      if (!s.ok()) {
        job_status_ = s;
        job_more_ = false;
        return;
      }
      ++work_chunks_;
      added = true;
    }
    orphans_ = std::move(left);
    if (!added) return;
    auto snap = std::make_shared<Snapshot>();
    snap->chunks = work_chunks_;
    snap_chunks_ = work_chunks_;
    if (sync) {
      snap->model = work_;
    } else if (last && !job_more_ && orphans_.empty()) {
      snap->model = std::move(work_);  // nothing more to add: no copy
      model_for_worker_ = snap->model;
    } else {
      const double c0 = NowMs();
      if (spare) {
        *spare = *work_;  // reuses the retired model's buffers
        snap->model = std::move(spare);
      } else {
        snap->model = std::make_shared<model::SppModel>(*work_);
      }
      slice_ms_ = std::max(kSliceMs, 4.0 * (NowMs() - c0));
    }
    if (!sync && !gl_) snap->cpu = std::make_unique<SppRenderer>(*snap->model);
    job_result_ = std::move(snap);
  }

  static double NowMs() {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }

  // Writes slot `s`'s padded image (layer `li` of pencil `pen`) into the atlas.
  void UploadSlot(const model::SppPencil& pen, size_t li, const Slot& s) {
    const model::SppLayer& L = pen.layers[li];
    const int w = s.w, h = s.h, pw = w + 2, ph = h + 2;
    rgba_.assign(static_cast<size_t>(pw) * ph * 4, 0);
    for (int j = 0; j < h; ++j) {
      for (int i = 0; i < w; ++i) {
        size_t k = static_cast<size_t>(j) * w + i;
        if (!L.stencil.empty() && L.stencil[k] == 0) continue;  // uncovered: (0, 0, 0, 0)
        uint8_t* o = &rgba_[(static_cast<size_t>(j + 1) * pw + (i + 1)) * 4];
        o[0] = L.rgb[3 * k + 0];
        o[1] = L.rgb[3 * k + 1];
        o[2] = L.rgb[3 * k + 2];
        o[3] = 255;
      }
    }
    glBindTexture(GL_TEXTURE_2D_ARRAY, atlas_.tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexSubImage3D(GL_TEXTURE_2D_ARRAY, 0, s.x, s.y, s.page, pw, ph, 1, GL_RGBA, GL_UNSIGNED_BYTE, rgba_.data());
    if (!atlas_.depth_tex) return;
    // Depth: 0 uncovered (and the border), else 1 + the step of [zmin, zmax].
    depth16_.assign(static_cast<size_t>(pw) * ph, 0);
    if (!L.depth.empty()) {
      double zmin = 0, zmax = 0;
      DepthRange(L, &zmin, &zmax);
      const double inv_step = zmax > zmin ? 65534.0 / (zmax - zmin) : 0.0;
      for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) {
          size_t k = static_cast<size_t>(j) * w + i;
          if (!L.stencil.empty() && L.stencil[k] == 0) continue;
          double q = std::clamp(std::round((L.depth[k] - zmin) * inv_step), 0.0, 65534.0);
          depth16_[static_cast<size_t>(j + 1) * pw + (i + 1)] = static_cast<uint16_t>(1 + q);
        }
    }
    glBindTexture(GL_TEXTURE_2D_ARRAY, atlas_.depth_tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 2);
    glTexSubImage3D(GL_TEXTURE_2D_ARRAY, 0, s.x, s.y, s.page, pw, ph, 1, GL_RED, GL_UNSIGNED_SHORT, depth16_.data());
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  }

  // Depth range of a layer's covered texels (the CPU renderer's zmin, zmax);
  // zmax < zmin without depth.
  static void DepthRange(const model::SppLayer& L, double* zmin, double* zmax) {
    *zmin = 1.0;
    *zmax = 0.0;
    bool any = false;
    for (size_t k = 0; k < L.depth.size(); ++k) {
      if (!L.stencil.empty() && !L.stencil[k]) continue;
      double z = L.depth[k];
      if (!any || z < *zmin) *zmin = z;
      if (!any || z > *zmax) *zmax = z;
      any = true;
    }
  }

  Status UploadPencil(const model::SppModel& m, size_t p) {
    const model::SppPencil& pen = m.pencil(p);
    if (slots_.size() <= p) slots_.resize(p + 1);
    auto& layers = slots_[p];
    layers.assign(pen.layers.size(), Slot{});
    int w = static_cast<int>(pen.frame.width), h = static_cast<int>(pen.frame.height);
    if (w <= 0 || h <= 0) return Status::Ok();
    if (std::max(w, h) + 2 > atlas_.page_size && atlas_.pages == 0) atlas_.page_size = std::max(w, h) + 2;
    const auto& f = pen.frame;
    for (size_t li = 0; li < pen.layers.size(); ++li) {
      const model::SppLayer& L = pen.layers[li];
      Slot s;
      s.page = atlas_.Place(w + 2, h + 2, &s.x, &s.y);
      if (s.page < 0) return Status::ResourceExhausted("SPP pencil image " + std::to_string(w) + "x" + std::to_string(h) + " does not fit the atlas");
      s.w = w;
      s.h = h;
      if (atlas_.Reserve(atlas_.pages)) {
        // A new, larger array: every image placed before goes in again.
        for (size_t q = 0; q < p && q < slots_.size(); ++q)
          for (size_t lq = 0; lq < slots_[q].size(); ++lq)
            if (slots_[q][lq].page >= 0) UploadSlot(m.pencil(q), lq, slots_[q][lq]);
        for (size_t lq = 0; lq < li; ++lq)
          if (layers[lq].page >= 0) UploadSlot(pen, lq, layers[lq]);
      }
      UploadSlot(pen, li, s);
      // The record: proxy plane, axes, direction and 1/texel, atlas place.
      s.record = static_cast<int>(records_.size() / (4 * kPencilTexels));
      glm::dvec3 n = f.dir - L.fit[1] * f.axis_s - L.fit[2] * f.axis_t;
      const double it = 1.0 / f.texel;
      double zmin = 1, zmax = 0;
      DepthRange(L, &zmin, &zmax);
      const double step = zmax > zmin ? (zmax - zmin) / 65534.0 : 0.0;
      const float rec[4 * kPencilTexels] = {
          float(n.x), float(n.y), float(n.z), float(L.fit[0]),
          float(f.axis_s.x * it), float(f.axis_s.y * it), float(f.axis_s.z * it), float(f.s0 * it),
          float(f.axis_t.x * it), float(f.axis_t.y * it), float(f.axis_t.z * it), float(f.t0 * it),
          float(static_cast<double>(s.page) * atlas_.page_size + s.x + 1), float(s.y + 1), float(w), float(h),
          float(f.dir.x), float(f.dir.y), float(f.dir.z), 0.0f,
          float(zmin), float(zmax), float(f.texel), float(step)};
      records_.insert(records_.end(), rec, rec + 4 * kPencilTexels);
      records_dirty_ = true;
      layers[li] = s;
    }
    records_fit_ = static_cast<long long>(records_.size() / 4) <= max_buffer_texels_;
    return CheckGl("SppView::UploadPencil");
  }

  int RecordOf(int pencil, int layer) const {
    if (pencil < 0 || static_cast<size_t>(pencil) >= slots_.size()) return -1;
    const auto& ls = slots_[pencil];
    if (layer < 0 || static_cast<size_t>(layer) >= ls.size()) return -1;
    return ls[layer].page >= 0 ? ls[layer].record : -1;
  }

  // Node records of the frame's triangles (linear kernels; layouts above).
  // False when they exceed the GL's buffer-texture size.
  bool BuildNodeRecords(const Camera& camera) {
    BuildSppNeighbours(*model_, tris_, kernel_, camera.eye, &nbrs_, &tri_nbr_, &node_index_);
    const bool small = kernel_ == SppKernel::kLinearSmall;
    const int stride = 4 * kSmallNodeTexels;
    node_records_.assign(small ? nbrs_.size() * stride : 0, -1.0f);
    cand_.clear();
    node_cand_start_.assign(nbrs_.size(), 0);
    node_cand_count_.assign(nbrs_.size(), 0);
    node_seen_.assign(nbrs_.size(), 0);
    for (size_t i = 0; i < tris_.size(); ++i) {
      int ni = tri_nbr_[i];
      if (ni < 0 || node_seen_[ni]) continue;
      node_seen_[ni] = 1;
      const SppNeighbours& nb = nbrs_[ni];
      const int own = tris_[i].pencil;
      if (small) {
        float* r = &node_records_[static_cast<size_t>(ni) * stride];
        auto c = geometry::PatchCorners(geometry::Generator::kSPP, tris_[i].node);
        for (int k = 0; k < 3; ++k) {
          glm::dvec3 x = glm::cross(c[(k + 1) % 3], c[(k + 2) % 3]);
          int q = nb.pencil[k];
          r[4 * k + 0] = static_cast<float>(x.x);
          r[4 * k + 1] = static_cast<float>(x.y);
          r[4 * k + 2] = static_cast<float>(x.z);
          r[4 * k + 3] = static_cast<float>(q >= 0 && q != own ? RecordOf(q, nb.layer[k]) : -1);
        }
      } else {
        // Candidates; DrawTriangles keeps, per drawn sub-triangle, those
        // whose weight can be > 0 somewhere in it.
        node_cand_start_[ni] = static_cast<int>(cand_.size());
        for (int e = 0; e < nb.count; ++e) {
          int rec = RecordOf(nb.pencil[e], nb.layer[e]);
          if (rec >= 0) cand_.push_back({model_->pencil(nb.pencil[e]).frame.dir, rec});
        }
        node_cand_count_[ni] = static_cast<int>(cand_.size()) - node_cand_start_[ni];
      }
    }
    if (!small) return true;  // checked after DrawTriangles' culling
    return static_cast<long long>(node_records_.size() / 4) <= max_buffer_texels_;
  }

  void CollectTriangles(double q, const Camera& camera, std::vector<SppTriangle>* out) {
    int l = static_cast<int>(std::floor(q));
    double f = q - l;
    *out = CollectSppTriangles(*model_, camera, l);
    if (f <= 1e-6 || l + 1 > model_->max_level()) return;
    // Refine the share f of the level-l nodes nearest the view direction.
    glm::dvec3 toward_eye = -camera.MakeFrame().forward;
    std::vector<std::pair<double, uint64_t>> order;
    order.reserve(out->size());
    for (const auto& t : *out) {
      glm::dvec3 d = glm::normalize(t.dirs[0] + t.dirs[1] + t.dirs[2]);
      order.push_back({-glm::dot(d, toward_eye), t.node.id()});
    }
    std::sort(order.begin(), order.end());
    size_t take = static_cast<size_t>(std::lround(f * order.size()));
    std::unordered_set<uint64_t> refine;
    for (size_t i = 0; i < take; ++i) refine.insert(order[i].second);
    std::vector<SppTriangle> fine = CollectSppTriangles(*model_, camera, l + 1);
    std::vector<SppTriangle> mixed;
    mixed.reserve(out->size() + fine.size());
    for (auto& t : *out) if (!refine.count(t.node.id())) mixed.push_back(t);
    for (auto& t : fine) {
      geometry::PatchId a = t.node.level() > l ? t.node.Ancestor(l) : t.node;
      if (refine.count(a.id())) mixed.push_back(t);
    }
    *out = std::move(mixed);
  }

  // False (nothing drawn) when the frame's node records exceed the GL's
  // buffer-texture size.
  bool DrawTriangles(const Camera& camera) {
    glm::vec3 bg = model_->background();
    glClearColor(bg.r, bg.g, bg.b, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    const bool linear = kernel_ != SppKernel::kConstant;
    const double W = camera.width, H = camera.height;
    verts_.clear();
    verts_.reserve(tris_.size() * 3 * kVertexFloats);
    if (kernel_ == SppKernel::kLinearLarge) {
      EmitLarge(camera);
      if (static_cast<long long>(node_records_.size() / 4) > max_buffer_texels_) return false;
    } else {
      for (size_t ti = 0; ti < tris_.size(); ++ti) {
        const SppTriangle& t = tris_[ti];
        int rec = RecordOf(t.pencil, t.layer);
        if (rec < 0) continue;
        const float node = linear ? static_cast<float>(tri_nbr_[ti]) : 0.0f;
        for (int k = 0; k < 3; ++k) {
          double z = t.view_z[k];
          const float v[kVertexFloats] = {static_cast<float>((2.0 * t.screen[k].x / W - 1.0) * z),
                                          static_cast<float>((1.0 - 2.0 * t.screen[k].y / H) * z), 0.0f,
                                          static_cast<float>(z), static_cast<float>(t.tex[k].x),
                                          static_cast<float>(t.tex[k].y), static_cast<float>(rec), node};
          verts_.insert(verts_.end(), v, v + kVertexFloats);
        }
      }
    }
    if (verts_.empty()) return true;
    if (records_dirty_) {
      pencil_buffer_.Upload(records_.data(), records_.size());
      records_dirty_ = false;
    }
    if (linear) node_buffer_.Upload(node_records_.data(), node_records_.size());
    const Program& p = programs_[static_cast<int>(kernel_) + (depth_correct_ ? 3 : 0)];
    Camera::Frame fr = camera.MakeFrame();
    glUseProgram(p.id);
    glUniform1i(p.atlas, 0);
    glUniform1i(p.pencils, 1);
    glUniform1i(p.nodes, 2);
    glUniform1f(p.page_size, static_cast<float>(atlas_.page_size));
    glUniform3f(p.bg, bg.r, bg.g, bg.b);
    glUniform3f(p.eye, float(camera.eye.x), float(camera.eye.y), float(camera.eye.z));
    glUniform3f(p.fwd, float(fr.forward.x), float(fr.forward.y), float(fr.forward.z));
    glm::dvec3 rx = fr.right * fr.tan_half_x, uy = fr.up * fr.tan_half_y;
    glUniform3f(p.right, float(rx.x), float(rx.y), float(rx.z));
    glUniform3f(p.up, float(uy.x), float(uy.y), float(uy.z));
    glUniform2f(p.viewport, float(W), float(H));
    if (depth_correct_) {
      glUniform1i(p.depths, 3);
      glUniform1f(p.depth_tolerance, static_cast<float>(SppRenderOptions{}.depth_tolerance));
      glActiveTexture(GL_TEXTURE3);
      glBindTexture(GL_TEXTURE_2D_ARRAY, atlas_.depth_tex);
    }
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D_ARRAY, atlas_.tex);
    pencil_buffer_.Bind(1);
    if (linear) node_buffer_.Bind(2);
    glActiveTexture(GL_TEXTURE0);
    glBindVertexArray(vao_);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(verts_.size() * sizeof(float)), verts_.data(), GL_STREAM_DRAW);
    glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(verts_.size() / kVertexFloats));
    glBindVertexArray(0);
    return true;
  }

  // linear-large: each pencil triangle is cut along a grid of kLargeTile px
  // tiles (aligned with a software rasteriser's pixel blocks, so the cuts add
  // no partly covered blocks); attributes are affine in screen space after
  // the divide (1 / depth, texel / depth), so the pieces tile it exactly.
  // Each piece gets the list of the node's neighbours whose weight
  // (1 - |w - d_q|^2 / r2)^2 can be non-zero for a line direction w inside
  // it: the same sum as the CPU's with fewer terms per pixel (a software GL
  // runs every loop iteration any pixel of a block needs).
  struct ScreenVertex {
    double x, y, iz, uz, vz;  // pixel position, 1 / depth, texel coordinates / depth
  };
  void EmitLarge(const Camera& camera) {
    node_records_.clear();
    const Camera::Frame fr = camera.MakeFrame();
    for (size_t ti = 0; ti < tris_.size(); ++ti) {
      const SppTriangle& t = tris_[ti];
      int rec = RecordOf(t.pencil, t.layer);
      int ni = tri_nbr_[ti];
      if (rec < 0 || ni < 0) continue;
      ScreenVertex v[3];
      double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
      for (int k = 0; k < 3; ++k) {
        double iz = 1.0 / t.view_z[k];
        v[k] = {t.screen[k].x, t.screen[k].y, iz, t.tex[k].x * iz, t.tex[k].y * iz};
        x0 = std::min(x0, v[k].x);
        x1 = std::max(x1, v[k].x);
        y0 = std::min(y0, v[k].y);
        y1 = std::max(y1, v[k].y);
      }
      const int tx0 = std::max(0, static_cast<int>(std::floor(x0 / kLargeTile)));
      const int tx1 = std::min((camera.width - 1) / kLargeTile, static_cast<int>(std::floor(x1 / kLargeTile)));
      const int ty0 = std::max(0, static_cast<int>(std::floor(y0 / kLargeTile)));
      const int ty1 = std::min((camera.height - 1) / kLargeTile, static_cast<int>(std::floor(y1 / kLargeTile)));
      if (tx0 == tx1 && ty0 == ty1) {
        EmitLargePiece(camera, fr, t, rec, ni, v, 3);
        continue;
      }
      for (int ty = ty0; ty <= ty1; ++ty)
        for (int tx = tx0; tx <= tx1; ++tx) {
          ScreenVertex poly[9], tmp[9];
          int n = 3;
          std::copy(v, v + 3, poly);
          // Sutherland-Hodgman against the tile's four sides.
          const double X0 = tx * kLargeTile, X1 = X0 + kLargeTile, Y0 = ty * kLargeTile, Y1 = Y0 + kLargeTile;
          n = Clip(poly, n, tmp, 0, X0, +1);
          n = Clip(tmp, n, poly, 0, X1, -1);
          n = Clip(poly, n, tmp, 1, Y0, +1);
          n = Clip(tmp, n, poly, 1, Y1, -1);
          if (n >= 3) EmitLargePiece(camera, fr, t, rec, ni, poly, n);
        }
    }
  }
  // Keeps the part of polygon in[0..n) with sign * (coordinate axis - c) >= 0.
  static int Clip(const ScreenVertex* in, int n, ScreenVertex* out, int axis, double c, double sign) {
    int m = 0;
    for (int i = 0; i < n; ++i) {
      const ScreenVertex& p = in[i];
      const ScreenVertex& q = in[(i + 1) % n];
      double dp = sign * ((axis ? p.y : p.x) - c), dq = sign * ((axis ? q.y : q.x) - c);
      if (dp >= 0) out[m++] = p;
      if ((dp >= 0) != (dq >= 0)) {
        double f = dp / (dp - dq);
        ScreenVertex r{p.x + f * (q.x - p.x), p.y + f * (q.y - p.y), p.iz + f * (q.iz - p.iz),
                       p.uz + f * (q.uz - p.uz), p.vz + f * (q.vz - p.vz)};
        (axis ? r.y : r.x) = c;
        out[m++] = r;
      }
    }
    return m;
  }
  // A convex piece (n <= 9 corners): its list, then a fan of triangles.
  void EmitLargePiece(const Camera& camera, const Camera::Frame& fr, const SppTriangle& t, int rec, int ni,
                      const ScreenVertex* poly, int n) {
    // The piece's line directions: the cone of its corners' rays, negated.
    glm::dvec3 w[9];
    for (int k = 0; k < n; ++k) w[k] = -glm::normalize(Camera::Direction(fr, camera.width, camera.height, poly[k].x, poly[k].y));
    const SppNeighbours& nb = nbrs_[ni];
    const double min_dot = 1.0 - 0.5 * nb.r2 * (1.0 + 1e-4);  // w . d_q above this: weight > 0 (margin)
    const glm::dvec3& dp = model_->pencil(t.pencil).frame.dir;
    const float offset = static_cast<float>(node_records_.size() / 4);
    const float head[4] = {float(dp.x), float(dp.y), float(dp.z), float(nb.r2)};
    node_records_.insert(node_records_.end(), head, head + 4);
    for (int e = 0; e < node_cand_count_[ni]; ++e) {
      const Candidate& q = cand_[node_cand_start_[ni] + e];
      if (MaxDotOverPolygon(w, n, q.d) <= min_dot) continue;
      const float o[4] = {float(q.d.x), float(q.d.y), float(q.d.z), float(q.rec)};
      node_records_.insert(node_records_.end(), o, o + 4);
    }
    const float end[4] = {0.0f, 0.0f, 0.0f, -1.0f};
    node_records_.insert(node_records_.end(), end, end + 4);
    auto put = [&](const ScreenVertex& p) {
      double z = 1.0 / p.iz;
      const float v[kVertexFloats] = {static_cast<float>((2.0 * p.x / camera.width - 1.0) * z),
                                      static_cast<float>((1.0 - 2.0 * p.y / camera.height) * z), 0.0f,
                                      static_cast<float>(z), static_cast<float>(p.uz * z),
                                      static_cast<float>(p.vz * z), static_cast<float>(rec), offset};
      verts_.insert(verts_.end(), v, v + kVertexFloats);
    };
    for (int k = 1; k + 1 < n; ++k) {
      put(poly[0]);
      put(poly[k]);
      put(poly[k + 1]);
    }
  }

  // The largest w . q over the convex spherical polygon of unit vectors
  // c[0..n) (1 if q is inside; else the best corner or edge-interior point).
  static double MaxDotOverPolygon(const glm::dvec3* c, int n, const glm::dvec3& q) {
    // Edge normals are turned towards the corners' mean (inward).
    glm::dvec3 centre(0.0);
    for (int k = 0; k < n; ++k) centre += c[k];
    bool inside = true;
    double best = -1.0;
    for (int k = 0; k < n; ++k) {
      const glm::dvec3 &A = c[k], &B = c[(k + 1) % n];
      best = std::max(best, glm::dot(q, A));
      glm::dvec3 N = glm::cross(A, B);
      double len = glm::length(N);
      if (!(len > 1e-300)) continue;
      N /= len;
      if (glm::dot(centre, N) < 0) N = -N;  // inward
      double qn = glm::dot(q, N);
      if (qn < 0) inside = false;
      glm::dvec3 p = q - qn * N;  // q's foot on the edge's great circle
      double pl = glm::length(p);
      if (!(pl > 1e-300)) continue;
      p /= pl;
      glm::dvec3 s = glm::cross(A, B);
      if (glm::dot(glm::cross(A, p), s) >= 0 && glm::dot(glm::cross(p, B), s) >= 0) best = std::max(best, pl);
    }
    return inside ? 1.0 : best;
  }

  int threads_;
  bool gl_ = false;
  SppKernel kernel_ = SppKernel::kConstant;
  bool depth_correct_ = false;
  std::shared_ptr<const model::SppModel> model_;  // drawn
  std::unique_ptr<SppRenderer> cpu_renderer_;      // of *model_
  // Decoding. Render thread: chunks handed to the worker (per index, count),
  // those waiting for the worker to be idle, the snapshot being uploaded.
  std::vector<uint8_t> handed_;
  uint32_t handed_count_ = 0, drawn_chunks_ = 0, orphans_seen_ = 0;
  std::vector<std::shared_ptr<const client::ReceivedChunk>> queued_;
  std::shared_ptr<Snapshot> next_;
  size_t uploaded_ = 0, counted_ = 0;  // pencils of next_ in the atlas / in pencils_at_level_
  bool job_posted_ = false, more_ = false;
  double upload_budget_ms_ = 8.0;
  glm::dvec3 decode_eye_{0.0};  // 0: none given
  // Worker-owned while a job runs (see Job()).
  std::shared_ptr<model::SppModel> work_;
  std::vector<std::shared_ptr<const client::ReceivedChunk>> orphans_;
  uint32_t work_chunks_ = 0;
  double slice_ms_ = kFirstSliceMs;
  std::shared_ptr<Snapshot> job_result_;
  bool job_more_ = false;
  uint32_t snap_chunks_ = 0;                                // chunks in the last snapshot
  std::shared_ptr<const model::SppModel> model_for_worker_;  // the model handed over (see Job())
  // Render thread: the model replaced last (a copy target for the worker).
  std::shared_ptr<const model::SppModel> retired_;
  Status job_status_;
  std::vector<double> pencils_at_level_;
  std::vector<std::vector<Slot>> slots_;  // per pencil, per layer
  Atlas atlas_;
  std::vector<uint8_t> rgba_;
  std::vector<uint16_t> depth16_;
  std::vector<float> records_;            // pencil-layer records, 4 x kPencilTexels floats each
  bool records_dirty_ = false;
  bool records_fit_ = true;               // within GL_MAX_TEXTURE_BUFFER_SIZE
  long long max_buffer_texels_ = 0;
  TextureBuffer pencil_buffer_, node_buffer_;
  // Per frame, reused.
  std::vector<SppTriangle> tris_;
  std::vector<SppNeighbours> nbrs_;
  std::vector<int> tri_nbr_;
  SppNodeIndex node_index_;  // BuildSppNeighbours' hash, reused from frame to frame
  std::vector<float> node_records_;
  std::vector<char> node_seen_;
  struct Candidate {
    glm::dvec3 d;
    int rec;
  };
  std::vector<Candidate> cand_;          // linear-large: per node, its neighbours
  std::vector<int> node_cand_start_, node_cand_count_;
  std::vector<float> verts_;
  Program programs_[6];  // kernel + 3 x depth correction
  GLuint vao_ = 0, vbo_ = 0;
  Image image_;
  ImageTexture texture_;
  Blitter blitter_;
  DecodeWorker worker_;  // last: stopped (its job finished) before the members above go
};

}  // namespace

std::unique_ptr<ModelView> MakeSppView(int threads, bool sync_decode) {
  return std::make_unique<SppView>(threads, sync_decode);
}

}  // namespace lf::view
