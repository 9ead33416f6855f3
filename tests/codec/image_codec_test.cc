#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/codec/image_codec.h"

namespace lf::codec {
namespace {

std::vector<uint8_t> Image(uint32_t w, uint32_t h, uint32_t c, double noise, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> nz(0, noise > 0 ? noise : 1);
  std::vector<uint8_t> img(size_t(w) * h * c);
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x)
      for (uint32_t k = 0; k < c; ++k) {
        double v = 128 + 100 * std::sin(0.05 * x + 0.7 * k) * std::cos(0.04 * y);
        if (noise > 0) v += nz(rng);
        img[(size_t(y) * w + x) * c + k] = static_cast<uint8_t>(std::clamp(v, 0.0, 255.0));
      }
  return img;
}

TEST(ImageCodec, LosslessRoundTripAllShapes) {
  for (uint32_t c = 1; c <= 4; ++c)
    for (auto [w, h] : {std::pair{1u, 1u}, {7u, 3u}, {64u, 48u}, {1u, 33u}}) {
      auto img = Image(w, h, c, 10, w * h + c);
      auto enc = EncodeImage(img.data(), w, h, c);
      ASSERT_TRUE(enc.ok()) << enc.status().ToString();
      auto dec = DecodeImage(*enc, w, h, c);
      ASSERT_TRUE(dec.ok()) << dec.status().ToString();
      EXPECT_EQ(*dec, img);
    }
}

TEST(ImageCodec, SmoothCodesSmallerThanNoisy) {
  auto smooth = Image(128, 128, 3, 0, 1), noisy = Image(128, 128, 3, 20, 1);
  auto a = EncodeImage(smooth.data(), 128, 128, 3), b = EncodeImage(noisy.data(), 128, 128, 3);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(a->size() * 4, b->size());
  EXPECT_LT(a->size() * 4, smooth.size());
  std::printf("128x128 RGB: raw %zu, smooth %zu bytes, noisy (sigma 20) %zu bytes\n",
              smooth.size(), a->size(), b->size());
}

TEST(ImageCodec, ResidualAgainstAGoodPredictionIsSmaller) {
  auto img = Image(96, 64, 3, 3, 2);
  auto pred = Image(96, 64, 3, 3, 3);  // same picture, different noise
  auto r = EncodeResidual(img.data(), pred.data(), 96, 64, 3);
  auto plain = EncodeImage(img.data(), 96, 64, 3);
  ASSERT_TRUE(r.ok() && plain.ok());
  auto back = DecodeResidual(*r, pred.data(), 96, 64, 3);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, img);
  // Exact prediction: almost nothing to send.
  auto same = EncodeResidual(img.data(), img.data(), 96, 64, 3);
  ASSERT_TRUE(same.ok());
  EXPECT_LT(same->size(), 64u);
  EXPECT_LT(same->size(), plain->size());
  // Residual and image blobs are not interchangeable.
  EXPECT_EQ(DecodeImage(*r, 96, 64, 3).status().ToString(),
            "Corruption: image blob: type 2, expected 1");
}

TEST(ImageCodec, StencilLossless) {
  for (auto [w, h] : {std::pair{1u, 1u}, {9u, 5u}, {64u, 64u}}) {
    std::vector<uint8_t> m(w * h);
    std::mt19937 rng(w);
    for (auto& b : m) b = (rng() % 3) ? 1 : 0;
    m[0] = 7;  // any non-zero is covered
    auto enc = EncodeStencil(m.data(), w, h);
    ASSERT_TRUE(enc.ok());
    auto dec = DecodeStencil(*enc, w, h);
    ASSERT_TRUE(dec.ok());
    m[0] = 1;
    EXPECT_EQ(*dec, m);
  }
}

