#include "common/render/image.h"

#include <cmath>

namespace lf {

float LinearToSrgb(float v) {
  if (!(v > 0.0f)) return 0.0f;  // also NaN
  if (v >= 1.0f) return 1.0f;
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

float SrgbToLinear(float e) {
  if (!(e > 0.0f)) return 0.0f;
  if (e >= 1.0f) return 1.0f;
  return e <= 0.04045f ? e / 12.92f : std::pow((e + 0.055f) / 1.055f, 2.4f);
}

uint8_t LinearToSrgb8(float v) {
  return static_cast<uint8_t>(std::lround(LinearToSrgb(v) * 255.0f));
}

}  // namespace lf
