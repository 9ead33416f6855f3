// SPP model and pencil chunk codec: see spp_model.h.
#include "common/model/spp_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>

#include "common/codec/image_codec.h"
#include "common/codec/lossy_image.h"

namespace lf::model {

using geometry::Generator;
using geometry::PatchId;

const char* SppPlaneName(SppPlane p) {
  switch (p) {
    case SppPlane::kCenter: return "center";
    case SppPlane::kFit: return "fit";
    case SppPlane::kDepth: return "depth";
    case SppPlane::kMulti: return "multi";
  }
  return "unknown";
}

std::optional<SppPlane> ParseSppPlane(std::string_view n) {
  if (n == "center" || n == "centre") return SppPlane::kCenter;
  if (n == "fit") return SppPlane::kFit;
  if (n == "depth") return SppPlane::kDepth;
  if (n == "multi") return SppPlane::kMulti;
  return std::nullopt;
}

glm::dvec3 SppDirection(PatchId id) {
  return geometry::Centre(geometry::PatchCorners(Generator::kSPP, id));
}

double SppAngularBoundDeg(int level) {
  double worst = 0;
  std::function<void(const geometry::Corners&, int)> walk = [&](const geometry::Corners& c, int l) {
    if (l == level) {
      worst = std::max(worst, geometry::AngularRadius(c));
      return;
    }
    for (const auto& ch : geometry::ChildCorners(c)) walk(ch, l + 1);
  };
  for (int f = 0; f < 20; ++f) walk(geometry::TopCorners(Generator::kSPP, f), 0);
  return worst * 180.0 / M_PI;
}

namespace {

// ---- little-endian byte helpers --------------------------------------------
class Writer {
 public:
  explicit Writer(std::vector<uint8_t>* out) : out_(out) {}
  void U8(uint8_t v) { out_->push_back(v); }
  void U32(uint32_t v) {
    for (int i = 0; i < 4; ++i) out_->push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void U64(uint64_t v) {
    for (int i = 0; i < 8; ++i) out_->push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void F64(double d) {
    uint64_t v;
    std::memcpy(&v, &d, 8);
    U64(v);
  }
  void Blob(const std::vector<uint8_t>& b) {
    U32(static_cast<uint32_t>(b.size()));
    out_->insert(out_->end(), b.begin(), b.end());
  }

 private:
  std::vector<uint8_t>* out_;
};

class Reader {
 public:
  Reader(std::span<const uint8_t> b, std::string ctx) : b_(b), ctx_(std::move(ctx)) {}
  Status Need(size_t n, const char* what) {
    if (b_.size() - pos_ < n)
      return Status::Corruption(ctx_ + ": truncated at " + what + " (offset " + std::to_string(pos_) + ", need " +
                                std::to_string(n) + " bytes, " + std::to_string(b_.size() - pos_) + " left)");
    return Status::Ok();
  }
  StatusOr<uint8_t> U8(const char* what) {
    LF_RETURN_IF_ERROR(Need(1, what));
    return b_[pos_++];
  }
  StatusOr<uint32_t> U32(const char* what) { return Little<uint32_t>(what); }
  StatusOr<uint64_t> U64(const char* what) { return Little<uint64_t>(what); }
  StatusOr<double> F64(const char* what) {
    LF_ASSIGN_OR_RETURN(uint64_t v, U64(what));
    double d;
    std::memcpy(&d, &v, 8);
    if (!std::isfinite(d)) return Status::Corruption(ctx_ + ": " + what + " is not finite");
    return d;
  }
  StatusOr<std::span<const uint8_t>> Blob(const char* what) {
    LF_ASSIGN_OR_RETURN(uint32_t n, U32(what));
    LF_RETURN_IF_ERROR(Need(n, what));
    auto s = b_.subspan(pos_, n);
    pos_ += n;
    return s;
  }
  size_t remaining() const { return b_.size() - pos_; }
  const std::string& ctx() const { return ctx_; }

 private:
  template <typename T>
  StatusOr<T> Little(const char* what) {
    LF_RETURN_IF_ERROR(Need(sizeof(T), what));
    T v = 0;
    for (size_t i = 0; i < sizeof(T); ++i) v |= T{b_[pos_ + i]} << (8 * i);
    pos_ += sizeof(T);
    return v;
  }

  std::span<const uint8_t> b_;
  size_t pos_ = 0;
  std::string ctx_;
};

inline uint8_t Round8(double v) {
  v = std::floor(v + 0.5);
  return static_cast<uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
}

std::string PencilName(PatchId id) {
  return "pencil " + std::to_string(id.id()) + " (level " + std::to_string(id.level()) + ")";
}

}  // namespace

namespace {
// The warp of WarpPrediction; valid (optional, width*height) gets 1 where the
// texel was predicted.
void Warp(const SppPencil& parent, int layer, const SppFrame& cf, const SppLayer& cl, uint8_t* out,
          uint8_t* valid, bool occlusion_test = false, bool bilinear = false) {
  const SppFrame& pf = parent.frame;
  const SppLayer& pl = parent.layers[layer];
  const int pw = static_cast<int>(pf.width), ph = static_cast<int>(pf.height);
  const double inv = 1.0 / pf.texel;
  const bool depth = !cl.depth.empty();
  for (uint32_t j = 0; j < cf.height; ++j) {
    const double t = cf.t0 + (j + 0.5) * cf.texel;
    for (uint32_t i = 0; i < cf.width; ++i) {
      const size_t k = static_cast<size_t>(j) * cf.width + i;
      uint8_t* o = out + 3 * k;
      if (valid) valid[k] = 0;
      if (!cl.stencil[k]) {
        o[0] = o[1] = o[2] = 0;
        continue;
      }
      const double s = cf.s0 + (i + 0.5) * cf.texel;
      const double z = depth ? static_cast<double>(cl.depth[k]) : cl.ProxyZ(s, t);
      const glm::dvec3 x = s * cf.axis_s + t * cf.axis_t + z * cf.dir;
      double fi = (glm::dot(x, pf.axis_s) - pf.s0) * inv - 0.5;
      double fj = (glm::dot(x, pf.axis_t) - pf.t0) * inv - 0.5;
      // Nearest texel: keeps the sharp edges of the parent's image (bilinear
      // blurs them and the residual pays for it at every edge).
      fi = std::clamp(fi, -1.0, static_cast<double>(pw));
      fj = std::clamp(fj, -1.0, static_cast<double>(ph));
      int ii = static_cast<int>(std::floor(fi + 0.5)), jj = static_cast<int>(std::floor(fj + 0.5));
      ii = std::clamp(ii, 0, pw - 1);
      jj = std::clamp(jj, 0, ph - 1);
      size_t pk = static_cast<size_t>(jj) * pw + ii;
      if (!pl.stencil[pk]) {  // the parent saw nothing there: no prediction
        o[0] = o[1] = o[2] = 0;
        continue;
      }
      if (occlusion_test && !pl.depth.empty()) {
        // The parent saw a nearer surface there: this point is hidden from it.
        const double zp = glm::dot(x, parent.frame.dir);
        if (static_cast<double>(pl.depth[pk]) - zp > 2.0 * pf.texel) {
          o[0] = o[1] = o[2] = 0;
          continue;
        }
      }
      if (bilinear) {
        int i0 = static_cast<int>(std::floor(fi)), j0 = static_cast<int>(std::floor(fj));
        double ax = fi - i0, ay = fj - j0, acc[3] = {0, 0, 0}, wsum = 0;
        for (int dj = 0; dj < 2; ++dj)
          for (int di = 0; di < 2; ++di) {
            int qi = std::clamp(i0 + di, 0, pw - 1), qj = std::clamp(j0 + dj, 0, ph - 1);
            size_t q = static_cast<size_t>(qj) * pw + qi;
            if (!pl.stencil[q]) continue;
            if (!pl.depth.empty() && std::abs(static_cast<double>(pl.depth[q] - pl.depth[pk])) > 2.0 * pf.texel) continue;
            double wgt = (di ? ax : 1 - ax) * (dj ? ay : 1 - ay);
            for (int c = 0; c < 3; ++c) acc[c] += wgt * pl.rgb[3 * q + c];
            wsum += wgt;
          }
        if (wsum > 1e-9) {
          for (int c = 0; c < 3; ++c) o[c] = Round8(acc[c] / wsum);
          if (valid) valid[k] = 1;
          continue;
        }
      }
      const uint8_t* src = &pl.rgb[3 * pk];
      o[0] = src[0];
      o[1] = src[1];
      o[2] = src[2];
      if (valid) valid[k] = 1;
    }
  }
}
}  // namespace

void WarpPrediction(const SppPencil& parent, int layer, const SppFrame& cf, const SppLayer& cl, uint8_t* out) {
  Warp(parent, layer, cf, cl, out, nullptr);
}

void WarpPredictionDense(const SppPencil& parent, int layer, const SppFrame& cf, const SppLayer& cl, uint8_t* out) {
  std::vector<uint8_t> valid(cf.texels());
  Warp(parent, layer, cf, cl, out, valid.data(), /*occlusion_test=*/true, /*bilinear=*/true);
  codec::FillUncovered(out, valid.data(), cf.width, cf.height);
}

void WarpDepth(const SppPencil& parent, int layer, const SppFrame& cf, const uint8_t* child_stencil, float* out) {
  const size_t n = cf.texels();
  std::fill(out, out + n, std::numeric_limits<float>::infinity());
  const SppFrame& pf = parent.frame;
  const SppLayer& pl = parent.layers[layer];
  if (pl.depth.size() != pf.texels() || pl.stencil.size() != pf.texels()) return;
  const double inv = 1.0 / cf.texel;
  const int cw = static_cast<int>(cf.width), ch = static_cast<int>(cf.height);
  for (uint32_t j = 0; j < pf.height; ++j) {
    const double t = pf.t0 + (j + 0.5) * pf.texel;
    for (uint32_t i = 0; i < pf.width; ++i) {
      const size_t pk = static_cast<size_t>(j) * pf.width + i;
      if (!pl.stencil[pk] || !std::isfinite(pl.depth[pk])) continue;
      const double s = pf.s0 + (i + 0.5) * pf.texel;
      const glm::dvec3 x = s * pf.axis_s + t * pf.axis_t + static_cast<double>(pl.depth[pk]) * pf.dir;
      const double fi = (glm::dot(x, cf.axis_s) - cf.s0) * inv - 0.5;
      const double fj = (glm::dot(x, cf.axis_t) - cf.t0) * inv - 0.5;
      if (!(fi > -0.5 && fi < cw - 0.5 && fj > -0.5 && fj < ch - 0.5)) continue;
      const int ii = static_cast<int>(std::floor(fi + 0.5)), jj = static_cast<int>(std::floor(fj + 0.5));
      const size_t k = static_cast<size_t>(jj) * cf.width + static_cast<size_t>(ii);
      if (!child_stencil[k]) continue;
      const float z = static_cast<float>(glm::dot(x, cf.dir));
      if (!std::isfinite(out[k]) || z > out[k]) out[k] = z;  // the nearest surface (z towards the viewer)
    }
  }
}

void WarpCoverage(const SppPencil& parent, int layer, const SppFrame& cf, uint8_t* out) {
  constexpr int kSamples = 3;  // per parent texel side
  const size_t n = cf.texels();
  std::fill(out, out + n, 0);
  const SppFrame& pf = parent.frame;
  const SppLayer& pl = parent.layers[layer];
  const bool depth = !pl.depth.empty();
  if (pl.stencil.size() != pf.texels() || (depth && pl.depth.size() != pf.texels())) return;
  const double inv = 1.0 / cf.texel;
  const int cw = static_cast<int>(cf.width), ch = static_cast<int>(cf.height);
  for (uint32_t j = 0; j < pf.height; ++j)
    for (uint32_t i = 0; i < pf.width; ++i) {
      const size_t pk = static_cast<size_t>(j) * pf.width + i;
      if (!pl.stencil[pk] || (depth && !std::isfinite(pl.depth[pk]))) continue;
      for (int sj = 0; sj < kSamples; ++sj)
        for (int si = 0; si < kSamples; ++si) {
          const double s = pf.s0 + (i + (si + 0.5) / kSamples) * pf.texel;
          const double t = pf.t0 + (j + (sj + 0.5) / kSamples) * pf.texel;
          const double z = depth ? static_cast<double>(pl.depth[pk]) : pl.ProxyZ(s, t);
          const glm::dvec3 x = s * pf.axis_s + t * pf.axis_t + z * pf.dir;
          const double fi = (glm::dot(x, cf.axis_s) - cf.s0) * inv - 0.5;
          const double fj = (glm::dot(x, cf.axis_t) - cf.t0) * inv - 0.5;
          if (!(fi > -0.5 && fi < cw - 0.5 && fj > -0.5 && fj < ch - 0.5)) continue;
          const int ii = static_cast<int>(std::floor(fi + 0.5)), jj = static_cast<int>(std::floor(fj + 0.5));
          out[static_cast<size_t>(jj) * cf.width + static_cast<size_t>(ii)] = 1;
        }
    }
}

namespace {

// The rate target's choice for one layer: the cheapest coding whose covered
// PSNR reaches `target`. pred: the dense warp prediction (null: no parent).
struct TargetChoice {
  uint8_t coding = 0;
  std::vector<uint8_t> blob;
  int quality = 0;  // the search quality (64 - AV1 cq) of codings 2 and 5
  std::vector<uint8_t> rgb;  // the decoded image of codings 2, 5 and 6 (else empty)
};

// Lossy quality search (AV1 blobs): the lowest quality in 1..64 whose decoded
// image (through `finish`, which turns the decoded blob into the image) reaches
// the target, found by a secant search on PSNR(quality) from `hint` (the parent's
// choice; 0 = none): the first step assumes kAv1DbPerQuality, later ones
// interpolate the two nearest trials on either side, every trial narrows the
// bracket [lo, hi] of untested qualities, and the search stops once a passing
// quality is known and kMaxLossyTrials trials were made (the last quality is
// then at most a few steps above the lowest). Gives up early when a failing
// quality already costs `bound` bytes or more (every higher quality costs at
// least about as much). Returns false when no quality reaches the target
// within the bound.
constexpr int kMaxLossyTrials = 3;
// The rate target's colour codec: AV1 4:4:4 (common/codec/lossy_image.h).
// Images on their own are searched at kTargetAv1SearchSpeed; the chosen cq is
// then encoded once more at kTargetAv1FinalSpeed (at the same cq about the
// same PSNR and ~10% fewer bytes, at ~4x the time; docs/spp-compression.md),
// kept when it still reaches the target and is smaller. Residuals against the
// warped parent are searched at kTargetAv1ResidualSpeed and not re-encoded:
// on residuals the fast speeds lose far more (truck, level 1, 256 texels, at
// 36 dB: speed 8 needs 1.9x the bytes of speed 7), so a speed-8 search picks a
// cq that the slower speed overshoots by ~2.5 dB. The search's "quality" is
// 64 - cq (1..64, higher is better), about 0.42 dB per step on the truck.
constexpr int kTargetAv1SearchSpeed = 8;
constexpr int kTargetAv1FinalSpeed = 7;
constexpr int kTargetAv1ResidualSpeed = 7;
constexpr double kAv1DbPerQuality = 0.42;
constexpr int kAv1MaxQuality = codec::kAv1MaxCq + 1;
template <typename Finish>
StatusOr<bool> SearchLossy(const uint8_t* src, const uint8_t* mask, const uint8_t* truth, uint32_t w, uint32_t h,
                          double target, size_t bound, int hint, int search_speed, Finish&& finish,
                          std::vector<uint8_t>* best, int* best_q, std::vector<uint8_t>* best_image) {
  const size_t n = static_cast<size_t>(w) * h;
  const int max_q = kAv1MaxQuality;
  const double db_per_q = kAv1DbPerQuality;
  // The don't-care fill of the uncovered texels, made once for every trial
  // (EncodeAv1Image would make the same fill per call).
  std::vector<uint8_t> filled(src, src + 3 * n);
  codec::FillUncovered(filled.data(), mask, w, h);
  // One encoder for every trial of this search (its set-up paid once; the
  // sequence of encodes depends on this image alone, so the bytes do not
  // depend on the thread count); each encode hands back the decoded image.
  LF_ASSIGN_OR_RETURN(std::unique_ptr<codec::Av1Encoder> encoder, codec::Av1Encoder::Create(w, h));
  std::vector<uint8_t> dec;
  auto encode = [&](int q, int speed) { return encoder->Encode(filled.data(), kAv1MaxQuality - q, speed, &dec, mask); };
  int lo = 1, hi = max_q;  // untested qualities that may still be the answer
  bool found = false;
  int trials = 0;
  // Nearest trials below (failing) and above (passing) the target.
  int q_fail = 0, q_pass = 0;
  double p_fail = 0, p_pass = 0;
  std::vector<uint8_t> image(3 * n);
  int q = std::clamp(hint > 0 ? hint : 34, 1, max_q);
  while (lo <= hi && !(found && trials >= kMaxLossyTrials)) {
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> blob, encode(q, search_speed));
    finish(dec.data(), image.data());
    ++trials;
    const double p = std::min(codec::CoveredPsnr(truth, image.data(), mask, n), 99.0);
    if (p >= target) {
      if (blob.size() < bound) {
        *best = std::move(blob);
        bound = best->size();
        *best_q = q;
        *best_image = image;
        found = true;
      }
      hi = q - 1;
      q_pass = q;
      p_pass = p;
    } else {
      if (blob.size() >= bound) break;
      lo = q + 1;
      q_fail = q;
      p_fail = p;
    }
    if (lo > hi) break;
    double next;
    if (q_pass && q_fail && p_pass > p_fail)
      next = q_fail + (target - p_fail) * (q_pass - q_fail) / (p_pass - p_fail);
    else
      next = q + (target - p) / db_per_q;
    q = std::clamp(static_cast<int>(std::ceil(next - 1e-9)), lo, hi);
  }
  if (found && kTargetAv1FinalSpeed < search_speed) {  // slower (lower) speeds only
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> blob, encode(*best_q, kTargetAv1FinalSpeed));
    if (blob.size() < best->size()) {
      finish(dec.data(), image.data());
      if (codec::CoveredPsnr(truth, image.data(), mask, n) >= target) {
        *best = std::move(blob);
        *best_image = image;
      }
    }
  }
  return found;
}

// High-frequency energy of an image over the covered texels: the mean squared
// difference from the median edge predictor of its neighbours (a cheap proxy
// for what WebP spends on it).
double HighFrequencyEnergy(const uint8_t* rgb, const uint8_t* mask, uint32_t w, uint32_t h) {
  double sum = 0;
  size_t count = 0;
  for (uint32_t j = 1; j < h; ++j)
    for (uint32_t i = 1; i < w; ++i) {
      const size_t k = static_cast<size_t>(j) * w + i;
      if (!mask[k] || !mask[k - 1] || !mask[k - w] || !mask[k - w - 1]) continue;
      for (int c = 0; c < 3; ++c) {
        const int a = rgb[3 * (k - 1) + c], b = rgb[3 * (k - w) + c], cc = rgb[3 * (k - w - 1) + c];
        int pred = cc >= std::max(a, b) ? std::min(a, b) : (cc <= std::min(a, b) ? std::max(a, b) : a + b - cc);
        const double d = rgb[3 * k + c] - pred;
        sum += d * d;
      }
      ++count;
    }
  return count ? sum / count : 0.0;
}

// Near-lossless search: the largest max error in 1..32 reaching the target,
// on reconstructions alone (no entropy coding), from the error a uniform
// quantiser of step 2d+1 would cause (MSE d(d+1)/3) and then by single steps;
// only the chosen error is coded, and it is the choice if under `bound`.
StatusOr<bool> SearchNear(const uint8_t* rgb, const uint8_t* mask, uint32_t w, uint32_t h, double target,
                          int zstd_level, const uint8_t* pred, size_t bound, std::vector<uint8_t>* best) {
  if (w > codec::kMaxLossySide || h > codec::kMaxLossySide) return false;
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<uint8_t> rec(3 * n);
  auto passes = [&](int d) {
    codec::NearLosslessReconstruction(rgb, mask, w, h, d, pred, rec.data());
    return codec::CoveredPsnr(rgb, rec.data(), mask, n) >= target;
  };
  const double mse = 255.0 * 255.0 * std::pow(10.0, -target / 10.0);
  int d = 1;
  while (d < 32 && (d + 1) * (d + 2) / 3.0 <= mse) ++d;
  int good = 0;
  if (passes(d)) {
    good = d;
    while (good < 32 && passes(good + 1)) ++good;
  } else {
    while (--d >= 1)
      if (passes(d)) {
        good = d;
        break;
      }
  }
  if (good == 0) return false;
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> blob, codec::EncodeNearLosslessImage(rgb, mask, w, h, good, zstd_level, pred));
  if (blob.size() >= bound) return false;
  *best = std::move(blob);
  return true;
}

// The rate target's depth bound for one layer (texels; 0 = lossless). A depth
// error of e texels along the pencil's direction moves the surface point a
// view at angle theta from that direction sees by e * tan(theta) texels
// sideways, changing its colour by about grad(I) . shift. With e uniform in
// [-E, E] (the quantiser's error), the shift's direction random against the
// gradient (mean cos^2 = 1/2) and theta up to the pencil's angular radius R,
// the expected squared colour error is at most g2 * tan^2(R) * E^2 / 6, g2 the
// mean |grad I|^2 (8-bit units, per channel) over covered texels. The largest
// ladder bound whose error stays within kSppDepthErrorShare of the target's
// squared error is chosen, and never less than the largest bound whose shift
// E * tan(R) is at most kSppDepthShiftFloor texels (half a texel: the
// renderer's bilinear resampling of the image blurs over a texel anyway, and
// measured on the truck, level 3, doubling E from the quarter-texel floor
// moved the rendered PSNR by less than 0.05 dB while the depth shrank 40%);
// *mse gets its error.
double ChooseDepthError(const SppLayer& l, const SppFrame& f, double radius, double target, double* mse) {
  const int w = static_cast<int>(f.width), h = static_cast<int>(f.height);
  double g2 = 0;
  size_t covered = 0;
  auto at = [&](int i, int j, size_t k0, int c) -> double {
    i = std::clamp(i, 0, w - 1);
    j = std::clamp(j, 0, h - 1);
    size_t k = static_cast<size_t>(j) * w + i;
    return l.stencil[k] ? l.rgb[3 * k + c] : l.rgb[3 * k0 + c];
  };
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      size_t k = static_cast<size_t>(j) * w + i;
      if (!l.stencil[k]) continue;
      ++covered;
      for (int c = 0; c < 3; ++c) {
        double gx = 0.5 * (at(i + 1, j, k, c) - at(i - 1, j, k, c));
        double gy = 0.5 * (at(i, j + 1, k, c) - at(i, j - 1, k, c));
        g2 += (gx * gx + gy * gy) / 3.0;
      }
    }
  *mse = 0;
  if (covered == 0) return kSppDepthLadder.back();
  g2 /= static_cast<double>(covered);
  const double t = std::tan(radius);
  const double budget = kSppDepthErrorShare * 255.0 * 255.0 * std::pow(10.0, -target / 10.0);
  double best = 0;
  for (double e : kSppDepthLadder) {
    const double m = g2 * t * t * e * e / 6.0;
    if (m <= budget || e * t <= kSppDepthShiftFloor) {
      best = e;
      *mse = std::min(m, budget);
    }
  }
  return best;
}