// The range-coded stencil (type 10): lossless, smaller than the packed bits
// on a shape, and truncated, oversized, miscounted or flipped input refused or
// decoded to a 0/1 stencil.
TEST(ImageCodec, RangeCodedStencil) {
  for (auto [w, h] : {std::pair{1u, 1u}, {9u, 5u}, {64u, 64u}, {300u, 7u}}) {
    std::vector<uint8_t> m(w * h);
    std::mt19937 rng(w);
    for (auto& b : m) b = (rng() % 3) ? 1 : 0;
    m[0] = 7;
    auto enc = EncodeStencilRange(m.data(), w, h);
    ASSERT_TRUE(enc.ok());
    auto dec = DecodeStencil(*enc, w, h);
    ASSERT_TRUE(dec.ok()) << dec.status().ToString();
    m[0] = 1;
    EXPECT_EQ(*dec, m);
  }
  const uint32_t w = 128, h = 96;
  std::vector<uint8_t> disc(w * h);
  for (uint32_t j = 0; j < h; ++j)
    for (uint32_t i = 0; i < w; ++i) disc[j * w + i] = (i - 64.0) * (i - 64.0) + (j - 40.0) * (j - 40.0) < 1500;
  auto packed = EncodeStencil(disc.data(), w, h);
  auto b = *EncodeStencilRange(disc.data(), w, h);
  EXPECT_LT(b.size(), packed->size());
  EXPECT_EQ(*DecodeStencil(b, w, h), disc);
  for (size_t len = 0; len < b.size(); ++len) {
    std::vector<uint8_t> cut(b.begin(), b.begin() + len);
    EXPECT_EQ(DecodeStencil(cut, w, h).status().code(), Status::Code::kCorruption) << len;
  }
  const uint32_t n = b[16] | b[17] << 8;
  auto longer = b;
  longer.push_back(0);
  EXPECT_EQ(DecodeStencil(longer, w, h).status().ToString(),
            "Corruption: stencil blob: " + std::to_string(n + 1) + " coded bytes, the header says " +
                std::to_string(n));
  longer[16] = static_cast<uint8_t>(n + 1);
  EXPECT_NE(DecodeStencil(longer, w, h).status().ToString().find("the coded bits end"), std::string::npos);
  auto huge = b;
  huge.resize(20 + w * h);
  huge[16] = static_cast<uint8_t>(w * h);
  huge[17] = static_cast<uint8_t>((w * h) >> 8);
  EXPECT_EQ(DecodeStencil(huge, w, h).status().ToString(),
            "Corruption: stencil blob: " + std::to_string(w * h) + " coded bytes for " + std::to_string(w * h) +
                " pixels");
  EXPECT_EQ(DecodeStencil(b, w + 1, h).status().code(), Status::Code::kCorruption);
  int refused = 0;
  for (size_t at = 20; at < b.size(); ++at) {
    auto flip = b;
    flip[at] ^= 0x21;
    auto d = DecodeStencil(flip, w, h);
    if (!d.ok()) {
      EXPECT_EQ(d.status().code(), Status::Code::kCorruption);
      ++refused;
      continue;
    }
    for (uint8_t v : *d) ASSERT_LE(v, 1);
  }
  EXPECT_GT(refused, 0);
}

