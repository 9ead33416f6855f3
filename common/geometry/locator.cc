#include "common/geometry/locator.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "common/util/parallel.h"

namespace lf::geometry {

namespace {

constexpr int G = Locator::kCellsPerOctantAxis;
constexpr int GF = Locator::kFastCellsPerOctantAxis;
// Float fast path error bound (see locator.h): |computed float dot - exact
// u.n| <= 4.2e-7 for unit u, n; decisions need |dot| > kFastBound.
constexpr float kFastBound = 1e-6f;
// The same for a direction first rotated in float into face 0's frame (the
// AVX-512 kernel's symmetric descent, see sym_): the float matrix is within
// 1.1e-7 of R_f^T (entries rounded), the rotated components add <= 1.8e-7
// each (3-term float dot, |row| = |u| = 1), so the rotated direction is
// within 1.2e-7 + 1.1e-7 + 3.1e-7 = 5.4e-7 of R_f^T u; with the float
// normal (1.2e-7), the dot's rounding (1.8e-7) and the checked deviation of
// f's planes from the rotated face-0 planes (1e-9), |computed - exact|
// <= 8.5e-7: decisions need |dot| > 2e-6.
constexpr float kRotBound = 2e-6f;
// The face grid's cells are tested expanded by this (gnomonic units): the
// float (a, b) of a rotated direction is within (5.4e-7 + 1.2e-7 + 1.8e-7)
// * (1 + |a|) / (u.c) < 4e-6 of the exact one (u.c > 0.5, |a| < 1), plus
// the index arithmetic's rounding (< 1e-7), so the exact direction lies in
// the expanded cell.
constexpr double kFaceGridPad = 1e-5;
// A fast cell's start patch contains all 8 cell corners with this margin
// (unit dot products), so it robustly contains every direction of the cell.
constexpr double kCellMargin = 2e-6;
// Child slot from the mask of negative centre-plane dots (bit k: plane k):
// the first negative plane k gives slot k + 1, none gives slot 0.
constexpr uint32_t kSlotLut = 0x12131210u;
// The AVX-512 batch kernel prefetches the lanes' entries of the tables
// larger than this (the 2SP level-5 centre planes, 2.2 MB; the fine cells,
// 1.2 MB); smaller tables stay in L2 (1 MB a core here) and the per-lane
// prefetch loop would cost more than it saves (measured).
constexpr size_t kPrefetchBytes = 600000;

inline glm::dvec3 UnitNormal(const glm::dvec3& a, const glm::dvec3& b) {
  glm::dvec3 n = Cross(a, b - a);  // = a x b, accurate for close a, b
  return n * (1.0 / std::sqrt(glm::dot(n, n)));
}

inline glm::dvec3 Normalize(const glm::dvec3& v) { return v * (1.0 / std::sqrt(glm::dot(v, v))); }

// Child `slot` of corners c given the parent's midpoints m = (m12, m20, m01).
inline Corners Select(const Corners& c, const Corners& m, int slot) {
  switch (slot) {
    case 0: return m;
    case 1: return Corners{c[0], m[2], m[1]};
    case 2: return Corners{m[2], c[1], m[0]};
    default: return Corners{m[1], m[0], c[2]};
  }
}

inline Corners Mids(const Corners& c) {
  return Corners{Midpoint(c[1], c[2]), Midpoint(c[2], c[0]), Midpoint(c[0], c[1])};
}

}  // namespace

bool Locator::Inside(const Direction& d, const Corners& c) {
  return Orient(d, c[1], c[2]) > 0 && Orient(d, c[2], c[0]) > 0 && Orient(d, c[0], c[1]) > 0;
}

Locator::Locator(Generator g, int max_level) : g_(g), max_level_(max_level) {
  assert(max_level >= 0 && max_level <= kMaxLevel);
  const int faces = TopFaces(g);
  table_levels_ = std::min(max_level, kTableLevels);
  cell_level_ = std::min(max_level, kCellLevel);
  for (int f = 0; f < faces; ++f) {
    const Corners& c = top_corners_[f] = TopCorners(g, f);
    for (int k = 0; k < 3; ++k) top_planes_[3 * f + k] = MakeEdgePlane(c[(k + 1) % 3], c[(k + 2) % 3]);
  }
  // Per-level corner and midpoint tables, level by level in dense order.
  std::vector<Corners> level_corners(faces);
  for (int f = 0; f < faces; ++f) level_corners[f] = TopCorners(g, f);
  const int deepest = std::max(cell_level_, table_levels_ - 1);
  for (int k = 0; k <= deepest; ++k) {
    if (k <= cell_level_) corners_.push_back(level_corners);
    std::vector<Corners> mids(level_corners.size());
    for (size_t i = 0; i < level_corners.size(); ++i) mids[i] = Mids(level_corners[i]);
    if (k < deepest) {
      std::vector<Corners> next(level_corners.size() * 4);
      for (size_t i = 0; i < level_corners.size(); ++i)
        for (int s = 0; s < 4; ++s) next[4 * i + s] = Select(level_corners[i], mids[i], s);
      level_corners = std::move(next);
    }
    if (k < table_levels_) mids_.push_back(std::move(mids));
  }

  // Cell addressing for one octant.
  const double h = 1.0 / G;
  row_start_.assign(G * G, 0);
  first_z_.assign(G * G, -1);
  last_z_.assign(G * G, -2);
  int count = 0;
  for (int x = 0; x < G; ++x)
    for (int y = 0; y < G; ++y) {
      int row = x * G + y;
      row_start_[row] = count;
      for (int z = 0; z < G; ++z) {
        double lo = (x * h) * (x * h) + (y * h) * (y * h) + (z * h) * (z * h);
        double hi = ((x + 1) * h) * ((x + 1) * h) + ((y + 1) * h) * ((y + 1) * h) + ((z + 1) * h) * ((z + 1) * h);
        if (lo <= 1.0 + 1e-9 && hi >= 1.0 - 1e-9) {
          if (first_z_[row] < 0) first_z_[row] = static_cast<int16_t>(z);
          last_z_[row] = static_cast<int16_t>(z);
          ++count;
        }
      }
    }
  cells_per_octant_ = count;
  cells_.assign(static_cast<size_t>(count) * 8, 0);
  for (int oct = 0; oct < 8; ++oct) {
    glm::dvec3 sign((oct & 1) ? -1.0 : 1.0, (oct & 2) ? -1.0 : 1.0, (oct & 4) ? -1.0 : 1.0);
    for (int x = 0; x < G; ++x)
      for (int y = 0; y < G; ++y) {
        int row = x * G + y;
        for (int z = first_z_[row]; z >= 0 && z <= last_z_[row]; ++z) {
          std::array<PatchId, 9> ids;
          int n = 0;
          for (int s = 0; s < 9; ++s) {
            glm::dvec3 q = s < 8 ? glm::dvec3(x + (s & 1), y + ((s >> 1) & 1), z + ((s >> 2) & 1))
                                 : glm::dvec3(x + 0.5, y + 0.5, z + 0.5);
            auto dir = PrepareDirection(q * sign);
            if (!dir) continue;
            ids[n++] = Descend(*dir, TopFaceExact(*dir, nullptr, 0), TopCorners(g, 0), -1, cell_level_);
          }
          uint32_t entry;
          bool same_face = true;
          for (int s = 1; s < n; ++s) same_face &= ids[s].face() == ids[0].face();
          if (same_face) {
            int l = cell_level_;
            for (; l > 0; --l) {
              bool same = true;
              for (int s = 1; s < n; ++s) same &= ids[s].Ancestor(l) == ids[0].Ancestor(l);
              if (same) break;
            }
            entry = static_cast<uint32_t>(ids[0].Ancestor(l).id());
          } else {
            std::array<uint8_t, 9> f;
            for (int s = 0; s < n; ++s) f[s] = static_cast<uint8_t>(ids[s].face());
            int m = 0;  // sorted unique faces (insertion; n <= 9)
            for (int s = 0; s < n; ++s) {
              uint8_t v = f[s];
              int k = 0;
              while (k < m && f[k] < v) ++k;
              if (k < m && f[k] == v) continue;
              for (int t = m; t > k; --t) f[t] = f[t - 1];
              f[k] = v;
              ++m;
            }
            assert(candidate_faces_.size() + m < 65536);
            entry = 0x80000000u | (static_cast<uint32_t>(m) << 16) | static_cast<uint32_t>(candidate_faces_.size());
            candidate_faces_.insert(candidate_faces_.end(), f.begin(), f.begin() + m);
          }
          cells_[static_cast<size_t>(oct) * count + row_start_[row] + (z - first_z_[row])] = entry;
        }
      }
  }
  BuildFast();
}

void Locator::BuildFast() {
  fast_levels_ = std::min(max_level_, kFastLevels);
  CentreNormals centre_d;
  std::array<glm::dvec3, 3 * kMaxTopFaces> own_top;
  BuildFastPlanes(&centre_d, &own_top);
  BuildFastRows();
  BuildFastCells(centre_d, own_top);
  BuildFastSymmetry(centre_d);
  if (sym_) BuildFaceGrid(centre_d);
}

void Locator::BuildFaceGrid(const CentreNormals& centre_d) {
  constexpr int N = kFaceGrid;
  const Corners& c0 = TopCorners(g_, 0);
  const glm::dvec3 c = Normalize(c0[0] + c0[1] + c0[2]);
  const glm::dvec3 t = c0[1] - c0[0];
  const glm::dvec3 e1 = Normalize(t - glm::dot(t, c) * c), e2 = glm::cross(c, e1);
  double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
  for (const glm::dvec3& v : c0) {
    const double a = glm::dot(v, e1) / glm::dot(v, c), b = glm::dot(v, e2) / glm::dot(v, c);
    amin = std::min(amin, a), amax = std::max(amax, a), bmin = std::min(bmin, b), bmax = std::max(bmax, b);
  }
  const double w = std::max(amax - amin, bmax - bmin) * 1.02 + 1e-3, h = w / N;
  const double a0 = 0.5 * (amin + amax) - 0.5 * w, b0 = 0.5 * (bmin + bmax) - 0.5 * w;
  const glm::dvec3 fr[3] = {c, e1, e2};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) face_frame_[3 * i + j] = static_cast<float>(fr[i][j]);
  grid_a0_ = static_cast<float>(a0);
  grid_b0_ = static_cast<float>(b0);
  grid_inv_h_ = static_cast<float>(1.0 / h);
  face_grid_.assign(static_cast<size_t>(N) * N + 2, 0);
  ParallelFor(N, 0, [&](int64_t ib) {
    for (int ia = 0; ia < N; ++ia) {
      std::array<glm::dvec3, 4> cc;  // the cell's corners, expanded by kFaceGridPad
      for (int s = 0; s < 4; ++s) {
        const double a = a0 + (ia + (s & 1)) * h + ((s & 1) ? kFaceGridPad : -kFaceGridPad);
        const double b = b0 + (ib + (s >> 1)) * h + ((s >> 1) ? kFaceGridPad : -kFaceGridPad);
        cc[s] = Normalize(c + a * e1 + b * e2);
      }
      uint32_t dense = 0;
      int k = 0;
      for (; k < fast_levels_; ++k) {
        int slot = -1;
        for (int s = 0; s < 4 && slot != -2; ++s) {
          uint32_t mask = 0;
          for (int e = 0; e < 3; ++e) {
            const double dd = glm::dot(cc[s], centre_d[k][dense][e]);
            if (std::abs(dd) < kCellMargin) slot = -2;
            mask |= (dd < 0 ? 1u : 0u) << e;
          }
          const int sl = static_cast<int>((kSlotLut >> (4 * mask)) & 15);
          if (slot == -1) slot = sl;
          else if (slot != sl) slot = -2;
        }
        if (slot < 0) break;
        dense = 4 * dense + static_cast<uint32_t>(slot);
      }
      face_grid_[static_cast<size_t>(ib) * N + ia] = static_cast<uint16_t>((k << 12) | dense);
    }
  });
}

