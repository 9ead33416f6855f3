// SPP bounded-error depth (common/codec/image_codec.h EncodeDepthBounded, blob
// types 8, 9 and 12 (predicted from the parent's warped depth); `lfbuild spp --depth-max-error E`, and the rate target's per-image
// choice): the blob's bound, round trip and bad input; builds whose depth stays
// within E texels with the stencil exact; the rate target's determinism across
// thread counts; and files written before the bounded coding existed (kept in
// tests/model/data) still decoding.
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "common/codec/image_codec.h"
#include "common/codec/lossy_image.h"
#include "common/util/file.h"
#include "tests/model/spp_test_util.h"

namespace lf {
namespace {

using model::SppModel;
using namespace testing;  // the SPP test helpers (tests/model/spp_test_util.h)

// A 60x40 depth map: a tilted plane and a bump on a disc, a step edge, holes.
struct DepthMap {
  static constexpr uint32_t w = 60, h = 40;
  std::vector<float> d = std::vector<float>(w * h, INFINITY);
  std::vector<uint8_t> mask = std::vector<uint8_t>(w * h, 0);
  DepthMap() {
    for (uint32_t j = 0; j < h; ++j)
      for (uint32_t i = 0; i < w; ++i) {
        double x = i - 30.0, y = j - 20.0;
        if (x * x / 900 + y * y / 400 > 1 || (i % 17 == 3 && j % 5 == 1)) continue;
        size_t k = j * w + i;
        mask[k] = 1;
        d[k] = static_cast<float>(0.2 + 0.004 * i - 0.002 * j + 0.05 * std::exp(-(x * x + y * y) / 50) +
                                  (i > 40 ? 0.1 : 0.0));
      }
  }
};

// Flips one byte at every `stride`-th offset of `blob` from `first` on: each
// damaged blob either still decodes, with values finite exactly on the
// stencil `mask`, or is refused as Corruption. Returns how many were refused.
template <class Decode>
int CountRefusedByteFlips(const std::vector<uint8_t>& blob, size_t first, size_t stride,
                          const std::vector<uint8_t>& mask, Decode decode) {
  int refused = 0;
  for (size_t at = first; at < blob.size(); at += stride) {
    auto flip = blob;
    flip[at] ^= 0x5a;
    auto d = decode(flip);
    if (!d.ok()) {
      EXPECT_EQ(d.status().code(), Status::Code::kCorruption) << "byte " << at;
      ++refused;
      continue;
    }
    for (size_t k = 0; k < mask.size(); ++k) {
      if (std::isfinite((*d)[k]) != (mask[k] != 0)) {
        ADD_FAILURE() << "byte " << at << " flipped: texel " << k << " finite off the stencil or not on it";
        return refused;
      }
    }
  }
  return refused;
}

// The bad-input checks of a bounded depth blob `b` (stencil `mask`), with
// `decode` its decoder: every truncation is Corruption; the coded-byte count
// (bytes 36..39) is the length past the 40-byte header, and one byte more is
// refused naming both; byte flips from `flips_from` on (CountRefusedByteFlips)
// are refused at least once. Returns the count.
template <class Decode>
uint32_t ExpectBoundedBlobChecks(const std::vector<uint8_t>& b, const std::vector<uint8_t>& mask, size_t flips_from,
                                 Decode decode) {
  for (size_t len = 0; len < b.size(); ++len) {
    std::vector<uint8_t> cut(b.begin(), b.begin() + len);
    EXPECT_EQ(decode(cut).status().code(), Status::Code::kCorruption) << len;
  }
  const uint32_t nbytes = b[36] | b[37] << 8 | b[38] << 16 | uint32_t{b[39]} << 24;
  EXPECT_EQ(nbytes, b.size() - 40);
  auto longer = b;
  longer.push_back(0);
  EXPECT_EQ(decode(longer).status().ToString(), "Corruption: bounded depth blob: " + std::to_string(nbytes + 1) +
                                                    " coded bytes, the header says " + std::to_string(nbytes));
  EXPECT_GT(CountRefusedByteFlips(b, flips_from, 1, mask, decode), 0);
  return nbytes;
}

class BoundedDepthCoding : public ::testing::TestWithParam<int> {};
INSTANTIATE_TEST_SUITE_P(Codings, BoundedDepthCoding, ::testing::Values(1, 2));

TEST_P(BoundedDepthCoding, ErrorBoundRoundTripAndSize) {
  const int coding = GetParam();
  DepthMap m;
  auto lossless = codec::EncodeDepth(m.d.data(), m.mask.data(), m.w, m.h, 9);
  ASSERT_TRUE(lossless.ok());
  size_t last = SIZE_MAX;
  for (double bound : {0.0005, 0.002, 0.008}) {
    auto e = codec::EncodeDepthBounded(m.d.data(), m.mask.data(), m.w, m.h, bound, 9, coding);
    ASSERT_TRUE(e.ok()) << e.status().ToString();
    EXPECT_EQ(codec::DepthBlobCoding(e->bytes), coding);
    if (coding == 2) {  // the same reconstruction as coding 1, in fewer bytes
      auto zstd = codec::EncodeDepthBounded(m.d.data(), m.mask.data(), m.w, m.h, bound, 19, 1);
      ASSERT_TRUE(zstd.ok());
      EXPECT_LT(e->bytes.size(), zstd->bytes.size()) << bound;
      EXPECT_EQ(*codec::DecodeDepth(e->bytes, m.w, m.h, m.mask.data()),
                *codec::DecodeDepth(zstd->bytes, m.w, m.h, m.mask.data()));
    }
    EXPECT_LE(e->max_error, bound);
    EXPECT_GT(e->max_error, bound / 4);  // the bound is used, not wasted
    EXPECT_LT(e->bytes.size(), last);    // a looser bound is smaller
    last = e->bytes.size();
    auto back = codec::DecodeDepth(e->bytes, m.w, m.h, m.mask.data());
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    double worst = 0;
    for (size_t k = 0; k < m.d.size(); ++k) {
      if (!m.mask[k]) {
        EXPECT_TRUE(std::isinf((*back)[k]));
        continue;
      }
      worst = std::max(worst, std::fabs(double((*back)[k]) - m.d[k]));
    }
    EXPECT_EQ(worst, e->max_error);  // the encoder reports the decoder's error
  }
  EXPECT_LT(last * 4, lossless->bytes.size());
  EXPECT_EQ(codec::DepthBlobCoding(lossless->bytes), 0);
  // No covered texel at all, and a single one.
  std::vector<uint8_t> none(m.w * m.h, 0), one(m.w * m.h, 0);
  one[77] = 1;
  std::vector<float> d1(m.w * m.h, 0.75f);
  for (auto* mk : {&none, &one}) {
    auto e = codec::EncodeDepthBounded(d1.data(), mk->data(), m.w, m.h, 0.01, 3, coding);
    ASSERT_TRUE(e.ok());
    auto back = codec::DecodeDepth(e->bytes, m.w, m.h, mk->data());
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(std::isinf((*back)[77]), mk == &none);
    if (mk == &one) {
      EXPECT_NEAR((*back)[77], 0.75f, 0.01);
    }
  }
}

TEST(BoundedDepth, BadArgumentsAndCorruptBlobs) {
  DepthMap m;
  const uint32_t w = m.w, h = m.h;
  EXPECT_EQ(codec::EncodeDepthBounded(m.d.data(), nullptr, w, h, 0.01).status().ToString(),
            "InvalidArgument: bounded depth needs a mask");
  EXPECT_EQ(codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, 0).status().code(),
            Status::Code::kInvalidArgument);
  EXPECT_EQ(codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, 1e-9).status().ToString(),
            "InvalidArgument: bounded depth: max error too small for the depth range");
  auto e = codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, 0.002, 3);
  ASSERT_TRUE(e.ok());
  const std::vector<uint8_t>& b = e->bytes;
  auto decode = [&](const std::vector<uint8_t>& blob) {
    return codec::DecodeDepth(blob, w, h, m.mask.data()).status().ToString();
  };
  // Without the stencil, with the wrong size, truncated at every length.
  EXPECT_EQ(codec::DecodeDepth(b, w, h).status().ToString(),
            "Corruption: bounded depth blob: no stencil to decode it with");
  EXPECT_EQ(codec::DecodeDepth(b, w + 1, h, std::vector<uint8_t>((w + 1) * h, 1).data()).status().code(),
            Status::Code::kCorruption);
  for (size_t len = 0; len < b.size(); len += std::max<size_t>(1, b.size() / 40)) {
    std::vector<uint8_t> cut(b.begin(), b.begin() + len);
    EXPECT_FALSE(codec::DecodeDepth(cut, w, h, m.mask.data()).ok()) << len;
  }
  EXPECT_EQ(decode(std::vector<uint8_t>(b.begin(), b.begin() + 20)),
            "Corruption: bounded depth blob of 20 bytes is shorter than its header");
  auto has = [&](const std::vector<uint8_t>& blob, const std::string& what) {
    const std::string got = decode(blob);
    EXPECT_NE(got.find(what), std::string::npos) << got;
  };
  // Oversized: bytes after the zstd frame; a symbol count the frame does not
  // hold; a count above 5 per covered texel.
  auto longer = b;
  longer.push_back(0);
  has(longer, "Corruption: bounded depth blob: zstd");
  size_t covered = 0;
  for (uint8_t v : m.mask) covered += v;
  const uint32_t nsym = b[36] | b[37] << 8 | b[38] << 16 | uint32_t{b[39]} << 24;
  auto count = b;
  count[36] = static_cast<uint8_t>(nsym + 1);
  count[37] = static_cast<uint8_t>((nsym + 1) >> 8);
  EXPECT_EQ(decode(count), "Corruption: bounded depth blob: zstd frame holds " + std::to_string(nsym) +
                               " bytes, expected " + std::to_string(nsym + 1));
  auto huge = b;
  huge[39] = 0x01;
  has(huge, "Corruption: bounded depth blob: " + std::to_string(nsym + (1u << 24)) + " symbol bytes for " +
                std::to_string(covered) + " covered pixels");
  // Corrupted fields: a non-finite origin, a zero step, a range above 2^24, a
  // flipped byte inside the frame.
  auto origin = b;
  const double nan = NAN;
  std::memcpy(&origin[16], &nan, 8);
  has(origin, "Corruption: bounded depth blob: bad origin");
  auto step = b;
  std::memset(&step[24], 0, 8);
  has(step, "or step 0.0");
  auto range = b;
  range[35] = 0x40;
  has(range, "Corruption: bounded depth blob: range of");
  CountRefusedByteFlips(b, 44, 7, m.mask,
                        [&](const std::vector<uint8_t>& x) { return codec::DecodeDepth(x, w, h, m.mask.data()); });
  // A stencil with fewer covered texels than the blob's symbols.
  std::vector<uint8_t> fewer = m.mask;
  for (size_t k = 0; k < fewer.size() / 2; ++k) fewer[k] = 0;
  EXPECT_EQ(codec::DecodeDepth(b, w, h, fewer.data()).status().code(), Status::Code::kCorruption);
}