// Children (dense != null): skip when the warp alone reaches the target;
// otherwise one WebP family, the lossy residual (5) when its high-frequency
// energy is below the image's, else the image on its own (2), and the other
// family only when the first finds nothing; near-lossless (4, 3) only when no
// WebP coding reaches the target. Roots: WebP (2), then near-lossless (3)
// within its bytes. `hint`: the parent's WebP quality (0: none).
StatusOr<TargetChoice> ChooseForTarget(const SppLayer& l, const SppFrame& f, const uint8_t* dense,
                                       const uint8_t* warp_pred, double target, int zstd_level, int hint) {
  const size_t n = f.texels();
  const uint8_t* rgb = l.rgb.data();
  const uint8_t* mask = l.stencil.data();
  TargetChoice best;
  size_t bound = SIZE_MAX;
  std::vector<uint8_t> blob, img;
  int q = 0;
  // A search that found a blob under `bound` makes it the choice.
  auto adopt = [&](bool found, uint8_t coding) {
    if (!found) return;
    best.coding = coding;
    best.blob = std::move(blob);
    best.quality = coding == 2 || coding == 5 ? q : 0;
    if (coding == 2 || coding == 5) best.rgb = std::move(img);
    else best.rgb.clear();
    bound = best.blob.size();
  };
  auto copy = [&](const uint8_t* dec, uint8_t* out) { std::memcpy(out, dec, 3 * n); };
  if (dense) {
    std::vector<uint8_t> skip(3 * n);
    codec::AddLossyResidual(std::vector<uint8_t>(3 * n, 128).data(), dense, mask, n, skip.data());
    if (codec::CoveredPsnr(rgb, skip.data(), mask, n) >= target) {
      best.coding = 6;
      best.rgb = std::move(skip);
      return best;
    }
    std::vector<uint8_t> residual(3 * n);
    codec::MakeLossyResidual(rgb, dense, mask, n, residual.data());
    auto add = [&](const uint8_t* dec, uint8_t* out) { codec::AddLossyResidual(dec, dense, mask, n, out); };
    const bool residual_first =
        HighFrequencyEnergy(residual.data(), mask, f.width, f.height) < HighFrequencyEnergy(rgb, mask, f.width, f.height);
    // The residual is clamped to 0..255, so where the parent's warp is far off
    // even the exact residual misses: its reconstruction is the best any
    // decoded residual gives (per texel), and when that misses the target no
    // quality does, and the residual search is left out (it would fail after
    // its costliest, highest-quality trials).
    add(residual.data(), skip.data());
    const bool residual_reachable = codec::CoveredPsnr(rgb, skip.data(), mask, n) >= target;
    for (int pass = 0; pass < 2 && bound == SIZE_MAX; ++pass) {
      if (residual_first == (pass == 0)) {
        if (!residual_reachable) continue;
        LF_ASSIGN_OR_RETURN(bool ok, SearchLossy(residual.data(), mask, rgb, f.width, f.height, target, bound, hint,
                                                kTargetAv1ResidualSpeed, add, &blob, &q, &img));
        adopt(ok, 5);
      } else {
        LF_ASSIGN_OR_RETURN(bool ok, SearchLossy(rgb, mask, rgb, f.width, f.height, target, bound, hint,
                                                kTargetAv1SearchSpeed, copy, &blob, &q, &img));
        adopt(ok, 2);
      }
    }
    if (bound == SIZE_MAX) {
      LF_ASSIGN_OR_RETURN(bool ok, SearchNear(rgb, mask, f.width, f.height, target, zstd_level, warp_pred, bound, &blob));
      adopt(ok, 4);
      LF_ASSIGN_OR_RETURN(ok, SearchNear(rgb, mask, f.width, f.height, target, zstd_level, nullptr, bound, &blob));
      adopt(ok, 3);
    }
  } else {
    LF_ASSIGN_OR_RETURN(bool ok, SearchLossy(rgb, mask, rgb, f.width, f.height, target, bound, hint,
                                                kTargetAv1SearchSpeed, copy, &blob, &q, &img));
    adopt(ok, 2);
    LF_ASSIGN_OR_RETURN(ok, SearchNear(rgb, mask, f.width, f.height, target, zstd_level, nullptr, bound, &blob));
    adopt(ok, 3);
  }
  if (bound == SIZE_MAX) best.coding = 0;  // nothing lossy reaches it: the caller codes losslessly
  return best;
}

}  // namespace

