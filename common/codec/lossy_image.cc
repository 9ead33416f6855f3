// Lossy pencil images (WebP): see lossy_image.h.
#include "common/codec/lossy_image.h"

#include <webp/decode.h>
#include <webp/encode.h>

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

StatusOr<std::vector<uint8_t>> DecodeLossyImage(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                                const uint8_t* mask) {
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
