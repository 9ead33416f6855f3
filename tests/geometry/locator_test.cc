// Point to patch: fast == brute force, the point lies in the returned patch
// (exact predicates), exactly one patch contains each point, extremes.
#include "common/geometry/locator.h"

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "common/util/parallel.h"
#include "tests/geometry/static_locator.h"

namespace lf::geometry {
namespace {

const Locator& Loc(Generator g) { return StaticLocator<kMaxLevel>(g); }

// Checks one point at one level; returns a message or "".
std::string Check(Generator g, const glm::dvec3& p, int level) {
  const Locator& loc = Loc(g);
  PatchId fast = loc.Locate(p, level);
  PatchId brute = loc.LocateBruteForce(p, level);
  if (fast.is_none() || brute.is_none() || fast != brute || fast.level() != level)
    return "fast " + std::to_string(fast.id()) + " brute " + std::to_string(brute.id());
  if (!loc.Contains(p, fast)) return "not inside the returned patch";
  return "";
}

// Exactly one of the patches around the returned patch's corners contains p.
std::string CheckUnique(Generator g, const glm::dvec3& p, int level) {
  const Locator& loc = Loc(g);
  PatchId id = loc.Locate(p, level);
  int containing = 0;
  std::vector<PatchId> seen;
  for (VertexId v : PatchVertices(g, id)) {
    std::array<PatchId, kMaxValence> around;
    int n = PatchesAroundVertex(g, v, &around);
    for (int i = 0; i < n; ++i) {
      if (std::find(seen.begin(), seen.end(), around[i]) != seen.end()) continue;
      seen.push_back(around[i]);
      containing += loc.Contains(p, around[i]);
    }
  }
  return containing == 1 ? "" : "contained in " + std::to_string(containing) + " patches";
}

class RandomPoints : public ::testing::TestWithParam<std::tuple<Generator, int>> {};

TEST_P(RandomPoints, FastEqualsBruteForceAndInside) {
  // Plain variables, not a structured binding: the lambda below captures them (clang 14).
  const auto g = std::get<0>(GetParam());
  const auto level = std::get<1>(GetParam());
  constexpr int64_t kPoints = 1'000'000;
  std::atomic<int64_t> failures{0};
  std::atomic<int64_t> not_nested{0};
  std::string first;
  std::mutex mu;
  ParallelForBlocks(kPoints, 1 << 14, 0, [&](int64_t b, int64_t e) {
    std::mt19937_64 rng(1234567 + 977 * level + static_cast<int>(g) * 31 + b);
    std::normal_distribution<double> nd;
    for (int64_t i = b; i < e; ++i) {
      glm::dvec3 p(nd(rng), nd(rng), nd(rng));
      // Every point: exactly inside the returned patch; every 4th point (250,000
      // per level) also against the brute force (which costs ~2 us a point).
      std::string m;
      if (i % 4 == 0) {
        m = Check(g, p, level);
      } else if (!Loc(g).Contains(p, Loc(g).Locate(p, level))) {
        m = "not inside the returned patch";
      }
      if (!m.empty()) {
        if (failures.fetch_add(1) == 0) {
          std::lock_guard<std::mutex> lock(mu);
          first = m;
        }
      }
      if (level > 0 && Loc(g).Locate(p, level).Parent() != Loc(g).Locate(p, level - 1)) not_nested.fetch_add(1);
    }
  });
  EXPECT_EQ(failures.load(), 0) << first;
  // The hierarchy nests except for points within ~1e-16 rad of an edge.
  EXPECT_LE(not_nested.load(), 2);
}

INSTANTIATE_TEST_SUITE_P(Levels0To8, RandomPoints,
                         ::testing::Combine(::testing::Values(Generator::k2SP, Generator::kSPP),
                                            ::testing::Range(0, 9)));

std::vector<glm::dvec3> Adversarial(Generator g, int level) {
  std::vector<glm::dvec3> pts;
  // Poles, axes, +0/-0 components, diagonals.
  const double z[] = {0.0, -0.0};
  for (double a : z)
    for (double b : z)
      for (double s : {1.0, -1.0}) {
        pts.push_back({s, a, b});
        pts.push_back({a, s, b});
        pts.push_back({a, b, s});
      }
  for (double sx : {1.0, -1.0, 0.0, -0.0})
    for (double sy : {1.0, -1.0, 0.0, -0.0})
      for (double sz : {1.0, -1.0, 0.0, -0.0})
        if (sx != 0 || sy != 0 || sz != 0) pts.push_back({sx, sy, sz});
  // Tiny and subnormal components, huge and tiny vectors.
  pts.push_back({1e-300, 1, 0});
  pts.push_back({std::numeric_limits<double>::denorm_min(), -1, -0.0});
  pts.push_back({1e300, 1e300, -1e300});
  pts.push_back({1e-310, 2e-310, 3e-310});
  pts.push_back({std::numeric_limits<double>::max(), 0, 0});
  // Vertices of this level and the next (= edge midpoints) and points within
  // 1e-15 rad of edges, on both sides.
  std::mt19937_64 rng(99 + level);
  const int samples = level <= 2 ? static_cast<int>(PatchCount(g, level)) : 150;
  for (int s = 0; s < samples; ++s) {
    PatchId id = level <= 2 ? PatchId::FromDense(level, s)
                            : PatchId::FromDense(level, rng() % PatchCount(g, level));
    Corners c = PatchCorners(g, id);
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 &u = c[(k + 1) % 3], &v = c[(k + 2) % 3];
      pts.push_back(c[k]);
      pts.push_back(-c[k]);
      glm::dvec3 m = Midpoint(u, v);
      pts.push_back(m);
      glm::dvec3 n = glm::normalize(glm::cross(u, v));
      // 1e-15 and below: the exact fallback; around the float fast path's
      // bound (1e-6 on unit dot products): its decisions at their margin.
      for (double eps : {1e-15, -1e-15, 1e-16, -1e-16, 3e-17, 5e-7, -5e-7, 1.1e-6, -1.1e-6, 2e-6, -2e-6, 2.2e-6, -2.2e-6,
                         1e-5, -1e-5})
        for (double t : {0.5, 0.25, 1e-9, 1 - 1e-9}) pts.push_back(glm::normalize(u + t * (v - u)) + eps * n);
    }
  }
  return pts;
}

TEST(Locator, AdversarialPoints) {
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    for (int level = 0; level <= 8; ++level) {
      auto pts = Adversarial(g, level);
      int bad = 0;
      for (auto& p : pts) {
        std::string m = Check(g, p, level);
        if (m.empty()) m = CheckUnique(g, p, level);
        if (!m.empty() && bad++ < 5)
          ADD_FAILURE() << GeneratorName(g) << " level " << level << " p=(" << p.x << "," << p.y << "," << p.z
                        << "): " << m;
      }
      EXPECT_EQ(bad, 0);
    }
  }
}

