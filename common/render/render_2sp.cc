// CPU renderer of 2SP light fields (see render_2sp.h).
#include "common/render/render_2sp.h"

#include <algorithm>
#include <atomic>
#include <cmath>

#include "common/geometry/ray_sphere.h"
#include "common/util/parallel.h"

namespace lf {

using geometry::Locator;
using geometry::PatchId;

const char* TwoSphereKernelName(TwoSphereKernel k) {
  return k == TwoSphereKernel::kLinear ? "linear" : "constant";
}

TwoSphereRenderer::TwoSphereRenderer(const model::TwoSphereModel& model) : model_(model) {
  // Answers at a level do not depend on the locator's max_level (locator.h),
  // so the frame is the same as with a locator of the deepest level held.
  int deepest = std::clamp(std::max(model.max_level(), model.levels_held() - 1), 0, geometry::kMaxLevel);
  locator_ = geometry::SharedLocator(geometry::Generator::k2SP, deepest);
  // Per top-level pair: the deepest level L with the pair held at 0 .. L.
  pair_depth_.assign(model::kTopPairs, -1);
  for (size_t p = 0; p < model::kTopPairs; ++p) {
    int d = -1;
    while (d + 1 < model.levels_held() && model.levels[d + 1].pair_held.size() > p &&
           model.levels[d + 1].pair_held[p] != 0)
      ++d;
    pair_depth_[p] = static_cast<int8_t>(d);
  }
  for (int i = 0; i < 256; ++i) lut_[i] = SrgbToLinear(i / 255.0f);
  double sum = 0;
  for (int f = 0; f < 60; ++f) {
    const auto& c = geometry::TopCorners(geometry::Generator::k2SP, f);
    for (int k = 0; k < 3; ++k) sum += geometry::Angle(c[k], c[(k + 1) % 3]);
  }
  edge0_ = sum / 180.0;
}

namespace {

inline double Det(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c) {
  return glm::dot(a, glm::cross(b, c));
}

// Gnomonic barycentric weights of direction p in the triangle c (clamped >= 0,
// summing to 1).
inline void Barycentric(const glm::dvec3& p, const geometry::Corners& c, double w[3]) {
  w[0] = std::max(0.0, Det(p, c[1], c[2]));
  w[1] = std::max(0.0, Det(p, c[2], c[0]));
  w[2] = std::max(0.0, Det(p, c[0], c[1]));
  double s = w[0] + w[1] + w[2];
  if (s > 0) {
    w[0] /= s;
    w[1] /= s;
    w[2] /= s;
  } else {
    w[0] = 1;
    w[1] = w[2] = 0;
  }
}


// The linear kernel's 3 samples at one end: the patch P holding p and its
// neighbours across the two edges nearest p, each taken as the sample at its
// centre (found by mirroring P's centre across that edge: no topology needed);
// the weights are p's barycentric coordinates in the triangle of the three
// centres (clamped, normalised).
inline void DualSamples(const Locator& loc, const glm::dvec3& p, int level, PatchId own,
                        const geometry::Corners& c, Locator::Hint* hints, PatchId out[3], double w[3]) {
  double b[3];
  Barycentric(p, c, b);
  // The two edges nearest p: those opposite the two corners with the smallest weights.
  int far = b[0] >= b[1] && b[0] >= b[2] ? 0 : b[1] >= b[2] ? 1 : 2;
  int i = (far + 1) % 3, j = (far + 2) % 3;
  glm::dvec3 centre = glm::normalize(c[0] + c[1] + c[2]);
  glm::dvec3 ni = glm::normalize(glm::cross(c[(i + 1) % 3], c[(i + 2) % 3]));
  glm::dvec3 nj = glm::normalize(glm::cross(c[(j + 1) % 3], c[(j + 2) % 3]));
  glm::dvec3 ri = centre - 2.0 * glm::dot(centre, ni) * ni;
  glm::dvec3 rj = centre - 2.0 * glm::dot(centre, nj) * nj;
  out[0] = own;
  out[1] = loc.LocateWithHint(ri, level, &hints[0]);
  out[2] = loc.LocateWithHint(rj, level, &hints[1]);
  if (out[1].is_none()) out[1] = own;
  if (out[2].is_none()) out[2] = own;
  geometry::Corners t{centre, ri, rj};
  Barycentric(p, t, w);
}
// The constants of one frame.
struct Frame2sp {
  const model::TwoSphereModel* m;
  const Locator* loc;
  const float* lut;
  glm::dvec3 eye;
  int deepest;
  bool prefilter, linear;
  double pixel_angle;  // radians near the view centre; footprint = distance x angle
  double log2_edge0;
  double fp_deepest, fp_fast;  // footprints at most these give the deepest level
  // Per top-level pair (start face x 60 + end face): the deepest level held
  // with every level above it (-1: none).
  const int8_t* pair_depth;
};

// The level a pixel's line is drawn at: the deepest, or coarser where the
// pixel's footprint on the sphere is larger than that level's patches.
inline int PixelLevel(const Frame2sp& fr, const geometry::SphereHit& hit) {
  int level = fr.deepest;
  if (!fr.prefilter) return level;
  glm::dvec3 d = hit.exit - hit.entry;
  double t = hit.t_entry > 0 ? hit.t_entry : hit.t_exit;
  // |o + t d - o| = t |d_pixel|; recover |d_pixel| from the chord.
  double chord_t = hit.t_exit - hit.t_entry;
  // Most pixels of a close view: the footprint is clearly below fp_deepest,
  // decided without sqrt, division or log2 (squares with a further 1e-6
  // margin; inf/NaN fall through to the formula, which then gives the same
  // level as always).
  const double ta = t * fr.pixel_angle, tb = fr.fp_fast * chord_t;
  if (chord_t > 0 && ta * ta * glm::dot(d, d) <= tb * tb) return level;
  double dl = glm::length(d);
  double dist = chord_t > 0 ? t * dl / chord_t : glm::length(hit.entry - fr.eye);
  double fp = dist * fr.pixel_angle;
  if (fp > 0 && !(fp <= fr.fp_deepest)) {
    double l = std::floor(fr.log2_edge0 - std::log2(fp) + 0.5);
    if (l < level) level = l < 0 ? 0 : static_cast<int>(l);
  }
  return level;
}

// Renders the pixels of a block of rows, in raster order. The entry and exit
// points of a row are located together (Locator::LocateBatch, one call per
// run of pixels at the same level), then shaded; flushed when the row changes
// or the buffer fills. No allocation: fixed buffers.
class RowBlock {
 public:
  RowBlock(const Frame2sp& fr, Image* out) : fr_(fr), out_(out) {
    for (auto& h : hv_) h.id = PatchId::None();
  }
  void Add(int x, int y, const geometry::SphereHit& hit) {
    const int level = PixelLevel(fr_, hit);
    ++hits;
    if ((y != row_y_ || count_ == kRowBuf) && count_ > 0) Flush();
    row_y_ = y;
    xs_[count_] = x;
    lvs_[count_] = level;
    ent_[count_] = hit.entry;
    ext_[count_++] = hit.exit;
  }
  void Finish() {
    if (count_ > 0) Flush();
  }