void Locator::BuildFastSymmetry(const CentreNormals& centre_d) {
  const int faces = TopFaces(g_);
  const Corners& c0 = TopCorners(g_, 0);
  const glm::dmat3 inv0 = glm::inverse(glm::dmat3(c0[0], c0[1], c0[2]));
  rot_.assign(9 * static_cast<size_t>(faces), 0.0f);
  rot_cols_.assign(9 * 64, 0.0f);
  static_assert(kMaxTopFaces <= 64, "rot_cols_ holds 64 faces a column");
  sym_ = fast_levels_ > 0;
  for (int f = 0; f < faces && sym_; ++f) {
    const Corners& c = TopCorners(g_, f);
    const glm::dmat3 r = glm::dmat3(c[0], c[1], c[2]) * inv0;
    const glm::dmat3 e = glm::transpose(r) * r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        sym_ &= std::abs(e[i][j] - (i == j ? 1.0 : 0.0)) < 1e-12;
        rot_[9 * f + 3 * i + j] = static_cast<float>(r[i][j]);
      }
    sym_ &= glm::determinant(r) > 0;
    for (int e = 0; e < 9; ++e) rot_cols_[64 * e + f] = rot_[9 * f + e];
    for (int k = 0; k < fast_levels_ && sym_; ++k) {
      const size_t per_face = size_t{1} << (2 * k);
      for (size_t i = 0; i < per_face && sym_; ++i)
        for (int pl = 0; pl < 3; ++pl) {
          const glm::dvec3 d = r * centre_d[k][i][pl] - centre_d[k][f * per_face + i][pl];
          sym_ &= glm::dot(d, d) < 1e-18;
        }
    }
  }
}

// The float plane tables (centre planes, then own planes, per level) and
// their double originals for the cell construction.
void Locator::BuildFastPlanes(CentreNormals* centre_d_out, std::array<glm::dvec3, 3 * kMaxTopFaces>* own_top_out) {
  const int faces = TopFaces(g_);
  const int own_levels = std::max(fast_levels_, 1);  // own_[0]: top faces, always
  size_t total = 0;
  for (int k = 0; k < own_levels; ++k) total += static_cast<size_t>(faces) << (2 * k);
  for (int k = 0; k < fast_levels_; ++k) total += static_cast<size_t>(faces) << (2 * k);
  fast_tables_.assign(total + 1, FPlanes{});  // +1: slack for vector loads
  auto store = [](FPlanes* t, int k, const glm::dvec3& n) {
    t->x[k] = static_cast<float>(n.x);
    t->y[k] = static_cast<float>(n.y);
    t->z[k] = static_cast<float>(n.z);
  };
  CentreNormals& centre_d = *centre_d_out;
  centre_d.assign(fast_levels_, {});
  std::array<glm::dvec3, 3 * kMaxTopFaces>& own_top = *own_top_out;
  std::vector<Corners> level_corners(faces);
  for (int f = 0; f < faces; ++f) level_corners[f] = TopCorners(g_, f);
  FPlanes* next_table = fast_tables_.data();
  for (int k = 0; k < own_levels; ++k) {
    const size_t n = level_corners.size();
    own_[k] = next_table;
    next_table += n;
    for (size_t i = 0; i < n; ++i)
      for (int e = 0; e < 3; ++e) {
        const Corners& c = level_corners[i];
        glm::dvec3 nn = UnitNormal(c[(e + 1) % 3], c[(e + 2) % 3]);
        store(const_cast<FPlanes*>(own_[k]) + i, e, nn);
        if (k == 0) own_top[3 * i + e] = nn;
      }
    if (k >= fast_levels_) break;
    centre_[k] = next_table;
    next_table += n;
    centre_d[k].resize(n);
    std::vector<Corners> next(k + 1 < own_levels ? 4 * n : 0);
    for (size_t i = 0; i < n; ++i) {
      const Corners& c = level_corners[i];
      Corners m = Mids(c);
      for (int e = 0; e < 3; ++e) {
        centre_d[k][i][e] = UnitNormal(m[(e + 1) % 3], m[(e + 2) % 3]);
        store(const_cast<FPlanes*>(centre_[k]) + i, e, centre_d[k][i][e]);
      }
      if (!next.empty())
        for (int s = 0; s < 4; ++s) next[4 * i + s] = Select(c, m, s);
    }
    level_corners = std::move(next);
  }
}

void Locator::BuildFastRows() {
  // Fine cell grid, one octant's addressing (cells meeting the shell
  // 1 +- 1e-5, so approximately normalised directions find a cell).
  const double h = 1.0 / GF;
  fast_rows_.assign(GF * GF, FastRow{0, -1, -2});
  int count = 0;
  for (int x = 0; x < GF; ++x)
    for (int y = 0; y < GF; ++y) {
      FastRow& r = fast_rows_[x * GF + y];
      r.start = count;
      for (int z = 0; z < GF; ++z) {
        double lo = (x * h) * (x * h) + (y * h) * (y * h) + (z * h) * (z * h);
        double hi = ((x + 1) * h) * ((x + 1) * h) + ((y + 1) * h) * ((y + 1) * h) + ((z + 1) * h) * ((z + 1) * h);
        if (lo <= 1.0 + 1e-5 && hi >= 1.0 - 1e-5) {
          if (r.first_z < 0) r.first_z = static_cast<int16_t>(z);
          r.last_z = static_cast<int16_t>(z);
          ++count;
        }
      }
    }
  fast_cells_per_octant_ = count;
}