namespace {

// The settings of one EncodeSppChunk call, checked (CheckEncodeArgs).
struct EncodeArgs {
  const SppPencil* parent;
  bool has_depth, warp;
  int zstd_level, quality, max_error;
  double target_psnr, depth_error;
  int quality_hint;
  bool target = false, depth_auto = false, lossy = false;
  bool use_warp = false;    // colour predicted from the warped (decoded) parent
  bool depth_warp = false;  // bounded depth predicted from the parent's warped depth (coding 3)
  bool stencil_warp = false;  // stencil predicted from the parent's WarpCoverage (type 13, flag 1)
  double radius = 0;        // the pencil's angular radius
  double colour_blend_db = kSppColourBlendDb;
};

Status CheckEncodeArgs(const SppPencil& p, const std::string& ctx, EncodeArgs* a) {
  const SppFrame& f = p.frame;
  if (f.width == 0 || f.height == 0 || f.width > kSppMaxResolution || f.height > kSppMaxResolution)
    return Status::InvalidArgument(ctx + ": image size out of range");
  if (p.layers.empty() || p.layers.size() > kSppMaxLayers)
    return Status::InvalidArgument(ctx + ": layer count out of range");
  if (a->quality < 0 || a->quality > 100) return Status::InvalidArgument(ctx + ": quality outside 0..100");
  if (a->max_error < 0 || a->max_error > 32) return Status::InvalidArgument(ctx + ": max error outside 0..32");
  if (a->quality > 0 && a->max_error > 0)
    return Status::InvalidArgument(ctx + ": quality and max error are exclusive");
  a->target = a->target_psnr != 0;
  if (!(a->colour_blend_db >= 0) || !(a->colour_blend_db <= kSppMaxColourBlendDb))
    return Status::InvalidArgument(ctx + ": colour blend allowance outside 0..10 dB");
  if (a->target && (!(a->target_psnr >= kSppMinTargetPsnr) || !(a->target_psnr <= kSppMaxTargetPsnr)))
    return Status::InvalidArgument(ctx + ": target PSNR outside 20..60 dB");
  if (a->target && (a->quality > 0 || a->max_error > 0))
    return Status::InvalidArgument(ctx + ": target PSNR excludes quality and max error");
  a->depth_auto = a->depth_error == kSppDepthAuto;
  if (a->depth_auto && !a->target)
    return Status::InvalidArgument(ctx + ": automatic depth bound needs a target PSNR");
  if (!a->depth_auto && !(a->depth_error >= 0 && a->depth_error <= kSppMaxDepthError))
    return Status::InvalidArgument(ctx + ": depth max error outside 0..8 texels");
  a->radius = geometry::AngularRadius(geometry::PatchCorners(Generator::kSPP, p.id));
  a->lossy = a->quality > 0 || a->max_error > 0;
  const bool has_parent = a->warp && a->parent != nullptr && a->parent->layers.size() == p.layers.size();
  // Near-lossless and rate-target children may be predicted from the warped
  // parent too: the caller then passes the parent as the decoder will see it
  // (reconstructed).
  a->use_warp = (!a->lossy || a->max_error > 0) && has_parent;
  a->depth_warp = has_parent && a->has_depth;
  // The coverage warp needs the parent's depth as decoded: the caller passes
  // the decoded parent with near-lossless colour, a target or bounded depth;
  // without depth the warp uses the (exact) proxy plane.
  a->stencil_warp = has_parent && (!a->has_depth || a->max_error > 0 || a->target || a->depth_error != 0);
  return Status::Ok();
}

// Codes one layer's depth (bounded, warp-predicted when the parent is there,
// or lossless) into *blob and the decoder's depth into decoded->depth;
// returns the colour's share of the target (the target less the depth's
// parallax error when the rate target chooses the bound).
StatusOr<double> EncodeLayerDepth(const SppPencil& p, size_t li, const SppFrame& wf, const EncodeArgs& a,
                                  SppLayer* decoded, std::vector<uint8_t>* blob, SppChunkStats* st) {
  const SppLayer& l = p.layers[li];
  const SppFrame& f = p.frame;
  double colour_target = a.target_psnr;
  double e = a.depth_error, depth_mse = 0;
  if (a.depth_auto) {
    e = ChooseDepthError(l, f, a.radius, a.target_psnr, &depth_mse);
    // The colour gets what the depth's parallax error leaves of the target.
    colour_target = -10.0 * std::log10((255.0 * 255.0 * std::pow(10.0, -a.target_psnr / 10.0) - depth_mse) /
                                       (255.0 * 255.0));
  }
  // New files: the bounded depth range coded, warp-predicted for children.
  const int coding = e > 0 ? (a.depth_warp ? 3 : 2) : 0;
  for (size_t r = 0; r < kSppDepthLadder.size(); ++r)
    if (kSppDepthLadder[r] == e) ++st->depth_error_layers[r];
  std::vector<float> prediction;
  if (coding == 3) {
    prediction.resize(f.texels());
    WarpDepth(*a.parent, static_cast<int>(li), wf, l.stencil.data(), prediction.data());
  }
  codec::EncodedDepth ed;
  if (coding != 0) {
    LF_ASSIGN_OR_RETURN(ed, codec::EncodeDepthBounded(l.depth.data(), l.stencil.data(), f.width, f.height,
                                                      e * f.texel, a.zstd_level, coding,
                                                      prediction.empty() ? nullptr : prediction.data()));
  } else {
    LF_ASSIGN_OR_RETURN(ed, codec::EncodeDepth(l.depth.data(), l.stencil.data(), f.width, f.height, a.zstd_level));
  }
  *blob = std::move(ed.bytes);
  st->depth_max_error = std::max(st->depth_max_error, ed.max_error);
  st->depth_coding_bytes[coding] += blob->size();
  ++st->depth_coding_layers[coding];
  LF_ASSIGN_OR_RETURN(decoded->depth, codec::DecodeDepth(*blob, f.width, f.height, l.stencil.data(),
                                                         prediction.empty() ? nullptr : prediction.data()));
  return colour_target;
}

// One layer's colour: the rate target's choice, or the mode's coding (and the
// residual against the warped parent when smaller). *recon_rgb gets the
// decoded image when the rate target knows it.
struct LayerImage {
  std::vector<uint8_t> blob;
  uint8_t coding = 0;
};
StatusOr<LayerImage> EncodeLayerColour(const SppPencil& p, size_t li, const SppFrame& wf, const EncodeArgs& a,
                                       const SppLayer& decoded, double colour_target, SppChunkStats* st,
                                       std::vector<uint8_t>* recon_rgb) {
  const SppLayer& l = p.layers[li];
  const SppFrame& f = p.frame;
  const size_t n = f.texels();
  LayerImage out;
  if (a.target) {
    std::vector<uint8_t> dense, warp_pred;
    if (a.use_warp) {
      dense.resize(3 * n);
      warp_pred.resize(3 * n);
      WarpPredictionDense(*a.parent, static_cast<int>(li), wf, decoded, dense.data());
      WarpPrediction(*a.parent, static_cast<int>(li), wf, decoded, warp_pred.data());
    }
    LF_ASSIGN_OR_RETURN(TargetChoice tc, ChooseForTarget(l, f, a.use_warp ? dense.data() : nullptr,
                                                         a.use_warp ? warp_pred.data() : nullptr, colour_target,
                                                         a.zstd_level, a.quality_hint));
    if (li == 0) st->webp_quality = tc.quality;
    if (recon_rgb && !tc.rgb.empty()) *recon_rgb = std::move(tc.rgb);
    if (tc.coding != 0) {
      out.blob = std::move(tc.blob);
      out.coding = tc.coding;
      st->image_lossy += out.blob.size();
      if (codec::IsAv1Blob(out.blob)) st->image_av1 += out.blob.size();
      if (out.coding >= 4) ++st->residual_layers;
      return out;
    }
  }
  if (a.max_error > 0) {
    LF_ASSIGN_OR_RETURN(out.blob, codec::EncodeNearLosslessImage(l.rgb.data(), l.stencil.data(), f.width, f.height,
                                                                 a.max_error, a.zstd_level));
    st->image_lossy += out.blob.size();
    out.coding = 3;
  } else if (a.lossy) {
    LF_ASSIGN_OR_RETURN(out.blob,
                        codec::EncodeLossyImage(l.rgb.data(), l.stencil.data(), f.width, f.height, a.quality));
    st->image_lossy += out.blob.size();
    out.coding = 2;
  } else {
    LF_ASSIGN_OR_RETURN(out.blob, codec::EncodeImage(l.rgb.data(), f.width, f.height, 3, a.zstd_level));
    st->image_predictive += out.blob.size();
  }
  if (!a.use_warp) return out;
  std::vector<uint8_t> prediction(3 * n), residual;
  WarpPrediction(*a.parent, static_cast<int>(li), wf, decoded, prediction.data());
  if (a.max_error > 0) {
    LF_ASSIGN_OR_RETURN(residual, codec::EncodeNearLosslessImage(l.rgb.data(), l.stencil.data(), f.width, f.height,
                                                                 a.max_error, a.zstd_level, prediction.data()));
  } else {
    LF_ASSIGN_OR_RETURN(residual,
                        codec::EncodeResidual(l.rgb.data(), prediction.data(), f.width, f.height, 3, a.zstd_level));
  }
  st->image_residual += residual.size();
  if (residual.size() < out.blob.size()) {
    out.blob = std::move(residual);
    out.coding = a.max_error > 0 ? 4 : 1;
    ++st->residual_layers;
  }
  return out;
}

void WriteChunkHead(const SppPencil& p, bool has_depth, Writer* w) {
  const SppFrame& f = p.frame;
  w->U32(kSppChunkMagic);
  w->U8(kSppChunkVersion);
  w->U8(static_cast<uint8_t>(p.layers.size()));
  w->U8(has_depth ? 1 : 0);  // flags
  w->U8(0);
  w->U64(p.id.id());
  for (double v : {f.axis_s.x, f.axis_s.y, f.axis_s.z, f.s0, f.t0, f.texel}) w->F64(v);
  w->U32(f.width);
  w->U32(f.height);
}

}  // namespace

