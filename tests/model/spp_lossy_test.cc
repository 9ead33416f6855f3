// SPP lossy colour (common/codec/lossy_image.h, `lfbuild spp --quality Q`,
// `--max-error D`, `--target-psnr DB`): the blobs' round trips and bad input,
// the lossy chunk codings (2..6), the rate target's per-image PSNR bound, and
// lossy models rendering within a measured PSNR of the lossless one.
#include <cmath>

#include <gtest/gtest.h>

#include "common/acquire/ground_truth.h"
#include "common/codec/image_codec.h"
#include "common/codec/lossy_image.h"
#include "common/render/metrics.h"
#include "common/render/render_spp.h"
#include "common/util/parallel.h"
#include "tests/model/spp_test_util.h"

namespace lf {
namespace {

using model::SppModel;
using namespace testing;  // the SPP test helpers (tests/model/spp_test_util.h)

// A 40x30 disk with a colour gradient; outside black and masked off.
struct Disk {
  static constexpr uint32_t w = 40, h = 30;
  std::vector<uint8_t> rgb = std::vector<uint8_t>(3 * w * h, 0), mask = std::vector<uint8_t>(w * h, 0);
  Disk() {
    for (uint32_t j = 0; j < h; ++j)
      for (uint32_t i = 0; i < w; ++i) {
        double dx = i - 20.0, dy = j - 15.0;
        if (dx * dx + dy * dy > 12.0 * 12.0) continue;
        size_t k = j * w + i;
        mask[k] = 1;
        rgb[3 * k] = static_cast<uint8_t>(100 + 4 * i);
        rgb[3 * k + 1] = static_cast<uint8_t>(60 + 5 * j);
        rgb[3 * k + 2] = 200;
      }
  }
  double CoveredPsnr(const std::vector<uint8_t>& out) const {
    double se = 0;
    size_t n = 0;
    for (size_t k = 0; k < mask.size(); ++k)
      if (mask[k])
        for (int c = 0; c < 3; ++c, ++n) se += std::pow(double(out[3 * k + c]) - rgb[3 * k + c], 2);
    return se == 0 ? 99 : 10 * std::log10(255.0 * 255.0 / (se / n));
  }
};

TEST(LossyImage, RoundTripQualityAndMask) {
  Disk d;
  auto hi = codec::EncodeLossyImage(d.rgb.data(), d.mask.data(), d.w, d.h, 95);
  auto lo = codec::EncodeLossyImage(d.rgb.data(), d.mask.data(), d.w, d.h, 20);
  ASSERT_TRUE(hi.ok() && lo.ok());
  EXPECT_LT(lo->size(), hi->size());
  auto a = codec::DecodeLossyImage(*hi, d.w, d.h, d.mask.data());
  auto b = codec::DecodeLossyImage(*lo, d.w, d.h, d.mask.data());
  ASSERT_TRUE(a.ok() && b.ok()) << a.status().ToString();
  EXPECT_GT(d.CoveredPsnr(*a), 38.0);
  EXPECT_GT(d.CoveredPsnr(*a), d.CoveredPsnr(*b));
  for (size_t k = 0; k < d.mask.size(); ++k)
    if (!d.mask[k]) { ASSERT_EQ((*a)[3 * k] | (*a)[3 * k + 1] | (*a)[3 * k + 2], 0) << k; }
  // The don't-care fill makes the blob smaller than coding the black background.
  auto plain = codec::EncodeLossyImage(d.rgb.data(), nullptr, d.w, d.h, 95);
  ASSERT_TRUE(plain.ok());
  EXPECT_LT(hi->size(), plain->size());
  // Deterministic.
  EXPECT_EQ(*hi, *codec::EncodeLossyImage(d.rgb.data(), d.mask.data(), d.w, d.h, 95));
}

TEST(LossyImage, FillExtendsTheCoveredColours) {
  std::vector<uint8_t> rgb = {10, 20, 30, 0, 0, 0, 0, 0, 0, 50, 60, 70};
  std::vector<uint8_t> mask = {1, 0, 0, 1};
  codec::FillUncovered(rgb.data(), mask.data(), 2, 2);
  EXPECT_EQ(rgb[3], 30);  // mean of both covered neighbours
  EXPECT_EQ(rgb[4], 40);
  std::vector<uint8_t> none(12, 7), zero(4, 0);
  codec::FillUncovered(none.data(), zero.data(), 2, 2);  // nothing covered: untouched
  EXPECT_EQ(none, std::vector<uint8_t>(12, 7));
}

TEST(LossyImage, BadArguments) {
  Disk d;
  EXPECT_EQ(codec::EncodeLossyImage(d.rgb.data(), nullptr, d.w, d.h, 0).status().ToString(),
            "InvalidArgument: lossy image: quality 0 outside 1..100");
  EXPECT_EQ(codec::EncodeLossyImage(d.rgb.data(), nullptr, d.w, d.h, 101).status().ToString(),
            "InvalidArgument: lossy image: quality 101 outside 1..100");
  EXPECT_EQ(codec::EncodeLossyImage(d.rgb.data(), nullptr, 0, d.h, 50).status().ToString(),
            "InvalidArgument: lossy image: size 0x30 out of range (1..16383 per side)");
  EXPECT_EQ(codec::EncodeLossyImage(d.rgb.data(), nullptr, 16384, 1, 50).status().ToString(),
            "InvalidArgument: lossy image: size 16384x1 out of range (1..16383 per side)");
}

// `blob` with byte `at` set to `value`: a damaged header field.
std::vector<uint8_t> WithByte(std::vector<uint8_t> blob, size_t at, int value) {
  blob.at(at) = static_cast<uint8_t>(value);
  return blob;
}

TEST(LossyImage, TruncatedAndCorruptedBlobs) {
  Disk d;
  auto blob = *codec::EncodeLossyImage(d.rgb.data(), d.mask.data(), d.w, d.h, 80);
  auto dec = [&](std::vector<uint8_t> b, uint32_t w = Disk::w, uint32_t h = Disk::h) {
    return codec::DecodeLossyImage(b, w, h, nullptr).status().ToString();
  };
  EXPECT_EQ(dec({}), "Corruption: lossy image: truncated header (0 bytes)");
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 3}), "Corruption: lossy image: truncated header (3 bytes)");
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 4}), "Corruption: lossy image: not a WebP frame (0 bytes)");
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 20}), "Corruption: lossy image: not a WebP frame (16 bytes)");
  // Cut inside the compressed data: the header parses, the frame does not decode.
  EXPECT_EQ(dec({blob.begin(), blob.end() - blob.size() / 3}),
            "Corruption: lossy image: WebP frame does not decode (truncated or corrupted)");
  EXPECT_EQ(dec(WithByte(blob, 0, 'L')), "Corruption: lossy image: bad blob magic or type");
  EXPECT_EQ(dec(WithByte(blob, 2, 4)), "Corruption: lossy image: 4 channels, expected 3");
  EXPECT_EQ(dec(WithByte(blob, 3, 0)), "Corruption: lossy image: quality byte out of range");
  EXPECT_EQ(dec(WithByte(blob, 4 + 8, blob[4 + 8] ^ 0xff)),  // "WEBP" fourcc
            "Corruption: lossy image: not a WebP frame (" + std::to_string(blob.size() - 4) + " bytes)");
  EXPECT_EQ(dec(blob, 40, 31), "Corruption: lossy image: WebP frame is 40x30, expected 40x31");
  EXPECT_EQ(dec(blob, 0, 30), "Corruption: lossy image: expected size out of range");
  // Oversized: trailing bytes after the RIFF size still decode the frame (RIFF
  // size governs); the chunk layer's blob length bounds what is read.
  EXPECT_EQ(dec(blob), "OK");
}