void Locator::BuildFastCells(const CentreNormals& centre_d, const std::array<glm::dvec3, 3 * kMaxTopFaces>& own_top) {
  const int faces = TopFaces(g_);
  const int count = fast_cells_per_octant_;
  fast_cells_.assign(static_cast<size_t>(count) * 8, 0);
  // Per cell: the deepest patch (level <= fast_levels_) holding all 8 corners
  // with margin kCellMargin; else the top faces not excluded by one plane.
  std::vector<std::vector<uint8_t>> lists(static_cast<size_t>(count) * 8);
  ParallelFor(8 * GF, 0, [&](int64_t task) {
    const int oct = static_cast<int>(task / GF), x = static_cast<int>(task % GF);
    const glm::dvec3 sign((oct & 1) ? -1.0 : 1.0, (oct & 2) ? -1.0 : 1.0, (oct & 4) ? -1.0 : 1.0);
    for (int y = 0; y < GF; ++y) {
      const FastRow& r = fast_rows_[x * GF + y];
      for (int z = r.first_z; z >= 0 && z <= r.last_z; ++z) {
        std::array<glm::dvec3, 8> cc;
        for (int s = 0; s < 8; ++s) {
          glm::dvec3 q(x + (s & 1), y + ((s >> 1) & 1), z + ((s >> 2) & 1));
          cc[s] = glm::normalize(q * sign);
        }
        auto inside = [&](const glm::dvec3* n3) {
          for (int s = 0; s < 8; ++s)
            for (int e = 0; e < 3; ++e)
              if (glm::dot(cc[s], n3[e]) < kCellMargin) return false;
          return true;
        };
        int face = -1;
        auto cd = PrepareDirection(glm::dvec3(x + 0.5, y + 0.5, z + 0.5) * sign);
        PatchId guess = Locate(*cd, 0);
        if (inside(&own_top[3 * guess.face()])) face = guess.face();
        const size_t idx = static_cast<size_t>(oct) * count + r.start + (z - r.first_z);
        if (face < 0) {
          for (int f = 0; f < faces; ++f) {
            bool excluded = false;
            for (int e = 0; e < 3 && !excluded; ++e) {
              double mx = -2;
              for (int s = 0; s < 8; ++s) mx = std::max(mx, glm::dot(cc[s], own_top[3 * f + e]));
              excluded = mx < -kCellMargin;
            }
            if (!excluded) lists[idx].push_back(static_cast<uint8_t>(f));
          }
          fast_cells_[idx] = 0x80000000u;  // candidate list, filled in below
          continue;
        }
        uint32_t dense = static_cast<uint32_t>(face);
        int k = 0;
        for (; k < fast_levels_; ++k) {
          const auto& n3 = centre_d[k][dense];
          int slot = -1;
          for (int s = 0; s < 8 && slot != -2; ++s) {
            uint32_t mask = 0;
            for (int e = 0; e < 3; ++e) {
              double dd = glm::dot(cc[s], n3[e]);
              if (std::abs(dd) < kCellMargin) slot = -2;
              mask |= (dd < 0 ? 1u : 0u) << e;
            }
            int sl = static_cast<int>((kSlotLut >> (4 * mask)) & 15);
            if (slot == -1) slot = sl;
            else if (slot != sl) slot = -2;
          }
          if (slot < 0) break;
          dense = 4 * dense + static_cast<uint32_t>(slot);
        }
        fast_cells_[idx] = (static_cast<uint32_t>(k) << 24) | dense;
      }
    }
  });
  for (size_t i = 0; i < lists.size(); ++i) {
    if (!(fast_cells_[i] & 0x80000000u)) continue;
    assert(fast_faces_.size() + lists[i].size() < 65536);
    fast_cells_[i] = 0x80000000u | (static_cast<uint32_t>(lists[i].size()) << 16) |
                     static_cast<uint32_t>(fast_faces_.size());
    fast_faces_.insert(fast_faces_.end(), lists[i].begin(), lists[i].end());
  }
}

bool Locator::FastDescend(const FastDir& u, int k, uint32_t* dense, int level) const {
  return FastDescendRobust(u, k, dense, level) == level;
}

namespace {
// Approximately normalised float direction; false for zero, NaN, infinite or
// extreme input (left to the exact path).
inline bool FastPrepareImpl(const glm::dvec3& p, float* u) {
  double n2 = p.x * p.x + p.y * p.y + p.z * p.z;
  if (!(n2 >= 1e-200 && n2 <= 1e200)) return false;
  double s = 1.0 / std::sqrt(n2);
  u[0] = static_cast<float>(p.x * s);
  u[1] = static_cast<float>(p.y * s);
  u[2] = static_cast<float>(p.z * s);
  return true;
}
inline bool RobustInside(const float* t, float x, float y, float z) {
  float d0 = x * t[0] + y * t[3] + z * t[6];
  float d1 = x * t[1] + y * t[4] + z * t[7];
  float d2 = x * t[2] + y * t[5] + z * t[8];
  return (d0 > kFastBound) & (d1 > kFastBound) & (d2 > kFastBound);
}
}  // namespace

bool Locator::FastLocate(const FastDir& u, int level, uint32_t* dense) const {
  return FastLocateRobust(u, level, dense) == level;
}

int Locator::FastDescendRobust(const FastDir& u, int k, uint32_t* dense_io, int level) const {
  uint32_t dense = *dense_io;
  for (; k < level; ++k) {
    const FPlanes& t = centre_[k][dense];
    if (k + 1 < level) {
      const char* nx = reinterpret_cast<const char*>(centre_[k + 1] + 4 * dense);
      __builtin_prefetch(nx);
      __builtin_prefetch(nx + 64);
      __builtin_prefetch(nx + 4 * sizeof(FPlanes) - 1);
    }
    const float d0 = u.x * t.x[0] + u.y * t.y[0] + u.z * t.z[0];
    const float d1 = u.x * t.x[1] + u.y * t.y[1] + u.z * t.z[1];
    const float d2 = u.x * t.x[2] + u.y * t.y[2] + u.z * t.z[2];
    if ((std::fabs(d0) <= kFastBound) | (std::fabs(d1) <= kFastBound) | (std::fabs(d2) <= kFastBound)) break;
    const uint32_t mask = static_cast<uint32_t>(d0 < 0) | (static_cast<uint32_t>(d1 < 0) << 1) |
                          (static_cast<uint32_t>(d2 < 0) << 2);
    dense = 4 * dense + ((kSlotLut >> (4 * mask)) & 15);
  }
  *dense_io = dense;
  return k;
}

PatchId Locator::ExactFrom(const glm::dvec3& p, int k, uint32_t dense, int level) const {
  const PatchId id = PatchId::FromDense(k, dense);
  auto d = PrepareDirection(p);  // succeeds: the fast path accepted p
  return Descend(*d, id, CornersOf(id), 0, level);
}

int Locator::FastLocateRobust(const FastDir& u, int level, uint32_t* dense) const {
  const float ax = std::fabs(u.x) * GF, ay = std::fabs(u.y) * GF, az = std::fabs(u.z) * GF;
  if (!(ax < GF && ay < GF && az < GF)) return -1;
  const int x = static_cast<int>(ax), y = static_cast<int>(ay), z = static_cast<int>(az);
  const FastRow& r = fast_rows_[x * GF + y];
  if (z < r.first_z || z > r.last_z) return -1;
  const int oct = (std::signbit(u.x) ? 1 : 0) | (std::signbit(u.y) ? 2 : 0) | (std::signbit(u.z) ? 4 : 0);
  const uint32_t e = fast_cells_[static_cast<size_t>(oct) * fast_cells_per_octant_ + r.start + (z - r.first_z)];
  int k;
  uint32_t d;
  if (e & 0x80000000u) {
    const uint8_t* f = &fast_faces_[e & 0xFFFF];
    const int n = static_cast<int>((e >> 16) & 0xFF);
    int i = 0;
    while (i < n && !RobustInside(&own_[0][f[i]].x[0], u.x, u.y, u.z)) ++i;
    if (i == n) return -1;
    k = 0;
    d = f[i];
  } else {
    k = static_cast<int>(e >> 24);
    d = e & 0xFFFFFF;
    if (k > level) {
      d >>= 2 * (k - level);
      k = level;
    }
  }
  *dense = d;
  return FastDescendRobust(u, k, dense, level);
}

PatchId Locator::FinishFast(const glm::dvec3& p, int lv, uint32_t dense, int level) const {
  PatchId id = PatchId::FromDense(lv, dense);
  if (level == lv) return id;
  auto d = PrepareDirection(p);  // succeeds: the fast path accepted p
  return Descend(*d, id, CornersOf(id), 0, level);
}

bool Locator::HasAvx512() {
#if defined(__x86_64__)
  static const bool k = HasAvx2() && __builtin_cpu_supports("avx512f");
  return k;
#else
  return false;
#endif
}

bool Locator::HasAvx2() {
#if defined(__x86_64__)
  static const bool k = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return k;
#else
  return false;
#endif
}

void Locator::LocateBatch(const glm::dvec3* p, size_t n, int level, PatchId* out, BatchPath path) const {
  if (level < 0 || level > max_level_) {
    std::fill(out, out + n, PatchId::None());
    return;
  }
  if (level > fast_levels_) {  // deeper than the float tables: Locate's exact descent
    for (size_t i = 0; i < n; ++i) out[i] = Locate(p[i], level);
    return;
  }
  const BatchPath k = ResolveBatchPath(path);
  if (k == BatchPath::kAvx512) {
    for (size_t b = 0; b < n; b += kAvx512Block)
      LocateBlockAvx512(p + b, static_cast<int>(std::min<size_t>(kAvx512Block, n - b)), level, out + b);
    return;
  }
  for (size_t b = 0; b < n; b += kBatchBlock) {
    const int m = static_cast<int>(std::min<size_t>(kBatchBlock, n - b));
    LocateBlock(p + b, m, level, out + b, k == BatchPath::kAvx2);
  }
}

Locator::BatchPath Locator::ResolveBatchPath(BatchPath path) {
  if (path == BatchPath::kAuto || path == BatchPath::kAvx512) {
    if (HasAvx512()) return BatchPath::kAvx512;
    path = BatchPath::kAvx2;
  }
  if (path == BatchPath::kAvx2 && HasAvx2()) return BatchPath::kAvx2;
  return BatchPath::kScalar;
}

