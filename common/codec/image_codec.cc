#include "common/codec/image_codec.h"

#include "common/codec/le_bytes.h"
#include "common/codec/range_coder.h"

#include <zstd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>

namespace lf::codec {
namespace {

enum BlobType : uint8_t { kImage = 1, kResidual = 2, kStencil = 3, kDepth = 4, kDepthBounded = 8, kDepthBoundedRange = 9,
                        kStencilRange = 10, kDepthBoundedWarp = 12, kStencilPredicted = 13 };
constexpr uint8_t kBlobMagic = 'L';

Status CheckDims(uint32_t w, uint32_t h, uint32_t c) {
  if (w == 0 || h == 0 || w > kMaxImageSide || h > kMaxImageSide ||
      uint64_t{w} * h > kMaxImagePixels)
    return Status::InvalidArgument("image size " + std::to_string(w) + "x" + std::to_string(h) +
                                   " outside 1.." + std::to_string(kMaxImageSide) +
                                   " per side and " + std::to_string(kMaxImagePixels) + " pixels");
  if (c < 1 || c > 4)
    return Status::InvalidArgument("channels " + std::to_string(c) + " outside 1..4");
  return Status::Ok();
}

uint8_t Paeth(int a, int b, int c) {
  int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return static_cast<uint8_t>(a);
  return static_cast<uint8_t>(pb <= pc ? b : c);
}

uint8_t Predict(int f, const uint8_t* row, const uint8_t* prev, size_t i, uint32_t bpp) {
  int a = i >= bpp ? row[i - bpp] : 0;
  int b = prev ? prev[i] : 0;
  int c = (prev && i >= bpp) ? prev[i - bpp] : 0;
  switch (f) {
    case 1: return static_cast<uint8_t>(a);
    case 2: return static_cast<uint8_t>(b);
    case 3: return static_cast<uint8_t>((a + b) / 2);
    case 4: return Paeth(a, b, c);
  }
  return 0;
}

// Rows of `stride` bytes, `bpp` bytes per pixel -> [filter byte][filtered row] per row.
void FilterPlane(const uint8_t* src, uint32_t rows, size_t stride, uint32_t bpp,
                 std::vector<uint8_t>& out) {
  std::vector<uint8_t> trial(stride), best(stride);
  for (uint32_t y = 0; y < rows; ++y) {
    const uint8_t* row = src + y * stride;
    const uint8_t* prev = y ? row - stride : nullptr;
    uint64_t best_cost = std::numeric_limits<uint64_t>::max();
    uint8_t best_f = 0;
    for (int f = 0; f < 5; ++f) {
      uint64_t cost = 0;
      for (size_t i = 0; i < stride; ++i) {
        uint8_t r = static_cast<uint8_t>(row[i] - Predict(f, row, prev, i, bpp));
        trial[i] = r;
        cost += static_cast<uint64_t>(std::abs(static_cast<int8_t>(r)));
      }
      if (cost < best_cost) {
        best_cost = cost;
        best_f = static_cast<uint8_t>(f);
        best.swap(trial);
      }
    }
    out.push_back(best_f);
    out.insert(out.end(), best.begin(), best.end());
  }
}

Status UnfilterPlane(const uint8_t* in, uint32_t rows, size_t stride, uint32_t bpp, uint8_t* dst) {
  for (uint32_t y = 0; y < rows; ++y) {
    const uint8_t f = in[y * (stride + 1)];
    if (f > 4)
      return Status::Corruption("row " + std::to_string(y) + ": unknown filter " +
                                std::to_string(f));
    const uint8_t* src = in + y * (stride + 1) + 1;
    uint8_t* row = dst + y * stride;
    const uint8_t* prev = y ? row - stride : nullptr;
    for (size_t i = 0; i < stride; ++i)
      row[i] = static_cast<uint8_t>(src[i] + Predict(f, row, prev, i, bpp));
  }
  return Status::Ok();
}

StatusOr<std::vector<uint8_t>> Wrap(BlobType type, uint32_t w, uint32_t h, uint32_t c,
                                    const std::vector<uint8_t>& extra,
                                    const std::vector<uint8_t>& payload, int level) {
  if (level < ZSTD_minCLevel() || level > ZSTD_maxCLevel())
    return Status::InvalidArgument("zstd level " + std::to_string(level) + " out of range");
  std::vector<uint8_t> out(kImageBlobHeaderSize + extra.size() + ZSTD_compressBound(payload.size()));
  out[0] = kBlobMagic;
  out[1] = type;
  out[2] = static_cast<uint8_t>(c);
  out[3] = 0;
  Put32(&out[4], w);
  Put32(&out[8], h);
  Put32(&out[12], 0);
  if (!extra.empty()) std::memcpy(&out[kImageBlobHeaderSize], extra.data(), extra.size());
  const size_t at = kImageBlobHeaderSize + extra.size();
  size_t n = ZSTD_compress(&out[at], out.size() - at, payload.data(), payload.size(), level);
  if (ZSTD_isError(n)) return Status::Internal(std::string("zstd: ") + ZSTD_getErrorName(n));
  out.resize(at + n);
  return out;
}

std::string BlobName(BlobType type) {
  switch (type) {
    case kImage: return "image";
    case kResidual: return "residual";
    case kStencil:
    case kStencilRange:
    case kStencilPredicted: return "stencil";
    case kDepth: return "depth";
    case kDepthBounded:
    case kDepthBoundedRange:
    case kDepthBoundedWarp: return "bounded depth";
  }
  return "blob type " + std::to_string(static_cast<int>(type));
}

// Checks a blob's header (type, dimensions) and that `extra_size` bytes follow it.
Status CheckHeader(std::span<const uint8_t> blob, BlobType type, uint32_t w, uint32_t h, uint32_t c,
                   size_t extra_size) {
  const std::string what = BlobName(type);
  if (Status s = CheckDims(w, h, c); !s.ok()) return s;
  if (blob.size() < kImageBlobHeaderSize + extra_size)
    return Status::Corruption(what + " blob of " + std::to_string(blob.size()) +
                              " bytes is shorter than its header");
  const uint8_t* p = blob.data();
  if (p[0] != kBlobMagic || p[3] != 0 || Get32(p + 12) != 0)
    return Status::Corruption(what + " blob: bad header");
  if (p[1] != type)
    return Status::Corruption(what + " blob: type " + std::to_string(p[1]) + ", expected " +
                              std::to_string(type));
  if (p[2] != c || Get32(p + 4) != w || Get32(p + 8) != h)
    return Status::Corruption(what + " blob: " + std::to_string(Get32(p + 4)) + "x" +
                              std::to_string(Get32(p + 8)) + "x" + std::to_string(p[2]) +
                              ", expected " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                              std::to_string(c));
  return Status::Ok();
}

// Checks the header and decompresses exactly `payload_size` bytes.
StatusOr<std::vector<uint8_t>> Unwrap(std::span<const uint8_t> blob, BlobType type, uint32_t w,
                                      uint32_t h, uint32_t c, size_t extra_size,
                                      uint64_t payload_size, const uint8_t** extra) {
  LF_RETURN_IF_ERROR(CheckHeader(blob, type, w, h, c, extra_size));
  const std::string what = BlobName(type);
  const uint8_t* p = blob.data();
  *extra = p + kImageBlobHeaderSize;
  const uint8_t* z = p + kImageBlobHeaderSize + extra_size;
  const size_t zn = blob.size() - kImageBlobHeaderSize - extra_size;
  unsigned long long content = ZSTD_getFrameContentSize(z, zn);
  if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN)
    return Status::Corruption(what + " blob: not a zstd frame with a content size");
  if (content != payload_size)
    return Status::Corruption(what + " blob: zstd frame holds " + std::to_string(content) +
                              " bytes, expected " + std::to_string(payload_size));
  std::vector<uint8_t> out(payload_size);
  size_t got = ZSTD_decompress(out.data(), out.size(), z, zn);
  if (ZSTD_isError(got))
    return Status::Corruption(what + " blob: zstd: " + ZSTD_getErrorName(got));
  if (got != payload_size)
    return Status::Corruption(what + " blob: decompressed " + std::to_string(got) + " bytes");
  return out;
}

StatusOr<std::vector<uint8_t>> EncodeFiltered(BlobType type, const uint8_t* px, uint32_t w,
                                              uint32_t h, uint32_t c, int level) {
  LF_RETURN_IF_ERROR(CheckDims(w, h, c));
  std::vector<uint8_t> payload;
  payload.reserve(size_t{h} * (size_t{w} * c + 1));
  FilterPlane(px, h, size_t{w} * c, c, payload);
  return Wrap(type, w, h, c, {}, payload, level);
}

StatusOr<std::vector<uint8_t>> DecodeFiltered(std::span<const uint8_t> blob, BlobType type,
                                              uint32_t w, uint32_t h, uint32_t c) {
  const uint8_t* extra;
  const size_t stride = size_t{w} * c;
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> payload,
                      Unwrap(blob, type, w, h, c, 0, uint64_t{h} * (stride + 1), &extra));
  std::vector<uint8_t> out(size_t{h} * stride);
  LF_RETURN_IF_ERROR(UnfilterPlane(payload.data(), h, stride, c, out.data()));
  return out;
}