// LocateBatch == LocateBruteForce, both kernels, on random points (levels
// 0..9: the float tables end at 6), the adversarial points (edges, vertices,
// the float bound's margins, extremes) and bad input mixed into the batches,
// in batches of every length class (1, odd, multiples of 8 and of the block).
TEST(Locator, BatchEqualsBruteForce) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  std::vector<Locator::BatchPath> paths = {Locator::BatchPath::kScalar, Locator::BatchPath::kAuto};
  if (Locator::HasAvx2()) paths.push_back(Locator::BatchPath::kAvx2);
  if (Locator::HasAvx512()) paths.push_back(Locator::BatchPath::kAvx512);
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    const Locator& loc = Loc(g);
    for (int level = 0; level <= 9; ++level) {
      std::mt19937_64 rng(4242 + level + 100 * static_cast<int>(g));
      std::normal_distribution<double> nd;
      std::vector<glm::dvec3> pts = level <= 8 ? Adversarial(g, level) : std::vector<glm::dvec3>{};
      for (int i = 0; i < 6000; ++i) pts.push_back({nd(rng), nd(rng), nd(rng)});
      for (size_t i = 0; i < pts.size(); i += 997) {
        pts.insert(pts.begin() + i, glm::dvec3(nan, 0, 1));
        pts.insert(pts.begin() + i + 5, glm::dvec3(0, 0, 0));
        pts.insert(pts.begin() + i + 9, glm::dvec3(-inf, 1, 1));
      }
      std::vector<PatchId> want(pts.size());
      for (size_t i = 0; i < pts.size(); ++i) want[i] = loc.LocateBruteForce(pts[i], level);
      for (auto path : paths) {
        std::vector<PatchId> got(pts.size());
        const size_t sizes[] = {1, 7, 8, 63, 64, 65, 200, 1000, 255, 256, 257};
        for (size_t b = 0, s = 0; b < pts.size(); ++s) {
          const size_t m = std::min(sizes[s % std::size(sizes)], pts.size() - b);
          loc.LocateBatch(&pts[b], m, level, &got[b], path);
          b += m;
        }
        int bad = 0;
        for (size_t i = 0; i < pts.size(); ++i)
          if (got[i] != want[i] && bad++ < 5)
            ADD_FAILURE() << GeneratorName(g) << " level " << level << " path " << static_cast<int>(path) << " p=("
                          << pts[i].x << "," << pts[i].y << "," << pts[i].z << "): batch " << got[i].id() << " brute "
                          << want[i].id();
        ASSERT_EQ(bad, 0);
      }
    }
    // Levels outside [0, max_level]: None for every point.
    std::vector<glm::dvec3> p3(3, glm::dvec3(0, 0, 1));
    std::vector<PatchId> out(3, PatchId::FromFace(0));
    loc.LocateBatch(p3.data(), 3, -1, out.data());
    for (PatchId id : out) EXPECT_TRUE(id.is_none());
    out.assign(3, PatchId::FromFace(0));
    loc.LocateBatch(p3.data(), 3, kMaxLevel + 1, out.data());
    for (PatchId id : out) EXPECT_TRUE(id.is_none());
    loc.LocateBatch(p3.data(), 0, 3, out.data());  // empty batch: nothing written, no crash
  }
  Locator small(Generator::kSPP, 2);
  std::vector<glm::dvec3> p(70, glm::dvec3(0.2, -0.5, 0.8));
  std::vector<PatchId> out(70);
  small.LocateBatch(p.data(), p.size(), 2, out.data());
  for (PatchId id : out) ASSERT_EQ(id, small.LocateBruteForce(p[0], 2));
}