// Depth coding 2 (blob type 9): truncated at every length, one byte more, a
// byte count that disagrees, flipped bytes (a Corruption, or depth finite
// exactly on the stencil), a stencil with fewer covered texels.
TEST(BoundedDepth, RangeCodedCorruptBlobs) {
  DepthMap m;
  const uint32_t w = m.w, h = m.h;
  EXPECT_EQ(codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, 0.01, 3, 4).status().ToString(),
            "InvalidArgument: bounded depth: coding 4");
  EXPECT_EQ(codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, 0.01, 3, 3).status().ToString(),
            "InvalidArgument: bounded depth: coding 3 needs a prediction");
  auto e = codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, 0.002, 3, 2);
  ASSERT_TRUE(e.ok());
  const std::vector<uint8_t>& b = e->bytes;
  auto decode = [&](const std::vector<uint8_t>& blob) {
    return codec::DecodeDepth(blob, w, h, m.mask.data()).status().ToString();
  };
  ASSERT_EQ(decode(b), "OK");
  const uint32_t nbytes = ExpectBoundedBlobChecks(
      b, m.mask, 40, [&](const std::vector<uint8_t>& x) { return codec::DecodeDepth(x, w, h, m.mask.data()); });
  auto both = b;  // one byte more, and a count that agrees: the symbols end before its bytes
  both.push_back(0);
  both[36] = static_cast<uint8_t>(nbytes + 1);
  both[37] = static_cast<uint8_t>((nbytes + 1) >> 8);
  EXPECT_NE(decode(both).find("Corruption: bounded depth blob: the coded symbols end"), std::string::npos)
      << decode(both);
  auto huge = b;
  huge.resize(40 + 6 * 2400);
  huge[36] = static_cast<uint8_t>(huge.size() - 40);
  huge[37] = static_cast<uint8_t>((huge.size() - 40) >> 8);
  EXPECT_NE(decode(huge).find("coded bytes for"), std::string::npos) << decode(huge);
  std::vector<uint8_t> fewer = m.mask;
  for (size_t k = 0; k < fewer.size() / 2; ++k) fewer[k] = 0;
  EXPECT_EQ(codec::DecodeDepth(b, w, h, fewer.data()).status().code(), Status::Code::kCorruption);
}