// The decoder's value of a quantised depth q >= 1 (shared so the encoder's
// reported error is the decoder's).
float Dequantize(uint16_t q, float lo, double range) {
  return static_cast<float>(range > 0 ? lo + (q - 1) / 65534.0 * range : lo);
}

}  // namespace

StatusOr<std::vector<uint8_t>> EncodeImage(const uint8_t* px, uint32_t w, uint32_t h, uint32_t c,
                                           int level) {
  return EncodeFiltered(kImage, px, w, h, c, level);
}

StatusOr<std::vector<uint8_t>> DecodeImage(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                           uint32_t c) {
  return DecodeFiltered(blob, kImage, w, h, c);
}

StatusOr<std::vector<uint8_t>> EncodeResidual(const uint8_t* image, const uint8_t* prediction,
                                              uint32_t w, uint32_t h, uint32_t c, int level) {
  LF_RETURN_IF_ERROR(CheckDims(w, h, c));
  std::vector<uint8_t> r(size_t{w} * h * c);
  for (size_t i = 0; i < r.size(); ++i) r[i] = static_cast<uint8_t>(image[i] - prediction[i]);
  return EncodeFiltered(kResidual, r.data(), w, h, c, level);
}

StatusOr<std::vector<uint8_t>> DecodeResidual(std::span<const uint8_t> blob,
                                              const uint8_t* prediction, uint32_t w, uint32_t h,
                                              uint32_t c) {
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> r, DecodeFiltered(blob, kResidual, w, h, c));
  for (size_t i = 0; i < r.size(); ++i) r[i] = static_cast<uint8_t>(r[i] + prediction[i]);
  return r;
}

StatusOr<std::vector<uint8_t>> EncodeStencil(const uint8_t* mask, uint32_t w, uint32_t h,
                                             int level) {
  LF_RETURN_IF_ERROR(CheckDims(w, h, 1));
  const size_t stride = (size_t{w} + 7) / 8;
  std::vector<uint8_t> bits(stride * h, 0);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x)
      if (mask[size_t{y} * w + x]) bits[y * stride + x / 8] |= static_cast<uint8_t>(0x80 >> (x % 8));
  return Wrap(kStencil, w, h, 1, {}, bits, level);
}