StatusOr<std::vector<uint8_t>> EncodeSppChunk(const SppPencil& p, const SppPencil* parent, bool has_depth,
                                              bool warp, int zstd_level, SppChunkStats* stats, int quality,
                                              int max_error, double target_psnr, double depth_error,
                                              int quality_hint, SppPencil* recon, double colour_blend_db) {
  const SppFrame& f = p.frame;
  const std::string ctx = PencilName(p.id);
  EncodeArgs a{parent, has_depth, warp, zstd_level, quality, max_error, target_psnr, depth_error, quality_hint};
  a.colour_blend_db = colour_blend_db;
  LF_RETURN_IF_ERROR(CheckEncodeArgs(p, ctx, &a));
  const size_t n = f.texels();
  std::vector<uint8_t> out;
  Writer w(&out);
  WriteChunkHead(p, has_depth, &w);
  SppChunkStats st;
  // The frame as the decoder rebuilds it (direction from the id, axis_t from
  // the stored axis_s): the warps must see the decoder's bits.
  SppFrame wf = f;
  wf.dir = SppDirection(p.id);
  wf.axis_t = glm::cross(wf.dir, f.axis_s);
  // The decoder's pencil, when every layer's decoded image is known here.
  bool recon_known = recon != nullptr;
  if (recon) {
    recon->id = p.id;
    recon->frame = wf;
    recon->layers.assign(p.layers.size(), SppLayer{});
  }
  for (size_t li = 0; li < p.layers.size(); ++li) {
    const SppLayer& l = p.layers[li];
    if (l.rgb.size() != 3 * n || l.stencil.size() != n || (has_depth && l.depth.size() != n))
      return Status::InvalidArgument(ctx + ": layer buffers do not match the image size");
    for (size_t k = 0; k < n; ++k)
      if (!l.stencil[k] && (l.rgb[3 * k] | l.rgb[3 * k + 1] | l.rgb[3 * k + 2]))
        return Status::InvalidArgument(ctx + ": uncovered texel with a colour");
    st.raw += 3 * n + (n + 7) / 8 + (has_depth ? 2 * n : 0);
    w.F64(l.z_start);
    for (double c : l.fit) w.F64(c);
    std::vector<uint8_t> coverage;
    if (a.stencil_warp) {
      coverage.resize(n);
      WarpCoverage(*parent, static_cast<int>(li), wf, coverage.data());
    }
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> stencil,
                        codec::EncodeStencilPredicted(l.stencil.data(), coverage.empty() ? nullptr : coverage.data(),
                                                      f.width, f.height));
    std::vector<uint8_t> depth_blob;
    SppLayer decoded;  // what the decoder will see for the warp: stencil, depth, fit
    decoded.fit = l.fit;
    decoded.stencil = l.stencil;
    double colour_target = target_psnr;
    if (has_depth) {
      LF_ASSIGN_OR_RETURN(colour_target, EncodeLayerDepth(p, li, wf, a, &decoded, &depth_blob, &st));
    }
    // The renderer's kernel blends several images' texels: the colour's
    // coding error reaches the rendered result reduced (colour_blend_db).
    if (a.target) colour_target -= a.colour_blend_db;
    LF_ASSIGN_OR_RETURN(LayerImage img, EncodeLayerColour(p, li, wf, a, decoded, colour_target, &st,
                                                          recon ? &recon->layers[li].rgb : nullptr));
    const uint8_t coding = img.coding;
    if (recon) {
      SppLayer& rl = recon->layers[li];
      rl.z_start = l.z_start;
      rl.fit = l.fit;
      rl.stencil = l.stencil;
      rl.depth = decoded.depth;
      if (coding == 0 || coding == 1) rl.rgb = l.rgb;  // lossless
      else if (coding == 3 || coding == 4 || rl.rgb.empty()) recon_known = false;
    }
    st.image_chosen += img.blob.size();
    ++st.coding_layers[coding];
    st.stencil += stencil.size();
    st.depth += depth_blob.size();
    w.U8(coding);
    w.Blob(stencil);
    if (has_depth) w.Blob(depth_blob);
    w.Blob(img.blob);
  }
  st.chunk = out.size();
  if (stats) *stats = st;
  if (recon && !recon_known) {
    LF_ASSIGN_OR_RETURN(*recon, DecodeSppChunk(out, p.id, static_cast<uint32_t>(p.layers.size()), has_depth,
                                               kSppMaxResolution,
                                               a.use_warp || a.depth_warp || a.stencil_warp ? parent : nullptr));
  }
  return out;
}