// AV1 blobs (type 11, the rate target's colour): round trip 4:4:4 and 4:2:0,
// the cq trade, the mask, and identical bytes for repeated encodes.
TEST(Av1Image, RoundTripCqAndMask) {
  Disk d;
  for (bool c420 : {false, true}) {
    auto hi = codec::EncodeAv1Image(d.rgb.data(), d.mask.data(), d.w, d.h, 8, 8, c420);
    auto lo = codec::EncodeAv1Image(d.rgb.data(), d.mask.data(), d.w, d.h, 50, 8, c420);
    ASSERT_TRUE(hi.ok() && lo.ok()) << hi.status().ToString();
    EXPECT_TRUE(codec::IsAv1Blob(*hi));
    EXPECT_EQ((*hi)[4], c420 ? 1 : 0);
    EXPECT_LT(lo->size(), hi->size());
    auto a = codec::DecodeLossyImage(*hi, d.w, d.h, d.mask.data());
    auto b = codec::DecodeLossyImage(*lo, d.w, d.h, d.mask.data());
    ASSERT_TRUE(a.ok() && b.ok()) << a.status().ToString();
    EXPECT_GT(d.CoveredPsnr(*a), c420 ? 36.0 : 40.0) << c420;
    EXPECT_GT(d.CoveredPsnr(*a), d.CoveredPsnr(*b));
    for (size_t k = 0; k < d.mask.size(); ++k)
      if (!d.mask[k]) { ASSERT_EQ((*a)[3 * k] | (*a)[3 * k + 1] | (*a)[3 * k + 2], 0) << k; }
    EXPECT_EQ(*hi, *codec::EncodeAv1Image(d.rgb.data(), d.mask.data(), d.w, d.h, 8, 8, c420));
  }
  // WebP blobs still go through the same decoder.
  EXPECT_FALSE(codec::IsAv1Blob(*codec::EncodeLossyImage(d.rgb.data(), d.mask.data(), d.w, d.h, 80)));
  EXPECT_EQ(codec::EncodeAv1Image(d.rgb.data(), nullptr, d.w, d.h, 64).status().ToString(),
            "InvalidArgument: AV1 image: cq 64 outside 0..63");
  EXPECT_EQ(codec::EncodeAv1Image(d.rgb.data(), nullptr, d.w, d.h, 30, 10).status().ToString(),
            "InvalidArgument: AV1 image: speed outside 0..9");
  EXPECT_EQ(codec::EncodeAv1Image(d.rgb.data(), nullptr, 0, d.h, 30).status().ToString(),
            "InvalidArgument: AV1 image: size 0x30 out of range (1..16383 per side)");
}