namespace {

// The range-coded stencil's context of texel (x, y): its 10 causal
// neighbours (x-1..x+1 two rows up, x-2..x+2 one row up, x-2 and x-1 on its
// row; 0 outside the image), one bit each.
inline uint32_t StencilContext(const uint8_t* m, uint32_t w, uint32_t x, uint32_t y) {
  auto at = [&](int dx, int dy) -> uint32_t {
    const int64_t xx = int64_t{x} + dx, yy = int64_t{y} + dy;
    if (xx < 0 || yy < 0 || xx >= int64_t{w}) return 0;
    return m[static_cast<size_t>(yy) * w + static_cast<size_t>(xx)] ? 1u : 0u;
  };
  return at(-1, -2) | at(0, -2) << 1 | at(1, -2) << 2 | at(-2, -1) << 3 | at(-1, -1) << 4 | at(0, -1) << 5 |
         at(1, -1) << 6 | at(2, -1) << 7 | at(-2, 0) << 8 | at(-1, 0) << 9;
}
constexpr size_t kStencilContexts = 1024;

}  // namespace

namespace {

// Type 13's context of pixel (x, y): its 4 causal neighbours (x-1..x+1 one row
// up, x-1 on its row; 0 outside the image) times its coverage class.
constexpr size_t kStencilCoverageClasses = 8;
constexpr size_t kStencilPredictedContexts = 16 * kStencilCoverageClasses;
inline uint32_t StencilPredictedContext(const uint8_t* m, const uint8_t* cls, uint32_t w, uint32_t x, uint32_t y) {
  const size_t k = size_t{y} * w + x;
  const uint32_t up = y > 0 ? (x > 0 ? m[k - w - 1] : 0u) | uint32_t{m[k - w]} << 1 |
                                  (x + 1 < w ? uint32_t{m[k - w + 1]} << 2 : 0u)
                            : 0u;
  const uint32_t left = x > 0 ? uint32_t{m[k - 1]} << 3 : 0u;
  return (up | left) * kStencilCoverageClasses + cls[k];
}

// The stencil's raw header and `extra` zero bytes after it (types 10, 13).
std::vector<uint8_t> StencilHeader(BlobType type, uint32_t w, uint32_t h, size_t extra) {
  std::vector<uint8_t> out(kImageBlobHeaderSize + extra, 0);
  out[0] = kBlobMagic;
  out[1] = type;
  out[2] = 1;
  Put32(&out[4], w);
  Put32(&out[8], h);
  return out;
}

// Decodes the range-coded bits of a stencil (types 10, 13): one bit per pixel
// in raster order with the model models[context(mask, x, y)]; refuses more
// bytes than a stencil needs and bits that do not end where `coded` does
// (`exact`, type 13, whose length is the blob's: read to its last byte and not
// past it; type 10, whose length is in its header: up to 5 bytes past it).
template <typename Model, typename Context>
StatusOr<std::vector<uint8_t>> DecodeStencilBits(std::span<const uint8_t> coded, uint32_t w, uint32_t h,
                                                 std::vector<Model> models, Context context, bool exact) {
  const size_t n = size_t{w} * h;
  if (coded.size() > n / 4 + 64)
    return Status::Corruption("stencil blob: " + std::to_string(coded.size()) + " coded bytes for " +
                              std::to_string(n) + " pixels");
  std::vector<uint8_t> mask(n);
  RangeDecoder rd(coded);
  for (uint32_t y = 0; y < h; ++y) {
    if (rd.Overrun() > 8) return Status::Corruption("stencil blob: the coded bits run out");
    for (uint32_t x = 0; x < w; ++x) mask[size_t{y} * w + x] = rd.Bit(&models[context(mask.data(), x, y)]) ? 1 : 0;
  }
  if (rd.Position() != coded.size() || rd.Overrun() > (exact ? 0 : 5) || (exact && !rd.EndedExactly()))
    return Status::Corruption("stencil blob: the coded bits end " +
                              std::to_string(static_cast<int64_t>(rd.Position() + rd.Overrun()) -
                                             static_cast<int64_t>(coded.size())) +
                              " bytes from where its bytes do");
  return mask;
}

}  // namespace

StatusOr<std::vector<uint8_t>> EncodeStencilRange(const uint8_t* mask, uint32_t w, uint32_t h) {
  LF_RETURN_IF_ERROR(CheckDims(w, h, 1));
  const size_t n = size_t{w} * h;
  std::vector<uint8_t> m(n), coded;
  for (size_t k = 0; k < n; ++k) m[k] = mask[k] ? 1 : 0;
  coded.reserve(n / 64 + 16);
  RangeEncoder re(&coded);
  std::vector<uint16_t> p(kStencilContexts, kRangeProbHalf);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) re.Bit(&p[StencilContext(m.data(), w, x, y)], m[size_t{y} * w + x] != 0);
  re.Finish();
  std::vector<uint8_t> out = StencilHeader(kStencilRange, w, h, 4);
  Put32(&out[16], static_cast<uint32_t>(coded.size()));
  out.insert(out.end(), coded.begin(), coded.end());
  return out;
}

void StencilCoverageClasses(const uint8_t* coverage, uint32_t w, uint32_t h, std::vector<uint8_t>* classes) {
  const size_t n = size_t{w} * h;
  classes->assign(n, 0);
  if (coverage == nullptr) return;
  // Summed-area table of the map: the covered count of any box in 4 reads.
  const size_t sw = size_t{w} + 1;
  std::vector<uint32_t> sat(sw * (size_t{h} + 1), 0);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x)
      sat[(y + 1) * sw + x + 1] = (coverage[size_t{y} * w + x] ? 1u : 0u) + sat[y * sw + x + 1] +
                                  sat[(y + 1) * sw + x] - sat[y * sw + x];
  auto box = [&](uint32_t x, uint32_t y, uint32_t r) {
    const size_t x0 = x >= r ? x - r : 0, y0 = y >= r ? y - r : 0;
    const size_t x1 = std::min<size_t>(size_t{x} + r + 1, w), y1 = std::min<size_t>(size_t{y} + r + 1, h);
    return sat[y1 * sw + x1] - sat[y0 * sw + x1] - sat[y1 * sw + x0] + sat[y0 * sw + x0];
  };
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) {
      const uint32_t n9 = box(x, y, 1);
      uint8_t c;
      if (coverage[size_t{y} * w + x])
        c = n9 >= 9 ? 7 : n9 >= 7 ? 6 : n9 >= 4 ? 5 : 4;
      else
        c = n9 == 0 ? (box(x, y, 2) == 0 ? 0 : 1) : n9 <= 3 ? 2 : 3;
      (*classes)[size_t{y} * w + x] = c;
    }
}