// A prediction of DepthMap's depth as a warped parent gives it: off by a
// little (within the parent's coarser reconstruction), missing in a few holes
// and wrong on a band along the step edge (disocclusion).
std::vector<float> Predicted(const DepthMap& m, double off) {
  std::vector<float> p = m.d;
  for (uint32_t j = 0; j < m.h; ++j)
    for (uint32_t i = 0; i < m.w; ++i) {
      const size_t k = j * m.w + i;
      if (!m.mask[k]) continue;
      if ((i * 7 + j * 3) % 23 == 0) p[k] = INFINITY;                       // no parent texel landed here
      else if (i == 41 || i == 42) p[k] -= 0.1f;                           // the background across the edge
      else p[k] += static_cast<float>(off * std::sin(0.37 * i + 0.11 * j));  // the parent's error
    }
  return p;
}

// Depth coding 3 (blob type 12): the bound holds whatever the prediction, a
// good prediction makes it smaller than coding 2, the decoder needs the same
// prediction, and bad blobs (truncated at every length, one byte more,
// flipped bytes) are a Corruption or decode finite exactly on the stencil.
TEST(BoundedDepth, WarpPredictedCoding) {
  DepthMap m;
  const uint32_t w = m.w, h = m.h;
  const double bound = 0.002;
  auto plain = codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, bound, 3, 2);
  ASSERT_TRUE(plain.ok());
  const std::vector<float> good = Predicted(m, 0.3 * bound);
  std::vector<float> bad = good;  // a useless prediction: the bound must still hold
  for (size_t k = 0; k < bad.size(); ++k) bad[k] = static_cast<float>(0.05 * ((k * 37) % 11));
  for (const std::vector<float>* pred : std::initializer_list<const std::vector<float>*>{&good, &bad}) {
    auto e = codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, bound, 3, 3, pred->data());
    ASSERT_TRUE(e.ok()) << e.status().ToString();
    EXPECT_EQ(codec::DepthBlobCoding(e->bytes), 3);
    EXPECT_LE(e->max_error, bound);
    auto back = codec::DecodeDepth(e->bytes, w, h, m.mask.data(), pred->data());
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    double worst = 0;
    for (size_t k = 0; k < m.d.size(); ++k) {
      ASSERT_EQ(std::isfinite((*back)[k]), m.mask[k] != 0) << k;
      if (m.mask[k]) worst = std::max(worst, std::fabs(double((*back)[k]) - m.d[k]));
    }
    EXPECT_EQ(worst, e->max_error);
    if (pred == &good) {
      EXPECT_LT(e->bytes.size() * 10, plain->bytes.size() * 8);  // >= 20% smaller
    }
  }
  auto e = codec::EncodeDepthBounded(m.d.data(), m.mask.data(), w, h, bound, 3, 3, good.data());
  ASSERT_TRUE(e.ok());
  const std::vector<uint8_t>& b = e->bytes;
  auto decode = [&](const std::vector<uint8_t>& blob) {
    return codec::DecodeDepth(blob, w, h, m.mask.data(), good.data()).status().ToString();
  };
  ASSERT_EQ(decode(b), "OK");
  EXPECT_EQ(codec::DecodeDepth(b, w, h, m.mask.data()).status().ToString(),
            "Corruption: warp-predicted depth blob: no parent depth to predict from");
  // Another prediction decodes to other depths (the bound is not kept).
  auto other = codec::DecodeDepth(b, w, h, m.mask.data(), bad.data());
  EXPECT_TRUE(!other.ok() || *other != *codec::DecodeDepth(b, w, h, m.mask.data(), good.data()));
  ExpectBoundedBlobChecks(b, m.mask, 16, [&](const std::vector<uint8_t>& x) {
    return codec::DecodeDepth(x, w, h, m.mask.data(), good.data());
  });
}