namespace {

// The chunk's head (magic .. height) checked against what the model expects;
// the pencil's frame rebuilt as the encoder's warps saw it.
Status DecodeChunkHead(Reader& r, PatchId expected, uint32_t layers, bool has_depth, uint32_t max_side,
                       SppPencil* p) {
  const std::string& ctx = r.ctx();
  LF_ASSIGN_OR_RETURN(uint32_t magic, r.U32("magic"));
  if (magic != kSppChunkMagic) return Status::Corruption(ctx + ": bad chunk magic");
  LF_ASSIGN_OR_RETURN(uint8_t version, r.U8("version"));
  if (version != kSppChunkVersion)
    return Status::Corruption(ctx + ": unsupported chunk version " + std::to_string(version));
  LF_ASSIGN_OR_RETURN(uint8_t nl, r.U8("layer count"));
  if (nl != layers)
    return Status::Corruption(ctx + ": " + std::to_string(nl) + " layers, the model has " + std::to_string(layers));
  LF_ASSIGN_OR_RETURN(uint8_t flags, r.U8("flags"));
  if (flags != (has_depth ? 1 : 0)) return Status::Corruption(ctx + ": depth flag disagrees with the model");
  LF_ASSIGN_OR_RETURN(uint8_t reserved, r.U8("reserved"));
  if (reserved != 0) return Status::Corruption(ctx + ": reserved byte is not zero");
  LF_ASSIGN_OR_RETURN(uint64_t id, r.U64("pencil id"));
  if (id != expected.id())
    return Status::Corruption(ctx + ": payload names pencil " + std::to_string(id) + ", the chunk table " +
                              std::to_string(expected.id()));
  p->id = expected;
  SppFrame& f = p->frame;
  f.dir = SppDirection(expected);
  LF_ASSIGN_OR_RETURN(f.axis_s.x, r.F64("axis"));
  LF_ASSIGN_OR_RETURN(f.axis_s.y, r.F64("axis"));
  LF_ASSIGN_OR_RETURN(f.axis_s.z, r.F64("axis"));
  if (std::abs(glm::length(f.axis_s) - 1.0) > 1e-6 || std::abs(glm::dot(f.axis_s, f.dir)) > 1e-6)
    return Status::Corruption(ctx + ": image axis is not a unit vector orthogonal to the direction");
  f.axis_t = glm::cross(f.dir, f.axis_s);
  LF_ASSIGN_OR_RETURN(f.s0, r.F64("origin"));
  LF_ASSIGN_OR_RETURN(f.t0, r.F64("origin"));
  LF_ASSIGN_OR_RETURN(f.texel, r.F64("texel"));
  if (!(f.texel > 0) || f.texel > 4 || std::abs(f.s0) > 4 || std::abs(f.t0) > 4)
    return Status::Corruption(ctx + ": image placement out of range");
  LF_ASSIGN_OR_RETURN(f.width, r.U32("width"));
  LF_ASSIGN_OR_RETURN(f.height, r.U32("height"));
  if (f.width == 0 || f.height == 0 || f.width > max_side || f.height > max_side)
    return Status::Corruption(ctx + ": image size " + std::to_string(f.width) + "x" + std::to_string(f.height) +
                              " out of range (at most " + std::to_string(max_side) + ")");
  p->layers.resize(nl);
  return Status::Ok();
}

bool HasParentLayers(const SppPencil* parent, const SppPencil& p) {
  return parent != nullptr && parent->layers.size() == p.layers.size();
}

// Layer li's stencil and (with depth) depth, the warp-predicted codings from
// the parent.
Status DecodeLayerShape(Reader& r, const SppPencil* parent, uint32_t li, bool has_depth, const std::string& lctx,
                        SppPencil* p) {
  const SppFrame& f = p->frame;
  SppLayer& l = p->layers[li];
  const size_t n = f.texels();
  LF_ASSIGN_OR_RETURN(auto sblob, r.Blob("stencil"));
  std::vector<uint8_t> coverage;
  if (codec::StencilBlobPredicted(sblob)) {
    if (!HasParentLayers(parent, *p))
      return Status::Corruption(lctx + ": warp-predicted stencil but no parent stencil to predict from");
    coverage.resize(n);
    WarpCoverage(*parent, static_cast<int>(li), f, coverage.data());
  }
  auto st = codec::DecodeStencil(sblob, f.width, f.height, coverage.empty() ? nullptr : coverage.data());
  if (!st.ok()) return st.status().WithContext(lctx + ": stencil");
  l.stencil = std::move(st).value();
  if (!has_depth) return Status::Ok();
  LF_ASSIGN_OR_RETURN(auto dblob, r.Blob("depth"));
  std::vector<float> prediction;
  if (codec::DepthBlobCoding(dblob) == 3) {
    if (!HasParentLayers(parent, *p))
      return Status::Corruption(lctx + ": warp-predicted depth but no parent depth to predict from");
    prediction.resize(n);
    WarpDepth(*parent, static_cast<int>(li), f, l.stencil.data(), prediction.data());
  }
  auto d = codec::DecodeDepth(dblob, f.width, f.height, l.stencil.data(),
                              prediction.empty() ? nullptr : prediction.data());
  if (!d.ok()) return d.status().WithContext(lctx + ": depth");
  l.depth = std::move(d).value();
  for (size_t k = 0; k < n; ++k)
    if ((l.stencil[k] != 0) != std::isfinite(l.depth[k]))
      return Status::Corruption(lctx + ": depth and stencil disagree at texel " + std::to_string(k));
  return Status::Ok();
}

// Layer li's colour in image coding `coding` (0..6) from its blob.
Status DecodeLayerImage(std::span<const uint8_t> iblob, uint8_t coding, const SppPencil* parent, uint32_t li,
                        const std::string& lctx, SppPencil* p) {
  const SppFrame& f = p->frame;
  SppLayer& l = p->layers[li];
  const size_t n = f.texels();
  StatusOr<std::vector<uint8_t>> img = std::vector<uint8_t>{};
  if (coding == 5 || coding == 6) {
    if (!HasParentLayers(parent, *p))
      return Status::Corruption(lctx + (coding == 5 ? ": lossy residual image" : ": skipped image") +
                                " but no parent image to predict from");
    if (coding == 6 && !iblob.empty())
      return Status::Corruption(lctx + ": skipped image has a " + std::to_string(iblob.size()) +
                                "-byte blob, expected none");
    std::vector<uint8_t> pred(3 * n);
    WarpPredictionDense(*parent, static_cast<int>(li), f, l, pred.data());
    std::vector<uint8_t> residual;
    if (coding == 5) {
      auto res = codec::DecodeLossyImage(iblob, f.width, f.height, l.stencil.data());
      if (!res.ok()) return res.status().WithContext(lctx + ": image");
      residual = std::move(res).value();
    } else {
      residual.assign(3 * n, 128);
    }
    l.rgb.resize(3 * n);
    codec::AddLossyResidual(residual.data(), pred.data(), l.stencil.data(), n, l.rgb.data());
    return Status::Ok();
  }
  if (coding == 1 || coding == 4) {
    if (!HasParentLayers(parent, *p))
      return Status::Corruption(lctx + (coding == 4 ? ": warp-predicted image" : ": residual-coded image") +
                                " but no parent image to predict from");
    std::vector<uint8_t> pred(3 * n);
    WarpPrediction(*parent, static_cast<int>(li), f, l, pred.data());
    img = coding == 4 ? codec::DecodeNearLosslessImage(iblob, f.width, f.height, l.stencil.data(), pred.data())
                      : codec::DecodeResidual(iblob, pred.data(), f.width, f.height, 3);
  } else if (coding == 3) {
    img = codec::DecodeNearLosslessImage(iblob, f.width, f.height, l.stencil.data());
  } else if (coding == 2) {
    img = codec::DecodeLossyImage(iblob, f.width, f.height, l.stencil.data());
  } else {
    img = codec::DecodeImage(iblob, f.width, f.height, 3);
  }
  if (!img.ok()) return img.status().WithContext(lctx + ": image");
  l.rgb = std::move(img).value();
  return Status::Ok();
}

}  // namespace