StatusOr<std::vector<uint8_t>> EncodeStencilPredicted(const uint8_t* mask, const uint8_t* coverage, uint32_t w,
                                                      uint32_t h) {
  LF_RETURN_IF_ERROR(CheckDims(w, h, 1));
  const size_t n = size_t{w} * h;
  std::vector<uint8_t> m(n), cls;
  for (size_t k = 0; k < n; ++k) m[k] = mask[k] ? 1 : 0;
  StencilCoverageClasses(coverage, w, h, &cls);
  std::vector<uint8_t> out = StencilHeader(kStencilPredicted, w, h, 1);
  out[kImageBlobHeaderSize] = coverage ? 1 : 0;  // flags
  RangeEncoder re(&out);
  std::vector<CountingBit> models(kStencilPredictedContexts);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x)
      re.Bit(&models[StencilPredictedContext(m.data(), cls.data(), w, x, y)], m[size_t{y} * w + x] != 0);
  re.Finish();
  return out;
}

bool StencilBlobPredicted(std::span<const uint8_t> blob) {
  return blob.size() > kImageBlobHeaderSize && blob[0] == kBlobMagic && blob[1] == kStencilPredicted &&
         (blob[kImageBlobHeaderSize] & 1) != 0;
}

StatusOr<std::vector<uint8_t>> DecodeStencil(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                             const uint8_t* coverage) {
  if (blob.size() >= 2 && blob[1] == kStencilRange) {
    LF_RETURN_IF_ERROR(CheckHeader(blob, kStencilRange, w, h, 1, 4));
    const uint32_t nbytes = Get32(blob.data() + kImageBlobHeaderSize);
    const size_t have = blob.size() - kImageBlobHeaderSize - 4;
    if (nbytes != have)
      return Status::Corruption("stencil blob: " + std::to_string(have) + " coded bytes, the header says " +
                                std::to_string(nbytes));
    return DecodeStencilBits(blob.subspan(kImageBlobHeaderSize + 4), w, h,
                             std::vector<uint16_t>(kStencilContexts, kRangeProbHalf),
                             [w](const uint8_t* m, uint32_t x, uint32_t y) { return StencilContext(m, w, x, y); },
                             /*exact=*/false);
  }
  if (blob.size() >= 2 && blob[1] == kStencilPredicted) {
    LF_RETURN_IF_ERROR(CheckHeader(blob, kStencilPredicted, w, h, 1, 1));
    const uint8_t flags = blob[kImageBlobHeaderSize];
    if (flags > 1) return Status::Corruption("stencil blob: unknown flags " + std::to_string(flags));
    if (flags == 1 && coverage == nullptr)
      return Status::Corruption("stencil blob: predicted from a coverage map, but there is none to predict from");
    std::vector<uint8_t> cls;
    StencilCoverageClasses(flags ? coverage : nullptr, w, h, &cls);
    return DecodeStencilBits(blob.subspan(kImageBlobHeaderSize + 1), w, h,
                             std::vector<CountingBit>(kStencilPredictedContexts),
                             [&cls, w](const uint8_t* m, uint32_t x, uint32_t y) {
                               return StencilPredictedContext(m, cls.data(), w, x, y);
                             },
                             /*exact=*/true);
  }
  const uint8_t* extra;
  const size_t stride = (size_t{w} + 7) / 8;
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> bits,
                      Unwrap(blob, kStencil, w, h, 1, 0, uint64_t{stride} * h, &extra));
  std::vector<uint8_t> mask(size_t{w} * h);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x)
      mask[size_t{y} * w + x] = (bits[y * stride + x / 8] >> (7 - x % 8)) & 1;
  return mask;
}

StatusOr<EncodedDepth> EncodeDepth(const float* depth, const uint8_t* mask, uint32_t w, uint32_t h,
                                   int level) {
  LF_RETURN_IF_ERROR(CheckDims(w, h, 1));
  const size_t n = size_t{w} * h;
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (size_t i = 0; i < n; ++i) {
    if (mask && !mask[i]) continue;
    if (!std::isfinite(depth[i]))
      return Status::InvalidArgument("depth at pixel " + std::to_string(i) + " is not finite");
    lo = std::min(lo, depth[i]);
    hi = std::max(hi, depth[i]);
  }
  if (lo > hi) lo = hi = 0;  // no valid pixel
  const double range = double{hi} - lo;
  EncodedDepth e;
  e.min = lo;
  e.max = hi;
  // Two planes: high bytes then low bytes, so the smooth high plane filters well.
  std::vector<uint8_t> planes(2 * n);
  for (size_t i = 0; i < n; ++i) {
    uint16_t q = 0;
    if (!mask || mask[i]) {
      double t = range > 0 ? (depth[i] - double{lo}) / range : 0.0;
      q = static_cast<uint16_t>(1 + std::lround(t * 65534.0));
      e.max_error =
          std::max(e.max_error, std::fabs(double{Dequantize(q, lo, range)} - depth[i]));
    }
    planes[i] = static_cast<uint8_t>(q >> 8);
    planes[n + i] = static_cast<uint8_t>(q & 0xff);
  }
  std::vector<uint8_t> payload;
  payload.reserve(2 * (n + h));
  FilterPlane(planes.data(), 2 * h, w, 1, payload);
  std::vector<uint8_t> extra(8);
  std::memcpy(&extra[0], &lo, 4);
  std::memcpy(&extra[4], &hi, 4);
  LF_ASSIGN_OR_RETURN(e.bytes, Wrap(kDepth, w, h, 1, extra, payload, level));
  return e;
}

