#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "common/render/image.h"
#include "common/render/metrics.h"

namespace lf {
namespace {

Image Pattern(int w, int h) {
  Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img.set(x, y, SrgbToLinear(0.2f + 0.6f * x / w), SrgbToLinear(0.5f),
              SrgbToLinear(((x / 4 + y / 4) % 2) ? 0.7f : 0.3f));
  return img;
}

// Adds +-delta (in encoded units) to every encoded channel, sign by pattern.
Image Offset(const Image& img, float delta) {
  Image out = img;
  for (size_t i = 0; i < out.rgb.size(); ++i) {
    float e = LinearToSrgb(out.rgb[i]) + ((i % 2) ? delta : -delta);
    out.rgb[i] = SrgbToLinear(e);
  }
  return out;
}

TEST(Metrics, IdenticalImages) {
  Image a = Pattern(64, 48);
  EXPECT_EQ(MeanSquaredError(a, a), 0.0);
  EXPECT_TRUE(std::isinf(PsnrDb(a, a)));
  EXPECT_EQ(Ssim(a, a), 1.0);
  auto c = CompareImages(a, a);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->psnr_db, kPsnrCapDb);
  EXPECT_TRUE(c->psnr_capped);
  EXPECT_EQ(c->ssim, 1.0);
}

TEST(Metrics, KnownOffsetGivesKnownPsnr) {
  Image a = Pattern(64, 48);
  // Error of exactly d in every encoded value: MSE = d^2, PSNR = -20 log10 d.
  for (float d : {0.1f, 0.01f, 0.001f}) {
    Image b = Offset(a, d);
    EXPECT_NEAR(PsnrDb(a, b), -20.0 * std::log10(d), 0.05) << d;
  }
  EXPECT_NEAR(PsnrDb(a, Offset(a, 0.1f)), 20.0, 0.01);
}

TEST(Metrics, GaussianNoisePsnrMatchesSigma) {
  Image a(128, 128, SrgbToLinear(0.5f));
  Image b = a;
  std::mt19937 rng(7);
  std::normal_distribution<float> n(0.0f, 0.02f);
  for (float& v : b.rgb) v = SrgbToLinear(0.5f + n(rng));
  // sigma 0.02 (never clipped at 0.5 +- 5 sigma): PSNR = -20 log10(0.02) = 33.98 dB.
  EXPECT_NEAR(PsnrDb(a, b), 33.98, 0.1);
  double s = Ssim(a, b);
  EXPECT_LT(s, 0.9);
  EXPECT_GT(s, 0.0);
}

TEST(Metrics, SsimOrdersDistortions) {
  Image a = Pattern(96, 64);
  double s1 = Ssim(a, Offset(a, 0.01f)), s2 = Ssim(a, Offset(a, 0.05f)), s3 = Ssim(a, Offset(a, 0.2f));
  EXPECT_LT(s1, 1.0);
  EXPECT_GT(s1, s2);
  EXPECT_GT(s2, s3);
  Image b = Offset(a, 0.05f);
  EXPECT_NEAR(Ssim(a, b), Ssim(b, a), 1e-12);  // symmetric
}

TEST(Metrics, SmallImagesUseOneWindow) {
  Image a = Pattern(5, 7);
  EXPECT_EQ(Ssim(a, a), 1.0);
  EXPECT_LT(Ssim(a, Offset(a, 0.1f)), 1.0);
  Image one(1, 1, 0.5f);
  EXPECT_EQ(Ssim(one, one), 1.0);
}

TEST(Metrics, ExtremesAreClamped) {
  Image a(16, 16, 0.5f), b = a;
  b.rgb[0] = std::nanf("");
  b.rgb[1] = INFINITY;
  b.rgb[2] = -3.0f;
  double mse = MeanSquaredError(a, b);
  EXPECT_TRUE(std::isfinite(mse));
  EXPECT_GT(mse, 0.0);
  EXPECT_TRUE(std::isfinite(Ssim(a, b)));
  // All-black vs all-white: MSE 1, PSNR 0.
  EXPECT_NEAR(PsnrDb(Image(8, 8, 0.0f), Image(8, 8, 1.0f)), 0.0, 1e-9);
}

TEST(Metrics, SizeMismatchAndEmpty) {
  auto c = CompareImages(Image(4, 4), Image(4, 5));
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(c.status().message().find("4x4 vs 4x5"), std::string::npos);
  EXPECT_FALSE(CompareImages(Image(), Image()).ok());
}

}  // namespace
}  // namespace lf