StatusOr<SppPencil> DecodeSppChunk(std::span<const uint8_t> payload, PatchId expected, uint32_t layers,
                                   bool has_depth, uint32_t max_side, const SppPencil* parent) {
  Reader r(payload, PencilName(expected));
  SppPencil p;
  LF_RETURN_IF_ERROR(DecodeChunkHead(r, expected, layers, has_depth, max_side, &p));
  for (uint32_t li = 0; li < p.layers.size(); ++li) {
    SppLayer& l = p.layers[li];
    const std::string lctx = r.ctx() + ": layer " + std::to_string(li);
    LF_ASSIGN_OR_RETURN(l.z_start, r.F64("layer depth"));
    for (double& c : l.fit) {
      LF_ASSIGN_OR_RETURN(c, r.F64("fit plane"));
    }
    LF_ASSIGN_OR_RETURN(uint8_t coding, r.U8("image coding"));
    if (coding > 6) return Status::Corruption(lctx + ": unknown image coding " + std::to_string(coding));
    LF_RETURN_IF_ERROR(DecodeLayerShape(r, parent, li, has_depth, lctx, &p));
    LF_ASSIGN_OR_RETURN(auto iblob, r.Blob("image"));
    LF_RETURN_IF_ERROR(DecodeLayerImage(iblob, coding, parent, li, lctx, &p));
  }
  if (r.remaining() != 0)
    return Status::Corruption(r.ctx() + ": " + std::to_string(r.remaining()) + " trailing bytes");
  return p;
}

