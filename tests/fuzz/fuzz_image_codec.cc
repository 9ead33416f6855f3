// Fuzz target: common/codec/image_codec.h, the SPP image decoders
// (DecodeImage, DecodeResidual, DecodeStencil of the packed and of the
// range-coded stencil and of the predicted stencil with a fixed coverage map,
// DecodeDepth of the 16-bit and of the bounded-error depth
// blobs, zstd-packed, range-coded and warp-predicted, with a fixed stencil and
// a fixed prediction).
// Input: [u8 decoder][u8 width][u8 height][u8 channels][blob].
// Invariants of a success: the output has the size the caller asked for;
// stencils are 0/1; depths are finite or +inf (bounded: finite exactly where
// the stencil is set, and re-encoding stays within its bound); an image or
// stencil re-encodes and decodes to itself (lossless round trip).
#include <cmath>
#include <cstring>

#include "common/codec/image_codec.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

// The prediction of warp-predicted depth blobs (type 12): a ramp with holes.
std::vector<float> Prediction(size_t n) {
  std::vector<float> p(n);
  for (size_t i = 0; i < n; ++i) p[i] = i % 7 == 5 ? INFINITY : 0.25f + 0.0105f * static_cast<float>(i);
  return p;
}

// The coverage map of predicted stencil blobs (type 13): stripes with holes.
std::vector<uint8_t> Coverage(size_t n) {
  std::vector<uint8_t> c(n);
  for (size_t i = 0; i < n; ++i) c[i] = (i / 3) % 4 != 0 && i % 11 != 4;
  return c;
}

std::vector<uint8_t> Pattern(size_t n, uint32_t salt) {
  std::vector<uint8_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<uint8_t>((i * 37 + salt * 11) ^ (i >> 3));
  return v;
}

// A lossless coding's round trip: `again` (what decoded, re-encoded) decodes
// with `decode` to `decoded` again.
template <class Encoded, class Decode, class Decoded>
void CheckRoundTrip(const Encoded& again, Decode decode, const Decoded& decoded) {
  LF_FUZZ_CHECK(again.ok());
  auto back = decode(*again);
  LF_FUZZ_CHECK(back.ok() && *back == decoded);
}

