#include <algorithm>
#include <cmath>
#include <thread>

#include "client/lfview/model_view.h"

namespace lf::view {

int RenderThreads(int threads, bool decoding) {
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int n = threads > 0 ? threads : cores;
  return decoding ? std::max(1, std::min(n, cores - 1)) : n;
}

double SpherePixels(const Camera& camera, int width, int height) {
  double d = glm::length(camera.eye);
  double full = static_cast<double>(width) * height;
  if (!(d > 1.0)) return full;  // eye inside or on the sphere: every pixel
  double tan_alpha = 1.0 / std::sqrt(d * d - 1.0);  // angular radius: sin = 1/d
  double tan_half_y = std::tan(camera.fov_y_deg * M_PI / 360.0);
  double r_px = tan_alpha / tan_half_y * 0.5 * height;
  return std::min(full, M_PI * r_px * r_px);
}

Image ResizeBilinear(const Image& in, int width, int height) {
  if (in.width == width && in.height == height) return in;
  Image out(width, height);
  if (in.empty() || width <= 0 || height <= 0) return out;
  double sx = static_cast<double>(in.width) / width, sy = static_cast<double>(in.height) / height;
  for (int y = 0; y < height; ++y) {
    double fy = std::clamp((y + 0.5) * sy - 0.5, 0.0, in.height - 1.0);
    int y0 = static_cast<int>(fy), y1 = std::min(y0 + 1, in.height - 1);
    float wy = static_cast<float>(fy - y0);
    for (int x = 0; x < width; ++x) {
      double fx = std::clamp((x + 0.5) * sx - 0.5, 0.0, in.width - 1.0);
      int x0 = static_cast<int>(fx), x1 = std::min(x0 + 1, in.width - 1);
      float wx = static_cast<float>(fx - x0);
      const float *a = in.at(x0, y0), *b = in.at(x1, y0), *c = in.at(x0, y1), *e = in.at(x1, y1);
      float* o = out.at(x, y);
      for (int k = 0; k < 3; ++k) {
        o[k] = (1 - wy) * ((1 - wx) * a[k] + wx * b[k]) + wy * ((1 - wx) * c[k] + wx * e[k]);
      }
    }
  }
  return out;
}

}  // namespace lf::view