// ---- SppModel ---------------------------------------------------------------

StatusOr<SppModel> SppModel::FromHeader(std::span<const uint8_t> hm) {
  SppModel m;
  if (!m.header_.ParseFromArray(hm.data(), static_cast<int>(hm.size())))
    return Status::Corruption("SPP model header does not parse");
  if (m.header_.kind() != MODEL_KIND_SPHERE_PLANE)
    return Status::InvalidArgument("not an SPP model (kind " + std::to_string(m.header_.kind()) + ")");
  if (!m.params_.ParseFromString(m.header_.params()))
    return Status::Corruption("SPP parameters do not parse");
  const SppParams& p = m.params_;
  if (p.format_version() != kSppChunkVersion)
    return Status::Corruption("unsupported SPP format version " + std::to_string(p.format_version()));
  if (p.plane() < SPP_PLANE_CENTER || p.plane() > SPP_PLANE_MULTI)
    return Status::Corruption("unknown SPP plane option " + std::to_string(p.plane()));
  if (p.layers() < 1 || p.layers() > kSppMaxLayers)
    return Status::Corruption("SPP layer count " + std::to_string(p.layers()) + " out of range");
  if (p.resolution() < 1 || p.resolution() > kSppMaxResolution)
    return Status::Corruption("SPP resolution " + std::to_string(p.resolution()) + " out of range");
  if (p.max_level() > static_cast<uint32_t>(kSppMaxLevel))
    return Status::Corruption("SPP level " + std::to_string(p.max_level()) + " out of range");
  return m;
}

