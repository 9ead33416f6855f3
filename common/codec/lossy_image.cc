// Lossy pencil images (WebP, AV1, near-lossless): see lossy_image.h.
#include "common/codec/lossy_image.h"

#include <webp/decode.h>
#include <webp/encode.h>

#include <aom/aom_decoder.h>
#include <aom/aom_encoder.h>
#include <aom/aomcx.h>
#include <aom/aomdx.h>

#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace lf::codec {

namespace {
constexpr uint8_t kMagicWebp = 'W';
constexpr uint8_t kTypeWebp = 5;
constexpr uint8_t kMagicNear = 'N';
constexpr uint8_t kTypeNear = 6;
constexpr uint8_t kTypeNearPredicted = 7;
constexpr uint8_t kMagicAv1 = 'A';
constexpr uint8_t kTypeAv1 = 11;

// Full-range BT.601 (JFIF) in 16-bit fixed point, identical in encoder and
// decoder (the decoder's output must not depend on a library's conversion).
inline uint8_t Clamp8(int v) { return static_cast<uint8_t>(std::clamp(v, 0, 255)); }
inline void RgbToYcc(int r, int g, int b, int* y, int* cb, int* cr) {
  *y = (19595 * r + 38470 * g + 7471 * b + 32768) >> 16;
  *cb = (-11059 * r - 21709 * g + 32768 * b + (128 << 16) + 32768) >> 16;
  *cr = (32768 * r - 27439 * g - 5329 * b + (128 << 16) + 32768) >> 16;
}
inline void YccToRgb(int y, int cb, int cr, uint8_t* out) {
  cb -= 128;
  cr -= 128;
  const int yy = y << 16;
  out[0] = Clamp8((yy + 91881 * cr + 32768) >> 16);
  out[1] = Clamp8((yy - 22554 * cb - 46802 * cr + 32768) >> 16);
  out[2] = Clamp8((yy + 116130 * cb + 32768) >> 16);
}

inline int Med(int a, int b, int c) {
  if (c >= std::max(a, b)) return std::min(a, b);
  if (c <= std::min(a, b)) return std::max(a, b);
  return a + b - c;
}

// The shared prediction / reconstruction loop. Encoder: src != null, writes
// symbols; decoder: src == null, reads symbols (bounds checked by the caller:
// symbols has 3 * covered entries). rec: width*height*3 working image.
template <bool kEncode>
bool NearLoop(const uint8_t* src, const uint8_t* mask, uint32_t w, uint32_t h, int delta, uint8_t* symbols,
              uint8_t* rec, const uint8_t* pr) {
  auto has = [&](size_t q) { return pr && (pr[3 * q] | pr[3 * q + 1] | pr[3 * q + 2]) != 0; };
  // Neighbour value for the MED: the reconstructed difference from the
  // prediction (predicted texel) or the reconstructed sample (plain).
  auto nb = [&](size_t q, int c, bool diff) {
    if (!diff) return int(rec[3 * q + c]);
    return has(q) ? int(rec[3 * q + c]) - int(pr[3 * q + c]) : 0;
  };
  const int step = 2 * delta + 1;
  const int max_q = 255 / step + 1;
  size_t si = 0;
  for (uint32_t j = 0; j < h; ++j)
    for (uint32_t i = 0; i < w; ++i) {
      const size_t k = static_cast<size_t>(j) * w + i;
      int pred[3];
      const bool diff = has(k);
      for (int c = 0; c < 3; ++c) {
        int a = i > 0 ? nb(k - 1, c, diff) : (j > 0 ? nb(k - w, c, diff) : (diff ? 0 : 128));
        int b = j > 0 ? nb(k - w, c, diff) : a;
        int cc = (i > 0 && j > 0) ? nb(k - w - 1, c, diff) : b;
        pred[c] = std::clamp(Med(a, b, cc) + (diff ? int(pr[3 * k + c]) : 0), 0, 255);
      }
      if (!mask[k]) {  // no symbol: the prediction continues smoothly
        for (int c = 0; c < 3; ++c) rec[3 * k + c] = static_cast<uint8_t>(pred[c]);
        continue;
      }
      int ge = 0;
      for (int c : {1, 0, 2}) {
        int p = std::clamp(pred[c] + (c == 1 ? 0 : ge), 0, 255);
        int q;
        if constexpr (kEncode) {
          int e = int(src[3 * k + c]) - p;
          q = e >= 0 ? (e + delta) / step : -((-e + delta) / step);
          symbols[si++] = static_cast<uint8_t>(q >= 0 ? 2 * q : -2 * q - 1);
        } else {
          int z = symbols[si++];
          q = (z & 1) ? -((z + 1) >> 1) : (z >> 1);
          if (q > max_q || q < -max_q) return false;
        }
        int r = std::clamp(p + q * step, 0, 255);
        rec[3 * k + c] = static_cast<uint8_t>(r);
        if (c == 1) ge = r - p;
      }
    }
  return true;
}

// Destroys an initialised libaom encoder or decoder context on scope exit.
struct AomContextCloser {
  aom_codec_ctx_t* ctx;
  ~AomContextCloser() { aom_codec_destroy(ctx); }
};
}  // namespace