// One encoder for a search's trials (codec::Av1Encoder): every blob decodes
// on its own to the image Encode handed back (the encoder's reconstruction is
// the decoder's image bit for bit, 4:4:4 and 4:2:0, speeds and cqs mixed), the
// same sequence of encodes gives the same bytes, and bad arguments are refused.
TEST(Av1Image, ReusedEncoderHandsBackTheDecodedImage) {
  Disk d;
  std::vector<uint8_t> filled = d.rgb;
  codec::FillUncovered(filled.data(), d.mask.data(), d.w, d.h);
  const std::pair<int, int> trials[] = {{30, 8}, {22, 8}, {41, 8}, {22, 7}, {12, 7}, {63, 9}, {0, 7}};
  for (bool c420 : {false, true}) {
    std::vector<std::vector<uint8_t>> first;
    for (int run = 0; run < 2; ++run) {
      auto enc = codec::Av1Encoder::Create(d.w, d.h, c420);
      ASSERT_TRUE(enc.ok()) << enc.status().ToString();
      size_t i = 0;
      for (auto [cq, speed] : trials) {
        std::vector<uint8_t> rec;
        auto blob = (*enc)->Encode(filled.data(), cq, speed, &rec, d.mask.data());
        ASSERT_TRUE(blob.ok()) << blob.status().ToString();
        EXPECT_TRUE(codec::IsAv1Blob(*blob));
        EXPECT_EQ((*blob)[3], cq);
        auto dec = codec::DecodeLossyImage(*blob, d.w, d.h, d.mask.data());
        ASSERT_TRUE(dec.ok()) << dec.status().ToString();
        ASSERT_EQ(rec, *dec) << "cq " << cq << " speed " << speed << " 4:2:0 " << c420;
        if (run == 0) first.push_back(*blob);
        else EXPECT_EQ(*blob, first[i]) << i;
        ++i;
      }
    }
    EXPECT_LT(first[2].size(), first[1].size());  // cq 41 smaller than cq 22
  }
  auto created = codec::Av1Encoder::Create(d.w, d.h);
  ASSERT_TRUE(created.ok());
  codec::Av1Encoder* enc = created->get();
  EXPECT_EQ(enc->Encode(filled.data(), 64, 8).status().ToString(), "InvalidArgument: AV1 image: cq 64 outside 0..63");
  EXPECT_EQ(enc->Encode(filled.data(), 30, 10).status().ToString(), "InvalidArgument: AV1 image: speed outside 0..9");
  EXPECT_TRUE(enc->Encode(filled.data(), 30, 8).ok());  // still usable after refused calls
  EXPECT_EQ(codec::Av1Encoder::Create(0, d.h).status().ToString(),
            "InvalidArgument: AV1 image: size 0x30 out of range (1..16383 per side)");
}

TEST(Av1Image, TruncatedOversizedAndCorruptedBlobs) {
  Disk d;
  auto blob = *codec::EncodeAv1Image(d.rgb.data(), d.mask.data(), d.w, d.h, 30, 8);
  auto dec = [&](std::vector<uint8_t> b, uint32_t w = Disk::w, uint32_t h = Disk::h) {
    return codec::DecodeLossyImage(b, w, h, d.mask.data()).status().ToString();
  };
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 2}), "Corruption: AV1 image: truncated header (2 bytes)");
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 5}), "Corruption: AV1 image: no frame data");
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 7}), "Corruption: AV1 image: not an AV1 sequence, or truncated (2 bytes)");
  // Cut inside the frame: an OBU runs past the end.
  EXPECT_EQ(dec({blob.begin(), blob.end() - blob.size() / 3}),
            "Corruption: AV1 image: not an AV1 sequence, or truncated (" +
                std::to_string(blob.size() - blob.size() / 3 - codec::kAv1BlobHeaderSize) + " bytes)");
  EXPECT_EQ(dec(WithByte(blob, 2, 4)), "Corruption: AV1 image: 4 channels, expected 3");
  EXPECT_EQ(dec(WithByte(blob, 3, 64)), "Corruption: AV1 image: cq byte out of range");
  EXPECT_EQ(dec(WithByte(blob, 4, 2)), "Corruption: AV1 image: unknown flags 2");
  EXPECT_EQ(dec(WithByte(blob, 4, 1)),  // says 4:2:0, the frame is 4:4:4
            "Corruption: AV1 image: decoded frame's size or format disagrees with the blob header");
  EXPECT_EQ(dec(blob, 40, 31), "Corruption: AV1 image: frame is 40x30, expected 40x31");
  EXPECT_EQ(dec(blob, 0, 30), "Corruption: AV1 image: expected size out of range");
  // Oversized: bytes after the frame are refused or ignored, never a crash.
  auto b = blob;
  b.insert(b.end(), 64, 0xa5);
  std::string over = dec(b);
  EXPECT_TRUE(over == "OK" || over.rfind("Corruption: AV1 image:", 0) == 0) << over;
  // Every single-byte corruption of the frame: OK or Corruption, nothing else.
  for (size_t i = codec::kAv1BlobHeaderSize; i < blob.size(); ++i) {
    b = blob;
    b[i] ^= 0x5a;
    std::string r = dec(b);
    ASSERT_TRUE(r == "OK" || r.rfind("Corruption: AV1 image:", 0) == 0) << i << ": " << r;
  }
}