void Locator::LocateBlock(const glm::dvec3* p, int n, int level, PatchId* out, bool avx2) const {
  alignas(32) float ux[kBatchBlock], uy[kBatchBlock], uz[kBatchBlock];
  alignas(32) int32_t start[kBatchBlock];
  alignas(32) uint32_t dense[kBatchBlock];
  int32_t cell[kBatchBlock];  // pass 1a: row (x * GF + y), 1b: cell index; -1: none
  uint8_t ok[kBatchBlock];
  // Pass 1: directions, then cells in three sweeps so the loads of the rows
  // and then of the cells are all in flight at once (prefetched a sweep
  // ahead). Lanes past n (up to the next 8) stay idle (start = level).
  const int padded = (n + 7) & ~7;
  if (avx2) {
    for (int i = 0; i < padded; i += 8) DirectionsAvx2(p + i, std::min(8, n - i), ux + i, uy + i, uz + i, ok + i);
  } else {
    for (int i = 0; i < padded; ++i) {
      float u[3] = {0, 0, 0};
      ok[i] = i < n && FastPrepareImpl(p[i], u);
      ux[i] = u[0];
      uy[i] = u[1];
      uz[i] = u[2];
    }
  }
  for (int i = 0; i < padded; ++i) {
    start[i] = level;
    dense[i] = 0;
    cell[i] = -1;
    if (!ok[i]) continue;
    ok[i] = 0;
    const float ax = std::fabs(ux[i]) * GF, ay = std::fabs(uy[i]) * GF, az = std::fabs(uz[i]) * GF;
    if (!(ax < GF && ay < GF && az < GF)) continue;
    cell[i] = static_cast<int>(ax) * GF + static_cast<int>(ay);
    __builtin_prefetch(&fast_rows_[cell[i]]);
  }
  for (int i = 0; i < n; ++i) {
    if (cell[i] < 0) continue;
    const FastRow& r = fast_rows_[cell[i]];
    const int z = static_cast<int>(std::fabs(uz[i]) * GF);
    if (z < r.first_z || z > r.last_z) {
      cell[i] = -1;
      continue;
    }
    const int oct = (std::signbit(ux[i]) ? 1 : 0) | (std::signbit(uy[i]) ? 2 : 0) | (std::signbit(uz[i]) ? 4 : 0);
    cell[i] = oct * fast_cells_per_octant_ + r.start + (z - r.first_z);
    __builtin_prefetch(&fast_cells_[cell[i]]);
  }
  for (int i = 0; i < n; ++i) {
    if (cell[i] < 0) continue;
    const uint32_t e = fast_cells_[cell[i]];
    if (e & 0x80000000u) {
      const uint8_t* f = &fast_faces_[e & 0xFFFF];
      const int m = static_cast<int>((e >> 16) & 0xFF);
      int j = 0;
      while (j < m && !RobustInside(&own_[0][f[j]].x[0], ux[i], uy[i], uz[i])) ++j;
      if (j == m) continue;
      start[i] = 0;
      dense[i] = f[j];
    } else {
      int k = static_cast<int>(e >> 24);
      uint32_t d = e & 0xFFFFFF;
      if (k > level) {
        d >>= 2 * (k - level);
        k = level;
      }
      start[i] = k;
      dense[i] = d;
    }
    ok[i] = 1;
    if (start[i] < level) {  // the first plane entry of the descent
      const char* q = reinterpret_cast<const char*>(centre_[start[i]] + dense[i]);
      __builtin_prefetch(q);
      __builtin_prefetch(q + sizeof(FPlanes) - 1);
    }
  }
  // Pass 2: the float descent.
  if (avx2) {
    DescendLanesAvx2(ux, uy, uz, start, dense, ok, n, level);
  } else {
    DescendLanesScalar(ux, uy, uz, start, dense, ok, n, level);
  }
  FinishBlock(p, n, level, dense, ok, out);
}

void Locator::FinishBlock(const glm::dvec3* p, int n, int level, const uint32_t* dense, const uint8_t* ok,
                          PatchId* out) const {
  // Pass 3: answers; undecided lanes take Locate (float, then exact).
  const uint64_t first = PatchId::FirstIndex(level), low = (uint64_t{1} << (2 * level)) - 1;
  for (int i = 0; i < n; ++i)
    out[i] = ok[i] ? PatchId::FromFaceIndex(static_cast<int>(dense[i] >> (2 * level)), first + (dense[i] & low))
                   : Locate(p[i], level);
}

void Locator::DescendLanesScalar(const float* ux, const float* uy, const float* uz, const int32_t* start,
                                 uint32_t* dense, uint8_t* ok, int n, int level) const {
  for (int i = 0; i < n; ++i)
    if (ok[i]) ok[i] = FastDescend(FastDir{ux[i], uy[i], uz[i]}, start[i], &dense[i], level);
}

#if defined(__x86_64__)
__attribute__((target("avx2,fma"))) void Locator::DirectionsAvx2(const glm::dvec3* p, int m, float* ux, float* uy,
                                                                  float* uz, uint8_t* ok) {
  // The same arithmetic as FastPrepareImpl (separate multiplies and adds,
  // IEEE sqrt and division, round to float), so the lanes get its floats.
  __m128 u[3][2];
  int valid = 0;
  for (int h = 0; h < 2; ++h) {
    const int cnt = std::clamp(m - 4 * h, 0, 4);
    alignas(32) double tmp[12] = {};
    const double* src = tmp;
    if (cnt == 4) {
      src = &p[4 * h].x;
    } else {
      for (int j = 0; j < cnt; ++j) {
        tmp[3 * j] = p[4 * h + j].x;
        tmp[3 * j + 1] = p[4 * h + j].y;
        tmp[3 * j + 2] = p[4 * h + j].z;
      }
    }
    // 4 points as 3 vectors (x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3) to x, y, z.
    const __m256d a = _mm256_loadu_pd(src), b = _mm256_loadu_pd(src + 4), c = _mm256_loadu_pd(src + 8);
    const __m256d x = _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(a, b, 0b0100), c, 0b0010), 108);
    const __m256d y = _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(a, b, 0b1001), c, 0b0100), 177);
    const __m256d z = _mm256_permute4x64_pd(_mm256_blend_pd(_mm256_blend_pd(a, b, 0b0010), c, 0b1001), 198);
    const __m256d n2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(x, x), _mm256_mul_pd(y, y)), _mm256_mul_pd(z, z));
    const __m256d v = _mm256_and_pd(_mm256_cmp_pd(n2, _mm256_set1_pd(1e-200), _CMP_GE_OQ),
                                    _mm256_cmp_pd(n2, _mm256_set1_pd(1e200), _CMP_LE_OQ));
    valid |= (_mm256_movemask_pd(v) & ((1 << cnt) - 1)) << (4 * h);
    const __m256d s = _mm256_div_pd(_mm256_set1_pd(1.0), _mm256_sqrt_pd(n2));
    u[0][h] = _mm256_cvtpd_ps(_mm256_and_pd(_mm256_mul_pd(x, s), v));
    u[1][h] = _mm256_cvtpd_ps(_mm256_and_pd(_mm256_mul_pd(y, s), v));
    u[2][h] = _mm256_cvtpd_ps(_mm256_and_pd(_mm256_mul_pd(z, s), v));
  }
  _mm256_storeu_ps(ux, _mm256_set_m128(u[0][1], u[0][0]));
  _mm256_storeu_ps(uy, _mm256_set_m128(u[1][1], u[1][0]));
  _mm256_storeu_ps(uz, _mm256_set_m128(u[2][1], u[2][0]));
  for (int j = 0; j < 8; ++j) ok[j] = (valid >> j) & 1;
}

__attribute__((target("avx2,fma"))) void Locator::DescendLanesAvx2(const float* ux, const float* uy,
                                                                    const float* uz, const int32_t* start,
                                                                    uint32_t* dense, uint8_t* ok, int n,
                                                                    int level) const {
  // One lane at a time with 4-wide vectors: the 3 planes' x, y and z
  // components are 3 unaligned loads of the FPlanes entry (the 4th element,
  // the next entry's first float or the table's padding, is ignored), the 3
  // dots one multiply and two fused multiply-adds, the slot and the margin
  // test two sign masks. Level by level over the whole block, so the lanes'
  // dependency chains (load -> dots -> slot -> next load) overlap.
  const __m128 bound = _mm_set1_ps(kFastBound);
  const __m128 abs_mask = _mm_castsi128_ps(_mm_set1_epi32(0x7FFFFFFF));
  int kmin = level;
  for (int i = 0; i < n; ++i)
    if (ok[i]) kmin = std::min(kmin, static_cast<int>(start[i]));
  for (int k = kmin; k < level; ++k) {
    const FPlanes* table = centre_[k];
    for (int i = 0; i < n; ++i) {
      if (!ok[i] || start[i] > k) continue;
      const float* t = &table[dense[i]].x[0];
      const __m128 d = _mm_fmadd_ps(_mm_set1_ps(uz[i]), _mm_loadu_ps(t + 6),
                                    _mm_fmadd_ps(_mm_set1_ps(uy[i]), _mm_loadu_ps(t + 3),
                                                 _mm_mul_ps(_mm_set1_ps(ux[i]), _mm_loadu_ps(t))));
      const int neg = _mm_movemask_ps(d) & 7;  // a zero dot is caught as near
      const int near = _mm_movemask_ps(_mm_cmple_ps(_mm_and_ps(d, abs_mask), bound)) & 7;
      if (near) ok[i] = 0;
      const uint32_t next = 4 * dense[i] + ((kSlotLut >> (4 * neg)) & 15);
      dense[i] = next;
      if (k + 1 < level) {  // the lane's next entry, used after the other lanes' turns
        const char* q = reinterpret_cast<const char*>(centre_[k + 1] + next);
        __builtin_prefetch(q);
        __builtin_prefetch(q + sizeof(FPlanes) - 1);
      }
    }
  }
}