// lfbuild spp --depth-max-error E: the stencil exact, every covered depth
// within E texels of the lossless build's, depth bytes smaller, reported per
// depth coding; E = 0 is the lossless coding.
TEST(SppDepth, BuildKeepsTheBoundAndTheStencil) {
  auto o = Tiny(1, 40);
  auto [lossless, bounded, a, b] =
      MustBuildLosslessAndCoded("torus", o, [](SppBuildOptions& c) { c.depth_max_error = 2; });
  const auto& lb = lossless.report["bytes"];
  const auto& bb = bounded.report["bytes"];
  EXPECT_LT(bb["depth"].get<uint64_t>() * 2, lb["depth"].get<uint64_t>()) << bb.dump();
  // Roots range coded on their own (coding 2), children predicted from the
  // parent's warped depth (coding 3).
  EXPECT_EQ(bb["depth_per_coding"]["bounded_range"].get<uint64_t>() +
                bb["depth_per_coding"]["bounded_warp"].get<uint64_t>(),
            bb["depth"].get<uint64_t>());
  EXPECT_GT(bb["depth_per_coding"]["bounded_warp"].get<uint64_t>(), 0u);
  EXPECT_EQ(bb["depth_per_coding"]["bounded"].get<uint64_t>(), 0u);
  EXPECT_EQ(bb["depth_per_coding"]["lossless16"].get<uint64_t>(), 0u);
  EXPECT_EQ(lb["depth_per_coding"]["lossless16"].get<uint64_t>(), lb["depth"].get<uint64_t>());
  EXPECT_EQ(bb["layers_per_depth_coding"]["bounded_range"].get<uint64_t>(), 20u);
  EXPECT_EQ(bb["layers_per_depth_coding"]["bounded_warp"].get<uint64_t>(),
            bounded.report["images"].get<uint64_t>() - 20u);
  EXPECT_EQ(bounded.report["depth_error_texels"].get<double>(), 2.0);
  // Colour stays lossless; the children's warp uses the decoded (coarser)
  // depth, so their residuals cost a little more.
  EXPECT_LT(bb["image_stored"].get<double>(), 1.1 * lb["image_stored"].get<double>());
  EXPECT_EQ(b.params().depth_error_texels(), 2.0);
  ASSERT_EQ(a.pencil_count(), b.pencil_count());
  double worst = 0;
  for (size_t i = 0; i < a.pencil_count(); ++i) {
    const auto& la = a.pencil(i).layers[0];
    const auto& lbb = b.pencil(i).layers[0];
    ASSERT_EQ(la.stencil, lbb.stencil);
    ASSERT_EQ(la.rgb, lbb.rgb);  // lossless colour
    const double texel = a.pencil(i).frame.texel;
    for (size_t k = 0; k < la.stencil.size(); ++k)
      if (la.stencil[k]) worst = std::max(worst, std::fabs(double(la.depth[k]) - lbb.depth[k]) / texel);
  }
  // Against the 16-bit lossless depth (itself within 1/65534 of the range).
  EXPECT_LE(worst, 2.0 + 0.01);
  EXPECT_GT(worst, 0.5);
  o.depth_max_error = 8.5;
  EXPECT_EQ(testing::BuildError("torus", o), "InvalidArgument: --depth-max-error must be in 0..8 texels (0 = lossless)");
  o.depth_max_error = 1;
  o.plane = model::SppPlane::kFit;
  EXPECT_EQ(testing::BuildError("torus", o), "InvalidArgument: --depth-max-error needs --plane depth or multi");
  model::SppChunkStats st;
  EXPECT_EQ(model::EncodeSppChunk(a.pencil(0), nullptr, true, true, 3, &st, 0, 0, 0, model::kSppDepthAuto)
                .status()
                .ToString(),
            "InvalidArgument: pencil " + std::to_string(a.pencil(0).id.id()) +
                " (level 0): automatic depth bound needs a target PSNR");
}