// The decoded image is the same bits for any number of threads decoding at
// once (each decode single-threaded, our own YCbCr -> RGB).
TEST(Av1Image, DecodeIsBitExactForAnyThreadCount) {
  Disk d;
  auto blob = *codec::EncodeAv1Image(d.rgb.data(), d.mask.data(), d.w, d.h, 24, 8);
  const auto ref = *codec::DecodeLossyImage(blob, d.w, d.h, d.mask.data());
  for (int threads : {1, 2, 4}) {
    std::vector<std::vector<uint8_t>> out(16);
    ParallelFor(16, threads, [&](int64_t i) { out[i] = *codec::DecodeLossyImage(blob, d.w, d.h, d.mask.data()); }, 1);
    for (const auto& o : out) ASSERT_EQ(o, ref) << threads;
  }
}

TEST(NearLosslessImage, MaxErrorIsBoundAndSmallerThanLossless) {
  Disk d;
  for (int i = 0; i < 40 * 30; ++i) d.rgb[3 * i] = d.mask[i] ? static_cast<uint8_t>(d.rgb[3 * i] ^ (i * 37 & 15)) : 0;
  size_t prev = SIZE_MAX;
  for (int e : {1, 2, 4, 8, 32}) {
    auto b = codec::EncodeNearLosslessImage(d.rgb.data(), d.mask.data(), d.w, d.h, e);
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    EXPECT_LE(b->size(), prev) << e;
    prev = b->size();
    auto out = codec::DecodeNearLosslessImage(*b, d.w, d.h, d.mask.data());
    ASSERT_TRUE(out.ok()) << out.status().ToString();
    int worst = 0;
    for (size_t k = 0; k < d.mask.size(); ++k)
      for (int c = 0; c < 3; ++c) {
        int v = (*out)[3 * k + c], t = d.rgb[3 * k + c];
        if (d.mask[k]) worst = std::max(worst, std::abs(v - t));
        else ASSERT_EQ(v, 0);
      }
    EXPECT_LE(worst, e);
    if (e == 1) { EXPECT_GE(worst, 1); }
  }
  // Extremes: all 0 and all 255 samples.
  std::vector<uint8_t> white(3 * 40 * 30, 255), full(40 * 30, 1);
  auto b = *codec::EncodeNearLosslessImage(white.data(), full.data(), 40, 30, 3);
  auto w = *codec::DecodeNearLosslessImage(b, 40, 30, full.data());
  for (uint8_t v : w) ASSERT_GE(v, 252);
}

TEST(NearLosslessImage, BadInput) {
  Disk d;
  EXPECT_EQ(codec::EncodeNearLosslessImage(d.rgb.data(), d.mask.data(), d.w, d.h, 0).status().ToString(),
            "InvalidArgument: near-lossless image: max error 0 outside 1..32");
  EXPECT_EQ(codec::EncodeNearLosslessImage(d.rgb.data(), nullptr, d.w, d.h, 2).status().ToString(),
            "InvalidArgument: near-lossless image: needs the stencil");
  auto blob = *codec::EncodeNearLosslessImage(d.rgb.data(), d.mask.data(), d.w, d.h, 2);
  auto dec = [&](std::vector<uint8_t> b, const uint8_t* mask) {
    return codec::DecodeNearLosslessImage(b, Disk::w, Disk::h, mask).status().ToString();
  };
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 2}, d.mask.data()),
            "Corruption: near-lossless image: truncated header (2 bytes)");
  EXPECT_EQ(dec({blob.begin(), blob.begin() + 4}, d.mask.data()),
            "Corruption: near-lossless image: not a zstd frame with a content size");
  EXPECT_EQ(dec({blob.begin(), blob.end() - 3}, d.mask.data()),
            "Corruption: near-lossless image: zstd frame does not decode (truncated or corrupted)");
  auto b = blob;
  b[1] = 5;
  EXPECT_EQ(dec(b, d.mask.data()), "Corruption: near-lossless image: bad blob magic or type");
  b = blob;
  b[3] = 33;
  EXPECT_EQ(dec(b, d.mask.data()), "Corruption: near-lossless image: max error byte out of range");
  auto other = d.mask;
  other[0] = 1;  // one more covered texel than the blob has symbols for
  size_t covered = 0;
  for (uint8_t m : d.mask) covered += m;
  EXPECT_EQ(dec(blob, other.data()), "Corruption: near-lossless image: " + std::to_string(3 * covered) +
                                         " symbols, the stencil needs " + std::to_string(3 * covered + 3));
  EXPECT_EQ(dec(blob, nullptr), "Corruption: near-lossless image: expected size out of range");
  std::vector<uint8_t> pred(3 * Disk::w * Disk::h, 100);
  EXPECT_EQ(codec::DecodeNearLosslessImage(blob, Disk::w, Disk::h, d.mask.data(), pred.data()).status().ToString(),
            "Corruption: near-lossless image: blob is not predicted, a prediction was given");
  auto pb = *codec::EncodeNearLosslessImage(d.rgb.data(), d.mask.data(), d.w, d.h, 2, 19, pred.data());
  EXPECT_EQ(dec(pb, d.mask.data()), "Corruption: near-lossless image: predicted blob but no prediction");
  auto pd = codec::DecodeNearLosslessImage(pb, Disk::w, Disk::h, d.mask.data(), pred.data());
  ASSERT_TRUE(pd.ok());
  for (size_t k = 0; k < d.mask.size(); ++k) {
    if (d.mask[k]) {
      for (int c = 0; c < 3; ++c) ASSERT_LE(std::abs(int((*pd)[3 * k + c]) - d.rgb[3 * k + c]), 2);
    }
  }
  EXPECT_EQ(dec(blob, d.mask.data()), "OK");
}

