// The predicted stencil (image_codec.h, blob type 13): lossless with and
// without a coverage map, smaller than type 10 when the map is close, its
// coverage classes, and truncated, oversized, flagged or flipped input refused
// with a clear error or decoded to a 0/1 stencil.
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/codec/image_codec.h"

namespace lf::codec {
namespace {

constexpr uint32_t kW = 128, kH = 96;

// A disc, and the same disc shifted by (dx, dy) with a few holes (what a
// warped parent looks like).
std::vector<uint8_t> Disc(double dx, double dy, bool holes) {
  std::vector<uint8_t> m(kW * kH);
  for (uint32_t j = 0; j < kH; ++j)
    for (uint32_t i = 0; i < kW; ++i)
      m[j * kW + i] = (i - 64.0 - dx) * (i - 64.0 - dx) + (j - 40.0 - dy) * (j - 40.0 - dy) < 1500 &&
                      !(holes && (i * 7 + j * 13) % 29 == 0);
  return m;
}

TEST(StencilPredicted, LosslessWithAndWithoutCoverage) {
  for (auto [w, h] : {std::pair{1u, 1u}, {9u, 5u}, {64u, 64u}, {300u, 7u}}) {
    std::vector<uint8_t> m(w * h), cover(w * h);
    std::mt19937 rng(w);
    for (auto& b : m) b = (rng() % 3) ? 1 : 0;
    for (auto& b : cover) b = (rng() % 2) ? 5 : 0;  // any non-zero is covered
    m[0] = 7;
    std::vector<uint8_t> expect = m;
    expect[0] = 1;
    for (const uint8_t* c : {static_cast<const uint8_t*>(nullptr), static_cast<const uint8_t*>(cover.data())}) {
      auto enc = EncodeStencilPredicted(m.data(), c, w, h);
      ASSERT_TRUE(enc.ok()) << enc.status().ToString();
      EXPECT_EQ(StencilBlobPredicted(*enc), c != nullptr);
      auto dec = DecodeStencil(*enc, w, h, c);
      ASSERT_TRUE(dec.ok()) << dec.status().ToString();
      EXPECT_EQ(*dec, expect);
    }
  }
  EXPECT_EQ(EncodeStencilPredicted(nullptr, nullptr, 0, 4).status().code(), Status::Code::kInvalidArgument);
}

TEST(StencilPredicted, CloseCoverageMakesItSmaller) {
  const auto mask = Disc(0, 0, false), cover = Disc(0.6, -0.4, true);
  auto range = *EncodeStencilRange(mask.data(), kW, kH);
  auto plain = *EncodeStencilPredicted(mask.data(), nullptr, kW, kH);
  auto pred = *EncodeStencilPredicted(mask.data(), cover.data(), kW, kH);
  EXPECT_LT(plain.size(), range.size());
  EXPECT_LT(pred.size(), plain.size());
  EXPECT_EQ(*DecodeStencil(pred, kW, kH, cover.data()), mask);
  EXPECT_EQ(*DecodeStencil(plain, kW, kH, cover.data()), mask);  // an unpredicted blob ignores the map
  // Against another map it decodes to something else, or fails, never crashes.
  const auto other = Disc(9, 3, false);
  auto wrong = DecodeStencil(pred, kW, kH, other.data());
  EXPECT_TRUE(!wrong.ok() || *wrong != mask);
}

TEST(StencilPredicted, CoverageClasses) {
  std::vector<uint8_t> cover(5 * 5, 0), cls;
  cover[12] = 1;  // the centre
  StencilCoverageClasses(cover.data(), 5, 5, &cls);
  EXPECT_EQ(cls[12], 4);  // covered, 1 of its 3x3
  EXPECT_EQ(cls[11], 2);  // uncovered, 1 in its 3x3
  EXPECT_EQ(cls[0], 1);   // uncovered, none in 3x3, one in 5x5
  std::fill(cover.begin(), cover.end(), 1);
  StencilCoverageClasses(cover.data(), 5, 5, &cls);
  EXPECT_EQ(cls[12], 7);  // all 9
  EXPECT_EQ(cls[0], 5);   // a corner: 4 of its 3x3 inside the image
  StencilCoverageClasses(nullptr, 5, 5, &cls);
  EXPECT_EQ(cls, std::vector<uint8_t>(25, 0));
}

TEST(StencilPredicted, BadInput) {
  const auto mask = Disc(0, 0, false), cover = Disc(0.6, -0.4, true);
  auto b = *EncodeStencilPredicted(mask.data(), cover.data(), kW, kH);
  // Truncated: every prefix is refused.
  for (size_t len = 0; len < b.size(); ++len) {
    std::vector<uint8_t> cut(b.begin(), b.begin() + len);
    auto d = DecodeStencil(cut, kW, kH, cover.data());
    EXPECT_EQ(d.status().code(), Status::Code::kCorruption) << len;
  }
  EXPECT_EQ(DecodeStencil(std::vector<uint8_t>(b.begin(), b.begin() + 10), kW, kH, cover.data()).status().ToString(),
            "Corruption: stencil blob of 10 bytes is shorter than its header");
  // Oversized: a byte more, or more bytes than any stencil of this size needs.
  auto longer = b;
  longer.push_back(0);
  EXPECT_NE(DecodeStencil(longer, kW, kH, cover.data()).status().ToString().find("the coded bits end"),
            std::string::npos);
  auto huge = b;
  huge.resize(kImageBlobHeaderSize + 1 + kW * kH / 4 + 65, 0);
  EXPECT_EQ(DecodeStencil(huge, kW, kH, cover.data()).status().ToString(),
            "Corruption: stencil blob: " + std::to_string(kW * kH / 4 + 65) + " coded bytes for " +
                std::to_string(kW * kH) + " pixels");
  // No map for a predicted blob; unknown flags; another size.
  EXPECT_EQ(DecodeStencil(b, kW, kH).status().ToString(),
            "Corruption: stencil blob: predicted from a coverage map, but there is none to predict from");
  auto flags = b;
  flags[kImageBlobHeaderSize] = 3;
  EXPECT_EQ(DecodeStencil(flags, kW, kH, cover.data()).status().ToString(),
            "Corruption: stencil blob: unknown flags 3");
  EXPECT_EQ(DecodeStencil(b, kW + 1, kH, cover.data()).status().ToString(),
            "Corruption: stencil blob: 128x96x1, expected 129x96x1");
  // Corrupted: every flipped byte of the coded bits is refused or decodes to a
  // 0/1 stencil of the right size.
  int refused = 0;
  for (size_t at = kImageBlobHeaderSize + 1; at < b.size(); ++at) {
    auto flip = b;
    flip[at] ^= 0x21;
    auto d = DecodeStencil(flip, kW, kH, cover.data());
    if (!d.ok()) {
      EXPECT_EQ(d.status().code(), Status::Code::kCorruption);
      ++refused;
      continue;
    }
    ASSERT_EQ(d->size(), size_t{kW} * kH);
    for (uint8_t v : *d) ASSERT_LE(v, 1);
  }
  EXPECT_GT(refused, 0);
}

}  // namespace
}  // namespace lf::codec