Status SppModel::AddChunk(const codec::ChunkInfo& info, std::span<const uint8_t> raw) {
  const std::string ctx = "chunk " + std::to_string(info.index);
  PatchId id(info.key);
  if (!id.IsValid(20) || id.level() > kSppMaxLevel)
    return Status::Corruption(ctx + ": key " + std::to_string(info.key) + " is not an SPP pencil id");
  if (static_cast<int>(info.level) != id.level())
    return Status::Corruption(ctx + ": level " + std::to_string(info.level) + " disagrees with pencil level " +
                              std::to_string(id.level()));
  if (id.level() > 0 && id.ChildSlot() == 0)
    return Status::Corruption(ctx + ": a centre child has no image of its own");
  if (Direct(id) >= 0) return Status::InvalidArgument(ctx + ": pencil " + std::to_string(id.id()) + " received twice");
  const SppPencil* parent = nullptr;
  if (id.level() > 0) {
    int pi = ImageOf(id.Parent());
    if (pi < 0 || Resolve(id.Parent()) != id.Parent())
      return Status::InvalidArgument(ctx + ": pencil " + std::to_string(id.id()) + " arrived before its parent");
    parent = &pencils_[pi];
  }
  // Max side: the longer image axis has `resolution` texels; allow slack.
  uint32_t max_side = params_.resolution() + 2;
  auto p = DecodeSppChunk(raw, id, params_.layers(), has_depth(), max_side, parent);
  if (!p.ok()) return p.status().WithContext(ctx);
  index_[id.id()] = static_cast<int>(pencils_.size());
  pencils_.push_back(std::move(p).value());
  max_level_ = std::max(max_level_, id.level());
  return Status::Ok();
}

StatusOr<SppModel> SppModel::FromReader(const codec::ModelReader& r, size_t max_chunks) {
  if (r.kind() != codec::ModelKind::kSpherePlane) return Status::InvalidArgument(r.name() + ": not an SPP model");
  auto m = FromHeader(r.header_message());
  if (!m.ok()) return m.status().WithContext(r.name());
  size_t n = std::min(max_chunks, r.chunks().size());
  for (size_t i = 0; i < n; ++i) {
    auto raw = r.ReadChunk(static_cast<uint32_t>(i));
    if (!raw.ok()) return raw.status();
    Status s = m->AddChunk(r.chunks()[i], *raw);
    if (!s.ok()) return s.WithContext(r.name());
  }
  return m;
}

StatusOr<SppModel> SppModel::Load(const std::string& path) {
  LF_ASSIGN_OR_RETURN(codec::ModelReader r, codec::ModelReader::Open(path));
  return FromReader(r);
}

int SppModel::ImageOf(PatchId id) const {
  for (;;) {
    int d = Direct(id);
    if (d >= 0) return d;
    if (id.level() == 0 || id.ChildSlot() != 0) return -1;
    id = id.Parent();
  }
}

bool SppModel::IsSplit(PatchId id) const {
  if (id.level() >= kSppMaxLevel) return false;
  return Direct(id.Child(1)) >= 0 && Direct(id.Child(2)) >= 0 && Direct(id.Child(3)) >= 0;
}

PatchId SppModel::Resolve(PatchId id) const {
  PatchId cur = PatchId::FromFace(id.face());
  if (Direct(cur) < 0) return PatchId::None();
  for (int k = 1; k <= id.level(); ++k) {
    if (!IsSplit(cur)) break;
    cur = id.Ancestor(k);
  }
  return cur;
}

uint64_t SppModel::LeafCount() const {
  // Every image-owning received pencil that is a root or whose parent is split
  // contributes its node; split nodes are replaced by their 4 children.
  uint64_t leaves = 0;
  std::function<void(PatchId)> walk = [&](PatchId id) {
    if (IsSplit(id)) {
      for (int s = 0; s < 4; ++s) walk(id.Child(s));
    } else {
      ++leaves;
    }
  };
  for (int f = 0; f < 20; ++f)
    if (Direct(PatchId::FromFace(f)) >= 0) walk(PatchId::FromFace(f));
  return leaves;
}

}  // namespace lf::model