TEST(SppLossy, NearLosslessBuildKeepsTheErrorBound) {
  auto o = Tiny(1, 32);
  auto [lossless, near, a, b] = MustBuildLosslessAndCoded("torus", o, [](SppBuildOptions& c) { c.max_error = 3; });
  EXPECT_EQ(near.report["max_error"].get<int>(), 3);
  EXPECT_LT(near.report["bytes"]["image_stored"].get<uint64_t>(),
            lossless.report["bytes"]["image_stored"].get<uint64_t>());
  EXPECT_EQ(b.params().max_error(), 3u);
  EXPECT_GT(near.report["bytes"]["warp"]["residual_layers"].get<int>(), 0);  // coding 4 used
  ASSERT_EQ(a.pencil_count(), b.pencil_count());
  int worst = 0;
  for (size_t i = 0; i < a.pencil_count(); ++i)
    for (size_t k = 0; k < a.pencil(i).layers[0].rgb.size(); ++k)
      worst = std::max(worst, std::abs(int(a.pencil(i).layers[0].rgb[k]) - int(b.pencil(i).layers[0].rgb[k])));
  EXPECT_LE(worst, 3);
  EXPECT_GE(worst, 1);
  o.quality = 50;
  EXPECT_EQ(testing::BuildError("torus", o), "InvalidArgument: --quality and --max-error are exclusive");
  o.quality = 0;
  o.max_error = 33;
  EXPECT_EQ(testing::BuildError("torus", o), "InvalidArgument: --max-error must be in 0..32 (0 = lossless)");
}

Camera View(int i, int size = 64) { return StandardViewpoints(size, size)[i]; }

// The torus's ground truth at the 8 standard views (rendered once per process).
const std::vector<Image>& TorusTruth() {
  static const std::vector<Image> truth = [] {
    std::vector<Image> t;
    for (int i = 0; i < 8; ++i) t.push_back(RenderGroundTruth(testing::SceneTracer("torus"), View(i), 0, 2));
    return t;
  }();
  return truth;
}

double MeanPsnr(const SppModel& m, const std::vector<Image>& truth) {
  double sum = 0;
  for (int i = 0; i < 8; ++i) sum += PsnrDb(truth[i], RenderSpp(m, View(i), {}));
  return sum / 8;
}

// The torus at the 8 standard views: `coded` (a lossy build of `lossless`'s
// options) renders at most 0.5 dB below `lossless` (mean PSNR); prints both.
void ExpectWithinHalfDbOfLossless(const SppModel& lossless, const SppModel& coded, const std::string& build,
                                  const std::string& coding) {
  const std::vector<Image>& truth = TorusTruth();
  double pa = MeanPsnr(lossless, truth), pb = MeanPsnr(coded, truth);
  std::printf("%s: lossless %.2f dB, %s %.2f dB (mean of 8 views)\n", build.c_str(), pa, coding.c_str(), pb);
  EXPECT_GT(pb, pa - 0.5) << "lossless " << pa << " " << coding << " " << pb;
}