// --target-psnr: the depth bound chosen per image from the ladder (finer at
// level 0, where the angular radius is larger), every image's colour still at
// or above the target, and the same bytes for 1 and 2 threads.
TEST(SppDepth, RateTargetChoosesTheBoundAndIsDeterministic) {
  auto o = Tiny(2, 40);
  o.target_psnr = 36;
  auto one = testing::MustBuildSameAcrossThreads("torus", o, 1, 2);
  EXPECT_EQ(one.report["depth_error_texels"].get<double>(), model::kSppDepthAuto);
  auto per = one.report["layers_per_depth_error"]["layers"].get<std::vector<uint64_t>>();
  ASSERT_EQ(per.size(), model::kSppDepthLadder.size());
  uint64_t lossy_depth = 0;
  for (size_t r = 1; r < per.size(); ++r) lossy_depth += per[r];
  EXPECT_GT(lossy_depth, 0u) << one.report["layers_per_depth_error"].dump();
  auto lossless = MustBuild("torus", Tiny(2, 40));
  SppModel a = MustLoad(lossless.file), b = MustLoad(one.file);
  for (size_t i = 0; i < a.pencil_count(); ++i) {
    const auto& la = a.pencil(i).layers[0];
    const auto& lb = b.pencil(i).layers[0];
    ASSERT_EQ(la.stencil, lb.stencil);
    ASSERT_GE(codec::CoveredPsnr(la.rgb.data(), lb.rgb.data(), la.stencil.data(), la.stencil.size()),
              36.0 - model::kSppColourBlendDb)
        << i;
    for (size_t k = 0; k < la.stencil.size(); ++k)
      if (la.stencil[k]) {
        ASSERT_LE(std::fabs(double(la.depth[k]) - lb.depth[k]),
                  (model::kSppMaxDepthError + 0.01) * a.pencil(i).frame.texel);
      }
  }
  // Without the warp every level is coded in one parallel pass: still the same
  // bytes for 1 and 2 threads.
  auto nw = Tiny(1, 24);
  nw.target_psnr = 36;
  nw.warp = false;
  nw.threads = 1;
  auto nw1 = MustBuild("torus", nw);
  nw.threads = 2;
  EXPECT_EQ(nw1.file, MustBuild("torus", nw).file);
  // An explicit bound overrides the per-image choice.
  o.depth_max_error = 0;
  auto exact = MustBuild("torus", o);
  EXPECT_EQ(exact.report["bytes"]["depth_per_coding"]["bounded"].get<uint64_t>(), 0u);
  EXPECT_EQ(exact.report["bytes"]["depth_per_coding"]["bounded_range"].get<uint64_t>(), 0u);
  EXPECT_EQ(exact.report["bytes"]["depth_per_coding"]["bounded_warp"].get<uint64_t>(), 0u);
  EXPECT_GT(one.report["bytes"]["depth_per_coding"]["bounded_warp"].get<uint64_t>(), 0u);
  // Without the warp the children's depth is coded on its own (coding 2).
  auto nw_report = MustBuild("torus", nw).report;
  EXPECT_EQ(nw_report["bytes"]["depth_per_coding"]["bounded_warp"].get<uint64_t>(), 0u);
}

