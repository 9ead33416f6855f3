// Test and benchmark data for the vector quantizer: 4x4 blocks of RGB
// (D = 48) that look like smooth light-field colours: a base colour, a
// gradient and a little noise.
#pragma once

#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

namespace lf::codec {

inline std::vector<float> Blocks(size_t n, uint32_t seed, float noise = 0.02f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f), g(-0.1f, 0.1f);
  std::normal_distribution<float> nz(0.f, noise);
  std::vector<float> v(n * 48);
  for (size_t i = 0; i < n; ++i) {
    float c[3] = {u(rng), u(rng), u(rng)}, gx = g(rng), gy = g(rng);
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x)
        for (int k = 0; k < 3; ++k) v[i * 48 + (y * 4 + x) * 3 + k] = c[k] + gx * x + gy * y + nz(rng);
  }
  return v;
}

}  // namespace lf::codec