  int64_t hits = 0, lookups = 0, level_sum = 0;
  int used = -1;

 private:
  static constexpr int kRowBuf = 256;

  void Flush() {
    for (int a = 0; a < count_;) {
      int b = a + 1;
      while (b < count_ && lvs_[b] == lvs_[a]) ++b;
      fr_.loc->LocateBatch(ent_ + a, static_cast<size_t>(b - a), lvs_[a], ids_s_ + a);
      fr_.loc->LocateBatch(ext_ + a, static_cast<size_t>(b - a), lvs_[a], ids_e_ + a);
      a = b;
    }
    for (int i = 0; i < count_; ++i) {
      PatchId s = ids_s_[i], e = ids_e_[i];
      const int level = HeldLevel(lvs_[i], &s, &e);
      level_sum += level;
      if (level > used) used = level;
      Shade(xs_[i], row_y_, level, ent_[i], ext_[i], s, e);
    }
    count_ = 0;
  }

  // A pair not held at the lookup level (a chunk of a deeper level not
  // received yet) is drawn at the deepest level it holds: its patches'
  // ancestors there, so the linear kernel interpolates between that level's
  // patch centres (the frame of the levels held, not that level's nodes as
  // blocks on the finer level's geometry). The constant kernel's node is the
  // same either way. Returns the level drawn.
  int HeldLevel(int level, PatchId* s, PatchId* e) const {
    if (s->is_none() || e->is_none()) return level;
    const int held = fr_.pair_depth[s->face() * model::kTopFaces2sp + e->face()];
    if (held >= level) return level;
    const int up = level - std::max(held, 0);
    for (int k = 0; k < up; ++k) {
      *s = s->Parent();
      *e = e->Parent();
    }
    return level - up;
  }