// A child whose depth is warp-predicted (coding 3) does not decode without its
// parent, nor against another parent whose depth differs.
TEST(SppDepth, WarpPredictedDepthNeedsItsParent) {
  auto o = Tiny(1, 24);
  o.depth_max_error = 2;
  auto built = MustBuild("torus", o);
  auto r = codec::ModelReader::FromBytes(built.file, "t.lfm");
  ASSERT_TRUE(r.ok());
  SppModel m = MustLoad(built.file);
  const auto& chunks = r->chunks();
  ASSERT_EQ(chunks.size(), 80u);
  const auto& c = chunks[20];  // the first child
  auto raw = r->ReadChunk(c.index);
  ASSERT_TRUE(raw.ok());
  geometry::PatchId id(c.key);
  const model::SppPencil& parent = m.pencil(static_cast<size_t>(m.ImageOf(id.Parent())));
  auto good = model::DecodeSppChunk(*raw, id, 1, true, 26, &parent);
  ASSERT_TRUE(good.ok()) << good.status().ToString();
  EXPECT_EQ(good->layers[0].depth, m.pencil(c.index).layers[0].depth);
  // The stencil, decoded first, is warp-predicted too (its own blob type;
  // the depth's message: SppStencil.OldStencilCodingsStillDecode).
  EXPECT_EQ(model::DecodeSppChunk(*raw, id, 1, true, 26, nullptr).status().ToString(),
            "Corruption: pencil " + std::to_string(c.key) +
                " (level 1): layer 0: warp-predicted stencil but no parent stencil to predict from");
  model::SppPencil moved = parent;
  for (float& z : moved.layers[0].depth) z += 0.05f;
  auto wrong = model::DecodeSppChunk(*raw, id, 1, true, 26, &moved);
  EXPECT_TRUE(!wrong.ok() || wrong->layers[0].depth != good->layers[0].depth);
}