TEST(SppLossy, BuildDecodesAndRendersCloseToLossless) {
  auto o = Tiny(2, 48);
  auto [lossless, lossy, a, b] = MustBuildLosslessAndCoded("torus", o, [](SppBuildOptions& c) { c.quality = 90; });
  EXPECT_EQ(lossy.report["quality"].get<int>(), 90);
  EXPECT_GT(lossy.report["bytes"]["image_lossy"].get<uint64_t>(), 0u);
  EXPECT_EQ(lossless.report["bytes"]["image_lossy"].get<uint64_t>(), 0u);
  EXPECT_LT(lossy.report["bytes"]["image_stored"].get<uint64_t>() * 2,
            lossless.report["bytes"]["image_stored"].get<uint64_t>());
  EXPECT_EQ(b.params().quality(), 90u);
  EXPECT_EQ(a.params().quality(), 0u);
  ASSERT_EQ(a.pencil_count(), b.pencil_count());
  for (size_t i = 0; i < a.pencil_count(); ++i) ASSERT_EQ(a.pencil(i).layers[0].stencil, b.pencil(i).layers[0].stencil);
  // Measured (torus, level 2, 48 texels, 64x64 views): lossless 28.53 dB, q90 28.33 dB.
  ExpectWithinHalfDbOfLossless(a, b, "torus L2 48 texels", "q90");
  // Bad quality is refused by the builder.
  o.quality = 101;
  EXPECT_EQ(testing::BuildError("torus", o), "InvalidArgument: --quality must be in 0..100 (0 = lossless)");
}

TEST(SppLossy, CorruptedLossyChunkNamesTheImage) {
  auto o = Tiny(1, 20);
  o.quality = 70;
  auto built = MustBuild("torus", o);
  auto r = codec::ModelReader::FromBytes(built.file, "t.lfm");
  ASSERT_TRUE(r.ok());
  auto m = SppModel::FromHeader(r->header_message());
  ASSERT_TRUE(m.ok());
  auto raw = *r->ReadChunk(0);
  // Cut the image blob short: the last 10 bytes of the payload, with its length fixed up.
  std::vector<uint8_t> cut(raw.begin(), raw.end() - 10);
  // The chunk's image blob length (4 bytes before the blob) must shrink too:
  // the simplest check is the truncated payload itself.
  std::string s = m->AddChunk(r->chunks()[0], cut).ToString();
  EXPECT_NE(s.find("truncated at image"), std::string::npos) << s;
  // Flip a byte of the WebP fourcc near the blob's start: found by its "WEBP".
  auto bad = raw;
  size_t at = 0;
  for (size_t i = 0; i + 4 <= bad.size(); ++i)
    if (bad[i] == 'W' && bad[i + 1] == 'E' && bad[i + 2] == 'B' && bad[i + 3] == 'P') at = i;
  ASSERT_GT(at, 0u);
  bad[at] = 'X';
  s = m->AddChunk(r->chunks()[0], bad).ToString();
  EXPECT_NE(s.find("layer 0: image: lossy image: not a WebP frame"), std::string::npos) << s;
  // The intact chunk still decodes.
  EXPECT_TRUE(m->AddChunk(r->chunks()[0], raw).ok());
}

// ---- rate target (--target-psnr): image codings 5 (lossy residual) and 6 (skip)

TEST(LossyResidual, RoundTripClampAndPsnr) {
  Disk d;
  const size_t n = Disk::w * Disk::h;
  std::vector<uint8_t> pred(3 * n, 0), res(3 * n), back(3 * n);
  for (size_t k = 0; k < 3 * n; ++k) pred[k] = static_cast<uint8_t>(k % 251);
  codec::MakeLossyResidual(d.rgb.data(), pred.data(), d.mask.data(), n, res.data());
  codec::AddLossyResidual(res.data(), pred.data(), d.mask.data(), n, back.data());
  for (size_t k = 0; k < n; ++k) {
    for (int c = 0; c < 3; ++c) {
      int diff = int(d.rgb[3 * k + c]) - int(pred[3 * k + c]);
      if (!d.mask[k]) {
        ASSERT_EQ(res[3 * k + c], 0);
        ASSERT_EQ(back[3 * k + c], 0);
      } else if (diff >= -128 && diff <= 127) {
        ASSERT_EQ(back[3 * k + c], d.rgb[3 * k + c]) << k;  // exact inside the residual's range
      } else {
        ASSERT_EQ(res[3 * k + c], diff < 0 ? 0 : 255);  // clamped
      }
    }
  }
  // PSNR: identical and nothing covered are +inf; one sample off by 255 in 3 samples is 4.77 dB.
  EXPECT_TRUE(std::isinf(codec::CoveredPsnr(d.rgb.data(), d.rgb.data(), d.mask.data(), n)));
  std::vector<uint8_t> none(n, 0);
  EXPECT_TRUE(std::isinf(codec::CoveredPsnr(d.rgb.data(), back.data(), none.data(), n)));
  uint8_t a[3] = {0, 10, 20}, b[3] = {255, 10, 20}, m1[1] = {1};
  EXPECT_NEAR(codec::CoveredPsnr(a, b, m1, 1), 10 * std::log10(3.0), 1e-9);
}

