// Image: a linear-RGB float raster, the common currency of every renderer, the
// ground-truth ray tracer, image I/O and the error metrics.
//
// Layout: row-major, top row first, 3 floats per pixel (R, G, B), linear light
// (not sRGB-encoded). Pixel (x, y) is rgb[3 * (y * width + x) + c]. Values are
// nominally in [0, 1] but are not clamped; writers clamp (PNG) or keep them (EXR).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace lf {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<float> rgb;  // 3 * width * height floats, linear RGB

  Image() = default;
  Image(int w, int h, float fill = 0.0f)
      : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3, fill) {}

  bool empty() const { return width <= 0 || height <= 0; }
  size_t pixel_count() const { return static_cast<size_t>(width) * height; }
  size_t index(int x, int y) const { return 3 * (static_cast<size_t>(y) * width + x); }
  // REQUIRES: 0 <= x < width, 0 <= y < height.
  float* at(int x, int y) { return &rgb[index(x, y)]; }
  const float* at(int x, int y) const { return &rgb[index(x, y)]; }
  void set(int x, int y, float r, float g, float b) {
    float* p = at(x, y);
    p[0] = r; p[1] = g; p[2] = b;
  }
};

// An 8-bit RGB raster written as-is (no colour conversion), for index and
// colour maps (cell ids, debug views). Same layout as Image.
struct Image8 {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // 3 * width * height bytes

  Image8() = default;
  Image8(int w, int h) : width(w), height(h), rgb(static_cast<size_t>(w) * h * 3, 0) {}
  uint8_t* at(int x, int y) { return &rgb[3 * (static_cast<size_t>(y) * width + x)]; }
  const uint8_t* at(int x, int y) const { return &rgb[3 * (static_cast<size_t>(y) * width + x)]; }
};

// sRGB transfer functions (IEC 61966-2-1), on [0, 1]; inputs outside are clamped,
// NaN maps to 0.
float LinearToSrgb(float linear);
float SrgbToLinear(float encoded);
// Linear value -> 8-bit sRGB code, rounded to nearest.
uint8_t LinearToSrgb8(float linear);

}  // namespace lf