constexpr uint64_t kOldTargetRgbHash = 17148047497591313408ull;

// Files written before depth coding 1 existed (by the previous lfbuild: a
// lossless and a rate-target torus, level 1) decode, with 16-bit depth.
TEST(SppDepth, OldFilesStillDecode) {
  for (const char* name : {"spp_v1_lossless.lfm", "spp_v1_target.lfm"}) {
    auto bytes = ReadFileBytes(std::string(LF_MODEL_TEST_DATA) + "/" + name);
    ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
    SppModel m = MustLoad(*bytes);
    EXPECT_EQ(m.pencil_count(), 80u) << name;
    EXPECT_EQ(m.params().depth_error_texels(), 0.0);
    auto r = codec::ModelReader::FromBytes(*bytes, name);
    ASSERT_TRUE(r.ok());
    for (const auto& c : r->chunks()) {
      const SppModel& mm = m;
      const auto& p = mm.pencil(c.index);
      for (size_t k = 0; k < p.layers[0].stencil.size(); ++k)
        ASSERT_EQ(p.layers[0].stencil[k] != 0, std::isfinite(p.layers[0].depth[k]));
    }
  }
  // The WebP-coded file's colour decodes to the same bits as before the AV1
  // blob type existed (FNV-1a of every decoded image; the WebP path is unchanged,
  // so a change to it shows here).
  auto bytes = ReadFileBytes(std::string(LF_MODEL_TEST_DATA) + "/spp_v1_target.lfm");
  ASSERT_TRUE(bytes.ok());
  SppModel m = MustLoad(*bytes);
  uint64_t h = 1469598103934665603ull;
  for (size_t i = 0; i < m.pencil_count(); ++i)
    for (uint8_t v : m.pencil(i).layers[0].rgb) h = (h ^ v) * 1099511628211ull;
  EXPECT_EQ(h, kOldTargetRgbHash);
}

// FNV-1a of every decoded image and depth of spp_v2_target.lfm; the previous
// lftool rendered this file to the same pixels.
constexpr uint64_t kV2TargetHash = 15444621081030217189ull;

// A file written before depth coding 3 existed (the previous lfbuild: torus,
// level 1, 24 texels, --target-psnr 36, children's depth in coding 2, AV1
// colour) decodes to the same bits.
TEST(SppDepth, RangeCodedDepthFilesStillDecode) {
  auto bytes = ReadFileBytes(std::string(LF_MODEL_TEST_DATA) + "/spp_v2_target.lfm");
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  SppModel m = MustLoad(*bytes);
  ASSERT_EQ(m.pencil_count(), 80u);
  uint64_t h = 1469598103934665603ull;
  for (size_t i = 0; i < m.pencil_count(); ++i) {
    const auto& l = m.pencil(i).layers[0];
    for (uint8_t v : l.rgb) h = (h ^ v) * 1099511628211ull;
    for (float z : l.depth) {
      uint32_t u;
      std::memcpy(&u, &z, 4);
      for (int b = 0; b < 4; ++b) h = (h ^ ((u >> (8 * b)) & 0xff)) * 1099511628211ull;
    }
  }
  EXPECT_EQ(h, kV2TargetHash);
  auto r = codec::ModelReader::FromBytes(*bytes, "v2");
  ASSERT_TRUE(r.ok());
  auto raw = r->ReadChunk(40);
  ASSERT_TRUE(raw.ok());
  // Its children's depth blobs are coding 2 (type 9): after the fixed part, the
  // layer's 32 bytes, the coding byte and the stencil blob.
  const size_t at = model::kSppChunkFixedSize + 32 + 1;
  const uint32_t ns = (*raw)[at] | (*raw)[at + 1] << 8 | (*raw)[at + 2] << 16 | uint32_t{(*raw)[at + 3]} << 24;
  const size_t d = at + 4 + ns + 4;
  EXPECT_EQ(codec::DepthBlobCoding(std::span<const uint8_t>(raw->data() + d, raw->size() - d)), 2);
}

}  // namespace
}  // namespace lf