// A decoded stencil: `n` texels, each 0 or 1.
void CheckStencil(const std::vector<uint8_t>& st, size_t n) {
  LF_FUZZ_CHECK(st.size() == n);
  for (uint8_t v : st) LF_FUZZ_CHECK(v <= 1);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lf::codec;
  // Plain names, not a structured binding: the lambdas below capture them.
  const lf::fuzz::ImageInput in = lf::fuzz::ReadImageInput(data, size, 6);
  const uint32_t w = in.w, h = in.h, ch = in.extra;
  const std::span<const uint8_t> blob = in.blob;
  const size_t n = in.texels;
  switch (in.decoder) {
    case 0: {
      auto img = DecodeImage(blob, w, h, ch);
      if (!img.ok()) return 0;
      LF_FUZZ_CHECK(img->size() == n * ch);
      CheckRoundTrip(EncodeImage(img->data(), w, h, ch, 1),
                     [&](const std::vector<uint8_t>& b) { return DecodeImage(b, w, h, ch); }, *img);
      break;
    }
    case 1: {
      if (ch > 4) return 0;  // the prediction buffer is the caller's, sized by the model
      std::vector<uint8_t> pred = Pattern(n * ch, w + h);
      auto img = DecodeResidual(blob, pred.data(), w, h, ch);
      if (!img.ok()) return 0;
      LF_FUZZ_CHECK(img->size() == n * ch);
      CheckRoundTrip(EncodeResidual(img->data(), pred.data(), w, h, ch, 1),
                     [&](const std::vector<uint8_t>& b) { return DecodeResidual(b, pred.data(), w, h, ch); }, *img);
      break;
    }
    case 2: {
      auto st = DecodeStencil(blob, w, h);
      if (!st.ok()) return 0;
      CheckStencil(*st, n);
      auto decode = [&](const std::vector<uint8_t>& b) { return DecodeStencil(b, w, h); };
      CheckRoundTrip(EncodeStencil(st->data(), w, h, 1), decode, *st);
      CheckRoundTrip(EncodeStencilRange(st->data(), w, h), decode, *st);
      break;
    }
    case 5: {  // the predicted stencil: re-encoded with the same map it decodes to itself
      const std::vector<uint8_t> cover = Coverage(n);
      auto st = DecodeStencil(blob, w, h, cover.data());
      if (!st.ok()) return 0;
      CheckStencil(*st, n);
      for (const uint8_t* c : {static_cast<const uint8_t*>(nullptr), static_cast<const uint8_t*>(cover.data())}) {
        auto again = EncodeStencilPredicted(st->data(), c, w, h);
        LF_FUZZ_CHECK(again.ok() && StencilBlobPredicted(*again) == (c != nullptr));
        CheckRoundTrip(again, [&](const std::vector<uint8_t>& b) { return DecodeStencil(b, w, h, c); }, *st);
      }
      break;
    }
    case 3: {
      auto d = DecodeDepth(blob, w, h);
      if (!d.ok()) return 0;
      LF_FUZZ_CHECK(d->size() == n);
      for (float v : *d) LF_FUZZ_CHECK(std::isfinite(v) || v == INFINITY);
      break;
    }
    case 4: {  // bounded depth: decoded with a stencil, finite exactly where it is set
      std::vector<uint8_t> mask(n);
      for (size_t i = 0; i < n; ++i) mask[i] = (i % 3) != 0;
      const std::vector<float> prediction = Prediction(n);
      auto d = DecodeDepth(blob, w, h, mask.data(), prediction.data());
      // A 16-bit blob decodes without the mask (its zero code marks the holes;
      // DecodeSppChunk checks them against the stencil).
      if (!d.ok() || DepthBlobCoding(blob) < 1) return 0;
      LF_FUZZ_CHECK(d->size() == n);
      for (size_t i = 0; i < n; ++i) LF_FUZZ_CHECK(std::isfinite((*d)[i]) == (mask[i] != 0));
      // Re-encoding the decoded depth at the same bound (either coding)
      // round-trips within it, and both codings decode to the same depth.
      std::vector<float> first;
      for (int coding : {1, 2}) {
        auto again = EncodeDepthBounded(d->data(), mask.data(), w, h, 0.01, 1, coding);
        LF_FUZZ_CHECK(again.ok() || again.status().code() == lf::Status::Code::kInvalidArgument);
        if (!again.ok()) continue;
        LF_FUZZ_CHECK(DepthBlobCoding(again->bytes) == coding);
        auto back = DecodeDepth(again->bytes, w, h, mask.data());
        LF_FUZZ_CHECK(back.ok());
        for (size_t i = 0; i < n; ++i)
          if (mask[i]) LF_FUZZ_CHECK(std::fabs(double((*back)[i]) - (*d)[i]) <= 0.01);
        if (first.empty()) first = *back;
        else LF_FUZZ_CHECK(std::memcmp(first.data(), back->data(), n * sizeof(float)) == 0);
      }
      // The warp-predicted coding keeps the bound too (its reconstruction is
      // its own).
      auto warped = EncodeDepthBounded(d->data(), mask.data(), w, h, 0.01, 1, 3, prediction.data());
      LF_FUZZ_CHECK(warped.ok() || warped.status().code() == lf::Status::Code::kInvalidArgument);
      if (warped.ok()) {
        LF_FUZZ_CHECK(DepthBlobCoding(warped->bytes) == 3);
        auto back = DecodeDepth(warped->bytes, w, h, mask.data(), prediction.data());
        LF_FUZZ_CHECK(back.ok());
        for (size_t i = 0; i < n; ++i)
          if (mask[i]) LF_FUZZ_CHECK(std::fabs(double((*back)[i]) - (*d)[i]) <= 0.01);
      }
      break;
    }
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  using namespace lf::codec;
  std::vector<Bytes> seeds;
  auto add = [&](uint8_t which, uint32_t w, uint32_t h, uint32_t ch, const std::vector<uint8_t>& blob) {
    seeds.push_back(ImageSeed(which, w, h, static_cast<uint8_t>(ch), blob));
  };
  for (auto [w, h, ch] : {std::array<uint32_t, 3>{8, 8, 3}, {5, 3, 1}, {16, 2, 4}, {1, 1, 2}}) {
    std::vector<uint8_t> img = Pattern(size_t{w} * h * ch, 1);
    add(0, w, h, ch, *EncodeImage(img.data(), w, h, ch, 3));
    std::vector<uint8_t> pred = Pattern(size_t{w} * h * ch, w + h);
    add(1, w, h, ch, *EncodeResidual(img.data(), pred.data(), w, h, ch, 3));
    std::vector<uint8_t> mask(size_t{w} * h);
    std::vector<float> depth(mask.size());
    for (size_t i = 0; i < mask.size(); ++i) {
      mask[i] = (i % 3) != 0;
      depth[i] = mask[i] ? 0.25f + 0.01f * static_cast<float>(i) : INFINITY;
    }
    add(2, w, h, 0, *EncodeStencil(mask.data(), w, h, 3));
    add(2, w, h, 0, *EncodeStencilRange(mask.data(), w, h));
    add(5, w, h, 0, *EncodeStencilPredicted(mask.data(), nullptr, w, h));
    add(5, w, h, 0, *EncodeStencilPredicted(mask.data(), Coverage(mask.size()).data(), w, h));
    add(3, w, h, 0, EncodeDepth(depth.data(), mask.data(), w, h, 3)->bytes);
    add(4, w, h, 0, EncodeDepthBounded(depth.data(), mask.data(), w, h, 0.004, 3)->bytes);
    add(4, w, h, 0, EncodeDepthBounded(depth.data(), mask.data(), w, h, 0.004, 3, 2)->bytes);
    add(4, w, h, 0,
        EncodeDepthBounded(depth.data(), mask.data(), w, h, 0.004, 3, 3, Prediction(mask.size()).data())->bytes);
  }
  return seeds;
}