TEST(ImageCodec, DepthQuantisedWithReportedError) {
  const uint32_t w = 50, h = 40;
  std::vector<float> d(w * h);
  std::vector<uint8_t> m(w * h, 1);
  for (uint32_t i = 0; i < w * h; ++i) d[i] = 0.5f + 0.001f * i + std::sin(i * 0.1f) * 0.2f;
  m[5] = 0;
  d[5] = NAN;  // ignored: not covered
  auto e = EncodeDepth(d.data(), m.data(), w, h);
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_GT(e->max_error, 0.0);
  EXPECT_LT(e->max_error, (e->max - e->min) / 65534.0);
  auto back = DecodeDepth(e->bytes, w, h);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  double worst = 0;
  for (uint32_t i = 0; i < w * h; ++i) {
    if (!m[i]) {
      EXPECT_TRUE(std::isinf((*back)[i]));
      continue;
    }
    worst = std::max(worst, std::fabs(double((*back)[i]) - d[i]));
  }
  EXPECT_EQ(worst, e->max_error);
  // Extremes: a constant depth is exact; no mask and no covered pixel both work.
  std::vector<float> flat(w * h, 3.25f);
  auto f = EncodeDepth(flat.data(), nullptr, w, h);
  ASSERT_TRUE(f.ok());
  EXPECT_EQ(f->max_error, 0.0);
  EXPECT_EQ((*DecodeDepth(f->bytes, w, h))[17], 3.25f);
  std::vector<uint8_t> none(w * h, 0);
  auto n = EncodeDepth(d.data(), none.data(), w, h);
  ASSERT_TRUE(n.ok());
  EXPECT_TRUE(std::isinf((*DecodeDepth(n->bytes, w, h))[0]));
  // A covered non-finite depth is refused.
  d[5] = INFINITY;
  EXPECT_EQ(EncodeDepth(d.data(), nullptr, w, h).status().ToString(),
            "InvalidArgument: depth at pixel 5 is not finite");
}

TEST(ImageCodec, BadArgumentsAndCorruptBlobs) {
  std::vector<uint8_t> img(16 * 8 * 3, 9);
  EXPECT_EQ(EncodeImage(img.data(), 0, 8, 3).status().code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(EncodeImage(img.data(), 16, 8, 5).status().ToString(),
            "InvalidArgument: channels 5 outside 1..4");
  EXPECT_EQ(EncodeImage(img.data(), 20000, 1, 3).status().code(), Status::Code::kInvalidArgument);
  auto enc = EncodeImage(img.data(), 16, 8, 3);
  ASSERT_TRUE(enc.ok());
  const auto& b = *enc;
  // Every truncation is refused.
  for (size_t len = 0; len < b.size(); ++len) {
    auto d = DecodeImage(std::span(b.data(), len), 16, 8, 3);
    EXPECT_EQ(d.status().code(), Status::Code::kCorruption) << len;
  }
  EXPECT_EQ(DecodeImage(std::span(b.data(), 3), 16, 8, 3).status().ToString(),
            "Corruption: image blob of 3 bytes is shorter than its header");
  EXPECT_EQ(DecodeImage(b, 16, 9, 3).status().ToString(),
            "Corruption: image blob: 16x8x3, expected 16x9x3");
  // A header claiming a huge image is refused before allocation (dims must match).
  auto huge = b;
  huge[4] = huge[5] = huge[6] = 0xff;
  EXPECT_EQ(DecodeImage(huge, 16, 8, 3).status().code(), Status::Code::kCorruption);
  EXPECT_EQ(DecodeImage(b, 16384, 16384, 3).status().code(), Status::Code::kInvalidArgument);
  auto magic = b;
  magic[0] = 'X';
  EXPECT_EQ(DecodeImage(magic, 16, 8, 3).status().ToString(), "Corruption: image blob: bad header");
  // Every flipped byte gives an error or (if zstd does not notice) a wrong but
  // bounded decode; never a crash. Flipping the frame's size field is caught.
  for (size_t i = 0; i < b.size(); ++i) {
    auto f = b;
    f[i] ^= 0x41;
    auto d = DecodeImage(f, 16, 8, 3);
    if (d.ok()) { EXPECT_EQ(d->size(), img.size()); }
  }
  // An unknown row filter.
  std::vector<uint8_t> one(3, 0);
  auto e1 = EncodeImage(one.data(), 1, 1, 3, 1);
  ASSERT_TRUE(e1.ok());
  EXPECT_TRUE(DecodeImage(*e1, 1, 1, 3).ok());
  auto s = DecodeStencil(*e1, 1, 1);
  EXPECT_EQ(s.status().ToString(), "Corruption: stencil blob: type 1, expected 3");
}

}  // namespace
}  // namespace lf::codec
