// Fuzz target: common/codec/lossy_image.h DecodeLossyImage on AV1 blobs
// (type 11, the SPP rate target's colour; libaom's decoder and our YCbCr).
// Input: [u8 width][u8 height][u8 mask][blob]; mask 0: none, else a pattern
// with some texels uncovered. Invariants of a success: width*height*3 bytes;
// uncovered texels are 0; decoding twice gives the same bits.
#include "common/codec/lossy_image.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

std::vector<uint8_t> Mask(uint32_t w, uint32_t h, uint8_t kind) {
  std::vector<uint8_t> m(size_t{w} * h, 1);
  if (kind == 0) return m;
  for (uint32_t y = 0; y < h; ++y)
    for (uint32_t x = 0; x < w; ++x) m[size_t{y} * w + x] = ((x * x + y * y + kind) % 5) != 0;
  return m;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lf::codec;
  lf::fuzz::Input in(data, size);
  const uint32_t w = in.U8(), h = in.U8();
  const uint8_t mask_kind = in.U8();
  std::span<const uint8_t> blob = in.Rest();
  const size_t n = size_t{w} * h;
  std::vector<uint8_t> mask = Mask(w, h, mask_kind);
  const uint8_t* mp = mask_kind ? mask.data() : nullptr;
  auto img = DecodeLossyImage(blob, w, h, mp);
  if (!img.ok()) return 0;
  LF_FUZZ_CHECK(img->size() == 3 * n);
  if (mp)
    for (size_t i = 0; i < n; ++i)
      if (!mp[i]) LF_FUZZ_CHECK((*img)[3 * i] == 0 && (*img)[3 * i + 1] == 0 && (*img)[3 * i + 2] == 0);
  auto again = DecodeLossyImage(blob, w, h, mp);
  LF_FUZZ_CHECK(again.ok() && *again == *img);
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  using namespace lf::codec;
  std::vector<Bytes> seeds;
  for (auto [w, h] : {std::array<uint32_t, 2>{16, 16}, {7, 3}})
    for (uint8_t mk : {0, 1})
      for (bool c420 : {false, true}) {
        std::vector<uint8_t> mask = Mask(w, h, mk);
        std::vector<uint8_t> img(size_t{w} * h * 3);
        for (size_t i = 0; i < img.size(); ++i) img[i] = static_cast<uint8_t>(100 + (i * 13) % 60);
        for (size_t i = 0; mk && i < mask.size(); ++i)
          if (!mask[i]) img[3 * i] = img[3 * i + 1] = img[3 * i + 2] = 0;
        seeds.push_back(HeadedSeed({static_cast<uint8_t>(w), static_cast<uint8_t>(h), mk},
                                   *EncodeAv1Image(img.data(), mk ? mask.data() : nullptr, w, h, 30, 8, c420)));
      }
  return seeds;
}