// GCC 12's AVX-512 headers trip -Wmaybe-uninitialized on their own
// _mm512_undefined_* placeholders (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
// The AVX-512 kernel's block: float directions and lane masks, then the
// answers (dense index at the query level, -1: undecided, left to Locate)
// and the queue of lanes still above the query level (+16: slack for full
// vector loads and stores at the queue's end).
struct Locator::Avx512Lanes {
  static constexpr int kGroups = kAvx512Block / 16;
  alignas(64) float ux[kAvx512Block], uy[kAvx512Block], uz[kAvx512Block];
  alignas(64) int32_t dense[kAvx512Block];
  __mmask16 okm[kGroups];
  int queued = 0;
  alignas(64) int32_t qi[kAvx512Block + 16], qk[kAvx512Block + 16], qd[kAvx512Block + 16];
  alignas(64) float qx[kAvx512Block + 16], qy[kAvx512Block + 16], qz[kAvx512Block + 16];
};

__attribute__((target("avx512f,avx2,fma"))) void Locator::LocateBlockAvx512(const glm::dvec3* p, int n, int level,
                                                                             PatchId* out) const {
  Avx512Lanes b;
  Avx512Directions(p, n, &b);
  Avx512Cells(n, level, &b);
  Avx512Descend(level, &b);
  uint8_t ok[kAvx512Block];
  for (int i = 0; i < n; ++i) ok[i] = b.dense[i] >= 0;
  FinishBlock(p, n, level, reinterpret_cast<const uint32_t*>(b.dense), ok, out);
}

// Pass 1: directions, the arithmetic of FastPrepareImpl (double
// normalisation, rounded to float), 8 points per step: 24 doubles in three
// loads, de-interleaved by two-source permutes. okm: lanes with a direction.
__attribute__((target("avx512f,avx2,fma"))) void Locator::Avx512Directions(const glm::dvec3* p, int n,
                                                                            Avx512Lanes* b) {
  const int groups = (n + 15) / 16;
  const __m512i ix1 = _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), ix2 = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13);
  const __m512i iy1 = _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0), iy2 = _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14);
  const __m512i iz1 = _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0), iz2 = _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15);
  alignas(64) static const double tmp_zero[24] = {};
  for (int g = 0; g < 2 * groups; ++g) {
    const int cnt = std::clamp(n - 8 * g, 0, 8);
    const double* src = tmp_zero;
    alignas(64) double tmp[24];
    if (cnt == 8) {
      src = &p[8 * g].x;
    } else if (cnt > 0) {
      std::memset(tmp, 0, sizeof(tmp));
      std::memcpy(tmp, &p[8 * g].x, sizeof(double) * 3 * cnt);
      src = tmp;
    }
    const __m512d a = _mm512_loadu_pd(src), bb = _mm512_loadu_pd(src + 8), c = _mm512_loadu_pd(src + 16);
    const __m512d x = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a, ix1, bb), ix2, c);
    const __m512d y = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a, iy1, bb), iy2, c);
    const __m512d z = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a, iz1, bb), iz2, c);
    const __m512d n2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(x, x), _mm512_mul_pd(y, y)), _mm512_mul_pd(z, z));
    const __mmask8 v = _mm512_cmp_pd_mask(n2, _mm512_set1_pd(1e-200), _CMP_GE_OQ) &
                       _mm512_cmp_pd_mask(n2, _mm512_set1_pd(1e200), _CMP_LE_OQ) &
                       static_cast<__mmask8>((1u << cnt) - 1);
    // 1 / sqrt(n2): the 14-bit estimate and two Newton steps (relative
    // error < 1e-15, far inside the direction's 1.2e-7 bound: the float
    // rounding, 6e-8 a component, dominates).
    __m512d s = _mm512_rsqrt14_pd(_mm512_maskz_mov_pd(v, n2));
    const __m512d half_n2 = _mm512_mul_pd(_mm512_set1_pd(0.5), n2), three_halves = _mm512_set1_pd(1.5);
    s = _mm512_mul_pd(s, _mm512_fnmadd_pd(half_n2, _mm512_mul_pd(s, s), three_halves));
    s = _mm512_mul_pd(s, _mm512_fnmadd_pd(half_n2, _mm512_mul_pd(s, s), three_halves));
    _mm256_store_ps(b->ux + 8 * g, _mm512_cvtpd_ps(_mm512_maskz_mul_pd(v, x, s)));
    _mm256_store_ps(b->uy + 8 * g, _mm512_cvtpd_ps(_mm512_maskz_mul_pd(v, y, s)));
    _mm256_store_ps(b->uz + 8 * g, _mm512_cvtpd_ps(_mm512_maskz_mul_pd(v, z, s)));
    if (g & 1) b->okm[g / 2] = static_cast<__mmask16>(b->okm[g / 2] | (v << 8));
    else b->okm[g / 2] = v;
  }
}

// Pass 2: fine-grid rows (gathered), cells (gathered), the start entries
// decoded: a lane whose start is the query level is answered, one above it
// is queued for the descent, a candidate-face lane takes the listed top
// face robustly containing it (scalar, rare) and is queued at level 0.
__attribute__((target("avx512f,avx2,fma"))) void Locator::Avx512Cells(int n, int level, Avx512Lanes* b) const {
  const int groups = (n + 15) / 16;
  const bool big_cells = fast_cells_.size() * sizeof(uint32_t) > kPrefetchBytes;
  const __m512i vlevel = _mm512_set1_epi32(level);
  const __m512 vgf = _mm512_set1_ps(static_cast<float>(GF));
  const __m512i abs_i = _mm512_set1_epi32(0x7FFFFFFF);
  const int* rows = reinterpret_cast<const int*>(fast_rows_.data());
  static_assert(sizeof(FastRow) == 8, "FastRow gathered as two 32-bit words");
  const __m512i vcpo = _mm512_set1_epi32(fast_cells_per_octant_);
  __m512i cellv[Avx512Lanes::kGroups];
  for (int g = 0; g < groups; ++g) {
    const __m512 x = _mm512_load_ps(b->ux + 16 * g), y = _mm512_load_ps(b->uy + 16 * g), z = _mm512_load_ps(b->uz + 16 * g);
    const __m512 ax = _mm512_mul_ps(_mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(x), abs_i)), vgf);
    const __m512 ay = _mm512_mul_ps(_mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(y), abs_i)), vgf);
    const __m512 az = _mm512_mul_ps(_mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(z), abs_i)), vgf);
    __mmask16 ok = b->okm[g] & _mm512_cmp_ps_mask(ax, vgf, _CMP_LT_OQ) & _mm512_cmp_ps_mask(ay, vgf, _CMP_LT_OQ) &
                   _mm512_cmp_ps_mask(az, vgf, _CMP_LT_OQ);
    const __m512i row = _mm512_add_epi32(_mm512_mullo_epi32(_mm512_cvttps_epi32(ax), _mm512_set1_epi32(GF)),
                                         _mm512_cvttps_epi32(ay));
    const __m512i zc = _mm512_cvttps_epi32(az);
    const __m512i st = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), ok, row, rows, 8);
    const __m512i fl = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), ok, row, rows + 1, 8);
    const __m512i fz = _mm512_srai_epi32(_mm512_slli_epi32(fl, 16), 16), lz = _mm512_srai_epi32(fl, 16);
    ok &= _mm512_cmp_epi32_mask(zc, fz, _MM_CMPINT_NLT) & _mm512_cmp_epi32_mask(zc, lz, _MM_CMPINT_LE);
    const __m512i sx = _mm512_srli_epi32(_mm512_castps_si512(x), 31);
    const __m512i sy = _mm512_srli_epi32(_mm512_castps_si512(y), 31);
    const __m512i sz = _mm512_srli_epi32(_mm512_castps_si512(z), 31);
    const __m512i oct = _mm512_or_si512(sx, _mm512_or_si512(_mm512_slli_epi32(sy, 1), _mm512_slli_epi32(sz, 2)));
    cellv[g] = _mm512_add_epi32(_mm512_add_epi32(_mm512_mullo_epi32(oct, vcpo), st), _mm512_sub_epi32(zc, fz));
    b->okm[g] = ok;
    if (big_cells) {  // the cells' loads start now; the gathers below find them in flight
      alignas(64) int32_t ci[16];
      _mm512_store_si512(ci, cellv[g]);
      for (unsigned m = ok; m; m &= m - 1) __builtin_prefetch(&fast_cells_[ci[__builtin_ctz(m)]]);
    }
  }
  const int* cells = reinterpret_cast<const int*>(fast_cells_.data());
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  int q = 0;
  alignas(64) uint32_t entry[kAvx512Block];
  __mmask16 cand[Avx512Lanes::kGroups];
  for (int g = 0; g < groups; ++g) {
    const __mmask16 ok = b->okm[g];
    const __m512i e = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), ok, cellv[g], cells, 4);
    _mm512_store_si512(entry + 16 * g, e);
    cand[g] = _mm512_mask_test_epi32_mask(ok, e, _mm512_set1_epi32(static_cast<int>(0x80000000u)));
    const __m512i k = _mm512_srli_epi32(e, 24);
    const __m512i sh = _mm512_slli_epi32(_mm512_max_epi32(_mm512_sub_epi32(k, vlevel), _mm512_setzero_si512()), 1);
    const __m512i d = _mm512_srlv_epi32(_mm512_and_si512(e, _mm512_set1_epi32(0xFFFFFF)), sh);
    const __m512i kk = _mm512_min_epi32(k, vlevel);
    const __mmask16 plain = ok & static_cast<__mmask16>(~cand[g]);
    const __mmask16 done = plain & _mm512_cmp_epi32_mask(kk, vlevel, _MM_CMPINT_EQ);
    _mm512_store_si512(b->dense + 16 * g, _mm512_mask_mov_epi32(_mm512_set1_epi32(-1), done, d));
    const __mmask16 go = plain & static_cast<__mmask16>(~done);
    _mm512_storeu_si512(b->qi + q, _mm512_maskz_compress_epi32(go, _mm512_add_epi32(iota, _mm512_set1_epi32(16 * g))));
    _mm512_storeu_si512(b->qk + q, _mm512_maskz_compress_epi32(go, kk));
    _mm512_storeu_si512(b->qd + q, _mm512_maskz_compress_epi32(go, d));
    _mm512_storeu_ps(b->qx + q, _mm512_maskz_compress_ps(go, _mm512_load_ps(b->ux + 16 * g)));
    _mm512_storeu_ps(b->qy + q, _mm512_maskz_compress_ps(go, _mm512_load_ps(b->uy + 16 * g)));
    _mm512_storeu_ps(b->qz + q, _mm512_maskz_compress_ps(go, _mm512_load_ps(b->uz + 16 * g)));
    q += __builtin_popcount(go);
  }
  for (int g = 0; g < groups; ++g) {
    for (unsigned m = cand[g]; m; m &= m - 1) {
      const int i = 16 * g + __builtin_ctz(m);
      const uint8_t* f = &fast_faces_[entry[i] & 0xFFFF];
      const int cnt = static_cast<int>((entry[i] >> 16) & 0xFF);
      int j = 0;
      while (j < cnt && !RobustInside(&own_[0][f[j]].x[0], b->ux[i], b->uy[i], b->uz[i])) ++j;
      if (j == cnt) continue;  // undecided: Locate
      if (level == 0) {
        b->dense[i] = f[j];
        continue;
      }
      b->qi[q] = i;
      b->qk[q] = 0;
      b->qd[q] = f[j];
      b->qx[q] = b->ux[i];
      b->qy[q] = b->uy[i];
      b->qz[q] = b->uz[i];
      ++q;
    }
  }
  b->queued = q;
  if (sym_) Avx512FaceStarts(level, b);
}

