// The seeded random unit vectors every point-location benchmark uses, so the
// comparisons (ours, HEALPix, S2) see the same inputs. No project or library
// types here: included by translation units whose headers clash.
#pragma once

#include <array>
#include <cmath>
#include <random>
#include <vector>

namespace lf::bench {

inline const std::vector<std::array<double, 3>>& BenchPoints() {
  static const std::vector<std::array<double, 3>> pts = [] {
    std::vector<std::array<double, 3>> v(1 << 20);
    std::mt19937_64 rng(20260101);
    std::normal_distribution<double> nd;
    for (auto& p : v) {
      double x = nd(rng), y = nd(rng), z = nd(rng), r = std::sqrt(x * x + y * y + z * z);
      p = {x / r, y / r, z / r};
    }
    return v;
  }();
  return pts;
}

}  // namespace lf::bench