StatusOr<std::vector<uint8_t>> EncodeNearLosslessImage(const uint8_t* rgb, const uint8_t* mask, uint32_t w,
                                                       uint32_t h, int max_error, int zstd_level,
                                                       const uint8_t* prediction) {
  if (w == 0 || h == 0 || w > kMaxLossySide || h > kMaxLossySide)
    return Status::InvalidArgument("near-lossless image: size " + std::to_string(w) + "x" + std::to_string(h) +
                                   " out of range (1.." + std::to_string(kMaxLossySide) + " per side)");
  if (max_error < 1 || max_error > 32)
    return Status::InvalidArgument("near-lossless image: max error " + std::to_string(max_error) + " outside 1..32");
  if (mask == nullptr) return Status::InvalidArgument("near-lossless image: needs the stencil");
  const size_t n = static_cast<size_t>(w) * h;
  size_t covered = 0;
  for (size_t k = 0; k < n; ++k) covered += mask[k] != 0;
  std::vector<uint8_t> symbols(3 * covered), rec(3 * n);
  NearLoop<true>(rgb, mask, w, h, max_error, symbols.data(), rec.data(), prediction);
  std::vector<uint8_t> out(4 + ZSTD_compressBound(symbols.size()));
  out[0] = kMagicNear;
  out[1] = prediction ? kTypeNearPredicted : kTypeNear;
  out[2] = 3;
  out[3] = static_cast<uint8_t>(max_error);
  size_t z = ZSTD_compress(out.data() + 4, out.size() - 4, symbols.data(), symbols.size(), zstd_level);
  if (ZSTD_isError(z)) return Status::Internal(std::string("near-lossless image: zstd: ") + ZSTD_getErrorName(z));
  out.resize(4 + z);
  return out;
}

void NearLosslessReconstruction(const uint8_t* rgb, const uint8_t* mask, uint32_t w, uint32_t h, int max_error,
                                const uint8_t* prediction, uint8_t* out) {
  const size_t n = static_cast<size_t>(w) * h;
  size_t covered = 0;
  for (size_t k = 0; k < n; ++k) covered += mask[k] != 0;
  std::vector<uint8_t> symbols(3 * covered);
  NearLoop<true>(rgb, mask, w, h, max_error, symbols.data(), out, prediction);
  for (size_t k = 0; k < n; ++k)
    if (!mask[k]) out[3 * k] = out[3 * k + 1] = out[3 * k + 2] = 0;
}

