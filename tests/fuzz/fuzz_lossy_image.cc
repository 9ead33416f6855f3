// Fuzz target: common/codec/lossy_image.h DecodeLossyImage (WebP) and
// DecodeNearLosslessImage (with and without a prediction).
// Input: [u8 decoder][u8 width][u8 height][u8 mask][blob]; mask 0: none
// (near-lossless: all covered), else a pattern with some texels uncovered.
// Invariants of a success: width*height*3 bytes; uncovered texels are 0.
#include "common/codec/lossy_image.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

std::vector<uint8_t> Mask(uint32_t w, uint32_t h, uint8_t kind) {
  std::vector<uint8_t> m(size_t{w} * h, 1);
  if (kind == 0) return m;  // every texel covered
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) m[size_t{y} * w + x] = ((x * x + y * y + kind) % 5) != 0;
  return m;
}

std::vector<uint8_t> Pattern(size_t n) {
  std::vector<uint8_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<uint8_t>(100 + (i * 13) % 60);
  return v;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lf::codec;
  const auto [which, w, h, mask_kind, blob, n] = lf::fuzz::ReadImageInput(data, size, 3);
  std::vector<uint8_t> mask = Mask(w, h, mask_kind);
  // WebP may go without a mask; near-lossless needs one (kind 0: all covered).
  const uint8_t* mp = (mask_kind || which != 0) ? mask.data() : nullptr;
  lf::StatusOr<std::vector<uint8_t>> img = std::vector<uint8_t>{};
  if (which == 0) {
    img = DecodeLossyImage(blob, w, h, mp);
  } else if (which == 1) {
    img = DecodeNearLosslessImage(blob, w, h, mp);
  } else {
    std::vector<uint8_t> pred = Pattern(3 * n);
    img = DecodeNearLosslessImage(blob, w, h, mp, pred.data());
  }
  if (!img.ok()) return 0;
  LF_FUZZ_CHECK(img->size() == 3 * n);
  if (mp)
    for (size_t i = 0; i < n; ++i)
      if (!mp[i]) LF_FUZZ_CHECK((*img)[3 * i] == 0 && (*img)[3 * i + 1] == 0 && (*img)[3 * i + 2] == 0);
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  using namespace lf::codec;
  std::vector<Bytes> seeds;
  auto add = [&](uint8_t which, uint32_t w, uint32_t h, uint8_t mask, const std::vector<uint8_t>& blob) {
    seeds.push_back(ImageSeed(which, w, h, mask, blob));
  };
  for (auto [w, h] : {std::array<uint32_t, 2>{16, 16}, {7, 3}}) {
    for (uint8_t mk : {0, 1}) {
      std::vector<uint8_t> mask = Mask(w, h, mk);
      const uint8_t* mp = mk ? mask.data() : nullptr;
      const uint8_t* np = mask.data();
      std::vector<uint8_t> img = Pattern(size_t{w} * h * 3);
      for (size_t i = 0; mp && i < mask.size(); ++i)
        if (!mask[i]) img[3 * i] = img[3 * i + 1] = img[3 * i + 2] = 0;
      add(0, w, h, mk, *EncodeLossyImage(img.data(), mp, w, h, 70, 4));
      add(1, w, h, mk, *EncodeNearLosslessImage(img.data(), np, w, h, 2, 3));
      // Made against the target's prediction (Pattern).
      add(2, w, h, mk, *EncodeNearLosslessImage(img.data(), np, w, h, 1, 3, Pattern(size_t{w} * h * 3).data()));
    }
  }
  return seeds;
}
