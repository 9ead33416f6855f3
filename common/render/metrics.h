// Image error metrics: PSNR and SSIM between two images of the same size.
//
// Both are computed on what a display shows: each linear channel is clamped to
// [0, 1] (NaN -> 0) and sRGB-encoded, as float (not quantised to 8 bits), so
// values match 8-bit-PNG PSNR conventions (peak = 1.0, i.e. 255 in 8-bit units).
//
//  - MSE: mean over all pixels and the three channels of (a' - b')^2, a' and b'
//    the encoded values in [0, 1].
//  - PSNR (dB) = 10 log10(1 / MSE); +inf when MSE == 0. Reports (the JSON of
//    `lftool compare`, eval tables) cap it at kPsnrCapDb so they stay finite,
//    valid JSON numbers; ImageComparison::psnr_capped says when this happened.
//  - SSIM: Wang, Bovik, Sheikh, Simoncelli 2004 on luma
//    Y' = 0.2126 R' + 0.7152 G' + 0.0722 B' of the encoded values, 11x11
//    Gaussian window with sigma 1.5, K1 = 0.01, K2 = 0.03, L = 1, averaged over
//    the window positions that lie fully inside the image ("valid"). Images
//    smaller than 11 pixels in either direction use one window covering the
//    whole image (uniform weights). SSIM of identical images is exactly 1.
#pragma once

#include "common/render/image.h"
#include "common/util/status.h"

namespace lf {

inline constexpr double kPsnrCapDb = 99.0;

struct ImageComparison {
  int width = 0, height = 0;
  double mse = 0;       // on sRGB-encoded [0, 1] values
  double psnr_db = 0;   // min(true PSNR, kPsnrCapDb)
  bool psnr_capped = false;
  double ssim = 0;
};

// PSNR in dB (+inf for identical images). REQUIRES: same size, non-empty.
double PsnrDb(const Image& a, const Image& b);
double MeanSquaredError(const Image& a, const Image& b);
double Ssim(const Image& a, const Image& b);

// All of the above; InvalidArgument if sizes differ or an image is empty.
StatusOr<ImageComparison> CompareImages(const Image& a, const Image& b);

}  // namespace lf