namespace {
StatusOr<std::vector<float>> DecodeDepthBounded(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                                const uint8_t* mask, const float* prediction);
}  // namespace

StatusOr<std::vector<float>> DecodeDepth(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                         const uint8_t* mask, const float* prediction) {
  if (DepthBlobCoding(blob) >= 1) return DecodeDepthBounded(blob, w, h, mask, prediction);
  const uint8_t* extra;
  const size_t n = size_t{w} * h;
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> payload,
                      Unwrap(blob, kDepth, w, h, 1, 8, 2 * uint64_t{h} * (w + 1), &extra));
  float lo, hi;
  std::memcpy(&lo, extra, 4);
  std::memcpy(&hi, extra + 4, 4);
  if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi)
    return Status::Corruption("depth blob: bad range [" + std::to_string(lo) + ", " +
                              std::to_string(hi) + "]");
  std::vector<uint8_t> planes(2 * n);
  LF_RETURN_IF_ERROR(UnfilterPlane(payload.data(), 2 * h, w, 1, planes.data())
                         .WithContext("depth blob"));
  const double range = double{hi} - lo;
  std::vector<float> d(n);
  for (size_t i = 0; i < n; ++i) {
    uint16_t q = static_cast<uint16_t>((planes[i] << 8) | planes[n + i]);
    d[i] = q == 0 ? std::numeric_limits<float>::infinity() : Dequantize(q, lo, range);
  }
  return d;
}

int DepthBlobCoding(std::span<const uint8_t> blob) {
  if (blob.size() < 2 || blob[0] != kBlobMagic) return -1;
  if (blob[1] == kDepth) return 0;
  if (blob[1] == kDepthBounded) return 1;
  if (blob[1] == kDepthBoundedRange) return 2;
  if (blob[1] == kDepthBoundedWarp) return 3;
  return -1;
}