// Every image of a rate-target build reaches the target against the
// lossless images; the decoder, the partial (prefix) decoder and the
// renderer take the new codings.
TEST(SppLossy, RateTargetKeepsEveryImageAboveTheTarget) {
  auto o = Tiny(2, 40);
  auto [lossless, tb, a, b] = MustBuildLosslessAndCoded("torus", o, [](SppBuildOptions& c) { c.target_psnr = 36; });
  EXPECT_EQ(tb.report["target_psnr"].get<double>(), 36.0);
  auto codings = tb.report["bytes"]["layers_per_image_coding"].get<std::vector<uint64_t>>();
  ASSERT_EQ(codings.size(), 7u);
  EXPECT_GT(codings[5] + codings[6], 0u) << tb.report["bytes"].dump();  // the warped parent was used
  EXPECT_LT(tb.report["bytes"]["image_stored"].get<uint64_t>(), lossless.report["bytes"]["image_stored"].get<uint64_t>());
  EXPECT_EQ(b.params().target_psnr(), 36.0);
  ASSERT_EQ(a.pencil_count(), b.pencil_count());
  for (size_t i = 0; i < a.pencil_count(); ++i) {
    const auto& la = a.pencil(i).layers[0];
    const auto& lb = b.pencil(i).layers[0];
    ASSERT_EQ(la.stencil, lb.stencil);
    for (size_t k = 0; k < la.stencil.size(); ++k)  // depth within the largest bound of the ladder
      if (la.stencil[k]) {
        ASSERT_LE(std::fabs(double(la.depth[k]) - lb.depth[k]),
                  (model::kSppMaxDepthError + 0.01) * a.pencil(i).frame.texel);
      }
    ASSERT_GE(codec::CoveredPsnr(la.rgb.data(), lb.rgb.data(), la.stencil.data(), la.stencil.size()),
              36.0 - model::kSppColourBlendDb)
        << i;
  }
  // A progressive prefix decodes (children need only their received parents).
  SppModel prefix = MustLoad(tb.file, 50);
  EXPECT_EQ(prefix.pencil_count(), 50u);
  ExpectWithinHalfDbOfLossless(a, b, "torus L2 40 texels", "target 36 dB");
  // Bad targets are refused by the builder.
  o.target_psnr = 61;
  EXPECT_EQ(testing::BuildError("torus", o), "InvalidArgument: --target-psnr must be in 20..60 dB (0 = off)");
  o.target_psnr = 38;
  o.max_error = 2;
  EXPECT_EQ(testing::BuildError("torus", o), "InvalidArgument: --target-psnr excludes --quality and --max-error");
  model::SppChunkStats st;
  EXPECT_EQ(model::EncodeSppChunk(a.pencil(0), nullptr, true, true, 3, &st, 0, 0, 19.5).status().ToString(),
            "InvalidArgument: pencil " + std::to_string(a.pencil(0).id.id()) +
                " (level 0): target PSNR outside 20..60 dB");
  // The colour's blend allowance: outside 0..10 dB refused; a larger one codes
  // the same image to a lower PSNR in fewer bytes.
  EXPECT_EQ(model::EncodeSppChunk(a.pencil(0), nullptr, true, true, 3, &st, 0, 0, 38, 0, 0, nullptr, 10.5)
                .status()
                .ToString(),
            "InvalidArgument: pencil " + std::to_string(a.pencil(0).id.id()) +
                " (level 0): colour blend allowance outside 0..10 dB");
  size_t bytes[2];
  double psnr[2];
  const double allowance[2] = {model::kSppParentColourBlendDb, model::kSppColourBlendDb};
  for (int i = 0; i < 2; ++i) {
    model::SppPencil rec;
    auto c = model::EncodeSppChunk(a.pencil(0), nullptr, true, true, 3, &st, 0, 0, 38, 0, 0, &rec, allowance[i]);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    bytes[i] = c->size();
    const auto& l = a.pencil(0).layers[0];
    psnr[i] = codec::CoveredPsnr(l.rgb.data(), rec.layers[0].rgb.data(), l.stencil.data(), l.stencil.size());
  }
  EXPECT_LT(model::kSppParentColourBlendDb, model::kSppColourBlendDb);
  EXPECT_LT(bytes[1], bytes[0]);
  EXPECT_LT(psnr[1], psnr[0]);
  EXPECT_GE(psnr[1], 38 - model::kSppColourBlendDb);
}