StatusOr<std::vector<uint8_t>> DecodeNearLosslessImage(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                                       const uint8_t* mask, const uint8_t* prediction) {
  if (blob.size() < 4)
    return Status::Corruption("near-lossless image: truncated header (" + std::to_string(blob.size()) + " bytes)");
  if (blob[0] != kMagicNear || (blob[1] != kTypeNear && blob[1] != kTypeNearPredicted))
    return Status::Corruption("near-lossless image: bad blob magic or type");
  if ((blob[1] == kTypeNearPredicted) != (prediction != nullptr))
    return Status::Corruption(prediction ? "near-lossless image: blob is not predicted, a prediction was given"
                                         : "near-lossless image: predicted blob but no prediction");
  if (blob[2] != 3) return Status::Corruption("near-lossless image: " + std::to_string(blob[2]) + " channels, expected 3");
  if (blob[3] < 1 || blob[3] > 32) return Status::Corruption("near-lossless image: max error byte out of range");
  if (w == 0 || h == 0 || w > kMaxLossySide || h > kMaxLossySide || mask == nullptr)
    return Status::Corruption("near-lossless image: expected size out of range");
  const size_t n = static_cast<size_t>(w) * h;
  size_t covered = 0;
  for (size_t k = 0; k < n; ++k) covered += mask[k] != 0;
  auto z = blob.subspan(4);
  unsigned long long cs = ZSTD_getFrameContentSize(z.data(), z.size());
  if (cs == ZSTD_CONTENTSIZE_ERROR || cs == ZSTD_CONTENTSIZE_UNKNOWN)
    return Status::Corruption("near-lossless image: not a zstd frame with a content size");
  if (cs != 3 * covered)
    return Status::Corruption("near-lossless image: " + std::to_string(cs) + " symbols, the stencil needs " +
                              std::to_string(3 * covered));
  std::vector<uint8_t> symbols(3 * covered), rec(3 * n);
  size_t got = ZSTD_decompress(symbols.data(), symbols.size(), z.data(), z.size());
  if (ZSTD_isError(got) || got != symbols.size())
    return Status::Corruption("near-lossless image: zstd frame does not decode (truncated or corrupted)");
  if (!NearLoop<false>(nullptr, mask, w, h, blob[3], symbols.data(), rec.data(), prediction))
    return Status::Corruption("near-lossless image: symbol out of range");
  for (size_t k = 0; k < n; ++k)
    if (!mask[k]) rec[3 * k] = rec[3 * k + 1] = rec[3 * k + 2] = 0;
  return rec;
}

void MakeLossyResidual(const uint8_t* rgb, const uint8_t* prediction, const uint8_t* mask, size_t n, uint8_t* out) {
  for (size_t k = 0; k < n; ++k)
    for (int c = 0; c < 3; ++c)
      out[3 * k + c] =
          mask[k] ? static_cast<uint8_t>(std::clamp(int(rgb[3 * k + c]) - int(prediction[3 * k + c]) + 128, 0, 255)) : 0;
}

void AddLossyResidual(const uint8_t* residual, const uint8_t* prediction, const uint8_t* mask, size_t n,
                      uint8_t* out) {
  for (size_t k = 0; k < n; ++k)
    for (int c = 0; c < 3; ++c)
      out[3 * k + c] =
          mask[k] ? static_cast<uint8_t>(std::clamp(int(prediction[3 * k + c]) + int(residual[3 * k + c]) - 128, 0, 255))
                  : 0;
}

double CoveredPsnr(const uint8_t* rgb, const uint8_t* decoded, const uint8_t* mask, size_t n) {
  uint64_t se = 0, count = 0;
  for (size_t k = 0; k < n; ++k) {
    if (!mask[k]) continue;
    for (int c = 0; c < 3; ++c) {
      int e = int(rgb[3 * k + c]) - int(decoded[3 * k + c]);
      se += static_cast<uint64_t>(e * e);
    }
    count += 3;
  }
  if (se == 0) return INFINITY;
  return 10.0 * std::log10(255.0 * 255.0 * static_cast<double>(count) / static_cast<double>(se));
}