// The AVX-512 kernel's symmetric descent (points rotated into top face 0's
// frame, starts from the face grid): at the float tables' deepest levels,
// vertices, edge midpoints and points at the rotated bound's margins
// (2e-6) and the face grid's padding (1e-5) around edges of patches of
// every top face, against the brute force, in blocks of 256 and their
// remainders.
TEST(Locator, BatchAvx512SymmetricEdges) {
  if (!Locator::HasAvx512()) GTEST_SKIP() << "no AVX-512 on this CPU";
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    const Locator& loc = Loc(g);
    for (int level : {4, 5, 6}) {
      std::mt19937_64 rng(31 + level);
      std::vector<glm::dvec3> pts;
      const uint64_t per_face = PatchCount(g, level) / TopFaces(g);
      for (int f = 0; f < TopFaces(g); ++f)
        for (int s = 0; s < 6; ++s) {
          const Corners c = PatchCorners(g, PatchId::FromDense(level, f * per_face + rng() % per_face));
          for (int k = 0; k < 3; ++k) {
            const glm::dvec3 &u = c[(k + 1) % 3], &v = c[(k + 2) % 3];
            const glm::dvec3 n = glm::normalize(glm::cross(u, v));
            pts.push_back(c[k]);
            pts.push_back(Midpoint(u, v));
            for (double eps : {0.0, 1e-16, -1e-16, 1.9e-6, -1.9e-6, 2.1e-6, -2.1e-6, 4e-6, -4e-6, 1e-5, -1e-5})
              for (double t : {0.5, 0.3, 1e-7}) pts.push_back(glm::normalize(u + t * (v - u)) + eps * n);
          }
        }
      std::vector<PatchId> got(pts.size());
      for (size_t b = 0, s = 0; b < pts.size(); ++s) {
        const size_t m = std::min<size_t>(s % 2 ? 256 : 301, pts.size() - b);
        loc.LocateBatch(&pts[b], m, level, &got[b], Locator::BatchPath::kAvx512);
        b += m;
      }
      int bad = 0;
      for (size_t i = 0; i < pts.size(); ++i)
        if (got[i] != loc.LocateBruteForce(pts[i], level) && bad++ < 5)
          ADD_FAILURE() << GeneratorName(g) << " level " << level << " i " << i;
      ASSERT_EQ(bad, 0);
    }
  }
}

