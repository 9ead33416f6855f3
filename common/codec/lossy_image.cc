// Lossy pencil images (WebP): see lossy_image.h.
#include "common/codec/lossy_image.h"

#include <webp/decode.h>
#include <webp/encode.h>

#include <string>

namespace lf::codec {

namespace {
constexpr uint8_t kMagic = 'W';
constexpr uint8_t kTypeWebp = 5;
}  // namespace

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
                                                int quality, int method) {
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
  out.push_back(kMagic);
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
  if (blob[0] != kMagic || blob[1] != kTypeWebp) return Status::Corruption("lossy image: bad blob magic or type");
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