  // A pixel's colour from its line's two patches.
  void Shade(int x, int y, int level, const glm::dvec3& entry, const glm::dvec3& exit, PatchId s, PatchId e) {
    float* px = out_->at(x, y);
    if (s.is_none() || e.is_none()) return;
    const float* lut = fr_.lut;
    if (!fr_.linear) {
      // The last lookup (Lookup is a pure function of its arguments):
      // neighbouring pixels often name the same line.
      if (s != last_s_ || e != last_e_ || level != last_level_) {
        last_rgb_ = fr_.m->Lookup(s, e, level);
        last_s_ = s;
        last_e_ = e;
        last_level_ = level;
      }
      ++lookups;
      px[0] = lut[last_rgb_ & 255];
      px[1] = lut[(last_rgb_ >> 8) & 255];
      px[2] = lut[(last_rgb_ >> 16) & 255];
      return;
    }
    const Locator& loc = *fr_.loc;
    PatchId vs[3], ve[3];
    double ws[3], we[3];
    DualSamples(loc, entry, level, s, loc.CornersOf(s), &hv_[0], vs, ws);
    DualSamples(loc, exit, level, e, loc.CornersOf(e), &hv_[3], ve, we);
    float r = 0, g = 0, b = 0;
    for (int i = 0; i < 3; ++i) {
      if (ws[i] == 0) continue;
      for (int j = 0; j < 3; ++j) {
        float w = static_cast<float>(ws[i] * we[j]);
        if (w == 0) continue;
        uint32_t rgb = fr_.m->Lookup(vs[i], ve[j], level);
        ++lookups;
        r += w * lut[rgb & 255];
        g += w * lut[(rgb >> 8) & 255];
        b += w * lut[(rgb >> 16) & 255];
      }
    }
    px[0] = r;
    px[1] = g;
    px[2] = b;
  }

  const Frame2sp& fr_;
  Image* out_;
  Locator::Hint hv_[6];
  PatchId last_s_ = PatchId::None(), last_e_ = PatchId::None();
  int last_level_ = -1;
  uint32_t last_rgb_ = 0;
  glm::dvec3 ent_[kRowBuf], ext_[kRowBuf];
  PatchId ids_s_[kRowBuf], ids_e_[kRowBuf];
  int xs_[kRowBuf], lvs_[kRowBuf];
  int row_y_ = -1, count_ = 0;
};

}  // namespace

void TwoSphereRenderer::Render(const Camera& cam, const TwoSphereRenderOptions& o, Image* out,
                               TwoSphereRenderStats* stats) const {
  if (out->width != cam.width || out->height != cam.height || out->rgb.size() != size_t{3} * cam.width * cam.height)
    *out = Image(cam.width, cam.height);
  const uint32_t bg = model_.background_rgb;
  const float bgr = lut_[bg & 255], bgg = lut_[(bg >> 8) & 255], bgb = lut_[(bg >> 16) & 255];
  auto fill_background = [&](size_t begin, size_t end) {
    float* p = out->rgb.data();
    for (size_t i = begin; i < end; ++i) {
      p[3 * i] = bgr;
      p[3 * i + 1] = bgg;
      p[3 * i + 2] = bgb;
    }
  };
  TwoSphereRenderStats st;
  int deepest = model_.levels_held() - 1;
  if (o.levels >= 0) deepest = std::min(deepest, o.levels - 1);
  if (model_.levels.empty() || deepest < 0) {  // nothing held (or zero levels asked)
    fill_background(0, out->pixel_count());
    if (stats) *stats = st;
    return;
  }
  deepest = std::min(deepest, locator_->max_level());
  const geometry::SphereRaster raster(cam);
  const Camera::Frame& f = raster.frame();
  Frame2sp fr;
  fr.m = &model_;
  fr.loc = locator_.get();
  fr.lut = lut_.data();
  fr.eye = cam.eye;
  fr.deepest = deepest;
  fr.prefilter = o.prefilter;
  fr.linear = o.kernel == TwoSphereKernel::kLinear;
  fr.pixel_angle = 2.0 * f.tan_half_y / cam.height * std::max(o.footprint_scale, 1e-6);
  fr.log2_edge0 = std::log2(edge0_);
  // Footprints at most this give level >= deepest in PixelLevel's formula
  // (with a 1e-6 relative margin, far above its rounding): no log2 needed.
  fr.fp_deepest = std::exp2(fr.log2_edge0 + 0.5 - deepest) * (1.0 - 1e-6);
  fr.fp_fast = fr.fp_deepest * (1.0 - 1e-6);
  fr.pair_depth = pair_depth_.data();
  std::atomic<int64_t> hit_total{0}, lookup_total{0}, level_sum_total{0};
  std::atomic<int> deepest_used{-1};
  constexpr int kRowsPerBlock = 4;
  ParallelForBlocks(cam.height, kRowsPerBlock, o.threads, [&](int64_t y0, int64_t y1) {
    fill_background(static_cast<size_t>(y0) * cam.width, static_cast<size_t>(y1) * cam.width);
    RowBlock rows(fr, out);
    raster.Run([&](int x, int y, const geometry::SphereHit& hit) { rows.Add(x, y, hit); }, static_cast<int>(y0),
               static_cast<int>(y1));
    rows.Finish();
    hit_total += rows.hits;
    lookup_total += rows.lookups;
    level_sum_total += rows.level_sum;
    int cur = deepest_used.load();
    while (rows.used > cur && !deepest_used.compare_exchange_weak(cur, rows.used)) {
    }
  });
  st.pixels_hit = hit_total.load();
  st.lookups = lookup_total.load();
  st.mean_level = st.pixels_hit ? static_cast<double>(level_sum_total.load()) / st.pixels_hit : 0;
  st.deepest_level = deepest_used.load();
  if (stats) *stats = st;
}

}  // namespace lf