void FillUncovered(uint8_t* rgb, const uint8_t* mask, uint32_t w, uint32_t h) {
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<uint8_t> filled(n);
  uint64_t sum[3] = {0, 0, 0}, covered = 0;
  for (size_t k = 0; k < n; ++k) {
    filled[k] = mask[k] != 0;
    if (filled[k]) {
      for (int c = 0; c < 3; ++c) sum[c] += rgb[3 * k + c];
      ++covered;
    }
  }
  if (covered == n) return;
  if (covered == 0) return;  // nothing to extend: leave as is (all zero)
  // Grow the covered region one ring per pass (at most 16 rings), each new
  // texel the mean of its already-filled 4-neighbours.
  std::vector<uint32_t> ring;
  for (int pass = 0; pass < 16; ++pass) {
    ring.clear();
    for (uint32_t j = 0; j < h; ++j)
      for (uint32_t i = 0; i < w; ++i) {
        size_t k = static_cast<size_t>(j) * w + i;
        if (filled[k]) continue;
        int acc[3] = {0, 0, 0}, m = 0;
        auto add = [&](size_t q) {
          if (!filled[q]) return;
          for (int c = 0; c < 3; ++c) acc[c] += rgb[3 * q + c];
          ++m;
        };
        if (i > 0) add(k - 1);
        if (i + 1 < w) add(k + 1);
        if (j > 0) add(k - w);
        if (j + 1 < h) add(k + w);
        if (m == 0) continue;
        for (int c = 0; c < 3; ++c) rgb[3 * k + c] = static_cast<uint8_t>((acc[c] + m / 2) / m);
        ring.push_back(static_cast<uint32_t>(k));
      }
    if (ring.empty()) break;
    for (uint32_t k : ring) filled[k] = 1;
  }
  uint8_t mean[3];
  for (int c = 0; c < 3; ++c) mean[c] = static_cast<uint8_t>((sum[c] + covered / 2) / covered);
  for (size_t k = 0; k < n; ++k)
    if (!filled[k])
      for (int c = 0; c < 3; ++c) rgb[3 * k + c] = mean[c];
}

StatusOr<std::vector<uint8_t>> EncodeLossyImage(const uint8_t* rgb, const uint8_t* mask, uint32_t w, uint32_t h,
                                                int quality, int method, bool psnr_tuned) {
  if (w == 0 || h == 0 || w > kMaxLossySide || h > kMaxLossySide)
    return Status::InvalidArgument("lossy image: size " + std::to_string(w) + "x" + std::to_string(h) +
                                   " out of range (1.." + std::to_string(kMaxLossySide) + " per side)");
  if (quality < 1 || quality > 100)
    return Status::InvalidArgument("lossy image: quality " + std::to_string(quality) + " outside 1..100");
  if (method < 0 || method > 6) return Status::InvalidArgument("lossy image: method outside 0..6");
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<uint8_t> src(rgb, rgb + 3 * n);
  if (mask) FillUncovered(src.data(), mask, w, h);

  WebPConfig config;
  if (!WebPConfigPreset(&config, WEBP_PRESET_DEFAULT, static_cast<float>(quality)))
    return Status::Internal("lossy image: libwebp version mismatch");
  config.method = method;
  config.thread_level = 0;  // deterministic, and the builder already runs one image per thread
  if (psnr_tuned) {
    config.sns_strength = 0;
    config.use_sharp_yuv = 1;
  }
  WebPPicture pic;
  if (!WebPPictureInit(&pic)) return Status::Internal("lossy image: libwebp version mismatch");
  pic.width = static_cast<int>(w);
  pic.height = static_cast<int>(h);
  if (!WebPPictureImportRGB(&pic, src.data(), static_cast<int>(3 * w))) {
    WebPPictureFree(&pic);
    return Status::Internal("lossy image: WebPPictureImportRGB failed");
  }
  WebPMemoryWriter wr;
  WebPMemoryWriterInit(&wr);
  pic.writer = WebPMemoryWrite;
  pic.custom_ptr = &wr;
  int ok = WebPEncode(&config, &pic);
  int err = pic.error_code;
  WebPPictureFree(&pic);
  if (!ok) {
    WebPMemoryWriterClear(&wr);
    return Status::Internal("lossy image: WebPEncode failed (error " + std::to_string(err) + ")");
  }
  std::vector<uint8_t> out;
  out.reserve(kLossyBlobHeaderSize + wr.size);
  out.push_back(kMagicWebp);
  out.push_back(kTypeWebp);
  out.push_back(3);
  out.push_back(static_cast<uint8_t>(quality));
  out.insert(out.end(), wr.mem, wr.mem + wr.size);
  WebPMemoryWriterClear(&wr);
  return out;
}

