#include "common/render/metrics.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace lf {
namespace {

std::vector<float> Encoded(const Image& img) {
  std::vector<float> e(img.rgb.size());
  for (size_t i = 0; i < e.size(); ++i) e[i] = LinearToSrgb(img.rgb[i]);
  return e;
}

std::vector<double> Luma(const Image& img) {
  std::vector<double> y(img.pixel_count());
  for (size_t i = 0; i < y.size(); ++i) {
    const float* p = &img.rgb[3 * i];
    y[i] = 0.2126 * LinearToSrgb(p[0]) + 0.7152 * LinearToSrgb(p[1]) + 0.0722 * LinearToSrgb(p[2]);
  }
  return y;
}

constexpr double kC1 = 0.01 * 0.01;
constexpr double kC2 = 0.03 * 0.03;

double SsimTerm(double mx, double my, double vx, double vy, double cxy) {
  return ((2 * mx * my + kC1) * (2 * cxy + kC2)) / ((mx * mx + my * my + kC1) * (vx + vy + kC2));
}

// One window over the whole image (small images).
double GlobalSsim(const std::vector<double>& x, const std::vector<double>& y) {
  double n = static_cast<double>(x.size());
  double mx = 0, my = 0;
  for (size_t i = 0; i < x.size(); ++i) { mx += x[i]; my += y[i]; }
  mx /= n; my /= n;
  double vx = 0, vy = 0, cxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    vx += (x[i] - mx) * (x[i] - mx);
    vy += (y[i] - my) * (y[i] - my);
    cxy += (x[i] - mx) * (y[i] - my);
  }
  return SsimTerm(mx, my, vx / n, vy / n, cxy / n);
}

}  // namespace

double MeanSquaredError(const Image& a, const Image& b) {
  assert(a.width == b.width && a.height == b.height && !a.empty());
  std::vector<float> ea = Encoded(a), eb = Encoded(b);
  double sum = 0;
  for (size_t i = 0; i < ea.size(); ++i) {
    double d = static_cast<double>(ea[i]) - eb[i];
    sum += d * d;
  }
  return sum / static_cast<double>(ea.size());
}

double PsnrDb(const Image& a, const Image& b) {
  double mse = MeanSquaredError(a, b);
  if (mse <= 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(1.0 / mse);
}

double Ssim(const Image& a, const Image& b) {
  assert(a.width == b.width && a.height == b.height && !a.empty());
  std::vector<double> x = Luma(a), y = Luma(b);
  const int w = a.width, h = a.height;
  constexpr int kWin = 11, kHalf = 5;
  if (w < kWin || h < kWin) return GlobalSsim(x, y);

  double g[kWin], gsum = 0;
  for (int i = 0; i < kWin; ++i) {
    double d = i - kHalf;
    g[i] = std::exp(-d * d / (2 * 1.5 * 1.5));
    gsum += g[i];
  }
  for (double& v : g) v /= gsum;

  // Horizontal pass of the five moments over valid columns, then vertical.
  const int ow = w - kWin + 1, oh = h - kWin + 1;
  const size_t hs = static_cast<size_t>(ow) * h;
  std::vector<double> hx(hs), hy(hs), hxx(hs), hyy(hs), hxy(hs);
  for (int r = 0; r < h; ++r) {
    const double* xr = &x[static_cast<size_t>(r) * w];
    const double* yr = &y[static_cast<size_t>(r) * w];
    for (int c = 0; c < ow; ++c) {
      double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
      for (int k = 0; k < kWin; ++k) {
        double xv = xr[c + k], yv = yr[c + k], wk = g[k];
        sx += wk * xv; sy += wk * yv;
        sxx += wk * xv * xv; syy += wk * yv * yv; sxy += wk * xv * yv;
      }
      size_t o = static_cast<size_t>(r) * ow + c;
      hx[o] = sx; hy[o] = sy; hxx[o] = sxx; hyy[o] = syy; hxy[o] = sxy;
    }
  }
  double total = 0;
  for (int r = 0; r < oh; ++r) {
    for (int c = 0; c < ow; ++c) {
      double mx = 0, my = 0, mxx = 0, myy = 0, mxy = 0;
      for (int k = 0; k < kWin; ++k) {
        size_t o = static_cast<size_t>(r + k) * ow + c;
        double wk = g[k];
        mx += wk * hx[o]; my += wk * hy[o];
        mxx += wk * hxx[o]; myy += wk * hyy[o]; mxy += wk * hxy[o];
      }
      // Not clamped: rounding error is far below C2, and identical inputs then
      // give exactly 1 (numerator and denominator are the same expression).
      double vx = mxx - mx * mx, vy = myy - my * my;
      total += SsimTerm(mx, my, vx, vy, mxy - mx * my);
    }
  }
  return total / (static_cast<double>(ow) * oh);
}

StatusOr<ImageComparison> CompareImages(const Image& a, const Image& b) {
  if (a.empty() || b.empty()) return Status::InvalidArgument("cannot compare an empty image");
  if (a.width != b.width || a.height != b.height)
    return Status::InvalidArgument("image sizes differ: " + std::to_string(a.width) + "x" +
                                   std::to_string(a.height) + " vs " + std::to_string(b.width) + "x" +
                                   std::to_string(b.height));
  ImageComparison c;
  c.width = a.width;
  c.height = a.height;
  c.mse = MeanSquaredError(a, b);
  double p = c.mse <= 0 ? std::numeric_limits<double>::infinity() : 10.0 * std::log10(1.0 / c.mse);
  c.psnr_capped = !(p < kPsnrCapDb);
  c.psnr_db = c.psnr_capped ? kPsnrCapDb : p;
  c.ssim = Ssim(a, b);
  return c;
}

}  // namespace lf