namespace {

constexpr size_t kBoundedExtra = 8 + 8 + 4 + 4;
constexpr int64_t kBoundedStep = 17;  // quantiser step in fine units (max error 8 fine units)

inline int64_t DivRound(int64_t a, int64_t b) { return a >= 0 ? (a + b / 2) / b : -((-a + b / 2) / b); }

constexpr uint32_t kBoundedCoarse = 8;  // stride of the first pass's grid

// The shared coding loop of the bounded depth, on the fine grid
// u = round((depth - lo) / fine) in [0, umax]. rec: w*h reconstructed u.
// Passes (image_codec.h): the texels on a grid of stride 8 in raster order,
// predicted as a + b - c from their left, upper and upper-left grid
// neighbours when all three are covered, else the mean of the covered ones of
// left and upper; then for s = 4, 2, 1 the centres of the squares of side 2s
// (mean of the 4 diagonal neighbours at distance s) and then the remaining
// texels of the grid of stride s (mean of the 4 axial neighbours at distance
// s), each in raster order. A mean takes the covered neighbours inside the
// image, or when none is covered all of them (whose reconstructions are
// predictions), or umax / 2 when there are none; it is rounded to nearest and
// clamped to [0, umax]. A covered texel's difference from its prediction is
// quantised with step kBoundedStep (every covered reconstruction within 8
// fine units of u); an uncovered texel carries no symbol and its
// reconstruction is its prediction.
// Encoder: u_in holds every valid pixel's u, symbols are appended to *sym.
// Decoder: u_in null, symbols read from [*sym_in, sym_end); false when they
// run out or a reconstruction leaves [-8, umax + 8].
constexpr int kBoundedPasses = 7;   // the coarse grid, then diagonal and axial for s = 4, 2, 1
// Neighbourhood classes (BoundedLoop): 0..4 interpolated, 5..7 (depth coding
// 3 only) predicted by the warped parent depth.
constexpr int kBoundedClasses = 8;

// Symbols of the byte coding (depth coding 1): zigzag, one byte below 255,
// else 255 and the zigzag value as u32.
struct ByteSymbolWriter {
  std::vector<uint8_t>* sym;
  bool Put(int64_t q, int, int) {
    const uint64_t z = q >= 0 ? uint64_t(q) * 2 : uint64_t(-q) * 2 - 1;
    if (z < 255) {
      sym->push_back(static_cast<uint8_t>(z));
    } else {
      sym->push_back(255);
      for (int b = 0; b < 4; ++b) sym->push_back(static_cast<uint8_t>(z >> (8 * b)));
    }
    return true;
  }
};
struct ByteSymbolReader {
  const uint8_t* p;
  const uint8_t* end;
  bool Get(int64_t* q, int, int) {
    if (p >= end) return false;
    uint64_t z = *p++;
    if (z == 255) {
      if (end - p < 4) return false;
      z = uint64_t{p[0]} | uint64_t{p[1]} << 8 | uint64_t{p[2]} << 16 | uint64_t{p[3]} << 24;
      p += 4;
    }
    *q = (z & 1) ? -static_cast<int64_t>((z + 1) >> 1) : static_cast<int64_t>(z >> 1);
    return true;
  }
};

// Adaptive contexts of the range coding (depth coding 2). A symbol q: a
// zero flag (context: pass x class), then for q != 0 its sign (per pass) and
// |q| - 1 as up to kUnary unary bins (context: bin, pass group, class group),
// then, from kUnary on, |q| - 1 - kUnary + 1 as an Exp-Golomb code (the
// exponent's unary bins adaptive, the mantissa bits at 1/2).
struct BoundedContexts {
  static constexpr int kUnary = 12;
  static constexpr int kMaxExponent = 40;
  uint16_t zero[kBoundedPasses][kBoundedClasses];
  uint16_t sign[kBoundedPasses];
  uint16_t mag[3][3][kUnary];
  uint16_t expo[kMaxExponent + 1];
  BoundedContexts() {
    for (auto& r : zero)
      for (auto& p : r) p = kRangeProbHalf;
    for (auto& p : sign) p = kRangeProbHalf;
    for (auto& a : mag)
      for (auto& b : a)
        for (auto& p : b) p = kRangeProbHalf;
    for (auto& p : expo) p = kRangeProbHalf;
  }
  static int PassGroup(int pass) { return pass == 0 ? 0 : (pass < 5 ? 1 : 2); }
  static int ClassGroup(int cls) { return cls >= 5 ? 2 : (cls >= 3 ? 1 : 0); }
};
struct RangeSymbolWriter {
  RangeEncoder* rc;
  BoundedContexts* cx;
  bool Put(int64_t q, int pass, int cls) {
    rc->Bit(&cx->zero[pass][cls], q != 0);
    if (q == 0) return true;
    rc->Bit(&cx->sign[pass], q < 0);
    const uint64_t m = static_cast<uint64_t>(q < 0 ? -q : q) - 1;
    uint16_t* mag = cx->mag[BoundedContexts::PassGroup(pass)][BoundedContexts::ClassGroup(cls)];
    for (int b = 0; b < BoundedContexts::kUnary; ++b) {
      rc->Bit(&mag[b], m > static_cast<uint64_t>(b));
      if (m <= static_cast<uint64_t>(b)) return true;
    }
    const uint64_t v = m - BoundedContexts::kUnary + 1;  // >= 1
    int nb = 0;
    while ((v >> (nb + 1)) != 0) ++nb;
    for (int i = 0; i < nb; ++i) rc->Bit(&cx->expo[i], true);
    if (nb < BoundedContexts::kMaxExponent) rc->Bit(&cx->expo[nb], false);
    for (int i = nb - 1; i >= 0; --i) rc->Direct(((v >> i) & 1) != 0);
    return true;
  }
};
struct RangeSymbolReader {
  RangeDecoder* rc;
  BoundedContexts* cx;
  bool Get(int64_t* q, int pass, int cls) {
    if (rc->Overrun() > 8) return false;  // far past the stream's end: corrupt
    if (!rc->Bit(&cx->zero[pass][cls])) {
      *q = 0;
      return true;
    }
    const bool negative = rc->Bit(&cx->sign[pass]);
    uint16_t* mag = cx->mag[BoundedContexts::PassGroup(pass)][BoundedContexts::ClassGroup(cls)];
    uint64_t m = 0;
    while (m < static_cast<uint64_t>(BoundedContexts::kUnary) && rc->Bit(&mag[m])) ++m;
    if (m == static_cast<uint64_t>(BoundedContexts::kUnary)) {
      int nb = 0;
      while (nb < BoundedContexts::kMaxExponent && rc->Bit(&cx->expo[nb])) ++nb;
      uint64_t v = 1;
      for (int i = 0; i < nb; ++i) v = (v << 1) | (rc->Direct() ? 1 : 0);
      m = v + BoundedContexts::kUnary - 1;
    }
    if (m >= (uint64_t{1} << 40)) return false;
    *q = negative ? -static_cast<int64_t>(m + 1) : static_cast<int64_t>(m + 1);
    return true;
  }
};

// Each covered texel's symbol goes to the coder with its pass (0 the coarse
// grid, then 1/2 the diagonal/axial pass of s = 4, 3/4 of s = 2, 5/6 of
// s = 1) and the class of the neighbours its prediction used: 0..2 when all
// of them are covered and their reconstructions span less than 1, less than
// 4, or at least 4 quantiser steps; 3 when only some are covered; 4 when
// none is.
// warp (depth coding 3, else null): per texel the warped parent depth on the
// fine grid, clamped to [0, umax], or -1 where there is none. A covered texel
// with one is predicted by it instead of its neighbours, in class 5, 6 or 7
// when it differs from the neighbours' prediction by less than 1, less than
// 4, or at least 4 quantiser steps.
template <bool kEncode, class Coder>
bool BoundedLoop(const int64_t* u_in, const uint8_t* mask, uint32_t w, uint32_t h, int64_t umax, int64_t* rec,
                 Coder& coder, const int64_t* warp = nullptr) {
  auto code = [&](size_t k, int64_t pred, int pass, int cls) -> bool {
    pred = std::clamp<int64_t>(pred, 0, umax);
    if (warp && mask[k] && warp[k] >= 0) {
      const int64_t d = warp[k] > pred ? warp[k] - pred : pred - warp[k];
      cls = d < kBoundedStep ? 5 : (d < 4 * kBoundedStep ? 6 : 7);
      pred = warp[k];
    }
    if (!mask[k]) {
      rec[k] = pred;
      return true;
    }
    if constexpr (kEncode) {
      const int64_t q = DivRound(u_in[k] - pred, kBoundedStep);
      coder.Put(q, pass, cls);
      rec[k] = pred + q * kBoundedStep;
      return true;
    } else {
      int64_t q;
      if (!coder.Get(&q, pass, cls)) return false;
      const int64_t v = pred + q * kBoundedStep;
      if (v < -kBoundedStep / 2 || v > umax + kBoundedStep / 2) return false;
      rec[k] = v;
      return true;
    }
  };
  auto classify = [](int n_c, int n_a, int64_t spread) {
    if (n_c == 0) return 4;
    if (n_c < n_a) return 3;
    return spread < kBoundedStep ? 0 : (spread < 4 * kBoundedStep ? 1 : 2);
  };
  // Mean of the neighbours (di, dj) x s of (i, j) inside the image; *cls their class.
  auto mean = [&](uint32_t i, uint32_t j, const int (*off)[2], int count, int64_t s, int* cls) {
    int64_t sum_c = 0, sum_a = 0, lo = 0, hi = 0;
    int n_c = 0, n_a = 0;
    for (int t = 0; t < count; ++t) {
      const int64_t x = int64_t{i} + off[t][0] * s, y = int64_t{j} + off[t][1] * s;
      if (x < 0 || y < 0 || x >= int64_t{w} || y >= int64_t{h}) continue;
      const size_t q = static_cast<size_t>(y) * w + static_cast<size_t>(x);
      sum_a += rec[q];
      ++n_a;
      if (mask[q]) {
        sum_c += rec[q];
        lo = n_c ? std::min(lo, rec[q]) : rec[q];
        hi = n_c ? std::max(hi, rec[q]) : rec[q];
        ++n_c;
      }
    }
    *cls = classify(n_c, n_a, hi - lo);
    if (n_c) return DivRound(sum_c, n_c);
    if (n_a) return DivRound(sum_a, n_a);
    return umax / 2;
  };
  static constexpr int kBack[2][2] = {{-1, 0}, {0, -1}};
  static constexpr int kDiag[4][2] = {{-1, -1}, {1, -1}, {-1, 1}, {1, 1}};
  static constexpr int kAxial[4][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}};
  const uint32_t S = kBoundedCoarse;
  for (uint32_t j = 0; j < h; j += S)
    for (uint32_t i = 0; i < w; i += S) {
      const size_t k = size_t{j} * w + i;
      int64_t pred;
      int cls;
      if (i >= S && j >= S && mask[k - S] && mask[k - size_t{S} * w] && mask[k - size_t{S} * w - S]) {
        const int64_t a = rec[k - S], b = rec[k - size_t{S} * w], c = rec[k - size_t{S} * w - S];
        pred = a + b - c;
        cls = classify(3, 3, std::max({a, b, c}) - std::min({a, b, c}));
      } else {
        pred = mean(i, j, kBack, 2, S, &cls);
      }
      if (!code(k, pred, 0, cls)) return false;
    }
  int pass = 1;
  for (uint32_t s = S / 2; s >= 1; s /= 2, pass += 2) {
    int cls;
    for (uint32_t j = s; j < h; j += 2 * s)
      for (uint32_t i = s; i < w; i += 2 * s) {
        const int64_t pred = mean(i, j, kDiag, 4, s, &cls);
        if (!code(size_t{j} * w + i, pred, pass, cls)) return false;
      }
    for (uint32_t j = 0; j < h; j += s)
      for (uint32_t i = (j / s) % 2 == 0 ? s : 0; i < w; i += 2 * s) {
        const int64_t pred = mean(i, j, kAxial, 4, s, &cls);
        if (!code(size_t{j} * w + i, pred, pass + 1, cls)) return false;
      }
  }
  return true;
}