// Symmetric descent: each queued point rotated into face 0's frame by its
// top face's R_f^T (the face: the start's dense index >> 2 * level), then
// its start replaced by the face grid's where that is deeper; points whose
// start reaches the query level are answered, the others stay queued (the
// queue compacted in place).
__attribute__((target("avx512f,avx2,fma"))) void Locator::Avx512FaceStarts(int level, Avx512Lanes* b) const {
  const int q = b->queued;
  const float* rotc = rot_cols_.data();
  const int* grid = reinterpret_cast<const int*>(face_grid_.data());  // 16-bit entries, gathered as 32
  const __m512 fc[3] = {_mm512_set1_ps(face_frame_[0]), _mm512_set1_ps(face_frame_[1]), _mm512_set1_ps(face_frame_[2])};
  const __m512 f1[3] = {_mm512_set1_ps(face_frame_[3]), _mm512_set1_ps(face_frame_[4]), _mm512_set1_ps(face_frame_[5])};
  const __m512 f2[3] = {_mm512_set1_ps(face_frame_[6]), _mm512_set1_ps(face_frame_[7]), _mm512_set1_ps(face_frame_[8])};
  const __m512 a0 = _mm512_set1_ps(grid_a0_), b0 = _mm512_set1_ps(grid_b0_), ih = _mm512_set1_ps(grid_inv_h_);
  const __m512 gn = _mm512_set1_ps(static_cast<float>(kFaceGrid)), zero = _mm512_setzero_ps();
  const __m512i vlevel = _mm512_set1_epi32(level);
  int w = 0;
  for (int j = 0; j < q; j += 16) {
    const __mmask16 m = static_cast<__mmask16>(q - j >= 16 ? 0xFFFFu : (1u << (q - j)) - 1);
    const __m512i k = _mm512_maskz_loadu_epi32(m, b->qk + j), d = _mm512_maskz_loadu_epi32(m, b->qd + j);
    const __m512i qi = _mm512_maskz_loadu_epi32(m, b->qi + j);
    const __m512i face = _mm512_srlv_epi32(d, _mm512_slli_epi32(k, 1));
    const __m512 x = _mm512_loadu_ps(b->qx + j), y = _mm512_loadu_ps(b->qy + j), z = _mm512_loadu_ps(b->qz + j);
    // The face's matrix entries by permutes of the 64-entry columns of rotc
    // (faces < 64), not gathers.
    const __mmask16 hi = _mm512_test_epi32_mask(face, _mm512_set1_epi32(32));
    __m512 r[9];
    for (int e = 0; e < 9; ++e) {
      const float* col = rotc + 64 * e;
      const __m512 lo = _mm512_permutex2var_ps(_mm512_loadu_ps(col), face, _mm512_loadu_ps(col + 16));
      const __m512 up = _mm512_permutex2var_ps(_mm512_loadu_ps(col + 32), face, _mm512_loadu_ps(col + 48));
      r[e] = _mm512_mask_blend_ps(hi, lo, up);
    }
    __m512 u[3];
    for (int i = 0; i < 3; ++i)
      u[i] = _mm512_fmadd_ps(z, r[3 * i + 2], _mm512_fmadd_ps(y, r[3 * i + 1], _mm512_mul_ps(x, r[3 * i])));
    // Gnomonic coordinates in face 0's frame, the grid cell, its entry.
#define LF_DOT3(f) _mm512_fmadd_ps(u[2], f[2], _mm512_fmadd_ps(u[1], f[1], _mm512_mul_ps(u[0], f[0])))
    const __m512 vc = LF_DOT3(fc);
    const __m512 inv = _mm512_div_ps(_mm512_set1_ps(1.0f), vc);
    const __m512 ga = _mm512_mul_ps(_mm512_sub_ps(_mm512_mul_ps(LF_DOT3(f1), inv), a0), ih);
    const __m512 gb = _mm512_mul_ps(_mm512_sub_ps(_mm512_mul_ps(LF_DOT3(f2), inv), b0), ih);
#undef LF_DOT3
    const __mmask16 in = m & _mm512_cmp_ps_mask(vc, _mm512_set1_ps(0.5f), _CMP_GT_OQ) &
                         _mm512_cmp_ps_mask(ga, zero, _CMP_GE_OQ) & _mm512_cmp_ps_mask(ga, gn, _CMP_LT_OQ) &
                         _mm512_cmp_ps_mask(gb, zero, _CMP_GE_OQ) & _mm512_cmp_ps_mask(gb, gn, _CMP_LT_OQ);
    const __m512i cell = _mm512_add_epi32(_mm512_mullo_epi32(_mm512_cvttps_epi32(gb), _mm512_set1_epi32(kFaceGrid)),
                                          _mm512_cvttps_epi32(ga));
    const __m512i e = _mm512_and_si512(_mm512_mask_i32gather_epi32(_mm512_setzero_si512(), in, cell, grid, 2),
                                       _mm512_set1_epi32(0xFFFF));
    const __m512i k2 = _mm512_srli_epi32(e, 12);
    const __mmask16 deeper = in & _mm512_cmp_epi32_mask(k2, k, _MM_CMPINT_GT);
    const __m512i k2c = _mm512_min_epi32(k2, vlevel);
    const __m512i l2 = _mm512_srlv_epi32(_mm512_and_si512(e, _mm512_set1_epi32(0xFFF)),
                                         _mm512_slli_epi32(_mm512_sub_epi32(k2, k2c), 1));
    const __m512i nk = _mm512_mask_mov_epi32(k, deeper, k2c);
    const __m512i nd = _mm512_mask_mov_epi32(
        d, deeper, _mm512_or_si512(_mm512_sllv_epi32(face, _mm512_slli_epi32(k2c, 1)), l2));
    const __mmask16 done = m & _mm512_cmp_epi32_mask(nk, vlevel, _MM_CMPINT_EQ);
    if (done) _mm512_mask_i32scatter_epi32(b->dense, done, qi, nd, 4);
    const __mmask16 keep = m & static_cast<__mmask16>(~done);
    _mm512_storeu_si512(b->qi + w, _mm512_maskz_compress_epi32(keep, qi));
    _mm512_storeu_si512(b->qk + w, _mm512_maskz_compress_epi32(keep, nk));
    _mm512_storeu_si512(b->qd + w, _mm512_maskz_compress_epi32(keep, nd));
    _mm512_storeu_ps(b->qx + w, _mm512_maskz_compress_ps(keep, u[0]));
    _mm512_storeu_ps(b->qy + w, _mm512_maskz_compress_ps(keep, u[1]));
    _mm512_storeu_ps(b->qz + w, _mm512_maskz_compress_ps(keep, u[2]));
    w += __builtin_popcount(keep);
  }
  b->queued = w;
}