// Kernel selection: kAuto takes the widest kernel the CPU runs, a forced
// kernel the CPU lacks falls back, kScalar is always scalar.
TEST(Locator, BatchPathResolution) {
  using P = Locator::BatchPath;
  EXPECT_EQ(Locator::ResolveBatchPath(P::kScalar), P::kScalar);
  const P widest = Locator::HasAvx512() ? P::kAvx512 : Locator::HasAvx2() ? P::kAvx2 : P::kScalar;
  EXPECT_EQ(Locator::ResolveBatchPath(P::kAuto), widest);
  EXPECT_EQ(Locator::ResolveBatchPath(P::kAvx512), widest);
  EXPECT_EQ(Locator::ResolveBatchPath(P::kAvx2), Locator::HasAvx2() ? P::kAvx2 : P::kScalar);
  if (Locator::HasAvx512()) {
    EXPECT_TRUE(Locator::HasAvx2());
  }
}

// Every kernel at the deep levels (exact descent past the float tables) up
// to kMaxLevel, and on points scaled far from unit length (the float
// directions' range checks): the same answers as the scalar Locate.
TEST(Locator, BatchDeepLevelsAndScales) {
  std::mt19937_64 rng(77);
  std::normal_distribution<double> nd;
  std::vector<glm::dvec3> pts;
  for (int i = 0; i < 300; ++i) {
    glm::dvec3 p(nd(rng), nd(rng), nd(rng));
    const double scales[] = {1.0, 1e-120, 1e-99, 1e99, 1e150, 3.0};
    pts.push_back(p * scales[i % 6]);
  }
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    const Locator& loc = Loc(g);
    for (int level : {0, 3, 6, 7, 12, 16, 20, 24}) {
      for (auto path : {Locator::BatchPath::kScalar, Locator::BatchPath::kAvx2, Locator::BatchPath::kAvx512}) {
        std::vector<PatchId> got(pts.size());
        loc.LocateBatch(pts.data(), pts.size(), level, got.data(), path);
        for (size_t i = 0; i < pts.size(); ++i) {
          ASSERT_EQ(got[i], loc.Locate(pts[i], level)) << GeneratorName(g) << " level " << level << " i " << i;
          if (level >= 16 && i % 10 == 0) {
            ASSERT_EQ(got[i], loc.LocateBruteForce(pts[i], level));
          }
        }
      }
    }
  }
}

TEST(Locator, ScaleInvarianceByPowersOfTwo) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd;
  for (int i = 0; i < 2000; ++i) {
    glm::dvec3 p(nd(rng), nd(rng), nd(rng));
    for (double s : {0x1p-900, 0x1p-20, 0x1p30, 0x1p900})
      ASSERT_EQ(Loc(Generator::k2SP).Locate(p * s, 7), Loc(Generator::k2SP).Locate(p, 7));
  }
}

TEST(Locator, BadInputGivesNone) {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    const Locator& loc = Loc(g);
    for (glm::dvec3 p : {glm::dvec3(nan, 0, 1), glm::dvec3(0, inf, 0), glm::dvec3(-inf, 1, 1), glm::dvec3(0, 0, 0),
                         glm::dvec3(-0.0, 0.0, -0.0), glm::dvec3(nan, nan, nan)}) {
      EXPECT_TRUE(loc.Locate(p, 3).is_none());
      EXPECT_TRUE(loc.LocateBruteForce(p, 3).is_none());
      Locator::Hint hint;
      EXPECT_TRUE(loc.LocateWithHint(p, 3, &hint).is_none());
      EXPECT_FALSE(loc.Contains(p, PatchId::FromFace(0)));
    }
    EXPECT_TRUE(loc.Locate({0, 0, 1}, -1).is_none());
    EXPECT_TRUE(loc.Locate({0, 0, 1}, kMaxLevel + 1).is_none());
    EXPECT_FALSE(loc.Contains({0, 0, 1}, PatchId::None()));
  }
  Locator small(Generator::kSPP, 2);
  EXPECT_TRUE(small.Locate({0, 0, 1}, 3).is_none());
  EXPECT_FALSE(small.Locate({0, 0, 1}, 2).is_none());
}

