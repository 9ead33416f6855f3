// Exact identities of the PatchId arithmetic, exhaustive at levels 0..4.
#include "common/geometry/patch_id.h"

#include <gtest/gtest.h>

#include "common/geometry/sphere.h"

namespace lf::geometry {
namespace {

TEST(PatchId, NoneAndValidity) {
  EXPECT_TRUE(PatchId::None().is_none());
  EXPECT_FALSE(PatchId::None().IsValid());
  EXPECT_TRUE(PatchId::FromFace(59).IsValid(60));
  EXPECT_FALSE(PatchId::FromFace(20).IsValid(20));
  EXPECT_FALSE(PatchId::FromFaceIndex(0, PatchId::FirstIndex(kMaxLevel + 1)).IsValid());
  EXPECT_TRUE(PatchId::FromFaceIndex(0, PatchId::FirstIndex(kMaxLevel + 1) - 1).IsValid());
  EXPECT_EQ(PatchId::FromFaceIndex(0, PatchId::FirstIndex(kMaxLevel + 1) - 1).level(), kMaxLevel);
}

TEST(PatchId, ExhaustiveIdentitiesLevels0To4) {
  for (Generator g : {Generator::k2SP, Generator::kSPP}) {
    for (int level = 0; level <= 4; ++level) {
      const uint64_t n = PatchCount(g, level);
      PatchId prev = PatchId::None();
      for (uint64_t d = 0; d < n; ++d) {
        PatchId id = PatchId::FromDense(level, d);
        ASSERT_TRUE(id.IsValid(TopFaces(g))) << d;
        ASSERT_EQ(id.level(), level);
        ASSERT_EQ(id.Dense(), d);
        ASSERT_EQ(id.face(), static_cast<int>(d >> (2 * level)));
        ASSERT_GE(id.index(), PatchId::FirstIndex(level));
        ASSERT_LT(id.index(), PatchId::FirstIndex(level + 1));
        ASSERT_EQ(id.Ancestor(level), id);
        ASSERT_EQ(id.Ancestor(0), PatchId::FromFace(id.face()));
        if (level > 0) {
          ASSERT_EQ(id.Parent().Child(id.ChildSlot()), id);
          ASSERT_EQ(id.Parent().Dense(), d / 4);
          ASSERT_EQ(id.ChildSlot(), static_cast<int>(d % 4));
          ASSERT_EQ(id.Ancestor(level - 1), id.Parent());
          ASSERT_EQ(id.SlotAtDepth(level), id.ChildSlot());
          // Fekete: children of q are 4q+1 .. 4q+4.
          ASSERT_EQ(id.index(), 4 * id.Parent().index() + 1 + id.ChildSlot());
        }
        for (int s = 0; s < 4; ++s) {
          PatchId c = id.Child(s);
          ASSERT_EQ(c.Parent(), id);
          ASSERT_EQ(c.ChildSlot(), s);
          ASSERT_EQ(c.level(), level + 1);
          ASSERT_EQ(c.Dense(), 4 * d + s);
        }
        if (!prev.is_none()) { ASSERT_EQ(prev.Dense() + 1, id.Dense()); }
        prev = id;
      }
    }
  }
}

TEST(PatchId, DeepestLevel) {
  PatchId id = PatchId::FromFace(59);
  for (int l = 0; l < kMaxLevel; ++l) id = id.Child(l % 4);
  EXPECT_EQ(id.level(), kMaxLevel);
  EXPECT_TRUE(id.IsValid(60));
  EXPECT_EQ(PatchId::FromDense(kMaxLevel, id.Dense()), id);
  EXPECT_EQ(id.Ancestor(0), PatchId::FromFace(59));
  for (int l = 1; l <= kMaxLevel; ++l) EXPECT_EQ(id.SlotAtDepth(l), (l - 1) % 4);
}

}  // namespace
}  // namespace lf::geometry