// Pass 3: the descent. Each lane carries its own point, level and dense
// index; a step gathers the lane's centre-plane entry (9 floats at
// 9 * (table offset of its level + dense)), takes the 3 dots (one multiply,
// two FMAs), the slot from the sign mask through a 16-entry permute and
// drops lanes within the float bound. A lane that reaches the query level
// (or fails) writes its answer (scatter) and takes the next queued point
// (expand), so the gathers run with full lanes until the queue drains.
// Four streams of 16 lanes are interleaved so their gathers overlap.
__attribute__((target("avx512f,avx2,fma"))) void Locator::Avx512Descend(int level, Avx512Lanes* b) const {
  constexpr int kStreams = 4;
  const int queued = b->queued;
  if (queued == 0) return;
  const float* base = &fast_tables_[0].x[0];
  alignas(64) int32_t off[16] = {};
  int first_big = level;  // levels >= first_big have tables beyond L2: prefetched
  for (int k = 0; k < fast_levels_; ++k) {
    off[k] = static_cast<int32_t>(centre_[k] - fast_tables_.data());
    if (first_big == level && k < level &&
        (static_cast<size_t>(TopFaces(g_)) << (2 * k)) * sizeof(FPlanes) > kPrefetchBytes)
      first_big = k;
  }
  // Symmetric descent: every lane reads face 0's entries (the index below
  // the face bits); those tables stay in L2, so nothing is prefetched.
  alignas(64) int32_t low[16];
  for (int k = 0; k < 16; ++k) low[k] = sym_ ? static_cast<int32_t>((1u << (2 * std::min(k, 15))) - 1) : -1;
  if (sym_) first_big = level;
  const __m512i offv = _mm512_load_si512(off), lowv = _mm512_load_si512(low);
  const __m512i vlevel = _mm512_set1_epi32(level), vbig = _mm512_set1_epi32(first_big);
  const __m512i nine = _mm512_set1_epi32(9), one = _mm512_set1_epi32(1), two = _mm512_set1_epi32(2),
                four = _mm512_set1_epi32(4), minus1 = _mm512_set1_epi32(-1);
  const __m512i abs_i = _mm512_set1_epi32(0x7FFFFFFF);
  const __m512 bound = _mm512_set1_ps(sym_ ? kRotBound : kFastBound), zero = _mm512_setzero_ps();
  const __m512i lut = _mm512_setr_epi32(0, 1, 2, 1, 3, 1, 2, 1, 0, 1, 2, 1, 3, 1, 2, 1);
  __m512 vx[kStreams], vy[kStreams], vz[kStreams];
  __m512i vk[kStreams], vd[kStreams], vi[kStreams];
  __mmask16 act[kStreams];
  int head = 0;
  // Fills the free lanes `freem` of stream s from the queue; returns the
  // lanes filled.
#define LF_REFILL(s, freem, filled)                                                     \
  do {                                                                                  \
    const int rem = queued - head;                                                      \
    unsigned fill = (freem) & 0xFFFFu;                                                  \
    if (rem <= 0) fill = 0;                                                             \
    while (__builtin_popcount(fill) > rem) fill &= ~(1u << (31 - __builtin_clz(fill))); \
    const __mmask16 f = static_cast<__mmask16>(fill);                                   \
    if (f) {                                                                            \
      vx[s] = _mm512_mask_expand_ps(vx[s], f, _mm512_loadu_ps(b->qx + head));           \
      vy[s] = _mm512_mask_expand_ps(vy[s], f, _mm512_loadu_ps(b->qy + head));           \
      vz[s] = _mm512_mask_expand_ps(vz[s], f, _mm512_loadu_ps(b->qz + head));           \
      vk[s] = _mm512_mask_expand_epi32(vk[s], f, _mm512_loadu_si512(b->qk + head));     \
      vd[s] = _mm512_mask_expand_epi32(vd[s], f, _mm512_loadu_si512(b->qd + head));     \
      vi[s] = _mm512_mask_expand_epi32(vi[s], f, _mm512_loadu_si512(b->qi + head));     \
      head += __builtin_popcount(fill);                                                 \
    }                                                                                   \
    filled = f;                                                                         \
  } while (0)
  for (int s = 0; s < kStreams; ++s) {
    vx[s] = vy[s] = vz[s] = zero;
    vk[s] = vd[s] = vi[s] = _mm512_setzero_si512();
    LF_REFILL(s, 0xFFFFu, act[s]);
  }
  for (bool any = true; any;) {
    any = false;
    for (int s = 0; s < kStreams; ++s) {
      const __mmask16 m = act[s];
      if (!m) continue;
      const __m512i idx = _mm512_mullo_epi32(
          _mm512_add_epi32(_mm512_permutexvar_epi32(vk[s], offv),
                           _mm512_and_si512(vd[s], _mm512_permutexvar_epi32(vk[s], lowv))),
          nine);
#define LF_GAT(j) _mm512_mask_i32gather_ps(zero, m, idx, base + (j), 4)
      const __m512 d0 = _mm512_fmadd_ps(vz[s], LF_GAT(6), _mm512_fmadd_ps(vy[s], LF_GAT(3), _mm512_mul_ps(vx[s], LF_GAT(0))));
      const __m512 d1 = _mm512_fmadd_ps(vz[s], LF_GAT(7), _mm512_fmadd_ps(vy[s], LF_GAT(4), _mm512_mul_ps(vx[s], LF_GAT(1))));
      const __m512 d2 = _mm512_fmadd_ps(vz[s], LF_GAT(8), _mm512_fmadd_ps(vy[s], LF_GAT(5), _mm512_mul_ps(vx[s], LF_GAT(2))));
#undef LF_GAT
#define LF_NEAR(d) \
  _mm512_cmp_ps_mask(_mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(d), abs_i)), bound, _CMP_LE_OQ)
      const __mmask16 bad = m & (LF_NEAR(d0) | LF_NEAR(d1) | LF_NEAR(d2));
#undef LF_NEAR
      const __m512i neg = _mm512_or_si512(
          _mm512_maskz_mov_epi32(_mm512_cmp_ps_mask(d0, zero, _CMP_LT_OQ), one),
          _mm512_or_si512(_mm512_maskz_mov_epi32(_mm512_cmp_ps_mask(d1, zero, _CMP_LT_OQ), two),
                          _mm512_maskz_mov_epi32(_mm512_cmp_ps_mask(d2, zero, _CMP_LT_OQ), four)));
      vd[s] = _mm512_mask_add_epi32(vd[s], m, _mm512_slli_epi32(vd[s], 2), _mm512_permutexvar_epi32(neg, lut));
      vk[s] = _mm512_mask_add_epi32(vk[s], m, vk[s], one);
      const __mmask16 done = bad | (m & _mm512_cmp_epi32_mask(vk[s], vlevel, _MM_CMPINT_EQ));
      __mmask16 live = m;
      if (done) {
        _mm512_mask_i32scatter_epi32(b->dense, done, vi[s], _mm512_mask_mov_epi32(vd[s], bad, minus1), 4);
        live = static_cast<__mmask16>(m & ~done);
        __mmask16 filled;
        LF_REFILL(s, ~static_cast<unsigned>(live), filled);
        live |= filled;
      }
      act[s] = live;
      any |= live != 0;
      // The next entries of lanes on the tables beyond L2, used after the
      // other streams' turns.
      const __mmask16 pf = live & _mm512_cmp_epi32_mask(vk[s], vbig, _MM_CMPINT_NLT);
      if (pf) {
        alignas(64) int32_t qi[16];
        _mm512_store_si512(
            qi, _mm512_mullo_epi32(_mm512_add_epi32(_mm512_permutexvar_epi32(vk[s], offv), vd[s]), nine));
        for (unsigned bits = pf; bits; bits &= bits - 1) {
          const char* q = reinterpret_cast<const char*>(base + qi[__builtin_ctz(bits)]);
          __builtin_prefetch(q);
          __builtin_prefetch(q + sizeof(FPlanes) - 1);
        }
      }
    }
  }
#undef LF_REFILL
}
#pragma GCC diagnostic pop
#else
void Locator::LocateBlockAvx512(const glm::dvec3* p, int n, int level, PatchId* out) const {
  for (int b = 0; b < n; b += kBatchBlock) LocateBlock(p + b, std::min(kBatchBlock, n - b), level, out + b, false);
}
void Locator::DirectionsAvx2(const glm::dvec3*, int, float*, float*, float*, uint8_t*) {}  // not called
void Locator::DescendLanesAvx2(const float* ux, const float* uy, const float* uz, const int32_t* start,
                               uint32_t* dense, uint8_t* ok, int n, int level) const {
  DescendLanesScalar(ux, uy, uz, start, dense, ok, n, level);
}
#endif

size_t Locator::table_bytes() const {
  size_t b = cells_.size() * sizeof(uint32_t) + candidate_faces_.size() + row_start_.size() * 8;
  for (auto& t : mids_) b += t.size() * sizeof(Corners);
  for (auto& t : corners_) b += t.size() * sizeof(Corners);
  b += fast_tables_.size() * sizeof(FPlanes) + fast_rows_.size() * sizeof(FastRow) +
       fast_cells_.size() * sizeof(uint32_t) + fast_faces_.size();
  return b;
}

PatchId Locator::TopFaceExact(const Direction& d, const uint8_t* faces, int count) const {
  const int all = TopFaces(g_);
  for (int i = 0; i < (faces ? count : all); ++i) {
    int f = faces ? faces[i] : i;
    const Corners& c = top_corners_[f];
    if (Orient(d, top_planes_[3 * f], c[1], c[2]) > 0 && Orient(d, top_planes_[3 * f + 1], c[2], c[0]) > 0 &&
        Orient(d, top_planes_[3 * f + 2], c[0], c[1]) > 0)
      return PatchId::FromFace(f);
  }
  if (faces) return TopFaceExact(d, nullptr, 0);
  return PatchId::None();  // unreachable for a valid direction (partition)
}

int Locator::CellOf(const glm::dvec3& p) const {
  glm::dvec3 u = Normalize(p);
  int x = std::min(static_cast<int>(std::abs(u.x) * G), G - 1);
  int y = std::min(static_cast<int>(std::abs(u.y) * G), G - 1);
  int z = std::min(static_cast<int>(std::abs(u.z) * G), G - 1);
  int row = x * G + y;
  int fz = first_z_[row];
  if (fz < 0) return -1;
  z = std::clamp(z, fz, static_cast<int>(last_z_[row]));
  int oct = (std::signbit(p.x) ? 1 : 0) | (std::signbit(p.y) ? 2 : 0) | (std::signbit(p.z) ? 4 : 0);
  return oct * cells_per_octant_ + row_start_[row] + (z - fz);
}