inline float BoundedValue(double lo, double step, int64_t q) {
  return static_cast<float>(lo + static_cast<double>(q) * step);
}

// The warped parent depth of depth coding 3 on the fine grid (BoundedLoop).
std::vector<int64_t> WarpOnGrid(const float* prediction, const uint8_t* mask, size_t n, double lo, double step,
                                int64_t umax) {
  std::vector<int64_t> g(n, -1);
  for (size_t k = 0; k < n; ++k) {
    if (!mask[k] || !std::isfinite(prediction[k])) continue;
    const double u = std::round((double{prediction[k]} - lo) / step);
    g[k] = u <= 0 ? 0 : (u >= static_cast<double>(umax) ? umax : static_cast<int64_t>(u));
  }
  return g;
}

StatusOr<std::vector<float>> DecodeDepthBounded(std::span<const uint8_t> blob, uint32_t w, uint32_t h,
                                                const uint8_t* mask, const float* prediction) {
  if (!mask) return Status::Corruption("bounded depth blob: no stencil to decode it with");
  if (blob.size() >= 2 && blob[1] == kDepthBoundedWarp && !prediction)
    return Status::Corruption("warp-predicted depth blob: no parent depth to predict from");
  if (Status s = CheckDims(w, h, 1); !s.ok()) return s;
  const size_t n = size_t{w} * h;
  if (blob.size() < kImageBlobHeaderSize + kBoundedExtra)
    return Status::Corruption("bounded depth blob of " + std::to_string(blob.size()) +
                              " bytes is shorter than its header");
  const BlobType type = static_cast<BlobType>(blob[1]);
  const bool range = type == kDepthBoundedRange || type == kDepthBoundedWarp;
  const uint8_t* ex = blob.data() + kImageBlobHeaderSize;
  double lo, step;
  std::memcpy(&lo, ex, 8);
  std::memcpy(&step, ex + 8, 8);
  const uint32_t umax = Get32(ex + 16);
  const uint32_t nsym = Get32(ex + 20);
  if (umax > kMaxBoundedDepthSteps)
    return Status::Corruption("bounded depth blob: range of " + std::to_string(umax) + " steps is too large");
  if (!std::isfinite(lo) || std::fabs(lo) > 16 || !std::isfinite(step) || !(step > 0) || step > 16)
    return Status::Corruption("bounded depth blob: bad origin " + std::to_string(lo) + " or step " +
                              std::to_string(step));
  size_t covered = 0;
  for (size_t k = 0; k < n; ++k) covered += mask[k] != 0;
  std::vector<int64_t> rec(n);
  if (range) {
    // nsym: the range coder's bytes, which are the rest of the blob.
    LF_RETURN_IF_ERROR(CheckHeader(blob, type, w, h, 1, kBoundedExtra));
    const size_t have = blob.size() - kImageBlobHeaderSize - kBoundedExtra;
    if (nsym != have)
      return Status::Corruption("bounded depth blob: " + std::to_string(have) + " coded bytes, the header says " +
                                std::to_string(nsym));
    if (nsym > 5 * covered + 16)
      return Status::Corruption("bounded depth blob: " + std::to_string(nsym) + " coded bytes for " +
                                std::to_string(covered) + " covered pixels");
    RangeDecoder rd(blob.subspan(kImageBlobHeaderSize + kBoundedExtra));
    BoundedContexts cx;
    RangeSymbolReader reader{&rd, &cx};
    std::vector<int64_t> warp;
    if (type == kDepthBoundedWarp) warp = WarpOnGrid(prediction, mask, n, lo, step, umax);
    if (!BoundedLoop<false>(nullptr, mask, w, h, umax, rec.data(), reader, warp.empty() ? nullptr : warp.data()))
      return Status::Corruption("bounded depth blob: symbols run out or leave the range");
    if (rd.Position() != nsym || rd.Overrun() > 5)
      return Status::Corruption("bounded depth blob: the coded symbols end " +
                                std::to_string(static_cast<int64_t>(rd.Position() + rd.Overrun()) -
                                               static_cast<int64_t>(nsym)) +
                                " bytes from where its bytes do");
  } else {
    if (nsym < covered || nsym > 5 * covered)
      return Status::Corruption("bounded depth blob: " + std::to_string(nsym) + " symbol bytes for " +
                                std::to_string(covered) + " covered pixels");
    const uint8_t* unused;
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> sym,
                        Unwrap(blob, kDepthBounded, w, h, 1, kBoundedExtra, nsym, &unused));
    ByteSymbolReader reader{sym.data(), sym.data() + sym.size()};
    if (!BoundedLoop<false>(nullptr, mask, w, h, umax, rec.data(), reader))
      return Status::Corruption("bounded depth blob: symbols run out or leave the range");
    if (reader.p != sym.data() + sym.size())
      return Status::Corruption("bounded depth blob: " + std::to_string(sym.data() + sym.size() - reader.p) +
                                " symbol bytes left over");
  }
  std::vector<float> d(n, std::numeric_limits<float>::infinity());
  for (size_t k = 0; k < n; ++k)
    if (mask[k]) {
      d[k] = BoundedValue(lo, step, rec[k]);
      if (!std::isfinite(d[k])) return Status::Corruption("bounded depth blob: depth not finite");
    }
  return d;
}

}  // namespace

