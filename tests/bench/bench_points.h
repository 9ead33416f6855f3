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

// A slow random walk over the sphere (steps of ~0.002 rad): the coherent
// queries of a raster row or a builder's sample grid.
inline const std::vector<std::array<double, 3>>& BenchWalk() {
  static const std::vector<std::array<double, 3>> walk = [] {
    const auto& r = BenchPoints();
    std::vector<std::array<double, 3>> v(1 << 16);
    double x = 0.3, y = 0.4, z = 0.85;
    for (size_t i = 0; i < v.size(); ++i) {
      x += 0.002 * r[i][0];
      y += 0.002 * r[i][1];
      z += 0.002 * r[i][2];
      const double n = std::sqrt(x * x + y * y + z * z);
      x /= n;
      y /= n;
      z /= n;
      v[i] = {x, y, z};
    }
    return v;
  }();
  return walk;
}

}  // namespace lf::bench