bool IsAv1Blob(std::span<const uint8_t> blob) {
  return blob.size() >= 2 && blob[0] == kMagicAv1 && blob[1] == kTypeAv1;
}

namespace {
Status CheckAv1Size(uint32_t w, uint32_t h) {
  if (w == 0 || h == 0 || w > kMaxLossySide || h > kMaxLossySide)
    return Status::InvalidArgument("AV1 image: size " + std::to_string(w) + "x" + std::to_string(h) +
                                   " out of range (1.." + std::to_string(kMaxLossySide) + " per side)");
  return Status::Ok();
}

// RGB -> the frame's YCbCr planes (4:2:0: the mean of each 2x2 block's chroma).
void RgbToPlanes(const uint8_t* src, uint32_t w, uint32_t h, bool chroma420, aom_image_t* img) {
  for (uint32_t j = 0; j < h; ++j)
    for (uint32_t i = 0; i < w; ++i) {
      const uint8_t* p = &src[3 * (static_cast<size_t>(j) * w + i)];
      int y, cb, cr;
      RgbToYcc(p[0], p[1], p[2], &y, &cb, &cr);
      img->planes[0][j * img->stride[0] + i] = static_cast<uint8_t>(y);
      if (chroma420) continue;
      img->planes[1][j * img->stride[1] + i] = static_cast<uint8_t>(cb);
      img->planes[2][j * img->stride[2] + i] = static_cast<uint8_t>(cr);
    }
  if (!chroma420) return;
  const uint32_t cw = (w + 1) / 2, ch = (h + 1) / 2;
  for (uint32_t j = 0; j < ch; ++j)
    for (uint32_t i = 0; i < cw; ++i) {
      int sb = 0, sr = 0, m = 0;
      for (uint32_t dj = 0; dj < 2; ++dj)
        for (uint32_t di = 0; di < 2; ++di) {
          const uint32_t x = 2 * i + di, yy = 2 * j + dj;
          if (x >= w || yy >= h) continue;
          const uint8_t* p = &src[3 * (static_cast<size_t>(yy) * w + x)];
          int y, cb, cr;
          RgbToYcc(p[0], p[1], p[2], &y, &cb, &cr);
          sb += cb, sr += cr, ++m;
        }
      img->planes[1][j * img->stride[1] + i] = static_cast<uint8_t>((sb + m / 2) / m);
      img->planes[2][j * img->stride[2] + i] = static_cast<uint8_t>((sr + m / 2) / m);
    }
}

// A decoded (or reconstructed) frame -> RGB, our own transform; texels with
// mask 0 (mask may be null) -> 0.
void PlanesToRgb(const aom_image_t& img, uint32_t w, uint32_t h, bool chroma420, const uint8_t* mask, uint8_t* out) {
  const bool hbd = img.fmt & AOM_IMG_FMT_HIGHBITDEPTH;
  auto at = [&](int plane, uint32_t x, uint32_t y) -> int {
    const uint8_t* row = img.planes[plane] + static_cast<size_t>(y) * img.stride[plane];
    return hbd ? reinterpret_cast<const uint16_t*>(row)[x] : row[x];
  };
  for (uint32_t j = 0; j < h; ++j)
    for (uint32_t i = 0; i < w; ++i) {
      const size_t k = static_cast<size_t>(j) * w + i;
      if (mask && !mask[k]) {
        out[3 * k] = out[3 * k + 1] = out[3 * k + 2] = 0;
        continue;
      }
      const uint32_t ci = chroma420 ? i / 2 : i, cj = chroma420 ? j / 2 : j;
      YccToRgb(at(0, i, j), at(1, ci, cj), at(2, ci, cj), &out[3 * k]);
    }
}
}  // namespace