StatusOr<EncodedDepth> EncodeDepthBounded(const float* depth, const uint8_t* mask, uint32_t w, uint32_t h,
                                          double max_error, int level, int coding, const float* prediction) {
  LF_RETURN_IF_ERROR(CheckDims(w, h, 1));
  if (coding == 3 && !prediction) return Status::InvalidArgument("bounded depth: coding 3 needs a prediction");
  if (coding < 1 || coding > 3) return Status::InvalidArgument("bounded depth: coding " + std::to_string(coding));
  if (!mask) return Status::InvalidArgument("bounded depth needs a mask");
  if (!(max_error > 0) || !(max_error <= 8))
    return Status::InvalidArgument("bounded depth: max error " + std::to_string(max_error) + " outside (0, 8]");
  const size_t n = size_t{w} * h;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (size_t i = 0; i < n; ++i) {
    if (!mask[i]) continue;
    if (!std::isfinite(depth[i]))
      return Status::InvalidArgument("depth at pixel " + std::to_string(i) + " is not finite");
    lo = std::min(lo, double{depth[i]});
    hi = std::max(hi, double{depth[i]});
  }
  if (lo > hi) lo = hi = 0;
  if (std::fabs(lo) > 16 || std::fabs(hi) > 16) return Status::InvalidArgument("bounded depth: depth outside +-16");
  // Fine grid: rounding to it costs half a fine unit, the loop's quantiser 8
  // more, 8.5 fine units = max_error (less a margin for float rounding).
  const double step = 2.0 * max_error / kBoundedStep * (1.0 - 1.0 / 1024);
  if ((hi - lo) / step > kMaxBoundedDepthSteps / 2)
    return Status::InvalidArgument("bounded depth: max error too small for the depth range");
  const int64_t umax = std::llround((hi - lo) / step);
  std::vector<int64_t> u(n, 0), rec(n);
  EncodedDepth e;
  e.min = static_cast<float>(lo);
  e.max = static_cast<float>(hi);
  for (size_t i = 0; i < n; ++i)
    if (mask[i]) u[i] = std::llround((double{depth[i]} - lo) / step);
  std::vector<uint8_t> sym;
  sym.reserve(coding == 1 ? n : n / 4);
  if (coding == 1) {
    ByteSymbolWriter writer{&sym};
    BoundedLoop<true>(u.data(), mask, w, h, umax, rec.data(), writer);
  } else {
    RangeEncoder re(&sym);
    BoundedContexts cx;
    RangeSymbolWriter writer{&re, &cx};
    std::vector<int64_t> warp;
    if (coding == 3) warp = WarpOnGrid(prediction, mask, n, lo, step, umax);
    BoundedLoop<true>(u.data(), mask, w, h, umax, rec.data(), writer, warp.empty() ? nullptr : warp.data());
    re.Finish();
  }
  for (size_t i = 0; i < n; ++i)
    if (mask[i]) e.max_error = std::max(e.max_error, std::fabs(double{BoundedValue(lo, step, rec[i])} - depth[i]));
  if (e.max_error > max_error)
    return Status::Internal("bounded depth: quantisation error " + std::to_string(e.max_error) +
                            " above the bound " + std::to_string(max_error));
  std::vector<uint8_t> extra(kBoundedExtra);
  std::memcpy(&extra[0], &lo, 8);
  std::memcpy(&extra[8], &step, 8);
  Put32(&extra[16], static_cast<uint32_t>(umax));
  Put32(&extra[20], static_cast<uint32_t>(sym.size()));
  if (coding == 1) {
    LF_ASSIGN_OR_RETURN(e.bytes, Wrap(kDepthBounded, w, h, 1, extra, sym, level));
    return e;
  }
  e.bytes.assign(kImageBlobHeaderSize, 0);
  e.bytes[0] = kBlobMagic;
  e.bytes[1] = coding == 3 ? kDepthBoundedWarp : kDepthBoundedRange;
  e.bytes[2] = 1;
  Put32(&e.bytes[4], w);
  Put32(&e.bytes[8], h);
  e.bytes.insert(e.bytes.end(), extra.begin(), extra.end());
  e.bytes.insert(e.bytes.end(), sym.begin(), sym.end());
  return e;
}

}  // namespace lf::codec
