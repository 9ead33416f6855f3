// Generators, areas, uniformity and the implicit topology.
#include "common/geometry/sphere.h"

#include <cmath>
#include <map>
#include <set>

#include <gtest/gtest.h>

#include "common/geometry/predicates.h"

namespace lf::geometry {
namespace {

constexpr Generator kGens[] = {Generator::k2SP, Generator::kSPP};

TEST(Sphere, NamesParse) {
  EXPECT_EQ(ParseGenerator("2sp"), Generator::k2SP);
  EXPECT_EQ(ParseGenerator("spp"), Generator::kSPP);
  EXPECT_FALSE(ParseGenerator("icosa").has_value());
  EXPECT_STREQ(GeneratorName(Generator::k2SP), "2sp");
}

TEST(Sphere, GeneratorsAreUnitAndCounterClockwise) {
  for (Generator g : kGens) {
    for (int f = 0; f < TopFaces(g); ++f) {
      const Corners& c = TopCorners(g, f);
      for (auto& v : c) EXPECT_NEAR(glm::length(v), 1.0, 1e-15);
      EXPECT_GT(glm::dot(c[0], glm::cross(c[1], c[2])), 0.1);
    }
  }
  // 2SP: 60 congruent faces (all areas 4 pi / 60).
  for (int f = 0; f < 60; ++f) EXPECT_NEAR(SphericalArea(TopCorners(Generator::k2SP, f)), 4 * M_PI / 60, 1e-13);
}

TEST(Sphere, AreaSumsAndOrientation) {
  for (Generator g : kGens) {
    for (int level = 0; level <= 6; ++level) {
      long double sum = 0;
      for (uint64_t d = 0; d < PatchCount(g, level); ++d) {
        Corners c = PatchCorners(g, PatchId::FromDense(level, d));
        sum += SphericalArea(c);
        ASSERT_GT(OrientExact(c[0], c[1], c[2]), 0);
      }
      EXPECT_NEAR(static_cast<double>(sum), 4 * M_PI, 1e-9) << GeneratorName(g) << " level " << level;
    }
  }
}

TEST(Sphere, Uniformity2spLevel5) {
  const int level = 5;
  const uint64_t n = PatchCount(Generator::k2SP, level);
  double lo = 1e9, hi = 0;
  for (uint64_t d = 0; d < n; ++d) {
    double a = SphericalArea(PatchCorners(Generator::k2SP, PatchId::FromDense(level, d))) / (4 * M_PI / n);
    lo = std::min(lo, a);
    hi = std::max(hi, a);
  }
  // Paper: 97-107%. Measured 96.63-106.36% (the paper's figures are rounded).
  EXPECT_GT(lo, 0.965);
  EXPECT_LT(hi, 1.07);
}

TEST(Sphere, SppAngularRadiiMatchPaperNotes) {
  const double expect[] = {37.38, 20.91, 10.81, 5.45, 2.73, 1.37, 0.68};
  for (int level = 0; level <= 6; ++level) {
    double r = 0;
    for (uint64_t d = 0; d < PatchCount(Generator::kSPP, level); ++d)
      r = std::max(r, AngularRadius(PatchCorners(Generator::kSPP, PatchId::FromDense(level, d))));
    EXPECT_NEAR(r * 180 / M_PI, expect[level], 0.006) << level;
  }
}

TEST(Sphere, AreaFormulaTinyTriangles) {
  // A right spherical triangle of legs e: area ~ e^2 / 2.
  for (double e : {1e-3, 1e-6, 1e-8}) {
    Corners c{glm::dvec3(0, 0, 1), glm::normalize(glm::dvec3(e, 0, 1)), glm::normalize(glm::dvec3(0, e, 1))};
    EXPECT_NEAR(SphericalArea(c) / (e * e / 2), 1.0, 1e-5) << e;
  }
  Corners octant{glm::dvec3(1, 0, 0), glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1)};
  EXPECT_NEAR(SphericalArea(octant), M_PI / 2, 1e-15);
}

// Topology, exhaustive at levels 0..4.
TEST(Topology, ExhaustiveLevels0To4) {
  for (Generator g : kGens) {
    for (int level = 0; level <= 4; ++level) {
      const uint64_t n = PatchCount(g, level);
      std::map<VertexId, glm::dvec3> positions;
      std::set<EdgeId> edges;
      for (uint64_t d = 0; d < n; ++d) {
        PatchId id = PatchId::FromDense(level, d);
        Corners c = PatchCorners(g, id);
        auto vs = PatchVertices(g, id);
        auto es = PatchEdges(g, id);
        for (int k = 0; k < 3; ++k) {
          // Bit-identical vertex coordinates from every patch.
          auto [it, fresh] = positions.emplace(vs[k], c[k]);
          ASSERT_TRUE(it->second == c[k]) << "vertex " << vs[k].id();
          ASSERT_EQ(CanonicalVertex(g, vs[k]), vs[k]);
          edges.insert(es[k]);
          auto ev = EdgeVertices(g, es[k]);
          std::set<VertexId> a{ev[0], ev[1]}, b{vs[(k + 1) % 3], vs[(k + 2) % 3]};
          ASSERT_EQ(a, b);
          // Neighbour across edge k shares that edge and comes back.
          PatchId nb = Neighbour(g, id, k);
          ASSERT_TRUE(nb.IsValid(TopFaces(g)));
          ASSERT_EQ(nb.level(), level);
          ASSERT_NE(nb, id);
          auto nes = PatchEdges(g, nb);
          int back = -1;
          for (int m = 0; m < 3; ++m)
            if (nes[m] == es[k]) back = m;
          ASSERT_GE(back, 0);
          ASSERT_EQ(Neighbour(g, nb, back), id);
          auto nvs = PatchVertices(g, nb);
          ASSERT_EQ(nvs[(back + 1) % 3], vs[(k + 2) % 3]);  // opposite orientation
          ASSERT_EQ(nvs[(back + 2) % 3], vs[(k + 1) % 3]);
        }
      }
      EXPECT_EQ(positions.size(), VertexCount(g, level));
      EXPECT_EQ(edges.size(), 3 * n / 2);
      int valence5 = 0;
      for (auto& [v, pos] : positions) {
        ASSERT_TRUE(VertexPosition(g, v) == pos);
        std::array<PatchId, kMaxValence> around;
        int count = PatchesAroundVertex(g, v, &around);
        ASSERT_TRUE(count == 5 || count == 6) << count;
        valence5 += count == 5;
        for (int i = 0; i < count; ++i) {
          auto vs = PatchVertices(g, around[i]);
          ASSERT_TRUE(vs[0] == v || vs[1] == v || vs[2] == v);
          if (i > 0) { ASSERT_NE(around[i], around[i - 1]); }
        }
        for (int i = 1; i < count; ++i) ASSERT_LT(around[0], around[i]);
      }
      EXPECT_EQ(valence5, 12);
    }
  }
}

TEST(Topology, VertexIdBits) {
  VertexId v = VertexId::FromFaceGrid(24, 59, 1u << 24, 0);
  EXPECT_EQ(v.level(), 24);
  EXPECT_EQ(v.face(), 59);
  EXPECT_EQ(v.i(), 1u << 24);
  EXPECT_EQ(v.j(), 0u);
  EXPECT_LT(v.id(), uint64_t{1} << 61);
}

TEST(Topology, DeepNeighboursComeBack) {
  for (Generator g : kGens) {
    PatchId id = PatchId::FromFace(7);
    for (int l = 0; l < kMaxLevel; ++l) id = id.Child((l * 7 + 1) % 4);
    for (PatchId p = id; p.level() > 14; p = p.Parent())
      for (int k = 0; k < 3; ++k) {
        PatchId nb = Neighbour(g, p, k);
        bool back = false;
        for (int m = 0; m < 3; ++m) back |= Neighbour(g, nb, m) == p;
        EXPECT_TRUE(back);
      }
  }
}

}  // namespace
}  // namespace lf::geometry