TEST(Locator, DeepLevelsExact) {
  std::mt19937_64 rng(77);
  std::normal_distribution<double> nd;
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    for (int level : {10, 12, 16, 20, 24}) {
      for (int i = 0; i < 3000; ++i) {
        glm::dvec3 p(nd(rng), nd(rng), nd(rng));
        ASSERT_EQ(Check(g, p, level), "") << level;
      }
      // Corners of deep patches stay valid (positively oriented) triangles,
      // and points near their edges classify consistently.
      PatchId id = Loc(g).Locate({0.3, 0.4, 0.8}, level);
      Corners c = PatchCorners(g, id);
      EXPECT_GT(OrientExact(c[0], c[1], c[2]), 0);
      for (int k = 0; k < 3; ++k) EXPECT_EQ(Check(g, Midpoint(c[(k + 1) % 3], c[(k + 2) % 3]), level), "");
      EXPECT_EQ(CheckUnique(g, c[0], level), "");
    }
  }
}

TEST(Locator, HintAgreesWithLocate) {
  const Locator& loc = Loc(Generator::k2SP);
  Locator::Hint hint;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> nd;
  glm::dvec3 p(0.2, 0.3, 0.9);
  for (int i = 0; i < 100000; ++i) {
    p = glm::normalize(p + 0.003 * glm::dvec3(nd(rng), nd(rng), nd(rng)));
    ASSERT_EQ(loc.LocateWithHint(p, 6, &hint), loc.Locate(p, 6));
  }
}

// The hint across changing levels (it is keyed by level), including levels
// past the float tables, and points near edges (fast-path margins).
TEST(Locator, HintAcrossLevelsAndNearEdges) {
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    const Locator& loc = Loc(g);
    Locator::Hint hint;
    std::mt19937_64 rng(11);
    std::normal_distribution<double> nd;
    glm::dvec3 p(-0.5, 0.3, 0.7);
    for (int i = 0; i < 20000; ++i) {
      p = glm::normalize(p + 0.01 * glm::dvec3(nd(rng), nd(rng), nd(rng)));
      const int level = static_cast<int>((i / 7) % 9);
      glm::dvec3 q = p;
      if (i % 3 == 0) {  // near an edge of p's patch, on either side
        Corners c = PatchCorners(g, loc.Locate(p, level));
        glm::dvec3 n = glm::normalize(glm::cross(c[1], c[2]));
        double eps = (i % 2 ? 1.0 : -1.0) * (i % 5 == 0 ? 1e-6 : 2e-7);
        q = glm::normalize(c[1] + 0.37 * (c[2] - c[1])) + eps * n;
      }
      ASSERT_EQ(loc.LocateWithHint(q, level, &hint), loc.LocateBruteForce(q, level)) << i;
    }
  }
}

// Points at distance eps (unit dot products) from the edge (u, v), on the
// side of n = normalize(u x v): a few positions along it, ends included.
void NearEdge(const glm::dvec3& u, const glm::dvec3& v, std::vector<glm::dvec3>* out) {
  const glm::dvec3 n = glm::normalize(glm::cross(u, v));
  // Below the float error (4.2e-7) the float sign may be wrong: a shortcut
  // whose margin is too small accepts some of these on the wrong side.
  for (double eps : {0.0, 1e-16, -1e-16, 1e-9, -1e-9, 3e-8, -3e-8, 1e-7, -1e-7, 2e-7, -2e-7, 3.5e-7, -3.5e-7, 5e-7,
                     -5e-7, 9e-7, -9e-7, 1.1e-6, -1.1e-6, 2.1e-6, -2.1e-6})
    for (double t : {0.0, 1e-7, 0.3, 0.5, 0.77, 1 - 1e-7, 1.0}) out->push_back(glm::normalize(u + t * (v - u)) + eps * n);
}