// A child whose image is exactly its warped parent is skipped (coding 6, no
// image bytes); the same chunk with a WebP residual (coding 5) decodes to the
// warp plus the residual; bad blobs and a missing parent give exact errors.
TEST(SppLossy, SkipAndResidualChunks) {
  auto o = Tiny(1, 24);
  SppModel m = MustLoad(MustBuild("torus", o).file);
  size_t ci = 0;
  while (ci < m.pencil_count() && m.pencil(ci).id.level() == 0) ++ci;
  ASSERT_LT(ci, m.pencil_count());
  model::SppPencil child = m.pencil(ci);
  const model::SppPencil& parent = m.pencil(m.ImageOf(child.id.Parent()));
  auto& l = child.layers[0];
  const size_t n = child.frame.texels();
  std::vector<uint8_t> dense(3 * n);
  model::WarpPredictionDense(parent, 0, child.frame, l, dense.data());
  for (size_t k = 0; k < n; ++k)
    for (int c = 0; c < 3; ++c) l.rgb[3 * k + c] = l.stencil[k] ? dense[3 * k + c] : 0;
  model::SppChunkStats st;
  auto chunk = model::EncodeSppChunk(child, &parent, true, true, 3, &st, 0, 0, 40);
  ASSERT_TRUE(chunk.ok()) << chunk.status().ToString();
  EXPECT_EQ(st.coding_layers[6], 1u);
  EXPECT_EQ(st.image_chosen, 0u);
  const uint32_t side = 26;
  auto dec = model::DecodeSppChunk(*chunk, child.id, 1, true, side, &parent);
  ASSERT_TRUE(dec.ok()) << dec.status().ToString();
  EXPECT_EQ(dec->layers[0].rgb, l.rgb);
  const std::string name = "pencil " + std::to_string(child.id.id()) + " (level 1): layer 0";
  // Without its parent the chunk is refused at its first blob that needs the
  // parent: the stencil, predicted from the parent's warped coverage (type 13).
  const std::string no_parent = "Corruption: " + name + ": warp-predicted stencil but no parent stencil to predict from";
  EXPECT_EQ(model::DecodeSppChunk(*chunk, child.id, 1, true, side, nullptr).status().ToString(), no_parent);
  // With a stencil of its own (type 10, as older files hold) the image is what lacks the parent.
  const auto own_stencil = WithStencil(*chunk, *codec::EncodeStencilRange(l.stencil.data(), child.frame.width, child.frame.height));
  EXPECT_EQ(model::DecodeSppChunk(own_stencil, child.id, 1, true, side, nullptr).status().ToString(),
            "Corruption: " + name + ": skipped image but no parent image to predict from");
  // The image blob is last: its u32 length is the payload's last 4 bytes (0).
  ASSERT_EQ(chunk->back(), 0);
  auto one = *chunk;
  one[one.size() - 4] = 1;
  one.push_back(7);
  EXPECT_EQ(model::DecodeSppChunk(one, child.id, 1, true, side, &parent).status().ToString(),
            "Corruption: " + name + ": skipped image has a 1-byte blob, expected none");
  auto cut = *chunk;
  cut.pop_back();
  EXPECT_EQ(model::DecodeSppChunk(cut, child.id, 1, true, side, &parent).status().ToString(),
            "Corruption: " + name.substr(0, name.size() - 9) +
                ": truncated at image (offset " + std::to_string(cut.size() - 3) + ", need 4 bytes, 3 left)");

  // Coding 5: the same chunk with a residual blob (a brighter image).
  const size_t coding_at = model::kSppChunkFixedSize + 32;
  ASSERT_EQ((*chunk)[coding_at], 6);
  std::vector<uint8_t> want(3 * n), residual(3 * n);
  for (size_t k = 0; k < 3 * n; ++k) want[k] = l.stencil[k / 3] ? static_cast<uint8_t>(std::min(255, l.rgb[k] + 30)) : 0;
  codec::MakeLossyResidual(want.data(), dense.data(), l.stencil.data(), n, residual.data());
  auto blob = *codec::EncodeLossyImage(residual.data(), l.stencil.data(), child.frame.width, child.frame.height, 90);
  auto res_chunk = *chunk;
  res_chunk[coding_at] = 5;
  res_chunk.resize(res_chunk.size() - 4);
  for (int i = 0; i < 4; ++i) res_chunk.push_back(static_cast<uint8_t>(blob.size() >> (8 * i)));
  res_chunk.insert(res_chunk.end(), blob.begin(), blob.end());
  auto rd = model::DecodeSppChunk(res_chunk, child.id, 1, true, side, &parent);
  ASSERT_TRUE(rd.ok()) << rd.status().ToString();
  std::vector<uint8_t> expect(3 * n);
  codec::AddLossyResidual(codec::DecodeLossyImage(blob, child.frame.width, child.frame.height, l.stencil.data())->data(),
                          dense.data(), l.stencil.data(), n, expect.data());
  EXPECT_EQ(rd->layers[0].rgb, expect);
  EXPECT_GT(codec::CoveredPsnr(want.data(), rd->layers[0].rgb.data(), l.stencil.data(), n), 35.0);
  EXPECT_EQ(model::DecodeSppChunk(res_chunk, child.id, 1, true, side, nullptr).status().ToString(), no_parent);
  auto bad = res_chunk;
  bad[bad.size() - blob.size()] = 'X';  // the blob's magic
  EXPECT_EQ(model::DecodeSppChunk(bad, child.id, 1, true, side, &parent).status().ToString(),
            "Corruption: " + name + ": image: lossy image: bad blob magic or type");
  bad = res_chunk;
  bad[coding_at] = 7;
  EXPECT_EQ(model::DecodeSppChunk(bad, child.id, 1, true, side, &parent).status().ToString(),
            "Corruption: " + name + ": unknown image coding 7");
}

}  // namespace
}  // namespace lf