Corners Locator::CornersOf(PatchId id) const {
  int l = id.level();
  if (l <= cell_level_) return corners_[l][id.Dense()];
  PatchId a = id.Ancestor(cell_level_);
  Corners c = corners_[cell_level_][a.Dense()];
  uint64_t dense = a.Dense();
  for (int k = cell_level_; k < l; ++k) {
    int slot = id.SlotAtDepth(k + 1);
    Corners m = k < table_levels_ ? mids_[k][dense] : Mids(c);
    c = Select(c, m, slot);
    dense = 4 * dense + slot;
  }
  return c;
}

PatchId Locator::Descend(const Direction& d, PatchId id, Corners c, int unknown, int level) const {
  if (id.is_none()) return id;
  if (unknown < 0) {  // corners not given: id is a top-level face
    c = top_corners_[id.face()];
    unknown = 0;
  }
  uint64_t dense = id.Dense();
  uint64_t q = id.index();
  for (int k = id.level(); k < level; ++k) {
    if (k + 1 < table_levels_ && k + 1 < level) {  // the next level's 4 candidates
      const char* next = reinterpret_cast<const char*>(&mids_[k + 1][4 * dense]);
      for (int b = 0; b < 4 * static_cast<int>(sizeof(Corners)); b += 64) __builtin_prefetch(next + b);
    }
    Corners m = k < table_levels_ ? mids_[k][dense] : Mids(c);
    int slot;
    if (Orient(d, m[1], m[2]) < 0) slot = 1;
    else if (Orient(d, m[2], m[0]) < 0) slot = 2;
    else if (Orient(d, m[0], m[1]) < 0) slot = 3;
    else slot = 0;
    c = Select(c, m, slot);
    unknown = slot == 0 ? 0 : (7 & ~(1 << (slot - 1)));
    dense = 4 * dense + slot;
    q = 4 * q + 1 + slot;
  }
  PatchId out = PatchId::FromFaceIndex(id.face(), q);
  for (int k = 0; k < 3; ++k) {
    if ((unknown >> k) & 1) {
      if (Orient(d, c[(k + 1) % 3], c[(k + 2) % 3]) < 0) return Walk(d, out, k);
    }
  }
  return out;
}

PatchId Locator::Walk(const Direction& d, PatchId id, int failed) const {
  for (int step = 0; step < 64; ++step) {
    id = Neighbour(g_, id, failed);
    Corners c = CornersOf(id);
    failed = -1;
    for (int k = 0; k < 3 && failed < 0; ++k)
      if (Orient(d, c[(k + 1) % 3], c[(k + 2) % 3]) < 0) failed = k;
    if (failed < 0) return id;
  }
  // Not reached in practice; fall back to the full search from the top.
  return Descend(d, TopFaceExact(d, nullptr, 0), Corners{}, -1, id.level());
}

PatchId Locator::Locate(const Direction& d, int level) const {
  int cell = CellOf(d.p);
  if (cell < 0) return Descend(d, TopFaceExact(d, nullptr, 0), Corners{}, -1, level);
  uint32_t e = cells_[cell];
  if (e & 0x80000000u) {
    PatchId top = TopFaceExact(d, &candidate_faces_[e & 0xFFFF], (e >> 16) & 0xFF);
    return Descend(d, top, Corners{}, -1, level);
  }
  PatchId s(e);
  if (s.level() > level) s = s.Ancestor(level);
  return Descend(d, s, corners_[s.level()][s.Dense()], 7, level);
}

PatchId Locator::Locate(const glm::dvec3& p, int level) const {
  if (level < 0 || level > max_level_) return PatchId::None();
  FastDir u;
  uint32_t dense;
  // Deeper than the float tables the exact descent from the cell is cheaper
  // than the float descent followed by CornersOf.
  if (level <= fast_levels_ && FastPrepareImpl(p, &u.x)) {
    const int k = FastLocateRobust(u, level, &dense);
    if (k == level) return PatchId::FromDense(level, dense);
    if (k >= 0) return ExactFrom(p, k, dense, level);
  }
  auto d = PrepareDirection(p);
  if (!d) return PatchId::None();
  return Locate(*d, level);
}

bool Locator::CoherentFast(const FastDir& u, int lv, uint32_t last, uint32_t* dense) const {
  // The parent of the last answer, then its grandparent: robustly inside it
  // (own edge planes, float bound) -> descend from there (see locator.h).
  for (int up = 1; up <= kHintLevelsUp && up <= lv; ++up) {
    const int k = lv - up;
    const uint32_t a = last >> (2 * up);
    if (RobustInside(&own_[k][a].x[0], u.x, u.y, u.z)) {
      *dense = a;
      return FastDescend(u, k, dense, lv);
    }
  }
  return false;
}

PatchId Locator::LocateWithHint(const glm::dvec3& p, int level, Hint* hint) const {
  if (level < 0 || level > max_level_) return PatchId::None();
  FastDir u;
  if (FastPrepareImpl(p, &u.x)) {
    const int lv = std::min(level, fast_levels_);
    uint32_t dense;
    int k = -1;
    if (hint->fast_query_level == level && CoherentFast(u, lv, hint->fast_dense, &dense)) k = lv;
    if (k != lv) k = FastLocateRobust(u, lv, &dense);
    if (k == lv) {
      hint->fast_dense = dense;
      hint->fast_query_level = static_cast<int8_t>(level);
      return FinishFast(p, lv, dense, level);
    }
    if (k >= 0) return ExactFrom(p, k, dense, level);
  }
  auto d = PrepareDirection(p);
  if (!d) return PatchId::None();
  auto in_hint = [&](const HintEntry& h) {
    const Corners& c = h.corners;
    return h.id.level() == level && Orient(*d, h.planes[0], c[1], c[2]) > 0 && Orient(*d, h.planes[1], c[2], c[0]) > 0 &&
           Orient(*d, h.planes[2], c[0], c[1]) > 0;
  };
  if (!hint->id.is_none() && in_hint(*hint)) return hint->id;
  if (!hint->second.id.is_none() && in_hint(hint->second)) {
    std::swap(hint->id, hint->second.id);
    std::swap(hint->corners, hint->second.corners);
    std::swap(hint->planes, hint->second.planes);
    return hint->id;
  }
  PatchId id = Locate(*d, level);
  hint->second.id = hint->id;
  hint->second.corners = hint->corners;
  hint->second.planes = hint->planes;
  hint->id = id;
  hint->corners = CornersOf(id);
  for (int k = 0; k < 3; ++k) hint->planes[k] = MakeEdgePlane(hint->corners[(k + 1) % 3], hint->corners[(k + 2) % 3]);
  return id;
}

bool Locator::Contains(const glm::dvec3& p, PatchId id) const {
  auto d = PrepareDirection(p);
  if (!d || !id.IsValid(TopFaces(g_)) || id.level() > max_level_) return false;
  return Inside(*d, CornersOf(id));
}

PatchId Locator::LocateBruteForce(const glm::dvec3& p, int level) const {
  if (level < 0 || level > max_level_) return PatchId::None();
  auto d = PrepareDirection(p);
  if (!d) return PatchId::None();
  const glm::dvec3 u = Normalize(d->p);
  auto near = [&](const Corners& c) {
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3& a = c[(k + 1) % 3];
      glm::dvec3 n = glm::cross(a, c[(k + 2) % 3] - a);  // accurate for tiny patches
      if (glm::dot(u, n) < -1e-12 * glm::length(n)) return false;
    }
    return true;
  };
  constexpr int kCap = 64;
  std::array<PatchId, kCap> ids, next_ids;
  std::array<Corners, kCap> cs, next_cs;
  int n = 0;
  for (int f = 0; f < TopFaces(g_); ++f) {
    const Corners& c = TopCorners(g_, f);
    if (near(c) && n < kCap) {
      ids[n] = PatchId::FromFace(f);
      cs[n++] = c;
    }
  }
  for (int k = 0; k < level; ++k) {
    int m = 0;
    for (int i = 0; i < n; ++i) {
      auto ch = ChildCorners(cs[i]);
      for (int s = 0; s < 4; ++s)
        if (near(ch[s]) && m < kCap) {
          next_ids[m] = ids[i].Child(s);
          next_cs[m++] = ch[s];
        }
    }
    ids = next_ids;
    cs = next_cs;
    n = m;
  }
  PatchId found = PatchId::None();
  int hits = 0;
  for (int i = 0; i < n; ++i)
    if (Inside(*d, cs[i])) {
      if (hits++ == 0) found = ids[i];
    }
  return hits == 1 ? found : PatchId::None();
}

std::shared_ptr<const Locator> SharedLocator(Generator g, int max_level) {
  static std::mutex mu;
  static std::map<std::pair<int, int>, std::weak_ptr<const Locator>> cache;
  // Built under the lock: a second caller for the same key waits for the
  // first's tables instead of building its own.
  std::lock_guard<std::mutex> lock(mu);
  auto& slot = cache[{static_cast<int>(g), max_level}];
  if (auto held = slot.lock()) return held;
  auto made = std::make_shared<const Locator>(g, max_level);
  slot = made;
  return made;
}

}  // namespace lf::geometry