struct Av1Encoder::Impl {
  aom_codec_ctx_t ctx{};
  aom_image_t img{};
  bool ctx_ok = false, img_ok = false;
  uint32_t w = 0, h = 0;
  bool chroma420 = false;
  int64_t pts = 0;
  ~Impl() {
    if (ctx_ok) aom_codec_destroy(&ctx);
    if (img_ok) aom_img_free(&img);
  }
};

Av1Encoder::Av1Encoder(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Av1Encoder::~Av1Encoder() = default;

StatusOr<std::unique_ptr<Av1Encoder>> Av1Encoder::Create(uint32_t w, uint32_t h, bool chroma420) {
  LF_RETURN_IF_ERROR(CheckAv1Size(w, h));
  auto impl = std::make_unique<Impl>();
  impl->w = w;
  impl->h = h;
  impl->chroma420 = chroma420;
  aom_codec_iface_t* iface = aom_codec_av1_cx();
  aom_codec_enc_cfg_t cfg;
  if (aom_codec_enc_config_default(iface, &cfg, AOM_USAGE_ALL_INTRA) != AOM_CODEC_OK)
    return Status::Internal("AV1 image: libaom has no all-intra configuration");
  cfg.g_w = w;
  cfg.g_h = h;
  cfg.g_threads = 1;  // deterministic; the builder runs one image per thread
  cfg.g_profile = chroma420 ? 0 : 1;
  cfg.g_bit_depth = AOM_BITS_8;
  cfg.g_input_bit_depth = 8;
  cfg.g_limit = 1;  // the still-picture sequence header of a one-frame stream, per encode
  cfg.g_lag_in_frames = 0;
  cfg.kf_max_dist = 0;
  cfg.rc_end_usage = AOM_Q;
  cfg.rc_min_quantizer = 0;
  cfg.rc_max_quantizer = 63;
  if (aom_codec_enc_init(&impl->ctx, iface, &cfg, 0) != AOM_CODEC_OK)
    return Status::Internal("AV1 image: aom_codec_enc_init failed");
  impl->ctx_ok = true;
  aom_codec_control(&impl->ctx, AOME_SET_TUNING, AOM_TUNE_PSNR);
  aom_codec_control(&impl->ctx, AV1E_SET_DELTAQ_MODE, 0);
  aom_codec_control(&impl->ctx, AV1E_SET_COLOR_RANGE, AOM_CR_FULL_RANGE);
  aom_codec_control(&impl->ctx, AV1E_SET_MATRIX_COEFFICIENTS, AOM_CICP_MC_BT_601);
  // Smooth and filter intra off: on the truck's pencil images and residuals
  // (rate target, level 2, 128 texels) 0.8% fewer bytes at the same per-image
  // PSNR target and ~4% less encode time (docs/spp-compression.md).
  aom_codec_control(&impl->ctx, AV1E_SET_ENABLE_SMOOTH_INTRA, 0);
  aom_codec_control(&impl->ctx, AV1E_SET_ENABLE_FILTER_INTRA, 0);
  if (!aom_img_alloc(&impl->img, chroma420 ? AOM_IMG_FMT_I420 : AOM_IMG_FMT_I444, w, h, 16))
    return Status::Internal("AV1 image: aom_img_alloc failed");
  impl->img_ok = true;
  impl->img.range = AOM_CR_FULL_RANGE;
  impl->img.mc = AOM_CICP_MC_BT_601;
  return std::unique_ptr<Av1Encoder>(new Av1Encoder(std::move(impl)));
}

StatusOr<std::vector<uint8_t>> Av1Encoder::Encode(const uint8_t* rgb, int cq, int speed, std::vector<uint8_t>* decoded,
                                                  const uint8_t* mask) {
  if (cq < 0 || cq > kAv1MaxCq) return Status::InvalidArgument("AV1 image: cq " + std::to_string(cq) + " outside 0..63");
  if (speed < 0 || speed > 9) return Status::InvalidArgument("AV1 image: speed outside 0..9");
  Impl& m = *impl_;
  aom_codec_control(&m.ctx, AOME_SET_CPUUSED, speed);
  aom_codec_control(&m.ctx, AOME_SET_CQ_LEVEL, cq);
  RgbToPlanes(rgb, m.w, m.h, m.chroma420, &m.img);
  std::vector<uint8_t> out = {kMagicAv1, kTypeAv1, 3, static_cast<uint8_t>(cq),
                              static_cast<uint8_t>(m.chroma420 ? 1 : 0)};
  // No lag: the frame's packet comes out of this call (no flush, which would
  // end the stream).
  const aom_codec_err_t e = aom_codec_encode(&m.ctx, &m.img, m.pts++, 1, AOM_EFLAG_FORCE_KF);
  if (e != AOM_CODEC_OK) return Status::Internal(std::string("AV1 image: encode failed: ") + aom_codec_err_to_string(e));
  aom_codec_iter_t it = nullptr;
  while (const aom_codec_cx_pkt_t* pkt = aom_codec_get_cx_data(&m.ctx, &it))
    if (pkt->kind == AOM_CODEC_CX_FRAME_PKT) {
      const auto* b = static_cast<const uint8_t*>(pkt->data.frame.buf);
      out.insert(out.end(), b, b + pkt->data.frame.sz);
    }
  if (out.size() == kAv1BlobHeaderSize) return Status::Internal("AV1 image: the encoder produced no frame");
  if (decoded) {
    aom_image_t rec;
    if (aom_codec_control(&m.ctx, AV1_GET_NEW_FRAME_IMAGE, &rec) != AOM_CODEC_OK || rec.d_w != m.w ||
        rec.d_h != m.h || rec.monochrome)
      return Status::Internal("AV1 image: libaom gives no reconstructed frame");
    decoded->resize(3 * static_cast<size_t>(m.w) * m.h);
    PlanesToRgb(rec, m.w, m.h, m.chroma420, mask, decoded->data());
  }
  return out;
}

StatusOr<std::vector<uint8_t>> EncodeAv1Image(const uint8_t* rgb, const uint8_t* mask, uint32_t w, uint32_t h,
                                              int cq, int speed, bool chroma420) {
  LF_RETURN_IF_ERROR(CheckAv1Size(w, h));
  if (cq < 0 || cq > kAv1MaxCq) return Status::InvalidArgument("AV1 image: cq " + std::to_string(cq) + " outside 0..63");
  if (speed < 0 || speed > 9) return Status::InvalidArgument("AV1 image: speed outside 0..9");
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<uint8_t> src(rgb, rgb + 3 * n);
  if (mask) FillUncovered(src.data(), mask, w, h);
  LF_ASSIGN_OR_RETURN(std::unique_ptr<Av1Encoder> enc, Av1Encoder::Create(w, h, chroma420));
  return enc->Encode(src.data(), cq, speed);
}

namespace {
StatusOr<std::vector<uint8_t>> DecodeAv1(std::span<const uint8_t> blob, uint32_t w, uint32_t h) {
  if (blob.size() < kAv1BlobHeaderSize)
    return Status::Corruption("AV1 image: truncated header (" + std::to_string(blob.size()) + " bytes)");
  if (blob[2] != 3) return Status::Corruption("AV1 image: " + std::to_string(blob[2]) + " channels, expected 3");
  if (blob[3] > kAv1MaxCq) return Status::Corruption("AV1 image: cq byte out of range");
  if (blob[4] > 1) return Status::Corruption("AV1 image: unknown flags " + std::to_string(blob[4]));
  if (w == 0 || h == 0 || w > kMaxLossySide || h > kMaxLossySide)
    return Status::Corruption("AV1 image: expected size out of range");
  const bool c420 = blob[4] & 1;
  auto obu = blob.subspan(kAv1BlobHeaderSize);
  if (obu.empty() || obu.size() > (1u << 30)) return Status::Corruption("AV1 image: no frame data");
  aom_codec_iface_t* iface = aom_codec_av1_dx();
  aom_codec_stream_info_t si{};
  if (aom_codec_peek_stream_info(iface, obu.data(), obu.size(), &si) != AOM_CODEC_OK || si.w == 0)
    return Status::Corruption("AV1 image: not an AV1 sequence, or truncated (" + std::to_string(obu.size()) + " bytes)");
  if (si.w != w || si.h != h)
    return Status::Corruption("AV1 image: frame is " + std::to_string(si.w) + "x" + std::to_string(si.h) +
                              ", expected " + std::to_string(w) + "x" + std::to_string(h));
  aom_codec_dec_cfg_t cfg{};
  cfg.threads = 1;
  cfg.w = w;
  cfg.h = h;
  cfg.allow_lowbitdepth = 1;
  aom_codec_ctx_t ctx;
  if (aom_codec_dec_init(&ctx, iface, &cfg, 0) != AOM_CODEC_OK)
    return Status::Internal("AV1 image: aom_codec_dec_init failed");
  AomContextCloser closer{&ctx};
  if (aom_codec_decode(&ctx, obu.data(), obu.size(), nullptr) != AOM_CODEC_OK)
    return Status::Corruption("AV1 image: frame does not decode (truncated or corrupted)");
  aom_codec_iter_t it = nullptr;
  aom_image_t* img = aom_codec_get_frame(&ctx, &it);
  if (img == nullptr) return Status::Corruption("AV1 image: no decoded frame (truncated or corrupted)");
  const aom_img_fmt_t want = c420 ? AOM_IMG_FMT_I420 : AOM_IMG_FMT_I444;
  if (img->d_w != w || img->d_h != h || img->bit_depth != 8 ||
      (img->fmt & ~AOM_IMG_FMT_HIGHBITDEPTH) != want || img->monochrome)
    return Status::Corruption("AV1 image: decoded frame's size or format disagrees with the blob header");
  std::vector<uint8_t> out(3 * static_cast<size_t>(w) * h);
  PlanesToRgb(*img, w, h, c420, nullptr, out.data());
  return out;
}
}  // namespace

StatusOr<std::vector<uint8_t>> DecodeLossyImage(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                                const uint8_t* mask) {
  if (IsAv1Blob(blob)) {
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> out, DecodeAv1(blob, w, h));
    if (mask)
      for (size_t k = 0; k < static_cast<size_t>(w) * h; ++k)
        if (!mask[k]) out[3 * k] = out[3 * k + 1] = out[3 * k + 2] = 0;
    return out;
  }
  if (blob.size() < kLossyBlobHeaderSize)
    return Status::Corruption("lossy image: truncated header (" + std::to_string(blob.size()) + " bytes)");
  if (blob[0] != kMagicWebp || blob[1] != kTypeWebp) return Status::Corruption("lossy image: bad blob magic or type");
  if (blob[2] != 3)
    return Status::Corruption("lossy image: " + std::to_string(blob[2]) + " channels, expected 3");
  if (blob[3] < 1 || blob[3] > 100) return Status::Corruption("lossy image: quality byte out of range");
  if (w == 0 || h == 0 || w > kMaxLossySide || h > kMaxLossySide)
    return Status::Corruption("lossy image: expected size out of range");
  auto webp = blob.subspan(kLossyBlobHeaderSize);
  int bw = 0, bh = 0;
  if (!WebPGetInfo(webp.data(), webp.size(), &bw, &bh))
    return Status::Corruption("lossy image: not a WebP frame (" + std::to_string(webp.size()) + " bytes)");
  if (static_cast<uint32_t>(bw) != w || static_cast<uint32_t>(bh) != h)
    return Status::Corruption("lossy image: WebP frame is " + std::to_string(bw) + "x" + std::to_string(bh) +
                              ", expected " + std::to_string(w) + "x" + std::to_string(h));
  const size_t n = static_cast<size_t>(w) * h;
  std::vector<uint8_t> out(3 * n);
  if (!WebPDecodeRGBInto(webp.data(), webp.size(), out.data(), out.size(), static_cast<int>(3 * w)))
    return Status::Corruption("lossy image: WebP frame does not decode (truncated or corrupted)");
  if (mask)
    for (size_t k = 0; k < n; ++k)
      if (!mask[k]) out[3 * k] = out[3 * k + 1] = out[3 * k + 2] = 0;
  return out;
}

}  // namespace lf::codec