// Points near the centre planes of patches above the query level (where the
// float descent stops part way and the exact descent starts from the deepest
// patch it decided), near the patches' own edges, vertices and top-face
// edges; in sequences that cross those edges (the hint's parent and
// grandparent shortcut). Every answer of Locate, LocateWithHint and every
// LocateBatch kernel must be the brute force's.
TEST(Locator, ShortcutsNearEdgesEqualBruteForce) {
  std::vector<Locator::BatchPath> paths = {Locator::BatchPath::kScalar, Locator::BatchPath::kAuto};
  if (Locator::HasAvx2()) paths.push_back(Locator::BatchPath::kAvx2);
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    const Locator& loc = Loc(g);
    std::mt19937_64 rng(77 + static_cast<int>(g));
    for (int level : {1, 2, 4, 6, 8}) {
      std::vector<glm::dvec3> pts;
      for (int s = 0; s < 12; ++s) {
        // An ancestor level k < level (its centre planes and own edges), and
        // patches of top faces 0, 1 and random ones (top-face edges at k = 0).
        const int k = s < 4 ? 0 : static_cast<int>(rng() % static_cast<uint64_t>(std::min(level, 6)));
        const uint64_t dense = s < 2 ? static_cast<uint64_t>(s) << (2 * k) : rng() % PatchCount(g, k);
        const Corners c = PatchCorners(g, PatchId::FromDense(k, dense));
        const glm::dvec3 m[3] = {Midpoint(c[1], c[2]), Midpoint(c[2], c[0]), Midpoint(c[0], c[1])};
        const glm::dvec3 centre = glm::normalize(c[0] + c[1] + c[2]);
        for (int e = 0; e < 3; ++e) {
          // A point deep inside first (sets the hint), then the edge points.
          pts.push_back(centre);
          NearEdge(m[(e + 1) % 3], m[(e + 2) % 3], &pts);  // centre plane e
          pts.push_back(glm::normalize(c[e] + 0.1 * (centre - c[e])));
          NearEdge(c[(e + 1) % 3], c[(e + 2) % 3], &pts);  // own edge e
          pts.push_back(c[e]);
          pts.push_back(m[e]);
        }
      }
      std::vector<PatchId> want(pts.size());
      for (size_t i = 0; i < pts.size(); ++i) want[i] = loc.LocateBruteForce(pts[i], level);
      Locator::Hint hint;
      int bad = 0;
      for (size_t i = 0; i < pts.size(); ++i) {
        const PatchId a = loc.Locate(pts[i], level), h = loc.LocateWithHint(pts[i], level, &hint);
        if ((a != want[i] || h != want[i]) && bad++ < 5)
          ADD_FAILURE() << GeneratorName(g) << " level " << level << " point " << i << ": Locate " << a.id()
                        << " hint " << h.id() << " brute " << want[i].id();
      }
      for (auto path : paths) {
        std::vector<PatchId> got(pts.size());
        loc.LocateBatch(pts.data(), pts.size(), level, got.data(), path);
        for (size_t i = 0; i < pts.size(); ++i)
          if (got[i] != want[i] && bad++ < 5)
            ADD_FAILURE() << GeneratorName(g) << " level " << level << " path " << static_cast<int>(path) << " point "
                          << i << ": batch " << got[i].id() << " brute " << want[i].id();
      }
      ASSERT_EQ(bad, 0);
    }
  }
}

// The hint's shortcut on walks that keep crossing patch and top-face edges:
// steps of 1e-4..3e-2 rad around a top-face vertex, at every fast level.
TEST(Locator, HintWalksAcrossTopFaceVertex) {
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    const Locator& loc = Loc(g);
    const glm::dvec3 v = TopCorners(g, 0)[0];
    std::mt19937_64 rng(5);
    std::normal_distribution<double> nd;
    for (int level = 0; level <= 6; ++level) {
      Locator::Hint hint;
      glm::dvec3 p = v;
      for (int i = 0; i < 4000; ++i) {
        const double step = i % 4 == 0 ? 3e-2 : i % 4 == 1 ? 1e-4 : 3e-3;
        p = glm::normalize(p + step * glm::dvec3(nd(rng), nd(rng), nd(rng)));
        if (glm::length(p - v) > 0.2) p = glm::normalize(v + 0.01 * glm::dvec3(nd(rng), nd(rng), nd(rng)));
        ASSERT_EQ(loc.LocateWithHint(p, level, &hint), loc.LocateBruteForce(p, level)) << level << " " << i;
      }
    }
  }
}

}  // namespace
}  // namespace lf::geometry
